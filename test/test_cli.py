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
    result = run_kdf(['run', '--json', '--no-progress', '--ros-args', '-p', 'kdf_sim:duration:=1.5'],
                     ros_domain, tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary['sim_time_s'] == pytest.approx(1.5)
    assert summary['messages']['joint_states'] == 1501
    assert summary['messages']['actuator_command'] == 1501
    assert summary['main_order'] == 1.5 and len(summary['speed_rpm']) == len(summary['crank_main_order_rpm']) > 5


def test_run_takes_a_ros_parameter_file_for_every_node(ros_domain, tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text(
        'kdf_sim:\n  ros__parameters:\n    duration: 0.5\n    publish_rate: 2000.0\n'
        'kdf_control:\n  ros__parameters:\n    mode: fixed\n    fixed.eccentricity: 0.002\n')
    result = run_kdf(['run', '--json', '--no-progress', '--ros-args', '--params-file', str(params)],
                     ros_domain, tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary['messages']['joint_states'] == 1001  # 0.5 s at 2 kHz, and the initial sample
    assert summary['final_eccentricity'] == pytest.approx(0.002, rel=1e-3)
