"""The ROS arguments of a kdf command (from ``--ros-args`` on), checked before any work: what
rcl accepts, parsed in plain Python so that a bad one is one line naming it (rcl's own error
is an RCLError at ``rclpy.init``, after a command may have worked for a while), and the node
and parameter names they address checked against the nodes of the process.

Accepted, as rcl (Jazzy) does: ``-p``/``--param [NODE:]NAME:=VALUE`` (VALUE in YAML),
``--params-file FILE``, ``-r``/``--remap [NODE:]FROM:=TO``, ``--log-level [LOGGER:=]LEVEL``,
``--log-file-name NAME``, ``-e``/``--enclave /PATH``, ``--enable-`` and ``--disable-``
``stdout-logs``, ``rosout-logs``, ``external-lib-logs``; ``--ros-args`` opens a section of
ROS arguments, ``--`` closes it."""
import os
import re
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from kdf_sim.common.validation import InputError, shown

FIELD = '--ros-args'
TOKEN = r'[A-Za-z_][A-Za-z0-9_]*'
PARAMETER = re.compile(rf'(?:(?P<node>{TOKEN}):)?(?P<name>{TOKEN}(?:\.{TOKEN})*):=(?P<value>.+)',
                       re.DOTALL)
NAME = rf'(?:/|~/)?{TOKEN}(?:/{TOKEN})*'
REMAP = re.compile(rf'(?:(?P<node>{TOKEN}):)?(?P<from>(?:rostopic://|rosservice://)?{NAME}'
                   rf'|__node|__name|__ns):=(?P<to>\S+)')
ENCLAVE = re.compile(rf'/(?:{TOKEN}(?:/{TOKEN})*)?')
LEVELS = ('debug', 'info', 'warn', 'error', 'fatal', 'unset')
VALUE_FLAGS = {'-p': 'param', '--param': 'param', '--params-file': 'params_file',
               '-r': 'remap', '--remap': 'remap', '--log-level': 'log_level',
               '--log-file-name': 'log_file_name', '-e': 'enclave', '--enclave': 'enclave',
               '--log-config-file': 'log_config_file'}
SWITCHES = {f'--{state}-{what}' for state in ('enable', 'disable')
            for what in ('stdout-logs', 'rosout-logs', 'external-lib-logs')}
# The nodes of kdf: a parameter file for a graph of several processes may set them all.
KDF_NODES = ('kdf_sim', 'kdf_control', 'kdf_analysis', 'kdf_replay', 'kdf_run_monitor',
             'kdf_foxglove')
# Parameters every rclpy node has besides its own.
BUILT_IN = ('use_sim_time', 'start_type_description_service')
MAX_PARAMS_FILE = 16 * 2 ** 20  # bytes
MAX_DOMAIN = 232  # the largest ROS domain id DDS takes


@dataclass
class RosArguments:
    """What the ROS arguments set: parameters (node or None, name, value as text), parameter
    files, remaps (node or None, from, to)."""

    parameters: list = field(default_factory=list)
    parameter_files: list = field(default_factory=list)
    remaps: list = field(default_factory=list)

    @property
    def renames_nodes(self) -> bool:
        """Whether a remap renames a node or its namespace (node names then differ)."""
        return any(source in ('__node', '__name', '__ns') for _, source, _ in self.remaps)


def parse(args: Sequence[str]) -> RosArguments:
    """The ROS arguments of ``args`` (``--ros-args`` and what follows; a leading program
    name is allowed); InputError naming the first bad one."""
    result = RosArguments()
    items = list(args)
    if items and items[0] != '--ros-args' and not items[0].startswith('-'):
        items = items[1:]  # the program name
    inside, i = False, 0
    while i < len(items):
        arg = items[i]
        i += 1
        if arg == '--ros-args':
            inside = True
        elif not inside:
            raise InputError(FIELD, f'{shown(arg)} is not a ROS argument (after "--", which '
                                    "ends them); kdf's own options go before --ros-args")
        elif arg == '--':
            inside = False
        elif arg in SWITCHES:
            continue
        elif arg in VALUE_FLAGS:
            if i >= len(items) or items[i] in ('--ros-args', '--', *VALUE_FLAGS, *SWITCHES):
                raise InputError(FIELD, f'{arg} needs a value ({_needs(VALUE_FLAGS[arg])})')
            _value(result, arg, items[i])
            i += 1
        else:
            raise InputError(FIELD, f'{shown(arg)} is not a ROS argument (known: -p, -r, '
                                    '--params-file, --log-level, -e, --log-file-name, '
                                    '--enable/--disable-stdout-logs, ...)')
    return result


def _needs(kind):
    return {'param': 'NAME:=VALUE or NODE:NAME:=VALUE', 'params_file': 'a YAML file',
            'remap': 'FROM:=TO or NODE:FROM:=TO', 'log_level': 'a level or LOGGER:=LEVEL',
            'log_file_name': 'a name', 'enclave': 'an absolute path /...',
            'log_config_file': 'a file'}[kind]


def _value(result, flag, value):
    kind = VALUE_FLAGS[flag]
    if kind == 'param':
        match = PARAMETER.fullmatch(value)
        if not match:
            raise InputError(FIELD, f'{flag} {shown(value)}: must be NAME:=VALUE or '
                                    'NODE:NAME:=VALUE (names of letters, digits and _, '
                                    'parts of a NAME joined by ".")')
        _check_yaml(flag, value, match['value'])
        result.parameters.append((match['node'], match['name'], match['value']))
    elif kind == 'params_file':
        result.parameter_files.append(value)
    elif kind == 'remap':
        match = REMAP.fullmatch(value)
        if not match or (match['from'] == '__ns' and not match['to'].startswith('/')):
            raise InputError(FIELD, f'{flag} {shown(value)}: must be FROM:=TO or NODE:FROM:=TO '
                                    '(topic or service names; __node:=NAME, __ns:=/NAMESPACE)')
        result.remaps.append((match['node'], match['from'], match['to']))
    elif kind == 'log_level':
        level = value.rsplit(':=', 1)[-1]
        if level.lower() not in LEVELS or (':=' in value and not value.split(':=')[0]):
            raise InputError(FIELD, f'{flag} {shown(value)}: must be a level or LOGGER:=LEVEL, '
                                    f'a level one of {", ".join(LEVELS)}')
    elif kind == 'enclave':
        if not ENCLAVE.fullmatch(value):
            raise InputError(FIELD, f'{flag} {shown(value)}: must be an absolute path, /NAME/...')
    elif kind == 'log_config_file':
        raise InputError(FIELD, f'{flag}: not supported by the logging of this installation '
                                '(spdlog takes no configuration file)')


def _check_yaml(flag, rule, text):
    import yaml
    try:
        value = yaml.safe_load(text)
    except yaml.constructor.ConstructorError:
        return  # a tag rcl reads its own way
    except yaml.YAMLError:
        raise InputError(FIELD, f'{flag} {shown(rule)}: the value is not valid YAML') from None
    if isinstance(value, dict):
        raise InputError(FIELD, f'{flag} {shown(rule)}: the value must be a number, a bool, '
                                'a string or a list of one of them, not a mapping')


def check(args: Sequence[str], nodes: Mapping[str, Collection[str]] | None = None,
          program: str = 'kdf') -> RosArguments:
    """Parses ``args`` and checks the parameter files (each readable, a YAML mapping of node
    names, each with ``ros__parameters``) and, given ``nodes`` ({node name: its parameter
    names}), that every node named and every parameter set belongs to one of them. Last,
    rcl's own parser reads them (what it refuses is one line too)."""
    domain_id()
    result = parse(args)
    for path in result.parameter_files:
        _check_file(path, result, nodes)
    if nodes is not None and not result.renames_nodes:
        for node, name, _ in result.parameters:
            _check_name(node, name, nodes, f'{FIELD}: -p {shown(node, quote=False)}:...')
    _check_with_rcl(args, program)
    return result


def domain_id() -> int | None:
    """The ROS domain of ``ROS_DOMAIN_ID`` (None if it is not set or empty); InputError
    unless it is a whole number in [0, MAX_DOMAIN] (rcl would fail at start, DDS at the first
    participant)."""
    text = os.environ.get('ROS_DOMAIN_ID', '')
    if not text:
        return None
    domain = int(text) if text.isascii() and text.isdigit() else -1
    if not 0 <= domain <= MAX_DOMAIN:
        raise InputError('ROS_DOMAIN_ID', f'must be a whole number in [0, {MAX_DOMAIN}], got '
                                          f'{shown(text)}')
    return domain


def _check_file(path, result, nodes):
    from kdf_sim.common.config import load_config
    where = f'--params-file {_tail(path)}'
    file = Path(path)
    if not file.is_file():
        raise InputError(where, 'is a folder, not a file' if file.is_dir() else 'no such file')
    if file.stat().st_size > MAX_PARAMS_FILE:
        raise InputError(where, f'larger than {MAX_PARAMS_FILE // 2 ** 20} MB')
    content = load_config(file, where, 'a mapping of node names')
    for key, value in content.items():
        _check_entry(where, str(key), value, result, nodes, 0)


def _tail(path, limit=80):
    """A path for a message: whole up to ``limit`` characters, else its end (the file's
    name), on one line."""
    text = shown(str(path)[-limit:], limit + 3, quote=False)
    return text if len(str(path)) <= limit else '...' + text


def _check_entry(where, path, value, result, nodes, depth):
    """One entry of a parameter file: ``node: {ros__parameters: {...}}``, or a namespace
    holding such entries."""
    if not isinstance(value, dict):
        raise InputError(f'{where}: {shown(path, quote=False)}',
                         'is a value outside ros__parameters (NODE: {ros__parameters: {NAME: '
                         'VALUE}})' if depth else 'must be a mapping with ros__parameters')
    if 'ros__parameters' not in value:
        if depth > 8 or not value:
            raise InputError(f'{where}: {shown(path, quote=False)}', 'has no ros__parameters')
        for key, inner in value.items():
            _check_entry(where, f'{path}/{key}', inner, result, nodes, depth + 1)
        return
    parameters = value['ros__parameters']
    if not isinstance(parameters, dict):
        raise InputError(f'{where}: {shown(path, quote=False)}.ros__parameters',
                         'must be a mapping of parameter: value')
    node = path.strip('/').rsplit('/', 1)[-1]
    if nodes is None or result.renames_nodes or '*' in path:
        return
    for name in _names(parameters):
        _check_name(node, name, nodes, where)


def _names(parameters, prefix=''):
    """The dotted names of a ``ros__parameters`` mapping (nested mappings are dotted)."""
    for key, value in parameters.items():
        if isinstance(value, dict):
            yield from _names(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}'


def _check_name(node, name, nodes, where):
    import difflib
    if node is not None and node not in nodes:
        if node in KDF_NODES:
            return  # a node of kdf that this process does not run
        close = difflib.get_close_matches(node, sorted(nodes), n=1)
        hint = f'; did you mean {close[0]}?' if close else ''
        raise InputError(where, f'{shown(node, quote=False)} is not a node of this command '
                                f'(its nodes: {", ".join(sorted(nodes))}){hint}')
    declared = set(nodes[node]) if node is not None else set().union(*nodes.values())
    if name in declared or name in BUILT_IN or name.startswith('qos_overrides.'):
        return
    close = difflib.get_close_matches(name, sorted(declared), n=1)
    hint = f'; did you mean {close[0]}?' if close else ''
    owner = node or ' or '.join(sorted(nodes))
    name = shown(name, quote=False)
    raise InputError(f'{node}:{name}' if node else name, f'is not a parameter of {owner}{hint}')


def _check_with_rcl(args, program):
    """rcl's own parse of the arguments, after the checks above: what they let through and
    rcl refuses is one line (rcl's reason, without its source locations)."""
    try:
        from rclpy.utilities import remove_ros_args
    except ImportError:  # no ROS here: the checks above are all
        return
    try:
        remove_ros_args([program, *args] if not args or args[0] != program else list(args))
    except Exception as error:  # rclpy's RCLError and its kinds
        text = str(error).replace('Failed to parse ROS arguments: ', '')
        text = re.split(r', at /|, at [A-Za-z]:', text)[0]
        raise InputError(FIELD, shown(text, 200, quote=False)) from None
