"""The analysis node keeps tracking through NaN samples, time jumps (a bag loop) and speed
below its threshold, and reports them."""
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from harness import executor_with, spin_until
from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_msgs.msg import OrderTrack
from kdf_sim.ros.messages import time_msg


@pytest.fixture
def graph(ros_context):
    analysis = AnalysisNode(context=ros_context,
                            parameter_overrides=[Parameter('min_speed_rpm', value=500.0)])
    probe = Node('kdf_test_feeder', context=ros_context)
    probe.tracks, probe.diagnostics = [], []
    probe.create_subscription(OrderTrack, 'order_tracks', probe.tracks.append, 1000)
    probe.create_subscription(DiagnosticArray, '/diagnostics', probe.diagnostics.append, 1000)
    probe.joints = probe.create_publisher(JointState, 'joint_states', 1000)
    with executor_with(ros_context, analysis, probe) as executor:
        yield executor, analysis, probe


def feed(executor, probe, t, angle, value):
    for ti, ai, xi in zip(t, angle, value, strict=True):
        msg = JointState(name=['crankshaft'], position=[float(ai)], velocity=[float(xi)],
                         effort=[0.0])
        msg.header.stamp = time_msg(int(round(ti * 1e9)))
        probe.joints.publish(msg)
        executor.spin_once(timeout_sec=0)


def messages(probe):
    return [s.message for d in probe.diagnostics for s in d.status]


def test_nan_samples_time_jumps_and_slow_windows(graph):
    executor, analysis, probe = graph
    t = np.arange(0.0, 0.6, 1e-3)
    speed = 2000 * math.pi / 30
    angle = speed * t
    value = speed + 3.0 * np.cos(1.5 * angle)
    value[100] = math.nan
    feed(executor, probe, t, angle, value)
    assert spin_until(executor, lambda: len(probe.tracks) >= 5, timeout=10)
    assert all(tr.amplitudes[0] == pytest.approx(3.0, rel=0.02) for tr in probe.tracks)
    assert analysis.invalid == 1 and any('NaN' in m for m in messages(probe))
    # A bag loop: the same times again; tracking restarts and goes on.
    before = len(probe.tracks)
    feed(executor, probe, t, angle, value)
    assert spin_until(executor, lambda: len(probe.tracks) > before + 3, timeout=10)
    assert any('jumped back' in m for m in messages(probe))
    spin_until(executor, lambda: False, timeout=0.2)  # the rest of the loop's tracks arrive
    # Slow: 300 rpm is below min_speed_rpm (500): reported, not published.
    slow = 300 * math.pi / 30
    t2 = 2.0 + np.arange(0.0, 1.0, 1e-3)
    before = len(probe.tracks)
    feed(executor, probe, t2, slow * (t2 - 2.0) + 1000.0, slow + np.cos(1.5 * slow * t2))
    assert spin_until(executor, lambda: analysis.slow >= 1, timeout=10)
    spin_until(executor, lambda: False, timeout=0.1)
    assert len(probe.tracks) == before and any('below min_speed_rpm' in m for m in messages(probe))
