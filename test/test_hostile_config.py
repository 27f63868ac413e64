"""Hostile configuration files and values (issue 18): YAML that PyYAML reads otherwise than a
user means it (``1e-1`` as text, ``0720`` as octal, a key given twice keeping the last value),
files that ask for unbounded work (nested aliases, deep nesting, a huge file), text that is not
UTF-8, and values beyond physical ranges in every section kdf reads (``transfer:``, ``synth:``,
``table:``'s design, ``run:``, lookup table files). Each gives one line on stderr naming the
field and the allowed range or kind, exit 2, no traceback, no file written, no process left;
the values a user means are read as meant. A Hypothesis fuzz test of ``load_config`` and the
section readers: every outcome is a value or an InputError. ``pytest -s`` prints the
catalogue (the README's configuration catalogue lists the kinds)."""
import copy
import glob
import json
import math
import multiprocessing
import os
import pickle
import re
import tempfile
import time
import warnings

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from harness import run_kdf
from kdf_analysis.app import main as cli
from kdf_analysis.app.common import emit
from kdf_analysis.app.synth import read_synth
from kdf_analysis.app.transfer import read_transfer
from kdf_control.scheduling.lookup import Lookup
from kdf_sim.common.config import MAX_BYTES, load_config
from kdf_sim.common.validation import InputError
from kdf_sim.models.profile import scenario_from_config
from kdf_sim.models.transfer import ideal_transfer

HARMONIC = '{mean: 0.0, harmonics: [{order: 1.5, amplitude: 200.0}]}'
TRANSFER = {'inertia': '0.1', 'speed_rpm': '1700', 'torque': HARMONIC, 'points': '2001'}
SYNTH = {'engine': 'i3_1l0_turbo', 'load': '1.0', 'speed_rpm': '2000', 'points': '64'}
RUN = {'profile': '{time: [0.0, 1.0], speed_rpm: [1500.0, 2000.0], load: [1.0, 1.0]}',
       'duration': '1.0'}
TABLE = {'design': 'i3_1l0_turbo', 'speed_rpm': '[1500.0, 2500.0]', 'load': '[0.5, 1.0]',
         'points': '64', 'workers': '1'}
BASES = {'transfer': TRANSFER, 'synth': SYNTH, 'run': RUN, 'table': TABLE}


def text(kind, base=None, **changes):
    """The YAML text of a ``kind:`` section: its base (or ``base``) with the fields
    ``changes`` (raw YAML text; None removes one)."""
    fields = {**(base or BASES[kind]), **changes}
    return f'{kind}:\n' + ''.join(f'  {k}: {v}\n' for k, v in fields.items() if v is not None)


def bomb(section_text, levels=9):
    """``section_text`` (ending in 'key:') followed by nested aliases: 9^levels strings from
    a few hundred bytes."""
    lines = ['    - &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for previous, name in zip('abcdefghijklmno'[:levels - 1], 'bcdefghijklmnop'[:levels - 1],
                              strict=True):
        lines.append(f'    - &{name} [' + ','.join([f'*{previous}'] * 9) + ']')
    return section_text + '\n' + '\n'.join(lines) + '\n'


T_HEAD = 'transfer:\n  speed_rpm: 1700\n  engine: i3_1l0_turbo\n  inertia:'
TOO_MANY = '{harmonics: [' + ', '.join(['{order: 1.5, amplitude: 1.0}'] * 1001) + ']}'

# (kind, what, file content (text, or bytes as written), the field the line must name, a
# part of the rest of the line)
CASES = [
    # The reader of every YAML file (shown on transfer --config).
    ('transfer', 'a key given twice', text('transfer') + '  inertia: 0.2\n', 'transfer.inertia',
     'given twice'),
    ('transfer', 'a section given twice', text('transfer') + 'transfer: {}\n', 'transfer',
     'given twice'),
    ('transfer', 'a key given twice in a flow mapping',
     text('transfer', torque='{mean: 0, mean: 1, harmonics: []}'), 'transfer.torque.mean',
     'given twice'),
    ('transfer', 'nested aliases (a 400-byte bomb)', bomb(T_HEAD), '--config', 'aliases repeat'),
    ('transfer', 'an alias that refers to itself', 'transfer: &a {inertia: *a}\n', '--config',
     'refers to itself'),
    ('transfer', 'a merge key that merges itself', 'transfer: &a {<<: *a}\n', '--config',
     'refers to itself'),
    ('transfer', 'nesting 500 deep', 'transfer: ' + '[' * 500 + ']' * 500 + '\n', '--config',
     'deeper than 32'),
    ('transfer', 'nesting 5000 deep', 'transfer: ' + '[' * 5000 + ']' * 5000 + '\n', '--config',
     'not valid YAML'),
    ('transfer', 'bytes that are not UTF-8', text('transfer').encode() + b'# \xff\xfe\n',
     '--config', 'not UTF-8'),
    ('transfer', 'a NUL byte', text('transfer').encode() + b'\x00\n', '--config',
     'not valid YAML'),
    ('transfer', 'a file over 16 MiB', text('transfer') + '#' * MAX_BYTES + '\n', '--config',
     'larger than 16 MiB'),
    ('transfer', 'a tag that its value does not match', text('transfer', inertia='!!int abc'),
     '--config', "cannot read 'abc'"),
    ('transfer', 'an empty explicit float', text('transfer', inertia="!!float ''"), '--config',
     'not valid YAML'),
    ('transfer', 'a Python object tag', 'transfer: !!python/object:os.system {}\n', '--config',
     'not valid YAML'),
    ('transfer', 'two documents', text('transfer') + '---\n' + text('transfer'), '--config',
     'another document'),
    ('transfer', 'a tab for indentation', 'transfer:\n\tinertia: 0.1\n', '--config', 'line 2'),
    ('transfer', 'a list, not a mapping', '- transfer\n', '--config', 'mapping of sections'),
    ('transfer', 'a key with a line break', text('transfer') + '  "in\\nertia": 1\n',
     'transfer.in\\nertia', 'unknown key'),
    ('transfer', 'a 100 kB text for a number', text('transfer', inertia='x' * 100_000),
     'transfer.inertia', 'must be a number'),
    ('transfer', 'a 4000-digit integer', text('transfer', inertia='9' * 4000), 'transfer.inertia',
     'must be finite'),
    ('transfer', 'a 5000-digit integer', text('transfer', inertia='9' * 5000), '--config',
     'cannot read'),
    # transfer: values
    ('transfer', 'inertia 1e308', text('transfer', inertia='1e308'), 'transfer.inertia',
     '[1e-06, 10000] kg m^2'),
    ('transfer', 'inertia 1e-300', text('transfer', inertia='1e-300'), 'transfer.inertia',
     '[1e-06, 10000] kg m^2'),
    ('transfer', 'inertia .inf', text('transfer', inertia='.inf'), 'transfer.inertia',
     'finite'),
    ('transfer', 'inertia a list', text('transfer', inertia='[0.1]'), 'transfer.inertia',
     'must be a number'),
    ('transfer', 'points 10001.5', text('transfer', points='10001.5'), 'transfer.points',
     'whole number'),
    ('transfer', 'points 1e9', text('transfer', points='1e9'), 'transfer.points',
     '[11, 1e+06]'),
    ('transfer', 'points true', text('transfer', points='true'), 'transfer.points',
     'must be a number'),
    ('transfer', 'period 1e-300', text('transfer', period='1e-300'), 'transfer.period',
     '[0.00628319, 25.1327] rad'),
    ('transfer', 'speed 1e-300 rpm', text('transfer', speed_rpm='1e-300'), 'transfer.speed_rpm',
     '[1, 20000] rpm'),
    ('transfer', 'speed 1e6 rpm', text('transfer', speed_rpm='1e6'), 'transfer.speed_rpm',
     '[1, 20000] rpm'),
    ('transfer', 'engine a list', text('transfer', torque=None, engine='[a]'),
     'transfer.engine', 'not a built-in engine'),
    ('transfer', 'amplitude 1e308',
     text('transfer', torque='{harmonics: [{order: 1.5, amplitude: 1e308}]}'),
     'transfer.torque.harmonics[0].amplitude', '[-1e+07, 1e+07] N m'),
    ('transfer', 'mean 1e308', text('transfer', torque='{mean: 1e308, harmonics: []}'),
     'transfer.torque.mean', '[-1e+07, 1e+07] N m'),
    ('transfer', 'order 1e-300',
     text('transfer', torque='{harmonics: [{order: 1e-300, amplitude: 1}]}'),
     'transfer.torque.harmonics[0].order', '[0.001, 1000]'),
    ('transfer', 'phase 1e300',
     text('transfer', torque='{harmonics: [{order: 1.5, amplitude: 1, phase: 1e300}]}'),
     'transfer.torque.harmonics[0].phase', '[-1000, 1000] rad'),
    ('transfer', 'orders whose common period is too long',
     text('transfer', torque='{harmonics: [{order: 1.5, amplitude: 1}, '
                             '{order: 1.001, amplitude: 1}]}'),
     'transfer.torque.harmonics', 'give transfer.period'),
    ('transfer', '1001 harmonics', text('transfer', torque=TOO_MANY), 'transfer.torque.harmonics',
     'at most 1000'),
    # synth: values
    ('synth', 'equal free bounds', text('synth', free='{flywheel: [0.1, 0.1]}'),
     'synth.free.flywheel', 'must increase'),
    ('synth', 'a free bound 1.0e+308', text('synth', free='{flywheel: [0.02, 1.0e+308]}'),
     'synth.free.flywheel[1]', '[1e-06, 10000] kg m^2'),
    ('synth', 'free bounds reversed', text('synth', free='{flywheel: [0.2, 0.02]}'),
     'synth.free.flywheel', 'must increase'),
    ('synth', 'a free bound text', text('synth', free='{flywheel: [a, 0.2]}'),
     'synth.free.flywheel[0]', 'must be a number'),
    ('synth', 'a free bound NaN', text('synth', free='{rod_length: [.nan, 0.2]}'),
     'synth.free.rod_length[0]', 'finite'),
    ('synth', 'a free length of 1 km', text('synth', free='{rod_length: [0.05, 1000]}'),
     'synth.free.rod_length[1]', '[0.0001, 10] m'),
    ('synth', 'eccentricity as a free design parameter',
     text('synth', free='{eccentricity: [0, 0.002]}'), 'synth.free.eccentricity',
     'not a parameter'),
    ('synth', 'a number as a free parameter', text('synth', free='{1: [0, 0.002]}'),
     'synth.free.1', 'not a parameter'),
    ('synth', 'points 720.5', text('synth', points='720.5'), 'synth.points', 'whole number'),
    ('synth', 'points 1e5', text('synth', points='1e5'), 'synth.points', '[16, 10000]'),
    ('synth', 'a number as an override', text('synth', overrides='{1: 2}'), 'synth.overrides.1',
     'not a parameter'),
    ('synth', 'branch true', text('synth', overrides='{branch: true}'),
     'synth.overrides.mechanism.branch', '+1 or -1'),
    ('synth', 'r_cg 1e308', text('synth', overrides='{r_cg: 1e308}'),
     'synth.overrides.mechanism.r_cg', '[0.0001, 10] m'),
    ('synth', 'flywheel 1e308', text('synth', overrides='{flywheel: 1e308}'),
     'synth.overrides.masses.flywheel', '[1e-06, 10000] kg m^2'),
    ('synth', 'rod mass 1e5 kg', text('synth', overrides='{rod_mass: 1e5}'),
     'synth.overrides.masses.rod_mass', '[0, 10000] kg'),
    ('synth', 'e_max 1e-300', text('synth', overrides='{eccentricity_max: 1e-300}'),
     'synth.overrides.design.eccentricity_max', '[1e-06, 0.024] m'),
    ('synth', 'design a list', text('synth', design='[x]'), 'synth.design',
     'no built-in KDF design'),
    ('synth', 'load NaN', text('synth', load='.nan'), 'synth.load', 'finite'),
    # table: the design's values (the grid, points and workers: see test_table_*)
    ('table', 'override rod mass 1e308', text('table', overrides='{rod_mass: 1e308}'),
     'table.overrides.masses.rod_mass', '[0, 10000] kg'),
    ('table', 'design a mapping', text('table', design='{a: 1}'), 'table.design',
     'no built-in KDF design'),
    ('table', 'a number as an override', text('table', overrides='{null: 2}'),
     'table.overrides.None', 'not a parameter'),
    # run: values
    ('run', 'duration 1e308', text('run', duration='1e308'), 'run.duration', '(0, 1e+06] s'),
    ('run', 'duration .inf', text('run', duration='.inf'), 'run.duration', 'finite'),
    ('run', 'a time 1e308', text('run', duration=None, profile='{time: [0, 1e308], speed_rpm: '
                                                               '[1e3, 1e3], load: [1, 1]}'),
     'run.profile.time[1]', '[0, 1e+06] s'),
    ('run', 'a time -1e308', text('run', profile='{time: [-1e308, 1], speed_rpm: [1e3, 1e3], '
                                                 'load: [1, 1]}'),
     'run.profile.time[0]', '[0, 1e+06] s'),
    ('run', 'a speed 1e-300 rpm', text('run', profile='{time: [0, 1], speed_rpm: [1e-300, 1e3], '
                                                      'load: [1, 1]}'),
     'run.profile.speed_rpm[0]', '[1, 20000] rpm'),
    ('run', 'a load true', text('run', profile='{time: [0, 1], speed_rpm: [1e3, 1e3], '
                                               'load: [1, true]}'),
     'run.profile.load[1]', 'must be a number'),
    ('run', '100001 breakpoints',
     text('run', profile='{time: [' + ', '.join(['0'] * 100_001) + '], speed_rpm: [1e3], '
                         'load: [1]}'),
     'run.profile', 'at most 100000 breakpoints'),
    ('run', 'a key given twice in the profile',
     text('run', profile='{time: [0], speed_rpm: [1e3], load: [1], time: [1]}'),
     'run.profile.time', 'given twice'),
]


def changed(data, path, value):
    """A deep copy of ``data`` with the key at the dotted ``path`` set to ``value``."""
    data = copy.deepcopy(data)
    *parents, last = path.split('.')
    node = data
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node[key]
    node[int(last) if isinstance(node, list) else last] = value
    return data


# Changes to a lookup table file (kdf run --table): (what, path, value, field, part of the line)
TABLE_FILE_CASES = [
    ('e_max 1e308', 'eccentricity_max', 1e308, 'table.eccentricity_max', '[1e-06, 1] m'),
    ('phase_period 1e308', 'phase_period', 1e308, 'table.phase_period', 'rad'),
    ('phase_period not that of the design', 'phase_period', 1.0, 'table.phase_period',
     '2 pi / i = 4.1887902 rad'),
    ('a phase 1e308', 'phase.0', [1e308, 0.0], 'table.phase[0][0]', '[-1000, 1000] rad'),
    ('a cell true', 'eccentricity.0', [True, 0.001], 'table.eccentricity[0][0]',
     'must be a number'),
    ('a negative speed', 'speed_rpm', [-1e308, 2500.0], 'table.speed_rpm[0]', '[1, 20000] rpm'),
    ('a load of 2', 'load', [0.5, 2.0], 'table.load[1]', '[0, 1]'),
    ('a load axis of text', 'load', 'full', 'table.load', 'list of numbers'),
    ('a load axis of mappings', 'load', {'a': 1}, 'table.load', 'list of numbers'),
    ('another format', 'format', 'kdf lookup table 2', 'table.format', 'kdf lookup table 1'),
    ('branch true', 'geometry.branch', True, 'table.mechanism.branch', '+1 or -1'),
    ('r_pg 1e308', 'geometry.r_pg', 1e308, 'table.mechanism.r_pg', '[0.0001, 10] m'),
    ('saturated not a grid', 'saturated', 'x', 'table.saturated', '2 x 2'),
    ('saturated of numbers', 'saturated', [[0, 1], [1, 0]], 'table.saturated[0][0]',
     'true or false'),
    ('a residual -1', 'relative_residual.1', [0.1, -1.0], 'table.relative_residual[1][1]',
     '[0, 1e+06]'),
]


def kdf(argv, capsys):
    """(exit code, stderr lines, stdout) of kdf run in this process."""
    code = cli.main(argv)
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines()
             if line.strip() and not re.match(r'^kdf \w+:\s+\d+%', line)]
    return code, lines, captured.out


def assert_one_line(code, lines, field, part):
    assert code == 2, lines
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith('kdf: error: ') and field in line and part in line, line
    assert 'Traceback' not in line and 'internal error' not in line
    assert len(line) < 400, line  # never the whole value


def argv_for(kind, path, tmp_path):
    return {'transfer': ['transfer', '--config', path, '--plot', str(tmp_path / 'plot.png')],
            'synth': ['synth', '--config', path, '--plot', str(tmp_path / 'plot.png')],
            'table': ['table', '--config', path, '--output', str(tmp_path / 'out.yaml'),
                      '--no-progress'],
            'run': ['run', '--config', path, '--no-baseline', '--out', str(tmp_path / 'out')],
            'lookup': ['run', '--table', path, '--no-baseline', '--out',
                       str(tmp_path / 'out')]}[kind]


def assert_nothing_left(tmp_path, inputs):
    """No file written beside the inputs (folders may have been made), no crash log of this
    process, no child process."""
    written = [p for p in tmp_path.rglob('*') if p.is_file() and p.name not in inputs]
    assert written == []
    assert glob.glob(os.path.join(tempfile.gettempdir(), f'kdf-crash-*-{os.getpid()}.log')) == []
    assert multiprocessing.active_children() == []


def write(path, content):
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding='utf-8')


@pytest.mark.parametrize('kind, what, content, field, part', CASES,
                         ids=[f'{c[0]}: {c[1]}' for c in CASES])
def test_hostile_config_gives_one_line(kind, what, content, field, part, tmp_path, capsys):
    path = tmp_path / 'config.yaml'
    write(path, content)
    start = time.monotonic()
    code, lines, _ = kdf(argv_for(kind, str(path), tmp_path), capsys)
    assert_one_line(code, lines, field, part)
    assert time.monotonic() - start < 10  # the alias bomb took 51 s and 4.5 GB
    assert_nothing_left(tmp_path, {'config.yaml'})
    print(f'\n{kind + " --config":18} {what:40} -> {lines[0]}')


@pytest.mark.parametrize('what, path, value, field, part', TABLE_FILE_CASES,
                         ids=[c[0] for c in TABLE_FILE_CASES])
def test_hostile_lookup_table_gives_one_line(what, path, value, field, part, table_file,
                                             tmp_path, capsys):
    bad = tmp_path / 'table.yaml'
    bad.write_text(yaml.safe_dump(changed(table_file, path, value)))
    code, lines, _ = kdf(argv_for('lookup', str(bad), tmp_path), capsys)
    assert_one_line(code, lines, field, part)
    assert_nothing_left(tmp_path, {'table.yaml'})
    print(f'\nlookup table file  {what:40} -> {lines[0]}')


@pytest.mark.parametrize('what, content, field, part', [
    ('a key given twice', 'eccentricity: [[0.0]]\n', 'table.eccentricity', 'given twice'),
    ('nested aliases', bomb('x:', levels=7).replace('    - ', '  - '), 'table', 'aliases repeat'),
])
def test_a_lookup_table_file_is_read_by_the_same_reader(what, content, field, part, table_file,
                                                        tmp_path, capsys):
    bad = tmp_path / 'table.yaml'
    bad.write_text(yaml.safe_dump(table_file) + content)
    code, lines, _ = kdf(argv_for('lookup', str(bad), tmp_path), capsys)
    assert_one_line(code, lines, field, part)
    print(f'\nlookup table file  {what:40} -> {lines[0]}')


def test_the_examples_of_the_issue_through_the_real_command(tmp_path):
    # The alias bomb and a non-UTF-8 file as a user runs them: one line, exit 2, at once.
    cases = [(bomb(T_HEAD), '--config', 'aliases repeat'),
             (text('transfer').encode() + b'# \xff\n', '--config', 'not UTF-8'),
             (text('synth', free='{flywheel: [0.1, 0.1]}'), 'synth.free.flywheel',
              'must increase')]
    for i, (content, field, part) in enumerate(cases):
        path = tmp_path / f'c{i}.yaml'
        write(path, content)
        start = time.monotonic()
        command = 'synth' if 'synth' in field else 'transfer'
        result = run_kdf([command, '--config', str(path)], timeout=60)
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert_one_line(result.returncode, lines, field, part)
        assert result.stdout == '' and time.monotonic() - start < 30


def json_of(argv, capsys):
    code, lines, out = kdf(argv + ['--json'], capsys)
    assert code == 0, lines
    return json.loads(out)


def test_numbers_are_read_as_a_user_means_them(tmp_path, capsys):
    # 1e-1 and 17E2 are numbers (PyYAML makes them text), 02001 is 2001 (not octal), 1e3 a
    # whole number of points; the results equal those of the plain spellings.
    plain, spelt = tmp_path / 'plain.yaml', tmp_path / 'spelt.yaml'
    plain.write_text(text('transfer', inertia='0.1', speed_rpm='1700', points='2001'))
    spelt.write_text(text('transfer', inertia='1e-1', speed_rpm='17E2', points='02001'))
    a = json_of(['transfer', '--config', str(plain)], capsys)
    b = json_of(['transfer', '--config', str(spelt)], capsys)
    assert a == b and a['points'] == 2001 and a['inertia_kg_m2'] == 0.1
    plain.write_text(text('synth', overrides='{flywheel: 0.1, rod_centre: 0.5}'))
    spelt.write_text(text('synth', overrides='{flywheel: 1e-1, rod_centre: .5}'))
    assert (json_of(['synth', '--config', str(plain)], capsys)
            == json_of(['synth', '--config', str(spelt)], capsys))
    data = load_config(write_and(tmp_path / 'n.yaml', 'a: [1e-1, 1E5, -.5, +1.5e3, 0720, 0x10, '
                                                      '1_000, .inf, 1.0e+308, "1e-1", 1e999]\n'))
    assert data['a'][:8] == [0.1, 1e5, -0.5, 1500.0, 720, 16, 1000, math.inf]
    assert data['a'][8:10] == [1e308, '1e-1'] and data['a'][10] == math.inf


def write_and(path, content):
    write(path, content)
    return path


def test_merge_keys_may_override_and_byte_order_marks_are_followed(tmp_path):
    merged = load_config(write_and(tmp_path / 'm.yaml', 'base: &b {inertia: 0.1, points: 11}\n'
                                                        'transfer: {<<: *b, inertia: 0.2}\n'))
    assert merged['transfer'] == {'inertia': 0.2, 'points': 11}
    for encoding in ('utf-8-sig', 'utf-16'):
        path = write_and(tmp_path / f'{encoding}.yaml', 'transfer: {inertia: 1e-1}\n'.encode(
            encoding))
        assert load_config(path) == {'transfer': {'inertia': 0.1}}
    assert load_config(write_and(tmp_path / 'e.yaml', '# nothing\n')) == {}


def test_an_input_error_crosses_processes_whole():
    # A worker's InputError is pickled back to the parent (it could not be unpickled before).
    error = pickle.loads(pickle.dumps(InputError('table.points', 'must be a whole number')))
    assert isinstance(error, InputError) and error.field == 'table.points'
    assert str(error) == 'table.points: must be a whole number'


def test_emit_prints_strict_json(capsys):
    emit({'a': math.nan, 'b': [math.inf, -math.inf], 'c': np.float64(1.5), 'd': np.arange(2),
          'e': {'f': np.float32('nan')}}, True)
    out = capsys.readouterr().out

    def refuse(name):
        raise AssertionError(f'{name} in the JSON')
    assert json.loads(out, parse_constant=refuse) == {'a': None, 'b': [None, None], 'c': 1.5,
                                                      'd': [0, 1], 'e': {'f': None}}


# --- the fuzz test of the readers ---

SCALARS = ['0', '1', '-1', '0.1', '1e-1', '1E5', '-.5', '.5', '1.0e+308', '1e308', '-1e308',
           '1e-300', '.nan', '.inf', '-.inf', 'true', 'no', 'null', '~', "''", '"1e-1"', 'x' * 70,
           '0720', '0x1f', '0b11', '1_000', '1:30', '2001-12-14', '9' * 400, '!!int x',
           '!!float y', '!!binary aGk=', '!!str 1', '&a 1', '*a', '*b', '[]', '{}', '[1, 2]',
           '{a: 1}', '[[1, 2], [3, 4]]', '10001.5', '1e4', 'i3_1l0_turbo', 'v12', '!!set {a}']
KEYS = ['transfer', 'synth', 'run', 'table', 'inertia', 'speed_rpm', 'period', 'torque',
        'engine', 'load', 'points', 'design', 'overrides', 'free', 'profile', 'duration', 'time',
        'mean', 'harmonics', 'order', 'amplitude', 'phase', 'flywheel', 'rod_length', 'branch',
        'eccentricity_max', '<<', '? [a]', '"a\\nb"', 'speed_rpm']
PUNCTUATION = [': ', '\n', '\n  ', '\n    ', '- ', ', ', '[', ']', '{', '}', '&b ', '*b', '#',
               '---\n', '\t', '"', "'", '|\n  x\n', '>\n  x\n', '%YAML 1.1\n', '!', '? ']


SPELT = [('transfer', 'inertia'), ('transfer', 'speed_rpm'), ('transfer', 'period'),
         ('transfer', 'points'), ('transfer', 'torque'), ('transfer', 'engine'),
         ('synth', 'free'), ('synth', 'overrides'), ('synth', 'points'), ('synth', 'design'),
         ('synth', 'load'), ('run', 'profile'), ('run', 'duration')]


def yamlish():
    """Text made of YAML's pieces and kdf's keys and hostile scalars (mostly broken YAML, often
    valid), or a valid file with one field spelt as a hostile scalar or a few characters."""
    piece = st.one_of(st.sampled_from(KEYS), st.sampled_from(SCALARS),
                      st.sampled_from(PUNCTUATION), st.text(max_size=4))
    spelt = st.tuples(st.sampled_from(SPELT), st.one_of(
        st.sampled_from(SCALARS), st.lists(st.sampled_from(SCALARS), max_size=3).map(
            lambda items: '[' + ', '.join(items) + ']'), st.text(max_size=6)))
    return st.one_of(st.lists(piece, max_size=40).map(''.join),
                     spelt.map(lambda s: text(s[0][0], FAST.get(s[0][0]), **{s[0][1]: s[1]})))


# A synth: section with a demand of harmonics (a built-in engine takes 0.2 s to build).
FAST = {'synth': {'torque': HARMONIC, 'speed_rpm': '2000', 'points': '64'}}


def values():
    """Values a field may be given, of every kind, near and beyond every range."""
    number = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.integers(min_value=-10 ** 30, max_value=10 ** 30),
                       st.sampled_from([0, 1, 2, 1e-300, 1e308, -1e308, 0.5, 10001.5, 1e6]))
    key = st.one_of(st.sampled_from(KEYS), st.integers(-2, 2), st.none(), st.booleans())
    leaf = st.one_of(number, st.booleans(), st.none(), st.text(max_size=12),
                     st.sampled_from(['1e-1', 'nan', 'i3_1l0_turbo', 'harmonics']))
    return st.recursive(leaf, lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(key, inner, max_size=3)), max_leaves=8)


# The fields of each section and reader, by their path in the section.
FIELDS = {
    'transfer': ['inertia', 'speed_rpm', 'period', 'points', 'torque', 'torque.mean',
                 'torque.harmonics', 'torque.harmonics.0', 'torque.harmonics.0.order',
                 'torque.harmonics.0.amplitude', 'torque.harmonics.0.phase', '+engine', '+load'],
    'synth': ['speed_rpm', 'torque.harmonics.0.order', 'points', '+design', '+overrides',
              '+overrides.flywheel', '+overrides.rod_length', '+overrides.branch',
              '+overrides.eccentricity_max', '+free', '+free.flywheel', '+free.flywheel.0',
              '+free.r_pg.1'],
    'run': ['profile', 'profile.time', 'profile.time.0', 'profile.speed_rpm',
            'profile.speed_rpm.1', 'profile.load', 'profile.load.0', 'duration'],
    'lookup': ['speed_rpm', 'load', 'eccentricity', 'eccentricity.0', 'eccentricity.0.1',
               'phase.1.0', 'eccentricity_max', 'phase_period', 'format', 'engine', 'geometry',
               'geometry.r_pg', 'geometry.branch', 'masses.flywheel', 'masses.rod_centre',
               'saturated', 'saturated.0.0', 'relative_residual.1'],
}
BASE_SECTIONS = {
    'transfer': {'inertia': 0.1, 'speed_rpm': 1700.0, 'points': 101, 'torque': {
        'mean': 0.0, 'harmonics': [{'order': 1.5, 'amplitude': 200.0, 'phase': 0.0}]}},
    'synth': {'torque': {'harmonics': [{'order': 1.5, 'amplitude': 200.0}]}, 'speed_rpm': 2000.0,
              'points': 32},
    'run': {'profile': {'time': [0.0, 1.0], 'speed_rpm': [1500.0, 2000.0], 'load': [1.0, 1.0]},
            'duration': 1.0},
}


def set_field(data, path, value):
    """``data`` with ``value`` at the dotted ``path`` ('+name': the key added; list indices
    beyond the end: appended), where the path still leads into mappings and lists."""
    *parents, last = path.lstrip('+').split('.')
    node = data
    for key in parents:
        if isinstance(node, list) and key.isdigit() and int(key) < len(node):
            node = node[int(key)]
        elif isinstance(node, dict):
            node = node.setdefault(key, {})
        else:
            return data
    if isinstance(node, list):
        node.append(value) if not last.isdigit() or int(last) >= len(node) else \
            node.__setitem__(int(last), value)
    elif isinstance(node, dict):
        node[last] = value
    return data


def read_section(kind, path):
    """What the command reads from the file at ``path``, checked; the cheap part of the work
    too (transfer at 101 points, a lookup table's interpolation)."""
    config = load_config(path, 'table', 'a lookup table', 'table') if kind == 'lookup' \
        else load_config(path)
    if kind == 'transfer':
        spec = read_transfer(config)
        spec.pop('source')
        return ideal_transfer(**{**spec, 'points': min(spec['points'], 2001)})
    if kind == 'synth':
        return read_synth(config)
    if kind == 'run':
        return scenario_from_config(config)
    return Lookup.from_file(path).at(2000.0, 0.7)


FUZZ = settings(max_examples=150, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])


def outcome(read):
    """Runs ``read()`` with numerical warnings as errors (a warning is a line on stderr): a
    value or an InputError, never another exception. Underflow is no warning (numpy ignores
    it by default: a torque of 1e-300 N m rounds to zero harmlessly)."""
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        with np.errstate(over='raise', invalid='raise', divide='raise', under='ignore'):
            try:
                return read()
            except InputError as error:
                line = str(error)
                assert '\n' not in line and len(line) < 1300
                return error


@settings(max_examples=300, deadline=None, database=None)
@given(yamlish())
def test_fuzz_load_config_text(source):
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'c.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(source)
        result = outcome(lambda: load_config(path))
        assert isinstance(result, (dict, InputError))
        if isinstance(result, dict):
            for kind in ('transfer', 'synth', 'run'):
                outcome(lambda k=kind: read_section(k, path) if k in result else None)


@settings(max_examples=100, deadline=None, database=None)
@given(st.binary(max_size=200))
def test_fuzz_load_config_bytes(raw):
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'c.yaml')
        with open(path, 'wb') as stream:
            stream.write(raw)
        assert isinstance(outcome(lambda: load_config(path)), (dict, InputError))


@FUZZ
@given(st.sampled_from(['transfer', 'synth', 'run', 'lookup']), st.data())
def test_fuzz_section_values(kind, data):
    field = data.draw(st.sampled_from(FIELDS[kind]))
    value = data.draw(values())
    if kind == 'lookup':
        base = TABLE_BASE
    else:
        base = {kind: BASE_SECTIONS[kind]}
    content = copy.deepcopy(base)
    set_field(content if kind == 'lookup' else content[kind], field, value)
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'c.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(content, stream)
        outcome(lambda: read_section(kind, path))


TABLE_BASE = {
    'format': 'kdf lookup table 1', 'engine': 'i3_1l0_turbo', 'eccentricity_max': 0.003,
    'phase_period': 2 * math.pi / 1.5,
    'geometry': {'r_cg': 0.036, 'r_pg': 0.024, 'crank_radius': 0.07, 'rod_length': 0.08,
                 'branch': 1},
    'masses': {'flywheel': 0.08, 'planet_mass': 0.5, 'planet_inertia': 0.00015,
               'pin_mass': 0.05, 'rod_mass': 0.15, 'rod_inertia': 0.0001, 'rod_centre': 0.5,
               'counterweight_inertia': 0.002},
    'speed_rpm': [1500.0, 2500.0], 'load': [0.5, 1.0],
    'eccentricity': [[0.002, 0.003], [0.001, 0.002]], 'phase': [[1.6, 1.7], [1.6, 1.6]],
    'saturated': [[False, True], [False, False]],
    'relative_residual': [[0.5, 0.55], [0.44, 0.49]],
    'main_order_residual': [[0.04, 0.2], [0.01, 0.03]]}


def test_the_bases_of_the_fuzz_are_accepted(tmp_path):
    # So that the fuzz reaches the checks of every field it changes.
    for kind in ('transfer', 'synth', 'run', 'lookup'):
        path = tmp_path / f'{kind}.yaml'
        path.write_text(yaml.safe_dump(TABLE_BASE if kind == 'lookup'
                                       else {kind: BASE_SECTIONS[kind]}))
        assert not isinstance(outcome(lambda k=kind, p=path: read_section(k, p)), InputError)
