"""Replay node: publishes a rosbag2 recording into the live graph, with ``/clock`` from the
bag time, at a chosen rate (1x, faster, or as fast as possible), optionally looping: the
analysis node then tracks recorded rig data exactly as it tracks the simulation.

Messages go out as the CDR bytes recorded (no deserialisation), on their recorded topics
with their recorded types; a bag that holds ``/clock`` replays it, otherwise the node
publishes ``/clock`` at each message's bag time."""
import importlib
import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from kdf_analysis.bags.reader import bag_topics, raw_messages
from kdf_sim.common.parameters import ParameterSpec
from kdf_sim.common.progress import Progress
from kdf_sim.common.validation import InputError
from kdf_sim.ros.messages import OK, WARN, diagnostic, time_msg
from kdf_sim.ros.parameters import declare
from kdf_sim.ros.spin import node_main
from kdf_sim.runtime.start_gate import StartGate

BUDGET = 0.005  # s of wall time per timer turn: the executor stays responsive at any rate
# s of wall time the end waits for slow subscribers to acknowledge what they have not yet got
# (a reliable writer holds it; the process ending drops it: a busy 10 kHz subscriber lost 9 %).
ACK_TIMEOUT = 5.0

PARAMETERS = [
    ParameterSpec('bag', '', 'The rosbag2 to replay', read_only=True),
    ParameterSpec('rate', 1.0, 'Bag seconds per wall second; 0: as fast as possible', 0.0, 1000.0,
                  read_only=True),
    ParameterSpec('loop', False, 'Start again at the end (time jumps back)', read_only=True),
    ParameterSpec('topics', [''], 'Topics to replay (empty: all)', read_only=True),
    ParameterSpec('progress', True, 'Show progress on stderr', read_only=True),
    ParameterSpec('clock_rate', 1000.0,
                  '/clock messages per second of bag time (at most one per message)', 1.0, 1e6,
                  read_only=True),
    ParameterSpec('wait_subscribers', 0,
                  'Start once every replayed topic has this many subscribers', 0, 100,
                  read_only=True),
]


def message_class(msgtype):
    """The Python class of ``pkg/msg/Name``; InputError if this ROS installation lacks it."""
    package, _, name = msgtype.partition('/msg/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError, ValueError):
        raise InputError('BAG', f'message type {msgtype} is unknown to this ROS installation'
                         ) from None


class ReplayNode(Node):
    def __init__(self, **kwargs):
        super().__init__('kdf_replay', **kwargs)
        p = declare(self, PARAMETERS)
        self.bag, self.rate, self.loop = p['bag'], p['rate'], p['loop']
        self.progress, self.clock_rate = p['progress'], p['clock_rate']
        self.wait_subscribers = p['wait_subscribers']
        if not self.bag:
            raise InputError('bag', 'no bag given')
        if not math.isfinite(self.rate) or self.rate < 0:
            raise InputError('rate', f'must be in [0, 1000], got {self.rate}')
        self.types, self.duration = bag_topics(self.bag, [t for t in p['topics'] if t])
        classes = {topic: message_class(kind) for topic, kind in self.types.items()}
        qos = QoSProfile(depth=10000)  # a reliable writer drops what its history overwrites
        self.publishers_ = {topic: self.create_publisher(kind, topic, qos)
                            for topic, kind in classes.items()}
        self.own_clock = '/clock' not in self.types
        self.clock_pub = self.create_publisher(Clock, '/clock', qos) if self.own_clock else None
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.published = 0
        self.loops = 0
        self.finished = False
        self.bar = Progress('kdf replay', max(self.duration, 1e-9), 's of bag time',
                            enabled=self.progress)
        self.clock_period_ns = round(1e9 / self.clock_rate)
        self.gate = StartGate(self.wait_subscribers)
        self._start_pass()
        self.timer = self.create_timer(0.001, self._on_timer)

    def _start_pass(self):
        self.messages = raw_messages(self.bag, set(self.types))
        self.pending = next(self.messages, None)
        self.first_ns = self.pending[0] if self.pending else 0
        self.clock_ns = None
        self.wall_start = time.monotonic()

    def _on_timer(self):
        if self.finished:
            return
        if not self.gate.open:
            fewest = min(p.get_subscription_count() for p in self.publishers_.values())
            if not self.gate.update(fewest, time.monotonic()):
                return
            self.wall_start = time.monotonic()
        if self._publish_due():
            self._end_pass()

    def _publish_due(self):
        """Publishes the messages due, for BUDGET of wall time at most; True at the end of
        the bag."""
        turn_end = time.monotonic() + BUDGET
        while self.pending is not None:
            bag_ns, topic, raw = self.pending
            if self.rate > 0 and (time.monotonic()
                                  < self.wall_start + (bag_ns - self.first_ns) * 1e-9 / self.rate):
                return False
            if self.own_clock and (self.clock_ns is None
                                   or bag_ns - self.clock_ns >= self.clock_period_ns
                                   or bag_ns < self.clock_ns):
                self.clock_pub.publish(Clock(clock=time_msg(bag_ns)))
                self.clock_ns = bag_ns
            self.publishers_[topic].publish(raw)
            self.published += 1
            self.pending = next(self.messages, None)
            if self.published % 1000 == 0:
                self.bar.update((bag_ns - self.first_ns) * 1e-9)
            if time.monotonic() > turn_end:
                return False
        return True

    def _end_pass(self):
        self.bar.update(self.duration)
        if self.loop:
            self.loops += 1
            self.diagnostics_pub.publish(diagnostic(self, OK, 'bag looped: time jumps back',
                                                    {'published': self.published,
                                                     'loops': self.loops}))
            self._start_pass()
        else:
            self.bar.close()
            unacknowledged = [topic for topic, publisher in self.publishers_.items()
                              if not publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))]
            if unacknowledged:
                self.diagnostics_pub.publish(diagnostic(
                    self, WARN, 'subscribers did not acknowledge all of '
                    f'{", ".join(unacknowledged)} within {ACK_TIMEOUT:g} s',
                    {'published': self.published}))
            self.diagnostics_pub.publish(diagnostic(self, OK, 'replay finished',
                                                    {'published': self.published}))
            self.finished = True

    def destroy_node(self):
        self.messages.close()
        if not self.finished:
            self.diagnostics_pub.publish(diagnostic(self, WARN, 'replay stopped',
                                                    {'published': self.published}))
        return super().destroy_node()


def main(args=None):
    node_main(ReplayNode, args)


if __name__ == '__main__':
    main()
