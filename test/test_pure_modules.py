"""Pure logic imports no rclpy: models, kinematics, tables and order tracking run and
are tested without ROS."""
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'
ROS_MODULES = {'sim_node', 'control_node', 'analysis_node', 'replay_node', 'rosutil', 'graph', 'runup', 'cli'}
PURE = sorted(f'{path.parent.name}.{path.stem}' for package in ('kdf_sim', 'kdf_control', 'kdf_analysis')
              for path in (SRC / package / package).glob('*.py')
              if path.stem not in ROS_MODULES and path.stem != '__init__')


def test_there_are_pure_modules():
    assert 'kdf_sim.drivetrain' in PURE and 'kdf_analysis.orders' in PURE


@pytest.mark.parametrize('module', PURE)
def test_module_imports_without_rclpy(module):
    # rclpy made unimportable: any import of it, direct or indirect, fails.
    code = f"import sys; sys.modules['rclpy'] = None; import {module}; " \
           "assert not any(m.startswith(('rclpy.', 'kdf_msgs')) for m in sys.modules)"
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
