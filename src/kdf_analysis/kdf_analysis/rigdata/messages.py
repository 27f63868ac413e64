"""Messages of a fixed layout serialised in bulk: one message of a type with the chosen float64
fields is serialised once (rosbags' CDR) with a distinct marker in each field and in the header
stamp; where the markers sit, the values of every sample go in as columns of a byte array.

A field path is what ``--signal`` takes after the topic: ``data``, ``wrench.torque.z``,
``position[crankshaft]`` (a joint of a JointState: the message's ``name`` lists the joints in
the order the paths name them) or ``data[3]`` (an index into a float64 array). Float64 fields
the paths leave out are NaN (not measured), other fields their ROS default."""
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from kdf_analysis.rigdata.channels import NS
from kdf_sim.common.validation import InputError, shown

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

FLOAT64 = 'std_msgs/msg/Float64'
JOINT_STATE = 'sensor_msgs/msg/JointState'
HEADER = 'std_msgs/msg/Header'
BASE, NAME, ARRAY, SEQUENCE = 1, 2, 3, 4  # rosbags' node types
STAMP_MARK = (0x7BADF00D, 0xDEADBEEF)  # sec, nanosec
SEGMENT = re.compile(r'([A-Za-z][A-Za-z0-9_]*)(?:\[([^\[\]]+)\])?')
DEFAULTS = {'string': '', 'bool': False, 'float32': np.nan, 'float64': np.nan}
NUMPY = {'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'int8': np.int8,
         'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32,
         'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64, 'float32': np.float32,
         'float64': np.float64}


@dataclass(frozen=True)
class Layout:
    """The serialised form of one message type with ``fields`` (float64 paths) filled in:
    ``template`` (its CDR bytes), the byte offset of each field, and that of the header stamp
    (None for a type without a header)."""
    msgtype: str
    fields: tuple[str, ...]
    template: np.ndarray
    offsets: tuple[int, ...]
    stamp: int | None

    @property
    def size(self) -> int:
        return self.template.size

    def fill(self, out: np.ndarray, ns: np.ndarray, columns: list[np.ndarray]) -> None:
        """Serialises ``len(ns)`` messages into the rows of ``out`` (uint8, shape (n, size)):
        the stamp from ``ns`` (int64 ns since the Unix epoch), each field from its column."""
        out[:] = self.template
        for offset, column in zip(self.offsets, columns, strict=True):
            out[:, offset:offset + 8] = _bytes(np.asarray(column, '<f8'), 8)
        if self.stamp is not None:
            sec = (ns // NS).astype('<i4')
            out[:, self.stamp:self.stamp + 4] = _bytes(sec, 4)
            out[:, self.stamp + 4:self.stamp + 8] = _bytes((ns % NS).astype('<u4'), 4)


def _bytes(values, width):
    return np.ascontiguousarray(values).view(np.uint8).reshape(-1, width)


def marker(k: int) -> float:
    """The k-th marker: a finite float64 whose bytes no text or default value holds."""
    return float(np.array([0xFFE5A5A55A000000 + (k << 8) + 0x3C], np.uint64).view(np.float64)[0])


def layout(store: 'Typestore', msgtype: str, fields: list[tuple[str, str]],
           constants: dict[str, tuple[float, str]] | None = None,
           chosen: str = 'topics') -> Layout:
    """The layout of ``msgtype`` with the float64 ``fields`` ((path, where): ``where`` names
    the map's field for errors) and ``constants`` ({path: (value, where)}) set in every
    message. InputError for a type the store lacks (naming ``chosen``) or a path it does not
    hold."""
    constants = constants or {}
    if msgtype not in store.fielddefs:
        raise InputError(chosen, f'{shown(msgtype)} is not a message type kdf knows (those of '
                                 'ROS 2 Jazzy, and kdf_msgs/msg/RigMeasurement)')
    tree = {}
    for k, (path, where) in enumerate(fields):
        _insert(tree, _segments(path), marker(k), where)
    for path, (value, where) in constants.items():
        _insert(tree, _segments(path), float(value), where)
    message = _build(store, msgtype, tree, True)
    data = np.frombuffer(bytes(store.serialize_cdr(message, msgtype)), np.uint8).copy()
    offsets = tuple(_find(data, np.array([marker(k)], '<f8').tobytes(), msgtype)
                    for k in range(len(fields)))
    stamp = None
    if _header(store, msgtype):
        stamp = _find(data, np.array(STAMP_MARK, '<u4').tobytes(), msgtype)
    return Layout(msgtype, tuple(p for p, _ in fields), data, offsets, stamp)


def _segments(path):
    """``a.b[x].c`` as [(a, None), (b, 'x' or 3), (c, None)] (a joint name may hold dots)."""
    return [(name, int(index) if index.isdigit() else index or None)
            for name, index in SEGMENT.findall(path)]


def _insert(tree, segments, value, where):
    """Puts ``value`` at ``segments`` into the nested dict ``tree`` (a leaf is (value, where);
    an indexed leaf sits in tree[name] as {index: (value, where)})."""
    for name, index in segments[:-1]:
        if index is not None:
            raise InputError(where, f'{name}[{index}]: kdf import fills indexed fields only at '
                                    'the end of a path (data[3], position[crankshaft])')
        node = tree.setdefault(name, {})
        if not isinstance(node, dict) or node.get('\0leaf'):
            raise InputError(where, f'{shown(name)} is given twice')
        tree = node
    name, index = segments[-1]
    if index is None:
        if name in tree:
            raise InputError(where, f'{shown(name)} is written twice (by two channels or a '
                                    'channel and a constant)')
        tree[name] = (value, where)
        return
    node = tree.setdefault(name, {'\0leaf': True})
    if not isinstance(node, dict) or not node.get('\0leaf') or index in node:
        raise InputError(where, f'{name}[{index}] is written twice')
    node[index] = (value, where)


def _build(store, msgtype, tree, top):
    """A message of ``msgtype`` with the values of ``tree``; InputError for a path the type
    does not hold."""
    _, fields = store.fielddefs[msgtype]
    names = [name for name, _ in fields]
    for name in tree:
        if name not in names:
            where = _where(tree[name])
            raise InputError(where, f'{msgtype} has no field {shown(name)} (its fields: '
                                    f'{", ".join(names)})')
    joints = [key for node in tree.values() if isinstance(node, dict) and node.get('\0leaf')
              for key in node if isinstance(key, str) and key != '\0leaf']
    joints = list(dict.fromkeys(joints))
    values = {}
    for name, (kind, detail) in fields:
        node = tree.get(name)
        if kind == NAME:
            if isinstance(node, tuple):
                raise InputError(node[1], f'{msgtype}.{name} is a message ({detail}), not a '
                                          'number: give one of its fields')
            if top and name == 'header' and detail == HEADER:
                values[name] = _stamped(store)
            else:
                values[name] = _build(store, detail, node or {}, False)
        elif kind == BASE:
            values[name] = _base(msgtype, name, detail[0], node)
        else:
            values[name] = _sequence(msgtype, name, kind, detail, node, joints)
    return store.types[msgtype](**values)


def _base(msgtype, name, kind, node):
    """The value of a scalar field."""
    if isinstance(node, dict):
        raise InputError(_where(node), f'{msgtype}.{name} is a {kind}, not a message or array')
    if node is not None:
        if kind != 'float64':
            raise InputError(node[1], f'{msgtype}.{name} is a {kind}: kdf import writes float64 '
                                      'fields')
        return node[0]
    return DEFAULTS.get(kind, 0)


def _sequence(msgtype, name, kind, detail, node, joints):
    """The value of an array or sequence field: joint names, indexed float64 values, or its
    default (empty, or zeros of a fixed array)."""
    (element, inner), length = detail
    base = inner[0] if element == BASE else None
    if name == 'name' and base == 'string' and joints:
        return joints
    if element != BASE:
        if node is not None:
            raise InputError(_where(node), f'{msgtype}.{name} holds messages: kdf import fills '
                                           'float64 fields and float64 arrays')
        return []
    if node is None:
        size = length if kind == ARRAY else 0
        return [''] * size if base == 'string' else np.full(size, DEFAULTS.get(base, 0),
                                                            NUMPY[base])
    if isinstance(node, tuple) or base != 'float64':
        where = node[1] if isinstance(node, tuple) else _where(node)
        raise InputError(where, f'{msgtype}.{name} is an array of {base}: give an index of a '
                                'float64 array ([3], or a joint [name] of a JointState)')
    keys = [key for key in node if key != '\0leaf']
    by_joint = [key for key in keys if isinstance(key, str)]
    if by_joint and not joints:
        raise InputError(node[by_joint[0]][1], f'{msgtype} has no joint names: index {name} '
                                               'by number')
    size = len(joints) if by_joint else max(keys) + 1
    if by_joint and len(by_joint) != len(keys):
        raise InputError(node[keys[0]][1], f'{name}: index by joint name or by number, not both')
    if kind == ARRAY:
        if size > length:
            raise InputError(node[keys[-1]][1], f'{msgtype}.{name} has {length} elements')
        size = length
    values = np.full(size, np.nan)
    for key in keys:
        values[joints.index(key) if isinstance(key, str) else key] = node[key][0]
    return values


def _stamped(store):
    """A header whose stamp holds the markers."""
    time = store.types['builtin_interfaces/msg/Time'](sec=STAMP_MARK[0], nanosec=STAMP_MARK[1])
    return store.types[HEADER](stamp=time, frame_id='')


def _header(store, msgtype):
    return any(name == 'header' and kind == NAME and detail == HEADER
               for name, (kind, detail) in store.fielddefs[msgtype][1])


def _where(node):
    """The map field of the first leaf in ``node``."""
    while isinstance(node, dict):
        node = next(v for k, v in node.items() if k != '\0leaf')
    return node[1]


def _find(data, pattern, msgtype):
    """The one offset of ``pattern`` in ``data``."""
    text = data.tobytes()
    first = text.find(pattern)
    if first < 0 or text.find(pattern, first + 1) >= 0:
        raise RuntimeError(f'the layout of {msgtype} cannot be found (a marker at '
                           f'{first})')
    return first
