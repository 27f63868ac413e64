"""The paper's Fig. 6 in kind, and the crankshaft check of the 6-cylinder."""
import json

import numpy as np
import pytest

from harness import run_kdf
from kdf_control.scheduling.table import design_lookup
from kdf_sim.common.units import RPM
from kdf_sim.dynamics.drivetrain import build_crankshaft_chain
from kdf_sim.dynamics.modes import linear_modes
from kdf_sim.dynamics.sweep import Powertrain, chain_sweep, shape_checks, sweep
from kdf_sim.models.crankshaft import MENDES_CRANKSHAFT
from kdf_sim.models.designs import builtin_design
from kdf_sim.models.engines import builtin_engine


@pytest.fixture(scope='module')
def fig6():
    lookup = design_lookup(builtin_design('i3_1l0_turbo'), 800.0, 4000.0)
    speeds = [float(n) for n in np.linspace(800, 4000, 17)]
    return sweep(Powertrain.builtin('i3_1l0_turbo'), speeds, [1.0, 0.5], lookup, workers=2)


def test_fixed_eccentricity_falls_to_a_near_zero_minimum_and_rises_beyond(fig6):
    full, half = shape_checks(fig6)
    for check in (full, half):
        assert check['minimum_over_start'] < 0.1  # near-zero minimum: full compensation
        assert check['end_over_minimum'] > 10  # over-compensation beyond it
        assert check['scheduled_over_smf_max'] < 0.15  # the table keeps it near zero above
    # The paper: the full-compensation speed is lower at half load.
    assert half['minimum_speed_rpm'] < full['minimum_speed_rpm']
    assert 1300 < fig6['loads'][0]['full_compensation_speed_rpm'] < 2200
    assert (fig6['loads'][1]['full_compensation_speed_rpm']
            < fig6['loads'][0]['full_compensation_speed_rpm'])


def test_the_dmf_isolates_the_gearbox_but_not_the_crankshaft(fig6):
    by = {d['device']: d for d in fig6['loads'][0]['devices']}
    crank = {name: np.array(d['crank_main_order_rpm']) for name, d in by.items()}
    gearbox = {name: np.array(d['gearbox_main_order_rpm']) for name, d in by.items()}
    # Pendulums tuned to the main order absorb it on the secondary: the gearbox input calms
    # further.
    assert np.all(gearbox['dmf_cpva'][4:] < 0.3 * gearbox['dmf'][4:])
    assert np.all(gearbox['dmf'] < 0.25 * crank['dmf'])
    assert np.all(crank['dmf'][8:] > 0.8 * crank['smf'][8:])
    assert all(d['converged'] for d in fig6['loads'][0]['devices'])


def test_sweep_json_contract(tmp_path):
    plot = tmp_path / 'fig6.png'
    result = run_kdf(['sweep', '--json', '--no-progress', '--speed-rpm', '1000', '3000', '5',
                      '--load', '1.0', '--plot', str(plot)])
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    entry = out['loads'][0]
    assert entry['load'] == 1.0 and entry['full_compensation_speed_rpm'] > 0
    assert [d['device'] for d in entry['devices']] == ['kdf_fixed', 'kdf_scheduled', 'dmf', 'smf',
                                                       'dmf_cpva']
    for d in entry['devices']:
        assert (len(d['speed_rpm']) == len(d['crank_main_order_rpm'])
                == len(d['gearbox_main_order_rpm']) == 5)
    assert plot.stat().st_size > 10000
    bad = run_kdf(['sweep', '--device', 'cvt'])
    assert bad.returncode == 2 and "'cvt'" in bad.stderr


def test_crankshaft_chain_of_the_6_cylinder():
    engine = builtin_engine('mendes2008_6cyl')
    frequencies, shapes = linear_modes(build_crankshaft_chain(engine, MENDES_CRANKSHAFT,
                                                              1500 * RPM))
    assert len(frequencies) == 8 and 150 < frequencies[0] < 300
    # The first mode twists the crank against the heavy flywheel, which moves about as much
    # less as it is heavier (crank throws 0.25 kg m^2 against 2.075 kg m^2: about 0.12).
    assert abs(shapes[-1, 0]) < 0.15
    result = chain_sweep(engine, MENDES_CRANKSHAFT, [1200.0, 2000.0], 1.0, workers=2)
    names = [s['name'] for s in result['shafts']]
    assert 'cyl6-flywheel' in names and 'pulley-gear' in names and len(names) == 8
    shafts = {s['name']: s['vibratory_torque_nm'] for s in result['shafts']}
    # The shaft to the flywheel carries the engine's whole fluctuating torque, the front end
    # little.
    assert all(f > 10 * p for f, p in zip(shafts['cyl6-flywheel'], shafts['pulley-gear'],
                                          strict=True))
    assert result['eigenfrequencies_hz'][0] == pytest.approx(frequencies[0])
