"""The whole graph in one process on one executor: every documented topic flows with
its type and with sim-time stamps that increase."""
import math
from itertools import pairwise

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from harness import executor_with, spin_until
from kdf_analysis.graph.inprocess import TOPICS, Monitor
from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_control.nodes.control_node import ControlNode
from kdf_msgs.msg import ActuatorCommand, ActuatorState, DrivetrainTorques, EngineState, OrderTrack
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.ros.messages import stamp_ns

DOCUMENTED = {
    '/clock': Clock, 'joint_states': JointState, 'engine_state': EngineState,
    'drivetrain_torques': DrivetrainTorques, 'actuator_state': ActuatorState,
    'actuator_command': ActuatorCommand, 'order_tracks': OrderTrack,
    '/diagnostics': DiagnosticArray,
}


class Probe(Monitor):
    """The run monitor, keeping every message as well."""

    def __init__(self, **kwargs):
        self.messages = {topic: [] for topic in TOPICS}
        super().__init__(**kwargs)

    def _on_message(self, topic, msg):
        super()._on_message(topic, msg)
        self.messages[topic].append(msg)


def stamp(msg):
    return stamp_ns(msg.clock if isinstance(msg, Clock) else msg.header.stamp)


@pytest.fixture
def graph(ros_context):
    sim = SimNode(context=ros_context, defaults={'duration': 1.0, 'profile.speed_rpm': [1500.0]})
    control = ControlNode(context=ros_context, parameter_overrides=[
        Parameter('mode', value='fixed'), Parameter('fixed.eccentricity', value=0.002),
        Parameter('fixed.phase', value=0.5)])
    probe = Probe(context=ros_context)
    analysis = AnalysisNode(context=ros_context)
    with executor_with(ros_context, sim, control, analysis, probe) as executor:
        yield executor, sim, probe


def test_every_topic_flows_with_its_type_and_increasing_sim_time(graph):
    executor, sim, probe = graph
    assert TOPICS == DOCUMENTED
    assert spin_until(executor, lambda: sim.finished, timeout=60)
    # Let the last samples through.
    spin_until(executor, lambda: len(probe.messages['actuator_command']) == sim.steps + 1,
               timeout=5)
    for topic, kind in DOCUMENTED.items():
        received = probe.messages[topic]
        assert received, f'nothing on {topic}'
        assert all(type(m) is kind for m in received), topic
        stamps = [stamp(m) for m in received]
        if topic == '/diagnostics':
            assert all(b >= a for a, b in pairwise(stamps)), topic
        else:
            assert all(b > a for a, b in pairwise(stamps)), f'{topic} stamps do not increase'
    # Lockstep at 1 kHz for 1 s: 1001 samples on every sim topic, none lost in-process.
    for topic in ('/clock', 'joint_states', 'engine_state', 'drivetrain_torques',
                  'actuator_state'):
        assert len(probe.messages[topic]) == sim.steps + 1 == 1001, topic
        assert stamp(probe.messages[topic][-1]) == 1_000_000_000
    # Every engine-state sample was answered by a command that names it.
    commands = probe.messages['actuator_command']
    assert ([stamp_ns(c.input_stamp) for c in commands]
            == [stamp(m) for m in probe.messages['engine_state']])
    assert all(c.mode == ActuatorCommand.MODE_FIXED for c in commands)


def test_the_command_moves_the_actuators_and_orders_are_tracked(graph):
    executor, sim, probe = graph
    assert spin_until(executor, lambda: sim.finished, timeout=60)
    spin_until(executor, lambda: False, timeout=0.3)
    state = probe.messages['actuator_state'][-1]
    assert state.eccentricity == pytest.approx(0.002, rel=1e-3)
    assert state.phase == pytest.approx(0.5, rel=1e-3)
    tracks = probe.messages['order_tracks']
    assert len(tracks) >= 10
    for track in tracks:
        assert track.signal == 'joint_states/crankshaft/velocity' and track.unit == 'rad/s'
        assert list(track.orders) == [1.5, 3.0]
        assert track.speed == pytest.approx(1500 * math.pi / 30, rel=0.01)
        assert track.amplitudes[0] > 0 and track.window_angle == pytest.approx(4 * math.pi)


def test_a_bad_command_is_rejected_and_the_sim_keeps_running(graph, ros_context):
    executor, sim, probe = graph
    publisher = probe.create_publisher(ActuatorCommand, 'actuator_command', 10)
    assert spin_until(executor, lambda: sim.steps > 100, timeout=30)
    before = sim.eccentricity.command
    publisher.publish(ActuatorCommand(mode=ActuatorCommand.MODE_FIXED, eccentricity=math.nan))
    publisher.publish(ActuatorCommand(mode=ActuatorCommand.MODE_FIXED, eccentricity=1.0))
    assert spin_until(executor, lambda: sim.rejected_commands >= 2, timeout=10)
    assert math.isfinite(sim.eccentricity.command) and before <= sim.eccentricity.command <= 0.002
    assert spin_until(executor, lambda: any('rejected' in s.message
                                            for d in probe.messages['/diagnostics']
                                            for s in d.status), timeout=10)
    assert spin_until(executor, lambda: sim.finished, timeout=60)


def test_the_operating_point_at_the_control_rate(ros_context):
    # 10 kHz samples with the operating point at 1 kHz: joint states and torques every
    # 0.1 ms, engine state, actuator state and /clock every 1 ms, each answered by a command.
    sim = SimNode(context=ros_context, defaults={'duration': 0.2, 'publish_rate': 10000.0,
                                                 'control_rate': 1000.0})
    probe = Probe(context=ros_context)
    with executor_with(ros_context, sim, ControlNode(context=ros_context), probe) as executor:
        assert spin_until(executor, lambda: sim.finished, timeout=60)
        spin_until(executor, lambda: sim.answered == 201, timeout=5)
    every = {topic: [stamp(m) for m in probe.messages[topic]] for topic in
             ('joint_states', 'drivetrain_torques', 'engine_state', 'actuator_state', '/clock')}
    for topic, period_ns in (('joint_states', 100_000), ('drivetrain_torques', 100_000),
                             ('engine_state', 1_000_000), ('actuator_state', 1_000_000),
                             ('/clock', 1_000_000)):
        assert every[topic] == list(range(0, 200_000_001, period_ns)), topic
    assert sim.published == 2001 and sim.controls == sim.answered == 201
