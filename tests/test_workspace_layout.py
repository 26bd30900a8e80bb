"""The installed workspace has the layout that `ros2 run` and `ros2 pkg executables` expect."""
import ast
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / 'ros2_ws' / 'src'
INSTALL = REPO / 'ros2_ws' / 'install'
PYTHON_PACKAGES = ['fastslam_sim', 'fastslam_robot', 'landmark_broker']


def console_scripts(package):
    """The executables a package declares in its setup.py entry points."""
    tree = ast.parse((SRC / package / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            entry_points = ast.literal_eval(node.value)
            return [spec.split('=')[0].strip() for spec in entry_points['console_scripts']]
    return []


EXECUTABLES = [(package, exe) for package in PYTHON_PACKAGES for exe in console_scripts(package)]


@pytest.mark.parametrize('package', PYTHON_PACKAGES + ['fastslam_msgs'])
def test_package_is_in_the_ament_index(package):
    prefix = INSTALL / package
    assert (prefix / 'share/ament_index/resource_index/packages' / package).is_file()
    assert (prefix / 'share' / package / 'package.xml').is_file()


def test_every_python_package_declares_executables():
    assert {package for package, _ in EXECUTABLES} == set(PYTHON_PACKAGES)


@pytest.mark.parametrize('package,executable', EXECUTABLES)
def test_executable_is_installed_where_ros2_run_looks_and_answers_help(package, executable, ros_env):
    path = INSTALL / package / 'lib' / package / executable
    assert path.is_file() and os.access(path, os.X_OK)
    result = subprocess.run([str(path), '--help'], env=ros_env, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'usage' in result.stdout.lower()
