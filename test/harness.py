"""Helpers of the ROS tests: nodes on one executor, spin until a condition, start and stop
kdf processes."""
import contextlib
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np

KDF = [sys.executable, '-m', 'kdf_analysis.app']


@contextlib.contextmanager
def executor_with(context, *nodes):
    """An events executor spinning ``nodes`` in ``context``; shut down and the nodes
    destroyed on leaving."""
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        yield executor
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()


def spin_until(executor, predicate, timeout):
    """Spins ``executor`` until ``predicate()`` is true; False if ``timeout`` (s of wall
    time) passes first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.01)
    return predicate()


def kdf_env(domain, tmp_path):
    """Environment for a kdf subprocess on ``domain``."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(tmp_path / 'ros_log'), PYTHONUNBUFFERED='1')
    return env


def start_kdf(args, domain, tmp_path):
    """Starts ``kdf ARGS`` as a process of its own (its own process group)."""
    return subprocess.Popen(KDF + list(args), env=kdf_env(domain, tmp_path),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def stop(process, sig=signal.SIGINT, timeout=20.0):
    """Sends ``sig`` and returns (exit code, stdout, stderr)."""
    if process.poll() is None:
        process.send_signal(sig)
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        out, err = process.communicate()
        return None, out, err
    return process.returncode, out, err


def run_kdf(args, domain=None, tmp_path=None, timeout=300):
    """Runs ``kdf ARGS`` to completion: CompletedProcess with text output."""
    env = kdf_env(domain, tmp_path) if domain is not None else dict(os.environ)
    return subprocess.run(KDF + list(args), env=env, capture_output=True, text=True,
                          timeout=timeout)


# order: (amplitude rad/s, phase rad) of write_bag's signal
TRUTH = {1.5: (2.0, 0.4), 3.0: (0.7, -2.0)}


def write_bag(path, storage, wrap=None, seconds=3.0, rate=2000.0):
    """A run-up 1200 -> 2400 rpm; crankshaft velocity with orders 1.5 and 3 of known amplitude
    and phase (against the angle from the cycle start); a second joint without them."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    JointState = store.types['sensor_msgs/msg/JointState']
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    t = np.arange(0.0, seconds, 1.0 / rate)
    w0, w1 = 1200 * math.pi / 30, 2400 * math.pi / 30
    angle = w0 * t + 0.5 * (w1 - w0) / seconds * t ** 2
    speed = w0 + (w1 - w0) / seconds * t
    value = speed + sum(a * np.cos(k * angle + p) for k, (a, p) in TRUTH.items())
    position = np.mod(angle, wrap) if wrap else angle
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connection = writer.add_connection('/joint_states', JointState.__msgtype__,
                                           typestore=store)
        for ti, pos, vel in zip(t, position, value, strict=True):
            ns = int(round(ti * 1e9)) + 1
            stamp = Time(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)
            msg = JointState(header=Header(stamp=stamp, frame_id=''),
                             name=['crankshaft', 'gearbox_input'], position=np.array([pos, pos]),
                             velocity=np.array([vel, speed[0]]), effort=np.array([0.0, 0.0]))
            writer.write(connection, ns, store.serialize_cdr(msg, JointState.__msgtype__))
    return path
