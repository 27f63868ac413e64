"""Pure logic imports no rclpy: models, kinematics, tables, order tracking and the nodes'
decisions run and are tested without ROS. The rule is by folder: only the modules in a
ROS folder (``nodes``, ``ros``, ``graph``, ``bench``, ``app``) may import rclpy or kdf_msgs."""
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
ROS_FOLDERS = {'nodes', 'ros', 'graph', 'bench', 'app'}
PACKAGES = ('kdf_sim', 'kdf_control', 'kdf_analysis')


def module_name(path):
    parts = path.relative_to(SRC).with_suffix('').parts[1:]
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


MODULES = sorted(module_name(path) for package in PACKAGES
                 for path in (SRC / package / package).rglob('*.py'))
PURE = [m for m in MODULES if not ROS_FOLDERS & set(m.split('.')[1:])]


def test_every_folder_is_a_package_of_known_kind():
    # A module outside the packages' folders would escape the rule.
    for package in PACKAGES:
        for folder in (SRC / package / package).rglob('*'):
            if (folder.is_dir() and folder.name not in ('__pycache__', 'data')
                    and 'data' not in folder.parts):
                assert (folder / '__init__.py').is_file(), folder


def test_there_are_pure_and_ros_modules():
    assert 'kdf_sim.dynamics.drivetrain' in PURE and 'kdf_analysis.orders.tracker' in PURE
    assert 'kdf_sim.nodes.sim_node' in MODULES and 'kdf_sim.nodes.sim_node' not in PURE


@pytest.mark.parametrize('module', PURE)
def test_module_imports_without_rclpy(module):
    # rclpy made unimportable: any import of it, direct or indirect, fails.
    code = f"import sys; sys.modules['rclpy'] = None; import {module}; " \
           "assert not any(m.startswith(('rclpy.', 'kdf_msgs')) for m in sys.modules)"
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
