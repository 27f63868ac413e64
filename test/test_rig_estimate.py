"""`kdf estimate` recovers rig parameters hidden in a noisy recording; `kdf validate-rig`
draws the paper's Fig. 9 from a recording."""
import json

import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin

from harness import run_kdf, write_bag

HIDDEN = {'coupling_stiffness': 11500.0, 'coupling_damping': 3.2, 'carrier_friction': 4.0}


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """A noisy recording of a rig whose parameters differ from the built-in ones."""
    folder = tmp_path_factory.mktemp('rig')
    (folder / 'hidden.yaml').write_text(yaml.safe_dump({'rig': HIDDEN}))
    bag = folder / 'bag'
    result = run_kdf(['rig', '--params', str(folder / 'hidden.yaml'), '--hold', '1', '--ramp',
                      '700', '1400', '--ramp-time', '4', '--noise', '--seed', '3', '--bag',
                      str(bag), '--no-progress'])
    assert result.returncode == 0, result.stderr
    return folder, bag


def test_estimate_recovers_the_hidden_parameters(recording):
    folder, bag = recording
    fitted = folder / 'fitted.yaml'
    result = run_kdf(['estimate', str(bag), '--out', str(fitted), '--json', '--no-progress'])
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    for name, truth in HIDDEN.items():
        value = report['fitted'][name]
        tolerance = {'coupling_stiffness': 0.01}.get(name, 0.1)
        assert value['estimate'] == pytest.approx(truth, rel=tolerance), name
        assert value['start'] != pytest.approx(truth, rel=0.1)  # it had to move there
        assert value['ci95'][0] < value['estimate'] < value['ci95'][1]
    assert report['cost_final'] < 0.01 * report['cost_start']
    assert report['correlation']['torque_trace'] > 0.99 and report['correlation']['order_3'] > 0.99
    written = yaml.safe_load(fitted.read_text())['rig']
    assert written['coupling_stiffness'] == pytest.approx(
        report['fitted']['coupling_stiffness']['estimate'])


def test_validate_rig_draws_fig_9(recording, tmp_path):
    _, bag = recording
    (tmp_path / 'hidden.yaml').write_text(yaml.safe_dump({'rig': HIDDEN}))
    result = run_kdf(['validate-rig', str(bag), '--params', str(tmp_path / 'hidden.yaml'), '--out',
                      str(tmp_path / 'fig'), '--json', '--no-progress'])
    assert result.returncode == 0, result.stderr
    fig = json.loads(result.stdout)
    assert fig['trace']['speed_rpm'] == pytest.approx(700, rel=0.01)
    assert fig['trace']['correlation'] > 0.99
    assert [c['order'] for c in fig['orders']] == [1.5, 3.0]
    assert all(c['correlation'] > 0.99 for c in fig['orders'])
    # A softer coupling than the built-in one: the 3rd order meets the first mode lower.
    assert 950 < fig['resonance_speed_rpm']['3'] < 1080
    assert (tmp_path / 'fig' / 'fig9.png').stat().st_size > 1000


def test_a_bag_that_is_not_a_rig_recording_is_one_line(tmp_path):
    bag = write_bag(tmp_path / 'bag', StoragePlugin.MCAP, seconds=0.3)
    for command in ('estimate', 'validate-rig'):
        result = run_kdf([command, str(bag), '--no-progress'])
        assert result.returncode == 2 and '/rig/measurements' in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
