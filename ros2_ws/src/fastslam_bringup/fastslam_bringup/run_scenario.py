"""Run one multi-robot FastSLAM experiment end to end, recorded to MCAP, and evaluate it.

    run_scenario --scenario paper_two_robots --seed 7 --particles 100 \\
                 --fusion covariance_intersection --out bags/demo
    run_scenario --scenario four_robots --steps 50 --out bags/four_short
    run_scenario --replay bags/demo --particles 1000 --out bags/demo_1000
    run_scenario --replay bags/mrclam7 --robots robot1,robot2 --start-s 120 --steps 300 \\
                 --out bags/mrclam_minute
    run_scenario --netns robot1=host1 --netns robot2=host2 --netns '*=world' --out bags/netns
    run_scenario --external robot1 --external robot2 --startup-timeout-s 300 --out bags/fleet

Starts the recorder, the landmark broker (unless --fusion none), one FastSLAM node per
robot and the world simulator (or, with --replay, the bag player) as separate processes
on the current ROS_DOMAIN_ID, waits for the run to end, stops everything cleanly and
writes into the output folder:

  metadata.yaml, <name>_0.mcap   the rosbag2 bag of every topic of the run
  run.yaml                       what was run: options, every node's parameters, statuses
                                 the feeder rejected, each process's peak memory (MiB),
                                 status (complete or interrupted) and the last step
  scenario.yaml                  copy of the scenario file (simulated runs)
  logs/<node>.log                each process's output
  summary.json, figures/*.png    the evaluation (see evaluate_run)

It says what it is doing at least every few seconds: the nodes started and awaited, the
step reached with steps per second and the time left, the shutdown, the evaluation.
SIGINT (Ctrl-C), SIGTERM or SIGHUP stops the run and keeps it: the nodes are stopped, the
bag closed, run.yaml marked interrupted with the last step, the steps that ran evaluated,
and the last line says where (exit status 128 + the signal; a second signal stops at
once). --timeout-s does the same (exit status 124). Every node is started so that it
exits when the runner dies, even by SIGKILL (fastslam_bringup.launcher).

--steps N runs the first N steps; a replay can start later (--start-step, --start-s),
each robot from its true pose there. A replayed bag without the run.yaml of a recorded
run (a plain rosbag2 bag of the input topics) is replayed with the defaults, which the
runner names.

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
import signal
import sys
import tempfile
import threading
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
                        help='feed a recorded run\'s inputs instead of simulating (any rosbag2 '
                             'MCAP bag of the input topics)')
    parser.add_argument('--steps', type=_integer_at_least(1), default=None, metavar='N',
                        help='run the first N steps only (of the scenario, or of the replay '
                             'from its start) and evaluate them')
    parser.add_argument('--start-step', type=_integer_at_least(0), default=None, metavar='K',
                        help='replay from the bag\'s step K (each robot starts at its true '
                             'pose there)')
    parser.add_argument('--start-s', type=float, default=None, metavar='T',
                        help='replay from T seconds into the bag (the first step ending at '
                             'least T s after its first step ends)')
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
        self.notes = []  # lines the runner says before it starts
        self.assumed = {}  # parameters neither given nor known from the replayed run
        self.start_step = None
        self.start_poses = {}
        previous = {}
        if not options.replay and (options.start_step is not None or options.start_s is not None):
            raise RunError('--start-step and --start-s need --replay')
        if options.start_s is not None and options.start_s < 0:
            raise RunError(f'--start-s must be >= 0, got {options.start_s:g}')
        if options.replay:
            bag = Path(options.replay)
            try:
                topics = topic_counts(bag)  # opens the bag: a damaged one fails before any node
            except BagError as error:
                raise RunError(str(error)) from error
            run_file = bag / 'run.yaml'
            previous = yaml.safe_load(run_file.read_text()) if run_file.is_file() else {}
            if not isinstance(previous, dict):
                raise RunError(f'{run_file}: expected a mapping')
            observed = sorted(topic.split('/')[1] for topic in topics
                              if topic.count('/') == 2
                              and topic.endswith('/landmark_observations'))
            if not observed:
                raise RunError(f'{bag}: no /<robot>/landmark_observations topic: not a bag of '
                               'the system\'s inputs (topics: '
                               f'{", ".join(sorted(topics)) or "none"})')
            self.input_robots = previous.get('robots') or observed
            self.scenario_name = previous.get('scenario', bag.name)
            self.seed = self._known('seed', options.seed, previous, 0)
            self.steps = previous.get('steps')
            self.scenario = None
            if not run_file.is_file():
                self.notes.append(f'{bag} has no run.yaml (not recorded by run_scenario): its '
                                  'robots are those with landmark_observations topics, each '
                                  'with the FastSLAM node\'s default parameters')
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
        replay = bool(options.replay)
        self.particles = self._known('particles', options.particles, previous, 100, replay)
        self.fusion = self._known('fusion', options.fusion, previous,
                                  'covariance_intersection', replay)
        self.fusion_mode = self._known('fusion_mode', options.fusion_mode, previous,
                                       'joint_correction', replay)
        self.previous_robot_parameters = previous.get('robot_parameters', {})
        self.node_prefixes = self.parse_node_prefixes(options.node_prefix, options.netns)
        self.external = self.parse_external(options.external)
        if self.assumed:
            self.notes.append(
                f'assumed (not in {Path(options.replay) / "run.yaml"}, nor given): '
                + ', '.join(f'{key} {value}' for key, value in self.assumed.items())
                + ' (give --seed, --particles, --fusion, --fusion-mode to choose)')
        if replay and (options.start_step or options.start_s):
            self.find_start(Path(options.replay))

    def _known(self, key, given, previous, default, replay=True):
        """An option's value: given, else the replayed run's, else ``default`` (noted in
        :attr:`assumed` for a replay)."""
        if given is not None:
            return given
        if key in previous:
            return previous[key]
        if replay:
            self.assumed[key] = default
        return default

    def find_start(self, bag):
        """Where a replay from --start-step or --start-s starts, and each robot's true pose
        there (its start pose)."""
        from fastslam_bag.replay import LoadProgress, ReplaySteps
        say(f'finding the start in {bag}')
        try:
            replay = ReplaySteps(bag, self.robots, start_step=self.options.start_step,
                                 start_time_s=self.options.start_s,
                                 progress=LoadProgress(lambda text: say(f'indexing: {text}')))
        except BagError as error:
            raise RunError(str(error)) from error
        self.start_step = int(replay.step_ids[0])
        self.start_poses = replay.start_poses()
        missing = sorted(set(self.robots) - set(self.start_poses))
        if missing:
            raise RunError(f'{bag}: no odometry and ground truth of {", ".join(missing)} before '
                           f'step {self.start_step}: cannot start there')
        self.notes.append(
            f'replay from step {self.start_step} '
            f'({replay.start_offset_s:.1f} s into the bag), '
            f'{min(len(replay), self.options.steps or len(replay))} step(s); start poses from '
            'the ground truth: ' + ', '.join(
                f'{robot} ({x:.2f}, {y:.2f}, {yaw:.2f})'
                for robot, (x, y, yaw) in self.start_poses.items()))

    def describe(self):
        """One line saying what runs."""
        source = (f'replay of {self.options.replay}' if self.options.replay
                  else f'scenario {self.scenario_name} (seed {self.seed})')
        steps = f'the first {self.options.steps} steps' if self.options.steps else 'every step'
        if self.start_step:
            steps += f' from step {self.start_step}'
        return (f'{source}: {", ".join(self.robots)}, {self.particles} particles, fusion '
                f'{self.fusion}, {self.options.mode}, {steps}')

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
        if robot in self.start_poses:  # a replay from a later step
            parameters.update(initial_pose_from_odometry=False,
                              initial_pose=list(self.start_poses[robot]))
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


def say(text):
    """One line of the runner's progress."""
    print(f'run_scenario: {text}', flush=True)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
HEARTBEAT_S = 4.0  # the runner prints a line at least this often [s]


class StopRequest:
    """SIGINT, SIGTERM and SIGHUP while a run is in progress: the first asks the run to stop
    and keep what it has (the nodes are stopped, the bag closed, the steps so far evaluated);
    a second stops at once (KeyboardInterrupt). Only the main thread can take signals;
    elsewhere this is inert."""

    def __init__(self):
        self.signal_name = None
        self.count = 0
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            for signum in STOP_SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)

    def _handle(self, signum, frame):
        self.count += 1
        if self.count == 1:
            self.signal_name = signal.Signals(signum).name
            return
        raise KeyboardInterrupt

    @property
    def requested(self):
        return self.count > 0

    @property
    def exit_status(self):
        return 128 + getattr(signal, self.signal_name or 'SIGINT')

    def restore(self):
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}


class RunInterrupted(RunError):
    """A run stopped before its last step (a signal, or --timeout-s) whose folder holds the
    steps that ran: bag, run.yaml marked interrupted and, if any step ran, the evaluation."""

    def __init__(self, message, out, summary, exit_status):
        super().__init__(message)
        self.out, self.summary, self.exit_status = out, summary, exit_status


def execute(plan, out, stop):
    """Start every process, follow the run, stop everything; returns run info.

    A stop request or the run's timeout stops the feeder early: the rest is stopped as
    after the last step, and the info says ``interrupted``. The working folder (parameter
    files, logs before the bag folder exists) is in the system's temporary folder and is
    removed whatever happens; the logs end up in ``out/logs``.
    """
    options = plan.options
    work = Path(tempfile.mkdtemp(prefix='fastslam_run_'))
    launcher = Launcher(work / 'logs', prefixes=plan.node_prefixes)
    topics = run_topics(plan.robots, plan.fusion)
    recorder_parameters = {
        'use_sim_time': True, 'output': str(out.resolve()),
        'topics': [f'{name}={kind}' for name, kind, _ in topics],
        'latched_topics': [name for name, _, latched in topics if latched]}
    started = time.monotonic()
    feeder = ('fastslam_sim', 'world_simulator') if plan.scenario is not None \
        else ('fastslam_bag', 'bag_player')
    feeder_code = recorder_code = None
    interrupted = None
    logs = work / 'logs'

    def start_node(name, argv, parameters, file_name):
        if name in plan.external:
            say(f'start {name} on its machine (same ROS_DOMAIN_ID), within '
                f'{options.startup_timeout_s:g} s:\n  '
                f'{shlex.join([*argv, *parameter_arguments(parameters)])}')
        else:
            launcher.start(name, [*argv, '--params-file',
                                  write_parameters(work / file_name, parameters)])

    try:
        started_nodes = [name for name in plan.node_names() if name not in plan.external]
        say(f'starting {", ".join(started_nodes[:-1])} and the {feeder[1]}'
            + (f'; {", ".join(plan.external)} elsewhere' if plan.external else ''))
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
            'max_steps': options.steps or 0,
            'timing_file': str(work / 'timing.json')}
        if plan.scenario is not None:
            feeder_parameters.update(scenario=str(plan.scenario_path), seed=plan.seed)
        else:
            feeder_parameters.update(bag=str(Path(options.replay).resolve()),
                                     robots=list(plan.robots),
                                     start_step=options.start_step or 0,
                                     start_time_s=float(options.start_s or 0.0))
        launcher.start('feeder', [executable(*feeder), '--ros-args', '--params-file',
                                  write_parameters(work / 'feeder.yaml', feeder_parameters)])
        interrupted = follow_run(launcher, feeder[1], options.timeout_s, started, stop, out)
        if interrupted:
            say(f'{interrupted}: stopping the {feeder[1]}, keeping the steps so far')
            launcher.stop('feeder', timeout_s=15.0)
        feeder_code = launcher.wait('feeder')
        others = [name for name in launcher.processes if name not in ('feeder', 'recorder')]
        if others:
            say(f'stopping {", ".join(others)}')
            launcher.stop_many(others)
        say('stopping the recorder (it closes the bag)')
        recorder_code = launcher.stop('recorder', timeout_s=60.0)
        if plan.external:
            say(f'the run is over: stop {", ".join(plan.external)} on '
                f'{"its machine" if len(plan.external) == 1 else "their machines"}')
        timing_path = work / 'timing.json'
        timing = json.loads(timing_path.read_text()) if timing_path.is_file() else None
    finally:
        launcher.stop_all()
        if launcher.processes:  # keep the logs, even of a run that failed before its bag
            out.mkdir(parents=True, exist_ok=True)
            logs = Path(shutil.move(str(work / 'logs'), out / 'logs'))
        shutil.rmtree(work, ignore_errors=True)
    if not interrupted and feeder_code != 0:
        raise RunError(f'the {feeder[1]} failed (exit {feeder_code}): '
                       f'{telling_line(logs / "feeder.log")} (see {logs}/feeder.log)')
    if recorder_code != 0:
        raise RunError(f'the recorder failed (exit {recorder_code}): see {logs}/recorder.log')
    if timing is None and not interrupted:
        raise RunError(f'the {feeder[1]} wrote no timing (exit {feeder_code}): see '
                       f'{logs}/feeder.log')
    if timing is None:  # stopped before it could take the signal (still starting)
        timing = {'steps': recorded_steps(out, plan.robots), 'last_step': None,
                  'startup_s': time.monotonic() - started, 'stepping_s': 0.0,
                  'rejected_statuses': {}}
    window = timing.pop('stepping_window_monotonic_s', None)
    stepping_cpu = {name: launcher.cpu_seconds_between(name, *window) for name in
                    launcher.processes} if window else {}
    return {'wall_s': time.monotonic() - started, 'robot_parameters': robot_parameters,
            'peak_memory_mb': {name: round(kb / 1024, 1)
                               for name, kb in launcher.peak_memory_kb.items()},
            'stepping_cpu_s': {name: round(cpu_s, 3) for name, cpu_s in stepping_cpu.items()
                               if cpu_s is not None},
            'broker_parameters': plan.broker_parameters() if plan.fusion != 'none' else None,
            'feeder_parameters': feeder_parameters, **timing, 'interrupted': interrupted}


def _feeder_line(line):
    """The text of a feeder log line worth showing, or None."""
    _, separator, text = line.partition(']: ')  # after '[LEVEL] [time] [node]: '
    text = text.strip() if separator else line.strip()
    if text.startswith('progress: '):
        return text[len('progress: '):]
    if (text.startswith(('done:', 'replaying', 'scenario ')) or 'going on without' in text
            or line.startswith(('[ERROR]', '[WARN]'))):
        return text
    return None


def follow_run(launcher, feeder_name, timeout_s, started, stop, out):
    """Echo the feeder's progress until it exits; a line at least every HEARTBEAT_S.

    Returns None once the feeder exited by itself, else why the run is to stop early: the
    signal received, or the timeout. A node that dies during the run fails it (RunError).
    """
    shown = 0
    last_said = time.monotonic()
    last_text = None
    while launcher.wait('feeder', 0.2) is None:
        now = time.monotonic()
        if stop.requested:
            return f'{stop.signal_name} received'
        if now - started > timeout_s:
            return f'the run took longer than --timeout-s {timeout_s:g} s'
        dead = [name for name in launcher.processes
                if name != 'feeder' and launcher.poll(name) is not None]
        if dead:
            name = dead[0]
            raise RunError(f'{name} exited during the run (exit {launcher.poll(name)}): '
                           f'{telling_line(launcher.log_path(name))} '
                           f'(see {out / "logs" / (name + ".log")})')
        lines = launcher.output('feeder').splitlines()
        for line in lines[shown:]:
            text = _feeder_line(line)
            if text is not None:
                say(f'{feeder_name}: {text}')
                last_said, last_text = now, text
        shown = len(lines)
        if now - last_said >= HEARTBEAT_S:
            if last_text is None:
                state = (f'waiting for the nodes to start ({", ".join(launcher.running())} '
                         'running)')
            elif last_text.startswith('done:'):
                state = (f'the {feeder_name} is finishing (its subscribers acknowledge the '
                         'last messages)')
            else:
                state = f'waiting for the {feeder_name} (last: {last_text})'
            say(f'{now - started:.0f} s: {state}')
            last_said = now
    return None


def run(argv=None):
    """Run and evaluate; returns the summary (or None with --no-evaluate).

    Raises
    ------
    RunError
        The run could not be started or failed.
    RunInterrupted
        A signal or the timeout stopped it early: its folder holds what ran.
    """
    options = parse_args(argv)
    plan = RunPlan(options)
    for line in plan.notes:
        say(line)
    out = prepare_output(options.out, options.overwrite)
    say(f'{plan.describe()} into {out}')
    stop = StopRequest()
    try:
        return _run_and_evaluate(plan, out, stop)
    finally:
        stop.restore()


def _run_and_evaluate(plan, out, stop):
    options = plan.options
    info = execute(plan, out, stop)
    interrupted = info['interrupted']
    record = {
        'scenario': plan.scenario_name, 'seed': plan.seed, 'particles': plan.particles,
        'fusion': plan.fusion, 'fusion_mode': plan.fusion_mode, 'mode': options.mode,
        'robots': plan.robots, 'steps': info['steps'],
        'status': 'interrupted' if interrupted else 'complete',
        'interrupted_by': interrupted, 'last_step': info.get('last_step'),
        'max_steps': options.steps, 'start_step': plan.start_step,
        'wall_s': round(info['wall_s'], 3),
        'startup_s': round(info['startup_s'], 3), 'stepping_s': round(info['stepping_s'], 3),
        'rejected_statuses': info['rejected_statuses'], 'peak_memory_mb': info['peak_memory_mb'],
        'stepping_cpu_s': info['stepping_cpu_s'],
        'replay_of': str(Path(options.replay).resolve()) if options.replay else None,
        'assumed': plan.assumed or None,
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
    say(f'bag closed: {bag_size_text(out)}; run.yaml written')
    summary = None
    if not options.no_evaluate and info['steps'] > 0:
        from .evaluate_run import evaluate
        noted = []

        def progress(text):
            if stop.requested and not interrupted and not noted:
                noted.append(say(f'{stop.signal_name} received after the last step: finishing '
                                 'the evaluation (again to stop at once)'))
            say(f'evaluation: {text}')
        try:
            summary = evaluate(out, progress=progress)
        except EvaluationError as error:
            raise RunError(f'evaluation of {out} failed: {error}') from error
    if interrupted:
        last = info.get('last_step')
        kept = ('bag and run.yaml' if summary is None
                else 'bag, run.yaml, summary.json and figures/')
        where = (f'{interrupted} before the first step: ' if info['steps'] == 0 else
                 f'{interrupted} after {info["steps"]} step(s) (last step {last}): ')
        raise RunInterrupted(f'{where}{kept} of the steps run in {out}', out, summary,
                             stop.exit_status if stop.requested else 124)
    return summary


def telling_line(log_path):
    """The line of a node's log that says why it failed: its last error, else its last line."""
    try:
        lines = log_path.read_text(errors='replace').strip().splitlines()
    except OSError:
        return '(no log)'
    errors = [line for line in lines if line.startswith('[ERROR]')]
    return (errors or lines or [''])[-1]


def recorded_steps(out, robots):
    """Steps whose observations the bag in ``out`` holds (the most of any robot)."""
    try:
        counts = topic_counts(out)
    except BagError:
        return 0
    return max((counts.get(f'/{robot}/landmark_observations', 0) for robot in robots), default=0)


def bag_size_text(out):
    """``N messages, X MB`` of the bag in ``out``, as its metadata says."""
    try:
        information = yaml.safe_load((out / 'metadata.yaml').read_text())
        count = information['rosbag2_bagfile_information']['message_count']
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return 'no metadata.yaml'
    size_mb = sum(path.stat().st_size for path in out.glob('*.mcap')) / 1e6
    return f'{count} messages, {size_mb:.1f} MB'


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
    except RunInterrupted as stopped:
        if stopped.summary is not None:
            print('\n'.join(summary_lines(stopped.summary)))
        print(f'run_scenario: interrupted: {stopped}', file=sys.stderr)
        return stopped.exit_status
    except (RunError, FileNotFoundError) as error:
        print(f'run_scenario: error: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('run_scenario: stopped at once (second signal): the nodes were stopped; the '
              'output folder may lack the evaluation', file=sys.stderr)
        return 130
    if summary is not None:
        print('\n'.join(summary_lines(summary)))
        print(f'run_scenario: bag, summary.json and figures/ in {summary["bag"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
