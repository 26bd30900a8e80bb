"""The plan of a run: what runs, with which parameters, before anything starts.

One plan serves both ways of starting a run, run_scenario and the whole-run launch file:
:class:`RunOptions` holds what a run is asked for, each field's default the run's default;
:class:`RunPlan` turns options and the input (a scenario, or a recorded run to replay) into
the robots, the seed, the filter and fusion settings and, in :meth:`RunPlan.nodes`, every
process with its executable and parameters; :func:`run_topics` lists the topics a run
records. A setting neither given nor known from a replayed run is the nodes' own default
(:data:`DEFAULTS`, read from the robot's and the broker's cores).
"""
import shlex
from dataclasses import dataclass, field, fields
from pathlib import Path

import yaml

from fastslam_bag.bag_io import BagError, topic_counts
from fastslam_robot.core.config import FastSlamConfig
from fastslam_sim.core.scenario import (ScenarioError, load_scenario, robot_filter_seed,
                                        shipped_scenario_path)
from landmark_broker.core.broker import BrokerConfig
from landmark_broker.core.validation import InvalidConfigError

from .run_console import say
from .run_graph import NODE_NAMES, full_name
from .stepping import robot_stepping_parameters

FUSION_CHOICES = ('none', 'mean', 'inverse_covariance', 'covariance_intersection')
FUSION_MODES = ('joint_correction', 'information_update', 'replace')
MODES = ('synchronous', 'free_running')
# What a run takes when neither the options nor a replayed run say: the nodes' own defaults,
# and seed 0 for a bag without the run.yaml of a recorded run.
DEFAULTS = {'seed': 0, 'particles': FastSlamConfig.num_particles,
            'fusion': BrokerConfig.strategy, 'fusion_mode': FastSlamConfig.external_estimate_mode}
ESTIMATES_TOPIC = '/fleet/landmark_estimates'
FUSED_TOPIC = '/fleet/fused_landmarks'
NETNS_DIR = Path('/run/netns')  # where `ip netns add NAME` puts a named network namespace
NETNS_PREFIX = ['ip', 'netns', 'exec']  # (--netns NODE=NAME: this, then NAME)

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
# With robots whose start is unknown: the broker's alignment, and each such robot's fused map.
ALIGNMENT_TOPICS = [('/landmark_broker/alignment', 'fastslam_msgs/msg/FrameAlignmentArray', True)]
UNKNOWN_START_TOPICS = [('/{r}/fused_landmarks', 'fastslam_msgs/msg/LandmarkEstimateArray', True)]
# --unknown-starts without names: every robot of the run.
EVERY_ROBOT = 'all'


# (package, executable) of each kind of node a run starts.
EXECUTABLES = {'recorder': ('fastslam_bag', 'bag_recorder'),
               'foxglove_live': ('fastslam_bringup', 'foxglove_live'),
               'landmark_broker': ('landmark_broker', 'landmark_broker'),
               'robot': ('fastslam_robot', 'fastslam_node'),
               'simulator': ('fastslam_sim', 'world_simulator'),
               'player': ('fastslam_bag', 'bag_player')}


class RunError(Exception):
    """A run that could not be started or did not complete; the message says why."""


# What a recorded run adds so that the recorder sees everything: the robots and the broker
# hold their first output until it listens, the feeder its first step until it is ready.
RECORDED_OUTPUTS = {True: {'required_output_subscribers': 1}, False: {}}
RECORDED_INPUTS = {True: {'required_subscribers': 2, 'required_observers': 1,
                          'wait_for_recorder': True}, False: {}}
# The managed nodes (fastslam_util.lifecycle) a run starts wait to be configured and
# activated by the run (run_scenario, the launch file) rather than autostart; a node left to
# another machine (--external) autostarts, started by hand.
MANAGED_KINDS = ('landmark_broker', 'robot')
MANAGED = {'autostart': False}
RUN_WIRING = {*RECORDED_OUTPUTS[True], *MANAGED}  # a replay does not inherit these


@dataclass(frozen=True)
class RunOptions:
    """What a run is asked for (run_scenario's options, the launch file's arguments).

    None: the scenario's (seed), the replayed run's, else :data:`DEFAULTS`. Times in
    seconds of wall time; ``robots`` a comma-separated subset; ``unknown_starts`` the
    robots whose start is unknown besides those the scenario (or the replayed run) says,
    comma-separated, or :data:`EVERY_ROBOT`; ``external``, ``node_prefix`` and ``netns`` as
    run_scenario's repeatable options.
    """

    scenario: str = 'paper_two_robots'
    replay: str = None
    seed: int = None
    particles: int = None
    fusion: str = None
    fusion_mode: str = None
    mode: str = 'synchronous'
    rate_hz: float = 0.0
    steps: int = None
    start_step: int = None
    start_s: float = None
    robots: str = None
    robot_params: str = None
    unknown_starts: str = None
    sync_timeout_s: float = 30.0
    startup_timeout_s: float = 60.0
    live: int = None
    external: tuple = ()
    node_prefix: tuple = ()
    netns: tuple = ()

    @classmethod
    def of(cls, namespace):
        """The options among the attributes of ``namespace`` (e.g. parsed arguments)."""
        return cls(**{f.name: getattr(namespace, f.name) for f in fields(cls)})


@dataclass(frozen=True)
class PlannedNode:
    """One process of a run.

    Attributes
    ----------
    name : str
        As the logs, --node-prefix and --external call it: recorder, foxglove_live,
        landmark_broker, a robot's name, feeder (the simulator or the bag player).
    package, executable : str
        The installed executable (``ros2 run package executable``).
    parameters : dict
        Its ROS parameters beyond its own defaults.
    namespace : str, optional
        A robot's namespace (its name).
    """

    name: str
    package: str
    executable: str
    parameters: dict = field(default_factory=dict)
    namespace: str = None

    @property
    def managed(self):
        """Whether the run drives the node's lifecycle (configure, activate): a managed
        node started with ``autostart: false``."""
        return self.parameters.get('autostart') is False

    @property
    def node_name(self):
        """The node's fully qualified ROS name (``/robot1/fastslam``)."""
        return full_name(NODE_NAMES[self.executable], f'/{self.namespace or ""}')


def run_topics(robots, fusion, unknown_starts=()):
    """(name, type, latched) of every topic a run of ``robots`` records (``unknown_starts``:
    those of them whose start is unknown)."""
    topics = list(WORLD_TOPICS)
    for robot in robots:
        topics += [(name.format(r=robot), kind, latched) for name, kind, latched in ROBOT_TOPICS]
    if fusion != 'none':
        topics += BROKER_TOPICS
        if unknown_starts:
            topics += ALIGNMENT_TOPICS + [(name.format(r=robot), kind, latched)
                                          for robot in unknown_starts
                                          for name, kind, latched in UNKNOWN_START_TOPICS]
    return topics


def write_parameters(path, parameters):
    """A ROS parameters file applying ``parameters`` to whichever node loads it."""
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': parameters}}, sort_keys=False))
    return path


class RunPlan:
    """Everything a run needs to know before it starts, from options and the input.

    Parameters
    ----------
    options : RunOptions

    Raises
    ------
    RunError
        Options that contradict each other or the input, an input that cannot be read.
    """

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
            self.seed = self._known('seed', options.seed, previous)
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
        self.particles = self._known('particles', options.particles, previous, replay)
        self.fusion = self._known('fusion', options.fusion, previous, replay)
        self.fusion_mode = self._known('fusion_mode', options.fusion_mode, previous, replay)
        self.previous_robot_parameters = previous.get('robot_parameters', {})
        self.unknown_starts = self.select_unknown_starts(options.unknown_starts)
        self.node_prefixes = self.parse_node_prefixes(options.node_prefix, options.netns)
        self.external = self.parse_external(options.external)
        if self.assumed:
            self.notes.append(
                f'assumed (not in {Path(options.replay) / "run.yaml"}, nor given): '
                + ', '.join(f'{key} {value}' for key, value in self.assumed.items())
                + ' (give --seed, --particles, --fusion, --fusion-mode to choose)')
        if replay and (options.start_step or options.start_s):
            self.find_start(Path(options.replay))

    def _known(self, key, given, previous, replay=True):
        """An option's value: given, else the replayed run's, else its default (noted in
        :attr:`assumed` for a replay)."""
        if given is not None:
            return given
        if key in previous:
            return previous[key]
        if replay:
            self.assumed[key] = DEFAULTS[key]
        return DEFAULTS[key]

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
        unknown = (f', unknown starts: {", ".join(self.unknown_starts)}' if self.unknown_starts
                   else '')
        return (f'{source}: {", ".join(self.robots)}{unknown}, {self.particles} particles, '
                f'fusion {self.fusion}, {self.options.mode}, {steps}')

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

    def select_unknown_starts(self, selection):
        """The robots of the run whose start is unknown, in run order: those named (or
        every robot), those the scenario marks ``start_unknown``, those the replayed run
        ran so; refused with fusion other than covariance intersection (BrokerConfig)."""
        named = set()
        if selection:
            named = {r.strip() for r in selection.split(',') if r.strip()}
            if named == {EVERY_ROBOT}:
                named = set(self.robots)
            elif named - set(self.robots):
                raise RunError(f'--unknown-starts: {", ".join(sorted(named - set(self.robots)))} '
                               f'not in this run (robots: {", ".join(self.robots)})')
        if self.scenario is not None:
            named |= {robot.name for robot in self.scenario.robots if robot.start_unknown}
        named |= {robot for robot, parameters in self.previous_robot_parameters.items()
                  if parameters.get('start_unknown')}
        unknown = [robot for robot in self.robots if robot in named]
        if unknown and self.fusion != 'none':
            try:
                BrokerConfig(strategy=self.fusion, allowed_robots=tuple(self.robots),
                             unknown_start_robots=tuple(unknown)).validate()
            except InvalidConfigError as error:
                raise RunError(f'--unknown-starts: {error}') from error
        return unknown

    def select_robots(self, selection):
        if not selection:
            return list(self.input_robots)
        robots = [r.strip() for r in selection.split(',') if r.strip()]
        unknown = sorted(set(robots) - set(self.input_robots))
        if unknown:
            raise RunError(f'--robots: {", ".join(unknown)} not in the input '
                           f'(robots: {", ".join(self.input_robots)})')
        return robots

    def robot_parameters(self, index, robot, recorded=True):
        """The FastSLAM node parameters of one robot."""
        parameters = {name: value for name, value
                      in self.previous_robot_parameters.get(robot, {}).items()
                      if name not in RUN_WIRING}  # this run's wiring, not that one's
        if self.scenario is not None:
            parameters.update(self.scenario.filter_noise_parameters())
        if self.options.robot_params:
            parameters.update(yaml.safe_load(Path(self.options.robot_params).read_text()) or {})
        if robot in self.unknown_starts:
            parameters['start_unknown'] = True
        elif robot in self.start_poses:  # a replay from a later step
            parameters.update(initial_pose_from_odometry=False,
                              initial_pose=list(self.start_poses[robot]))
        parameters.update({
            'use_sim_time': True,
            'num_particles': self.particles,
            'seed': robot_filter_seed(self.seed, index),
            'fusion_mode': self.fusion_mode,
            'fusion_wait_timeout_s': self.options.sync_timeout_s * 2 / 3,
            **robot_stepping_parameters(self.options.mode == 'synchronous',
                                        self.fusion != 'none'),
            **RECORDED_OUTPUTS[recorded],
        })
        return parameters

    def broker_parameters(self, recorded=True):
        unknown = {'unknown_start_robots': list(self.unknown_starts)} if self.unknown_starts else {}
        return {'use_sim_time': True, 'strategy': self.fusion,
                'synchronous': self.options.mode == 'synchronous',
                'sync_wait_timeout_s': self.options.sync_timeout_s / 3,
                'allowed_robots': list(self.robots), **unknown, **RECORDED_OUTPUTS[recorded]}

    def feeder_parameters(self, recorded=True, timing_file=None):
        """The simulator's (or, replaying, the bag player's) parameters."""
        parameters = {
            'use_sim_time': False, 'mode': self.options.mode, 'rate_hz': self.options.rate_hz,
            **RECORDED_INPUTS[recorded],
            'sync_timeout_s': self.options.sync_timeout_s,
            'startup_timeout_s': self.options.startup_timeout_s,
            'max_steps': self.options.steps or 0}
        if timing_file is not None:
            parameters['timing_file'] = str(timing_file)
        if self.scenario is not None:
            parameters.update(scenario=str(self.scenario_path), seed=self.seed)
        else:
            parameters.update(bag=str(Path(self.options.replay).resolve()),
                              robots=list(self.robots),
                              start_step=self.options.start_step or 0,
                              start_time_s=float(self.options.start_s or 0.0))
        return parameters

    def elsewhere(self, name):
        """Whether node ``name`` runs outside the runner's network: left to another machine
        (--external) or started in another network namespace."""
        prefix = self.node_prefixes.get(name, self.node_prefixes.get('*', []))
        return name in self.external or prefix[:3] == NETNS_PREFIX

    def lifecycle(self, name):
        """The lifecycle parameters of a managed node (:data:`MANAGED`): none for one
        :meth:`elsewhere` (whose lifecycle services the runner, in its own network, cannot
        reach), which autostarts."""
        return {} if self.elsewhere(name) else dict(MANAGED)

    def nodes(self, bag=None, timing_file=None):
        """Every process of the run, in the order they start (the feeder last).

        Parameters
        ----------
        bag : path-like, optional
            The recorder's output folder; None: no recorder (the nodes wait for none).
        timing_file : path-like, optional
            Where the feeder writes its timing (run_scenario reads it).

        Returns
        -------
        list of PlannedNode
            The broker and the robots are managed (:attr:`PlannedNode.managed`): the run
            configures and activates them before the feeder starts.
        """
        recorded = bag is not None
        nodes = []
        if recorded:
            topics = run_topics(self.robots, self.fusion, self.unknown_starts)
            nodes.append(PlannedNode('recorder', *EXECUTABLES['recorder'], {
                'use_sim_time': True, 'output': str(Path(bag).resolve()),
                'topics': [f'{name}={kind}' for name, kind, _ in topics],
                'latched_topics': [name for name, _, latched in topics if latched]}))
        if self.options.live is not None:  # before the nodes, so it serves them from the start
            nodes.append(PlannedNode('foxglove_live', *EXECUTABLES['foxglove_live'],
                                     {'port': self.options.live}))
        if self.fusion != 'none':
            nodes.append(PlannedNode('landmark_broker', *EXECUTABLES['landmark_broker'], {
                **self.broker_parameters(recorded), **self.lifecycle('landmark_broker')}))
        for index, robot in enumerate(self.robots):
            nodes.append(PlannedNode(robot, *EXECUTABLES['robot'], {
                **self.robot_parameters(index, robot, recorded), **self.lifecycle(robot)},
                robot))
        feeder = EXECUTABLES['simulator' if self.scenario is not None else 'player']
        nodes.append(PlannedNode('feeder', *feeder,
                                 self.feeder_parameters(recorded, timing_file)))
        return nodes


def parameter_arguments(parameters):
    """``-p name:=value`` arguments giving a node ``parameters`` on its command line."""
    arguments = []
    for name, value in parameters.items():
        text = yaml.safe_dump(value, default_flow_style=True, width=float('inf')).strip()
        if text.endswith('\n...'):  # a scalar's document end marker
            text = text[:-4].strip()
        arguments += ['-p', f'{name}:={text}']
    return arguments
