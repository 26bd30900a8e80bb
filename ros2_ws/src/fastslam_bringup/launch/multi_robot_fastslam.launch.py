"""A whole run: world simulator (or bag player), one FastSLAM node per robot, the broker.

    ros2 launch fastslam_bringup multi_robot_fastslam.launch.py scenario:=paper_two_robots \
        strategy:=covariance_intersection num_particles:=100 mode:=synchronous seed:=7
    ros2 launch fastslam_bringup multi_robot_fastslam.launch.py record:=true bag:=bags/launched
    ros2 launch fastslam_bringup multi_robot_fastslam.launch.py replay:=bags/demo record:=true

The nodes and their parameters come from the run plan that run_scenario uses
(fastslam_bringup.run_plan): the same arguments give the same nodes the same parameters,
and a replay takes the seed, particles, fusion and each robot's parameters from the
replayed run's run.yaml as run_scenario does (tests/test_launch_files.py checks both). An
empty argument is the plan's default (the scenario's seed, the nodes' own defaults).

`record:=true` records the run with the project's recorder (the topics run_scenario records)
into `bag` (a folder that must not exist; empty: bags/<scenario>_<date>_<time>), and the
nodes wait for it as in run_scenario, so the bag holds every step. The whole launch shuts
down when the simulator (or the player) has sent its last step and exits; a recorded run's
run.yaml (what ran, every node's parameters, `status`) is then written into the bag folder
and the recorder closes the bag (on the SIGINT of the shutdown). `evaluate_run BAG`
evaluates it; `run_scenario --replay BAG` replays it with its parameters.

The broker and the robots are managed nodes (docs/nodes.md "Lifecycle"), started as
LifecycleNode actions with `autostart: false`, and the launch drives them as run_scenario
does (and as nav2's and slam_toolbox's bring-ups do, with launch_ros lifecycle events): it
asks each to configure once it is up, to activate once it is configured, and starts the
simulator (or the player) once every one is active. A node that fails to configure (or to
activate), or is not active within `startup_timeout_s`, ends the launch: its own error line
says why, the launch's names it, and a recorded run's run.yaml says `status: failed`.

The nodes load fastslam_util's Fast DDS profile (docs/nodes.md "QoS"), as run_scenario's do,
unless FASTRTPS_DEFAULT_PROFILES_FILE names another.
"""
import time
from pathlib import Path

from fastslam_bringup.run_graph import NODE_NAMES
from fastslam_bringup.run_plan import DEFAULTS, RunOptions, RunPlan
from fastslam_bringup.run_record import plan_record, write_record
from fastslam_util.dds import profile_setting
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction,
                            RegisterEventHandler, SetEnvironmentVariable, TimerAction)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown, matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

# Launch argument -> (RunOptions field, type); an empty argument leaves the plan's default.
ARGUMENTS = {'scenario': ('scenario', str), 'replay': ('replay', str),
             'strategy': ('fusion', str), 'fusion_mode': ('fusion_mode', str),
             'num_particles': ('particles', int), 'seed': ('seed', int), 'mode': ('mode', str),
             'rate_hz': ('rate_hz', float), 'steps': ('steps', int),
             'unknown_starts': ('unknown_starts', str),
             'sync_timeout_s': ('sync_timeout_s', float),
             'startup_timeout_s': ('startup_timeout_s', float)}


def argument(context, name):
    return LaunchConfiguration(name).perform(context)


def run_options(context):
    """The :class:`RunOptions` the launch arguments ask for."""
    given = {}
    for name, (option, kind) in ARGUMENTS.items():
        text = argument(context, name).strip()
        if text:
            given[option] = kind(text)
    return RunOptions(**given)


# A managed node's transition the launch asks for -> the transition state it passes through,
# the state it ends in when it succeeds, and what the launch asks next.
LIFECYCLE = {'configure': ('configuring', 'inactive', 'activate'),
             'activate': ('activating', 'active', None)}
TRANSITION_IDS = {'configure': Transition.TRANSITION_CONFIGURE,
                  'activate': Transition.TRANSITION_ACTIVATE}


def node_action(node):
    """The launch action of a planned node: a LifecycleNode for a managed one."""
    if node.managed:
        return LifecycleNode(package=node.package, executable=node.executable,
                             name=NODE_NAMES[node.executable], namespace=node.namespace or '',
                             output='screen', parameters=[node.parameters])
    return Node(package=node.package, executable=node.executable, namespace=node.namespace,
                output='screen', parameters=[node.parameters])


def change_state(action, transition):
    """The event asking a LifecycleNode action's node for ``transition``."""
    return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(action),
                                       transition_id=TRANSITION_IDS[transition]))


def nodes_for(context):
    """The run's nodes, the lifecycle events that bring the managed ones up and then start
    the feeder, and the handler that ends the launch when the feeder exits."""
    plan = RunPlan(run_options(context))
    record = argument(context, 'record').lower() in ('true', '1', 'yes')
    bag = None
    if record:
        bag = argument(context, 'bag') or \
            f'bags/{plan.scenario_name}_{time.strftime("%Y%m%d_%H%M%S")}'
    planned = plan.nodes(bag=bag)
    # The nodes' Fast DDS profile (fastslam_util.dds), unless the environment names its own.
    actions = [SetEnvironmentVariable(name, value) for name, value in profile_setting().items()]
    actions += [LogInfo(msg=note) for note in plan.notes]
    nodes = {node.name: node_action(node) for node in planned}
    feeder = nodes['feeder']
    managed = [node.name for node in planned if node.managed]
    # The feeder starts once every managed node is active (as run_scenario's does).
    actions += [action for name, action in nodes.items() if name != 'feeder']
    active = set()

    def write_status(status):
        if bag is not None and Path(bag).is_dir():  # (a recorder that failed made none)
            record = plan_record(plan, {node.name: node.parameters for node in planned})
            record['status'] = status
            write_record(plan, record, Path(bag))

    def outcome(name, transition):
        """What follows a managed node's ``transition``: the next one, the feeder once
        every node is active, or the end of a launch whose node failed it."""
        _, succeeded, following = LIFECYCLE[transition]

        def then(context):
            reached = context.locals.event.goal_state
            if reached != succeeded:
                write_status('failed')
                reason = f'{name} failed to {transition} (now {reached}; its error says why)'
                return [LogInfo(msg=f'{reason}: the run stops'),
                        EmitEvent(event=Shutdown(reason=reason))]
            if following:
                return [change_state(nodes[name], following)]
            active.add(name)
            if active == set(managed):
                return [LogInfo(msg=f'{", ".join(managed)} active: starting the '
                                    f'{planned[-1].executable}'), feeder]
            return []
        return then

    for name in managed:
        for transition, (passing, _, _) in LIFECYCLE.items():
            actions.append(RegisterEventHandler(OnStateTransition(
                target_lifecycle_node=nodes[name], start_state=passing,
                entities=[OpaqueFunction(function=outcome(name, transition))])))
    actions += [change_state(nodes[name], 'configure') for name in managed]
    if not managed:
        actions.append(feeder)

    def check_up(_context):
        """startup_timeout_s after the start: a managed node not yet active ends the launch
        (launch_ros waits for a lifecycle service as long as the launch runs)."""
        missing = [name for name in managed if name not in active]
        if not missing:
            return []
        write_status('failed')
        reason = (f'{", ".join(missing)} not active within startup_timeout_s '
                  f'{plan.options.startup_timeout_s:g} s')
        return [LogInfo(msg=f'{reason}: the run stops'), EmitEvent(event=Shutdown(reason=reason))]

    if managed:
        actions.append(TimerAction(period=plan.options.startup_timeout_s,
                                   actions=[OpaqueFunction(function=check_up)]))

    def finish(event, _context):
        """The feeder exited: the run is over (the recorder closes the bag on the shutdown's
        SIGINT, after a recorded run's run.yaml is written beside it)."""
        write_status('complete' if event.returncode == 0 else 'failed')
        return [EmitEvent(event=Shutdown(reason=f'{planned[-1].executable} finished'))]

    actions.append(RegisterEventHandler(OnProcessExit(target_action=feeder, on_exit=finish)))
    return actions


def generate_launch_description():
    defaults = RunOptions()
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value=defaults.scenario,
                              description='Shipped scenario name or YAML path'),
        DeclareLaunchArgument('replay', default_value='',
                              description='Recorded run (bag folder) to replay instead of '
                                          'simulating: its inputs go to fresh robots'),
        DeclareLaunchArgument('strategy', default_value='',
                              description='Fusion strategy of the broker: none (no broker) | '
                                          'mean | inverse_covariance | covariance_intersection; '
                                          f'empty: the replayed run\'s, else {DEFAULTS["fusion"]}'),
        DeclareLaunchArgument('fusion_mode', default_value='',
                              description='How robots apply fused estimates: joint_correction | '
                                          'information_update | replace; empty: the replayed '
                                          f'run\'s, else {DEFAULTS["fusion_mode"]}'),
        DeclareLaunchArgument('num_particles', default_value='',
                              description='Particles per robot; empty: the replayed run\'s, '
                                          f'else {DEFAULTS["particles"]}'),
        DeclareLaunchArgument('seed', default_value='',
                              description='Run seed, as run_scenario --seed; empty: the '
                                          'scenario\'s (the replayed run\'s)'),
        DeclareLaunchArgument('mode', default_value=defaults.mode,
                              description='synchronous (lockstep with the robots) | '
                                          'free_running (fixed rate)'),
        DeclareLaunchArgument('rate_hz', default_value='',
                              description='Free-running: steps per second (empty: the data\'s '
                                          'own); synchronous: at most this many (empty: no cap)'),
        DeclareLaunchArgument('steps', default_value='',
                              description='Run the first N steps only; empty: every step'),
        DeclareLaunchArgument('unknown_starts', default_value='',
                              description='Robots whose start is unknown, as run_scenario '
                                          '--unknown-starts: comma-separated, or all; empty: '
                                          'those the scenario (the replayed run) marks'),
        DeclareLaunchArgument('sync_timeout_s', default_value='',
                              description='Synchronous: wall time before giving up on a silent '
                                          f'node, as run_scenario\'s; empty: '
                                          f'{defaults.sync_timeout_s:g}'),
        DeclareLaunchArgument('startup_timeout_s', default_value='',
                              description='Wall time the feeder waits for every node; empty: '
                                          f'{defaults.startup_timeout_s:g}'),
        DeclareLaunchArgument('record', default_value='false',
                              description='true: record the run with the project\'s recorder '
                                          'into `bag`, the nodes waiting for it'),
        DeclareLaunchArgument('bag', default_value='',
                              description='Bag folder the recorder creates (must not exist); '
                                          'empty: bags/<scenario>_<date>_<time>'),
        OpaqueFunction(function=nodes_for),
    ])
