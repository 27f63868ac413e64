"""``kdf design``: the front, its plots, the chosen design's table and a project file with it,
which ``kdf project check`` and the other commands take as they are."""
import csv
import json

from harness import run_kdf
from kdf_control.scheduling.lookup import Lookup
from kdf_sim.project.build import read_project


def test_design_writes_a_project_the_other_commands_take(tmp_path):
    out = tmp_path / 'design'
    result = run_kdf(['design', '--project', 'i4_2l0_turbo_diesel', '--out', str(out),
                      '--population', '12', '--generations', '3', '--json', '--no-progress'])
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    files = summary['files']
    for name in ('front.json', 'front.csv', 'front.png', 'compensated_map.png'):
        assert (out / name).stat().st_size > 0
    front = json.loads((out / 'front.json').read_text())
    rows = list(csv.DictReader((out / 'front.csv').open()))
    assert len(rows) == len(front['rows'])
    assert [r['role'] for r in front['rows']].count('chosen') == 1
    # Less weighted residual than the engine alone, and every point assembles (it built).
    assert summary['chosen']['residual_nm'] < summary['engine_residual_nm']
    designed = read_project(files['project'])
    assert designed.project.device.fitted == 'kdf'
    design = designed.design()
    assert design.geometry.ratio == 2.0  # fixed by the main order
    assert design.eccentricity_max == summary['chosen']['eccentricity_max_m']
    lookup = Lookup.from_file(designed.table_path())
    assert lookup.speed_rpm[0] == 1000.0 and lookup.speed_rpm[-1] == 4000.0
    checked = run_kdf(['project', 'check', files['project']])
    assert checked.returncode == 0, checked.stderr


def test_design_needs_a_project_and_names_bad_bounds(tmp_path):
    result = run_kdf(['design', '--out', str(tmp_path / 'd')])
    assert result.returncode == 2
    assert result.stderr.strip() == ('kdf: error: --project: is required: the project whose '
                                     'engine the KDF is for')
    project = tmp_path / 'p.yaml'
    shown = run_kdf(['project', 'show', 'i4_2l0_turbo_diesel']).stdout
    project.write_text(shown + 'design:\n  bounds:\n    crank_radius: [0.1, 0.05]\n')
    result = run_kdf(['design', '--project', str(project), '--out', str(tmp_path / 'd')])
    assert result.returncode == 2
    assert result.stderr.startswith('kdf: error: design.bounds.crank_radius: '), result.stderr
