"""Base node of everything that feeds robots their inputs step by step: simulator and replay.

It owns the per-robot input publishers, waits until the robots (and a recorder) are
matched, then publishes steps either in lockstep with the robots' status reports
(synchronous: at most ``max_steps_ahead`` steps not yet reported by every robot, and
optionally no more than ``rate_hz`` steps per second) or at a fixed rate (free-running),
and exits after the last step.
"""
import argparse
import collections
import json
import math
import sys
import time

import rclpy
from fastslam_msgs.msg import LandmarkEstimateArray, LandmarkObservationArray, RobotStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Header

from . import conversions
from .lockstep import Lockstep


def reliable_keep_last(depth, durability=DurabilityPolicy.VOLATILE):
    """A reliable KEEP_LAST profile of ``depth`` samples."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=durability, history=HistoryPolicy.KEEP_LAST)


# A KEEP_LAST history drops its oldest sample when full, acknowledged or not, and
# acknowledgements come with the writer's heartbeats (Fast DDS: every 3 s): a history
# must hold a few seconds of messages, or one a loaded reader (the recorder) missed cannot
# be re-sent. A replay sends up to ~2000 odometry and ground-truth messages per second and
# robot (MRCLAM: ~13 of each per 0.2 s step, at up to 40 steps/s): depth 1000 lost some.
# Volatile writers free acknowledged samples, so the depth costs memory only while a
# reader lags.
STREAM_QOS = reliable_keep_last(10000)
LATCHED_QOS = reliable_keep_last(1, DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = reliable_keep_last(1000)
MODES = ('synchronous', 'free_running')
PROGRESS_EVERY_FRACTION = 0.1
ACK_TIMEOUT_S = 30.0  # at most this long [s] at the end for subscribers to acknowledge
LOG_THROTTLE_S = 5.0  # at most one rejection line per period (rclpy's own throttle costs
                      # ~2 ms a call in caller inspection: too slow for a flood of bad input)


def descriptor(description, float_range=None, integer_range=None):
    """A read-only parameter descriptor with an optional range."""
    result = ParameterDescriptor(description=description, read_only=True)
    if float_range:
        result.floating_point_range = [FloatingPointRange(
            from_value=float(float_range[0]), to_value=float(float_range[1]))]
    if integer_range:
        result.integer_range = [IntegerRange(from_value=integer_range[0],
                                             to_value=integer_range[1])]
    return result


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
    ('ready_topic', '', descriptor(
        'std_msgs/Bool topic (latched) that must say true before the run starts, e.g. the '
        'recorder\'s /recorder/ready; empty: none')),
    ('startup_timeout_s', 60.0, descriptor(
        'Wall time to wait for the robots and subscribers before giving up',
        float_range=(0.0, 3600.0))),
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
        'stepping_s (first step to the robots\' last report), wall time, and '
        'rejected_statuses (count per reason)')),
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
        for name, default, parameter_descriptor in FEEDER_PARAMETERS + extra_parameters:
            self.declare_parameter(name, default, parameter_descriptor)
        self.mode = self.value('mode')
        if self.mode not in MODES:
            raise ValueError(f'parameter mode must be one of {MODES}, got {self.mode!r}')
        self.map_frame = self.value('map_frame')
        self.rate_hz = self.value('rate_hz')
        self.started_at = time.monotonic()
        self.first_step_at = None
        self.running = False
        self.finished = False
        self.ready_signal = not self.value('ready_topic')
        self.steps_published = 0
        self.step_allowed = True  # synchronous mode under a rate cap: the cap allows a step
        self.next_progress = PROGRESS_EVERY_FRACTION
        self.rejections = collections.Counter()  # statuses not counted, per reason
        self.rejection_logged_at = -math.inf

    def value(self, name):
        return self.get_parameter(name).value

    def setup_feeder(self, robots, step_period_s, total_steps):
        """Create the publishers for ``robots`` and start waiting for the run to begin."""
        self.robots = list(robots)
        self.step_period_s = step_period_s
        self.total_steps = total_steps
        self.lockstep = Lockstep(self.robots, self.value('sync_timeout_s'),
                                 self.value('max_steps_ahead'))
        self.clock_pub = self.create_publisher(Clock, '/clock', CLOCK_QOS)
        self.map_pub = self.create_publisher(LandmarkEstimateArray, '/landmarks/ground_truth',
                                             LATCHED_QOS)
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
            self.create_subscription(Bool, self.value('ready_topic'), self.on_ready, LATCHED_QOS)
        self.startup_timer = self.create_timer(0.02, self.start_when_ready)

    # ------------------------------------------------------------------ start
    def on_ready(self, msg):
        self.ready_signal = self.ready_signal or msg.data

    def missing_nodes(self):
        """What the run still waits for before its first step."""
        required, observers = self.value('required_subscribers'), self.value('required_observers')
        missing = [] if self.ready_signal else [f'true on {self.value("ready_topic")}']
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
        if missing and time.monotonic() - self.started_at < timeout_s:
            return
        self.startup_timer.cancel()
        if missing:
            self.get_logger().error(f'giving up after {timeout_s} s waiting for {", ".join(missing)}')
            self.finish(success=False)
        self.running = True
        self.first_step_at = time.monotonic()
        self.publish_start()
        if self.mode == 'synchronous':
            self.create_timer(0.05, self.check_sync_timeout)
            if self.rate_hz:
                self.create_timer(1.0 / self.rate_hz, self.allow_step)
            self.advance()
        else:
            self.create_timer(1.0 / (self.rate_hz or 1.0 / self.step_period_s), self.step)

    # ------------------------------------------------------------------- steps
    def header(self, stamp_s, frame):
        return Header(stamp=conversions.seconds_to_stamp(stamp_s), frame_id=frame)

    def step(self):
        """Publish the next step, or finish once the robots are done with the last one."""
        if self.finished:
            return
        if self.steps_published >= self.total_steps:
            if self.lockstep.awaited() and not self.lockstep.overdue(time.monotonic()):
                return  # let the robots finish the last step
            self.write_timing()
            self.finish(success=True)
        self.lockstep.published(self.publish_next_step(), time.monotonic())
        self.steps_published += 1
        if self.steps_published / self.total_steps >= self.next_progress - 1e-9:
            self.next_progress += PROGRESS_EVERY_FRACTION
            self.get_logger().info(f'progress: step {self.steps_published}/{self.total_steps} '
                                   f'({time.monotonic() - self.started_at:.1f} s)')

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
            now = time.monotonic()
            if now - self.rejection_logged_at >= LOG_THROTTLE_S:
                self.rejection_logged_at = now
                self.get_logger().warning(
                    f'rejected status on /{name}/status ({reason}): robot_id {msg.robot_id!r}, '
                    f'step {msg.step}, last published {self.lockstep.step} '
                    f'({self.rejections.total()} rejected so far)')
            return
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

    def write_timing(self):
        now = time.monotonic()
        timing = {'steps': self.steps_published,
                  'startup_s': self.first_step_at - self.started_at,
                  'stepping_s': now - self.first_step_at,
                  'rejected_statuses': dict(sorted(self.rejections.items()))}
        self.get_logger().info(
            f'done: {timing["steps"]} steps in {timing["stepping_s"]:.2f} s '
            f'({timing["steps"] / max(timing["stepping_s"], 1e-9):.0f} steps/s) after '
            f'{timing["startup_s"]:.2f} s waiting for the nodes'
            + (f'; statuses rejected: {timing["rejected_statuses"]}' if self.rejections else ''))
        if self.value('timing_file'):
            with open(self.value('timing_file'), 'w') as timing_file:
                json.dump(timing, timing_file)

    def finish(self, success):
        """Exit once every subscriber (a lagging recorder) acknowledged what was sent.

        A writer's unacknowledged samples die with its process: without this wait a
        recorder behind on the feeder's many odometry and ground-truth messages lost the
        last steps of a long replay.
        """
        self.finished = True
        deadline = time.monotonic() + ACK_TIMEOUT_S
        for publisher in self.publishers:
            publisher.wait_for_all_acked(Duration(seconds=max(deadline - time.monotonic(), 0.0)))
        raise SystemExit(0 if success else 1)


def run_feeder(node_class, argv, description, expected_errors):
    """The ``main()`` of a feeder node: build, spin until it finishes, exit with its code."""
    argparse.ArgumentParser(description=description,
                            formatter_class=argparse.RawDescriptionHelpFormatter,
                            ).parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    try:
        node = node_class()
    except expected_errors as error:
        print(f'{node_class.__name__}: {error}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    code = 0
    try:
        rclpy.spin(node)
    except SystemExit as done:
        code = done.code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code
