"""ROS 2 messages (CDR) decoded in bulk with numpy (pure; no rclpy).

Most signals a rig records come in messages of one layout: a ``std_msgs/Float64``, a
``WrenchStamped`` whose frame id never changes, a ``JointState`` with the same joints in
every message. ``layout`` walks one message as its type definition says, by the rules of
CDR (XCDR1, as rmw and rosbags write it): every primitive aligned to its size (at most 8)
counted from the end of the 4-byte encapsulation header, strings and sequences a 4-byte
aligned uint32 count before their elements, nested messages inline. It finds where each
wanted value sits, and notes every count the layout depends on. ``matching`` then tells
which messages of a block have that same layout (the same length, the same counts at the
same places, and the same names where a path selects by name: by induction over the walk
the same layout), and ``gather`` reads a value of all of them at once from its computed
offset. Messages of another layout are left to the caller (rosbags' deserialisation)."""
import struct
from dataclasses import dataclass, field

import numpy as np
from rosbags.interfaces import Nodetype

SIZES = {'bool': 1, 'byte': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2, 'uint16': 2,
         'int32': 4, 'uint32': 4, 'int64': 8, 'uint64': 8, 'float32': 4, 'float64': 8}
DTYPES = {'bool': 'u1', 'byte': 'u1', 'char': 'u1', 'int8': 'i1', 'uint8': 'u1', 'int16': 'i2',
          'uint16': 'u2', 'int32': 'i4', 'uint32': 'u4', 'int64': 'i8', 'uint64': 'u8',
          'float32': 'f4', 'float64': 'f8'}
HEAD = 4  # the encapsulation header; alignment counts from its end
ENDIAN = {b'\x00\x01': '<', b'\x00\x00': '>'}  # CDR_LE, CDR_BE

Steps = tuple[tuple[str, int | str | None], ...]


class Unsupported(Exception):
    """A message the walker does not read (another encapsulation, a wide string, cut short):
    it is left to rosbags."""


@dataclass
class Layout:
    """Where the wanted values sit in messages laid out as the one walked: ``targets`` (byte
    offset and numpy dtype per path, None where that message lacks the value), and what
    another message must share to be laid out alike."""
    size: int
    head: bytes
    endian: str
    reference: bytes
    targets: list[tuple[int, str] | None]
    prefixes: list[tuple[int, int]] = field(default_factory=list)
    fixed: list[tuple[int, int]] = field(default_factory=list)


def layout(data: bytes, msgtype: str, fielddefs: dict, paths: list[Steps]) -> Layout:
    """The layout of the message ``data`` (CDR bytes of ``msgtype`` as ``fielddefs``, a
    rosbags typestore's definitions, describe it) and the places of the values the resolved
    ``paths`` name. Unsupported if the walker cannot read it."""
    head = bytes(data[:2])
    if len(data) < HEAD or head not in ENDIAN:
        raise Unsupported('not CDR')
    walker = _Walker(data, fielddefs, ENDIAN[head])
    try:
        end, found = walker.message(HEAD, msgtype, dict(enumerate(paths)))
    except (struct.error, KeyError, IndexError) as error:
        raise Unsupported(str(error)) from None
    if end > len(data):
        raise Unsupported('message cut short')
    return Layout(len(data), head, ENDIAN[head], bytes(data), [found.get(i) for i in
                                                                range(len(paths))],
                  walker.prefixes, walker.fixed)


class _Walker:
    """One message walked by its definition: the counts met (``prefixes``), the byte ranges
    of the names a selection used (``fixed``)."""

    def __init__(self, data, fielddefs, endian):
        self.data, self.defs, self.endian = data, fielddefs, endian
        self.prefixes, self.fixed = [], []

    def message(self, pos, typename, paths):
        """Walks a message of ``typename`` from ``pos``; ``paths`` maps each path's number to
        its steps left. Returns (end, {path number: (offset, dtype) or None})."""
        found, names, chosen = {}, None, []
        for name, (node, detail) in self.defs[typename][1]:
            mine = {n: steps for n, steps in paths.items() if steps[0][0] == name}
            if node == Nodetype.BASE:
                pos, at = self.base(pos, detail[0])
                found.update({n: (at, DTYPES[detail[0]]) for n in mine})
            elif node == Nodetype.NAME:
                pos, inner = self.message(pos, detail, {n: s[1:] for n, s in mine.items()})
                found.update(inner)
            else:
                start = pos
                pos, elements = self.array(pos, node, detail, mine)
                if name == 'name' and elements[0] == 'strings':
                    names = (elements[1], (start, pos))
                chosen.extend((n, steps[0][1], elements) for n, steps in mine.items())
        for n, selector, elements in chosen:
            found[n] = self.select(selector, elements, names, n)
        return pos, found

    def base(self, pos, kind):
        """(end, offset of the value) of a primitive or a string at ``pos``."""
        if kind in SIZES:
            pos = _align(pos, SIZES[kind])
            return pos + SIZES[kind], pos
        if kind != 'string':
            raise Unsupported(kind)
        pos = _align(pos, 4)
        (count,) = struct.unpack_from(self.endian + 'I', self.data, pos)
        self.prefixes.append((pos, count))
        return pos + 4 + count, pos

    def array(self, pos, node, detail, mine):
        """(end, elements) of an array or sequence at ``pos``: ('values', first offset, count,
        kind) of primitives, ('strings', the strings), or ('messages', the found values of
        each element message)."""
        (kind, inner), count = detail
        if node == Nodetype.SEQUENCE:
            pos = _align(pos, 4)
            (count,) = struct.unpack_from(self.endian + 'I', self.data, pos)
            self.prefixes.append((pos, count))
            pos += 4
        if kind == Nodetype.BASE and inner[0] in SIZES:
            size = SIZES[inner[0]]
            pos = _align(pos, size) if count else pos
            return pos + count * size, ('values', pos, count, inner[0])
        if kind == Nodetype.BASE:
            strings = []
            for _ in range(count):
                end, at = self.base(pos, inner[0])
                text = bytes(self.data[at + 4:max(at + 4, end - 1)])  # without its NUL
                strings.append(text.decode(errors='replace'))
                pos = end
            return pos, ('strings', strings)
        if kind != Nodetype.NAME:
            raise Unsupported('nested arrays')
        each = []
        for _ in range(count):
            pos, inner_found = self.message(pos, inner, {n: s[1:] for n, s in mine.items()})
            each.append(inner_found)
        return pos, ('messages', each)

    def select(self, selector, elements, names, number):
        """The (offset, dtype) an index or a name selects from an array's ``elements``."""
        if isinstance(selector, str):
            if names is None or selector not in names[0]:
                return None
            self.fixed.append(names[1])  # the same names, in the same order, in every message
            selector = names[0].index(selector)
        if elements[0] == 'values':
            _, first, count, kind = elements
            return (first + selector * SIZES[kind], DTYPES[kind]) if selector < count else None
        if elements[0] == 'messages' and selector < len(elements[1]):
            return elements[1][selector].get(number)
        return None


def _align(pos, size):
    return HEAD + -(-(pos - HEAD) // size) * size


def strided(buffer: bytes, dtype: str) -> np.ndarray:
    """A read-only view of ``buffer`` whose element i is the ``dtype`` value at byte i: one
    fancy index then reads a value at any offsets, aligned or not."""
    raw = np.frombuffer(buffer, dtype=np.uint8)
    kind = np.dtype(dtype)
    if raw.size < kind.itemsize:
        return np.zeros(0, dtype=kind)
    return np.ndarray((raw.size - kind.itemsize + 1,), dtype=kind, buffer=raw, strides=(1,))


def spacing(starts: np.ndarray) -> int:
    """The step between the ``starts`` where they are evenly spaced (messages of one size one
    after another: the common case), else 0."""
    count = starts.size
    if count < 2:
        return 0
    step = int(starts[1] - starts[0])
    if step > 0 and int(starts[-1] - starts[0]) == step * (count - 1) and \
            np.all(np.diff(starts) == step):
        return step
    return 0


def values_at(buffer: bytes, starts: np.ndarray, offset: int, dtype: str,
              step: int | None = None) -> np.ndarray:
    """The ``dtype`` values (a void dtype for raw bytes) at ``starts + offset`` in ``buffer``
    (all within it): a strided view where the starts are ``step`` apart (``spacing``; 20
    times faster than the fancy index of ``strided``)."""
    step = spacing(starts) if step is None else step
    if step:
        return np.ndarray((starts.size,), dtype=dtype, buffer=np.frombuffer(buffer, np.uint8),
                          offset=int(starts[0]) + offset, strides=(step,)).copy()
    return strided(buffer, dtype)[starts + offset]


def matching(buffer: bytes, starts: np.ndarray, lengths: np.ndarray, shape: Layout) -> np.ndarray:
    """The indices of the messages (data at ``starts``, ``lengths`` bytes, all within
    ``buffer``) laid out as ``shape``."""
    same = lengths == shape.size
    rows = np.arange(starts.size) if same.all() else np.flatnonzero(same)
    at = starts if rows.size == starts.size else starts[rows]
    step = spacing(at)
    keep = values_at(buffer, at, 0, '>u2', step) == int.from_bytes(shape.head, 'big')
    for pos, value in shape.prefixes:
        keep &= values_at(buffer, at, pos, shape.endian + 'u4', step) == value
    for first, end in shape.fixed:  # compared whole, as raw bytes
        keep &= values_at(buffer, at, first, f'V{end - first}', step) == np.void(
            shape.reference[first:end])
    return rows[keep]


def gather(buffer: bytes, starts: np.ndarray, target: tuple[int, str], endian: str,
           step: int | None = None) -> np.ndarray:
    """The values at ``target`` (offset, dtype) of the messages at ``starts``, as floats."""
    pos, dtype = target
    return values_at(buffer, starts, pos, endian + dtype, step).astype(np.float64, copy=False)
