"""colcon is a way in for ROS users: tools/colcon.sh (what `make colcon` runs) builds the
workspace from the venv's wheels with --symlink-install, and in the environment of
install/setup.bash, sourced in a fresh shell, every executable resolves as `ros2 run` resolves
it (the ament index gives the package's prefix, then lib/<package>/<executable>), the sources
are linked rather than copied, the workspace's kdf_msgs is the one loaded (not the venv's own
copy), and the sim node started from there with its installed parameter file publishes /clock.

The build goes into a temporary folder; its build folder is kept in pytest's cache, so that a
later run only configures and installs kdf_msgs anew instead of compiling it."""
import fcntl
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_package_xml import PACKAGES, PYTHON_PACKAGES, console_scripts

from harness import executor_with, kdf_env, spin_until, stop

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
# What this process has from its own ROS set-up and a fresh shell has not.
SET_UP = ('LD_LIBRARY_PATH', '_ROS_WHEELS_BOOTSTRAP_COMPLETE', 'AMENT_PREFIX_PATH',
          'CMAKE_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'PYTHONPATH', 'VIRTUAL_ENV')
BUILD_TIMEOUT = 900.0  # s: a first build compiles kdf_msgs (minutes on a loaded machine)
# The ament index lookup of ros2run (ros2run.api.get_executable_path), in the workspace's shell.
RESOLVE = """
import json, os, sys
from ament_index_python.packages import get_package_prefix
found = {}
for package, executable in json.loads(sys.argv[1]):
    prefix = get_package_prefix(package)
    found[f'{package}/{executable}'] = [prefix, os.path.join(prefix, 'lib', package, executable)]
print(json.dumps(found))
"""
# The kdf_msgs this environment loads: its Python module and the libraries mapped once a
# message is serialised (which loads its type support).
LOADED = """
import json, os
import kdf_msgs, kdf_sim
from kdf_msgs.msg import EngineState
from rclpy.serialization import serialize_message
serialize_message(EngineState(speed=1.0))
libraries = sorted({line.split()[-1] for line in open('/proc/self/maps')
                    if 'kdf_msgs' in line.split()[-1]})
print(json.dumps({'kdf_msgs': kdf_msgs.__file__, 'kdf_sim': os.path.realpath(kdf_sim.__file__),
                  'libraries': libraries}))
"""


def fresh_shell():
    """The environment of a new shell: this one's without its ROS set-up and the venv."""
    env = {key: value for key, value in os.environ.items() if key not in SET_UP}
    env['PATH'] = os.pathsep.join(part for part in env.get('PATH', '').split(os.pathsep)
                                  if Path(part) != VENV / 'bin')
    return env


def colcon(base, build):
    return subprocess.run(['bash', str(ROOT / 'tools' / 'colcon.sh'), '--base', str(base),
                           '--build-base', str(build), '--cmake-force-configure'],
                          env=fresh_shell(), capture_output=True, text=True,
                          timeout=BUILD_TIMEOUT)


@pytest.fixture(scope='module')
def workspace(request, tmp_path_factory):
    """A workspace built by tools/colcon.sh: its base folder (install/, log/)."""
    cache = request.config.cache
    kept = cache.mkdir('kdf-colcon') if cache else tmp_path_factory.mktemp('kdf-colcon')
    base = tmp_path_factory.mktemp('workspace')
    with open(kept / 'lock', 'w') as lock:
        # The install links into the kept build folder: one test process at a time uses it.
        fcntl.flock(lock, fcntl.LOCK_EX)
        result = colcon(base, kept / 'build')
        if result.returncode:  # a build folder left broken (an interrupted build): afresh
            shutil.rmtree(kept / 'build', ignore_errors=True)
            result = colcon(base, kept / 'build')
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
        yield base


@pytest.fixture(scope='module')
def sourced(workspace):
    """The environment a fresh shell has after `source install/setup.bash`."""
    setup = workspace / 'install' / 'setup.bash'
    result = subprocess.run(['bash', '-c', 'source "$1" && env -0', 'bash', str(setup)],
                            env=fresh_shell(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and not result.stderr, result.stderr
    return dict(item.split('=', 1) for item in result.stdout.split('\0') if '=' in item)


def run_python(code, env, *args):
    """Runs ``code`` with the `python3` of ``env`` (the shell's); its JSON output."""
    result = subprocess.run(['python3', '-c', code, *args], env=env, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def executables():
    return [(package, executable) for package in PYTHON_PACKAGES
            for executable in console_scripts(package)]


@pytest.fixture(scope='module')
def resolved(sourced):
    """{package/executable: (prefix, path)} as ros2 run resolves them in the workspace."""
    return run_python(RESOLVE, sourced, json.dumps(executables()))


def test_the_workspace_lies_over_the_venv(workspace, sourced):
    prefixes = sourced['AMENT_PREFIX_PATH'].split(os.pathsep)
    assert sorted(prefixes[:-1]) == sorted(str(workspace / 'install' / p) for p in PACKAGES)
    assert prefixes[-1] == str(VENV)
    libraries = sourced['LD_LIBRARY_PATH'].split(os.pathsep)
    assert libraries.index(str(workspace / 'install' / 'kdf_msgs' / 'lib')) < \
        libraries.index(str(VENV / 'lib'))
    # The venv's bootstrapper would reorder LD_LIBRARY_PATH at each start: it is told not to.
    assert sourced['_ROS_WHEELS_BOOTSTRAP_COMPLETE'] == '1'
    assert str(VENV / 'bin') in sourced['PATH'].split(os.pathsep)  # python3, colcon, cmake


def test_every_executable_resolves_as_ros2_run_finds_it(workspace, resolved):
    assert sorted(resolved) == sorted(f'{p}/{e}' for p, e in executables())
    for name, (prefix, path) in resolved.items():
        package = name.split('/')[0]
        assert Path(prefix) == workspace / 'install' / package, name
        assert os.access(path, os.X_OK) and Path(path).is_file(), name
        assert Path(path).read_text().startswith(f'#!{VENV}/bin/python'), name


def test_parameter_files_are_installed_and_linked_to_the_sources(resolved):
    for name, (prefix, _) in resolved.items():
        package, executable = name.split('/')
        if not executable.endswith('_node'):
            continue
        installed = Path(prefix) / 'share' / package / 'config' / f'{executable}.yaml'
        # --symlink-install: the installed file is the source's, edited in place.
        assert installed.resolve() == ROOT / 'src' / package / 'config' / f'{executable}.yaml'


def test_the_workspace_kdf_msgs_is_loaded_not_the_venvs(workspace, sourced):
    # The venv holds its own kdf_msgs (make setup's), which could shadow the workspace's.
    assert (VENV / 'lib' / 'libkdf_msgs__rosidl_typesupport_c.so').is_file()
    loaded = run_python(LOADED, sourced)
    assert Path(loaded['kdf_msgs']).is_relative_to(workspace / 'install' / 'kdf_msgs')
    assert loaded['kdf_sim'] == str(ROOT / 'src' / 'kdf_sim' / 'kdf_sim' / '__init__.py')
    libraries = [Path(path) for path in loaded['libraries']]
    assert any(path.name == 'libkdf_msgs__rosidl_typesupport_c.so' for path in libraries)
    assert not [path for path in libraries if path.is_relative_to(VENV)], libraries


def test_the_sim_node_started_as_ros2_run_publishes_clock(resolved, sourced, ros_context,
                                                         ros_domain, tmp_path):
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    prefix, path = resolved['kdf_sim/sim_node']
    config = Path(prefix) / 'share' / 'kdf_sim' / 'config' / 'sim_node.yaml'
    env = dict(sourced, **{key: value for key, value in kdf_env(ros_domain, tmp_path).items()
                           if key.startswith('ROS_') or key == 'PYTHONUNBUFFERED'})
    listener = Node('clock_listener', context=ros_context)
    stamps = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    listener.create_subscription(Clock, '/clock', lambda m: stamps.append(
        m.clock.sec * 1_000_000_000 + m.clock.nanosec), qos)
    process = subprocess.Popen([path, '--ros-args', '--params-file', str(config),
                                '-p', 'real_time_factor:=1.0'], env=env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               start_new_session=True)
    try:
        with executor_with(ros_context, listener) as executor:
            # Generous: the node's first start may compile its numba kernels.
            spin_until(executor, lambda: any(stamps) or process.poll() is not None, 180.0)
    finally:
        code, out, err = stop(process)
    assert any(stamps), f'no /clock after t = 0 (got {len(stamps)}): {err[-2000:]}'
    assert stamps == sorted(stamps)
    assert code == 0, err[-2000:]
