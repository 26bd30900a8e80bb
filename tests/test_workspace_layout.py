"""The installed workspace has the layout that `ros2 run` and `ros2 pkg executables` expect,
and the packages form layers: each imports only packages below it, as its package.xml says."""
import ast
import os
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

from source_imports import imported_modules

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / 'ros2_ws' / 'src'
INSTALL = REPO / 'ros2_ws' / 'install'
# Each package may use only those of a lower layer (README, Layout).
LAYERS = {
    'fastslam_msgs': 0,
    'fastslam_util': 1,
    'fastslam_robot': 2, 'landmark_broker': 2, 'fastslam_sim': 2, 'fastslam_bag': 2,
    'fastslam_mrclam': 3,
    'fastslam_bringup': 4,
}
PYTHON_PACKAGES = sorted(name for name in LAYERS if name != 'fastslam_msgs')
LIBRARY_PACKAGES = {'fastslam_util'}  # shared plumbing: no executables of its own


def console_scripts(package):
    """The executables a package declares in its setup.py entry points."""
    tree = ast.parse((SRC / package / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            entry_points = ast.literal_eval(node.value)
            return [spec.split('=')[0].strip() for spec in entry_points['console_scripts']]
    return []


EXECUTABLES = [(package, exe) for package in PYTHON_PACKAGES for exe in console_scripts(package)]


def declared_dependencies(package, tags=('depend', 'exec_depend', 'build_depend')):
    root = ElementTree.parse(SRC / package / 'package.xml').getroot()
    return {element.text.strip() for tag in tags for element in root.iter(tag)}


def imported_workspace_packages(paths):
    """Workspace packages that the Python files ``paths`` import (by top-level name)."""
    return imported_modules(paths) & set(LAYERS)


def sources(package):
    """A package's Python modules and launch files (not its tests)."""
    return sorted(p for p in (SRC / package).rglob('*.py')
                  if 'test' not in p.relative_to(SRC / package).parts and p.name != 'setup.py')


def test_the_layers_name_every_package_of_the_workspace():
    assert {path.parent.name for path in SRC.glob('*/package.xml')} == set(LAYERS)


@pytest.mark.parametrize('package', PYTHON_PACKAGES + ['fastslam_msgs'])
def test_package_is_in_the_ament_index(package):
    prefix = INSTALL / package
    assert (prefix / 'share/ament_index/resource_index/packages' / package).is_file()
    assert (prefix / 'share' / package / 'package.xml').is_file()


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_a_package_imports_only_packages_below_it_that_it_declares(package):
    used = imported_workspace_packages(sources(package)) - {package}
    assert used <= declared_dependencies(package), 'imported but not in package.xml'
    above = {other for other in used if LAYERS[other] >= LAYERS[package]}
    assert not above, f'{package} (layer {LAYERS[package]}) imports {above}'


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_a_package_declares_workspace_dependencies_only_below_it(package):
    declared = declared_dependencies(package) & set(LAYERS)
    assert all(LAYERS[other] < LAYERS[package] for other in declared), declared


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_a_package_s_tests_use_only_it_and_what_it_depends_on(package):
    tests = sorted((SRC / package / 'test').glob('*.py'))
    used = imported_workspace_packages(tests) - {package}
    assert used <= declared_dependencies(package, ('depend', 'exec_depend', 'test_depend'))


def test_robot_broker_and_simulator_share_no_code_but_the_plumbing():
    """Models stay apart: a shared bug could not cancel itself out."""
    for package in ('fastslam_robot', 'landmark_broker', 'fastslam_sim'):
        used = imported_workspace_packages(sources(package)) - {package}
        assert used <= {'fastslam_msgs', 'fastslam_util'}, (package, used)


def test_the_shared_rules_import_without_ros():
    """fastslam_util's ROS-free modules need numpy and the standard library only."""
    probe = (
        'import importlib.abc, sys\n'
        'class Block(importlib.abc.MetaPathFinder):\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        '        top = name.split(".")[0]\n'
        '        if top in ("rclpy", "rosidl_runtime_py", "builtin_interfaces", "rcl_interfaces")'
        ' or top.endswith("_msgs"):\n'
        '            raise ImportError(name + " is blocked")\n'
        'sys.meta_path.insert(0, Block())\n'
        'import numpy.linalg\n'
        'before = set(sys.modules)\n'
        'import fastslam_util.rules, fastslam_util.errors, fastslam_util.lockstep\n'
        'added = {name.split(".")[0] for name in set(sys.modules) - before}\n'
        'foreign = added - set(sys.stdlib_module_names) - {"numpy", "fastslam_util"}\n'
        'assert not foreign, foreign\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        filter(None, [str(SRC / 'fastslam_util'), os.environ.get('PYTHONPATH')])))
    result = subprocess.run([sys.executable, '-c', probe], env=env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr


def test_every_package_but_the_plumbing_declares_executables():
    assert {package for package, _ in EXECUTABLES} == set(PYTHON_PACKAGES) - LIBRARY_PACKAGES


@pytest.mark.parametrize('package,executable', EXECUTABLES)
def test_executable_is_installed_where_ros2_run_looks_and_answers_help(package, executable, ros_env):
    path = INSTALL / package / 'lib' / package / executable
    assert path.is_file() and os.access(path, os.X_OK)
    result = subprocess.run([str(path), '--help'], env=ros_env, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'usage' in result.stdout.lower()


@pytest.mark.parametrize('package,folder', [
    ('fastslam_robot', 'config'), ('fastslam_robot', 'launch'), ('landmark_broker', 'config'),
    ('landmark_broker', 'launch'), ('fastslam_sim', 'config'), ('fastslam_sim', 'scenarios'),
    ('fastslam_sim', 'launch'), ('fastslam_mrclam', 'config'), ('fastslam_bringup', 'launch')])
def test_data_files_are_installed_into_the_package_share(package, folder):
    shipped = {path.name for path in (SRC / package / folder).iterdir() if path.is_file()}
    installed = {path.name for path in (INSTALL / package / 'share' / package / folder).iterdir()}
    assert shipped and shipped <= installed
