"""Malformed, NaN, infinite, out-of-range and wrong-unit-sized values on every topic the nodes
subscribe to and on every parameter: rejected (a diagnostic for messages, a refused update for
parameters), never a crash, the last safe state kept. The catalogue of what was tried is
printed (pytest -s) and kept in the README."""
import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from harness import executor_with, spin_until
from kdf_analysis.nodes.analysis_node import AnalysisNode
from kdf_control.nodes.control_node import ControlNode
from kdf_control.scheduling.table import build_table, write_table
from kdf_msgs.msg import ActuatorCommand, EngineState, OrderTrack
from kdf_sim.common.units import RPM
from kdf_sim.models.designs import I3_DESIGN
from kdf_sim.nodes.sim_node import SimNode
from kdf_sim.ros.messages import time_msg

NAN, INF = math.nan, math.inf
T = Parameter.Type
BAD_VALUES = {
    T.DOUBLE: [NAN, INF, -INF, -1e30, 1e30, 'text', True],
    T.INTEGER: [-10 ** 12, 10 ** 12, 'text', 1.5],
    T.STRING: ['no-such-value', 3.0, ''],
    T.BOOL: ['yes', 2.0],
    T.DOUBLE_ARRAY: [[NAN], [INF, 1.0], [-1e30], ['a'], []],
    T.STRING_ARRAY: [[3.0], 'text'],
}


def command(e, phase):
    msg = ActuatorCommand(mode=ActuatorCommand.MODE_FIXED, eccentricity=e, phase=phase)
    return msg


def engine_state(speed, load, t_ns):
    msg = EngineState(speed=speed, load=load)
    msg.header.stamp = time_msg(t_ns)
    return msg


def joints(names, position, velocity, t_ns):
    msg = JointState(name=names, position=position, velocity=velocity,
                     effort=[0.0] * len(velocity))
    msg.header.stamp = time_msg(t_ns)
    return msg


def track(orders, amplitudes, phases, speed=200.0):
    return OrderTrack(signal='joint_states/crankshaft/velocity', speed=speed, orders=orders,
                      amplitudes=amplitudes, phases=phases)


MESSAGES = {
    'actuator_command (to sim)': [
        ('eccentricity NaN', command(NAN, 0.0)), ('eccentricity inf', command(INF, 0.0)),
        ('eccentricity negative', command(-0.001, 0.0)),
        ('eccentricity 3 (mm as m)', command(3.0, 0.0)),
        ('phase NaN', command(0.001, NAN)), ('phase 10 rad', command(0.001, 10.0))],
    'engine_state (to controller)': [
        ('speed NaN', engine_state(NAN, 1.0, 1)), ('speed inf', engine_state(INF, 1.0, 2)),
        ('speed negative', engine_state(-10.0, 1.0, 3)),
        ('speed 3000 (rpm as rad/s)', engine_state(3000.0, 1.0, 4)),
        ('load NaN', engine_state(200.0, NAN, 5)),
        ('load 100 (percent)', engine_state(200.0, 100.0, 6)),
        ('load negative', engine_state(200.0, -0.5, 7))],
    'order_tracks (to controller trim)': [
        ('amplitude NaN', track([1.5], [NAN], [0.0])),
        ('speed NaN', track([1.5], [1.0], [0.0], NAN)),
        ('amplitudes shorter than orders', track([3.0, 1.5], [1.0], [0.0])),
        ('no orders', track([], [], []))],
    'joint_states (to analysis)': [
        ('position NaN', joints(['crankshaft'], [NAN], [1.0], 10)),
        ('velocity inf', joints(['crankshaft'], [1.0], [INF], 11)),
        ('joint missing', joints(['flywheel'], [1.0], [1.0], 12)),
        ('arrays shorter than names', joints(['crankshaft'], [], [], 13)),
        ('time going back', joints(['crankshaft'], [2.0], [1.0], 5))],
}


@pytest.fixture
def graph(ros_context, tmp_path):
    # The controller in lookup mode with its trim on, so that order tracks reach the trim.
    table = tmp_path / 'table.yaml'
    write_table(build_table(I3_DESIGN, [2000.0, 3000.0], [0.5, 1.0], points=90, workers=1), table)
    # The sim nearly still (a sample every 10 s of wall time): only the fuzzer's messages count.
    sim = SimNode(context=ros_context,
                  parameter_overrides=[Parameter('real_time_factor', value=1e-4)])
    control = ControlNode(context=ros_context, parameter_overrides=[
        Parameter('mode', value='lookup'), Parameter('table_file', value=str(table)),
        Parameter('trim.enabled', value=True)])
    analysis = AnalysisNode(context=ros_context)
    probe = Node('kdf_test_fuzzer', context=ros_context)
    probe.diagnostics = []
    probe.create_subscription(DiagnosticArray, '/diagnostics', probe.diagnostics.append, 1000)
    probe.topics = {
        'actuator_command (to sim)':
            probe.create_publisher(ActuatorCommand, 'actuator_command', 100),
        'engine_state (to controller)': probe.create_publisher(EngineState, 'engine_state', 100),
        'order_tracks (to controller trim)':
            probe.create_publisher(OrderTrack, 'order_tracks', 100),
        'joint_states (to analysis)': probe.create_publisher(JointState, 'joint_states', 100),
    }
    with executor_with(ros_context, sim, control, analysis, probe) as executor:
        yield executor, {'sim': sim, 'control': control, 'analysis': analysis}, probe


def test_every_malformed_message_and_parameter_is_rejected_without_a_crash(graph):
    executor, nodes, probe = graph
    sim, control, analysis = nodes['sim'], nodes['control'], nodes['analysis']
    assert spin_until(executor, lambda: all(p.get_subscription_count() > 0
                                            for p in probe.topics.values()), 10)
    catalogue = []
    # Messages: each kind on its topic, the node still up and in its last safe state after.
    safe_e = sim.eccentricity.command
    def rejections():
        return (sim.rejected_commands + control.rejected_inputs + control.rejected_tracks
                + analysis.invalid + analysis.skipped)
    for topic, cases in MESSAGES.items():
        for name, msg in cases:
            before, counted = len(probe.diagnostics), rejections()
            probe.topics[topic].publish(msg)
            spin_until(executor, lambda: False, 0.05)
            reported = any(s.level != DiagnosticStatus.OK for d in probe.diagnostics[before:]
                           for s in d.status)
            # A node reports each kind of problem at most once a second: the rest are counted.
            outcome = ('rejected, diagnostic' if reported
                       else 'rejected, counted' if rejections() > counted else 'no effect')
            catalogue.append((topic, name, outcome))
    assert sim.rejected_commands == len(MESSAGES['actuator_command (to sim)'])
    assert sim.eccentricity.command == safe_e  # the last valid command holds
    assert control.rejected_inputs == len(MESSAGES['engine_state (to controller)'])
    assert control.rejected_tracks == 3
    assert analysis.invalid == 2 and analysis.skipped == 2
    for topic, name, outcome in catalogue:
        # A track without orders has nothing to trim; a time going back restarts the tracking.
        if name not in ('no orders', 'time going back'):
            assert outcome.startswith('rejected'), (topic, name)
    # Parameters: every declared one of every node, with every bad value of its type.
    for node_name, node in nodes.items():
        tried = refused = 0
        for name in sorted(node._parameters):
            if name in ('use_sim_time', 'start_type_description_service'):
                continue
            parameter = node.get_parameter(name)
            for bad in BAD_VALUES.get(parameter.type_, []):
                tried += 1
                try:
                    result = node.set_parameters([Parameter(name, value=bad)])[0]
                    accepted = result.successful
                except Exception:  # rclpy refuses some values before the node sees them
                    accepted = False
                if accepted:
                    # Accepted only if it is a valid value after all (the same, or within range).
                    now = node.get_parameter(name).value
                    assert not (isinstance(now, float) and not math.isfinite(now)), (
                        node_name, name, bad)
                    node.set_parameters([parameter])
                else:
                    refused += 1
        catalogue.append((f'parameters of {node_name}', f'{tried} bad values',
                          f'{refused} refused'))
        assert refused == tried, (node_name, tried, refused)
    # Everything still runs: a valid engine state is answered, a valid sample tracked.
    probe.topics['engine_state (to controller)'].publish(engine_state(2000 * RPM, 1.0, 10 ** 9))
    assert spin_until(executor, lambda: control.last_input_ns == 10 ** 9, 5)
    print('\n'.join(f'{a:36} {b:32} {c}' for a, b, c in catalogue))
