"""Standard interfaces at the rig's edge: the controller takes speed and load from a
sensor_msgs/JointState joint and std_msgs/Float64 topics and commands the actuators as a
ros2_control forward command controller takes them (std_msgs/Float64MultiArray on
<controller>/commands, in its joints' order). The loop closed through them, with a node that
stands for the rig's ros2_control stack, reduces the main order as much as through kdf's own
messages."""
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from harness import executor_with, spin_until
from kdf_analysis.graph.runup import reduction_db, settled_curve
from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_control.nodes.control_node import ControlNode
from kdf_control.runtime.edge import (
    PARAMETERS,
    EdgeInputs,
    Problem,
    Sample,
    command_data,
    edge_config,
    type_mismatches,
)
from kdf_control.scheduling.table import build_table, write_table
from kdf_msgs.msg import ActuatorCommand, ActuatorState, EngineState, OrderTrack
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.models.designs import I3_DESIGN
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.ros.messages import stamp_ns

DEFAULTS = {spec.name: spec.default for spec in PARAMETERS}
SECOND = 1_000_000_000


def config(**changes):
    return edge_config({**DEFAULTS, **{k.replace('__', '.'): v for k, v in changes.items()}})


# The pure decisions.
@pytest.mark.parametrize('changes, field', [
    ({'speed__source': 'jointstate'}, 'speed.source'),
    ({'load__source': 'joint_state'}, 'load.source'),
    ({'speed__joint': '  '}, 'speed.joint'),
    ({'commands__controller': 'kdf actuators'}, 'commands.controller'),
    ({'commands__actuator_command': False}, 'commands.controller'),
    ({'commands__joints': ['kdf_eccentricity']}, 'commands.joints'),
    ({'commands__joints': ['kdf_eccentricity', 'kdf_eccentricity']}, 'commands.joints'),
    ({'commands__joints': ['kdf_eccentricity', 'other']}, 'commands.joints'),
    ({'commands__phase_joint': 'kdf_eccentricity',
      'commands__joints': ['kdf_eccentricity', 'kdf_eccentricity']}, 'commands.joints'),
])
def test_a_bad_edge_parameter_is_refused_naming_it(changes, field):
    with pytest.raises(InputError) as error:
        config(**changes)
    assert error.value.field == field


def test_commands_follow_the_forward_controllers_joints():
    plain = config(commands__controller='kdf_actuators')
    assert plain.commands_topic == 'kdf_actuators/commands'
    assert command_data(plain, 0.002, -0.5) == [0.002, -0.5]
    swapped = config(commands__controller='/rig/kdf_actuators',
                     commands__joints=['kdf_phase', 'kdf_eccentricity'])
    assert swapped.commands_topic == '/rig/kdf_actuators/commands'
    assert command_data(swapped, 0.002, -0.5) == [-0.5, 0.002]
    assert config().commands_topic is None and config().takes_engine_state


def test_speed_from_a_joint_and_load_from_its_own_topic():
    inputs = EdgeInputs(config(speed__source='joint_state', load__source='float64'))
    names, velocities = ['flywheel', 'crankshaft'], [200.0, 210.0]
    # No load yet: not answered; said once it lasts a second (the first samples may come
    # before the first load), then once per second of stamps.
    answers = [inputs.on_joint_state(t, names, velocities)
               for t in (0, SECOND // 2, SECOND, SECOND + 1, 2 * SECOND)]
    assert all(isinstance(a, Problem) for a in answers)
    assert [a.due for a in answers] == [False, False, True, False, True]
    assert 'no valid load' in answers[2].text and answers[2].first
    assert inputs.take_load(0.8, 0) is None
    assert inputs.on_joint_state(SECOND, names, velocities) == Sample(SECOND, 210.0, 0.8)
    # A load in percent is rejected, the last valid one holds.
    problem = inputs.take_load(80.0, SECOND)
    assert isinstance(problem, Problem) and '[0, 1]' in problem.text and inputs.load == 0.8
    assert inputs.rejected == 6


def test_a_joint_not_in_the_joint_state_is_rejected_naming_the_joints_it_has():
    inputs = EdgeInputs(config(speed__source='joint_state', speed__joint='crank'))
    inputs.take_load(1.0, 0)
    problem = inputs.on_joint_state(5, ['crankshaft', 'flywheel'], [1.0, 2.0], '/rig/joints')
    assert isinstance(problem, Problem)
    assert problem.text.startswith("/rig/joints rejected: joint 'crank' is not in it")
    assert 'crankshaft, flywheel' in problem.text
    # Reported at most once per second of stamps; again after a time jump back.
    dues = [inputs.on_joint_state(t, ['crankshaft'], [1.0]).due
            for t in (SECOND // 2, SECOND + 5, SECOND + 6, 0)]
    assert dues == [False, True, False, True]
    short = EdgeInputs(config(speed__source='joint_state'))
    short.take_load(1.0, 0)
    assert '0 velocities for 2 joints' in short.on_joint_state(0, ['a', 'crankshaft'], []).text


@pytest.mark.parametrize('speed', [math.nan, math.inf, -1.0, 3000.0])
def test_a_bad_speed_is_rejected_naming_its_topic(speed):
    inputs = EdgeInputs(config(speed__source='float64', load__source='engine_state'))
    assert inputs.on_engine_state(0, 100.0, 0.5) is None  # the load taken, nothing answered
    problem = inputs.on_speed(0, speed, '/rig/speed')
    assert isinstance(problem, Problem) and problem.text.startswith('/rig/speed rejected: speed')
    assert inputs.on_speed(0, 150.0) == Sample(0, 150.0, 0.5)


def test_kdf_engine_state_carries_both_unless_the_load_has_its_own_topic():
    both = EdgeInputs(config())
    assert both.on_engine_state(7, 100.0, 0.4) == Sample(7, 100.0, 0.4)
    own_load = EdgeInputs(config(load__source='float64'))
    assert isinstance(own_load.on_engine_state(7, 100.0, 0.4), Problem)
    own_load.take_load(0.9, 7)
    assert own_load.on_engine_state(8, 100.0, 0.4) == Sample(8, 100.0, 0.9)


def test_the_actuator_joints_of_a_joint_state_for_the_takeover():
    inputs = EdgeInputs(config(speed__source='joint_state'))
    names = ['crankshaft', 'kdf_phase', 'kdf_eccentricity']
    assert inputs.actuator_positions(names, [3.0, 0.25, 0.002]) == (0.002, 0.25)
    assert inputs.actuator_positions(names[:2], [3.0, 0.25]) is None
    assert inputs.actuator_positions(names, [3.0]) is None


def test_a_topic_whose_publishers_offer_another_type_is_named():
    taken = {'/engine_state': 'kdf_msgs/msg/EngineState', '/load': 'std_msgs/msg/Float64'}
    offered = {'/engine_state': ['sensor_msgs/msg/JointState', 'kdf_msgs/msg/EngineState'],
               '/load': ['std_msgs/msg/Float64']}
    lines = type_mismatches(taken, offered)
    assert len(lines) == 1 and lines[0].startswith('/engine_state: its publishers offer '
                                                   'sensor_msgs/msg/JointState')
    assert type_mismatches(taken, {}) == []


# The loop closed through the ros2_control-style interfaces.
class RigStack(Node):
    """Stands for a rig's ros2_control stack whose hardware is the sim: a forward command
    controller (its joints in ``joints`` order) that takes Float64MultiArray commands on
    ``kdf_actuators/commands`` to the sim's actuators, and a joint state broadcaster that
    publishes the sim's joints with the actuators' joints on ``rig/joint_states``, and the load
    as Float64 on ``rig/load``."""

    def __init__(self, context, joints):
        super().__init__('kdf_test_rig_stack', context=context)
        self.joints = joints
        self.commands = []
        self.actuators = (0.0, 0.0)
        self.actuator_pub = self.create_publisher(ActuatorCommand, 'actuator_command', 100)
        self.joint_pub = self.create_publisher(JointState, 'rig/joint_states', 1000)
        self.load_pub = self.create_publisher(Float64, 'rig/load', 1000)
        self.create_subscription(Float64MultiArray, 'kdf_actuators/commands', self._on_command,
                                 1000)
        self.create_subscription(JointState, 'joint_states', self._on_joints, 1000)
        self.create_subscription(ActuatorState, 'actuator_state', self._on_actuators, 1000)
        self.create_subscription(EngineState, 'engine_state',
                                 lambda m: self.load_pub.publish(Float64(data=m.load)), 1000)

    def _on_command(self, msg):
        values = dict(zip(self.joints, msg.data, strict=True))
        self.commands.append(values)
        self.actuator_pub.publish(ActuatorCommand(
            mode=ActuatorCommand.MODE_LOOKUP, eccentricity=values['kdf_eccentricity'],
            phase=values['kdf_phase']))

    def _on_actuators(self, msg):
        self.actuators = (msg.eccentricity, msg.phase)

    def _on_joints(self, msg):
        out = JointState(header=msg.header, name=[*msg.name, 'kdf_eccentricity', 'kdf_phase'])
        out.position = [*msg.position, *self.actuators]
        out.velocity = [*msg.velocity, 0.0, 0.0]
        out.effort = [*msg.effort, 0.0, 0.0]
        self.joint_pub.publish(out)


SCENARIO = {'profile.time': [0.0, 0.4, 1.6], 'profile.speed_rpm': [2200.0, 2200.0, 2800.0],
            'profile.load': [1.0, 1.0, 1.0], 'duration': 1.6}
SETTLE = 0.6  # s: the actuators have reached the table's e (0.25 s at the rate limit)
EDGE = [Parameter('speed.source', value='joint_state'), Parameter('load.source', value='float64'),
        Parameter('commands.actuator_command', value=False),
        Parameter('commands.controller', value='kdf_actuators'),
        Parameter('commands.joints', value=['kdf_phase', 'kdf_eccentricity'])]
REMAPS = ['--ros-args', '-r', 'joint_states:=rig/joint_states', '-r', 'load:=rig/load']


@pytest.fixture(scope='module')
def table(tmp_path_factory):
    path = tmp_path_factory.mktemp('table') / 'table.yaml'
    write_table(build_table(I3_DESIGN, [1800.0, 2400.0, 3000.0, 3200.0], [0.5, 1.0], points=90,
                            workers=1), path)
    return path


def run_up(context, mode, table, edge=False):
    """The curve of the main order over speed (after SETTLE) of one run-up, the rig stack (or
    None) and the sim."""
    sim = SimNode(context=context, defaults=SCENARIO)
    control_parameters = [Parameter('mode', value=mode)]
    if mode == 'lookup':
        control_parameters.append(Parameter('table_file', value=str(table)))
    extra = {'cli_args': REMAPS} if edge else {}
    control = ControlNode(context=context,
                          parameter_overrides=control_parameters + (EDGE if edge else []), **extra)
    probe = Node('kdf_test_probe', context=context)
    tracks = []
    probe.create_subscription(OrderTrack, 'order_tracks', tracks.append, 1000)
    nodes = [sim, control, AnalysisNode(context=context), probe]
    stack = RigStack(context, ['kdf_phase', 'kdf_eccentricity']) if edge else None
    with executor_with(context, *nodes, *([stack] if stack else [])) as executor:
        assert spin_until(executor, lambda: sim.finished, timeout=120)
        spin_until(executor, lambda: False, timeout=0.3)
    run = {'track_time_s': [stamp_ns(t.header.stamp) * 1e-9 for t in tracks],
           'speed_rpm': [t.speed / RPM for t in tracks],
           'crank_main_order_rpm': [t.amplitudes[0] / RPM for t in tracks]}
    return settled_curve(run, SETTLE), stack, sim


def test_the_loop_closed_through_ros2_control_interfaces_reduces_as_through_kdfs(ros_context,
                                                                               table):
    off, _, _ = run_up(ros_context, 'off', table)
    own, _, _ = run_up(ros_context, 'lookup', table)
    edge, stack, sim = run_up(ros_context, 'lookup', table, edge=True)
    band = (2300.0, 2750.0)
    reductions = reduction_db(own, off, band), reduction_db(edge, off, band)
    assert reductions[0] > 15.0, reductions
    assert reductions[1] == pytest.approx(reductions[0], abs=1.0), reductions
    # Every sample was answered through the forward command controller, in its joints' order.
    assert len(stack.commands) >= 0.99 * sim.published
    assert all(0.0 <= c['kdf_eccentricity'] <= 0.003 for c in stack.commands)
    assert np.mean([c['kdf_eccentricity'] for c in stack.commands[-100:]]) > 5e-4
    assert sim.commands_received == len(stack.commands) and sim.rejected_commands == 0


class RigJoints(Node):
    """A rig's joint state broadcaster and load signal, every 2 ms of wall time: the joints
    named ``names`` (the crankshaft at 2000 rpm), the load 1.0."""

    def __init__(self, context):
        super().__init__('kdf_test_rig_joints', context=context)
        self.names = ['crankshaft']
        joints = self.create_publisher(JointState, 'joint_states', 100)
        load = self.create_publisher(Float64, 'load', 100)

        def publish():
            msg = JointState(name=list(self.names), velocity=[2000 * RPM] * len(self.names))
            msg.header.stamp = self.get_clock().now().to_msg()
            load.publish(Float64(data=1.0))
            joints.publish(msg)
        self.create_timer(0.002, publish)


def test_a_joint_not_in_the_joint_state_a_diagnostic_and_the_safe_state(ros_context):
    # A rig without /clock: the controller on its own time (use_sim_time false, as for a rig).
    control = ControlNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=False), Parameter('mode', value='fixed'),
        Parameter('fixed.eccentricity', value=0.002),
        Parameter('speed.source', value='joint_state'), Parameter('load.source', value='float64')])
    rig = RigJoints(ros_context)
    probe = Node('kdf_test_probe', context=ros_context)
    commands, reports = [], []
    probe.create_subscription(ActuatorCommand, 'actuator_command', commands.append, 10000)
    probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: reports.extend(m.status),
                              1000)
    with executor_with(ros_context, control, rig, probe) as executor:
        assert spin_until(executor, lambda: commands and commands[-1].mode
                          == ActuatorCommand.MODE_FIXED and commands[-1].eccentricity
                          == pytest.approx(0.002), timeout=30)
        rig.names = ['flywheel', 'gearbox_input']  # the crankshaft gone from the joint states
        # No valid input: the watchdog ramps the mechanism to its safe state, e = 0.
        assert spin_until(executor, lambda: commands[-1].mode == ActuatorCommand.MODE_FALLBACK
                          and commands[-1].eccentricity == 0.0, timeout=30)
        missing = [r for r in reports if "joint 'crankshaft' is not in it" in r.message]
        assert missing and missing[0].level == DiagnosticStatus.ERROR
        assert "(its joints: 'flywheel, gearbox_input')" in missing[0].message
        assert len(missing) <= 2  # at most one a second, not one a sample
        # The node kept running: the joint back, and it answers again.
        rig.names = ['flywheel', 'crankshaft']
        assert spin_until(executor, lambda: commands[-1].mode == ActuatorCommand.MODE_FIXED,
                          timeout=30)
