"""`kdf orders BAG` on rosbag2 recordings written by an independent writer (rosbags), MCAP
and sqlite3, with a signal of known orders."""
import json
import math

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin

from harness import TRUTH, run_kdf, write_bag


@pytest.mark.parametrize('storage, wrap', [(StoragePlugin.MCAP, None),
                                           (StoragePlugin.SQLITE3, 2 * math.pi)],
                         ids=['mcap', 'sqlite3-wrapped'])
def test_orders_of_a_bag_match_the_truth(tmp_path, storage, wrap):
    bag = write_bag(tmp_path / 'bag', storage, wrap)
    out = tmp_path / 'out'
    result = run_kdf(['orders', str(bag), '--topic', '/joint_states', '--joint', 'crankshaft',
                      '--field', 'velocity', '--orders', '1.5', '3', '--json', '--out', str(out)])
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert [c['order'] for c in data['orders']] == [1.5, 3.0]
    for cut in data['orders']:
        amplitude, phase = TRUTH[cut['order']]
        assert len(cut['speed_rpm']) == len(cut['amplitude']) == len(cut['phase_rad']) > 50
        assert 1150 < min(cut['speed_rpm']) and max(cut['speed_rpm']) < 2450
        # The loss of linear interpolation between samples 0.5 ms apart (1.2 % for the 3rd
        # order at 2400 rpm) is corrected; the speed's curvature over a window of the run-up
        # (the trend removed is a line) leaves up to 0.5 %.
        assert np.allclose(cut['amplitude'], amplitude, rtol=5e-3)
        error = np.angle(np.exp(1j * (np.array(cut['phase_rad']) - phase)))
        assert np.allclose(error, 0.0, atol=0.01)
    for name in ('orders.csv', 'orders.json', 'map.png', 'campbell.png', 'cuts.png'):
        assert (out / name).stat().st_size > 100
    assert 'kdf orders: tracking' in result.stderr


def test_the_angle_may_come_from_a_speed_signal(tmp_path):
    bag = write_bag(tmp_path / 'bag', StoragePlugin.MCAP, seconds=3.0, rate=5000.0)
    result = run_kdf(['orders', str(bag), '--joint', 'crankshaft', '--field', 'velocity',
                      '--angle-from-speed', '--json', '--out', str(tmp_path / 'out'),
                      '--no-progress'])
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data['angle_from_speed'] is True
    for cut in data['orders']:
        amplitude, phase = TRUTH[cut['order']]
        # The integrated speed carries its own orders: the 1.5th order of 2 rad/s puts a ripple
        # of d = 2 / (1.5 w) <= 0.0106 rad into the angle, which modulates that order into the
        # 3rd by 2 * 1.5 d / 2 <= 0.016 (a true effect of a speed-derived angle).
        assert np.allclose(cut['amplitude'], amplitude, atol=0.02)
        error = np.angle(np.exp(1j * (np.array(cut['phase_rad']) - phase)))
        assert np.allclose(error, 0.0, atol=0.03)


def test_the_angle_may_come_from_another_joint_and_bad_input_is_one_line(tmp_path):
    bag = write_bag(tmp_path / 'bag', StoragePlugin.MCAP, seconds=1.0)
    ok = run_kdf(['orders', str(bag), '--joint', 'gearbox_input', '--angle-joint', 'crankshaft',
                  '--json', '--no-progress', '--out', str(tmp_path / 'o')])
    assert ok.returncode == 0, ok.stderr
    assert max(json.loads(ok.stdout)['orders'][0]['amplitude']) < 1e-6  # a constant has no orders
    for args, field in ((['orders', str(tmp_path / 'nothing')], 'does not exist'),
                        (['orders', str(bag), '--topic', '/other'], '/other is not in'),
                        (['orders', str(bag), '--joint', 'camshaft'], "'camshaft'"),
                        (['orders', str(bag), '--field', 'torque'], '--field')):
        result = run_kdf(args + ['--no-progress', '--out', str(tmp_path / 'o')])
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and field in result.stderr


def test_maps_as_arrays_cuts_at_any_order_windows_and_vold_kalman(tmp_path):
    bag = write_bag(tmp_path / 'bag', StoragePlugin.MCAP, seconds=2.0)
    out = tmp_path / 'out'
    result = run_kdf(['orders', str(bag), '--window', 'hann', '--window-revs', '4', '--cut', '5.7',
                      '--method', 'vold-kalman', '--remove', '1.5', '--json', '--no-progress',
                      '--out', str(out)])
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data['window'] == 'hann' and data['window_angle'] == pytest.approx(8 * math.pi)
    maps = np.load(out / 'order_map.npz')
    assert maps['amplitude'].shape == (data['windows'], 24) and maps['orders'][2] == 1.5
    assert list(maps['cut_orders']) == [1.5, 3.0, 5.7]
    # The map's order 1.5 is the truth; 5.7 (between window harmonics) is no order of it.
    assert np.allclose(np.abs(maps['amplitude'][:, 2]), 2.0, rtol=5e-3)
    assert np.all(np.abs(maps['cuts'][:, 2]) < 0.02)
    assert maps['frequency_hz'][:, 2] == pytest.approx(1.5 * maps['speed_rpm'] / 60)
    plain = json.loads((out / 'order_map.json').read_text())
    assert plain['amplitude_magnitude'][0][2] == pytest.approx(abs(maps['amplitude'][0, 2]))
    for cut in data['vold_kalman']['orders']:
        assert np.allclose(cut['amplitude'], TRUTH[cut['order']][0], rtol=1e-3)
    waveforms = np.load(out / 'order_waveforms.npz')
    assert list(waveforms['removed_orders']) == [1.5]
    bad = run_kdf(['orders', str(bag), '--remove', '1.5', '--no-progress', '--out', str(out)])
    assert bad.returncode == 2 and '--remove: needs --method vold-kalman' in bad.stderr
