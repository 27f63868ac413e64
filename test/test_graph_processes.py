"""The graph across separate processes, each node started as `kdf node X`, and each
node's clean stop on SIGINT and SIGTERM."""
import signal

import pytest
from harness import spin_until, start_kdf, stop
from kdf_analysis.graph import TOPICS
from kdf_msgs.msg import ActuatorCommand
from rclpy.experimental import EventsExecutor
from rclpy.node import Node


class Listener(Node):
    def __init__(self, context):
        super().__init__('kdf_test_listener', context=context)
        self.messages = {topic: [] for topic in TOPICS}
        for topic, kind in TOPICS.items():
            self.create_subscription(kind, topic, lambda m, topic=topic: self.messages[topic].append(m), 1000)


def assert_clean_exit(result, name):
    code, out, err = result
    assert code == 0, f'{name} exited with {code}: {err}'
    assert 'Traceback' not in err and 'Traceback' not in out, err


def test_three_processes_exchange_every_topic(ros_context, ros_domain, tmp_path):
    processes = {
        'sim': start_kdf(['node', 'sim', '--ros-args', '-p', 'real_time_factor:=2.0'], ros_domain, tmp_path),
        'control': start_kdf(['node', 'control', '--ros-args', '-p', 'mode:=fixed',
                              '-p', 'fixed.eccentricity:=0.0025'], ros_domain, tmp_path),
        'analysis': start_kdf(['node', 'analysis'], ros_domain, tmp_path),
    }
    executor = EventsExecutor(context=ros_context)
    listener = Listener(ros_context)
    executor.add_node(listener)
    try:
        def all_topics():
            return all(listener.messages[t] for t in TOPICS)
        assert spin_until(executor, all_topics, timeout=60), \
            {t: len(m) for t, m in listener.messages.items()}
        # The command ramps at the controller's rate limit to the fixed value.
        assert spin_until(executor, lambda: listener.messages['actuator_command'][-1].eccentricity
                          == pytest.approx(0.0025), timeout=30)
        assert listener.messages['actuator_command'][-1].mode == ActuatorCommand.MODE_FIXED
        assert spin_until(executor, lambda: listener.messages['actuator_state'][-1].eccentricity
                          == pytest.approx(0.0025, rel=1e-3), timeout=30)
        stamps = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for m in listener.messages['joint_states']]
        assert all(b > a for a, b in zip(stamps, stamps[1:]))
    finally:
        executor.shutdown()
        listener.destroy_node()
        results = {name: stop(p) for name, p in processes.items()}
    for name, result in results.items():
        assert_clean_exit(result, name)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('name', ['sim', 'control', 'analysis'])
def test_a_node_stops_cleanly_on_a_signal(name, sig, ros_context, ros_domain, tmp_path):
    process = start_kdf(['node', name], ros_domain, tmp_path)
    executor = EventsExecutor(context=ros_context)
    observer = Node('kdf_test_observer', context=ros_context)
    executor.add_node(observer)
    try:
        assert spin_until(executor, lambda: f'kdf_{name}' in observer.get_node_names(), timeout=30)
    finally:
        executor.shutdown()
        observer.destroy_node()
        result = stop(process, sig)
    assert_clean_exit(result, name)


def test_a_finite_sim_exits_by_itself(ros_domain, tmp_path):
    process = start_kdf(['node', 'sim', '--ros-args', '-p', 'duration:=0.5'], ros_domain, tmp_path)
    code, (_, err) = process.wait(timeout=60), process.communicate()
    assert code == 0, err


def test_a_sim_killed_and_restarted_the_controller_falls_back_and_resumes(ros_context, ros_domain, tmp_path):
    # SIGKILL of the sim mid-run: controller and analysis keep running, the controller falls
    # back to e = 0 while its input is stale; a new sim starts at time 0 (time jumps back):
    # both follow it, the controller answering its samples again.
    sim_args = ['node', 'sim', '--ros-args', '-p', 'real_time_factor:=1.0']
    control = start_kdf(['node', 'control', '--ros-args', '-p', 'mode:=fixed', '-p', 'fixed.eccentricity:=0.0025'],
                        ros_domain, tmp_path)
    analysis = start_kdf(['node', 'analysis'], ros_domain, tmp_path)
    sim = start_kdf(sim_args, ros_domain, tmp_path)
    executor = EventsExecutor(context=ros_context)
    listener = Listener(ros_context)
    executor.add_node(listener)
    commands, tracks = listener.messages['actuator_command'], listener.messages['order_tracks']
    try:
        def stamp(msg):
            return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        # Long enough that the new sim's first tracks come earlier in sim time than the last old one.
        assert spin_until(executor, lambda: commands and commands[-1].mode == ActuatorCommand.MODE_FIXED
                          and commands[-1].eccentricity == pytest.approx(0.0025) and tracks
                          and stamp(tracks[-1]) > 3.0, timeout=60)
        sim.send_signal(signal.SIGKILL)
        sim.wait(timeout=20)
        assert spin_until(executor, lambda: commands[-1].mode == ActuatorCommand.MODE_FALLBACK
                          and commands[-1].eccentricity == 0.0, timeout=10)
        assert control.poll() is None and analysis.poll() is None
        tracks_before = len(tracks)
        last_stamp = stamp(tracks[-1])
        restarted_at = len(commands)
        sim = start_kdf(sim_args, ros_domain, tmp_path)
        assert spin_until(executor, lambda: commands[-1].mode == ActuatorCommand.MODE_FIXED
                          and commands[-1].eccentricity == pytest.approx(0.0025), timeout=60)
        answered = [c for c in commands[restarted_at:] if c.mode == ActuatorCommand.MODE_FIXED]
        assert answered and answered[0].input_stamp.sec * 1e9 + answered[0].input_stamp.nanosec < last_stamp * 1e9
        assert spin_until(executor, lambda: len(tracks) > tracks_before + 2, timeout=30)
        restarted = tracks[tracks_before:]
        assert stamp(restarted[0]) < last_stamp
    finally:
        executor.shutdown()
        listener.destroy_node()
        results = {name: stop(p) for name, p in (('sim', sim), ('control', control), ('analysis', analysis))}
    for name, result in results.items():
        assert_clean_exit(result, name)
