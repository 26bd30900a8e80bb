"""Launch files (for a full ROS 2 install, where `ros2 launch` exists) name real executables.

launch/launch_ros are not installable here, so the files are checked statically: they
parse, define generate_launch_description, every argument they declare has a description
(`ros2 launch -s` shows it), every Node(package=, executable=) they start is an executable
installed where `ros2 launch` looks for it, and a launch that starts the simulator or the
bag player shuts down when that process exits (an OnProcessExit handler emitting Shutdown).
The whole-run launch file takes its nodes from the run plan (fastslam_bringup.run_plan), so
its actions are built against stand-ins of launch and launch_ros (they only record what they
are given) and checked: its nodes are the plan's, with run_scenario's parameters, recorded or
not, a launched replay gets the parameters a run_scenario replay of the same bag gets, and
the handler of the feeder's exit writes a recorded run's run.yaml and shuts down. Its
lifecycle events are played as the managed nodes would answer them (:func:`bring_up`): the
broker and the robots are LifecycleNodes started with autostart false, asked to configure,
then to activate, the feeder starts once every one is active, and a node that fails to
configure ends the launch, named.
"""
import ast
import importlib.util
import sys
import types
from pathlib import Path

import pytest
import yaml
from declared_parameters import declared_parameters

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((REPO / 'ros2_ws' / 'src').glob('*/launch/*.launch.py'))
WHOLE_RUN = REPO / 'ros2_ws' / 'src' / 'fastslam_bringup' / 'launch' / 'multi_robot_fastslam.launch.py'
# The node launch files name their nodes literally; the whole run's come from the run plan.
NODE_LAUNCH_FILES = [path for path in LAUNCH_FILES if path != WHOLE_RUN]


def started_nodes(tree):
    """(package, executable) of every Node(...) with both given as literals, and of the
    literal (package, executable, ...) tuples a launch file picks a Node's from."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'Node':
            keywords = {k.arg: k.value for k in node.keywords}
            if all(isinstance(keywords.get(k), ast.Constant) for k in ('package', 'executable')):
                yield keywords['package'].value, keywords['executable'].value
        elif isinstance(node, ast.Tuple) and len(node.elts) >= 2 and all(
                isinstance(e, ast.Constant) and isinstance(e.value, str) for e in node.elts[:2]):
            package, executable = node.elts[0].value, node.elts[1].value
            if (REPO / 'ros2_ws' / 'src' / package / 'package.xml').is_file() and \
                    executable in FEEDERS:
                yield package, executable


def calls(tree, name):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == name:
            yield node


@pytest.mark.parametrize('path', NODE_LAUNCH_FILES, ids=lambda p: p.name)
def test_every_launch_argument_has_a_description(path):
    declared = list(calls(ast.parse(path.read_text()), 'DeclareLaunchArgument'))
    assert declared
    for call in declared:
        keywords = {k.arg: k.value for k in call.keywords}
        name = ast.literal_eval(call.args[0])
        assert 'description' in keywords, f'{path.name}: argument {name} has no description'
        text = ast.literal_eval(keywords['description'])
        assert text.strip() and text != 'no description given', (path.name, name)


FEEDERS = {'world_simulator', 'bag_player'}


@pytest.mark.parametrize('path', NODE_LAUNCH_FILES, ids=lambda p: p.name)
def test_a_launch_that_starts_the_feeder_shuts_down_when_it_exits(path):
    """OnProcessExit(target_action=<the feeder Node>, on_exit=[EmitEvent(Shutdown())])."""
    tree = ast.parse(path.read_text())
    feeders = {}  # variable name -> executable, of Node(...) calls assigned to a name
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call) \
                and getattr(node.value.func, 'id', None) == 'Node':
            keywords = {k.arg: k.value for k in node.value.keywords}
            executable = keywords.get('executable')
            if isinstance(executable, ast.Constant) and executable.value in FEEDERS:
                feeders[node.targets[0].id] = executable.value
            elif isinstance(executable, ast.Name):  # chosen at launch time among FEEDERS
                feeders[node.targets[0].id] = executable.id
    starts_feeder = any(executable in FEEDERS for _, executable in started_nodes(tree)) or (
        'world_simulator' in path.read_text() or 'bag_player' in path.read_text())
    if not starts_feeder:
        return
    handled = set()
    for handler in calls(tree, 'OnProcessExit'):
        keywords = {k.arg: k.value for k in handler.keywords}
        emitted = [event for call in ast.walk(keywords['on_exit'])
                   if isinstance(call, ast.Call) and getattr(call.func, 'id', None) == 'EmitEvent'
                   for event in ast.walk(call)
                   if isinstance(event, ast.Call) and getattr(event.func, 'id', None) == 'Shutdown']
        if emitted and isinstance(keywords['target_action'], ast.Name):
            handled.add(keywords['target_action'].id)
    assert feeders and set(feeders) <= handled, (path.name, feeders, handled)


def test_every_node_package_and_the_bringup_ship_a_launch_file():
    assert {path.parts[-3] for path in LAUNCH_FILES} == {
        'fastslam_sim', 'fastslam_robot', 'landmark_broker', 'fastslam_bringup'}


@pytest.mark.parametrize('path', NODE_LAUNCH_FILES, ids=lambda p: p.name)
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

    stand_in = {name: type(name, (Recorded,), {}) for name in (
        'LaunchDescription', 'DeclareLaunchArgument', 'OpaqueFunction', 'RegisterEventHandler',
        'EmitEvent', 'OnProcessExit', 'Shutdown', 'Node', 'SetEnvironmentVariable', 'LogInfo',
        'LifecycleNode', 'OnStateTransition', 'ChangeState', 'matches_action', 'TimerAction')}
    stand_ins = {'launch': {'LaunchDescription': stand_in['LaunchDescription']},
                 'launch.actions': {name: stand_in[name] for name in (
                     'DeclareLaunchArgument', 'OpaqueFunction', 'RegisterEventHandler',
                     'EmitEvent', 'SetEnvironmentVariable', 'LogInfo', 'TimerAction')},
                 'launch.event_handlers': {'OnProcessExit': stand_in['OnProcessExit']},
                 'launch.events': {'Shutdown': stand_in['Shutdown'],
                                   'matches_action': stand_in['matches_action']},
                 'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration},
                 'launch_ros': {},
                 'launch_ros.actions': {'Node': stand_in['Node'],
                                        'LifecycleNode': stand_in['LifecycleNode']},
                 'launch_ros.event_handlers': {
                     'OnStateTransition': stand_in['OnStateTransition']},
                 'launch_ros.events': {},
                 'launch_ros.events.lifecycle': {'ChangeState': stand_in['ChangeState']}}
    for name, attributes in stand_ins.items():
        module = types.ModuleType(name)
        module.__dict__.update(attributes)
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CONTEXT = {'scenario': 'paper_two_robots', 'strategy': '', 'num_particles': '', 'mode': 'synchronous',
           'seed': '', 'fusion_mode': '', 'replay': '', 'record': 'false', 'bag': '', 'rate_hz': '',
           'steps': '', 'sync_timeout_s': '', 'startup_timeout_s': '',
           'unknown_starts': ''}


def whole_run_actions(monkeypatch, **arguments):
    return launch_module(WHOLE_RUN, monkeypatch).nodes_for({**CONTEXT, **arguments})


NODE_ACTIONS = ('Node', 'LifecycleNode')
# Transition id -> (the transition state a node passes through, the state it reaches).
TRANSITION_STATES = {1: ('configuring', 'inactive'), 3: ('activating', 'active')}


def bring_up(actions, refuse=None):
    """Play a launch's lifecycle events as its managed nodes answer them: each requested
    transition succeeds, but ``refuse``'s (a node action) configure, which leaves it
    unconfigured. Returns [(the node action, transition id)] in the order asked, and the
    actions the launch took in answer (the next requests excepted)."""
    handlers = {}
    for action in actions:
        if type(action).__name__ == 'RegisterEventHandler' and \
                type(action.args[0]).__name__ == 'OnStateTransition':
            handler = action.args[0].kwargs
            handlers[(id(handler['target_lifecycle_node']), handler['start_state'])] = \
                handler['entities']
    requests = [action for action in actions if type(action).__name__ == 'EmitEvent'
                and type(action.kwargs['event']).__name__ == 'ChangeState']
    asked, taken = [], []
    while requests:
        event = requests.pop(0).kwargs['event'].kwargs
        (target,) = event['lifecycle_node_matcher'].args
        transition = event['transition_id']
        asked.append((target, transition))
        passing, reached = TRANSITION_STATES[transition]
        if target is refuse and transition == 1:
            reached = 'unconfigured'
        context = types.SimpleNamespace(locals=types.SimpleNamespace(event=types.SimpleNamespace(
            start_state=passing, goal_state=reached)))
        for entity in handlers[(id(target), passing)]:
            assert type(entity).__name__ == 'OpaqueFunction'
            for answer in entity.kwargs['function'](context):
                if type(answer).__name__ == 'EmitEvent' and \
                        type(answer.kwargs['event']).__name__ == 'ChangeState':
                    requests.append(answer)
                else:
                    taken.append(answer)
    return asked, taken


def launched_nodes(actions):
    """(package, executable, namespace, parameters) of every node a launch starts, those it
    starts once the managed nodes are active included."""
    nodes = [action for action in actions if type(action).__name__ in NODE_ACTIONS]
    nodes += [action for action in bring_up(actions)[1] if type(action).__name__ in NODE_ACTIONS]
    for node in nodes:
        node = node.kwargs
        assert (REPO / 'ros2_ws' / 'install' / node['package'] / 'lib' / node['package'] /
                node['executable']).is_file(), node  # where `ros2 launch` looks for it
    return [(node.kwargs['package'], node.kwargs['executable'], node.kwargs['namespace'] or None,
             *node.kwargs['parameters']) for node in nodes]


def planned(*arguments, bag=None):
    """What run_scenario with ``arguments`` starts: (package, executable, namespace,
    parameters) of each node, but for the feeder's timing file (the runner's own)."""
    from fastslam_bringup.run_plan import RunOptions, RunPlan
    from fastslam_bringup.run_scenario import parse_args
    plan = RunPlan(RunOptions.of(parse_args([*arguments, '--out', 'unused'])))
    return [(node.package, node.executable, node.namespace, node.parameters)
            for node in plan.nodes(bag=bag)]


@pytest.mark.parametrize('mode', ['synchronous', 'free_running'])
@pytest.mark.parametrize('record', ['false', 'true'])
def test_whole_run_launch_starts_what_run_scenario_starts(monkeypatch, tmp_path, mode, record):
    bag = tmp_path / 'launched' if record == 'true' else None
    actions = whole_run_actions(monkeypatch, scenario='four_robots', strategy='mean',
                                num_particles='70', mode=mode, seed='7', fusion_mode='replace',
                                sync_timeout_s='12', record=record, bag=str(bag or ''))
    expected = planned('--scenario', 'four_robots', '--fusion', 'mean', '--particles', '70',
                       '--mode', mode, '--seed', '7', '--fusion-mode', 'replace',
                       '--sync-timeout-s', '12', bag=bag)
    assert launched_nodes(actions) == expected
    executables = [node[1] for node in expected]
    assert executables == [*(['bag_recorder'] if bag else []), 'landmark_broker',
                           *['fastslam_node'] * 4, 'world_simulator']
    for package, _, namespace, parameters in expected[1 if bag else 0:-1]:
        declared = {name for name, _, _ in declared_parameters(package)}
        assert set(parameters) <= declared | {'use_sim_time'}, package
    broker = expected[-6][3]
    assert broker['sync_wait_timeout_s'] == 4.0  # a third of the sync timeout, as run_scenario
    for *_, robot in expected[-5:-1]:  # the filters are told the simulated noise
        assert robot['num_particles'] == 70 and robot['fusion_mode'] == 'replace'
        assert robot['fusion_wait_timeout_s'] == 8.0
        assert robot.get('required_output_subscribers') == (1 if bag else None)


@pytest.mark.parametrize('robots', ['all', 'robot2'])
def test_unknown_starts_reach_the_robots_and_the_broker_as_from_run_scenario(monkeypatch,
                                                                             tmp_path, robots):
    bag = tmp_path / 'launched'
    actions = whole_run_actions(monkeypatch, unknown_starts=robots, record='true', bag=str(bag))
    expected = planned('--unknown-starts', *([] if robots == 'all' else [robots]), bag=bag)
    assert launched_nodes(actions) == expected
    unknown = ['robot1', 'robot2'] if robots == 'all' else ['robot2']
    recorder, broker, *robot_nodes, _ = expected
    assert broker[3]['unknown_start_robots'] == unknown
    assert [robot[3].get('start_unknown', False) for robot in robot_nodes] == [
        name in unknown for name in ('robot1', 'robot2')]
    assert {f'/{name}/fused_landmarks={"fastslam_msgs/msg/LandmarkEstimateArray"}'
            for name in unknown} | {
        '/landmark_broker/alignment=fastslam_msgs/msg/FrameAlignmentArray'} <= set(
        recorder[3]['topics'])


def test_every_whole_run_argument_is_declared_with_a_description(monkeypatch):
    launch = launch_module(WHOLE_RUN, monkeypatch)
    declared = [action for action in launch.generate_launch_description().args[0]
                if type(action).__name__ == 'DeclareLaunchArgument']
    for action in declared:
        assert action.kwargs['description'].strip(), action.args[0]
    assert {action.args[0] for action in declared} == set(CONTEXT)
    assert {action.args[0]: action.kwargs['default_value'] for action in declared} == CONTEXT


def test_defaults_are_the_nodes_own(monkeypatch):
    """An empty argument is the plan's default, and the plan's defaults are the nodes'."""
    from fastslam_robot.core.config import FastSlamConfig
    from landmark_broker.broker_node import PARAMETERS
    nodes = launched_nodes(whole_run_actions(monkeypatch))
    assert nodes == planned()
    broker_default = next(default for name, default, _ in PARAMETERS if name == 'strategy')
    assert nodes[0][3]['strategy'] == broker_default
    assert nodes[1][3]['num_particles'] == FastSlamConfig().num_particles
    robot_defaults = {name: default for name, default, _ in declared_parameters('fastslam_robot')}
    assert nodes[1][3]['num_particles'] == robot_defaults['num_particles']
    assert nodes[1][3]['fusion_mode'] == robot_defaults['fusion_mode']


def test_the_whole_run_launch_loads_the_nodes_dds_profile_unless_one_is_named(monkeypatch):
    """Its first action points Fast DDS at fastslam_util's profile, before any node starts;
    a profile file of the user's own is kept (no action)."""
    from fastslam_util.dds import PROFILES_VARIABLE, profiles_path
    monkeypatch.delenv(PROFILES_VARIABLE, raising=False)
    monkeypatch.delenv('FASTDDS_DEFAULT_PROFILES_FILE', raising=False)
    monkeypatch.delenv('RMW_IMPLEMENTATION', raising=False)
    first = whole_run_actions(monkeypatch)[0]
    assert type(first).__name__ == 'SetEnvironmentVariable'
    assert first.args == (PROFILES_VARIABLE, str(profiles_path()))
    assert profiles_path().is_file()
    monkeypatch.setenv(PROFILES_VARIABLE, '/home/user/my_profiles.xml')
    assert not [a for a in whole_run_actions(monkeypatch)
                if type(a).__name__ == 'SetEnvironmentVariable']


class Exited:
    """What launch hands an OnProcessExit handler: the exit of a process."""

    def __init__(self, returncode):
        self.returncode = returncode


def feeder_exit(actions, returncode=0):
    """The feeder the launch's OnProcessExit handler watches, and what the handler does when
    it exits with ``returncode``."""
    handlers = [a for a in actions if type(a).__name__ == 'RegisterEventHandler'
                and type(a.args[0]).__name__ == 'OnProcessExit']
    assert len(handlers) == 1
    on_exit = handlers[0].args[0]
    assert type(on_exit).__name__ == 'OnProcessExit'
    emitted = on_exit.kwargs['on_exit'](Exited(returncode), None)
    assert [type(e).__name__ for e in emitted] == ['EmitEvent']
    assert type(emitted[0].kwargs['event']).__name__ == 'Shutdown'
    return on_exit.kwargs['target_action']


@pytest.mark.parametrize('record', ['false', 'true'])
def test_the_whole_run_ends_when_the_simulator_exits(monkeypatch, tmp_path, record):
    actions = whole_run_actions(monkeypatch, record=record, bag=str(tmp_path / 'bag'))
    target = feeder_exit(actions)
    assert target in bring_up(actions)[1] and target.kwargs['executable'] == 'world_simulator'


def test_the_launch_brings_the_managed_nodes_up_before_the_feeder_starts(monkeypatch):
    """The broker and the robots are LifecycleNodes with autostart false, each asked to
    configure, then (configured) to activate; the simulator starts once every one is active,
    the other nodes (the recorder) at once."""
    actions = whole_run_actions(monkeypatch, scenario='four_robots', record='true',
                                bag='unused')
    started = {action.kwargs['executable']: action for action in actions
               if type(action).__name__ in NODE_ACTIONS}
    assert type(started.pop('bag_recorder')).__name__ == 'Node'
    assert 'world_simulator' not in started
    managed = [action for action in actions if type(action).__name__ == 'LifecycleNode']
    assert [(a.kwargs['name'], a.kwargs['namespace']) for a in managed] == [
        ('landmark_broker', ''), *[('fastslam', f'robot{i}') for i in range(1, 5)]]
    for action in managed:
        assert action.kwargs['parameters'][0]['autostart'] is False
    asked, taken = bring_up(actions)
    assert [(target.kwargs['name'], transition) for target, transition in asked] == \
        [(action.kwargs['name'], 1) for action in managed] + \
        [(action.kwargs['name'], 3) for action in managed]
    assert [type(action).__name__ for action in taken] == ['LogInfo', 'Node']
    assert taken[-1].kwargs['executable'] == 'world_simulator'
    assert 'active: starting the world_simulator' in taken[0].kwargs['msg']
    assert start_up_check(actions) == []  # every node came up in time


def start_up_check(actions, context=None):
    """What the launch does startup_timeout_s after its start."""
    (timer,) = [action for action in actions if type(action).__name__ == 'TimerAction']
    (check,) = timer.kwargs['actions']
    return check.kwargs['function'](context)


def test_a_node_not_up_within_the_start_up_timeout_ends_the_launch(monkeypatch):
    actions = whole_run_actions(monkeypatch, startup_timeout_s='7')
    (timer,) = [action for action in actions if type(action).__name__ == 'TimerAction']
    assert timer.kwargs['period'] == 7.0
    taken = start_up_check(actions)  # no node answered
    assert [type(action).__name__ for action in taken] == ['LogInfo', 'EmitEvent']
    assert taken[1].kwargs['event'].kwargs['reason'] == (
        'landmark_broker, robot1, robot2 not active within startup_timeout_s 7 s')


def test_a_node_that_fails_to_configure_ends_the_launch_named(monkeypatch, tmp_path):
    bag = tmp_path / 'launched'
    actions = whole_run_actions(monkeypatch, record='true', bag=str(bag))
    bag.mkdir()  # as the recorder makes it
    robot2 = [action for action in actions if type(action).__name__ == 'LifecycleNode'][2]
    assert robot2.kwargs['namespace'] == 'robot2'
    asked, taken = bring_up(actions, refuse=robot2)
    assert (robot2, 3) not in asked
    assert [type(action).__name__ for action in taken] == ['LogInfo', 'EmitEvent']
    assert taken[0].kwargs['msg'].startswith('robot2 failed to configure (now unconfigured')
    shutdown = taken[1].kwargs['event']
    assert type(shutdown).__name__ == 'Shutdown'
    assert shutdown.kwargs['reason'].startswith('robot2 failed to configure')
    assert yaml.safe_load((bag / 'run.yaml').read_text())['status'] == 'failed'


def fake_bag(monkeypatch, folder, robots=('robot1', 'robot2')):
    """A folder the plan takes for a bag of ``robots``' inputs (its topics are all it reads)."""
    from fastslam_bringup import run_plan
    folder.mkdir(exist_ok=True)
    monkeypatch.setattr(run_plan, 'topic_counts', lambda bag: {
        **{f'/{robot}/landmark_observations': 5 for robot in robots},
        '/robot1/odom': 60, '/landmarks/ground_truth': 1})
    return folder


def test_a_recorded_launch_writes_the_run_yaml_its_replays_read(monkeypatch, tmp_path):
    """The bag of a launched run holds its run.yaml once the feeder exits: a replay of it (by
    run_scenario or the launch file) gets the run's seed, particles and robot parameters."""
    bag = tmp_path / 'launched'
    actions = whole_run_actions(monkeypatch, seed='3', num_particles='50', record='true',
                                bag=str(bag))
    bag.mkdir()  # as the recorder makes it
    feeder_exit(actions, returncode=0)
    record = yaml.safe_load((bag / 'run.yaml').read_text())
    assert (record['status'], record['seed'], record['particles']) == ('complete', 3, 50)
    assert (bag / 'scenario.yaml').is_file()
    launched = launched_nodes(actions)
    fake_bag(monkeypatch, bag)
    replay = planned('--replay', str(bag), bag=tmp_path / 'replay')
    assert [node[3] for node in replay if node[1] == 'fastslam_node'] == \
        [node[3] for node in launched if node[1] == 'fastslam_node']
    bag.joinpath('run.yaml').unlink()
    actions = whole_run_actions(monkeypatch, record='true', bag=str(tmp_path / 'failed'))
    (tmp_path / 'failed').mkdir()
    feeder_exit(actions, returncode=1)
    assert yaml.safe_load((tmp_path / 'failed' / 'run.yaml').read_text())['status'] == 'failed'


def test_a_launched_replay_gets_what_a_run_scenario_replay_gets(monkeypatch, tmp_path):
    """Both read the replayed run's run.yaml: seed, particles, fusion, each robot's filter."""
    bag = fake_bag(monkeypatch, tmp_path / 'recorded')
    (bag / 'run.yaml').write_text(yaml.safe_dump({
        'scenario': 'paper_two_robots', 'seed': 11, 'particles': 40, 'fusion': 'mean',
        'fusion_mode': 'replace', 'robots': ['robot1', 'robot2'],
        'robot_parameters': {robot: {'motion_noise': [0.02, 0.0, 0.0, 0.001],
                                     'resampling': 'every_step'}
                             for robot in ('robot1', 'robot2')}}))
    out = tmp_path / 'replay'
    launched = launched_nodes(whole_run_actions(monkeypatch, replay=str(bag), record='true',
                                                bag=str(out)))
    assert launched == planned('--replay', str(bag), bag=out)
    robot1 = launched[2][3]
    assert (robot1['num_particles'], robot1['fusion_mode'], robot1['resampling']) == \
        (40, 'replace', 'every_step')
    assert launched[1][3]['strategy'] == 'mean'
    player = launched[-1]
    assert player[1] == 'bag_player' and player[3]['robots'] == ['robot1', 'robot2']
    assert player[3]['bag'] == str(bag.resolve())


def test_a_replay_of_a_run_with_unknown_starts_keeps_them_unknown(monkeypatch, tmp_path):
    """The robots the replayed run ran with unknown starts (their start_unknown in run.yaml)
    stay so, and the broker is told: else it would fuse their own frames as one."""
    bag = fake_bag(monkeypatch, tmp_path / 'recorded')
    (bag / 'run.yaml').write_text(yaml.safe_dump({
        'scenario': 'paper_two_robots', 'robots': ['robot1', 'robot2'],
        'robot_parameters': {'robot1': {}, 'robot2': {'start_unknown': True}}}))
    for nodes in (planned('--replay', str(bag)),
                  launched_nodes(whole_run_actions(monkeypatch, replay=str(bag)))):
        broker, robot1, robot2, _ = nodes
        assert broker[3]['unknown_start_robots'] == ['robot2']
        assert 'start_unknown' not in robot1[3] and robot2[3]['start_unknown'] is True


def test_a_launched_replay_of_a_bag_without_run_yaml_says_what_it_assumed(monkeypatch, tmp_path):
    bag = fake_bag(monkeypatch, tmp_path / 'plain')
    actions = whole_run_actions(monkeypatch, replay=str(bag))
    notes = [action.kwargs['msg'] for action in actions if type(action).__name__ == 'LogInfo']
    assert any('has no run.yaml' in note for note in notes)
    assert any('assumed' in note and 'seed 0' in note for note in notes), notes
    assert feeder_exit(actions).kwargs['executable'] == 'bag_player'
