"""`kdf orders BAG --topic TOPIC` on a topic of kdf_msgs/SampleBlock: the orders of a known
signal against its angle channel, the same estimates as of the same samples as JointState
messages; a channel the blocks lack, or a topic of another type, is one line."""
import contextlib
import io
import json

import numpy as np
import pytest
import test_blocks_bags

from harness import TRUTH

# test_blocks_bags' recording: a run-up 1200 -> 2400 rpm over 2 s at 2 kHz with TRUTH's
# orders in crankshaft/velocity, as /sample_blocks and the same samples as /joint_states.
bag = test_blocks_bags.bag


def kdf(capsys, *args):
    """(exit code, stdout, stderr) of `kdf ARGS` run in this process."""
    from kdf_analysis.app.main import main
    capsys.readouterr()
    code = main([str(a) for a in args] + ['--no-progress', '--no-plots'])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope='module')
def tracked(bag, tmp_path_factory):
    """{topic: the --json result of kdf orders} of the two topics of ``bag``."""
    from kdf_analysis.app.main import main
    results = {}
    for topic in ('/sample_blocks', '/joint_states'):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(['orders', str(bag), '--topic', topic, '--joint', 'crankshaft',
                         '--field', 'velocity', '--orders', '1.5', '3', '--json', '--no-plots',
                         '--no-progress', '--out', str(tmp_path_factory.mktemp('orders'))])
        assert code == 0, err.getvalue()
        results[topic] = json.loads(out.getvalue())
    return results


def test_the_orders_of_blocks_are_the_truth(tracked):
    result = tracked['/sample_blocks']
    assert result['samples'] == 4000 and result['topic'] == '/sample_blocks'
    for cut in result['orders']:
        amplitude, phase = TRUTH[cut['order']]
        speed_rpm = np.array(cut['speed_rpm'])
        assert len(speed_rpm) > 20 and 1150 < speed_rpm.min() and speed_rpm.max() < 2450
        # The speed's curvature over a window of the run-up (the trend removed is a line)
        # leaves up to 0.5 % of the amplitude, as over test_orders_bags' run-up.
        assert np.allclose(cut['amplitude'], amplitude, rtol=0.01)
        error = np.angle(np.exp(1j * (np.array(cut['phase_rad']) - phase)))
        assert np.allclose(error, 0.0, atol=0.01)
    # The tracker's speed is the run-up's: 600 rpm/s from 1200 rpm at the window's time.
    cut = result['orders'][0]
    expected = 1200.0 + 600.0 * np.array(cut['time_s'])
    assert np.allclose(cut['speed_rpm'], expected, rtol=1e-3)


def test_blocks_give_the_estimates_of_the_same_samples_as_joint_states(tracked):
    blocks, joints = tracked['/sample_blocks'], tracked['/joint_states']
    assert blocks['windows'] == joints['windows'] > 20
    for a, b in zip(blocks['orders'], joints['orders'], strict=True):
        for key in ('time_s', 'speed_rpm', 'amplitude', 'phase_rad', 'amplitude_uncertainty'):
            assert np.allclose(a[key], b[key], rtol=1e-9, atol=1e-9), key
    assert np.allclose(blocks['overall_level'], joints['overall_level'], rtol=1e-9)


def test_a_channel_the_blocks_lack_is_one_line(bag, tmp_path, capsys):
    code, out, err = kdf(capsys, 'orders', bag, '--topic', '/sample_blocks', '--joint',
                         'flywheel', '--out', tmp_path / 'out')
    lines = err.strip().splitlines()
    assert code == 2 and out == '' and len(lines) == 1, err
    assert lines[0].startswith("kdf: error: --joint: /sample_blocks: no block has the channels "
                               "'flywheel/velocity' and 'flywheel/position'"), lines
    assert lines[0].endswith('their channels: crankshaft/effort, crankshaft/position, '
                             'crankshaft/velocity)'), lines
    assert not (tmp_path / 'out' / 'orders.json').exists()


def test_a_topic_of_another_type_names_the_types_taken(tmp_path, capsys):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    Float64 = store.types['std_msgs/msg/Float64']
    with Writer(tmp_path / 'bag', version=9) as writer:
        connection = writer.add_connection('/speed', Float64.__msgtype__, typestore=store)
        for i in range(10):
            writer.write(connection, i + 1, store.serialize_cdr(Float64(data=1.0),
                                                                Float64.__msgtype__))
    code, _, err = kdf(capsys, 'orders', tmp_path / 'bag', '--topic', '/speed', '--out',
                       tmp_path / 'out')
    assert code == 2 and err == ('kdf: error: --topic: /speed holds std_msgs/msg/Float64, not '
                                 'sensor_msgs/msg/JointState or kdf_msgs/msg/SampleBlock\n')
