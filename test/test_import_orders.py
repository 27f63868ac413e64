"""The issue's end-to-end case: an MDF4 file with a 10 kHz torque and a 2 kHz angle (deg) in
two channel groups, and a CSV of the same, imported with `kdf import` and tracked with
`kdf orders --signal --angle`: the orders a synthetic truth put there come back within the
tracker's accuracy on a tone (README, "Order analysis methods": bias below 5e-4)."""
import json
import math

import numpy as np
import pytest
import yaml
from asammdf import MDF, Signal

from kdf_analysis.app.main import main as kdf

SECONDS = 1.5
W0, W1 = 1200 * math.pi / 30, 2400 * math.pi / 30  # rad/s: a run-up
TRUTH = {1.5: (10.0, 0.4), 3.0: (4.0, -1.1)}  # order: (amplitude N m, phase rad)


def true_angle(t):
    return W0 * t + 0.5 * (W1 - W0) / SECONDS * t * t


def signals():
    t = np.arange(0.0, SECONDS, 1e-4)
    torque = 5.0 + sum(a * np.cos(k * true_angle(t) + p) for k, (a, p) in TRUTH.items())
    ta = np.arange(0.0, SECONDS, 5e-4) + 2e-4  # its own group, starting later
    return t, torque, ta, np.degrees(true_angle(ta))


def write_mf4(path):
    t, torque, ta, deg = signals()
    mdf = MDF(version='4.10')
    mdf.append([Signal(torque, t, name='torque', unit='N m')])
    mdf.append([Signal(deg, ta, name='angle', unit='deg')])
    mdf.save(path, overwrite=True)
    mdf.close()


def write_csv(path):
    t, torque, ta, deg = signals()
    rows = sorted([(x, repr(float(v)), '') for x, v in zip(t, torque, strict=True)]
                  + [(x, '', repr(float(v))) for x, v in zip(ta, deg, strict=True)])
    path.write_text('\n'.join(['time [s],torque [N m],angle [deg]']
                              + [f'{float(x)!r},{a},{b}' for x, a, b in rows]) + '\n')


def run(capsys, *args):
    code = kdf([str(a) for a in args])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out


@pytest.mark.parametrize('kind, write', [('mf4', write_mf4), ('csv', write_csv)])
def test_orders_of_an_imported_file_are_the_truth(kind, write, tmp_path, capsys):
    source = tmp_path / f'run.{kind}'
    write(source)
    (tmp_path / 'map.yaml').write_text(yaml.safe_dump({'angle': {'channel': 'angle'}}))
    run(capsys, 'import', source, '--out', tmp_path / 'bag', '--map', tmp_path / 'map.yaml',
        '--no-progress')
    result = json.loads(run(capsys, 'orders', tmp_path / 'bag', '--signal', '/torque:data',
                            '--angle', '/angle:data', '--orders', '1.5', '3', '--json',
                            '--no-progress', '--no-plots', '--out', tmp_path / 'out'))
    assert result['windows'] > 30
    for cut in result['orders']:
        amplitude, phase = TRUTH[cut['order']]
        a, p = np.array(cut['amplitude']), np.array(cut['phase_rad'])
        assert np.all(np.isfinite(a)) and len(a) == result['windows']
        assert np.max(np.abs(a / amplitude - 1)) < 5e-4, (cut['order'], a)
        assert np.max(np.abs(np.angle(np.exp(1j * (p - phase))))) < 5e-4, (cut['order'], p)
