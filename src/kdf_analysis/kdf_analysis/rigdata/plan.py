"""What an import writes: the map applied to a file's channels. Each imported channel becomes a
field of a topic (by default ``/NAME`` of ``std_msgs/msg/Float64``, field ``data``); channels
that share a topic share its messages, so they must share their time base; the angle is
written in rad. Every conflict is an InputError naming the map's field."""
import re
from dataclasses import dataclass, field

from kdf_analysis.rigdata.channels import Channel, Recording, Timebase
from kdf_analysis.rigdata.mapping import ImportMap, split_target
from kdf_analysis.rigdata.messages import FLOAT64, JOINT_STATE
from kdf_sim.common.units import DEG, REVOLUTION
from kdf_sim.common.validation import InputError, shown

JOINT_FIELD = re.compile(r'^(position|velocity|effort)\[[^\[\]]+\]$')
DEGREES = ('deg', '°', 'degree', 'degrees')


@dataclass
class Source:
    """One field of a topic: its path in the message, the channel it comes from (``key`` as
    the map names it), its unit, the factor that turns the channel's values into it, and the
    map field that put it there (for errors)."""
    path: str
    channel: Channel
    key: str
    unit: str
    scale: float
    where: str


@dataclass
class Topic:
    """A topic of the new bag: its message type (and the map field that chose it), the time
    base of its messages, its fields and its constants ({path: (value, map field)})."""
    name: str
    msgtype: str
    time: Timebase
    chosen: str  # the map field that chose the type
    sources: list[Source] = field(default_factory=list)
    constants: dict[str, tuple[float, str]] = field(default_factory=dict)

    def units(self) -> dict[str, str]:
        return {s.path: s.unit for s in self.sources}


@dataclass
class Plan:
    """The topics of an import, the angle's TOPIC:FIELD (None without one) and the bag's start
    time (ns since the Unix epoch)."""
    topics: list[Topic]
    angle: str | None
    start_ns: int


def default_topic(name: str) -> str:
    """``/NAME`` with every character a ROS name does not take as ``_``."""
    token = re.sub(r'_+', '_', re.sub(r'[^A-Za-z0-9_]', '_', name)).strip('_') or 'channel'
    return f'/{"_" + token if token[0].isdigit() else token}'


def target(recording: Recording, imap: ImportMap, channel: Channel) -> str | None:
    """The TOPIC:FIELD ``channel`` becomes (None: left out by ``others: skip``)."""
    key = recording.key(channel)
    entry = imap.channels.get(key)
    angle = imap.angle is not None and imap.angle.channel == key
    if entry is None and not angle and imap.others == 'skip':
        return None
    text = entry.to if entry is not None and entry.to else default_topic(channel.name)
    topic, path = split_target(text, f'map.channels.{key}.to')
    if not path:
        kind = imap.topics.get(topic, FLOAT64)
        if kind != FLOAT64:
            raise InputError(f'map.channels.{key}.to', f'{shown(text)}: {topic} is a {kind}: '
                                                       'give the field (TOPIC:FIELD)')
        path = 'data'
    return f'{topic}:{path}'


def plan(recording: Recording, imap: ImportMap) -> Plan:
    """The topics the map makes of ``recording``'s channels; InputError for a map that names
    what the file lacks, a channel without a time base, two channels for one field, one topic
    from channels of different time bases, or a topic of unknown type."""
    for key in imap.channels:
        recording.find(key, f'map.channels.{key}')
    angle_channel = (recording.find(imap.angle.channel, 'map.angle.channel')
                     if imap.angle is not None else None)
    topics, written, angle = {}, {}, None
    for channel in recording.channels:
        text = target(recording, imap, channel)
        if text is None:
            continue
        key = recording.key(channel)
        where = f'map.channels.{key}' + ('.to' if key in imap.channels else '')
        if channel.time is None:
            raise InputError('FILE', f'channel {shown(key)} cannot be imported: {channel.why} '
                                     '(leave it out: the map\'s others: skip)')
        if text in written:
            raise InputError(where, f'channels {shown(written[text])} and {shown(key)} would '
                                    f'both be {text}: give one of them another topic in the '
                                    "map (channels: NAME: {to: /topic})")
        written[text] = key
        topic, path = text.split(':', 1)
        unit, scale = _unit(imap, channel, key, channel is angle_channel)
        if channel is angle_channel:
            angle = text
        if topic not in topics:
            chosen = f'map.topics.{topic}' if topic in imap.topics else where
            topics[topic] = Topic(topic, _msgtype(imap, topic, path, where), channel.time,
                                  chosen)
        entry = topics[topic]
        if not entry.time.same_as(channel.time):
            first = entry.sources[0]
            raise InputError(where, f'{topic} would hold {shown(first.key)} ('
                                    f'{first.channel.time.label}) and {shown(key)} '
                                    f'({channel.time.label}), sampled at other times: the '
                                    'fields of one topic come from channels of one time base')
        entry.sources.append(Source(path, channel, key, unit, scale, where))
    for text, value in imap.constants.items():
        topic, path = text.split(':', 1)
        if topic not in topics:
            raise InputError(f'map.constants.{text}', f'{topic} has no channels: a constant '
                                                      'fills a field of a topic that has')
        topics[topic].constants[path] = (value, f'map.constants.{text}')
    if not topics:
        raise InputError('map', f'leaves no channel of {shown(str(recording.path), quote=False)}'
                                ' to import')
    return Plan(list(topics.values()), angle, recording.start_ns or 0)


def _msgtype(imap, topic, path, where):
    """The message type of ``topic``: the map's, else Float64 for ``data`` and JointState
    for joint fields."""
    if topic in imap.topics:
        return imap.topics[topic]
    if path == 'data':
        return FLOAT64
    if JOINT_FIELD.match(path):
        return JOINT_STATE
    raise InputError(where, f'{topic}:{path}: give the message type of {topic} in the map\'s '
                            'topics (without one, a topic is std_msgs/msg/Float64 with field data '
                            'or sensor_msgs/msg/JointState with position/velocity/effort[joint])')


def _unit(imap, channel, key, is_angle):
    """(unit, factor to it) of a channel: the angle in rad from rad, deg or pulses; any other
    channel as the file (or the map) gives it."""
    entry = imap.channels.get(key)
    unit = entry.unit if entry is not None and entry.unit is not None else channel.unit
    if not is_angle:
        return unit, 1.0
    kind = imap.angle.unit or ('rad' if unit == 'rad' else 'deg' if unit in DEGREES else None)
    if kind is None:
        raise InputError('map.angle.unit', f'the angle channel {shown(key)} is in {shown(unit)}:'
                                           ' give its unit (rad, deg or pulses)')
    if kind == 'pulses':
        return 'rad', REVOLUTION / imap.angle.pulses_per_rev
    return 'rad', DEG if kind == 'deg' else 1.0
