"""Writes the parameter file of each kdf node, src/<package>/config/<executable>.yaml, from the
node's own declarations (its ParameterSpec list): every parameter with its default, and its
description, range and read-only flag as a comment. setup.py installs the files into
share/<package>/config/; test/test_node_config.py fails when one differs from what this
script writes, so a parameter added to a node cannot be missing from its file.

Usage: .venv/bin/python tools/node_config.py            (writes the files that changed)
       .venv/bin/python tools/node_config.py --check    (exit 1 if one is out of date)"""
import importlib
import json
import math
import sys
import textwrap
from pathlib import Path

from kdf_analysis.app.node import NODES, SPECS

ROOT = Path(__file__).resolve().parents[1]
INDENT = '  '
WIDTH = 99  # the project's line length


def nodes():
    """(package, executable, ROS node name, ParameterSpec list) of every kdf node."""
    for name, (module, _) in sorted(NODES.items()):
        node_name, specs_modules = SPECS[name]
        package, executable = module.split('.')[0], module.rsplit('.', 1)[1]
        yield package, executable, node_name, [
            spec for specs_module in specs_modules
            for spec in importlib.import_module(specs_module).PARAMETERS]


def config_path(package, executable):
    return ROOT / 'src' / package / 'config' / f'{executable}.yaml'


def scalar(value):
    """A parameter value as YAML that rcl and PyYAML read as the same type: strings quoted
    (rcl reads a bare off or yes as a bool), doubles always with a point."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return '.nan' if math.isnan(value) else ('.inf' if value > 0 else '-.inf')
        text = repr(value)
        mantissa, e, exponent = text.partition('e')
        return mantissa + ('' if '.' in mantissa else '.0') + e + exponent
    return json.dumps(value)


def value_text(value):
    if isinstance(value, list):
        return '[' + ', '.join(scalar(item) for item in value) + ']'
    return scalar(value)


def comment(spec):
    notes = [spec.description]
    if spec.low is not None or spec.high is not None:
        notes.append(f'range {spec.low:g} .. {spec.high:g}')
    if spec.read_only:
        notes.append('read-only: set at start')
    return '; '.join(notes)


def tree(specs):
    """The specs nested by the dotted parts of their names (ROS's nested parameter names),
    each group where its first parameter is declared."""
    root = {}
    for spec in specs:
        *groups, leaf = spec.name.split('.')
        level = root
        for group in groups:
            level = level.setdefault(group, {})
        level[leaf] = spec
    return root


def lines(level, depth):
    for key, item in level.items():
        pad = INDENT * depth
        if isinstance(item, dict):
            yield f'{pad}{key}:'
            yield from lines(item, depth + 1)
        else:
            yield from textwrap.wrap(comment(item), WIDTH, initial_indent=f'{pad}# ',
                                     subsequent_indent=f'{pad}#   ')
            yield f'{pad}{key}: {value_text(item.default)}'


def render(package, executable, node_name, specs):
    """The text of the parameter file of one node."""
    head = [f'# The parameters of the node {node_name} (ros2 run {package} {executable}), with',
            "# their defaults. Written by tools/node_config.py from the node's declarations:",
            '# change those, then run it. Start the node with a copy holding your values:',
            f'#   ros2 run {package} {executable} --ros-args --params-file my_{executable}.yaml',
            f'{node_name}:',
            f'{INDENT}ros__parameters:']
    return '\n'.join(head + list(lines(tree(specs), 2))) + '\n'


def main(argv):
    check = '--check' in argv
    stale = []
    for package, executable, node_name, specs in nodes():
        path = config_path(package, executable)
        text = render(package, executable, node_name, specs)
        if path.is_file() and path.read_text() == text:
            continue
        stale.append(path)
        if not check:
            path.parent.mkdir(parents=True, exist_ok=True)
            temporary = path.with_suffix('.tmp')
            temporary.write_text(text)
            temporary.replace(path)
    for path in stale:
        print(f'{"out of date" if check else "written"}: {path.relative_to(ROOT)}')
    return 1 if check and stale else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
