"""YAML configuration files of the kdf commands: every key is known, every value checked.

``load_config`` is the one reader of every YAML file kdf reads (``--config`` files, lookup
tables, rig parameter files, scenario files). It reads numbers as a user means them (``1e-1``,
``1E5``, ``-.5`` are floats and ``0720`` is 720, where YAML 1.1 makes the first three text
and the last an octal number), refuses a key given twice, text that is not UTF-8, and bounds
what a file can ask for: its size, its nesting and what its aliases repeat (a few hundred
bytes of nested aliases would otherwise expand to billions of values)."""
import codecs
import os
import re
from collections.abc import Collection, Iterable

import yaml
from yaml.constructor import ConstructorError
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from kdf_sim.common.validation import InputError, shown

MAX_BYTES = 16 * 1024 * 1024  # the largest file read (a lookup table of ~10^5 points fits)
MAX_DEPTH = 32  # nesting of lists and mappings (kdf's files need 5)
MAX_REPEATED = 100_000  # values that aliases may repeat beyond the file's own

FLOAT_TAG = 'tag:yaml.org,2002:float'
INT_TAG = 'tag:yaml.org,2002:int'
MERGE_TAG = 'tag:yaml.org,2002:merge'
# YAML 1.1 floats, and also those with an exponent but no point (1e-1, 1E5) or an unsigned
# exponent (1.0e5), and a signed leading point (-.5): what YAML 1.2 and every user read as one.
FLOAT = re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?
                    |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
                    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$''', re.X)
_BASE = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml: fast, and nesting-safe


class _Loader(_BASE):
    """The safe loader with the float resolver above, decimal integers with leading zeros,
    and one-line errors for scalars that do not match their explicit tag."""

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except (ValueError, TypeError, LookupError, AttributeError, OverflowError):
            raise ConstructorError(None, None, f'cannot read {shown(node.value)} as {node.tag}',
                                   node.start_mark) from None

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node).replace('_', '')
        digits = text.lstrip('+-')
        if len(digits) > 1 and digits[0] == '0' and digits.isdigit():
            return int(text, 10)  # 0720 is 720, not the octal 464
        return super().construct_yaml_int(node)


_Loader.yaml_implicit_resolvers = {
    first: [(tag, FLOAT if tag == FLOAT_TAG else regexp) for tag, regexp in resolvers]
    for first, resolvers in _BASE.yaml_implicit_resolvers.items()}
_Loader.add_constructor(INT_TAG, _Loader.construct_yaml_int)


def load_config(path: str | os.PathLike, field: str = '--config',
                what: str = 'a mapping of sections', root: str = '') -> dict:
    """The mapping in the YAML file at ``path`` (empty for an empty file); InputError naming
    ``field`` if it cannot be read, is not YAML or is not a mapping (``what`` it must hold).
    A key given twice is named by its path in the file (``root`` is the dotted path of the
    file's top level in the error messages)."""
    text = _read_text(path, field)
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return {}
        paths = check_nodes(node, field, path, root)
        check_unique_keys(loader, node, paths, path)
        data = loader.construct_document(node)
    except yaml.YAMLError as error:
        raise InputError(field, f'{path} is not valid YAML{_where(error)}') from None
    except RecursionError:
        raise InputError(field, f'{path} is nested too deeply') from None
    finally:
        loader.dispose()
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError(field, f'{path} must hold {what}, got {type(data).__name__}')
    return data


def _read_text(path, field):
    """The text of the file: at most MAX_BYTES, UTF-8 (a UTF-8 or UTF-16 byte order mark
    is followed)."""
    try:
        with open(path, 'rb') as stream:
            raw = stream.read(MAX_BYTES + 1)
    except OSError as error:
        raise InputError(field, f'cannot read {path}: {error.strerror or error}') from None
    if len(raw) > MAX_BYTES:
        raise InputError(field, f'{path} is larger than {MAX_BYTES // 2 ** 20} MiB, the most '
                                'a kdf file may hold')
    utf16 = raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE))
    try:
        return raw.decode('utf-16' if utf16 else 'utf-8-sig')
    except UnicodeDecodeError as error:
        data, start = error.object, error.start
        line = data[:start].count(b'\n') + 1
        raise InputError(field, f'{path} is not {"UTF-16" if utf16 else "UTF-8"} text (byte '
                                f'0x{data[start]:02x} at line {line})') from None


def _where(error):
    mark = getattr(error, 'problem_mark', None)
    where = f' at line {mark.line + 1}' if mark is not None else ''
    problem = getattr(error, 'problem', None) or getattr(error, 'reason', None)
    context = getattr(error, 'context', None)
    if problem and context and problem.startswith('but '):
        problem = f'{context}, {problem}'  # 'expected a single document, but found another'
    return f'{where}: {shown(problem, 100, quote=False)}' if problem else where


def check_nodes(root_node: Node, field: str, path: str | os.PathLike,
                root: str = '') -> dict[int, str]:
    """InputError naming ``field`` if the composed file nests deeper than MAX_DEPTH, refers
    to itself through an alias, or makes its aliases repeat more than MAX_REPEATED values.
    Returns the dotted path of each mapping node, by ``id``, for the error messages."""
    # Each distinct list or mapping once (aliases share it), without recursion: its expanded
    # size and height from those of its children.
    size, height, paths, open_nodes = {}, {}, {}, set()
    own = 0  # values in the file itself
    stack = [(root_node, 1, root, None)]
    while stack:
        node, depth, where, children = stack.pop()
        key = id(node)
        if children is not None:  # its children are done
            open_nodes.discard(key)
            scalars = _count(node) - len(children)
            size[key] = 1 + scalars + sum(size[id(child)] for child, _ in children)
            height[key] = 1 + max((height[id(child)] for child, _ in children), default=0)
            own += 1 + scalars
        elif not isinstance(node, (SequenceNode, MappingNode)):
            size[key], height[key] = 1, 1
            own += 1
        elif key in open_nodes:
            raise InputError(field, f'{path}: an alias refers to itself at {where or "the top"}')
        elif key in size:
            if depth + height[key] - 1 > MAX_DEPTH:
                raise InputError(field, f'{path} nests deeper than {MAX_DEPTH} levels')
        else:
            if depth > MAX_DEPTH:
                raise InputError(field, f'{path} nests deeper than {MAX_DEPTH} levels')
            if isinstance(node, MappingNode):
                paths.setdefault(key, where)
            open_nodes.add(key)
            children = _containers(node, where)
            stack.append((node, depth, where, children))
            stack.extend((child, depth + 1, inner, None) for child, inner in children)
    if size[id(root_node)] - own > MAX_REPEATED:
        raise InputError(field, f'{path}: its aliases repeat more than {MAX_REPEATED} values')
    return paths


def _count(node):
    """The number of child nodes of a list or mapping (keys and values)."""
    return len(node.value) * (2 if isinstance(node, MappingNode) else 1)


def _containers(node, where):
    """(child list or mapping, its dotted path) of a composed list or mapping."""
    if isinstance(node, SequenceNode):
        return [(child, f'{where}[{i}]') for i, child in enumerate(node.value)
                if not isinstance(child, ScalarNode)]
    return [item for key, value in node.value
            for item in ((key, where), (value, _dotted(where, key)))
            if not isinstance(item[0], ScalarNode)]


def _dotted(where, key):
    name = shown(key.value, quote=False) if isinstance(key, ScalarNode) else '?'
    return f'{where}.{name}' if where else name


def check_unique_keys(loader: yaml.BaseLoader, root_node: Node, paths: dict[int, str],
                      path: str | os.PathLike) -> None:
    """InputError naming the key (its dotted path) where a mapping gives a key twice, which
    YAML loaders resolve silently by keeping the last value (merged keys ``<<`` may be
    overridden: that is what they are for)."""
    seen_nodes = set()
    stack = [root_node]
    while stack:
        node = stack.pop()
        if id(node) in seen_nodes or isinstance(node, ScalarNode):
            continue
        seen_nodes.add(id(node))
        if isinstance(node, SequenceNode):
            stack.extend(node.value)
            continue
        lines = {}
        for key_node, value_node in node.value:
            stack.append(value_node)
            if key_node.tag == MERGE_TAG or not isinstance(key_node, ScalarNode):
                continue
            key = loader.construct_object(key_node)
            line = key_node.start_mark.line + 1
            if key in lines:
                name = _dotted(paths.get(id(node), ''), key_node)
                where = f'lines {lines[key]} and {line}' if lines[key] != line else f'line {line}'
                raise InputError(name, f'is given twice in {path} ({where}); give it once')
            lines[key] = line


def section(config: dict, name: str, allowed: Collection[str], required: Iterable[str] = (),
            parent: str = '') -> dict:
    """The mapping ``config[name]`` (empty if absent), with only ``allowed`` keys and all
    ``required`` ones. ``parent`` is the dotted path of ``config`` in the file, for the
    error messages."""
    path = f'{parent}.{name}' if parent else name
    value = config.get(name, {})
    if not isinstance(value, dict):
        raise InputError(path, f'must be a mapping, got {type(value).__name__}')
    for key in value:
        if key not in allowed:
            raise InputError(f'{path}.{shown(key, quote=False)}',
                             f'unknown key (allowed: {", ".join(sorted(allowed))})')
    for key in required:
        if key not in value:
            raise InputError(f'{path}.{key}', 'is required')
    return value


def check_sections(config: dict, allowed: Collection[str]) -> None:
    """InputError for a top-level section not in ``allowed``."""
    for key in config:
        if key not in allowed:
            raise InputError(shown(key, quote=False),
                             f'unknown section (allowed: {", ".join(sorted(allowed))})')
