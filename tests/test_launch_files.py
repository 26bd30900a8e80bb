"""Launch files (for a full ROS 2 install, where `ros2 launch` exists) name real executables.

launch/launch_ros are not installable here, so the files are checked statically: they
parse, define generate_launch_description, and every Node(package=, executable=) they
start is an executable installed where `ros2 launch` looks for it. The whole-run launch
file's node list is built against stand-ins of launch and launch_ros, and checked.
"""
import ast
import importlib.util
import sys
import types
from pathlib import Path

import pytest
from declared_parameters import declared_parameters

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((REPO / 'ros2_ws' / 'src').glob('*/launch/*.launch.py'))


def started_nodes(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'Node':
            keywords = {k.arg: k.value for k in node.keywords}
            yield keywords['package'].value, keywords['executable'].value


def test_every_node_package_and_the_bringup_ship_a_launch_file():
    assert {path.parts[-3] for path in LAUNCH_FILES} == {
        'fastslam_sim', 'fastslam_robot', 'landmark_broker', 'fastslam_bringup'}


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


def launch_module(path, monkeypatch):
    """A launch file imported against minimal stand-ins of launch and launch_ros.

    The stand-ins record what they are given; LaunchConfiguration(name).perform(context)
    is context[name].
    """
    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    stand_ins = {'launch': {'LaunchDescription': Recorded},
                 'launch.actions': {'DeclareLaunchArgument': Recorded, 'OpaqueFunction': Recorded},
                 'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration},
                 'launch_ros': {}, 'launch_ros.actions': {'Node': Recorded}}
    for name, attributes in stand_ins.items():
        module = types.ModuleType(name)
        module.__dict__.update(attributes)
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# What run_scenario gives the nodes beyond the launch file: waits for its recorder, and
# timeouts from its --sync-timeout-s (the launch file leaves the nodes' defaults).
RUN_SCENARIO_ONLY = {'fastslam_robot': {'required_output_subscribers', 'fusion_wait_timeout_s'},
                     'landmark_broker': {'required_output_subscribers', 'sync_wait_timeout_s'},
                     'fastslam_sim': set()}


@pytest.mark.parametrize('mode', ['synchronous', 'free_running'])
def test_whole_run_launch_file_gives_the_nodes_what_run_scenario_does(monkeypatch, mode):
    from fastslam_bringup.run_scenario import RunPlan, parse_args
    path = REPO / 'ros2_ws' / 'src' / 'fastslam_bringup' / 'launch' / 'multi_robot_fastslam.launch.py'
    launch = launch_module(path, monkeypatch)
    context = {'scenario': 'four_robots', 'strategy': 'mean', 'num_particles': '70',
               'mode': mode, 'seed': '7', 'fusion_mode': 'replace'}
    nodes = [node.kwargs for node in launch.nodes_for(context)]
    plan = RunPlan(parse_args(['--scenario', 'four_robots', '--fusion', 'mean', '--particles',
                               '70', '--mode', mode, '--seed', '7', '--fusion-mode', 'replace',
                               '--out', 'unused']))
    assert [(n['package'], n.get('namespace')) for n in nodes] == [
        ('fastslam_sim', None), ('landmark_broker', None),
        *[('fastslam_robot', robot) for robot in plan.robots]]
    expected = [{'scenario': str(plan.scenario_path), 'mode': mode, 'seed': 7},
                plan.broker_parameters(),
                *[plan.robot_parameters(index, robot) for index, robot in enumerate(plan.robots)]]
    for node, wanted in zip(nodes, expected):
        parameter_file, overrides = node['parameters']
        assert Path(parameter_file).is_file()
        declared = {name for name, _, _ in declared_parameters(node['package'])}
        assert set(overrides) <= declared | {'use_sim_time'}, node['package']
        # The rest are the nodes' defaults, which run_scenario leaves too.
        assert set(wanted) - set(overrides) == RUN_SCENARIO_ONLY[node['package']]
        assert {name: wanted[name] for name in overrides} == overrides, node['package']
    for node in nodes[2:]:  # the filters are told the simulated noise
        robot = node['parameters'][1]
        assert robot['motion_noise'] == plan.scenario.motion_noise.ravel().tolist()
        assert robot['observation_noise'] == plan.scenario.observation_noise.ravel().tolist()
