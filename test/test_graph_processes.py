"""The graph across separate processes, each node started as `kdf node X`, and each
node's clean stop on SIGINT and SIGTERM."""
import contextlib
import signal
from itertools import pairwise

import pytest
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from harness import spin_until, start_kdf, stop
from kdf_analysis.graph.inprocess import TOPICS
from kdf_msgs.msg import ActuatorCommand


class Listener(Node):
    def __init__(self, context, topics=tuple(TOPICS)):
        super().__init__('kdf_test_listener', context=context)
        self.messages = {topic: [] for topic in TOPICS}
        for topic in topics:
            self.create_subscription(TOPICS[topic], topic,
                                     lambda m, topic=topic: self.messages[topic].append(m), 10000)


def stamp(msg, field='header'):
    """Integer ns of a message's header stamp (or of its ``input_stamp``)."""
    t = msg.input_stamp if field == 'input_stamp' else msg.header.stamp
    return t.sec * 1_000_000_000 + t.nanosec


def assert_clean_exit(result, name):
    code, out, err = result
    assert code == 0, f'{name} exited with {code}: {err}'
    assert 'Traceback' not in err and 'Traceback' not in out, err


@contextlib.contextmanager
def listening(context, processes, topics=tuple(TOPICS)):
    """(executor, the listener's messages by topic) beside the ``processes`` (a dict, whose
    entries a test may replace); at the end each process is stopped and must exit cleanly."""
    executor = EventsExecutor(context=context)
    listener = Listener(context, topics)
    executor.add_node(listener)
    try:
        yield executor, listener.messages
    finally:
        executor.shutdown()
        listener.destroy_node()
        results = {name: stop(p) for name, p in processes.items()}
    for name, result in results.items():
        assert_clean_exit(result, name)


def test_three_processes_exchange_every_topic(ros_context, ros_domain, tmp_path):
    processes = {
        'sim': start_kdf(['node', 'sim', '--ros-args', '-p', 'real_time_factor:=2.0'], ros_domain,
                         tmp_path),
        'control': start_kdf(['node', 'control', '--ros-args', '-p', 'mode:=fixed',
                              '-p', 'fixed.eccentricity:=0.0025'], ros_domain, tmp_path),
        'analysis': start_kdf(['node', 'analysis'], ros_domain, tmp_path),
    }
    with listening(ros_context, processes) as (executor, messages):
        assert spin_until(executor, lambda: all(messages[t] for t in TOPICS), timeout=60), \
            {t: len(m) for t, m in messages.items()}
        # The command ramps at the controller's rate limit to the fixed value.
        assert spin_until(executor, lambda: messages['actuator_command'][-1].eccentricity
                          == pytest.approx(0.0025), timeout=30)
        assert messages['actuator_command'][-1].mode == ActuatorCommand.MODE_FIXED
        assert spin_until(executor, lambda: messages['actuator_state'][-1].eccentricity
                          == pytest.approx(0.0025, rel=1e-3), timeout=30)
        stamps = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                  for m in messages['joint_states']]
        assert all(b > a for a, b in pairwise(stamps))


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


def test_a_sim_killed_and_restarted_the_controller_falls_back_and_resumes(ros_context, ros_domain,
                                                                          tmp_path):
    # SIGKILL of the sim mid-run: controller and analysis keep running, the controller falls
    # back to e = 0 while its input is stale; a new sim starts at time 0 (time jumps back):
    # both follow it, the controller answering its samples again.
    sim_args = ['node', 'sim', '--ros-args', '-p', 'real_time_factor:=1.0']
    processes = {
        'control': start_kdf(['node', 'control', '--ros-args', '-p', 'mode:=fixed',
                              '-p', 'fixed.eccentricity:=0.0025'], ros_domain, tmp_path),
        'analysis': start_kdf(['node', 'analysis'], ros_domain, tmp_path),
        'sim': start_kdf(sim_args, ros_domain, tmp_path)}
    topics = ('actuator_command', 'order_tracks')
    with listening(ros_context, processes, topics) as (executor, messages):
        commands, tracks = messages['actuator_command'], messages['order_tracks']
        # Long enough that the new sim's first tracks come earlier in sim time than the last
        # old one.
        assert spin_until(executor, lambda: commands
                          and commands[-1].mode == ActuatorCommand.MODE_FIXED
                          and commands[-1].eccentricity == pytest.approx(0.0025) and tracks
                          and stamp(tracks[-1]) > 3e9, timeout=60)
        processes['sim'].send_signal(signal.SIGKILL)
        processes['sim'].wait(timeout=20)
        assert spin_until(executor, lambda: commands[-1].mode == ActuatorCommand.MODE_FALLBACK
                          and commands[-1].eccentricity == 0.0, timeout=10)
        assert processes['control'].poll() is None and processes['analysis'].poll() is None
        tracks_before = len(tracks)
        last_stamp = stamp(tracks[-1])
        restarted_at = len(commands)
        processes['sim'] = start_kdf(sim_args, ros_domain, tmp_path)
        assert spin_until(executor, lambda: commands[-1].mode == ActuatorCommand.MODE_FIXED
                          and commands[-1].eccentricity == pytest.approx(0.0025), timeout=60)
        answered = [c for c in commands[restarted_at:] if c.mode == ActuatorCommand.MODE_FIXED]
        assert answered and stamp(answered[0], 'input_stamp') < last_stamp
        # The analysis follows the new sim back in time (its tracks start near 0 s again).
        assert spin_until(executor, lambda: sum(stamp(t) < 3e9 for t in tracks[tracks_before:])
                          > 2, timeout=30)


# One rerun: beside the other worker's tests, the restarted controller was not answered within
# 90 s once in three whole-suite runs (never in runs of this test alone); the message says how far
# it got.
@pytest.mark.flaky(reruns=1)
@pytest.mark.parametrize('name', ['control', 'analysis'])
def test_a_node_killed_and_restarted_the_others_keep_running(name, ros_context, ros_domain,
                                                             tmp_path):
    # SIGKILL of the controller: the sim keeps stepping and its actuators hold the last valid
    # command; of the analysis: the controller keeps answering every sample. Restarted, the
    # node takes up its work again (the controller from where the actuators stand).
    args = {'sim': ['node', 'sim', '--ros-args', '-p', 'real_time_factor:=1.0'],
            'control': ['node', 'control', '--ros-args', '-p', 'mode:=fixed',
                        '-p', 'fixed.eccentricity:=0.0025'],
            'analysis': ['node', 'analysis']}
    processes = {key: start_kdf(value, ros_domain, tmp_path) for key, value in args.items()}
    # Not the 1 kHz joint states, torques and clock: a listener spinning once per message lags
    # behind those (measured: by seconds, on 2 cores beside the graph).
    topics = ('actuator_command', 'actuator_state', 'order_tracks')
    with listening(ros_context, processes, topics) as (executor, messages):
        commands, tracks = messages['actuator_command'], messages['order_tracks']
        states = messages['actuator_state']
        assert spin_until(executor, lambda: commands and states
                          and states[-1].eccentricity == pytest.approx(0.0025, rel=1e-3)
                          and len(tracks) > 2, timeout=60)
        processes[name].send_signal(signal.SIGKILL)
        processes[name].wait(timeout=20)
        # Judged by sim-time stamps, not by counts or wall time: this listener may lag the graph
        # by a while (on a loaded machine 2.5 s of wall time showed only 1.2 s of sim time), so
        # it listens until it has seen 2.5 s of sim time pass since the killed node's last output
        # (CI: 1.3 s of sim time in 20 s of wall time; it returns as soon as it has seen them).
        # Nothing comes from the killed node any more: its last output is known once (the
        # predicate runs after every message: a scan of every command each time was quadratic
        # and made this listener itself the one that lagged).
        last_output = (max(stamp(c, 'input_stamp') for c in commands) if name == 'control'
                       else stamp(tracks[-1]))
        spin_until(executor, lambda: stamp(states[-1]) - last_output > 2.5e9, timeout=90)
        assert all(p.poll() is None for key, p in processes.items() if key != name)
        last_sample = stamp(states[-1])
        if name == 'control':
            last_answered = max(stamp(c, 'input_stamp') for c in commands)
            # The sim ran on (about 2.5 s at 1x) and nothing answered it; its actuators held.
            assert last_sample - last_answered > 1.5e9
            held = [s for s in states if stamp(s) > last_answered + 1e8]
            assert held and all(s.eccentricity == pytest.approx(0.0025, rel=1e-3) for s in held)
        else:
            last_track = stamp(tracks[-1])
            assert last_sample - last_track > 1.5e9
            fresh = [c for c in commands if stamp(c, 'input_stamp') > last_track + 1e8]
            assert len(fresh) > 1000 and all(c.mode == ActuatorCommand.MODE_FIXED for c in fresh)
        processes[name] = start_kdf(args[name], ros_domain, tmp_path)
        if name == 'control':
            # 500 samples after the last one seen answered (waited for by the count of new
            # commands, cheap after every message; then checked once by their stamps).
            before = len(commands)
            assert spin_until(executor, lambda: len(commands) - before > 500
                              and commands[-1].mode == ActuatorCommand.MODE_FIXED, timeout=90), \
                (f'{len(commands) - before} commands since the restart, the last '
                 f'{commands[-1] if commands else None}; samples at '
                 f'{stamp(states[-1]) * 1e-9:.3f} s, before {last_sample * 1e-9:.3f} s')
            assert sum(stamp(c, 'input_stamp') > last_sample for c in commands) > 500
            # It took over from where the actuators stood: no dip of the eccentricity (from
            # e = 0 it would take 0.25 s at the rate limit to come back).
            assert min(s.eccentricity for s in states if stamp(s) > last_sample) > 0.0024
            assert commands[-1].eccentricity == pytest.approx(0.0025)
        else:
            # A restarted process can take long to be discovered (measured: 0.1-3.7 s, once
            # over 60 s).
            assert spin_until(executor, lambda: sum(stamp(t) > last_sample for t in tracks[-10:])
                              > 2, timeout=120), \
                (f'{len(tracks)} tracks, the last at {stamp(tracks[-1]) * 1e-9:.3f} s, '
                 f'samples at {stamp(states[-1]) * 1e-9:.3f} s')
