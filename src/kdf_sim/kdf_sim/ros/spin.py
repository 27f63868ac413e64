"""The main loop of every kdf process: one events executor, shut down cleanly on Ctrl-C
and SIGTERM, with the exit code of a node that refused its parameters."""
import signal
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from kdf_sim.common.validation import InputError
from kdf_sim.ros.parameters import check_overrides

DRAIN_TIME = 0.3  # s of wall time for messages in flight after the end


SLICE = 0.02  # s of wall time between the loop's looks at its flags (stop, done, progress)
LONG_SPIN = 3600.0  # s: one executor call spins this long at most; a longer run makes another


class Loop:
    """Runs an events executor until ``done(nodes)`` holds, then DRAIN_TIME more for the
    messages in flight, or until ``stopped()``; ``tick(nodes)`` every SLICE. It is one
    spin_until_future_complete whose future a steady-clock timer completes: inside it the
    executor dispatches in its own loop (one spin_once per message costs a return to Python
    each: a 10 kHz stream lost a tenth of its messages that way), and one call per 20 ms
    leaked memory (measured: 0.09 MB a minute in each process of the graph, 0.4 MB idle)."""

    def __init__(self, executor, node, stopped, done=None, tick=None):
        self.executor, self.stopped, self.done, self.tick = executor, stopped, done, tick
        self.finished = Future()
        self.drain_until = None
        self.nodes = None
        node.create_timer(SLICE, self._on_slice, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_slice(self):
        if self.finished.done():
            return
        if self.stopped():
            self.finished.set_result(None)
        elif self.drain_until is None:
            if self.tick is not None:
                self.tick(self.nodes)
            if self.done is not None and self.done(self.nodes):
                self.drain_until = time.monotonic() + DRAIN_TIME
        elif time.monotonic() >= self.drain_until:
            self.finished.set_result(None)

    def run(self, nodes):
        self.nodes = nodes
        # The timeout is not kept while work keeps arriving (measured: a paced sim never
        # returned), and without one the call spun a core and never returned: the timer ends it.
        while rclpy.ok() and not self.finished.done():
            self.executor.spin_until_future_complete(self.finished, timeout_sec=LONG_SPIN)


def spin(nodes_factory, args=None, done=None, tick=None, finish=None):
    """Initialises rclpy with ``args`` (ROS arguments included), builds the nodes, spins
    them in one executor until ``done(nodes)`` is true or the process is interrupted
    (Ctrl-C, SIGTERM), lets messages in flight arrive, and shuts down cleanly.

    ``tick(nodes)`` runs every SLICE of wall time (progress), ``finish(nodes,
    interrupted)`` once before the nodes are destroyed; its result is returned with the
    exit code: (0 or 2, result). 2 means a node refused its parameters; the reason
    goes to stderr in one line."""
    # Ctrl-C and SIGTERM only raise a flag that the loop reads between callbacks: rclpy's
    # own handlers would shut the context down under a callback that is publishing.
    stop = []

    def on_signal(*_):
        stop.append(True)
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    # The events executor turns a lockstep graph over about five times faster than the
    # SingleThreadedExecutor on this machine (measured: kdf run, 1 kHz of sim time).
    executor = EventsExecutor()
    nodes = []
    code, result, interrupted = 0, None, False
    try:
        nodes = nodes_factory()
        check_overrides(nodes)
        for node in nodes:
            executor.add_node(node)
        Loop(executor, nodes[0], lambda: bool(stop), done, tick).run(nodes)
        interrupted = bool(stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    except (InputError, ParameterException) as error:
        print(f'error: {error}', file=sys.stderr)
        code = 2
    finally:
        if finish is not None and nodes and code == 0:
            result = finish(nodes, interrupted)
        executor.shutdown()
        for node in nodes:
            if code == 0 and hasattr(node, 'log_counts'):
                node.log_counts()  # what it did: the figures of kdf bench
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code, result


def run_node(node_class, args):
    """Spins one node until it finishes (a sim with a duration) or is stopped; exit code."""
    code, _ = spin(lambda: [node_class()], args,
                   done=lambda nodes: getattr(nodes[0], 'finished', False))
    return code


def node_main(node_class, args=None):
    """Entry point of one node: ``ros2 run <pkg> <node> --ros-args ...``. The ROS arguments
    are checked first (``kdf_sim.ros.arguments``): a bad one is one line and exit 2, not
    rcl's traceback."""
    from kdf_sim.ros.arguments import check
    args = sys.argv if args is None else args
    try:
        check(args[1:], program=args[0] if args else 'kdf')
    except InputError as error:
        print(f'error: {error}', file=sys.stderr)
        sys.exit(2)
    sys.exit(run_node(node_class, args))
