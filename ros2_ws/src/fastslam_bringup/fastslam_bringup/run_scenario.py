"""Run one multi-robot FastSLAM experiment end to end, recorded to MCAP, and evaluate it.

    run_scenario --scenario paper_two_robots --seed 7 --particles 100 \\
                 --fusion covariance_intersection --out bags/demo
    run_scenario --replay bags/demo --particles 1000 --out bags/demo_1000
    run_scenario --netns robot1=host1 --netns robot2=host2 --netns '*=world' --out bags/netns
    run_scenario --external robot1 --external robot2 --startup-timeout-s 300 --out bags/fleet

Starts the recorder, the landmark broker (unless --fusion none), one FastSLAM node per
robot and the world simulator (or, with --replay, the bag player) as separate processes
on the current ROS_DOMAIN_ID, waits for the run to end, stops everything cleanly and
writes into the output folder:

  metadata.yaml, <name>_0.mcap   the rosbag2 bag of every topic of the run
  run.yaml                       what was run: options, every node's parameters, statuses
                                 the feeder rejected, each process's peak memory (MiB)
  scenario.yaml                  copy of the scenario file (simulated runs)
  logs/<node>.log                each process's output
  summary.json, figures/*.png    the evaluation (see evaluate_run)

--node-prefix (or its short form --netns) runs chosen nodes under a command prefix: in
another network namespace, as on several hosts (docs/multi_host.md), or pinned to a core.
The nodes are named recorder, landmark_broker, feeder (the simulator or bag player) and
each robot's name; '*' stands for every node without a prefix of its own. --external
leaves a robot (or the broker) to be started on another machine: the runner prints the
command line that starts it with its parameters, and the run waits for it.
"""
import argparse
import json
import shlex
import shutil
import sys
import tempfile
import time
from pathlib import Path

import yaml

from fastslam_bag.bag_io import BagError, topic_counts
from fastslam_sim.core.scenario import (ScenarioError, load_scenario, robot_filter_seed,
                                        shipped_scenario_path)

from .evaluation import EvaluationError
from .launcher import Launcher, executable
from .stepping import robot_stepping_parameters

FUSION_CHOICES = ('none', 'mean', 'inverse_covariance', 'covariance_intersection')
FUSION_MODES = ('joint_correction', 'information_update', 'replace')
ESTIMATES_TOPIC = '/fleet/landmark_estimates'
FUSED_TOPIC = '/fleet/fused_landmarks'
NETNS_DIR = Path('/run/netns')  # where `ip netns add NAME` puts a named network namespace

# Topics of a run: (name, type, latched). '{r}' is each robot's name.
ROBOT_TOPICS = [
    ('/{r}/odom', 'nav_msgs/msg/Odometry', False),
    ('/{r}/landmark_observations', 'fastslam_msgs/msg/LandmarkObservationArray', False),
    ('/{r}/ground_truth', 'geometry_msgs/msg/PoseStamped', False),
    ('/{r}/pose', 'geometry_msgs/msg/PoseWithCovarianceStamped', False),
    ('/{r}/path', 'nav_msgs/msg/Path', True),
    ('/{r}/particles', 'geometry_msgs/msg/PoseArray', False),
    ('/{r}/landmarks', 'fastslam_msgs/msg/LandmarkEstimateArray', True),
    ('/{r}/landmark_markers', 'visualization_msgs/msg/MarkerArray', True),
    ('/{r}/status', 'fastslam_msgs/msg/RobotStatus', False),
]
WORLD_TOPICS = [
    ('/clock', 'rosgraph_msgs/msg/Clock', False),
    ('/tf', 'tf2_msgs/msg/TFMessage', False),
    ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', False),
    ('/landmarks/ground_truth', 'fastslam_msgs/msg/LandmarkEstimateArray', True),
]
BROKER_TOPICS = [
    (ESTIMATES_TOPIC, 'fastslam_msgs/msg/LandmarkEstimateArray', False),
    (FUSED_TOPIC, 'fastslam_msgs/msg/LandmarkEstimateArray', True),
    ('/landmark_broker/status', 'fastslam_msgs/msg/BrokerStatus', False),
]


class RunError(Exception):
    """A run that could not be started or did not complete; the message says why."""


def run_topics(robots, fusion):
    topics = list(WORLD_TOPICS)
    for robot in robots:
        topics += [(name.format(r=robot), kind, latched) for name, kind, latched in ROBOT_TOPICS]
    if fusion != 'none':
        topics += BROKER_TOPICS
    return topics


def write_parameters(path, parameters):
    """A ROS parameters file applying ``parameters`` to whichever node loads it."""
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': parameters}}, sort_keys=False))
    return path


def _integer_at_least(minimum):
    def parse(text):
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f'must be >= {minimum}, got {value}')
        return value
    return parse


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='run_scenario', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenario', default='paper_two_robots',
                        help='shipped scenario name or YAML path (default %(default)s)')
    parser.add_argument('--seed', type=_integer_at_least(0), default=None,
                        help='run seed: the world\'s noise and each robot\'s filter '
                             '(default: the scenario\'s, or the replayed run\'s)')
    parser.add_argument('--particles', type=_integer_at_least(1), default=None,
                        help='particles per robot (default 100, or the replayed run\'s)')
    parser.add_argument('--fusion', choices=FUSION_CHOICES, default=None,
                        help='broker strategy, none: robots alone (default '
                             'covariance_intersection, or the replayed run\'s)')
    parser.add_argument('--fusion-mode', choices=FUSION_MODES, default=None,
                        help='how robots apply fused estimates (default joint_correction)')
    parser.add_argument('--mode', choices=('synchronous', 'free_running'),
                        default='synchronous', help='stepping (default %(default)s)')
    parser.add_argument('--rate-hz', type=float, default=0.0,
                        help='free-running: steps per second (default: the data\'s own); '
                             'synchronous: at most this many (default: no cap)')
    parser.add_argument('--replay', metavar='BAG',
                        help='feed a recorded run\'s inputs instead of simulating')
    parser.add_argument('--robots', help='comma-separated subset of the robots to run')
    parser.add_argument('--robot-params', metavar='YAML',
                        help='extra FastSLAM node parameters (a flat mapping) for every robot')
    parser.add_argument('--out', required=True, help='output folder (the bag folder)')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    parser.add_argument('--sync-timeout-s', type=float, default=30.0,
                        help='synchronous mode: wall time before giving up on a silent node: the '
                             'broker waits a third of it for robots, a robot two thirds for the '
                             'broker, the simulator all of it for a robot (default %(default)s)')
    parser.add_argument('--timeout-s', type=float, default=900.0,
                        help='give up when the run takes longer (default %(default)s)')
    parser.add_argument('--no-evaluate', action='store_true', help='skip the evaluation')
    parser.add_argument('--live', type=int, metavar='PORT', default=None,
                        help='serve the run live on a Foxglove WebSocket server at '
                             'ws://localhost:PORT (the foxglove_live node); with --rate-hz '
                             'to watch it at a human pace')
    parser.add_argument('--startup-timeout-s', type=float, default=60.0,
                        help='wall time the simulator (or player) waits for every node before '
                             'the first step (default %(default)s)')
    parser.add_argument('--external', action='append', default=[], metavar='NODE',
                        help='do not start NODE (a robot\'s name or landmark_broker): print the '
                             'command that starts it, to run on another machine on the same '
                             'ROS_DOMAIN_ID, and wait for it (repeatable)')
    parser.add_argument('--node-prefix', action='append', default=[], metavar='NODE=COMMAND',
                        help='run NODE as COMMAND followed by its usual command line, e.g. '
                             '"robot1=taskset -c 1"; NODE: recorder, landmark_broker, feeder, a '
                             'robot\'s name, or * for every node without a prefix of its own; '
                             'COMMAND must exec its arguments (repeatable)')
    parser.add_argument('--netns', action='append', default=[], metavar='NODE=NAMESPACE',
                        help='run NODE in the network namespace NAMESPACE (made with ip netns '
                             'add; needs root): short for --node-prefix '
                             '"NODE=ip netns exec NAMESPACE" (repeatable)')
    return parser.parse_args(argv)


class RunPlan:
    """Everything a run needs to know before it starts, from options and the input."""

    def __init__(self, options):
        self.options = options
        previous = {}
        if options.replay:
            bag = Path(options.replay)
            try:
                topics = topic_counts(bag)  # opens the bag: a damaged one fails before any node
            except BagError as error:
                raise RunError(str(error)) from error
            run_file = bag / 'run.yaml'
            previous = yaml.safe_load(run_file.read_text()) if run_file.is_file() else {}
            self.input_robots = previous.get('robots') or sorted(
                topic.split('/')[1] for topic in topics
                if topic.count('/') == 2 and topic.endswith('/landmark_observations'))
            self.scenario_name = previous.get('scenario', bag.name)
            self.seed = options.seed if options.seed is not None else previous.get('seed', 0)
            self.steps = previous.get('steps')
            self.scenario = None
        else:
            try:
                path = (Path(options.scenario) if options.scenario.endswith(('.yaml', '.yml'))
                        else shipped_scenario_path(options.scenario))
                self.scenario = load_scenario(path)
            except (ScenarioError, FileNotFoundError, ValueError) as error:
                raise RunError(str(error)) from error
            self.scenario_path = path
            self.scenario_name = self.scenario.name
            self.input_robots = [robot.name for robot in self.scenario.robots]
            self.seed = options.seed if options.seed is not None else self.scenario.seed
            self.steps = self.scenario.steps
        self.robots = self.select_robots(options.robots)
        self.particles = options.particles or previous.get('particles', 100)
        self.fusion = options.fusion or previous.get('fusion', 'covariance_intersection')
        self.fusion_mode = options.fusion_mode or previous.get('fusion_mode',
                                                               'joint_correction')
        self.previous_robot_parameters = previous.get('robot_parameters', {})
        self.node_prefixes = self.parse_node_prefixes(options.node_prefix, options.netns)
        self.external = self.parse_external(options.external)

    def node_names(self):
        """The names of the run's processes, as --node-prefix and the logs call them."""
        return ['recorder', *(['landmark_broker'] if self.fusion != 'none' else []),
                *self.robots, 'feeder']

    def parse_node_prefixes(self, node_prefixes, netns):
        """{node: [command...]} from NODE=COMMAND and NODE=NAMESPACE options."""
        given = [(text, '--node-prefix', None) for text in node_prefixes]
        given += [(text, '--netns', 'ip netns exec') for text in netns]
        names = self.node_names()
        prefixes = {}
        for text, option, command in given:
            node, equals, value = text.partition('=')
            node, value = node.strip(), value.strip()
            if not equals or not node or not value:
                expected = 'NODE=NAMESPACE' if command else 'NODE=COMMAND'
                raise RunError(f'{option} {text!r}: expected {expected}')
            if node != '*' and node not in names:
                raise RunError(f'{option} {text!r}: no node {node!r} in this run '
                               f'(nodes: {", ".join(names)}, or *)')
            if node in prefixes:
                raise RunError(f'{option} {text!r}: {node} already has a prefix')
            if command:
                if not (NETNS_DIR / value).exists():
                    raise RunError(f'{option} {text!r}: no network namespace {value!r} '
                                   f'(ip netns add {value})')
                prefixes[node] = [*command.split(), value]
            else:
                try:
                    prefixes[node] = shlex.split(value)
                except ValueError as error:
                    raise RunError(f'{option} {text!r}: {error}') from error
        return prefixes

    def parse_external(self, nodes):
        """The nodes that --external leaves to another machine, validated."""
        startable = [*self.robots, *(['landmark_broker'] if self.fusion != 'none' else [])]
        external = []
        for node in nodes:
            if node not in startable:
                raise RunError(f'--external {node}: only a robot or the broker can run elsewhere '
                               f'(in this run: {", ".join(startable)})')
            if node in self.node_prefixes:
                raise RunError(f'--external {node}: it also has a --node-prefix or --netns')
            if node not in external:
                external.append(node)
        return external

    def select_robots(self, selection):
        if not selection:
            return list(self.input_robots)
        robots = [r.strip() for r in selection.split(',') if r.strip()]
        unknown = sorted(set(robots) - set(self.input_robots))
        if unknown:
            raise RunError(f'--robots: {", ".join(unknown)} not in the input '
                           f'(robots: {", ".join(self.input_robots)})')
        return robots

    def robot_parameters(self, index, robot):
        """The FastSLAM node parameters of one robot."""
        parameters = dict(self.previous_robot_parameters.get(robot, {}))
        if self.scenario is not None:
            parameters.update(self.scenario.filter_noise_parameters())
        if self.options.robot_params:
            parameters.update(yaml.safe_load(Path(self.options.robot_params).read_text()) or {})
        parameters.update({
            'use_sim_time': True,
            'num_particles': self.particles,
            'seed': robot_filter_seed(self.seed, index),
            'fusion_mode': self.fusion_mode,
            'fusion_wait_timeout_s': self.options.sync_timeout_s * 2 / 3,
            'required_output_subscribers': 1,  # the recorder sees every step
            **robot_stepping_parameters(self.options.mode == 'synchronous',
                                        self.fusion != 'none'),
        })
        return parameters

    def broker_parameters(self):
        return {'use_sim_time': True, 'strategy': self.fusion,
                'synchronous': self.options.mode == 'synchronous',
                'sync_wait_timeout_s': self.options.sync_timeout_s / 3,
                'allowed_robots': list(self.robots), 'required_output_subscribers': 1}


def parameter_arguments(parameters):
    """``-p name:=value`` arguments giving a node ``parameters`` on its command line."""
    arguments = []
    for name, value in parameters.items():
        text = yaml.safe_dump(value, default_flow_style=True, width=float('inf')).strip()
        if text.endswith('\n...'):  # a scalar's document end marker
            text = text[:-4].strip()
        arguments += ['-p', f'{name}:={text}']
    return arguments


def prepare_output(out, overwrite):
    out = Path(out)
    if out.exists():
        if not overwrite:
            raise RunError(f'{out} exists: choose another --out or pass --overwrite')
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return out


def execute(plan, out):
    """Start every process, wait for the feeder to finish, stop the rest; returns run info."""
    options = plan.options
    work = Path(tempfile.mkdtemp(prefix='run_', dir=out.parent))
    launcher = Launcher(work / 'logs', prefixes=plan.node_prefixes)
    topics = run_topics(plan.robots, plan.fusion)
    recorder_parameters = {
        'use_sim_time': True, 'output': str(out.resolve()),
        'topics': [f'{name}={kind}' for name, kind, _ in topics],
        'latched_topics': [name for name, _, latched in topics if latched]}
    started = time.monotonic()

    def start_node(name, argv, parameters, file_name):
        if name in plan.external:
            print(f'run_scenario: start {name} on its machine (same ROS_DOMAIN_ID), within '
                  f'{options.startup_timeout_s:g} s:\n  '
                  f'{shlex.join([*argv, *parameter_arguments(parameters)])}', flush=True)
        else:
            launcher.start(name, [*argv, '--params-file',
                                  write_parameters(work / file_name, parameters)])

    try:
        start_node('recorder', [executable('fastslam_bag', 'bag_recorder'), '--ros-args'],
                   recorder_parameters, 'recorder.yaml')
        if options.live is not None:  # before the nodes, so it serves them from the start
            start_node('foxglove_live', [executable('fastslam_bringup', 'foxglove_live'),
                                         '--ros-args'], {'port': options.live}, 'live.yaml')
        if plan.fusion != 'none':
            start_node('landmark_broker', [executable('landmark_broker', 'landmark_broker'),
                                           '--ros-args'], plan.broker_parameters(), 'broker.yaml')
        robot_parameters = {}
        for index, robot in enumerate(plan.robots):
            robot_parameters[robot] = plan.robot_parameters(index, robot)
            start_node(robot, [executable('fastslam_robot', 'fastslam_node'), '--ros-args',
                               '-r', f'__ns:=/{robot}'], robot_parameters[robot], f'{robot}.yaml')
        feeder_parameters = {
            'use_sim_time': False, 'mode': options.mode, 'rate_hz': options.rate_hz,
            'required_subscribers': 2, 'required_observers': 1, 'wait_for_recorder': True,
            'sync_timeout_s': options.sync_timeout_s,
            'startup_timeout_s': options.startup_timeout_s,
            'timing_file': str(work / 'timing.json')}
        if plan.scenario is not None:
            feeder_parameters.update(scenario=str(plan.scenario_path), seed=plan.seed)
            feeder = ('fastslam_sim', 'world_simulator')
        else:
            feeder_parameters.update(bag=str(Path(options.replay).resolve()),
                                     robots=list(plan.robots))
            feeder = ('fastslam_bag', 'bag_player')
        process = launcher.start('feeder', [executable(*feeder), '--ros-args', '--params-file',
                                            write_parameters(work / 'feeder.yaml',
                                                             feeder_parameters)])
        show_progress(launcher, options.timeout_s, started)
        feeder_code = process.returncode
        for name in list(launcher.processes):
            if name not in ('feeder', 'recorder'):
                launcher.stop(name)
        recorder_code = launcher.stop('recorder', timeout_s=60.0)
        if plan.external:
            print(f'run_scenario: the run is over: stop {", ".join(plan.external)} on '
                  f'{"its machine" if len(plan.external) == 1 else "their machines"}', flush=True)
    finally:
        launcher.stop_all()
        logs = work / 'logs'
        if out.exists():
            logs = Path(shutil.move(str(logs), out / 'logs'))
    if feeder_code != 0:
        last_line = (logs / 'feeder.log').read_text(errors='replace').strip().splitlines()[-1:]
        raise RunError(f'the {feeder[1]} failed (exit {feeder_code}): '
                       f'{"".join(last_line)} (see {logs}/feeder.log)')
    if recorder_code != 0:
        raise RunError(f'the recorder failed (exit {recorder_code}): see {logs}/recorder.log')
    timing = json.loads((work / 'timing.json').read_text())
    shutil.rmtree(work, ignore_errors=True)
    return {'wall_s': time.monotonic() - started, 'robot_parameters': robot_parameters,
            'peak_memory_mb': {name: round(kb / 1024, 1)
                               for name, kb in launcher.peak_memory_kb.items()},
            'broker_parameters': plan.broker_parameters() if plan.fusion != 'none' else None,
            'feeder_parameters': feeder_parameters, **timing}


def show_progress(launcher, timeout_s, started):
    """Echo the feeder's progress lines until it exits; stop it after ``timeout_s``."""
    shown = 0
    while launcher.wait('feeder', 0.2) is None:
        if time.monotonic() - started > timeout_s:
            launcher.stop('feeder')
            raise RunError(f'the run took longer than {timeout_s} s')
        lines = launcher.output('feeder').splitlines()
        for line in lines[shown:]:
            if 'progress:' in line or 'going on without' in line or 'ERROR' in line:
                print(line.split('] ', 2)[-1].strip(), flush=True)
        shown = len(lines)


def run(argv=None):
    """Run and evaluate; returns the summary (or None with --no-evaluate)."""
    options = parse_args(argv)
    plan = RunPlan(options)
    out = prepare_output(options.out, options.overwrite)
    info = execute(plan, out)
    record = {
        'scenario': plan.scenario_name, 'seed': plan.seed, 'particles': plan.particles,
        'fusion': plan.fusion, 'fusion_mode': plan.fusion_mode, 'mode': options.mode,
        'robots': plan.robots, 'steps': info['steps'], 'wall_s': round(info['wall_s'], 3),
        'startup_s': round(info['startup_s'], 3), 'stepping_s': round(info['stepping_s'], 3),
        'rejected_statuses': info['rejected_statuses'], 'peak_memory_mb': info['peak_memory_mb'],
        'replay_of': str(Path(options.replay).resolve()) if options.replay else None,
        'robot_parameters': info['robot_parameters'],
        'broker_parameters': info['broker_parameters'],
        'feeder_parameters': info['feeder_parameters'],
        'node_prefixes': {node: shlex.join(prefix) for node, prefix in plan.node_prefixes.items()},
        'external': plan.external}
    (out / 'run.yaml').write_text(yaml.safe_dump(record, sort_keys=False))
    if plan.scenario is not None:
        shutil.copyfile(plan.scenario_path, out / 'scenario.yaml')
    elif (Path(options.replay) / 'scenario.yaml').is_file():
        shutil.copyfile(Path(options.replay) / 'scenario.yaml', out / 'scenario.yaml')
    if options.no_evaluate:
        return None
    from .evaluate_run import evaluate
    try:
        return evaluate(out)
    except EvaluationError as error:
        raise RunError(f'evaluation of {out} failed: {error}') from error


def _metric(value, width, digits=3):
    return f'{"-" if value is None else format(value, f".{digits}f"):>{width}}'


def summary_lines(summary):
    """A few readable lines of a run's summary (summary.json has everything)."""
    lines = [f'{summary["scenario"]}: seed {summary["seed"]}, {summary["particles"]} particles, '
             f'fusion {summary["fusion"]}, {summary["steps"]} steps at '
             f'{_metric(summary["steps_per_stepping_s"], 0, 0)} steps/s, first common landmark '
             f'at step {summary["first_common_landmark_step"]}',
             f'{"robot":<10}{"pose RMSE [m]":>15}{"final [m]":>11}{"landmark RMSE [m]":>19}'
             f'{"shared [m]":>12}{"seen":>6}']
    for name, robot in summary['robots'].items():
        lines.append(f'{name:<10}{_metric(robot["pose_rmse_m"], 15)}'
                     f'{_metric(robot["final_pose_error_m"], 11)}'
                     f'{_metric(robot["landmark_rmse_m"], 19)}'
                     f'{_metric(robot["shared_landmark_rmse_m"], 12)}{robot["landmarks_seen"]:>6}')
    return lines


def main(argv=None):
    try:
        summary = run(sys.argv[1:] if argv is None else argv)
    except (RunError, FileNotFoundError) as error:
        print(f'run_scenario: error: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('run_scenario: interrupted', file=sys.stderr)
        return 130
    if summary is not None:
        print('\n'.join(summary_lines(summary)))
        print(f'run_scenario: bag, summary.json and figures/ in {summary["bag"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
