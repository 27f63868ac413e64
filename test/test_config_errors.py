"""Bad configuration files: unknown keys, wrong types, negative inertias, a mechanism that cannot
assemble, a lookup table with holes, for every file kdf reads (the `--config` sections, lookup
tables, rig parameter files, ROS parameter files). Each gives one error line naming the field
and exit 2, never a traceback; the valid file each case is made from is accepted. The catalogue
(`pytest -s` prints it) is kept in the README."""
import re

import pytest
import yaml

from harness import run_kdf
from kdf_analysis.app import main as cli
from kdf_control.scheduling.lookup import Lookup
from kdf_sim.models.designs import I3_DESIGN

RUN = {'run': {'profile': {'time': [0.0, 1.0], 'speed_rpm': [1500.0, 2000.0], 'load': [1.0, 1.0]},
               'duration': 1.0}}
TRANSFER = {'transfer': {'inertia': 0.1, 'speed_rpm': 1700.0, 'period': 4.18879,
                         'torque': {'mean': 0.0, 'harmonics': [{'order': 1.5, 'amplitude': 200.0,
                                                                'phase': 0.0}]}}}
SYNTH = {'synth': {'engine': 'i3_1l0_turbo', 'load': 1.0, 'speed_rpm': 2000.0,
                   'overrides': {'flywheel': 0.08}, 'points': 64}}
TABLE = {'table': {'design': 'i3_1l0_turbo', 'overrides': {'flywheel': 0.08},
                   'speed_rpm': [1500.0, 2500.0], 'load': [0.5, 1.0], 'points': 64, 'workers': 1}}
RIG = {'rig': {'coupling_stiffness': 1.37e4, 'drive_inertia': 10.45, 'backlash': 8e-5}}


def changed(base, path, value):
    """A deep copy of ``base`` with the key at the dotted ``path`` set to ``value`` (None:
    removed); a path ending in ``+name`` adds the key ``name``."""
    data = yaml.safe_load(yaml.safe_dump(base))
    *parents, last = path.split('.')
    node = data
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node[key]
    if isinstance(node, list):
        node[int(last)] = value
    elif value is None:
        del node[last]
    else:
        node[last.lstrip('+')] = value
    return data


# (file kind, what is wrong, the file's content, field the error must name)
CASES = [
    ('run --config', 'unknown key', changed(RUN, 'run.+duraton', 2.0), 'run.duraton'),
    ('run --config', 'unknown section', {'runn': RUN['run']}, 'runn'),
    ('run --config', 'wrong type: text for a number', changed(RUN, 'run.duration', 'long'),
     'run.duration'),
    ('run --config', 'wrong type: a mapping for a list',
     changed(RUN, 'run.profile.speed_rpm', {'a': 1}), 'run.profile.speed_rpm'),
    ('run --config', 'profile with a hole (null)', changed(RUN, 'run.profile.speed_rpm.1', None),
     'run.profile.speed_rpm[1]'),
    ('run --config', 'profile lists of different lengths',
     changed(RUN, 'run.profile.load', [1.0]), 'run.profile'),
    ('run --config', 'negative duration', changed(RUN, 'run.duration', -1.0), 'run.duration'),
    ('run --config', 'a profile time beyond the longest run',
     changed(RUN, 'run.profile.time.1', 1e308), 'run.profile.time[1]'),
    ('transfer --config', 'unknown key', changed(TRANSFER, 'transfer.+inertai', 0.1),
     'transfer.inertai'),
    ('transfer --config', 'wrong type', changed(TRANSFER, 'transfer.inertia', 'heavy'),
     'transfer.inertia'),
    ('transfer --config', 'negative inertia', changed(TRANSFER, 'transfer.inertia', -0.1),
     'transfer.inertia'),
    ('transfer --config', 'zero inertia', changed(TRANSFER, 'transfer.inertia', 0.0),
     'transfer.inertia'),
    ('transfer --config', 'inertia beyond its physical range',
     changed(TRANSFER, 'transfer.inertia', 1e308), 'transfer.inertia'),
    ('transfer --config', 'points not a whole number',
     changed(TRANSFER, 'transfer.+points', 10001.5), 'transfer.points'),
    ('synth --config', 'unknown key', changed(SYNTH, 'synth.+frees', {}), 'synth.frees'),
    ('synth --config', 'unknown design parameter',
     changed(SYNTH, 'synth.overrides.+flywheel_inertia', 0.1), 'synth.overrides.flywheel_inertia'),
    ('synth --config', 'wrong type', changed(SYNTH, 'synth.overrides.flywheel', 'big'),
     'synth.overrides.masses.flywheel'),
    ('synth --config', 'negative inertia', changed(SYNTH, 'synth.overrides.flywheel', -0.08),
     'synth.overrides.masses.flywheel'),
    ('synth --config', 'negative planet inertia',
     changed(SYNTH, 'synth.overrides.+planet_inertia', -1e-4),
     'synth.overrides.masses.planet_inertia'),
    ('synth --config', 'cannot assemble: rod too short',
     changed(SYNTH, 'synth.overrides.+rod_length', 0.01), 'synth.overrides.mechanism'),
    ('synth --config', 'cannot assemble: toggle at e_max',
     changed(SYNTH, 'synth.overrides.+rod_length', 0.127), 'synth.overrides.mechanism'),
    ('synth --config', 'free bounds not a pair', changed(SYNTH, 'synth.+free', {'flywheel': 0.1}),
     'synth.free.flywheel'),
    ('synth --config', 'equal free bounds',
     changed(SYNTH, 'synth.+free', {'flywheel': [0.1, 0.1]}), 'synth.free.flywheel'),
    ('synth --config', 'a free bound beyond its physical range',
     changed(SYNTH, 'synth.+free', {'flywheel': [0.02, 1e308]}), 'synth.free.flywheel[1]'),
    ('table --config', 'unknown key', changed(TABLE, 'table.+speeds', [1000.0]), 'table.speeds'),
    ('table --config', 'unknown design', changed(TABLE, 'table.design', 'v12'), 'table.design'),
    ('table --config', 'negative inertia',
     changed(TABLE, 'table.overrides.+counterweight_inertia', -2e-3),
     'table.overrides.masses.counterweight_inertia'),
    ('table --config', 'cannot assemble: crank too short',
     changed(TABLE, 'table.overrides.+crank_radius', 0.01), 'table.overrides.mechanism'),
    ('table --config', 'eccentricity travel beyond the planet',
     changed(TABLE, 'table.overrides.+eccentricity_max', 0.03),
     'table.overrides.design.eccentricity_max'),
    ('table --config', 'axis with a hole (null)', changed(TABLE, 'table.speed_rpm.1', None),
     'table.speed_rpm'),
    ('table --config', 'wrong type', changed(TABLE, 'table.load', 'full'), 'table.load'),
    ('rig --params', 'unknown key', changed(RIG, 'rig.+stiffness', 1e4), 'rig.stiffness'),
    ('rig --params', 'wrong type', changed(RIG, 'rig.coupling_stiffness', 'stiff'),
     'rig.coupling_stiffness'),
    ('rig --params', 'negative inertia', changed(RIG, 'rig.drive_inertia', -10.45),
     'rig.drive_inertia'),
    ('rig --params', 'negative carrier inertia', changed(RIG, 'rig.+carrier_inertia', -0.03),
     'rig.carrier_inertia'),
    ('rig --params', 'out of its physical bounds', changed(RIG, 'rig.backlash', 0.01),
     'rig.backlash'),
    ('rig --params', 'eccentricity beyond the travel', changed(RIG, 'rig.+eccentricity', 0.01),
     'rig.eccentricity'),
    ('rig --params', 'not a mapping', {'rig': [1, 2]}, 'rig'),
]


# Changes to the table file: (what is wrong, path, value, field).
TABLE_FILE_CASES = [
    ('unknown key', '+eccentricty', [[0.0]], 'table.eccentricty'),
    ('a key missing', 'phase', None, 'table.phase'),
    ('a hole: null cell', 'eccentricity.1', [0.001, None], 'table.eccentricity[1][1]'),
    ('a hole: NaN cell', 'phase.0', [float('nan'), 0.0], 'table.phase[0][0]'),
    ('a hole: a short row', 'eccentricity.0', [0.001], 'table.eccentricity[0]'),
    ('wrong type: text in a cell', 'phase.1', [0.1, 'x'], 'table.phase'),
    ('axis not increasing', 'speed_rpm', [2500.0, 1500.0], 'table.speed_rpm'),
    ('eccentricity beyond e_max', 'eccentricity.0', [0.001, 0.01], 'table.eccentricity[0][1]'),
    ('negative e_max', 'eccentricity_max', -0.003, 'table.eccentricity_max'),
    ('negative flywheel inertia', 'masses.flywheel', -0.08, 'table.masses.flywheel'),
    ('unknown geometry field', 'geometry.+rod', 0.08, 'table.geometry.rod'),
    ('cannot assemble', 'geometry.rod_length', 0.2, 'table.mechanism'),
    ('phase period not that of the recorded design', 'phase_period', 1.0, 'table.phase_period'),
]


def kdf(argv, capsys):
    """(exit code, stderr lines) of kdf run in this process (every case fails before ROS
    starts)."""
    code = cli.main(argv)
    err = capsys.readouterr().err
    return code, [line for line in err.splitlines()
                  if line.strip() and not re.match(r'^kdf \w+:\s+\d+%', line)]


def assert_one_line_naming(code, lines, field):
    assert code == 2, lines
    assert len(lines) == 1, lines
    assert 'error: ' in lines[0] and field in lines[0], lines
    assert 'Traceback' not in lines[0]


def argv_for(kind, path):
    return {'run --config': ['run', '--config', path, '--no-baseline'],
            'transfer --config': ['transfer', '--config', path],
            'synth --config': ['synth', '--config', path],
            'table --config': ['table', '--config', path, '--output', str(path) + '.table.yaml',
                               '--no-progress'],
            'rig --params': ['rig', '--params', path, '--modes', '--json', '--campbell',
                             str(path) + '.png']}[kind]


@pytest.mark.parametrize('kind, what, content, field', CASES,
                         ids=[f'{c[0]}: {c[1]}' for c in CASES])
def test_config_file_error_names_the_field(kind, what, content, field, tmp_path, capsys):
    path = tmp_path / 'config.yaml'
    path.write_text(yaml.safe_dump(content))
    code, lines = kdf(argv_for(kind, str(path)), capsys)
    assert_one_line_naming(code, lines, field)
    print(f'\n{kind:20} {what:42} -> {lines[0]}')


@pytest.mark.parametrize('kind, base', [('transfer --config', TRANSFER), ('synth --config', SYNTH),
                                        ('table --config', TABLE), ('rig --params', RIG)])
def test_the_base_of_each_case_is_accepted(kind, base, tmp_path, capsys):
    # So that each error above comes from its one change. (The run's base is checked by
    # test_main_job's config test, which runs it.)
    path = tmp_path / 'config.yaml'
    path.write_text(yaml.safe_dump(base))
    code, lines = kdf(argv_for(kind, str(path)), capsys)
    assert code == 0, lines


def test_the_run_base_is_accepted():
    from kdf_sim.models.profile import scenario_from_config
    assert scenario_from_config(RUN)['duration'] == 1.0


@pytest.mark.parametrize('what, path, value, field', TABLE_FILE_CASES,
                         ids=[c[0] for c in TABLE_FILE_CASES])
def test_lookup_table_file_error_names_the_field(what, path, value, field, table_file, tmp_path,
                                                 capsys):
    bad = tmp_path / 'bad_table.yaml'
    bad.write_text(yaml.safe_dump(changed(table_file, path, value)))
    code, lines = kdf(['run', '--table', str(bad), '--no-baseline', '--out',
                       str(tmp_path / 'out')], capsys)
    assert_one_line_naming(code, lines, field)
    print(f'\nlookup table file    {what:42} -> {lines[0]}')


def test_the_table_file_base_is_accepted(table_file, tmp_path):
    path = tmp_path / 'table.yaml'
    path.write_text(yaml.safe_dump(table_file))
    lookup = Lookup.from_file(path)
    assert lookup.eccentricity.shape == (2, 2) and lookup.design == I3_DESIGN


# ROS parameter files and -p arguments of a node: (what is wrong, node, the node's parameters,
# field).
ROS_CASES = [
    ('unknown parameter (a typo)', 'sim', {'real_time_factr': 1.0}, 'kdf_sim:real_time_factr'),
    ('wrong type: text for a number', 'sim', {'publish_rate': 'fast'}, 'publish_rate'),
    ('wrong type: a number for a list', 'sim', {'profile.speed_rpm': 2000.0}, 'profile.speed_rpm'),
    ('out of range', 'sim', {'step_size': 1.0}, 'step_size'),
    ('control rate not a divisor of the sample rate', 'sim',
     {'publish_rate': 10000.0, 'control_rate': 3000.0}, 'control_rate'),
    ('negative inertia', 'control', {'trim.inertia': -0.155}, 'trim.inertia'),
    ('table as parameters with a hole', 'control',
     {'mode': 'lookup', 'table.speed_rpm': [1000.0, 2000.0], 'table.load': [0.0, 1.0],
      'table.eccentricity': [0.0, 0.001, float('nan'), 0.002], 'table.phase': [0.0, 0.0, 0.0, 0.0],
      'table.eccentricity_max': 0.003}, 'table.eccentricity[1][0]'),
    ('table as parameters, cells missing', 'control',
     {'mode': 'lookup', 'table.speed_rpm': [1000.0, 2000.0], 'table.load': [0.0, 1.0],
      'table.eccentricity': [0.0, 0.001, 0.002], 'table.phase': [0.0, 0.0, 0.0, 0.0],
      'table.eccentricity_max': 0.003}, 'table.eccentricity'),
    ('unknown parameter', 'analysis', {'order': [1.5]}, 'kdf_analysis:order'),
]


@pytest.mark.parametrize('what, node, params, field', ROS_CASES, ids=[c[0] for c in ROS_CASES])
def test_ros_parameter_file_error_names_the_field(what, node, params, field, ros_domain, tmp_path):
    path = tmp_path / 'params.yaml'
    name = f'kdf_{"sim" if node == "sim" else node}'
    path.write_text(yaml.safe_dump({name: {'ros__parameters': params}}))
    result = run_kdf(['node', node, '--ros-args', '--params-file', str(path)], ros_domain,
                     tmp_path, timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert_one_line_naming(result.returncode, lines, field)
    print(f'\nROS parameter file   {what:42} -> {lines[0]}')


def test_controller_with_a_table_file_with_a_hole(table_file, ros_domain, tmp_path):
    bad = tmp_path / 'holes.yaml'
    bad.write_text(yaml.safe_dump(changed(table_file, 'eccentricity.0', [None, 0.001])))
    result = run_kdf(['node', 'control', '--ros-args', '-p', 'mode:=lookup', '-p',
                      f'table_file:={bad}'], ros_domain, tmp_path, timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert_one_line_naming(result.returncode, lines, 'table.eccentricity[0][0]')
