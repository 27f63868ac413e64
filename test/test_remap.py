"""Remapping as in any ROS program (``--ros-args -r FROM:=TO``) on kdf processes: node names
and topics, kdf's own and the standard ones at the rig's edge; a remap to a topic of another
type, which ROS leaves silent, is said in one line and a diagnostic."""
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from harness import spin_until, start_kdf, stop
from kdf_msgs.msg import ActuatorCommand, ActuatorState


def collect(node, kind, topic, depth=10000):
    received = []
    node.create_subscription(kind, topic, received.append, depth)
    return received


def test_node_names_and_topics_remap_on_kdf_processes(ros_context, ros_domain, tmp_path):
    rig = ['-r', 'engine_state:=rig/engine_state', '-r', 'actuator_state:=rig/actuator_state',
           '-r', 'actuator_command:=rig/actuator_command']
    processes = {
        'sim': start_kdf(['node', 'sim', '--ros-args', '-r', '__node:=rig_sim',
                          '-r', 'joint_states:=rig/joint_states', *rig,
                          '-p', 'real_time_factor:=1.0'], ros_domain, tmp_path),
        # The controller at the rig's edge: speed from the (remapped) JointState, commands to a
        # forward command controller whose topic is remapped too, and kdf's own.
        'control': start_kdf(['node', 'control', '--ros-args', '-r', '__node:=rig_controller',
                              '-r', 'joint_states:=rig/joint_states', *rig,
                              '-r', 'kdf_actuators/commands:=rig/forward_commands',
                              '-p', 'speed.source:=joint_state', '-p', 'mode:=fixed',
                              '-p', 'fixed.eccentricity:=0.0025',
                              '-p', 'commands.controller:=kdf_actuators'], ros_domain, tmp_path),
        # A controller remapped to a topic of another type: ROS is silent, it is not.
        'wrong': start_kdf(['node', 'control', '--ros-args', '-r', '__node:=wrong_controller',
                            '-r', 'engine_state:=rig/joint_states'], ros_domain, tmp_path),
    }
    listener = Node('kdf_test_listener', context=ros_context)
    executor = EventsExecutor(context=ros_context)
    executor.add_node(listener)
    commands = collect(listener, ActuatorCommand, 'rig/actuator_command')
    forward = collect(listener, Float64MultiArray, 'rig/forward_commands')
    states = collect(listener, ActuatorState, 'rig/actuator_state', 100)
    unmapped = collect(listener, ActuatorCommand, 'actuator_command')
    reports = []
    listener.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: reports.extend(m.status), 1000)
    said = ('/rig/joint_states: its publishers offer sensor_msgs/msg/JointState, this node takes '
            'kdf_msgs/msg/EngineState')
    try:
        assert spin_until(executor, lambda: {'rig_sim', 'rig_controller', 'wrong_controller'}
                          <= set(listener.get_node_names()), timeout=60)
        assert not {'kdf_sim', 'kdf_control'} & set(listener.get_node_names())
        # The loop closes on the remapped topics: the actuators reach the fixed eccentricity.
        assert spin_until(executor, lambda: states and states[-1].eccentricity
                          == pytest.approx(0.0025, rel=1e-3), timeout=60)
        assert commands[-1].mode == ActuatorCommand.MODE_FIXED
        # This listener may lag one topic behind another on a loaded machine: waited for too.
        assert spin_until(executor, lambda: forward and list(forward[-1].data)
                          == pytest.approx([0.0025, 0.0]), timeout=30)
        assert not unmapped
        assert spin_until(executor, lambda: any(
            said in r.message and r.level == DiagnosticStatus.WARN for r in reports), timeout=30)
        assert processes['wrong'].poll() is None  # it keeps running
    finally:
        executor.shutdown()
        listener.destroy_node()
        results = {name: stop(process) for name, process in processes.items()}
    for name, (code, _, err) in results.items():
        assert code == 0 and 'Traceback' not in err, f'{name}: {code} {err}'
    assert results['wrong'][2].count(said) == 1  # one line in its log
