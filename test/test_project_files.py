"""Project files: the built-ins are project files that reproduce the built-in models, `kdf
project` lists, shows, checks and describes them, and a catalogue of bad files (each a valid
file with one change) gives one line naming the field's full path, its unit and range."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from harness import run_kdf
from kdf_sim.common.units import RPM
from kdf_sim.common.validation import InputError
from kdf_sim.project.build import read_project
from kdf_sim.project.builtins import PROJECTS, load_project, names
from kdf_sim.project.schema import Project


def builtin_data(name):
    """A built-in project's content, read as kdf reads files (1e5 is a number)."""
    from kdf_sim.common.config import load_config
    return load_config(str(PROJECTS / f'{name}.yaml'))


def test_the_builtins_are_shipped_project_files():
    assert names() == ['i3_1l0_turbo', 'i4_2l0_turbo_diesel', 'mendes2008_6cyl']
    for name in names():
        loaded = load_project(name)
        engine = loaded.engine()
        assert engine.name == name
        assert engine.cylinders == len(loaded.project.engine.firing_order)


def test_the_i4_engine_matches_its_published_geometry():
    engine = load_project('i4_2l0_turbo_diesel').engine()
    # 81 mm bore, 95.5 mm stroke, four cylinders: 1.968 l.
    assert engine.cylinder.displacement * 4 == pytest.approx(
        math.pi / 4 * 0.081 ** 2 * 0.0955 * 4, rel=1e-12)
    # The single-zone model is calibrated to the full-load curve: 340 N m at 2000 rpm.
    assert engine.mean_torque(2000 * RPM, 1.0) == pytest.approx(340.0, rel=1e-6)


def test_mendes_crankshaft_as_published():
    loaded = load_project('mendes2008_6cyl')
    c = loaded.crankshaft()
    assert c.names[0] == 'pulley' and c.names[-1] == 'flywheel'
    assert c.throws == (2, 3, 4, 5, 6, 7)
    assert sum(c.inertias) == pytest.approx(2.3552, rel=1e-12)


def test_uneven_firing_angles_phase_the_cylinders():
    data = builtin_data('i3_1l0_turbo')
    data['engine']['firing_angles_deg'] = [0.0, 270.0, 450.0]
    engine = read_from(data).engine()
    assert np.degrees(engine.offsets).tolist() == pytest.approx([0.0, 270.0, 450.0])
    # Uneven intervals bring in the orders below the main order 1.5.
    from kdf_sim.models.engine import harmonic_analysis
    _, orders, amplitudes, _ = harmonic_analysis(lambda a: engine.torque(a, 2000 * RPM, 1.0))
    assert amplitudes[orders == 0.5][0] > 10.0


def read_from(data, folder=PROJECTS):
    from kdf_sim.project.build import check
    return check(data, 'test', folder)


def test_harmonics_model_reproduces_its_orders():
    data = builtin_data('i3_1l0_turbo')
    del data['engine']['pressure']
    data['engine']['oscillating_mass'] = 0.0
    data['engine']['torque'] = {
        'model': 'harmonics', 'speed_rpm': [1000, 3000], 'load': [0.0, 1.0],
        'mean_torque': [[0.0, 100.0], [0.0, 200.0]],
        'orders': [{'order': 1.5, 'amplitude': [[0.0, 300.0], [0.0, 500.0]],
                    'phase': [[0.0, 0.5], [0.0, 0.5]]}]}
    engine = read_from(data).engine()
    angle = np.linspace(0.0, 4 * math.pi, 97)
    # Half way in speed at full load: the mean of the two points' tables.
    expected = 150.0 + 400.0 * np.cos(1.5 * angle + 0.5)
    assert engine.torque(angle, 2000 * RPM, 1.0) == pytest.approx(expected, abs=0.05)
    assert engine.mean_torque(2000 * RPM, 0.5) == pytest.approx(75.0, rel=1e-9)


def test_measured_map_at_its_points_is_the_trace(tmp_path):
    """One trace per operating point: at a point, the pressure is that point's trace (the
    single measured trace without peak scaling gives the same engine at full load)."""
    data = shown_data('mendes2008_6cyl', tmp_path)
    trace = data['engine']['pressure']['trace']
    single = edit(shown_data('mendes2008_6cyl', tmp_path), ('engine', 'pressure', 'peak_pressure'),
                  None)
    data['engine']['pressure'] = {
        'model': 'measured_map', 'angle_unit': 'deg', 'pressure_unit': 'MPa', 'firing_tdc': 360,
        'traces': [{'speed_rpm': n, 'load': 1.0, 'file': trace['file']} for n in (1000, 2000)]}
    engine, reference = read_from(data).engine(), read_from(single).engine()
    angle = np.linspace(0.0, 4 * math.pi, 301)
    for n in (1000.0, 1500.0, 2000.0):
        assert engine.torque(angle, n * RPM, 1.0) == pytest.approx(
            reference.torque(angle, n * RPM, 1.0), rel=1e-9, abs=1e-9)


def test_torque_map_traces_are_the_gas_torque(tmp_path):
    angle_deg = np.arange(0.0, 720.0, 2.0)
    for n, amplitude in ((1000, 300.0), (3000, 500.0)):
        torque = 100.0 + amplitude * np.cos(1.5 * np.radians(angle_deg) + 0.5)
        (tmp_path / f'torque{n}.csv').write_text(
            'angle;torque\n' + ''.join(f'{a};{t}\n' for a, t in zip(angle_deg, torque,
                                                                      strict=True)))
    data = builtin_data('i3_1l0_turbo')
    del data['engine']['pressure']
    data['engine']['oscillating_mass'] = 0.0
    data['engine']['torque'] = {'model': 'torque_map', 'traces': [
        {'speed_rpm': n, 'load': 1.0, 'file': f'torque{n}.csv'} for n in (1000, 3000)]}
    engine = read_from(data, tmp_path).engine()
    angle = np.linspace(0.0, 4 * math.pi, 97)
    # Half way: the mean of the two traces, as linear interpolation of 2-degree samples.
    assert engine.torque(angle, 2000 * RPM, 1.0) == pytest.approx(
        100.0 + 400.0 * np.cos(1.5 * angle + 0.5), abs=0.3)


def test_show_prints_a_file_that_checks_elsewhere(tmp_path):
    shown = run_kdf(['project', 'show', 'mendes2008_6cyl'])
    assert shown.returncode == 0, shown.stderr
    mine = tmp_path / 'mine.yaml'
    mine.write_text(shown.stdout)
    checked = run_kdf(['project', 'check', str(mine), '--json'])
    assert checked.returncode == 0, checked.stderr
    summary = json.loads(checked.stdout)
    assert summary['cylinders'] == 6 and summary['main_order'] == 3.0
    # The first mode of the 9-inertia crankshaft with the published convention (mean
    # inertias of the throws, oscillating masses included).
    assert summary['eigenfrequencies_hz'][0] == pytest.approx(216.6, abs=0.5)


def test_schema_is_json_schema_with_units_and_ranges():
    result = run_kdf(['project', 'schema'])
    assert result.returncode == 0, result.stderr
    schema = json.loads(result.stdout)
    bore = schema['$defs']['Engine']['properties']['bore']
    assert bore['minimum'] == 0.01 and bore['maximum'] == 1.0 and bore['x-unit'] == 'm'
    assert schema['additionalProperties'] is False


def test_list_names_the_builtins():
    result = run_kdf(['project', 'list'])
    assert result.returncode == 0
    assert [line.split()[0] for line in result.stdout.splitlines()] == names()


def edit(data, path, value):
    """``data`` with the value at ``path`` (keys and indices) replaced (None: deleted)."""
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


# The catalogue: (built-in project, the one change, the error's field, words of its message).
CATALOGUE = [
    ('wrong type', 'i4_2l0_turbo_diesel', ('engine', 'bore'), '0.081', 'engine.bore',
     'must be a number'),
    ('bore in mm', 'i4_2l0_turbo_diesel', ('engine', 'bore'), 81.0, 'engine.bore',
     'must lie in [0.01, 1] m, got 81'),
    ('stroke in mm', 'i4_2l0_turbo_diesel', ('engine', 'stroke'), 95.5, 'engine.stroke',
     'must lie in [0.01, 2] m'),
    ('boost in bar', 'i4_2l0_turbo_diesel', ('engine', 'pressure', 'boost'), 1.5e8,
     'engine.pressure.boost', '[0, 1e+07] Pa'),
    ('firing order not a permutation', 'i4_2l0_turbo_diesel', ('engine', 'firing_order'),
     [1, 3, 3, 2], 'engine.firing_order[2]', '3 is named twice'),
    ('firing order not from 1', 'i4_2l0_turbo_diesel', ('engine', 'firing_order'),
     [2, 1, 3, 4], 'engine.firing_order[0]', 'must be 1'),
    ('unknown key', 'i4_2l0_turbo_diesel', ('engine', 'bores'), 0.08, 'engine.bores',
     'unknown key'),
    ('unknown device', 'i4_2l0_turbo_diesel', ('device', 'fitted'), 'cvt', 'device.fitted',
     "'smf'"),
    ('no pressure', 'i4_2l0_turbo_diesel', ('engine', 'pressure'), None, 'engine.pressure',
     'one of the two'),
    ('trace file missing', 'mendes2008_6cyl', ('engine', 'pressure', 'trace', 'file'),
     'nowhere.csv', 'engine.pressure.trace.file', 'no such file'),
    ('throws do not match the cylinders', 'mendes2008_6cyl', ('crankshaft', 'throws'),
     ['cyl1', 'cyl2', 'cyl3', 'cyl4', 'cyl5'], 'crankshaft.throws', 'one node per cylinder (6)'),
    ('a throw on no node', 'mendes2008_6cyl', ('crankshaft', 'throws', 5), 'cyl7',
     'crankshaft.throws[5]', "'cyl7' is not one of names"),
    ('negative stiffness', 'mendes2008_6cyl', ('crankshaft', 'stiffness', 4), -1.253e6,
     'crankshaft.stiffness[4]', 'N m/rad'),
    ('stiffnesses one short', 'mendes2008_6cyl', ('crankshaft', 'stiffness', 7), None,
     'crankshaft.stiffness', 'needs 8 values'),
    ('a design that cannot assemble', 'i4_2l0_turbo_diesel', ('kdf', 'geometry', 'rod_length'),
     0.01, 'kdf', 'cannot assemble'),
    ('travel beyond the planet', 'i4_2l0_turbo_diesel', ('kdf', 'eccentricity_max'), 0.03,
     'kdf.eccentricity_max', 'must be in [1e-06, 0.02] m'),
]


@pytest.mark.parametrize('label, name, path, value, field, words', CATALOGUE,
                         ids=[c[0] for c in CATALOGUE])
def test_catalogue_of_bad_project_files(tmp_path, label, name, path, value, field, words):
    data = edit(shown_data(name, tmp_path), path, value)
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as caught:
        loaded = read_project(bad)
        loaded.engine(), loaded.design(), loaded.crankshaft()
    assert caught.value.field.startswith(field), str(caught.value)
    assert words in str(caught.value)


def shown_data(name, tmp_path):
    """The content of ``kdf project show NAME`` (its data paths absolute)."""
    from kdf_analysis.app.project import shown_file
    from kdf_sim.common.config import load_config
    path = tmp_path / f'shown-{name}.yaml'
    path.write_text(shown_file(PROJECTS / f'{name}.yaml'))
    return load_config(str(path))


def test_malformed_trace_names_its_line(tmp_path):
    trace = tmp_path / 'trace.csv'
    trace.write_text('angle;pressure\n0;1.0\n1;1.1\n2;abc\n')
    data = edit(shown_data('mendes2008_6cyl', tmp_path),
                ('engine', 'pressure', 'trace', 'file'), 'trace.csv')
    project = tmp_path / 'p.yaml'
    project.write_text(yaml.safe_dump(data))
    result = run_kdf(['project', 'check', str(project)])
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'trace.csv:4' in lines[0], result.stderr


def test_bad_file_is_one_line_and_exit_2(tmp_path):
    data = edit(builtin_data('i4_2l0_turbo_diesel'), ('engine', 'bore'), 81.0)
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(data))
    result = run_kdf(['project', 'check', str(bad)])
    assert result.returncode == 2
    assert result.stderr.strip() == ('kdf: error: engine.bore: must lie in [0.01, 1] m, '
                                     'got 81.0')


def test_a_users_engine_from_the_i4(tmp_path):
    """The issue's walk: show a built-in, edit the bore, a stiffness and the firing order,
    check it and build its table."""
    data = shown_data('i4_2l0_turbo_diesel', tmp_path)
    data['name'] = 'mine'
    data['engine']['bore'] = 0.084
    data['engine']['firing_order'] = [1, 2, 4, 3]
    data['driveline'] = {'stiffness': 8000.0}
    mine = tmp_path / 'mine.yaml'
    mine.write_text(yaml.safe_dump(data))
    checked = run_kdf(['project', 'check', str(mine), '--json'])
    assert checked.returncode == 0, checked.stderr
    summary = json.loads(checked.stdout)
    assert summary['firing_order'] == [1, 2, 4, 3]
    # A larger bore, more torque at the main order than the i4's at 2000 rpm.
    i4 = json.loads(run_kdf(['project', 'check', 'i4_2l0_turbo_diesel', '--json']).stdout)
    assert (summary['operating_points'][1]['main_order_torque_nm']
            > i4['operating_points'][1]['main_order_torque_nm'])
    table = run_kdf(['table', '--project', str(mine), '--output', str(tmp_path / 't.yaml'),
                     '--no-progress', '--json', '--config', str(small_grid(tmp_path))])
    assert table.returncode == 0, table.stderr
    assert json.loads(table.stdout)['design'] == 'mine'


def small_grid(tmp_path):
    path = tmp_path / 'grid.yaml'
    path.write_text('table:\n  speed_rpm: [1500, 2500, 3500]\n  load: [0.5, 1.0]\n')
    return path


def test_schema_default_rig_is_the_rigs():
    from kdf_sim.rig.model import RigParameters
    rig = Project.model_fields['rig'].default
    for name, value in rig.model_dump().items():
        if name != 'eccentricity_max':
            assert value == RigParameters.__dataclass_fields__[name].default


def test_every_builtin_checks(tmp_path):
    for name in names():
        result = run_kdf(['project', 'check', name])
        assert result.returncode == 0, result.stderr
        assert Path(PROJECTS / f'{name}.yaml').is_file()


def test_a_rigid_inertia_with_the_masses_included():
    """With ``inertia_includes_masses`` the cylinders' mean ``m x'^2`` comes off the given
    inertia: z m r^2 (1/2 + lambda^2 / 8) to order lambda^2 (lambda = r / l)."""
    data = builtin_data('i4_2l0_turbo_diesel')
    data['crankshaft'] = {'model': 'rigid', 'inertia': 0.06, 'inertia_includes_masses': True}
    r, rod = 0.0955 / 2, 0.144
    lam = r / rod
    mean = 4 * 1.0 * r ** 2 * (0.5 + lam ** 2 / 8)
    assert read_from(data).driveline().crankshaft == pytest.approx(0.06 - mean, rel=2e-3)
    data['crankshaft']['inertia'] = 0.004
    with pytest.raises(InputError, match='^crankshaft.inertia: 0.004 kg m.2 is less than'):
        read_from(data).driveline()
