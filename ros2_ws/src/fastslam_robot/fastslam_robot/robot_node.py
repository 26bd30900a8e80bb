"""One robot's FastSLAM node: odometry and landmark observations in, pose and map out.

    ros2 run fastslam_robot fastslam_node --ros-args -r __ns:=/robot1 -p num_particles:=100

Topics (relative ones in the robot's namespace; any can be remapped with -r; QoS in
docs/nodes.md):
  in   odom (nav_msgs/Odometry), landmark_observations (fastslam_msgs/LandmarkObservationArray),
       /fleet/fused_landmarks (fastslam_msgs/LandmarkEstimateArray, from the landmark broker;
       with start_unknown its copy in this robot's frame, fused_landmarks)
  out  pose (geometry_msgs/PoseWithCovarianceStamped), path (nav_msgs/Path),
       particles (geometry_msgs/PoseArray), landmarks (fastslam_msgs/LandmarkEstimateArray),
       landmark_markers (visualization_msgs/MarkerArray), status (fastslam_msgs/RobotStatus),
       /fleet/landmark_estimates (fastslam_msgs/LandmarkEstimateArray, to the landmark broker),
       /tf (tf2_msgs/TFMessage: map -> <robot>/odom, with start_unknown
       <robot>/map -> <robot>/odom), /diagnostics
       (diagnostic_msgs/DiagnosticArray, once a second)
"""
import collections
import sys
import time

import numpy as np
from builtin_interfaces.msg import Time
from fastslam_msgs.msg import LandmarkEstimateArray, LandmarkObservationArray, RobotStatus
from fastslam_util.cdr import SerialisedPath
from fastslam_util.diagnostics import DiagnosticsPublisher, Health, counts_text
from fastslam_util.lifecycle import FAILURE, SUCCESS, ManagedNode
from fastslam_util.node import LOG_THROTTLE_S, Throttle, run_node
from fastslam_util.observation_rules import observation_set_rejection
from fastslam_util.parameters import declare_parameters, descriptor
from fastslam_util.qos import LATEST_QOS, publish_latest, reliable_keep_last
from fastslam_util.tf import (TF_TOPIC, odometry_correction, own_map_frame, tf_message, tf_qos,
                              transform_message)
from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from . import conversions
from .core import ConfigError, FastSlamConfig, InvalidInputError
from .core.robot_loop import RobotLoop

# History depths (why they matter: fastslam_util.qos). Per-step streams: inputs, status,
# estimates, pose, particles, /tf.
STREAM_QOS = reliable_keep_last(1000)
TF_QOS = tf_qos(1000)
# Inputs as read: a reader's KEEP_LAST history drops its oldest sample when the node falls
# behind by more, so it is deep (a flood of bad input must not push valid input out).
INPUT_QOS = reliable_keep_last(10000)
# Latest state (the map, the path, the markers): LATEST_QOS, transient local with the latest
# sample only, so that a viewer that joins late gets the current state, not the run's first
# steps (with a recorder, each is held until acknowledged: fastslam_util.qos.publish_latest).
# The broker's fused map as read: transient local (a restarted robot gets the current map
# at once), deep as the inputs.
FUSED_INPUT_QOS = reliable_keep_last(10000, DurabilityPolicy.TRANSIENT_LOCAL)
ESTIMATES_TOPIC = '/fleet/landmark_estimates'
FUSED_TOPIC = '/fleet/fused_landmarks'
# A robot whose start is unknown gets the fused map in its own frame, on a topic of its own.
OWN_FUSED_TOPIC = 'fused_landmarks'
DEFAULT_MAP_FRAME = 'map'
UNANSWERED_KEPT = 1000  # free-running: steps whose estimates await a fused map, at most
# Health (/diagnostics): WARN from this many observation sets waiting for odometry, ERROR
# from ERROR_STEPS_BEHIND.
WARN_STEPS_BEHIND = 10
ERROR_STEPS_BEHIND = 100

def _parameter_table(defaults: FastSlamConfig):
    """(name, default, descriptor) for every parameter; documented again in config/."""
    return [
        ('robot_id', '', descriptor('Robot name used in messages; empty: the namespace')),
        ('num_particles', defaults.num_particles,
         descriptor('Particle count N', integer_range=(1, 100000))),
        ('proposal', defaults.proposal, descriptor(
            'fastslam1 (the report: poses from the motion model) or fastslam2 (poses from the '
            'motion model conditioned on the observations)')),
        ('reported_covariance', defaults.reported_covariance, descriptor(
            'Covariance of the published pose and landmarks: particles (their spread, the '
            'report) or error_model (the linearised error covariance of the estimate)')),
        ('motion_noise', [float(v) for v in np.ravel(defaults.motion_noise)],
         descriptor('R: row-major 2x2 covariance of (d [m], dth [rad]) noise per control')),
        ('motion_noise_per_m', [float(v) for v in defaults.motion_noise_per_m], descriptor(
            'Variances [m^2, rad^2] added to R\'s diagonal per metre of |d| of a control')),
        ('motion_noise_per_rad', [float(v) for v in defaults.motion_noise_per_rad], descriptor(
            'Variances [m^2, rad^2] added to R\'s diagonal per radian of |dth| of a control')),
        ('observation_noise', [float(v) for v in np.ravel(defaults.observation_noise)],
         descriptor('Q: row-major 2x2 covariance [m^2] of an observation without its own')),
        ('new_landmark_weight', defaults.new_landmark_weight,
         descriptor('p0: importance weight for a first sighting', float_range=(1e-300, 1e300))),
        ('resampling', defaults.resampling, descriptor('every_step (the report) or ess')),
        ('ess_threshold', defaults.ess_threshold,
         descriptor('Resample when ESS < threshold * N (resampling=ess)', float_range=(0.0, 1.0))),
        ('resampler', defaults.resampler, descriptor('systematic or multinomial')),
        ('log_weights', defaults.log_weights, descriptor('Weights in log space')),
        ('joseph_form', defaults.joseph_form, descriptor('Joseph-form covariance update')),
        ('outlier_gate_probability', defaults.outlier_gate_probability, descriptor(
            'Leave out observations of mapped landmarks beyond this chi-square quantile of '
            'their innovation (counted as observation_outlier); 0 gates nothing',
            float_range=(0.0, 0.999999))),
        ('learn_noise', defaults.learn_noise, descriptor(
            'Learn factors on the observation and motion noise from landmarks seen again '
            'through the odometry; a factor departs from 1 only once the data reject the told '
            'noise (status: observation_noise_factor, motion_noise_factor); the reported '
            'covariance takes a larger motion noise at its estimate at once (diagnostics: '
            'motion noise factor in the covariance)')),
        ('fused_landmark_gate_probability', defaults.fused_landmark_gate_probability,
         descriptor('joint_correction: leave out a fused landmark that disagrees with the '
                    'robot\'s other fused landmarks beyond this chi-square quantile (counted as '
                    'fused_landmark_inconsistent); 0 tests nothing', float_range=(0.0, 0.999999))),
        ('fused_map_correlation', defaults.fused_map_correlation, descriptor(
            'joint_correction: the fused estimates\' errors independent, or correlated as the '
            'robot\'s own estimates of those landmarks are (as_own)')),
        ('condition_on_fused', defaults.condition_on_fused, descriptor(
            'joint_correction: publish the covariance given the last fused map (the broker '
            'still gets the robot\'s own)')),
        ('outlier_gate_recovery', defaults.outlier_gate_recovery, descriptor(
            'After this many observations in a row beyond the gate, take the next ones until '
            'one falls inside (a filter that lost lock takes the map again); 0 never',
            integer_range=(0, 1000000))),
        ('max_landmarks', defaults.max_landmarks,
         descriptor('Map capacity; more landmarks are rejected', integer_range=(1, 1000000))),
        ('error_model_window', defaults.error_model_window, descriptor(
            'Landmarks the error model keeps jointly with the pose; beyond, the least recently '
            'observed keep their own covariance and their correlation with the pose only '
            '(bounded memory, docs/big_maps.md)', integer_range=(1, 1000000))),
        ('max_landmark_id', defaults.max_landmark_id,
         descriptor('Observed or fused landmark ids above this are rejected',
                    integer_range=(0, 2**63 - 1))),
        ('max_observation_range_m', defaults.max_observation_range_m,
         descriptor('Observations farther than this [m] are rejected', float_range=(0.0, 1e6))),
        ('max_step_distance_m', defaults.max_step_distance_m,
         descriptor('Largest |d| [m] of one control', float_range=(0.0, 1e6))),
        ('max_step_rotation_rad', defaults.max_step_rotation_rad,
         descriptor('Largest |dth| [rad] of one control', float_range=(0.0, 7.0))),
        ('max_stamp_lead_s', 5.0, descriptor(
            'Odometry and observations stamped more than this [s] ahead of the node clock are '
            'rejected (before a simulated clock has started: ahead of the newest odometry)',
            float_range=(0.0, 1e9))),
        ('seed', 0, descriptor('Seed of the particle filter\'s random generator',
                               integer_range=(0, 2**31 - 1))),
        ('initial_pose_from_odometry', True, descriptor(
            'Start the particles at the first odometry pose (odometry starts in the map frame)')),
        ('initial_pose', [0.0, 0.0, 0.0], descriptor(
            'Known start pose [x m, y m, th rad] in the map frame, used when '
            'initial_pose_from_odometry is false')),
        ('start_unknown', False, descriptor(
            'The start pose is unknown: start at (0, 0, 0) in a frame of its own, '
            '<robot_id>/map (initial_pose_from_odometry and initial_pose are not used), and '
            'take the broker\'s fused map in that frame from fused_landmarks')),
        ('fusion_enabled', True,
         descriptor('Send landmark estimates to the broker and apply fused ones')),
        ('fusion_mode', defaults.external_estimate_mode,
         descriptor('How fused estimates enter the filter: replace (the report), '
                    'information_update (into each particle\'s landmark EKF) or '
                    'joint_correction (pose and map along the error model\'s correlations)')),
        ('wait_for_fusion', False, descriptor(
            'Synchronous runs: finish a step only after the broker answered it')),
        ('fusion_wait_timeout_s', 2.0, descriptor(
            'Wall time to wait for the broker before going on alone', float_range=(0.0, 3600.0))),
        ('map_frame', '', descriptor(
            'Frame of poses and landmarks; empty: map, or <robot_id>/map with start_unknown')),
        ('odom_frame', '', descriptor(
            'Frame odometry poses must be in; empty: <robot_id>/odom')),
        ('base_frame', '', descriptor(
            'Frame observations and the odometry\'s child frame must be in; empty: '
            '<robot_id>/base_link')),
        ('publish_tf', True, descriptor(
            'Publish map -> odom_frame on /tf at every pose (REP 105: the correction of the '
            'odometry by the filter)')),
        ('max_prediction_interval_s', 0.5, descriptor(
            'Predict on odometry alone once it is this far [s] ahead of the last observation; '
            '0 never', float_range=(0.0, 3600.0))),
        ('required_output_subscribers', 0, descriptor(
            'Hold the first step until every output topic has this many matched subscribers '
            '(1 for a recorder that must see every step); 0: do not wait',
            integer_range=(0, 100))),
        ('visualization_every_n_steps', 10, descriptor(
            'Publish particles (while they have a subscriber), path and markers every n-th '
            'step (they cost more to send than the filter step itself)',
            integer_range=(1, 1000000))),
        ('path_max_poses', 10000, descriptor(
            'Poses the path keeps, the latest (each published path carries them all); '
            '0: the whole run', integer_range=(0, 10000000))),
    ]


class FastSlamNode(ManagedNode):
    """Wires one robot's :class:`RobotLoop` (its FastSLAM filter) to its topics and the broker.

    A managed node (fastslam_util.lifecycle): ``configure`` reads the parameters and builds
    the loop and the topics, ``activate`` starts the steps, ``deactivate`` pauses them
    (inputs are ignored), ``cleanup`` drops the filter, so that the next ``configure``
    starts afresh (with the start pose the parameters give then).
    """

    def __init__(self):
        super().__init__('fastslam')
        self.table = _parameter_table(FastSlamConfig())
        declare_parameters(self, self.table, read_only=False)
        self.robot_id = (self.get_parameter('robot_id').value
                         or self.get_namespace().strip('/').split('/')[-1])
        self.loop = None  # built at configure
        self.rejection_log = Throttle()
        self.subscriptions_made = []
        self.timers_made = []
        self.ignored_inactive = 0  # inputs that came while the node was not active
        self.diagnostics = DiagnosticsPublisher(self, 'FastSLAM', self.robot_id, self.health)

    # ------------------------------------------------------------- lifecycle
    def on_configure(self, state):
        def value(name):
            return self.get_parameter(name).value

        self.robot_id = value('robot_id') or self.get_namespace().strip('/').split('/')[-1]
        try:
            config = FastSlamConfig.from_node_parameters(
                {name: value(name) for name, _, _ in self.table}).validate()
        except ConfigError as error:
            self.get_logger().error(f'configure: {error}')
            return FAILURE
        self.config = config
        self.fusion_enabled = value('fusion_enabled')
        self.wait_for_fusion = value('wait_for_fusion') and self.fusion_enabled
        self.fusion_wait_timeout_s = value('fusion_wait_timeout_s')
        self.start_unknown = value('start_unknown')
        self.map_frame = value('map_frame') or (own_map_frame(self.robot_id) if self.start_unknown
                                                else DEFAULT_MAP_FRAME)
        self.odom_frame = value('odom_frame') or f'{self.robot_id}/odom'
        self.base_frame = value('base_frame') or f'{self.robot_id}/base_link'
        self.max_stamp_lead_s = value('max_stamp_lead_s')
        self.visualization_every = value('visualization_every_n_steps')
        self.path_max_poses = value('path_max_poses')
        self.required_output_subscribers = value('required_output_subscribers')
        self.outputs_matched = self.required_output_subscribers == 0

        # The robot's inputs, steps and fused maps, without ROS.
        if self.start_unknown:
            initial_pose = (0.0, 0.0, 0.0)  # the origin of its own frame
        elif value('initial_pose_from_odometry'):
            initial_pose = None
        else:
            initial_pose = tuple(value('initial_pose'))
        self.loop = RobotLoop(
            config, np.random.default_rng(value('seed')), self.robot_id,
            initial_pose=initial_pose,
            max_prediction_interval_s=value('max_prediction_interval_s'),
            on_reject=self.log_rejection)
        self.last_observation_time = None  # header stamp of the last step, carried exactly
        self.latest_odometry_time = None  # header stamp of the newest odometry accepted
        self.awaiting_fused_step = None  # step held until the broker answers it
        self.awaiting_since = None
        self.broker_silent = False  # set after a wait timeout, cleared by the next fused map
        self.reported_rejections = collections.Counter()  # as of the last health report
        self.reported_timeouts = self.reported_recoveries = 0
        self.steps_processed = 0
        self.last_result = None
        self.degenerate_recoveries = 0
        self.broker_wait_timeouts = 0
        self.round_trip_ms = 0.0  # of the last status, see RobotStatus.fusion_round_trip_ms
        self.estimates_sent_at = None
        # Free-running: (step, sent at) of the estimates no fused map has answered yet, and
        # the longest round trip of those answered since the last status.
        self.unanswered = collections.deque(maxlen=UNANSWERED_KEPT)
        self.answered_round_trip_ms = 0.0
        self.path = SerialisedPath(self.map_frame, self.path_max_poses)
        # The last message of each per-step output, refilled for the next (conversions).
        self.map_msg = self.estimates_msg = self.particles_msg = self.markers_msg = None

        publisher = self.create_lifecycle_publisher
        self.pose_pub = publisher(PoseWithCovarianceStamped, 'pose', STREAM_QOS)
        self.path_pub = publisher(Path, 'path', LATEST_QOS)
        self.particles_pub = publisher(PoseArray, 'particles', STREAM_QOS)
        self.map_pub = publisher(LandmarkEstimateArray, 'landmarks', LATEST_QOS)
        self.markers_pub = publisher(MarkerArray, 'landmark_markers', LATEST_QOS)
        self.status_pub = publisher(RobotStatus, 'status', STREAM_QOS)
        self.tf_pub = publisher(TFMessage, TF_TOPIC, TF_QOS) if value('publish_tf') else None
        self.estimates_pub = self.fused_sub = None
        subscribe = self.create_subscription
        self.subscriptions_made = []
        if self.fusion_enabled:
            self.estimates_pub = publisher(LandmarkEstimateArray, ESTIMATES_TOPIC, STREAM_QOS)
            self.fused_sub = subscribe(
                LandmarkEstimateArray, OWN_FUSED_TOPIC if self.start_unknown else FUSED_TOPIC,
                self.on_fused, FUSED_INPUT_QOS)
            self.subscriptions_made.append(self.fused_sub)
        self.subscriptions_made += [
            subscribe(Odometry, 'odom', self.on_odometry, INPUT_QOS, raw=True),
            subscribe(LandmarkObservationArray, 'landmark_observations', self.on_observations,
                      INPUT_QOS)]
        # Wall-time timeouts need a steady clock: simulated time stands still while waiting.
        self.timers_made = [self.create_timer(0.05, self.check_holds,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))]
        self.get_logger().info(
            f'{self.robot_id}: {config.num_particles} particles, resampling={config.resampling}, '
            f'fusion={"on (" + config.external_estimate_mode + ")" if self.fusion_enabled else "off"}'
            f'{", synchronous" if self.wait_for_fusion else ""}'
            f'{", start unknown (frame " + self.map_frame + ")" if self.start_unknown else ""}')
        return SUCCESS

    def on_activate(self, state):
        result = super().on_activate(state)
        self.process()
        return result

    def on_deactivate(self, state):
        self.awaiting_fused_step = self.awaiting_since = None
        return super().on_deactivate(state)

    def on_cleanup(self, state):
        for subscription in self.subscriptions_made:
            self.destroy_subscription(subscription)
        for timer in self.timers_made:
            self.destroy_timer(timer)
        for publisher in [self.pose_pub, self.path_pub, self.particles_pub, self.map_pub,
                          self.markers_pub, self.status_pub, self.tf_pub, self.estimates_pub]:
            if publisher is not None:
                self.destroy_lifecycle_publisher(publisher)
        self.subscriptions_made, self.timers_made = [], []
        self.loop = None
        return SUCCESS

    def on_shutdown(self, state):
        if self.loop is not None:
            self.on_cleanup(state)
        return super().on_shutdown(state)

    # ----------------------------------------------------------------- inputs
    @property
    def slam(self):
        """The robot's FastSlam filter (None before the first odometry, or unconfigured)."""
        return None if self.loop is None else self.loop.slam

    @property
    def rejections(self):
        return self.loop.rejections

    def reject(self, reason, detail):
        self.loop.reject(reason, detail)

    def log_rejection(self, reason, detail):
        if self.rejection_log.ready():
            self.get_logger().warning(f'rejected input ({reason}): {detail} '
                                      f'({self.rejections.total()} rejected so far)')

    def ahead_of_clock(self, stamp):
        """True for a stamp [s] beyond max_stamp_lead_s of the node clock.

        A simulated clock reads 0 until its first /clock message (a subscription not matched
        yet): meanwhile the newest accepted odometry tells the time, so that an input stamped
        far ahead is not taken as the present (nothing is checked before the first sample).
        """
        now_ns = self.get_clock().now().nanoseconds
        now = now_ns * 1e-9 if now_ns > 0 else self.loop.odometry.latest_stamp
        return now is not None and stamp > now + self.max_stamp_lead_s

    def inactive(self):
        """True (and the input counted as ignored) while the node is not active."""
        if not self.active:
            self.ignored_inactive += 1
        return not self.active

    def on_odometry(self, data):
        """An odometry sample, as serialised bytes (conversions.odometry_sample)."""
        if self.inactive():
            return
        try:
            msg, stamp, pose = conversions.odometry_sample(data)
        except ValueError as error:
            self.reject('odometry_malformed', error)
            return
        if msg.child_frame_id != self.base_frame or msg.frame_id != self.odom_frame:
            self.reject('odometry_wrong_frame', f'frame {msg.frame_id!r}, child frame '
                        f'{msg.child_frame_id!r}')
            return
        if not conversions.is_unit_quaternion(msg.orientation):
            self.reject('odometry_orientation_invalid', f'{msg.orientation}')
            return
        if self.ahead_of_clock(stamp):
            self.reject('odometry_stamp_in_future', f'stamp {stamp}')
            return
        if not self.loop.add_odometry(stamp, pose):
            return
        self.latest_odometry_time = Time(sec=msg.sec, nanosec=msg.nanosec)
        self.process()

    def on_observations(self, msg):
        """Queue an observation set; one for another robot or frame, or out of order, is
        dropped whole (its entries are screened one by one when its step runs)."""
        if self.inactive():
            return
        stamp = conversions.stamp_to_seconds(msg.header.stamp)
        # The rule the bag player applies to a recorded run too (fastslam_util).
        rejection = observation_set_rejection(
            msg.robot_id, msg.header.frame_id, stamp, msg.step, robot=self.robot_id,
            base_frame=self.base_frame, last_stamp_s=self.loop.last_observation_stamp,
            last_step=self.loop.last_step, pending_steps=self.loop.pending_steps(),
            stamp_in_future=self.ahead_of_clock(stamp))
        if rejection is not None:
            self.reject(*rejection)
        else:
            try:
                observations = conversions.observations_from_message(msg)
            except InvalidInputError as error:
                self.reject(error.reason, error)
                return
            self.loop.queue_observations(stamp, msg.step, observations, msg.header.stamp)
            self.process()

    def on_fused(self, msg):
        """Apply a fused map; one with any invalid entry, or an older step, is dropped whole."""
        if self.inactive():
            return
        if msg.header.frame_id != self.map_frame:
            self.reject('fused_wrong_frame', f'frame {msg.header.frame_id!r}')
            return
        if not self.loop.apply_fused_map(msg.step, list(conversions.external_estimates(msg))):
            return
        self.broker_silent = False
        while self.unanswered and self.unanswered[0][0] <= msg.step:
            _, sent_at = self.unanswered.popleft()
            self.answered_round_trip_ms = max(self.answered_round_trip_ms,
                                              1e3 * (time.monotonic() - sent_at))
        if self.awaiting_fused_step is not None and msg.step >= self.awaiting_fused_step:
            self.round_trip_ms = 1e3 * (time.monotonic() - self.estimates_sent_at)
            self.finish_step()

    # ------------------------------------------------------------- processing
    def should_wait_for_broker(self):
        """Synchronous runs hold each step for the broker unless it has gone silent."""
        return self.wait_for_fusion and not self.broker_silent

    def broker_matched(self):
        return (self.estimates_pub.get_subscription_count() > 0
                and self.fused_sub.get_publisher_count() > 0)

    def output_publishers(self):
        return [self.pose_pub, self.path_pub, self.particles_pub, self.map_pub,
                self.markers_pub, self.status_pub] + [self.estimates_pub] * self.fusion_enabled

    def check_outputs_matched(self):
        """True once every output has its required subscribers (checked until it holds).

        A subscriber that has discovered this node's writers may not yet be known to them:
        what is published in between is not delivered to it, so the wait is on this side.
        """
        if not self.outputs_matched:
            self.outputs_matched = all(
                publisher.get_subscription_count() >= self.required_output_subscribers
                for publisher in self.output_publishers())
            if not self.outputs_matched:
                self.get_logger().info(
                    f'waiting for {self.required_output_subscribers} subscriber(s) on every '
                    'output before the first step', throttle_duration_sec=LOG_THROTTLE_S)
        return self.outputs_matched

    def process(self):
        """Run the filter over every observation set the odometry now reaches."""
        while (self.active and self.slam is not None and self.awaiting_fused_step is None
               and self.check_outputs_matched()):
            ready = self.loop.next_ready()
            if ready is not None:
                if self.should_wait_for_broker() and not self.broker_matched():
                    self.awaiting_since = self.awaiting_since or time.monotonic()
                    return  # held until the broker is matched (check_broker_wait)
                self.run_step(ready)
            elif self.loop.predict_ahead():
                self.publish_pose(self.latest_odometry_time)
            else:
                return

    def run_step(self, ready):
        outcome = self.loop.run_step(ready)
        self.last_observation_time = outcome.header_stamp
        result = self.last_result = outcome.result
        if result.ungated_landmarks:
            self.get_logger().warning(
                f'step {outcome.step}: took {len(result.ungated_landmarks)} observation(s) '
                f'beyond the gate (landmarks {list(result.ungated_landmarks)}) after '
                f'{self.config.outlier_gate_recovery} in a row were left out',
                throttle_duration_sec=LOG_THROTTLE_S)
        self.degenerate_recoveries += int(result.degenerate_weights_recovered)
        self.publish_step(outcome)
        self.round_trip_ms = 0.0
        if self.should_wait_for_broker():
            self.awaiting_fused_step, self.awaiting_since = outcome.step, time.monotonic()
        else:
            self.finish_step()

    def check_holds(self):
        if not self.outputs_matched:
            self.process()  # (returns at once before the first odometry)
        self.check_broker_wait()

    def check_broker_wait(self):
        if self.awaiting_since is None:
            return
        if time.monotonic() - self.awaiting_since < self.fusion_wait_timeout_s:
            if self.awaiting_fused_step is None:
                self.process()  # held for matching: maybe the broker is matched now
            return
        self.broker_wait_timeouts += 1
        self.broker_silent = True
        self.get_logger().warning(
            f'no answer from the broker within {self.fusion_wait_timeout_s} s: going on alone '
            'until it speaks again', throttle_duration_sec=LOG_THROTTLE_S)
        if self.awaiting_fused_step is not None:
            self.finish_step()
        else:
            self.awaiting_since = None
            self.process()

    def finish_step(self):
        self.awaiting_fused_step = self.awaiting_since = None
        self.steps_processed += 1
        self.publish_status()
        self.process()

    # ---------------------------------------------------------------- outputs
    def header(self, stamp):
        """A map-frame header with ``stamp``, an input's header stamp carried over exactly."""
        return Header(stamp=stamp, frame_id=self.map_frame)

    def publish_pose(self, stamp):
        """The pose estimate and, with publish_tf, map -> odom at ``stamp`` (the filter's
        time, to which the odometry track's cursor was moved)."""
        mean, covariance = self.slam.pose_estimate()
        self.pose_pub.publish(conversions.pose_with_covariance_message(mean, covariance,
                                                                      self.header(stamp)))
        if self.tf_pub is not None:
            correction = odometry_correction(mean, self.loop.odometry.cursor_pose)
            self.tf_pub.publish(tf_message([transform_message(
                self.map_frame, self.odom_frame, stamp, correction)]))
        return mean

    def publish_step(self, outcome):
        stamp, step = outcome.header_stamp, outcome.step
        header = self.header(stamp)
        if self.estimates_pub is not None:
            # First: the broker's answer is what a synchronous step waits for, and it
            # fuses while this robot publishes the rest.
            self.estimates_msg = conversions.landmark_estimates_message(
                self.loop.reported_estimates(outcome), header, self.robot_id, step,
                (self.robot_id,), self.estimates_msg)
            self.estimates_pub.publish(self.estimates_msg)
            self.estimates_sent_at = time.monotonic()
            if not self.wait_for_fusion:
                self.unanswered.append((step, self.estimates_sent_at))
        mean = self.publish_pose(stamp)
        self.path.stamp = (stamp.sec, stamp.nanosec)
        conversions.append_path_pose(self.path, mean, stamp)
        estimates = self.slam.landmark_estimates()
        hold = self.required_output_subscribers > 0
        self.map_msg = conversions.landmark_estimates_message(
            estimates, header, self.robot_id, step, (self.robot_id,), self.map_msg)
        publish_latest(self.map_pub, self.map_msg, hold)
        if self.steps_processed % self.visualization_every == 0:
            publish_latest(self.path_pub, self.path.data(), hold)
            # Built only for a subscriber: a stream, unlike the latest-state path and
            # markers, which a viewer joining later gets.
            if self.particles_pub.get_subscription_count() > 0:
                self.particles_msg = conversions.particle_cloud_message(
                    self.slam.poses, header, self.particles_msg)
                self.particles_pub.publish(self.particles_msg)
            self.markers_msg = conversions.landmark_markers(estimates, header,
                                                            msg=self.markers_msg)
            publish_latest(self.markers_pub, self.markers_msg, hold)

    def publish_status(self):
        result = self.last_result
        if self.fusion_enabled and not self.wait_for_fusion:
            self.round_trip_ms, self.answered_round_trip_ms = self.answered_round_trip_ms, 0.0
        reasons = sorted(self.rejections)
        self.status_pub.publish(RobotStatus(
            header=self.header(self.last_observation_time),
            robot_id=self.robot_id, step=self.loop.last_step, steps_processed=self.steps_processed,
            particles=self.config.num_particles,
            effective_sample_size=float(result.effective_sample_size),
            resampled=bool(result.resampled), landmarks_mapped=self.slam.num_landmarks,
            fused_estimates_applied=self.loop.fused_applied,
            degenerate_weight_recoveries=self.degenerate_recoveries,
            broker_wait_timeouts=self.broker_wait_timeouts, fusion_round_trip_ms=self.round_trip_ms,
            observation_noise_factor=self.slam.noise_scales[0],
            motion_noise_factor=self.slam.noise_scales[1],
            rejected_reasons=reasons, rejected_counts=[self.rejections[r] for r in reasons]))


    def health(self):
        """This robot's health for /diagnostics, over the period since the last report.

        ERROR: the broker is silent while the robot should wait for it (it goes on alone),
        observation sets overflowed the queue (no odometry reaches them), or at least
        ERROR_STEPS_BEHIND sets wait for odometry. WARN: no odometry yet, the first step is
        held for subscribers, inputs (messages or entries) were rejected (by reason), steps
        went on without the broker's answer, the weights were reset, or at least
        WARN_STEPS_BEHIND sets wait.
        """
        health = Health()
        health.value('lifecycle state', self.state_label)
        health.value('inputs ignored while not active', self.ignored_inactive)
        if self.loop is None:
            health.warn(f'{self.state_label}: not configured')
            return health, self.state_label
        if not self.active:
            health.warn(f'{self.state_label}: configured, not active (inputs ignored)')
        rejected = self.rejections - self.reported_rejections
        self.reported_rejections = collections.Counter(self.rejections)
        timeouts = self.broker_wait_timeouts - self.reported_timeouts
        recoveries = self.degenerate_recoveries - self.reported_recoveries
        self.reported_timeouts = self.broker_wait_timeouts
        self.reported_recoveries = self.degenerate_recoveries
        behind = len(self.loop.pending)
        if self.slam is None:
            health.warn('waiting for the first odometry')
        elif not self.outputs_matched:
            health.warn('holding the first step until every output has '
                        f'{self.required_output_subscribers} subscriber(s)')
        if self.wait_for_fusion and self.broker_silent:
            health.error('the broker is silent: going on alone')
        if rejected.get('observation_queue_overflow'):
            health.error('observations overflow the queue: no odometry reaches them')
        health.at_least(behind, WARN_STEPS_BEHIND, ERROR_STEPS_BEHIND,
                        'steps behind (observation sets waiting for odometry)')
        if rejected:
            health.warn(f'rejected {rejected.total()} input(s): {counts_text(rejected)}')
        if timeouts:
            health.warn(f'{timeouts} step(s) without the broker\'s answer')
        if recoveries:
            health.warn(f'weights reset to uniform {recoveries} time(s)')
        result = self.last_result
        for key, value in (
                ('step', self.loop.last_step if self.loop.last_step is not None else ''),
                ('start', 'unknown' if self.start_unknown else 'known'),
                ('map frame', self.map_frame),
                ('steps processed', self.steps_processed), ('steps behind', behind),
                ('particles', self.config.num_particles),
                ('effective sample size', float(result.effective_sample_size) if result else ''),
                ('landmarks mapped', self.slam.num_landmarks if self.slam else 0),
                ('fused estimates applied', self.loop.fused_applied),
                ('fusion round trip [ms]', float(self.round_trip_ms)),
                ('broker wait timeouts', self.broker_wait_timeouts),
                ('observation noise factor', self.slam.noise_scales[0] if self.slam else 1.0),
                ('motion noise factor', self.slam.noise_scales[1] if self.slam else 1.0),
                ('motion noise factor in the covariance',
                 self.slam.error_motion_scale if self.slam else 1.0),
                ('degenerate weight recoveries', self.degenerate_recoveries),
                ('rejected', self.rejections.total())):
            health.value(key, value)
        if self.loop.noise is not None:
            learned = self.loop.noise.estimate
            health.value('noise pairs learned from', learned.pairs)
            for what, estimate, error in (
                    ('observation', learned.observation_estimate, learned.observation_error),
                    ('motion', learned.motion_estimate, learned.motion_error)):
                health.value(f'{what} noise factor estimate', f'{estimate:.3g} +- {error:.2g}')
        if self.loop.refused_fused:
            health.value('fused landmarks refused (last map)', ', '.join(
                f'{landmark} ({statistic:.1f})'
                for landmark, statistic in sorted(self.loop.refused_fused.items())))
        for reason, count in sorted(self.rejections.items()):
            health.value(f'rejected {reason}', count)
        for reason, count in sorted(rejected.items()):
            health.value(f'rejected {reason} (last period)', count)
        return health, (f'step {self.loop.last_step}' if self.loop.last_step is not None
                        else 'no step yet')


def main(args=None):
    return run_node(FastSlamNode, args, prog='fastslam_node', description=__doc__,
                    epilog='Parameters: see config/fastslam_robot.yaml of this package.',
                    expected_errors=(ConfigError,))


if __name__ == '__main__':
    sys.exit(main())
