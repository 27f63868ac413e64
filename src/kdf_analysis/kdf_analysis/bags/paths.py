"""Signals named by path, ``TOPIC:FIELD`` (pure; no rclpy): the field a dotted path into the
message (``wrench.torque.z``, ``data``), an element of an array by index (``data[3]``) or, as
in ``sensor_msgs/JointState``, by the joint name found in the message's ``name`` array beside
it (``effort[crankshaft]``).

A path is parsed without a bag (``parse_path``) and resolved against the message definitions
a bag holds (``resolve``: the field types of rosbags' typestore, custom messages included):
a field the type lacks is an InputError naming the option and the fields the type has."""
import re
from dataclasses import dataclass

from rosbags.interfaces import Nodetype

from kdf_sim.common.validation import InputError, shown

# The numeric base types of ROS 2 messages: what a signal may be.
NUMERIC = ('bool', 'byte', 'char', 'int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32',
           'int64', 'uint64', 'float32', 'float64')
HEADER = 'std_msgs/msg/Header'
EXAMPLES = 'e.g. /flange:wrench.torque.z, /daq:data, /joint_states:effort[crankshaft]'
_SEGMENT = re.compile(r'([A-Za-z_][A-Za-z0-9_]*)(?:\[([^\[\]]*)\])?')

Selector = int | str | None  # an index, a name in the ``name`` array beside, or none


@dataclass(frozen=True)
class SignalPath:
    """A parsed ``TOPIC:FIELD``: the topic and the steps into the message, each a field name
    and its selector."""
    topic: str
    field: str
    steps: tuple[tuple[str, Selector], ...]

    def __str__(self) -> str:
        return f'{self.topic}:{self.field}'


@dataclass(frozen=True)
class Resolved:
    """A path resolved against a message type: ``base`` is the numeric type it ends at."""
    path: SignalPath
    msgtype: str
    steps: tuple[tuple[str, Selector], ...]
    base: str


def parse_path(text: str, option: str) -> SignalPath:
    """``TOPIC:FIELD`` parsed; a topic without its leading slash gets one (ROS names a topic
    from the root). InputError naming ``option`` for text that is no path."""
    if not isinstance(text, str) or ':' not in text:
        raise InputError(option, f'{shown(text)} is not TOPIC:FIELD ({EXAMPLES})')
    topic, _, field = text.partition(':')
    topic = topic.strip()
    if not topic or not field:
        raise InputError(option, f'{shown(text)}: give both the topic and the field '
                                 f'({EXAMPLES})')
    steps = []
    for segment in field.split('.'):
        match = _SEGMENT.fullmatch(segment)
        if not match:
            raise InputError(option, f'{shown(text)}: {shown(segment)} is not a field name '
                                     '(letters, digits and _) with an optional [index] or '
                                     f'[joint name] ({EXAMPLES})')
        steps.append((match.group(1), _selector(match.group(2), text, option)))
    return SignalPath(topic if topic.startswith('/') else '/' + topic, field, tuple(steps))


def _selector(text, path, option):
    if text is None:
        return None
    text = text.strip()
    if not text:
        raise InputError(option, f'{shown(path)}: [] selects nothing: give an index or a name')
    if re.fullmatch(r'[+-]?[0-9]+', text):
        index = int(text)
        if index < 0:
            raise InputError(option, f'{shown(path)}: index {index} must be 0 or more')
        return index
    return text


def fields_of(typename: str, fielddefs: dict) -> list[tuple[str, tuple]]:
    """The (name, type) of each field of ``typename`` in a rosbags typestore's definitions."""
    return list(fielddefs[typename][1])


def resolve(path: SignalPath, msgtype: str, fielddefs: dict, option: str) -> Resolved:
    """``path`` within messages of ``msgtype`` as the definitions ``fielddefs`` (a rosbags
    typestore's) describe them; InputError naming ``option`` where it leaves the type: a
    field it lacks (naming the fields it has), a selector on a field that is no array, an
    array or message where a number must be, a name selector without a ``name`` array."""
    typename, where = msgtype, path.topic
    for i, (name, selector) in enumerate(path.steps):
        if typename not in fielddefs:
            raise InputError(option, f'{path}: the bag holds no definition of {typename}')
        fields = dict(fields_of(typename, fielddefs))
        if name not in fields:
            have = ', '.join(fields) or 'none'
            raise InputError(option, f'{path}: {where} ({typename}) has no field {shown(name)} '
                                     f'(its fields: {shown(have, 300, quote=False)})')
        node, detail = fields[name]
        where = f'{where}:{name}' if i == 0 else f'{where}.{name}'
        if selector is not None:
            node, detail = _element(path, where, fields, node, detail, selector, option)
            where += f'[{selector}]'
        elif node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            keyed = ' or [joint name]' if _named(fields) else ''
            raise InputError(option, f'{path}: {where} is an array of {_kind(*detail[0])}: '
                                     f'select one element with [index]{keyed}')
        last = i == len(path.steps) - 1
        if node == Nodetype.NAME:
            if last:
                inner = ', '.join(dict(fields_of(detail, fielddefs))) if detail in fielddefs \
                    else '?'
                raise InputError(option, f'{path}: {where} is a {detail}: give one of its fields '
                                         f'({shown(inner, 300, quote=False)})')
            typename = detail
            continue
        kind = detail[0]
        if kind not in NUMERIC:
            raise InputError(option, f'{path}: {where} is a {kind}, not a number')
        if not last:
            raise InputError(option, f'{path}: {where} is a number ({kind}); it has no field '
                                     f'{shown(path.steps[i + 1][0])}')
        return Resolved(path, msgtype, path.steps, kind)
    raise InputError(option, f'{path}: no field')  # parse_path gives at least one step


def _element(path, where, fields, node, detail, selector, option):
    """The element type an index or a name selects from an array field."""
    if node not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        raise InputError(option, f'{path}: {where} is {_kind(node, detail)}, not an array: '
                                 f'[{selector}] selects nothing')
    element, length = detail
    if isinstance(selector, str) and not _named(fields):
        raise InputError(option, f'{path}: [{selector}] selects by the joint name, but there is '
                                 f'no name array (string[] name) beside {where}: give an index')
    if node == Nodetype.ARRAY and isinstance(selector, int) and selector >= length:
        raise InputError(option, f'{path}: index {selector} is beyond {where}, an array of '
                                 f'{length}')
    return element


def _named(fields):
    """Whether a message's fields hold a ``name`` sequence of strings (JointState's)."""
    node, detail = fields.get('name', (None, None))
    return (node in (Nodetype.ARRAY, Nodetype.SEQUENCE) and detail[0][0] == Nodetype.BASE
            and detail[0][1][0] == 'string')


def _kind(node, detail):
    if node == Nodetype.BASE:
        return detail[0]
    if node == Nodetype.NAME:
        return detail
    return f'an array of {_kind(*detail[0])}'


def stamp_paths(msgtype: str, fielddefs: dict) -> tuple[Resolved, Resolved] | None:
    """The resolved ``header.stamp.sec`` and ``header.stamp.nanosec`` of a type with a
    ``std_msgs/Header`` named header; None for a type without one."""
    fields = dict(fields_of(msgtype, fielddefs)) if msgtype in fielddefs else {}
    if fields.get('header') != (Nodetype.NAME, HEADER):
        return None
    try:
        return tuple(resolve(SignalPath('', f'header.stamp.{part}', (
            ('header', None), ('stamp', None), (part, None))), msgtype, fielddefs, 'header')
            for part in ('sec', 'nanosec'))
    except InputError:  # a Header defined otherwise: no stamp to take
        return None


def value_of(msg: object, steps: tuple[tuple[str, Selector], ...]) -> float | None:
    """The value a resolved path's ``steps`` name in a deserialised message; None where the
    message lacks it (a joint not in its names, an array shorter than the index)."""
    value = msg
    for name, selector in steps:
        parent, value = value, getattr(value, name)
        if selector is None:
            continue
        if isinstance(selector, str):
            try:
                selector = list(parent.name).index(selector)
            except ValueError:
                return None
        if selector >= len(value):
            return None
        value = value[selector]
    return float(value)
