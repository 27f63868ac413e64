"""Blocks of samples in the graph: the sim at 10 kHz with the operating point at 1 kHz, its
samples in blocks beside joint_states decimated to 1 kHz, the analysis node on the blocks;
and the analysis node on blocks it is fed."""
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from harness import TRUTH, executor_with, spin_until
from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_analysis.orders.joints import Unwrap
from kdf_analysis.orders.tracker import track
from kdf_control.nodes.control_node import ControlNode
from kdf_msgs.msg import DrivetrainTorques, EngineState, OrderTrack, SampleBlock
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.ros.messages import stamp_ns, time_msg

PERIOD_NS = 100_000  # 10 kHz
TOPICS = {'sample_blocks': SampleBlock, 'joint_states': JointState,
          'drivetrain_torques': DrivetrainTorques, 'engine_state': EngineState,
          'order_tracks': OrderTrack, '/diagnostics': DiagnosticArray}


def probe_node(context):
    probe = Node('kdf_test_probe', context=context)
    probe.got = {topic: [] for topic in TOPICS}
    for topic, kind in TOPICS.items():
        probe.create_subscription(kind, topic, probe.got[topic].append, 10000)
    return probe


@pytest.fixture
def run(ros_context):
    """0.6 s of sim time at 2000 rpm, every topic and the analysis node's tracks received."""
    sim = SimNode(context=ros_context, defaults={
        'duration': 0.6, 'publish_rate': 10000.0, 'control_rate': 1000.0,
        'joint_states_rate': 1000.0, 'block_rate': 200.0})
    analysis = AnalysisNode(context=ros_context,
                            parameter_overrides=[Parameter('input', value='sample_blocks')])
    probe = probe_node(ros_context)
    with executor_with(ros_context, sim, ControlNode(context=ros_context), analysis,
                       probe) as executor:
        assert spin_until(executor, lambda: sim.finished, timeout=120)
        assert spin_until(executor, lambda: analysis.received == sim.published == 6001
                          and sim.answered == sim.controls
                          and sum(b.count for b in probe.got['sample_blocks']) == 6001
                          and len(probe.got['order_tracks']) == analysis.tracks, timeout=20)
    return sim, analysis, probe.got


def test_blocks_hold_every_sample_joint_states_every_tenth_and_the_tracks_are_offline(run):
    sim, analysis, got = run
    blocks = got['sample_blocks']
    assert [b.first_index for b in blocks] == list(range(0, 6001, 50))
    assert [b.count for b in blocks] == [50] * 120 + [1]  # the last one flushed at the end
    assert all(stamp_ns(b.header.stamp) == b.first_index * PERIOD_NS for b in blocks)
    assert blocks[0].sample_period == 1e-4 and list(blocks[0].units) == [
        'rad'] * 3 + ['rad/s'] * 3 + ['N m'] * 4 + ['N']
    samples = np.concatenate([np.asarray(b.samples).reshape(11, b.count) for b in blocks],
                             axis=1)
    channels = list(blocks[0].channels)
    assert channels[:3] == ['crankshaft/position', 'flywheel/position',
                            'gearbox_input/position']
    # Decimated: every 10th sample, the very values of the block.
    joints, torques = got['joint_states'], got['drivetrain_torques']
    assert [stamp_ns(m.header.stamp) for m in joints] == list(range(0, 600_000_001, 1_000_000))
    assert len(torques) == len(joints) == sim.on_topics == 601
    every = samples[:, ::10]
    assert np.array_equal(np.array([list(m.position) + list(m.velocity) + list(m.effort)
                                    for m in joints]).T, every[:9])
    assert np.array_equal([m.load_torque for m in torques], every[9])
    assert np.array_equal([m.rod_force for m in torques], every[10])
    assert np.array_equal([m.engine_torque for m in torques], every[6])
    # The loop at its own rate: an engine state per ms, each answered.
    engine = got['engine_state']
    assert [stamp_ns(m.header.stamp) for m in engine] == list(range(0, 600_000_001, 1_000_000))
    assert np.array_equal([m.speed for m in engine], every[3])
    assert sim.controls == sim.answered == 601 and analysis.lost == 0
    # The analysis node's live tracks of the blocks: the offline tracks of their samples.
    t_ns = np.concatenate([stamp_ns(b.header.stamp) + PERIOD_NS * np.arange(b.count)
                           for b in blocks])
    rows = [np.asarray(b.samples).reshape(11, b.count) for b in blocks]
    angle, value = (np.concatenate([r[i] for r in rows]) for i in (0, 3))
    unwrap = Unwrap()
    offline = track(t_ns * 1e-9, [unwrap.unwrap(a) for a in angle.tolist()], value,
                    [1.5, 3.0], 4 * math.pi, 2 * math.pi)
    live = got['order_tracks']
    assert len(live) == len(offline) == analysis.tracks >= 15
    for tr, e in zip(live, offline, strict=True):
        assert tr.signal == 'joint_states/crankshaft/velocity' and tr.unit == 'rad/s'
        assert (list(tr.amplitudes), list(tr.phases), tr.speed, tr.overall_level) == (
            e.amplitudes.tolist(), e.phases.tolist(), e.speed, e.overall_level)
        assert stamp_ns(tr.header.stamp) == round(e.time * 1e9)


def block(first, t0_ns, count, position, velocity, channels=None):
    channels = channels or ['crankshaft/position', 'crankshaft/velocity']
    msg = SampleBlock(first_index=first, sample_period=1e-3, count=count,
                      channels=channels, units=['rad', 'rad/s'][:len(channels)],
                      samples=np.concatenate([position, velocity][:len(channels)]).tolist())
    msg.header.stamp = time_msg(t0_ns)
    return msg


def test_the_analysis_node_tracks_blocks_and_reports_what_it_skips(ros_context):
    analysis = AnalysisNode(context=ros_context,
                            parameter_overrides=[Parameter('input', value='sample_blocks')])
    probe = probe_node(ros_context)
    publisher = probe.create_publisher(SampleBlock, 'sample_blocks', 1000)
    speed = 2000 * math.pi / 30
    t = np.arange(0.0, 1.2, 1e-3)
    angle = speed * t
    value = speed + sum(a * np.cos(k * angle + p) for k, (a, p) in TRUTH.items())
    value[137] = math.nan
    with executor_with(ros_context, analysis, probe) as executor:
        assert spin_until(executor, lambda: publisher.get_subscription_count() > 0, timeout=10)
        for first in range(0, 1200, 100):
            if first == 500:  # lost on the way: the next block shows the gap
                continue
            part = slice(first, first + 100)
            publisher.publish(block(first, first * 1_000_000, 100, angle[part], value[part]))
        publisher.publish(block(1200, 1_200_000_000, 3, angle[:3], value[:3],
                                ['crankshaft/effort']))
        bad = block(1200, 1_200_000_000, 3, angle[:3], value[:3])
        bad.count = 4
        publisher.publish(bad)
        assert spin_until(executor, lambda: analysis.received == 1107, timeout=20)
        spin_until(executor, lambda: False, timeout=0.3)
    assert analysis.lost == 100 and analysis.invalid == 1 and analysis.skipped == 7
    tracks = probe.got['order_tracks']
    assert len(tracks) >= 20 and len(tracks) == analysis.tracks
    for tr in tracks:
        assert tr.amplitudes[0] == pytest.approx(TRUTH[1.5][0], rel=0.02)
        assert tr.amplitudes[1] == pytest.approx(TRUTH[3.0][0], rel=0.05)
    messages = [s.message for d in probe.got['/diagnostics'] for s in d.status]
    assert any('block skipped' in m for m in messages)
    assert any('NaN' in m for m in messages)


def test_a_sim_waiting_for_subscribers_counts_those_of_the_blocks(ros_context):
    # The analysis takes only blocks: the sim starts on its subscription and the controller's.
    sim = SimNode(context=ros_context, defaults={'duration': 0.05, 'publish_rate': 10000.0,
                                                 'control_rate': 1000.0,
                                                 'wait_subscribers': 1.0})
    analysis = AnalysisNode(context=ros_context,
                            parameter_overrides=[Parameter('input', value='sample_blocks')])
    with executor_with(ros_context, sim, ControlNode(context=ros_context),
                       analysis) as executor:
        assert spin_until(executor, lambda: sim.finished, timeout=60)
        assert spin_until(executor, lambda: analysis.received == sim.published == 501,
                          timeout=10)
        assert sim.joint_pub.get_subscription_count() == 0, 'nothing takes joint_states'
