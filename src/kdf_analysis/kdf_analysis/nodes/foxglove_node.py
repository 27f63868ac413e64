"""Live view node: serves the running graph over the Foxglove WebSocket protocol
(``kdf_analysis.live.server``): each topic of ``topics`` as a channel of CDR messages with its
ROS 2 schema, so that Foxglove plots them as they come. A topic is taken from the graph only
while a client subscribes to its channel (raw: the bytes as ROS serialised them, never
decoded), so a live view nobody watches costs the graph nothing. Types: kdf's own topics are
known; another topic's type is the one its publishers offer. Runs on sim time and tells the
clients the graph's time."""
import importlib
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from kdf_analysis.graph.inprocess import TOPICS
from kdf_analysis.live.server import DEFAULT_HOST, DEFAULT_PORT, LiveView, layout_file
from kdf_control.nodes.control_node import type_problems
from kdf_control.runtime.edge import type_name
from kdf_sim.common.parameters import ParameterSpec
from kdf_sim.ros.messages import OK, WARN, diagnostic
from kdf_sim.ros.parameters import declare, use_sim_time
from kdf_sim.ros.spin import node_main

PARAMETERS = [
    ParameterSpec('topics', list(TOPICS),
                  'The ROS topics served (relative names resolve as any topic of the node, '
                  'remaps included)', read_only=True),
    ParameterSpec('host', DEFAULT_HOST,
                  'Address the WebSocket server listens on: 127.0.0.1 this machine only, '
                  '0.0.0.0 every network', read_only=True),
    ParameterSpec('port', DEFAULT_PORT, "Port of the WebSocket server (Foxglove's default "
                  '8765; 0: any free port)', 0, 65535, read_only=True),
]
SERVER = ('host', 'port')  # the parameters of a server the node starts itself
KNOWN = {topic: type_name(kind.__module__, kind.__name__) for topic, kind in TOPICS.items()}
# s of wall time between sends to the clients (and looks at their subscriptions): the
# messages go in bursts, as the SDK takes them cheaply (measured: 4 us a message in a burst,
# 50-85 us one at a time, each waking its sender: a third of the 1 kHz graph's time).
PERIOD = 0.02
CHECK_TICKS = 50  # sends between looks at the graph (types of topics: 1 s)
DEPTH = 1000  # a subscription's queue: bursts of a 10 kHz sim


class FoxgloveNode(Node):
    """The live view of the graph on ``view`` (a LiveView that outlives the node, as in
    ``kdf run --foxglove``), or on a server of its own from its parameters ``host`` and
    ``port``."""

    def __init__(self, view=None, **kwargs):
        super().__init__('kdf_foxglove', **kwargs)
        use_sim_time(self)
        specs = [s for s in PARAMETERS if view is None or s.name not in SERVER]
        self.params = declare(self, specs)
        self.own_view = view is None
        self.view = view or LiveView(self.params['host'], self.params['port'])
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # topic (resolved) -> its type, None until the graph tells it
        self.types = {self.resolve_topic_name(t): KNOWN.get(t) for t in self.params['topics']}
        self.taps, self.forwarded, self.pending = {}, Counter(), []
        self.reported, self.ticks = set(), 0
        self._serve_known()
        if self.own_view:
            self.view.start()
        self.create_timer(PERIOD, self._update, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._report(OK, f'serving {len(self.types)} topics on {self.view.url}')
        self.get_logger().info(f'live view on {self.view.url} (in Foxglove: Open connection, '
                               f'Foxglove WebSocket; the layout: {layout_file()})')

    def _serve_known(self):
        for topic, kind in self.types.items():
            if kind is not None and topic not in self.view.served:
                try:
                    self.view.serve(topic, kind)
                except (LookupError, ValueError) as error:
                    self._warn_once(f'{topic}: not served: {error}')

    def _update(self):
        self._send()
        self.view.tell_time(self.get_clock().now().nanoseconds)
        self.ticks += 1
        if self.ticks % CHECK_TICKS == 1:
            self._learn_types()
            taken = {t: s.type_name for t, s in self.view.served.items() if t in self.types}
            for line in type_problems(self, self.reported, taken):
                self._report(WARN, line)
                self.get_logger().warn(line)
        for topic, served in self.view.served.items():
            if topic not in self.types:
                continue
            wanted = served.channel.has_sinks()
            if wanted and topic not in self.taps:
                self._tap(topic, served)
            elif not wanted and topic in self.taps:
                self.destroy_subscription(self.taps.pop(topic))

    def _learn_types(self):
        """The types of the topics kdf does not know, as their publishers offer them."""
        unknown = [t for t, kind in self.types.items() if kind is None]
        if not unknown:
            return
        offered = dict(self.get_topic_names_and_types())
        for topic in unknown:
            kinds = offered.get(topic, [])
            if len(kinds) == 1:
                self.types[topic] = kinds[0]
            elif len(kinds) > 1:
                self._warn_once(f'{topic}: not served: its publishers offer several types '
                                f'({", ".join(sorted(kinds))})')
        self._serve_known()

    def _tap(self, topic, served):
        """Takes ``topic`` from the graph for its channel, as reliably as all its publishers
        offer it (a reliable subscription would not hear a best-effort publisher)."""
        publishers = self.get_publishers_info_by_topic(topic)
        if not publishers:
            return  # none yet: its QoS unknown
        reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                       for p in publishers)
        qos = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT)
        kind = _message_class(served.type_name)
        pending, clock = self.pending, self.get_clock()
        if served.stamped:
            def forward(data):
                pending.append((served, data, 0))
        else:
            def forward(data):
                pending.append((served, data, clock.now().nanoseconds))
        self.taps[topic] = self.create_subscription(kind, topic, forward, qos, raw=True)

    def _send(self):
        """Sends the messages taken since the last send, in one burst."""
        burst = self.pending.copy()
        self.pending.clear()  # the list the taps append to
        for served, data, now_ns in burst:
            self.view.log(served, data, now_ns)
            self.forwarded[served.channel.topic()] += 1

    def _warn_once(self, line):
        if line not in self.reported:
            self.reported.add(line)
            self.get_logger().warn(line)
            self._report(WARN, line)

    def _report(self, level, message):
        self.diagnostics_pub.publish(diagnostic(self, level, message, {
            'url': self.view.url, 'topics': len(self.types),
            'subscribed': len(self.taps)}, stamp=self.get_clock().now().to_msg()))

    def log_counts(self):
        self.get_logger().info(f'{sum(self.forwarded.values())} messages of '
                               f'{len(self.forwarded)} topics sent to clients on {self.view.url}')

    def destroy_node(self):
        self._send()
        if self.own_view:
            self.view.close()
        super().destroy_node()


def started_view(port, field):
    """A live view on localhost:``port`` with kdf's topics (as a node in the root namespace
    names them) served before it starts, for a graph whose nodes come later (``kdf run``)."""
    view = LiveView(port=port, field=field)
    for topic, kind in KNOWN.items():
        view.serve(f'/{topic.lstrip("/")}', kind)
    return view.start()


def _message_class(name):
    """The Python class of the ROS message type ``pkg/msg/Type``."""
    package, _, kind = name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), kind)


def main(args=None):
    node_main(FoxgloveNode, args)


if __name__ == '__main__':
    main()
