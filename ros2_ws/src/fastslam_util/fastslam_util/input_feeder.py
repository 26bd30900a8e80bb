"""Base node of everything that feeds robots their inputs step by step: simulator and replay.

It owns the per-robot input publishers, waits until the robots (and a recorder) are
matched, then publishes steps either in lockstep with the robots' status reports
(synchronous: at most ``max_steps_ahead`` steps not yet reported by every robot, and
optionally no more than ``rate_hz`` steps per second) or at a fixed rate (free-running),
and exits after the last step (or after ``max_steps``). As a robot's driver would, it
publishes each robot's ``<robot>/odom -> <robot>/base_link`` on ``/tf`` (one TFMessage a
step, before the step's inputs), unless ``publish_tf`` is false. Lines meant for whoever runs
it start with ``progress:``: what start-up still waits for (every few seconds), then the step
reached with steps per second and the time left, at least every ``PROGRESS_PERIOD_S``.
"""
import collections
import json
import time

from fastslam_msgs.msg import LandmarkEstimateArray, LandmarkObservationArray, RobotStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Header
from tf2_msgs.msg import TFMessage

from .conversions import seconds_to_stamp
from .lockstep import Lockstep, ReportLags
from .node import Throttle, run_node, wait_for_acknowledgements
from .parameters import declare_parameters, descriptor
from .qos import LATCHED_QOS, reliable_keep_last
from .tf import TF_TOPIC, tf_message, tf_qos

# A replay sends up to ~2000 odometry and ground-truth messages per second and robot
# (MRCLAM: ~13 of each per 0.2 s step, at up to 40 steps/s): the history holds seconds of
# them (see fastslam_util.qos).
STREAM_QOS = reliable_keep_last(10000)
CLOCK_QOS = reliable_keep_last(1000)
TF_QOS = tf_qos(1000)  # one message a step
# The recorder's readiness (std_msgs/Bool, latched), remappable with -r.
READY_TOPIC = '/recorder/ready'
MODES = ('synchronous', 'free_running')
PROGRESS_EVERY_FRACTION = 0.1  # a progress line at every such fraction of the run, ...
PROGRESS_PERIOD_S = 2.0  # ... and at most this long [s] after the last one
ACK_TIMEOUT_S = 30.0  # at most this long [s] at the end for subscribers to acknowledge



def progress_line_due(fraction, next_mark, clock_asks, last_percent):
    """Whether a progress line is due after a step that brought the run to ``fraction``: at
    every mark (a multiple of PROGRESS_EVERY_FRACTION; ``next_mark`` the next one not yet
    reported), and when the clock asks (PROGRESS_PERIOD_S since the last line) if its
    percentage is neither the last line's (``last_percent``) nor the next mark's, which the
    mark's line says a few steps later: no "step 48/500 (10 %)" before "step 50/500 (10 %)"."""
    if fraction >= next_mark - 1e-9:
        return True
    percent = round(100 * fraction)
    return clock_asks and percent != last_percent and percent < round(100 * next_mark)

FEEDER_PARAMETERS = [
    ('mode', 'synchronous', descriptor(f'One of {", ".join(MODES)}')),
    ('rate_hz', 0.0, descriptor(
        'Free-running: steps per second (0: the data\'s own step period). Synchronous: at '
        'most this many steps per second, e.g. to watch a run at real time (0: as fast as '
        'the robots go)', float_range=(0.0, 1e6))),
    ('required_subscribers', 1, descriptor(
        'Subscribers each robot\'s odom and landmark_observations need before the run starts '
        '(the robot, plus a recorder)', integer_range=(0, 100))),
    ('required_observers', 0, descriptor(
        'Subscribers ground_truth and /clock need before the run starts (a recorder)',
        integer_range=(0, 100))),
    ('wait_for_recorder', False, descriptor(
        'Start the run only once /recorder/ready (std_msgs/Bool, latched; remappable) says '
        'true: the recorder has every topic matched')),
    ('publish_tf', True, descriptor(
        'Publish each robot\'s <robot>/odom -> <robot>/base_link on /tf, as its driver would')),
    ('startup_timeout_s', 60.0, descriptor(
        'Wall time to wait for the robots and subscribers before giving up, counted once the '
        'input is loaded', float_range=(0.0, 3600.0))),
    ('max_steps', 0, descriptor('Publish at most this many steps (0: all of the input)',
                                integer_range=(0, 2**31 - 1))),
    ('max_steps_ahead', 2, descriptor(
        'Synchronous mode: steps published but not yet reported by every robot, at most; 1 is '
        'strict lockstep, 2 lets a step\'s input wait in the robots\' queues while they finish '
        'the one before (each robot still runs every step in order)', integer_range=(1, 1000))),
    ('sync_timeout_s', 5.0, descriptor(
        'Synchronous mode: wall time to wait for a robot\'s status before going on without it',
        float_range=(0.0, 3600.0))),
    ('map_frame', 'map', descriptor('World frame of ground truth')),
    ('timing_file', '', descriptor(
        'If set, a JSON file written at the end: steps, startup_s (waiting for the nodes), '
        'stepping_s (first step to the robots\' last report), rejected_statuses (count per '
        'reason), skipped_inputs (inputs of the source not sent, per reason: a bag\'s '
        'observation sets the robots would reject), report_lag (per robot: steps reported and '
        'never reported, the wall time from starting to publish a step to its report [ms] after '
        'the first 10 steps: median, 99th percentile, max, and the longest in those 10), '
        'last_step (the last step index published, or null) and interrupted (a stop signal '
        'came before the last step)')),
]


class InputFeeder(Node):
    """Publishes robots' inputs step by step; subclasses say what a step is.

    Subclasses call :meth:`setup_feeder` once they know the robots and the step period,
    and implement :meth:`publish_start` (what precedes the first step) and
    :meth:`publish_next_step` (publish one step and return the step index its
    observations carry, which the robots echo in their status); ``total_steps`` bounds it.
    """

    def __init__(self, node_name, extra_parameters):
        super().__init__(node_name)
        declare_parameters(self, FEEDER_PARAMETERS + extra_parameters)
        self.mode = self.value('mode')
        if self.mode not in MODES:
            raise ValueError(f'parameter mode must be one of {MODES}, got {self.mode!r}')
        self.map_frame = self.value('map_frame')
        self.rate_hz = self.value('rate_hz')
        self.started_at = time.monotonic()
        self.first_step_at = None
        self.running = False
        self.finished = False
        self.exit_status = None  # set by finish(): the node ends (fastslam_util.node)
        self.ready_signal = not self.value('wait_for_recorder')
        self.steps_published = 0
        self.step_allowed = True  # synchronous mode under a rate cap: the cap allows a step
        self.next_progress = PROGRESS_EVERY_FRACTION
        self.last_progress_percent = None
        self.last_progress_at = None
        self.last_step = None  # index of the last step published
        self.timing_written = False
        self.rejections = collections.Counter()  # statuses not counted, per reason
        self.skipped_inputs = {}  # inputs of the source not sent, per reason (a subclass's)
        self.rejection_log = Throttle()
        self.report_lags = None  # ReportLags, once the robots are known

    def value(self, name):
        return self.get_parameter(name).value

    def setup_feeder(self, robots, step_period_s, total_steps):
        """Create the publishers for ``robots`` and start waiting for the run to begin."""
        self.robots = list(robots)
        self.step_period_s = step_period_s
        self.input_steps = total_steps
        max_steps = self.value('max_steps')
        self.total_steps = min(total_steps, max_steps) if max_steps else total_steps
        # The start-up wait (and its timeout) begins now: loading the input is not waiting.
        self.started_at = time.monotonic()
        self.last_progress_at = self.started_at
        self.lockstep = Lockstep(self.robots, self.value('sync_timeout_s'),
                                 self.value('max_steps_ahead'))
        self.report_lags = ReportLags(self.robots)
        self.clock_pub = self.create_publisher(Clock, '/clock', CLOCK_QOS)
        self.map_pub = self.create_publisher(LandmarkEstimateArray, '/landmarks/ground_truth',
                                             LATCHED_QOS)
        self.tf_pub = (self.create_publisher(TFMessage, TF_TOPIC, TF_QOS)
                       if self.value('publish_tf') else None)
        self.pubs = {name: (
            self.create_publisher(Odometry, f'/{name}/odom', STREAM_QOS),
            self.create_publisher(LandmarkObservationArray, f'/{name}/landmark_observations',
                                  STREAM_QOS),
            self.create_publisher(PoseStamped, f'/{name}/ground_truth', STREAM_QOS))
            for name in self.robots}
        self.status_subs = {name: self.create_subscription(
            RobotStatus, f'/{name}/status', lambda msg, n=name: self.on_status(n, msg),
            STREAM_QOS) for name in self.robots}
        if not self.ready_signal:
            self.create_subscription(Bool, READY_TOPIC, self.on_ready, LATCHED_QOS)
        self.startup_timer = self.create_timer(0.02, self.start_when_ready)

    # ------------------------------------------------------------------ start
    def on_ready(self, msg):
        self.ready_signal = self.ready_signal or msg.data

    def missing_nodes(self):
        """What the run still waits for before its first step."""
        required, observers = self.value('required_subscribers'), self.value('required_observers')
        missing = [] if self.ready_signal else [f'true on {self.resolve_topic_name(READY_TOPIC)}']
        if self.clock_pub.get_subscription_count() < observers:
            missing.append('/clock subscribers')
        for name in self.robots:
            odom, observations, truth = self.pubs[name]
            if min(odom.get_subscription_count(), observations.get_subscription_count()) < required:
                missing.append(f'{name} input subscribers')
            if truth.get_subscription_count() < observers:
                missing.append(f'{name}/ground_truth subscribers')
            if self.mode == 'synchronous' and self.status_subs[name].get_publisher_count() < 1:
                missing.append(f'{name}/status')
        return missing

    def start_when_ready(self):
        missing = self.missing_nodes()
        timeout_s = self.value('startup_timeout_s')
        now = time.monotonic()
        if missing and now - self.started_at < timeout_s:
            if now - self.last_progress_at >= PROGRESS_PERIOD_S:
                self.last_progress_at = now
                self.get_logger().info(
                    f'progress: start-up: waiting for {", ".join(missing)} '
                    f'({now - self.started_at:.0f} of {timeout_s:g} s)')
            return
        self.startup_timer.cancel()
        if missing:
            self.get_logger().error(f'giving up after {timeout_s} s waiting for {", ".join(missing)}')
            self.finish(success=False)
            return
        self.running = True
        self.first_step_at = self.last_progress_at = time.monotonic()
        self.get_logger().info(
            f'progress: start-up: every node is up after {self.first_step_at - self.started_at:.1f}'
            f' s; stepping {self.total_steps} steps')
        self.publish_start()
        if self.mode == 'synchronous':
            self.create_timer(0.05, self.check_sync_timeout)
            if self.rate_hz:
                self.create_timer(1.0 / self.rate_hz, self.allow_step)
            self.advance()
        else:
            self.create_timer(1.0 / (self.rate_hz or 1.0 / self.step_period_s), self.step)

    # ------------------------------------------------------------------- steps
    def publish_odometry_tf(self, transforms):
        """``odom -> base_link`` transforms (geometry_msgs/TransformStamped) of a step."""
        if self.tf_pub is not None and transforms:
            self.tf_pub.publish(tf_message(transforms))

    def header(self, stamp_s, frame):
        return Header(stamp=seconds_to_stamp(stamp_s), frame_id=frame)

    def step(self):
        """Publish the next step, or finish once the robots are done with the last one."""
        if self.finished:
            return
        if self.steps_published >= self.total_steps:
            if self.lockstep.awaited() and not self.lockstep.overdue(time.monotonic()):
                return  # let the robots finish the last step
            self.write_timing()
            self.finish(success=True)
            return
        started = time.monotonic()
        self.last_step = self.publish_next_step()
        now = time.monotonic()
        self.lockstep.published(self.last_step, now)
        self.report_lags.published(self.last_step, started)
        self.steps_published += 1
        fraction = self.steps_published / self.total_steps
        if progress_line_due(fraction, self.next_progress,
                             now - self.last_progress_at >= PROGRESS_PERIOD_S,
                             self.last_progress_percent):
            while fraction >= self.next_progress - 1e-9:
                self.next_progress += PROGRESS_EVERY_FRACTION
            self.last_progress_at = now
            self.last_progress_percent = round(100 * fraction)
            elapsed_s = now - self.first_step_at
            rate = self.steps_published / elapsed_s if elapsed_s > 0 else 0.0
            left_s = (self.total_steps - self.steps_published) / rate if rate > 0 else None
            left = ('' if left_s is None or self.steps_published >= self.total_steps
                    else f', {left_s:.0f} s left' if left_s >= 1 else ', under 1 s left')
            self.get_logger().info(
                f'progress: step {self.steps_published}/{self.total_steps} '
                f'({self.last_progress_percent} %), {rate:.1f} steps/s{left}')

    def advance(self):
        """Synchronous mode: publish while the window and the rate cap allow; finish after
        the last step."""
        while (not self.finished and self.steps_published < self.total_steps
               and self.lockstep.can_publish() and self.step_allowed):
            self.step()
            self.step_allowed = not self.rate_hz
        if self.steps_published >= self.total_steps:
            self.step()

    def allow_step(self):
        """Synchronous mode under a rate cap: one more step is due (at most one waits)."""
        self.step_allowed = True
        self.advance()

    def on_status(self, name, msg):
        reason = ('status_wrong_robot' if msg.robot_id != name
                  else self.lockstep.rejection(name, msg.step))
        if reason is not None:
            self.rejections[reason] += 1
            if self.rejection_log.ready():
                self.get_logger().warning(
                    f'rejected status on /{name}/status ({reason}): robot_id {msg.robot_id!r}, '
                    f'step {msg.step}, last published {self.lockstep.step} '
                    f'({self.rejections.total()} rejected so far)')
            return
        self.report_lags.reported(name, msg.step, time.monotonic())
        if self.lockstep.reported(name, msg.step):
            self.get_logger().info(f'{name} reports again (step {msg.step}): waiting for it')
        if self.running and self.mode == 'synchronous':
            self.advance()

    def check_sync_timeout(self):
        late = self.lockstep.overdue(time.monotonic())
        if late:
            self.get_logger().warning(
                f'no status from {", ".join(late)} within {self.lockstep.timeout_s} s at step '
                f'{self.lockstep.step}: going on without them until they report again')
        self.advance()

    def write_timing(self, interrupted=False):
        if self.timing_written:
            return
        self.timing_written = True
        now = time.monotonic()
        first_step_at = now if self.first_step_at is None else self.first_step_at
        timing = {'steps': self.steps_published,
                  'startup_s': first_step_at - self.started_at,
                  'stepping_s': now - first_step_at,
                  # CLOCK_MONOTONIC is the machine's: the runner reads its processes' CPU
                  # time over this window (fastslam_bringup.launcher).
                  'stepping_window_monotonic_s': [first_step_at, now],
                  'rejected_statuses': dict(sorted(self.rejections.items())),
                  'skipped_inputs': dict(self.skipped_inputs),
                  'report_lag': self.report_lags.summary() if self.report_lags else {},
                  'last_step': self.last_step, 'interrupted': interrupted}
        self.get_logger().info(
            f'done: {timing["steps"]} steps in {timing["stepping_s"]:.2f} s '
            f'({timing["steps"] / max(timing["stepping_s"], 1e-9):.0f} steps/s) after '
            f'{timing["startup_s"]:.2f} s waiting for the nodes'
            + (f'; statuses rejected: {timing["rejected_statuses"]}' if self.rejections else ''))
        if self.value('timing_file'):
            with open(self.value('timing_file'), 'w') as timing_file:
                json.dump(timing, timing_file)

    def finish(self, success):
        """End the node (``exit_status``, see fastslam_util.node) once every subscriber (a
        lagging recorder) acknowledged what was sent.

        A writer's unacknowledged samples die with its process: without this wait a
        recorder behind on the feeder's many odometry and ground-truth messages lost the
        last steps of a long replay.
        """
        self.finished = True
        wait_for_acknowledgements(self, ACK_TIMEOUT_S)
        self.exit_status = 0 if success else 1


def run_feeder(node_class, args, prog, description, expected_errors):
    """The ``main()`` of a feeder node: it exits with 0 after its last step, 1 if it gave up
    waiting for the nodes, 2 for a bad parameter or input file (``expected_errors``)."""
    return run_node(node_class, args, prog=prog, description=description,
                    expected_errors=expected_errors, error_status=2,
                    executor_class=EventsExecutor,
                    before_destroy=lambda feeder: feeder.finished or feeder.write_timing(
                        interrupted=True))
