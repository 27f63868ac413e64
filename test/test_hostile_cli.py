"""The exit codes and the one line of every kdf command, whatever goes wrong: bad input (2),
the machine (1: a full or closed stdout, a disk), Ctrl-C (130), SIGTERM (143), and an error
kdf did not foresee (1, its traceback in a log file the line names, never on the screen)."""
import subprocess
import sys
from pathlib import Path

import pytest

from harness import KDF
from kdf_analysis.app import main as cli
from kdf_analysis.app import transfer
from kdf_sim.common.outputs import ResourceError

CONFIG = ('transfer:\n  inertia: 0.05\n  speed_rpm: 2000\n'
          '  torque: {mean: 0.0, harmonics: [{order: 1.5, amplitude: 200.0, phase: 0.0}]}\n')


@pytest.fixture
def config(tmp_path):
    path = tmp_path / 'transfer.yaml'
    path.write_text(CONFIG)
    return path


def raising(error):
    def command(args, ros):
        raise error
    return command


@pytest.mark.parametrize('error, code, line', [
    (KeyboardInterrupt(), 130, 'kdf: interrupted'),
    (cli.Terminated(), 143, 'kdf: stopped (SIGTERM)'),
    (ResourceError('out/table.yaml: cannot be written: No space left on device'), 1,
     'kdf: error: out/table.yaml: cannot be written: No space left on device'),
    (PermissionError(13, 'Permission denied', 'out/fig9.json'), 1,
     'kdf: error: out/fig9.json: Permission denied'),
])
def test_each_kind_of_stop_is_one_line_and_its_code(monkeypatch, capsys, config, error, code,
                                                    line):
    monkeypatch.setattr(transfer, 'main', raising(error))
    assert cli.main(['transfer', '--config', str(config)]) == code
    assert capsys.readouterr().err.strip().splitlines() == [line]


def test_ctrl_c_inside_compiled_code_exits_130_not_by_the_signal(config, tmp_path):
    # CI: a Ctrl-C that struck inside an exec of a string (numba compiling) left CPython's
    # mark of an unhandled KeyboardInterrupt set, and `python -m` (as kdf is started) died by
    # SIGINT (-2) after the line, instead of exiting 130.
    (tmp_path / 'interrupted_in_exec.py').write_text(
        'import sys\n'
        'from kdf_analysis.app import main as cli, transfer\n'
        'def command(args, ros):\n'
        '    exec("raise KeyboardInterrupt")\n'
        'transfer.main = command\n'
        f'sys.argv = ["kdf", "transfer", "--config", {str(config)!r}]\n'
        'sys.exit(cli.main())\n')
    result = subprocess.run([sys.executable, '-m', 'interrupted_in_exec'], cwd=tmp_path,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 130 and result.stderr.strip() == 'kdf: interrupted'


def test_an_internal_error_names_the_log_that_holds_its_traceback(monkeypatch, capsys, config,
                                                                   tmp_path):
    monkeypatch.setenv('TMPDIR', str(tmp_path))
    monkeypatch.setattr('tempfile.tempdir', None)
    monkeypatch.setattr(transfer, 'main', raising(ZeroDivisionError('float division by zero')))
    assert cli.main(['transfer', '--config', str(config)]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in lines[0]
    assert lines[0].startswith('kdf: internal error: ZeroDivisionError: float division by zero;')
    log = Path(lines[0].split('the traceback is in ')[1].split(' (please report it)')[0])
    assert log.parent == tmp_path and 'Traceback' in log.read_text()
    assert 'raise error' in log.read_text()


def test_json_into_a_full_stdout_is_an_error_naming_stdout(config):
    with open('/dev/full', 'w') as full:
        result = subprocess.run(KDF + ['transfer', '--config', str(config), '--json'],
                                stdout=full, stderr=subprocess.PIPE, text=True, timeout=60)
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == ['kdf: error: stdout: No space left on device']


def test_json_into_a_closed_stdout_is_an_error_naming_stdout(config):
    # Python drops what is printed to a closed stdout: kdf says so instead of losing it.
    result = subprocess.run(' '.join(KDF + ['transfer', '--config', str(config), '--json'])
                            + ' >&-', shell=True, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == ['kdf: error: stdout: standard output is closed']


def test_a_reader_that_goes_away_is_not_an_error(config):
    result = subprocess.run(' '.join(KDF + ['transfer', '--config', str(config)]) + ' | head -1',
                            shell=True, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stdout.startswith('feasible')
    assert 'Traceback' not in result.stderr and 'Exception' not in result.stderr


def test_a_closed_stderr_does_not_break_a_command(config):
    result = subprocess.run(' '.join(KDF + ['transfer', '--config', str(config), '--json'])
                            + ' 2>&-', shell=True, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stdout.startswith('{"feasible": true')


def test_ros_arguments_to_a_command_without_nodes_are_refused(capsys, config):
    assert cli.main(['transfer', '--config', str(config), '--ros-args', '-p', 'x:=1']) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        'kdf transfer: --ros-args: this command starts no ROS node (ROS arguments go to run, '
        'node, replay)']


@pytest.mark.parametrize('ros, line', [
    (['-p', 'duration'], "error: --ros-args: -p 'duration': must be NAME:=VALUE"),
    (['--params-file', '/nonexistent.yaml'], 'error: --params-file /nonexistent.yaml: no such'),
])
def test_a_node_started_as_ros2_run_checks_its_ros_arguments(ros, line):
    # The console script ros2 run starts: rcl's own error would be a traceback.
    sim_node = Path(sys.executable).parent / 'sim_node'
    result = subprocess.run([str(sim_node), '--ros-args', *ros], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(line), result.stderr
