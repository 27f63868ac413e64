"""Conventions of the kdf command: help, JSON output, exit codes, one-line errors."""
import json

import pytest

from harness import run_kdf


@pytest.mark.parametrize('args', [['--help'], ['run', '--help'], ['node', '--help']])
def test_help(args):
    result = run_kdf(args)
    assert result.returncode == 0
    assert 'usage: kdf' in result.stdout


@pytest.mark.parametrize('args, field', [
    (['bogus'], 'invalid choice'),
    (['node', 'nothing'], 'invalid choice'),
    (['run', '--frobnicate'], 'unrecognized arguments'),
    (['node', 'sim', '--ros-args', '-p', 'publish_rate:=0.0'], 'publish_rate'),
    (['node', 'sim', '--ros-args', '-p', 'profile.speed_rpm:=[-100.0]'], 'profile.speed_rpm[0]'),
    (['node', 'analysis', '--ros-args', '-p', 'field:=torque'], 'field'),
    (['node', 'control', '--ros-args', '-p', 'mode:=bogus'], 'mode'),
])
def test_bad_input_gives_one_line_and_exit_2(args, field, ros_domain, tmp_path):
    result = run_kdf(args, ros_domain, tmp_path)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and field in lines[0], result.stderr
    assert 'Traceback' not in result.stderr


def test_run_prints_one_json_summary(ros_domain, tmp_path):
    result = run_kdf(['run', '--json', '--no-progress', '--no-baseline', '--out',
                      str(tmp_path / 'out'), '--ros-args', '-p', 'kdf_sim:duration:=1.5'],
                     ros_domain, tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary['sim_time_s'] == pytest.approx(1.5)
    assert summary['messages']['joint_states'] == 1501
    assert summary['messages']['actuator_command'] == 1501
    assert summary['main_order'] == 1.5
    assert len(summary['speed_rpm']) == len(summary['crank_main_order_rpm']) > 5
    assert summary['control_mode'] == 'lookup' and (tmp_path / 'out' / 'kdf_table.yaml').is_file()


def test_run_takes_a_ros_parameter_file_for_every_node(ros_domain, tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text(
        'kdf_sim:\n  ros__parameters:\n    duration: 0.5\n    publish_rate: 2000.0\n'
        'kdf_analysis:\n  ros__parameters:\n    orders: [1.5, 4.5]\n    hop_angle: 3.14159\n')
    result = run_kdf(['run', '--json', '--no-progress', '--no-baseline', '--out',
                      str(tmp_path / 'out'), '--ros-args', '--params-file', str(params)],
                     ros_domain, tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary['messages']['joint_states'] == 1001  # 0.5 s at 2 kHz, and the initial sample
    # Windows every half revolution at 1000 rpm for 0.5 s: about 8 revolutions, 2 tracks each.
    assert summary['messages']['order_tracks'] >= 12


ISSUE_CONFIG = '''transfer:
  inertia: 0.1        # kg m^2, flywheel
  speed_rpm: 1700
  period: 4.18879     # rad
  torque: {mean: 0.0, harmonics: [{order: 1.5, amplitude: 200.0, phase: 0.0}]}
'''


def test_transfer_on_the_documented_config(tmp_path):
    config = tmp_path / 'transfer.yaml'
    config.write_text(ISSUE_CONFIG)
    plot = tmp_path / 'transfer.png'
    result = run_kdf(['transfer', '--config', str(config), '--json', '--plot', str(plot)])
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out['feasible'] is True
    # Small-amplitude closed form: psi - phi = A / (I Omega^2 n^2) sin(...), peak to peak twice
    # that.
    omega = 1700 * 3.141592653589793 / 30
    assert out['psi_minus_phi_pp_rad'] == pytest.approx(2 * 200.0 / (0.1 * omega ** 2 * 1.5 ** 2),
                                                        rel=2e-3)
    assert out['C1'] == pytest.approx(1.0, abs=2e-3)
    assert out['relative_acceleration_max_rad_s2'] == pytest.approx(200.0 / 0.1, rel=0.05)
    assert plot.stat().st_size > 10000


@pytest.mark.parametrize('text, field', [
    (ISSUE_CONFIG.replace('inertia: 0.1', 'inertia: -0.1'), 'transfer.inertia'),
    (ISSUE_CONFIG.replace('period: 4.18879', 'period: 3.0'), 'transfer.period'),
    (ISSUE_CONFIG.replace('speed_rpm', 'speed'), 'transfer.speed'),
    (ISSUE_CONFIG.replace('order: 1.5', 'order: abc'), 'transfer.torque.harmonics[0].order'),
    ('transfer: [1, 2]\n', 'transfer'),
    ('transfer:\n  inertia: 0.1\n  speed_rpm: [\n', '--config'),
])
def test_transfer_config_errors_name_the_field(tmp_path, text, field):
    config = tmp_path / 'transfer.yaml'
    config.write_text(text)
    result = run_kdf(['transfer', '--config', str(config)])
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and f'error: {field}' in lines[0], result.stderr


def test_transfer_reports_an_infeasible_demand(tmp_path):
    config = tmp_path / 'transfer.yaml'
    config.write_text(ISSUE_CONFIG.replace('speed_rpm: 1700', 'speed_rpm: 300'))
    out = json.loads(run_kdf(['transfer', '--config', str(config), '--json']).stdout)
    assert out['feasible'] is False and out['C1'] is None
    assert 300 < out['min_feasible_speed_rpm'] < 1700


def test_transfer_for_an_engine_at_an_operating_point(tmp_path):
    config = tmp_path / 'transfer.yaml'
    config.write_text('transfer: {inertia: 0.08, speed_rpm: 2000, engine: i3_1l0_turbo, '
                      'load: 1.0}\n')
    out = json.loads(run_kdf(['transfer', '--config', str(config), '--json']).stdout)
    assert out['feasible'] and out['torque_source'] == 'i3_1l0_turbo'
    assert out['period_rad'] == pytest.approx(4 * 3.141592653589793 / 3)


def test_synth_fits_and_reports_active_bounds(tmp_path):
    config = tmp_path / 'synth.yaml'
    config.write_text('synth:\n  engine: i3_1l0_turbo\n  speed_rpm: 800\n  load: 1.0\n')
    result = run_kdf(['synth', '--config', str(config), '--json'])
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out['active_bounds'] == {'eccentricity': 'upper'}
    assert out['values']['eccentricity'] == pytest.approx(out['eccentricity_max'])
    config.write_text('synth:\n  engine: i3_1l0_turbo\n  speed_rpm: 2500\n  load: 0.5\n'
                      '  free: {bore: [0, 1]}\n')
    result = run_kdf(['synth', '--config', str(config)])
    assert result.returncode == 2 and 'synth.free.bore' in result.stderr


def test_table_writes_the_file_and_the_maps(tmp_path):
    config = tmp_path / 'table.yaml'
    config.write_text('table:\n  speed_rpm: {start: 800, stop: 3200, count: 6}\n'
                      '  load: [0.0, 0.5, 1.0]\n')
    output = tmp_path / 'out.yaml'
    result = run_kdf(['table', '--config', str(config), '--output', str(output), '--json'])
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out['speeds'] == 6 and out['loads'] == 3 and out['saturated_points'] >= 1
    assert output.is_file() and (tmp_path / 'out.png').stat().st_size > 10000
    assert 'kdf table' in result.stderr  # progress
    bad = run_kdf(['table', '--design', 'v12', '--output', str(output)])
    assert bad.returncode == 2 and 'table.design' in bad.stderr


def test_bench_prints_one_table_of_figures():
    # Structure only: speed targets are read off the figures, never asserted in tests. Two
    # benchmarks (the whole suite, even --quick, is minutes: make bench runs it).
    result = run_kdf(['bench', '--quick', '--json', '--only', 'transfer,table'])
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out['quick'] and 'cores' in out['machine']
    names = [row['name'] for row in out['rows']]
    assert any('transfer' in n for n in names) and any('lookup table' in n for n in names)
    bad = run_kdf(['bench', '--only', 'transfer,warp'])
    assert bad.returncode == 2 and '--only' in bad.stderr and 'graph_processes' in bad.stderr
    for row in out['rows']:
        # A count of lost messages may be 0.
        assert row['figure'] >= 0 and row['unit'] and row['target']
