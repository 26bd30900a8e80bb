"""Launch files (for a full ROS 2 install, where `ros2 launch` exists) name real executables.

launch/launch_ros are not installable here, so the files are checked statically: they
parse, define generate_launch_description, and every Node(package=, executable=) they
start is an executable installed where `ros2 launch` looks for it.
"""
import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((REPO / 'ros2_ws' / 'src').glob('*/launch/*.launch.py'))


def started_nodes(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'Node':
            keywords = {k.arg: k.value for k in node.keywords}
            yield keywords['package'].value, keywords['executable'].value


def test_every_package_ships_a_launch_file():
    assert {path.parts[-3] for path in LAUNCH_FILES} == {
        'fastslam_sim', 'fastslam_robot', 'landmark_broker'}


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_starts_installed_executables(path):
    tree = ast.parse(path.read_text())
    assert any(isinstance(f, ast.FunctionDef) and f.name == 'generate_launch_description'
               for f in tree.body)
    package = path.parts[-3]
    assert (REPO / 'ros2_ws' / 'install' / package / 'share' / package / 'launch' /
            path.name).is_file(), 'not installed'
    nodes = list(started_nodes(tree))
    assert nodes
    for node_package, executable in nodes:
        assert (REPO / 'ros2_ws' / 'install' / node_package / 'lib' / node_package /
                executable).is_file(), (node_package, executable)
