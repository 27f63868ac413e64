"""ROS 2 message schemas as Foxglove and MCAP take them (schema encoding ``ros2msg``): a
type's ``.msg`` definition followed by those of the types it uses, recursively, each once,
each after a line of 80 ``=`` and a line ``MSG: <type>``, in the order rosbag2 writes them (its
dependencies sorted by name, depth first). And the stamp at the start of a CDR message whose
first field is a ``std_msgs/Header`` or a ``builtin_interfaces/Time``."""
import os
import struct
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

PRIMITIVES = frozenset(('bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                        'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
DELIMITER = '=' * 80
STAMPS = frozenset(('std_msgs/Header', 'std_msgs/msg/Header', 'builtin_interfaces/Time',
                    'builtin_interfaces/msg/Time'))
MAX_DEPTH = 50  # nesting of message types beyond this is a cycle, not a message

Reader = Callable[[str, str], str]


def split_name(name: str) -> tuple[str, str]:
    """(package, type) of ``pkg/msg/Type`` or ``pkg/Type``; ValueError for another form."""
    parts = name.split('/')
    if len(parts) == 3 and parts[1] == 'msg' or len(parts) == 2:
        if all(parts):
            return parts[0], parts[-1]
    raise ValueError(f'{name!r} is not a message type name (pkg/msg/Type)')


def declarations(text: str) -> list[tuple[str, bool]]:
    """(type as written, whether it is a constant) of each declaration of a ``.msg`` text."""
    found = []
    for line in text.splitlines():
        words = line.split('#', 1)[0].split()
        if words:
            found.append((words[0], '=' in ''.join(words[1:])))
    return found


def base_type(written: str, package: str) -> str | None:
    """The message type of a declaration's type as written (arrays and bounds dropped; a name
    without a package is of ``package``), None for a primitive."""
    kind = written.split('[', 1)[0].split('<=', 1)[0]
    if kind in PRIMITIVES:
        return None
    return kind if '/' in kind else f'{package}/{kind}'


def field_types(text: str, package: str) -> list[str]:
    """The message types of the fields of the ``.msg`` ``text`` of ``package``, in order."""
    types = (base_type(written, package) for written, _ in declarations(text))
    return [kind for kind in types if kind is not None]


def full_definition(name: str, read: Reader) -> str:
    """The ``ros2msg`` schema of the type ``name`` (``pkg/msg/Type``): its definition, then
    each type it uses (as written in the definitions) with the delimiter. ``read(package,
    type)`` gives a type's ``.msg`` text."""
    seen = set()

    def walk(type_name, depth):
        if depth > MAX_DEPTH:
            raise ValueError(f'{name}: message types nested more than {MAX_DEPTH} deep')
        package, base = split_name(type_name)
        text = read(package, base)
        for dependency in sorted(set(field_types(text, package))):
            if dependency not in seen:
                seen.add(dependency)
                text += f'\n{DELIMITER}\nMSG: {dependency}\n' + walk(dependency, depth + 1)
        return text
    return walk(name, 0)


def prefixes() -> list[Path]:
    """Where ROS packages are installed: the prefixes of ``AMENT_PREFIX_PATH`` (a sourced
    ROS or colcon workspace), then this Python's (the PyPI wheels install there)."""
    listed = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return [*listed, Path(sys.prefix)]


def share_reader(roots: Iterable[Path]) -> Reader:
    """A ``read(package, type)`` that finds ``share/<package>/msg/<type>.msg`` under the first
    of ``roots`` that has it; LookupError if none has."""
    roots = list(roots)

    def read(package, base):
        for root in roots:
            path = root / 'share' / package / 'msg' / f'{base}.msg'
            if path.is_file():
                return path.read_text(encoding='utf-8')
        raise LookupError(f'no definition of {package}/msg/{base} (share/{package}/msg/'
                          f'{base}.msg) under {", ".join(str(r) for r in roots)}')
    return read


def stamped(definition: str, package: str) -> bool:
    """Whether a type of ``package`` with this definition starts with a stamp (a Header or a
    Time field): its CDR messages then carry it right after the encapsulation."""
    own = definition.split(f'\n{DELIMITER}\n', 1)[0]
    fields = [written for written, constant in declarations(own) if not constant]
    return bool(fields) and '[' not in fields[0] and base_type(fields[0], package) in STAMPS


def cdr_stamp_ns(data: bytes) -> int | None:
    """The stamp (ns) that opens a CDR message of a stamped type (sec int32, nanosec uint32
    after the 4-byte encapsulation header, in its byte order); None if it holds none."""
    if len(data) < 12 or data[1] not in (0, 1):
        return None
    sec, nanosec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * 1_000_000_000 + nanosec if nanosec < 1_000_000_000 else None
