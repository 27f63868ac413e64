"""The main job: a full-load run-up with the controller scheduling the KDF from the
table, against e = 0, from the live order tracks."""
import json

from harness import run_kdf


def test_run_up_with_control_is_at_least_20_db_below_e_0(ros_domain, tmp_path):
    config = tmp_path / 'runup.yaml'
    config.write_text('run:\n  profile: {time: [0.0, 1.0, 5.0], speed_rpm: [1800, 1800, 3600], '
                      'load: [1.0, 1.0, 1.0]}\n')
    out = tmp_path / 'out'
    result = run_kdf(['run', '--config', str(config), '--json', '--out', str(out)], ros_domain,
                     tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary['control_mode'] == 'lookup' and summary['baseline']['control_mode'] == 'off'
    low, high = summary['compensable_range_rpm']
    assert 1600 < low < 1900 and high == 3600
    assert summary['reduction_db'] > 20.0
    assert (out / 'kdf_runup.png').stat().st_size > 10000
    # The progress of both runs.
    assert 'kdf run (KDF scheduled)' in result.stderr and 'kdf run (e = 0)' in result.stderr


def test_run_up_of_a_users_project(ros_domain, tmp_path):
    """``kdf run --project``: the project's engine (main order 2), its KDF with a travel
    beyond the controller's default limit (which the run raises to it), a table built for it."""
    shown = run_kdf(['project', 'show', 'i4_2l0_turbo_diesel']).stdout
    project = tmp_path / 'mine.yaml'
    project.write_text(shown.replace('name: i4_2l0_turbo_diesel', 'name: mine')
                       .replace('  eccentricity_max: 0.003', '  eccentricity_max: 0.005'))
    config = tmp_path / 'runup.yaml'
    config.write_text('run:\n  profile: {time: [0.0, 1.0, 4.0], speed_rpm: [1500, 1500, 3500], '
                      'load: [1.0, 1.0, 1.0]}\n')
    result = run_kdf(['run', '--project', str(project), '--config', str(config), '--json',
                      '--out', str(tmp_path / 'out')], ros_domain, tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary['main_order'] == 2.0
    assert summary['reduction_db'] > 20.0
