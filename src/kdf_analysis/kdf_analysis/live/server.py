"""The live view's server: a Foxglove WebSocket server (``foxglove-sdk``, subprotocol
``foxglove.sdk.v1``) with one channel per ROS topic, its messages in CDR as ROS serialised
them, with the type's ROS 2 schema (``ros2msg``, ``kdf_analysis.live.schemas``). The server
tells clients the graph's time (the Time capability), so that Foxglove follows sim time."""
import json
from dataclasses import dataclass
from pathlib import Path

import foxglove
from foxglove.websocket import Capability

from kdf_analysis.live import schemas
from kdf_sim.common.validation import InputError, integer

DEFAULT_PORT = 8765  # Foxglove's
DEFAULT_HOST = '127.0.0.1'  # this machine only
# Messages buffered per client before the oldest are dropped: about 1.5 s of the graph at 1 kHz
# (the SDK's default of 1024 is 0.15 s of it, which a browser tab's pause exceeds).
BACKLOG = 10000


@dataclass(frozen=True)
class Served:
    """A topic served: its channel, its type and whether its messages open with a stamp."""

    channel: foxglove.Channel
    type_name: str
    stamped: bool


class LiveView:
    """A Foxglove WebSocket server on ``host``:``port`` (0: a free port) with a channel per
    topic, serving once ``start`` is called. InputError naming ``field`` for a port out of
    range, or (``start``) in use; ``read`` finds the ``.msg`` definitions (default: the
    installed ROS packages)."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, field: str = 'port',
                 read: schemas.Reader | None = None) -> None:
        self.port_asked = integer(field, port, 0, 65535)
        self.host, self.field = host, field
        self.read = read or schemas.share_reader(schemas.prefixes())
        self.context = foxglove.Context()
        self.server = None
        self.served = {}
        self.time_ns = None

    def start(self) -> 'LiveView':
        """Starts serving. The channels made before are there for a client's first look (one
        made while a client connects may be refused it: the SDK's race)."""
        try:
            self.server = foxglove.start_server(
                name='kdf', host=self.host, port=self.port_asked, capabilities=[Capability.Time],
                context=self.context, message_backlog_size=BACKLOG)
        except RuntimeError as error:  # the SDK raises this kind for every failure to serve
            text = f'cannot be served on: {str(error).removeprefix("FoxgloveError: ")}'
            if 'in use' in text:
                text = ('is in use by another program (another live view or foxglove_bridge?): '
                        'give a free port')
            raise InputError(self.field, f'{self.host}:{self.port_asked} {text}') from None
        return self

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return self.server.port

    @property
    def url(self) -> str:
        """The address a Foxglove client connects to."""
        return f'ws://{"localhost" if self.host == DEFAULT_HOST else self.host}:{self.port}'

    def serve(self, topic: str, type_name: str) -> Served:
        """The channel of ``topic`` (a resolved ROS name) for messages of ``type_name``
        (``pkg/msg/Type``), advertised to clients; LookupError if the type's definition is not
        installed."""
        if topic not in self.served:
            definition = schemas.full_definition(type_name, self.read)
            schema = foxglove.Schema(name=type_name, encoding='ros2msg',
                                     data=definition.encode('utf-8'))
            channel = foxglove.Channel(topic, message_encoding='cdr', schema=schema,
                                       context=self.context)
            self.served[topic] = Served(channel, type_name,
                                        schemas.stamped(definition, type_name.split('/')[0]))
        return self.served[topic]

    def log(self, served: Served, data: bytes, now_ns: int) -> None:
        """Sends a CDR message to the clients subscribed to its channel, timed by its own
        stamp if it has one, else by ``now_ns`` (the graph's time)."""
        stamp = schemas.cdr_stamp_ns(data) if served.stamped else None
        served.channel.log(data, log_time=now_ns if stamp is None or stamp < 0 else stamp)

    def tell_time(self, now_ns: int) -> None:
        """Tells the clients the graph's time; one that went back (a new run, a sim restarted)
        starts a new session, so that clients drop what they hold."""
        if self.server is None:
            return
        if self.time_ns is not None and now_ns < self.time_ns:
            self.server.clear_session()
        if now_ns != self.time_ns:
            self.server.broadcast_time(max(now_ns, 0))
        self.time_ns = now_ns

    def close(self) -> None:
        """Stops the server (its clients are disconnected)."""
        for served in self.served.values():
            served.channel.close()
        if self.server is not None:
            self.server.stop()


def layout_file() -> Path:
    """The Foxglove layout shipped with kdf (import it in Foxglove: Layouts, Import from file):
    crankshaft speed, torques, eccentricity and phase against their targets, the main order
    over speed, diagnostics."""
    return Path(__file__).resolve().parents[1] / 'data' / 'foxglove_layout.json'


def layout_topics(path: Path | None = None) -> set[str]:
    """The topics the panels of a Foxglove layout (default: kdf's) read: what Foxglove
    subscribes to with it open."""
    configs = json.loads((path or layout_file()).read_text(encoding='utf-8'))['configById']
    paths = []
    for config in configs.values():
        paths += [series['value'] for series in config.get('paths', [])]
        paths += [config[key] if key == 'topicToRender' else config[key]['value']
                  for key in ('xAxisPath', 'topicToRender') if key in config]
    return {p.split('.', 1)[0] for p in paths}
