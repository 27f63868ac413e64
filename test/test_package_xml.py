"""Each package.xml declares what its package needs, with rosdep keys, and nothing it does not
use: the ROS packages and Python libraries that the package's modules import (found with ast,
imports inside functions included), for kdf_msgs the packages its messages use. catkin_pkg, as
colcon and rosdep read them, accepts every file, and names and versions agree with setup.py."""
import ast
import re
import sys
from pathlib import Path

import pytest
import yaml
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PYTHON_PACKAGES = ('kdf_sim', 'kdf_control', 'kdf_analysis')
PACKAGES = ('kdf_msgs',) + PYTHON_PACKAGES
# The ROS packages of the venv: the wheels register each in the ament index.
ROS_INDEX = Path(sys.prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
# Python library (top-level module) -> rosdep key in rosdistro's database.
ROSDISTRO_KEYS = {
    'matplotlib': 'python3-matplotlib',
    'numba': 'python3-numba',
    'numpy': 'python3-numpy',
    'pandas': 'python3-pandas',
    'psutil': 'python3-psutil',
    'pydantic': 'python3-pydantic',
    'pydantic_core': 'python3-pydantic',  # part of pydantic
    'rosbags': 'python3-rosbags-pip',
    'scipy': 'python3-scipy',
    'websockets': 'python3-websockets',
    'yaml': 'python3-yaml',
}
# The same for libraries rosdistro has no key for: kdf's own keys, defined in tools/rosdep.yaml.
KDF_KEYS = {
    'asammdf': 'python3-asammdf-pip',
    'distributed': 'python3-distributed-pip',
    'foxglove': 'python3-foxglove-sdk-pip',
    'mcap': 'python3-mcap-pip',
    'nptdms': 'python3-nptdms-pip',
    'opentorsion': 'python3-opentorsion-pip',
    'pymoo': 'python3-pymoo-pip',
}
KDF_ROSDEP = ROOT / 'tools' / 'rosdep.yaml'


def manifest(package):
    return parse_package(SRC / package / 'package.xml')


def imports(package):
    """{top-level module: the first file importing it} of a package's modules, without the
    standard library and the package itself."""
    found = {}
    for path in sorted((SRC / package / package).rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top not in sys.stdlib_module_names and top != package:
                    found.setdefault(top, path.relative_to(SRC))
    return found


def rosdep_key(module):
    """The key a package.xml names for an imported module: a ROS package's own name, else the
    library's rosdep key; None if neither is known."""
    if module in PACKAGES or (ROS_INDEX / module).is_file():
        return module
    return ROSDISTRO_KEYS.get(module) or KDF_KEYS.get(module)


def setup_arguments(package):
    """The constant keyword arguments of the setup() call of a package's setup.py."""
    tree = ast.parse((SRC / package / 'setup.py').read_text())
    call = next(node for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, 'id', None) == 'setup')
    arguments = {}
    for keyword in call.keywords:
        try:
            arguments[keyword.arg] = ast.literal_eval(keyword.value)
        except ValueError:
            continue  # computed (name=package_name, data_files with glob)
    return arguments


def console_scripts(package):
    """{executable: 'module:function'} of a package's console scripts."""
    scripts = setup_arguments(package).get('entry_points', {}).get('console_scripts', [])
    return dict(tuple(part.strip() for part in line.split('=', 1)) for line in scripts)


@pytest.mark.parametrize('package', PACKAGES)
def test_each_manifest_is_valid_and_agrees_with_its_package(package):
    xml = manifest(package)  # catkin_pkg raises InvalidPackage on what it refuses
    xml.validate()
    assert xml.name == package
    build_type = xml.get_build_type()
    if package == 'kdf_msgs':
        assert build_type == 'ament_cmake'
        assert 'rosidl_interface_packages' in [group.name for group in xml.member_of_groups]
        return
    assert build_type == 'ament_python'
    assert xml.version == setup_arguments(package)['version']
    assert (SRC / package / 'resource' / package).is_file()  # its ament index marker


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_every_import_is_declared_with_its_rosdep_key_and_nothing_else(package):
    found = imports(package)
    unknown = [f'{module} ({path})' for module, path in found.items() if not rosdep_key(module)]
    assert not unknown, ('no rosdep key known for ' + ', '.join(unknown) + ': add it to '
                         'ROSDISTRO_KEYS, or to KDF_KEYS and tools/rosdep.yaml')
    needed = {rosdep_key(module): path for module, path in found.items()}
    declared = {dependency.name for dependency in manifest(package).exec_depends}
    missing = [f'<exec_depend>{key}</exec_depend> (imported by {path})'
               for key, path in sorted(needed.items()) if key not in declared]
    unused = sorted(declared - set(needed))
    assert not missing, f'{package}/package.xml lacks ' + ', '.join(missing)
    assert not unused, f'{package}/package.xml declares what no module imports: {unused}'


def test_kdf_msgs_declares_the_packages_its_messages_use():
    used = set()
    for path in (SRC / 'kdf_msgs' / 'msg').glob('*.msg'):
        for line in path.read_text().splitlines():
            kind = line.split('#', 1)[0].split()[:1]
            if kind and '/' in kind[0]:
                used.add(kind[0].split('/')[0])
    xml = manifest('kdf_msgs')
    # <depend>: needed to generate the code and by the code generated.
    both = {d.name for d in xml.build_depends} & {d.name for d in xml.exec_depends}
    assert used and used == both, (used, both)
    cmake = (SRC / 'kdf_msgs' / 'CMakeLists.txt').read_text()
    assert set(re.search(r'DEPENDENCIES([^)]*)\)', cmake)[1].split()) == used
    assert 'rosidl_default_generators' in [d.name for d in xml.buildtool_depends]
    assert 'rosidl_default_runtime' in [d.name for d in xml.exec_depends]


def test_kdf_rosdep_keys_are_defined_and_install_the_pinned_packages():
    defined = yaml.safe_load(KDF_ROSDEP.read_text())
    assert set(defined) == set(KDF_KEYS.values())
    assert not set(defined) & set(ROSDISTRO_KEYS.values())
    pinned = {re.split(r'[\[=<>~! ]', line, maxsplit=1)[0].lower()
              for line in (ROOT / 'requirements.txt').read_text().splitlines()
              if line.strip() and not line.startswith('#')}
    for key, platforms in defined.items():
        for platform in ('debian', 'ubuntu'):
            packages = platforms[platform]['pip']['packages']
            assert packages and {p.lower() for p in packages} <= pinned, (key, platform)


def test_every_executable_names_a_module_of_its_package():
    for package in PYTHON_PACKAGES:
        scripts = console_scripts(package)
        assert scripts, package
        for executable, target in scripts.items():
            module, _, function = target.partition(':')
            path = SRC / package / Path(*module.split('.')).with_suffix('.py')
            assert module.split('.')[0] == package and path.is_file(), (executable, target)
            assert f'def {function}(' in path.read_text(), (executable, target)
