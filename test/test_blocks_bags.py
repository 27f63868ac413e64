"""Blocks of samples in a recording: the same samples as JointState messages and as
SampleBlocks read back as the same arrays, tracked as the same orders."""
import math

import numpy as np
import pytest

from harness import TRUTH
from kdf_analysis.bags.blocks import SAMPLE_BLOCK, read_block_signal, read_signal
from kdf_analysis.bags.reader import read_joint_signal
from kdf_analysis.orders.tracker import track
from kdf_analysis.rig.recording import message_definition
from kdf_sim.common.units import REVOLUTION
from kdf_sim.common.validation import InputError

RATE_NS = 500_000  # 2 kHz
BLOCK = 64  # samples a block: the last one shorter


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """A run-up 1200 -> 2400 rpm over 2 s, positions wrapped at 2 pi: /joint_states a message
    a sample and /sample_blocks the same samples in blocks, stamped from 1 ns on."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(message_definition(SAMPLE_BLOCK), SAMPLE_BLOCK))
    types = store.types
    t_ns = 1 + RATE_NS * np.arange(4000)
    t = t_ns * 1e-9
    w0, w1 = 1200 * math.pi / 30, 2400 * math.pi / 30
    angle = w0 * t + 0.5 * (w1 - w0) / 2.0 * t ** 2
    speed = w0 + (w1 - w0) / 2.0 * t
    value = speed + sum(a * np.cos(k * angle + p) for k, (a, p) in TRUTH.items())
    rows = np.array([np.mod(angle, REVOLUTION), value, speed])  # position, velocity, effort
    path = tmp_path_factory.mktemp('blocks') / 'bag'
    Header, Time = types['std_msgs/msg/Header'], types['builtin_interfaces/msg/Time']

    def header(ns):
        return Header(stamp=Time(sec=int(ns) // 10 ** 9, nanosec=int(ns) % 10 ** 9), frame_id='')
    with Writer(path, version=9) as writer:
        joints = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                       typestore=store)
        blocks = writer.add_connection('/sample_blocks', SAMPLE_BLOCK, typestore=store)
        for i, ns in enumerate(t_ns.tolist()):
            msg = types['sensor_msgs/msg/JointState'](
                header=header(ns), name=['crankshaft'], position=rows[0, i:i + 1],
                velocity=rows[1, i:i + 1], effort=rows[2, i:i + 1])
            writer.write(joints, ns, store.serialize_cdr(msg, msg.__msgtype__))
        for first in range(0, t_ns.size, BLOCK):
            part = rows[:, first:first + BLOCK]
            msg = types[SAMPLE_BLOCK](
                header=header(t_ns[first]), first_index=first, sample_period=RATE_NS * 1e-9,
                count=part.shape[1], units=['rad', 'rad/s', 'N m'],
                channels=['crankshaft/position', 'crankshaft/velocity', 'crankshaft/effort'],
                samples=part.ravel())
            writer.write(blocks, int(t_ns[first]), store.serialize_cdr(msg, SAMPLE_BLOCK))
    return path


@pytest.mark.parametrize('field, from_speed', [('velocity', False), ('effort', True)])
def test_blocks_read_back_as_the_joint_states_of_the_same_samples(bag, field, from_speed):
    calls = []
    blocks = read_block_signal(bag, '/sample_blocks', 'crankshaft', field,
                               progress=lambda done, total: calls.append((done, total)),
                               angle_from_speed=from_speed)
    joints = read_joint_signal(bag, '/joint_states', 'crankshaft', field,
                               angle_from_speed=from_speed)
    for got, expected in zip(blocks, joints, strict=True):
        assert got.size == 4000 and np.array_equal(got, expected)
    assert calls[-1] == (63, 63)  # 4000 samples in blocks of 64
    assert all(np.array_equal(a, b) for a, b in zip(
        read_signal(bag, '/sample_blocks', 'crankshaft', field, angle_from_speed=from_speed),
        blocks, strict=True))


def test_the_orders_of_a_recording_of_blocks(bag):
    t, a, x = read_signal(bag, '/sample_blocks', 'crankshaft', 'velocity')
    estimates = track(t, a, x, [1.5, 3.0], 4 * math.pi, 2 * math.pi)
    assert len(estimates) > 20
    for e in estimates:
        for k, amplitude, phase in zip(e.orders, e.amplitudes, e.phases, strict=True):
            assert amplitude == pytest.approx(TRUTH[k][0], rel=0.03)
            assert phase == pytest.approx(TRUTH[k][1], abs=0.05)


@pytest.mark.parametrize('topic, joint, error', [
    ('/nope', 'crankshaft', '--topic: /nope is not in the bag'),
    ('/joint_states', 'crankshaft', '--topic: /joint_states holds sensor_msgs/msg/JointState'),
    ('/sample_blocks', 'flywheel', "--joint: /sample_blocks: no block has the channels "
                                   "'flywheel/velocity'")])
def test_what_a_recording_of_blocks_lacks_is_named(bag, topic, joint, error):
    with pytest.raises(InputError, match=error):
        read_block_signal(bag, topic, joint, 'velocity')
