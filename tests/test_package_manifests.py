"""Every package.xml declares what its code imports and what it starts, by rosdep keys.

`rosdep install --from-paths ros2_ws/src` and bloom read nothing else: a module imported
but not declared is missing on a machine set up from the manifests, a key that rosdep
cannot resolve stops the install. So, per package:

* the imports of its modules and launch files, and the packages whose executables it
  starts (launch files' ``Node(package=...)``, run_scenario's ``executable(package, ...)``),
  are exactly its ``depend`` + ``exec_depend`` (nothing missing, nothing stale);
* the imports of its tests are among those plus its ``test_depend``;
* every key is a ROS package, a key of rosdistro's rosdep/python.yaml, or a key of the
  workspace's own ros2_ws/rosdep.yaml, whose PyPI packages requirements/project.txt
  installs (so `make setup` and `rosdep install` bring the same modules).
"""
import ast
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest
import yaml

from source_imports import imported_modules

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / 'ros2_ws' / 'src'
PACKAGES = sorted(path.parent.name for path in SRC.glob('*/package.xml'))
PYTHON_PACKAGES = [name for name in PACKAGES if (SRC / name / 'setup.py').is_file()]

# Import name -> (rosdep key, PyPI distribution that provides it).
PYTHON_KEYS = {
    'numpy': ('python3-numpy', 'numpy'),
    'yaml': ('python3-yaml', 'PyYAML'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'pytest': ('python3-pytest', 'pytest'),
    'websockets': ('python3-websockets', 'websockets'),
    'rosbags': ('python3-rosbags-pip', 'rosbags'),
    'mcap': ('python3-mcap-pip', 'mcap'),
    'mcap_ros2': ('python3-mcap-ros2-support-pip', 'mcap-ros2-support'),
    'zstandard': ('python3-zstandard', 'zstandard'),
    'foxglove': ('python3-foxglove-sdk-pip', 'foxglove-sdk'),
}
# Keys defined in rosdistro's rosdep/python.yaml (each looked up there).
ROSDISTRO_KEYS = {'python3-numpy', 'python3-yaml', 'python3-matplotlib', 'python3-pytest',
                  'python3-websockets', 'python3-rosbags-pip'}
# ROS packages are their own keys; these are imported by module name.
ROS_PACKAGES = {'rclpy', 'launch', 'launch_ros', 'ament_index_python', 'rcl_interfaces',
                'builtin_interfaces', 'rosidl_runtime_py', 'tf2_ros', 'rosbag2_py'}
WORKSPACE_ROSDEP = REPO / 'ros2_ws' / 'rosdep.yaml'


def is_ros_package(name):
    return (name in ROS_PACKAGES or name in PACKAGES
            or name.endswith(('_msgs', '_interfaces', '_srvs')))


def key_of(module):
    if is_ros_package(module):
        return module
    if module not in PYTHON_KEYS:
        raise AssertionError(f'import {module!r}: add its rosdep key to PYTHON_KEYS')
    return PYTHON_KEYS[module][0]


def manifest(package):
    return ElementTree.parse(SRC / package / 'package.xml').getroot()


def declared(package, tags):
    return {element.text.strip() for tag in tags for element in manifest(package).iter(tag)}


def python_files(package, tests):
    root = SRC / package
    return sorted(path for path in root.rglob('*.py') if path.name != 'setup.py'
                  and ('test' in path.relative_to(root).parts) == tests)


def console_scripts(package):
    tree = ast.parse((SRC / package / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            return {spec.split('=')[0].strip()
                    for spec in ast.literal_eval(node.value).get('console_scripts', [])}
    return set()


def started_packages(paths):
    """Packages whose executables the files start: ``Node(package='p', ...)`` of launch
    files, and ``('p', 'executable')`` pairs (run_scenario's ``executable(p, name)``, its
    feeder tuples) naming an installed console script of a workspace package."""
    found = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'Node':
                for keyword in node.keywords:
                    if keyword.arg == 'package' and isinstance(keyword.value, ast.Constant):
                        found.add(keyword.value.value)
            pair = (node.args if isinstance(node, ast.Call) else
                    node.elts if isinstance(node, ast.Tuple) else [])
            if (len(pair) == 2 and all(isinstance(e, ast.Constant) and isinstance(e.value, str)
                                       for e in pair)):
                package, executable = pair[0].value, pair[1].value
                if package in PYTHON_PACKAGES and executable in console_scripts(package):
                    found.add(package)
    return found


TYPE_NAME = re.compile(r'\b([a-z][a-z0-9_]*)/(?:msg|srv)/[A-Z]\w*')


def named_interface_packages(paths):
    """Interface packages whose types the files name in code (``'pkg/msg/Type'`` strings:
    a bag's topic types, definitions looked up in the ament index), docstrings aside."""
    found = set()
    for path in paths:
        tree = ast.parse(path.read_text(), str(path))
        docstrings = {id(node.value) for node in ast.walk(tree) if isinstance(node, ast.Expr)}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and id(node) not in docstrings):
                found.update(TYPE_NAME.findall(node.value))
    return found


def expected_run_dependencies(package):
    files = python_files(package, tests=False)
    keys = {key_of(module) for module in imported_modules(files)}
    return (keys | started_packages(files) | named_interface_packages(files)) - {package}


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_run_dependencies_are_exactly_what_the_code_imports_and_starts(package):
    wanted = expected_run_dependencies(package)
    have = declared(package, ('depend', 'exec_depend'))
    assert not wanted - have, f'{package}: imported or started but not declared'
    assert not have - wanted, f'{package}: declared but neither imported nor started'


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_test_dependencies_cover_what_the_tests_import(package):
    files = python_files(package, tests=True)
    helpers = {path.stem for path in files} | {'conftest'}
    keys = {key_of(module) for module in imported_modules(files, helpers)} - {package}
    missing = keys - declared(package, ('depend', 'exec_depend', 'test_depend'))
    assert not missing, f'{package}: tests import {missing} without a test_depend'


def test_the_simulation_bringup_declares_every_executable_it_starts():
    """run_scenario and the whole-run launch file start these packages' executables."""
    started = started_packages(python_files('fastslam_bringup', tests=False)) - {'fastslam_bringup'}
    assert {'fastslam_sim', 'fastslam_robot', 'landmark_broker', 'fastslam_bag'} <= started
    assert started <= declared('fastslam_bringup', ('exec_depend',))


def test_the_interfaces_declare_the_packages_their_messages_use():
    used = set()
    for path in (SRC / 'fastslam_msgs' / 'msg').glob('*.msg'):
        for line in path.read_text().splitlines():
            field = line.split('#')[0].split()
            if field and '/' in field[0]:
                used.add(field[0].split('/')[0])
    assert used and used <= declared('fastslam_msgs', ('depend', 'build_depend'))


def workspace_rosdep():
    return yaml.safe_load(WORKSPACE_ROSDEP.read_text())


def test_every_non_ros_key_is_one_rosdep_resolves():
    rules = workspace_rosdep()
    for package in PACKAGES:
        for key in declared(package, ('depend', 'exec_depend', 'test_depend', 'build_depend')):
            if key in PACKAGES or not key.startswith('python3-'):
                continue
            assert key in ROSDISTRO_KEYS or key in rules, (
                f'{package}: rosdep key {key!r} is neither rosdistro\'s nor in '
                f'{WORKSPACE_ROSDEP.relative_to(REPO)}')


def requirement_names():
    names = set()
    for line in (REPO / 'requirements' / 'project.txt').read_text().splitlines():
        line = line.split('#')[0].strip()
        if line:
            names.add(re.split(r'[<>=\[ ;]', line)[0].lower())
    return names


def test_the_workspace_rules_install_what_make_setup_installs():
    rules = workspace_rosdep()
    wanted = requirement_names()
    for key, platforms in rules.items():
        for platform in ('debian', 'ubuntu'):
            rule = platforms[platform]
            if isinstance(rule, dict):  # a pip rule: the package must be a requirement
                assert key.endswith('-pip'), key
                assert {name.lower() for name in rule['pip']['packages']} <= wanted, key
            else:  # a system package: the same module comes from PyPI in make setup
                module = next(m for m, (k, _) in PYTHON_KEYS.items() if k == key)
                assert PYTHON_KEYS[module][1].lower() in wanted, key


def test_every_imported_python_module_is_a_project_requirement():
    wanted = requirement_names()
    modules = set()
    for package in PYTHON_PACKAGES:
        modules |= imported_modules(python_files(package, tests=False))
        files = python_files(package, tests=True)
        modules |= imported_modules(files, {path.stem for path in files} | {'conftest'})
    for module in modules:
        if not is_ros_package(module):
            assert PYTHON_KEYS[module][1].lower() in wanted, module
