"""Helpers of the ROS tests: nodes on one executor, spin until a condition, start and stop
kdf processes."""
import contextlib
import os
import signal
import subprocess
import sys
import time

KDF = [sys.executable, '-m', 'kdf_analysis.cli']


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
    return subprocess.Popen(KDF + list(args), env=kdf_env(domain, tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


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
    return subprocess.run(KDF + list(args), env=env, capture_output=True, text=True, timeout=timeout)
