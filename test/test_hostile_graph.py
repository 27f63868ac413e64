"""Hostile input, the graph (issue 18): ROS arguments checked before any work in `kdf run`,
`kdf node`, `kdf replay` and `kdf bench` (one line naming the argument, exit 2, never rcl's
traceback); `kdf run` owning its whole graph (a ROS domain of its own, another graph on its
domain an error, never a silently different result) and a run that measured nothing an
error."""
import json
import os
import subprocess
import time

import pytest

from harness import KDF, kdf_env


@pytest.fixture(scope='module')
def table(tmp_path_factory):
    """A small lookup table: `kdf run --table` with it starts at once."""
    from kdf_control.scheduling.table import build_table, write_table
    from kdf_sim.models.designs import I3_DESIGN
    path = tmp_path_factory.mktemp('table') / 'table.yaml'
    write_table(build_table(I3_DESIGN, [1000.0, 2000.0, 3000.0], [0.5, 1.0], points=64,
                            workers=1), path)
    return str(path)


SHORT_RUN = ('run:\n  profile: {time: [0.0, 0.5, 1.5], speed_rpm: [1800, 1800, 2400], '
             'load: [1.0, 1.0, 1.0]}\n')


def lines_of(stderr):
    """The lines of stderr that are not the nodes' logs or progress."""
    return [line for line in stderr.splitlines()
            if line.strip() and not line.startswith(('[INFO]', '[WARN]', 'kdf run ('))]


def kdf(args, env, cwd=None, timeout=120):
    result = subprocess.run(KDF + list(args), env=env, cwd=cwd, capture_output=True, text=True,
                            timeout=timeout)
    assert 'Traceback' not in result.stderr, result.stderr
    return result.returncode, lines_of(result.stderr), result


def no_domain_env(tmp_path):
    """The environment of a kdf process that chooses its own ROS domain."""
    env = kdf_env(0, tmp_path)
    env.pop('ROS_DOMAIN_ID')
    return env


# --- the parser of ROS arguments (pure) ------------------------------------------------------

PARSE_CASES = [
    (['-p', 'duration'], "-p 'duration': must be NAME:=VALUE"),
    (['-p'], '-p needs a value'),
    (['-p', '-r', 'a:=b'], '-p needs a value'),
    (['-p', 'a b:=1'], "-p 'a b:=1': must be NAME:=VALUE"),
    (['-p', '1a:=1'], "-p '1a:=1': must be NAME:=VALUE"),
    (['-p', '/**:duration:=0.02'], 'must be NAME:=VALUE or NODE:NAME:=VALUE'),
    (['-p', 'a:='], "-p 'a:=': must be NAME:=VALUE"),
    (['-p', 'x:=[1,'], "-p 'x:=[1,': the value is not valid YAML"),
    (['-p', 'x:={a: 1}'], 'the value must be a number, a bool, a string or a list'),
    (['--frobnicate'], "'--frobnicate' is not a ROS argument"),
    (['foo'], "'foo' is not a ROS argument"),
    (['-p', 'a:=1', '--', '--json'], "'--json' is not a ROS argument (after \"--\""),
    (['-r'], '-r needs a value'),
    (['-r', 'foo'], "-r 'foo': must be FROM:=TO"),
    (['-r', '**:=b'], "-r '**:=b': must be FROM:=TO"),
    (['-r', 'a:=b c'], "-r 'a:=b c': must be FROM:=TO"),
    (['-r', '__ns:=x'], "-r '__ns:=x': must be FROM:=TO"),
    (['--log-level'], '--log-level needs a value'),
    (['--log-level', 'loud'], "--log-level 'loud': must be a level"),
    (['--log-level', 'WARNING'], "--log-level 'WARNING': must be a level"),
    (['--log-level', 'kdf_sim:=nope'], 'a level one of debug, info, warn, error, fatal, unset'),
    (['-e', 'bad'], "-e 'bad': must be an absolute path"),
    (['-e', '/x/1y'], "-e '/x/1y': must be an absolute path"),
    (['--params-file'], '--params-file needs a value (a YAML file)'),
    (['--log-config-file', 'x'], '--log-config-file: not supported'),
    (['-p', 'a' * 5000 + ':=1', '-x'], "'-x' is not a ROS argument"),
]


@pytest.mark.parametrize('args, message', PARSE_CASES, ids=[' '.join(a)[:40]
                                                            for a, _ in PARSE_CASES])
def test_bad_ros_arguments_are_named(args, message):
    from kdf_sim.common.validation import InputError
    from kdf_sim.ros.arguments import parse
    with pytest.raises(InputError) as error:
        parse(['--ros-args', *args])
    assert str(error.value).startswith('--ros-args: ') and message in str(error.value)
    assert len(str(error.value)) < 300 and '\n' not in str(error.value)


GOOD = [['-p', 'duration:=1.0'], ['-p', 'kdf_sim:profile.speed_rpm:=[1000.0, 2000.0]'],
        ['--param', 'mode:=lookup'], ['-r', 'joint_states:=/rig/joints'],
        ['-r', 'kdf_sim:__node:=other'], ['-r', '__ns:=/rig'], ['--log-level', 'debug'],
        ['--log-level', 'kdf_sim:=WARN'], ['-e', '/kdf'], ['--disable-rosout-logs'],
        ['--log-file-name', 'x'], ['-p', 'a:=1', '--', '--ros-args', '-p', 'b:=2'], []]


@pytest.mark.parametrize('args', GOOD, ids=[' '.join(a)[:40] or 'none' for a in GOOD])
def test_what_rcl_takes_is_taken(args):
    from kdf_sim.ros.arguments import check
    check(['--ros-args', *args] if args else [])


def test_parameter_files_and_names(tmp_path):
    from kdf_sim.common.validation import InputError
    from kdf_sim.ros.arguments import check
    nodes = {'kdf_sim': ['duration', 'publish_rate', 'profile.speed_rpm']}
    files = {
        'missing.yaml': None,
        'folder': 'folder',
        'list.yaml': '- a\n',
        'value.yaml': 'kdf_sim: 5\n',
        'no_ros_parameters.yaml': 'kdf_sim:\n  params:\n    duration: 1.0\n',
        'typo_node.yaml': 'kdf_simm:\n  ros__parameters:\n    duration: 1.0\n',
        'typo_name.yaml': 'kdf_sim:\n  ros__parameters:\n    duratio: 1.0\n',
        'bad_yaml.yaml': 'kdf_sim: [\n',
        'mixed.yaml': 'kdf_sim:\n  ros__parameters:\n    profile:\n      speed_rpm: [1, a]\n',
    }
    expected = {
        'missing.yaml': 'missing.yaml: no such file',
        'folder': 'folder: is a folder, not a file',
        'list.yaml': 'must hold a mapping of node names, got list',
        'value.yaml': 'kdf_sim: must be a mapping with ros__parameters',
        'no_ros_parameters.yaml': 'kdf_sim/params/duration: is a value outside ros__parameters',
        'typo_node.yaml': 'kdf_simm is not a node of this command (its nodes: kdf_sim); did '
                          'you mean kdf_sim?',
        'typo_name.yaml': 'kdf_sim:duratio: is not a parameter of kdf_sim; did you mean '
                          'duration?',
        'bad_yaml.yaml': 'bad_yaml.yaml',
        'mixed.yaml': 'Sequence should be of same type',
    }
    for name, content in files.items():
        path = tmp_path / name
        if content == 'folder':
            path.mkdir()
        elif content is not None:
            path.write_text(content)
        with pytest.raises(InputError) as error:
            check(['--ros-args', '--params-file', str(path)], nodes)
        assert expected[name] in str(error.value), (name, str(error.value))
        assert '--params-file' in str(error.value) or 'kdf_sim:' in str(error.value)
    good = tmp_path / 'good.yaml'
    good.write_text('kdf_sim:\n  ros__parameters:\n    duration: 1.0\n    profile:\n'
                    '      speed_rpm: [1000.0, 2000.0]\nkdf_control:\n  ros__parameters:\n'
                    '    mode: lookup\n/**:\n  ros__parameters:\n    use_sim_time: true\n')
    check(['--ros-args', '--params-file', str(good)], nodes)  # other kdf nodes are fine
    with pytest.raises(InputError, match=r'^duratoin: is not a parameter of kdf_sim; did you'):
        check(['--ros-args', '-p', 'duratoin:=1.0'], nodes)
    with pytest.raises(InputError, match='kdf_simm is not a node of this command'):
        check(['--ros-args', '-p', 'kdf_simm:duration:=1.0'], nodes)
    with pytest.raises(InputError) as error:
        check(['--ros-args', '-p', 'a' * 5000 + ':=1'], nodes)
    assert len(str(error.value)) < 200


# --- ROS arguments in the commands -------------------------------------------------------------

CLI_CASES = [
    ('node', ['node', 'sim'], ['--params-file', 'missing.yaml'],
     '--params-file missing.yaml: no such file'),
    ('node', ['node', 'control'], ['-p', 'mode'], "-p 'mode': must be NAME:=VALUE"),
    ('node', ['node', 'analysis'], ['--frobnicate'], "'--frobnicate' is not a ROS argument"),
    ('node', ['node', 'sim'], ['-p', 'duration:=[1, 2.5]'], 'Sequence should be of same type'),
    ('node', ['node', 'sim'], ['-p', 'kdf_simm:duration:=1.0'], 'kdf_simm is not a node'),
    ('node', ['node', 'sim'], ['--log-config-file', 'x'], '--log-config-file: not supported'),
    ('node', ['node', 'sim'], ['-e', '/x/1y'], "-e '/x/1y': must be an absolute path"),
    ('replay', ['replay', 'no-such-bag'], ['-r', 'foo'], "-r 'foo': must be FROM:=TO"),
    ('replay', ['replay', 'no-such-bag'], ['-p', 'rat:=2.0'], 'rat: is not a parameter of '
                                                               'kdf_replay; did you mean rate?'),
    ('bench', ['bench', '--quick'], ['-p', 'duration:=1.0'], 'kdf bench runs graphs of its own'),
    ('bench', ['bench', '--quick'], ['-p'], '-p needs a value'),
]
ENV_CASES = [('node', ['node', 'sim'], 'abc'), ('replay', ['replay', 'x'], '300'),
             ('run', ['run', '--out', 'out'], ' ')]


@pytest.mark.parametrize('kind, command, value', ENV_CASES,
                         ids=[f'{c[0]} ROS_DOMAIN_ID={c[2]!r}' for c in ENV_CASES])
def test_a_bad_ros_domain_id_is_named(kind, command, value, tmp_path):
    env = dict(kdf_env(0, tmp_path), ROS_DOMAIN_ID=value)
    code, lines, _ = kdf(command, env, cwd=tmp_path, timeout=60)
    assert code == 2 and lines == [
        f"kdf: error: ROS_DOMAIN_ID: must be a whole number in [0, 232], got {value!r}"], lines
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('kind, command, ros, message', CLI_CASES,
                         ids=[f'{c[0]} {" ".join(c[2])}' for c in CLI_CASES])
def test_commands_check_ros_arguments_first(kind, command, ros, message, ros_domain, tmp_path):
    started = time.monotonic()
    code, lines, _ = kdf(command + ['--ros-args', *ros], kdf_env(ros_domain, tmp_path),
                         cwd=tmp_path, timeout=60)
    assert code == 2 and len(lines) == 1 and lines[0].startswith('kdf: error: '), lines
    assert message in lines[0], lines
    assert time.monotonic() - started < 20


@pytest.mark.parametrize('ros, message', [
    (['--params-file', 'missing.yaml'], '--params-file missing.yaml: no such file'),
    (['-p', 'duration'], "-p 'duration': must be NAME:=VALUE"),
    (['--frobnicate'], "'--frobnicate' is not a ROS argument"),
    (['-p', 'kdf_sim:duratio:=1.0'], 'kdf_sim:duratio: is not a parameter of kdf_sim'),
    (['-p', 'kdf_simm:duration:=1.0'], 'kdf_simm is not a node of this command'),
], ids=['missing params file', 'no :=', 'unknown flag', 'unknown parameter', 'unknown node'])
def test_run_checks_ros_arguments_before_its_table(ros, message, ros_domain, tmp_path):
    started = time.monotonic()
    code, lines, _ = kdf(['run', '--out', 'out', '--ros-args', *ros],
                         kdf_env(ros_domain, tmp_path), cwd=tmp_path, timeout=60)
    assert code == 2 and len(lines) == 1 and message in lines[0], lines
    assert time.monotonic() - started < 10 and not (tmp_path / 'out').exists()


# --- kdf run owns its graph ----------------------------------------------------------------

def test_a_domain_of_its_own_reserved_while_it_runs(monkeypatch):
    from kdf_analysis.graph import domain as D
    from kdf_sim.common.outputs import ResourceError
    from kdf_sim.common.validation import InputError
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    with D.graph_domain() as first:
        assert os.environ['ROS_DOMAIN_ID'] == str(first)
        os.environ.pop('ROS_DOMAIN_ID')
        with D.graph_domain() as second:
            assert second != first and 0 < second <= 101
        monkeypatch.setenv('ROS_DOMAIN_ID', str(first))
        with pytest.raises(ResourceError, match=f'ROS domain {first} .* is in use by another'):
            with D.graph_domain():
                pass
    with D.graph_domain() as again:  # released
        assert again == first
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    for bad in ('abc', '-1', '233', '1.5', ' ', '٣', 'x' * 1000):
        monkeypatch.setenv('ROS_DOMAIN_ID', bad)
        with pytest.raises(InputError, match=r'^ROS_DOMAIN_ID: must be a whole number in '
                                             r'\[0, 232\]') as error:
            with D.graph_domain():
                pass
        assert len(str(error.value)) < 150


def test_two_runs_at_once_in_one_folder_each_on_its_own_graph(tmp_path):
    (tmp_path / 'short.yaml').write_text(SHORT_RUN)
    args = KDF + ['run', '--config', 'short.yaml', '--no-baseline', '--json', '--no-progress',
                  '--out', 'out']  # both write the table there, and read it
    env = no_domain_env(tmp_path)
    runs = [subprocess.Popen(args, env=env, cwd=tmp_path, text=True, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE) for _ in (1, 2)]
    summaries = []
    for run in runs:
        out, err = run.communicate(timeout=120)
        assert run.returncode == 0 and 'Traceback' not in err, err
        summaries.append(json.loads(out))
    for summary in summaries:  # every sample answered once, by its own controller
        assert summary['messages']['actuator_command'] == summary['messages']['joint_states']
        assert summary['messages']['joint_states'] == 1501
    assert summaries[0]['crank_main_order_rpm'] == summaries[1]['crank_main_order_rpm']


def test_a_run_on_a_domain_another_run_holds_is_refused(ros_domain, tmp_path, monkeypatch):
    from kdf_analysis.graph.domain import graph_domain
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain))
    with graph_domain():  # as a kdf run on this domain would
        started = time.monotonic()
        code, lines, _ = kdf(['run', '--out', 'out'], kdf_env(ros_domain, tmp_path),
                             cwd=tmp_path)
    assert code == 1 and len(lines) == 1, lines
    assert f'ROS domain {ros_domain} (ROS_DOMAIN_ID) is in use by another kdf run' in lines[0]
    assert time.monotonic() - started < 10 and list((tmp_path / 'out').iterdir()) == []


def test_another_graph_on_the_domain_stops_the_run(table, ros_domain, tmp_path):
    (tmp_path / 'short.yaml').write_text(SHORT_RUN)
    env = kdf_env(ros_domain, tmp_path)
    other = subprocess.Popen(KDF + ['node', 'sim', '--ros-args', '-p', 'real_time_factor:=1.0',
                                    '-p', 'duration:=60.0'], env=env, cwd=tmp_path,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.5)
        code, lines, _ = kdf(['run', '--config', 'short.yaml', '--out', 'out', '--json',
                              '--table', table], env, cwd=tmp_path)
    finally:
        other.terminate()
        other.wait(10)
    assert code == 1 and len(lines) == 1, lines
    assert 'another ROS graph on this machine' in lines[0]
    assert 'publishes into this one' in lines[0]
    assert not (tmp_path / 'out' / 'kdf_runup.png').exists()


@pytest.mark.parametrize('ros, message', [
    (['-r', 'kdf_analysis:joint_states:=nothing'],
     'no order track (the analysis node received 0 of 1501 samples on joint_states'),
    (['-r', 'kdf_control:engine_state:=nothing'],
     'no command answered a sample (the controller received 0 of 1501 engine states)'),
    (['-p', 'kdf_sim:duration:=0.05'], 'no order track (the analysis node received 51 of 51'),
], ids=['analysis without input', 'controller without input', 'too short for a window'])
def test_a_run_that_measured_nothing_is_an_error(ros, message, table, ros_domain, tmp_path):
    (tmp_path / 'short.yaml').write_text(SHORT_RUN)
    code, lines, _ = kdf(['run', '--config', 'short.yaml', '--out', 'out', '--json',
                          '--no-progress', '--table', table, '--ros-args', *ros],
                         kdf_env(ros_domain, tmp_path), cwd=tmp_path)
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith('kdf: error: --ros-args: kdf run (KDF scheduled) measured '
                               'nothing: ') and message in lines[0], lines
    assert not (tmp_path / 'out' / 'kdf_runup.png').exists()
