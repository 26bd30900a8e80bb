"""Landmark broker node: fuses the robots' landmark estimates and sends the fused map back.

    ros2 run landmark_broker landmark_broker --ros-args -p strategy:=covariance_intersection

Topics (any can be remapped with -r; QoS in docs/nodes.md):
  in   /fleet/landmark_estimates (fastslam_msgs/LandmarkEstimateArray, one per robot step,
       source = robot)
  out  /fleet/fused_landmarks (fastslam_msgs/LandmarkEstimateArray, reliable, transient local,
       the latest only: the whole current fused map, so a robot or viewer that joins late or
       restarts gets it at once), ~/status (fastslam_msgs/BrokerStatus), /diagnostics
       (diagnostic_msgs/DiagnosticArray, once a second)
  with unknown_start_robots, also: /<robot>/fused_landmarks for each of them (the fused map
       in its own frame <robot>/map; empty until it is aligned; as /fleet/fused_landmarks),
       ~/alignment (fastslam_msgs/FrameAlignmentArray, transient local, the latest: every
       robot's alignment), /tf (tf2_msgs/TFMessage: <fleet frame> -> <robot>/map for every
       aligned robot), and each robot's alignment in /diagnostics

The fleet frame is the fleet robot's: map_frame (the frame of the known starts) when its
start is known, else fleet_frame, in which /fleet/fused_landmarks is then sent.
"""
import collections
import sys
import time

import numpy as np

from fastslam_msgs.msg import BrokerStatus, FrameAlignmentArray, LandmarkEstimateArray
from fastslam_util.diagnostics import DiagnosticsPublisher, Health, counts_text
from fastslam_util.errors import ConfigError
from fastslam_util.lifecycle import FAILURE, SUCCESS, ManagedNode
from fastslam_util.node import LOG_THROTTLE_S, Throttle, run_node
from fastslam_util.parameters import StringList, declare_parameters, descriptor
from fastslam_util.qos import LATEST_QOS, publish_latest, reliable_keep_last
from fastslam_util.tf import TF_TOPIC, own_map_frame, tf_message, tf_qos, transform_message
from rclpy.clock import Clock, ClockType
from rclpy.subscription import Subscription
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from . import conversions
from .core import FUSION_STRATEGIES, BrokerConfig, LandmarkBroker

# History depths (why they matter: fastslam_util.qos): a few seconds of steps.
STREAM_QOS = reliable_keep_last(1000)
TF_QOS = tf_qos(1000)
# The robots' reports as read: deep, so that a flood of bad reports cannot push valid ones
# out of the reader's history while the node is behind.
INPUT_QOS = reliable_keep_last(10000)
# The fused map, sent every step, is latest state: LATEST_QOS, transient local with the latest
# map only (a robot that restarts, a viewer that joins late get the current map, not the
# first; with a recorder, each is held until acknowledged: fastslam_util.qos.publish_latest).
ESTIMATES_TOPIC = '/fleet/landmark_estimates'
FUSED_TOPIC = '/fleet/fused_landmarks'
# A robot whose start is unknown gets the fused map in its own frame, on a topic of its own.
OWN_FUSED_TOPIC = '/{robot}/fused_landmarks'
# Health (/diagnostics): WARN from this many steps reported but not fused, ERROR from
# ERROR_STEPS_BEHIND.
WARN_STEPS_BEHIND = 10
ERROR_STEPS_BEHIND = 100
DEFAULTS = BrokerConfig()


PARAMETERS = [
    ('strategy', DEFAULTS.strategy,
     descriptor(f'Fusion strategy: {", ".join(FUSION_STRATEGIES)}')),
    ('staleness_timeout_s', DEFAULTS.staleness_timeout_s, descriptor(
        'Estimates stamped older than this [s] are rejected; robots silent this long are '
        'stale and left out of fusion', float_range=(0.0, 1e6))),
    ('allowed_robots', StringList(), descriptor(
        'Robot ids accepted (and, in synchronous mode, waited for); empty: any robot')),
    ('synchronous', False, descriptor(
        'Fuse a step once every expected robot has reported it (deterministic runs)')),
    ('sync_wait_timeout_s', 1.0, descriptor(
        'Synchronous mode: wall time to wait for missing robots before fusing without them',
        float_range=(0.0, 3600.0))),
    ('publish_period_s', 0.1, descriptor(
        'Free-running mode: period [s] of fusing and publishing', float_range=(0.001, 3600.0))),
    ('consistency_gate_probability', DEFAULTS.consistency_gate_probability, descriptor(
        'Hold back from fusion a robot\'s estimate of a landmark that disagrees with the '
        'others\' beyond this chi-square quantile, and quarantine a robot that disagrees with '
        'the robots it meets until it agrees again; 0 tests nothing',
        float_range=(0.0, 0.999999))),
    ('disagreement_cusum_limit', DEFAULTS.disagreement_cusum_limit, descriptor(
        'Distrust (fuse none of the estimates of) a robot whose evidence of disagreeing with '
        'the other robots over time, the CUSUM of its tests, passes this, until the evidence '
        'is gone; 0 tests nothing; not with strategy mean', float_range=(0.0, 1e9))),
    ('map_frame', 'map', descriptor('World frame of the estimates (of robots whose start is '
                                    'known)')),
    ('unknown_start_robots', StringList(), descriptor(
        'Robots whose start is unknown: each reports in its own frame <robot>/map, is aligned '
        'into the fleet frame from the landmarks it shares with the fleet map, and gets the '
        'fused map in its frame on /<robot>/fused_landmarks, empty until aligned (it runs as '
        'alone); empty: every robot in map_frame')),
    ('fleet_robot', DEFAULTS.fleet_robot, descriptor(
        'With unknown_start_robots: the robot whose frame is the fleet frame; empty: the first '
        'of allowed_robots whose start is known, else the first')),
    ('fleet_frame', 'fleet', descriptor(
        'Name of the fleet frame when the fleet robot\'s start is unknown (when it is known, '
        'the fleet frame is map_frame): parent of every aligned robot\'s <robot>/map on /tf')),
    ('required_output_subscribers', 0, descriptor(
        'Subscribe to the robots only once every output (fused maps, status, alignment, '
        'diagnostics) has this many matched subscribers (1: a recorder that must see every '
        'fusion); 0: at once',
        integer_range=(0, 100))),
]


class LandmarkBrokerNode(ManagedNode):
    """Wires a :class:`LandmarkBroker` to the robots' reports and the fused map topic.

    A managed node (fastslam_util.lifecycle): ``configure`` reads the parameters and builds
    the broker and its topics, ``activate`` starts fusing, ``deactivate`` pauses (reports
    are ignored), ``cleanup`` forgets every robot.
    """

    def __init__(self):
        super().__init__('landmark_broker')
        declare_parameters(self, PARAMETERS, read_only=False)
        self.broker = None  # built at configure
        self.entities = []  # subscriptions and timers made at configure
        self.ignored_inactive = 0  # reports that came while the node was not active
        self.diagnostics = DiagnosticsPublisher(self, 'fusion', self.get_name(), self.health,
                                                more=self.alignment_health)

    def on_configure(self, state):
        def value(name):
            return self.get_parameter(name).value

        def names(parameter):
            return tuple(r.strip() for r in value(parameter) if r.strip())

        allowed, unknown = names('allowed_robots'), names('unknown_start_robots')
        try:
            config = BrokerConfig(
                strategy=value('strategy'), staleness_timeout_s=value('staleness_timeout_s'),
                allowed_robots=allowed,
                consistency_gate_probability=value('consistency_gate_probability'),
                disagreement_cusum_limit=value('disagreement_cusum_limit'),
                unknown_start_robots=unknown, fleet_robot=value('fleet_robot')).validate()
            self.broker = LandmarkBroker(config)
            self.set_frames(config, value('map_frame'), value('fleet_frame'))
        except ConfigError as error:
            self.get_logger().error(f'configure: {error}')
            self.broker = None
            return FAILURE
        self.strategy = value('strategy')
        self.synchronous = value('synchronous')
        self.sync_wait_timeout_s = value('sync_wait_timeout_s')
        self.newest_step = None       # newest step any robot reported
        self.newest_stamp = None      # its header stamp (the fused map carries it exactly)
        self.fused_step = None        # step of the last publication (synchronous mode)
        self.fused_stamp = None
        self.waiting_since = None     # wall time the oldest step not fused started waiting
        self.absent_robots = set()    # missed a synchronous step; not waited for until heard
        self.changed = False          # free-running: reports since the last publication
        self.estimates_received = 0
        self.rejection_log = Throttle()
        self.fusions = 0
        self.fused_count = 0
        self.round_trip_ms = 0.0      # first report of the last fused step to its fused map
        self.sync_timeouts = 0        # synchronous steps fused without every robot
        self.reported_rejections = collections.Counter()  # as of the last health report
        self.reported_sync_timeouts = 0
        self.reported_alignment = None  # each robot's alignment status as last reported

        self.fused_pub = self.create_lifecycle_publisher(LandmarkEstimateArray, FUSED_TOPIC,
                                                         LATEST_QOS)
        self.status_pub = self.create_lifecycle_publisher(BrokerStatus, '~/status', STREAM_QOS)
        # With unknown starts: each such robot's fused map in its frame, the alignment, /tf.
        self.own_fused_pubs = {robot: self.create_lifecycle_publisher(
            LandmarkEstimateArray, OWN_FUSED_TOPIC.format(robot=robot), LATEST_QOS)
            for robot in unknown}
        self.alignment_pub = self.tf_pub = None
        if unknown:
            self.alignment_pub = self.create_lifecycle_publisher(
                FrameAlignmentArray, '~/alignment', LATEST_QOS)
            self.tf_pub = self.create_lifecycle_publisher(TFMessage, TF_TOPIC, TF_QOS)
        # A subscriber that has discovered these writers may not yet be known to them, and
        # misses what is published in between: robots (synchronous ones wait for this
        # subscription) are heard only once the outputs are matched on this side.
        self.required_output_subscribers = value('required_output_subscribers')
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.matching_timer = self.create_timer(0.02, self.subscribe_when_outputs_matched,
                                                clock=steady)
        self.entities = [self.matching_timer]
        if self.synchronous:
            # Wall-time timeouts need a steady clock: simulated time stands still while waiting.
            self.entities.append(self.create_timer(0.05, self.check_sync_wait, clock=steady))
        else:
            self.entities.append(self.create_timer(value('publish_period_s'),
                                                   self.publish_if_changed))
        self.entities.append(self.create_timer(1.0, self.publish_status))
        self.get_logger().info(
            f'strategy={self.strategy}, {"synchronous" if self.synchronous else "free-running"}, '
            f'robots={",".join(allowed) or "any"}'
            + (f', unknown starts: {",".join(unknown)}, fleet frame {self.fleet_frame} '
               f'({self.fleet_robot}\'s)' if unknown else ''))
        return SUCCESS

    def set_frames(self, config, map_frame, fleet_frame):
        """The fleet robot, the fleet frame and each robot's frame (module docstring).

        Raises
        ------
        ConfigError
            An empty fleet frame, or one named as a robot's frame.
        """
        self.map_frame = map_frame
        self.unknown = config.unknown_start_robots
        self.fleet_robot = config.fleet_frame_robot
        if self.fleet_robot in self.unknown:
            self.fleet_frame = fleet_frame
            if not fleet_frame or fleet_frame in {map_frame, *map(own_map_frame, self.unknown)}:
                raise ConfigError('fleet_frame', f'{fleet_frame!r}: empty, or a robot\'s frame')
        else:
            self.fleet_frame = map_frame

    def robot_frame(self, robot):
        """The frame a robot reports in: its own with an unknown start, else map_frame."""
        return own_map_frame(robot) if robot in self.unknown else self.map_frame

    def on_activate(self, state):
        result = super().on_activate(state)
        self.subscribe_when_outputs_matched()
        return result

    def on_cleanup(self, state):
        for entity in self.entities:
            if isinstance(entity, Subscription):
                self.destroy_subscription(entity)
            else:
                self.destroy_timer(entity)
        for publisher in (self.fused_pub, self.status_pub, *self.own_fused_pubs.values(),
                          self.alignment_pub, self.tf_pub):
            if publisher is not None:
                self.destroy_lifecycle_publisher(publisher)
        self.entities, self.broker = [], None
        return SUCCESS

    def on_shutdown(self, state):
        if self.broker is not None:
            self.on_cleanup(state)
        return super().on_shutdown(state)

    def subscribe_when_outputs_matched(self):
        if not self.active or self.matching_timer not in self.entities:
            return  # listening already, or not yet active
        outputs = [publisher for publisher in (
            self.fused_pub, self.status_pub, *self.own_fused_pubs.values(), self.alignment_pub,
            self.tf_pub, self.diagnostics.publisher) if publisher is not None]
        if min(publisher.get_subscription_count()
               for publisher in outputs) < self.required_output_subscribers:
            self.get_logger().info(
                f'waiting for {self.required_output_subscribers} subscriber(s) on every '
                'output (fused maps, status, diagnostics) before listening to the robots',
                throttle_duration_sec=LOG_THROTTLE_S)
            return
        self.entities.remove(self.matching_timer)
        self.destroy_timer(self.matching_timer)
        self.entities.append(self.create_subscription(
            LandmarkEstimateArray, ESTIMATES_TOPIC, self.on_estimates, INPUT_QOS))

    def now_s(self, report_stamp_s=None):
        """The current time [s]: simulated time once its first /clock message has come.

        Before that (a broker whose clock subscription is not matched yet, or one restarted
        mid-run) it reads 0, which would make every report look far in the future and every
        robot stale. Then the newest accepted report tells the time, and only before any
        report the one at hand: a report's own stamp judged against itself is never in the
        future, and one stamped far ahead would mark every robot stale and be accepted.
        """
        now = self.get_clock().now().nanoseconds * 1e-9
        if now > 0.0:
            return now
        if self.newest_stamp is not None:
            return conversions.stamp_to_seconds(self.newest_stamp)
        return report_stamp_s if report_stamp_s is not None else 0.0

    def on_estimates(self, msg):
        if not self.active:
            self.ignored_inactive += 1
            return
        stamp = conversions.stamp_to_seconds(msg.header.stamp)
        result = self.broker.receive(msg.source, msg.step, stamp, self.now_s(stamp),
                                     *conversions.estimate_arrays(msg))
        if result.rejected_reasons and self.rejection_log.ready():
            self.get_logger().warning(
                f'rejected from {msg.source!r} step {msg.step}: '
                f'{", ".join(sorted(set(result.rejected_reasons)))} '
                f'({sum(self.broker.rejection_counts.values())} rejected so far)')
        if not result.message_accepted:
            return
        self.estimates_received += result.accepted
        self.absent_robots.discard(msg.source)
        if self.newest_step is None or msg.step > self.newest_step:
            # The wait is timed from the oldest step not yet fused: robots that go on alone
            # report new steps faster than the timeout, and one robot never heard would
            # otherwise hold every step.
            if self.newest_step is None or self.newest_step == self.fused_step:
                self.waiting_since = time.monotonic()
            self.newest_step, self.newest_stamp = msg.step, msg.header.stamp
        self.changed = True
        if self.synchronous:
            self.answer_report(msg.step, msg.header.stamp)

    # -------------------------------------------------------- synchronous mode
    def missing_robots(self, step):
        return self.broker.pending_robots(step, self.now_s()) - self.absent_robots

    def answer_report(self, step, stamp):
        """Fuse ``step`` once every robot waited for has reported it; answer a late report.

        Robots that went on without the broker (an outage, a restart) can be a step apart:
        those behind wait for the answer to their step while the newest one is incomplete.
        A robot reporting a step already fused without it waits for a map sent after its
        report: the current one goes out again.
        """
        if self.fused_step is not None and step <= self.fused_step:
            self.publish_fused(self.fused_step, self.fused_stamp)
        elif not self.missing_robots(step):
            self.publish_fused(step, stamp)

    def check_sync_wait(self):
        if not self.active or self.newest_step is None or self.newest_step == self.fused_step:
            return
        if time.monotonic() - self.waiting_since < self.sync_wait_timeout_s:
            return
        missing = self.missing_robots(self.newest_step)
        self.get_logger().warning(
            f'step {self.newest_step}: no report from {", ".join(sorted(missing))} within '
            f'{self.sync_wait_timeout_s} s: fusing without them until they report again')
        self.absent_robots |= missing
        self.sync_timeouts += 1
        self.publish_fused(self.newest_step, self.newest_stamp)

    # ------------------------------------------------------ free-running mode
    def publish_if_changed(self):
        if self.active and self.changed:
            self.publish_fused(self.newest_step, self.newest_stamp)

    # ---------------------------------------------------------------- outputs
    def publish_fused(self, step, stamp):
        fused = self.broker.fuse(self.now_s())
        hold = self.required_output_subscribers > 0
        # Robots of unknown start first: each waits for its own copy (synchronous runs).
        for robot, publisher in self.own_fused_pubs.items():
            publish_latest(publisher, conversions.fused_map_message(
                self.broker.fused_map_for(robot, fused),
                Header(frame_id=self.robot_frame(robot), stamp=stamp), self.get_name(), step),
                hold)
        publish_latest(self.fused_pub, conversions.fused_map_message(
            fused, Header(frame_id=self.fleet_frame, stamp=stamp), self.get_name(), step), hold)
        if self.unknown:
            self.publish_alignment(step, stamp, hold)
        if self.waiting_since is not None and (self.fused_step is None or step > self.fused_step):
            self.round_trip_ms = 1e3 * (time.monotonic() - self.waiting_since)
        self.fused_step, self.fused_stamp, self.changed = step, stamp, False
        self.fusions += 1
        self.fused_count = len(fused)
        self.publish_status()

    def publish_alignment(self, step, stamp, hold):
        """Every robot's alignment on ~/alignment, and fleet -> <robot>/map on /tf for the
        aligned ones (not for robots whose frame is the fleet frame's name itself)."""
        states = self.broker.alignment_states
        frames = {robot: self.robot_frame(robot) for robot in states}
        transforms = [transform_message(self.fleet_frame, frames[robot], stamp,
                                        conversions.transform_pose(state.transform))
                      for robot, state in states.items()
                      if state.status == 'aligned' and frames[robot] != self.fleet_frame]
        if transforms:
            self.tf_pub.publish(tf_message(transforms))
        publish_latest(self.alignment_pub, conversions.alignment_message(
            states, frames, Header(frame_id=self.fleet_frame, stamp=stamp), self.fleet_robot,
            step), hold)
        statuses = {robot: state.status for robot, state in states.items()}
        if statuses != self.reported_alignment:  # told at once, not at the next report
            self.reported_alignment = statuses
            self.diagnostics.publish_more()

    def publish_status(self):
        if not self.active:
            return
        now = self.now_s()
        rejections = self.broker.rejection_counts
        reasons = sorted(rejections)
        header = Header(frame_id=self.fleet_frame, stamp=self.get_clock().now().to_msg())
        self.status_pub.publish(BrokerStatus(
            header=header, step=self.fused_step or 0, strategy=self.strategy,
            live_robots=sorted(self.broker.live_robots(now)),
            stale_robots=sorted(self.broker.stale_robots(now)),
            fused_landmarks=self.fused_count, estimates_received=self.estimates_received,
            fusions=self.fusions, quarantined_robots=sorted(self.broker.quarantined),
            estimates_held_back=self.broker.consistency_counts.get('held_back', 0),
            rejected_reasons=reasons,
            rejected_counts=[rejections[r] for r in reasons]))


    def health(self):
        """The broker's health for /diagnostics, over the period since the last report.

        ERROR: robots were heard but every one is stale now, or at least ERROR_STEPS_BEHIND
        steps were reported but not fused. WARN: no robot heard yet, some robots are stale,
        reports were rejected (by reason), synchronous steps were fused without a robot
        that did not report in time, or at least WARN_STEPS_BEHIND steps are behind.
        """
        health = Health()
        health.value('lifecycle state', self.state_label)
        health.value('reports ignored while not active', self.ignored_inactive)
        if self.broker is None:
            health.warn(f'{self.state_label}: not configured')
            return health, self.state_label
        if not self.active:
            health.warn(f'{self.state_label}: configured, not active (reports ignored)')
        now = self.now_s()
        live, stale = sorted(self.broker.live_robots(now)), sorted(self.broker.stale_robots(now))
        rejections = collections.Counter(self.broker.rejection_counts)
        rejected = rejections - self.reported_rejections
        self.reported_rejections = rejections
        timeouts = self.sync_timeouts - self.reported_sync_timeouts
        self.reported_sync_timeouts = self.sync_timeouts
        behind = (0 if self.newest_step is None
                  else self.newest_step - (self.fused_step if self.fused_step is not None else -1))
        if not live and not stale:
            health.warn('no robot heard yet')
        elif not live:
            health.error(f'every robot is stale: {", ".join(stale)}')
        elif stale:
            health.warn(f'stale robots (left out of fusion): {", ".join(stale)}')
        health.at_least(behind, WARN_STEPS_BEHIND, ERROR_STEPS_BEHIND,
                        'steps behind (reported, not fused)')
        if rejected:
            health.warn(f'rejected {rejected.total()} estimate(s): {counts_text(rejected)}')
        if timeouts:
            health.warn(f'{timeouts} step(s) fused without a robot that did not report in time')
        quarantined = sorted(self.broker.quarantined)
        if quarantined:
            health.warn(f'quarantined (disagree with the robots they meet, not fused): '
                        f'{", ".join(quarantined)}')
        distrusted = self.broker.distrusted
        if distrusted:
            health.warn('distrusted (disagree with the others over time, not fused): '
                        + ', '.join(f'{robot} (evidence {evidence:.1f})'
                                    for robot, evidence in distrusted.items()))
        held = self.broker.held_back
        if held:
            health.warn('estimates held back (disagree with the others\'): ' + '; '.join(
                f'{robot} landmarks {", ".join(map(str, sorted(landmarks)))}'
                for robot, landmarks in sorted(held.items())))
            for robot, landmarks in sorted(held.items()):
                health.value(f'held back {robot}', ', '.join(
                    f'{landmark} ({statistic:.1f})'
                    for landmark, statistic in sorted(landmarks.items())))
        for key, value in (
                ('step', self.fused_step if self.fused_step is not None else ''),
                ('newest step reported', self.newest_step if self.newest_step is not None else ''),
                ('steps behind', behind), ('strategy', self.strategy),
                ('live robots', live), ('stale robots', stale),
                ('fused landmarks', self.fused_count),
                ('estimates received', self.estimates_received), ('fusions', self.fusions),
                ('fusion round trip [ms]', float(self.round_trip_ms)),
                ('synchronous wait timeouts', self.sync_timeouts),
                ('quarantined robots', quarantined),
                ('distrusted robots', sorted(distrusted)),
                ('estimates held back', self.broker.consistency_counts.get('held_back', 0)),
                ('rejected', rejections.total())):
            health.value(key, value)
        for reason, count in sorted(rejections.items()):
            health.value(f'rejected {reason}', count)
        for reason, count in sorted(rejected.items()):
            health.value(f'rejected {reason} (last period)', count)
        return health, f'fusing {len(live)} robot(s), step {self.fused_step}'


    def alignment_health(self):
        """Each alignment's health for /diagnostics (the fleet robot's and those of unknown
        start): ``[(task, hardware id, Health, ok message)]``.

        OK: the fleet robot, or aligned (since which step). WARN: not heard yet, waiting (how
        many landmarks it shares with the fleet map, of how many needed), or its last fit was
        refused (why); such a robot runs as alone.
        """
        if self.broker is None or not self.unknown:
            return []
        states = self.broker.alignment_states
        needed = self.broker.config.alignment.min_shared_landmarks
        reports = []
        for robot in sorted({self.fleet_robot, *self.unknown}):
            health, state, ok = Health(), states.get(robot), ''
            health.value('frame', self.robot_frame(robot))
            if state is None:
                health.warn('not heard yet: runs alone')
            elif robot == self.fleet_robot:
                ok = f'the fleet frame ({self.fleet_frame})'
            elif state.status == 'aligned':
                ok = f'aligned since step {state.aligned_since_step}'
            elif state.status == 'waiting':
                health.warn(f'waiting: {state.shared_count} landmark(s) shared with the fleet '
                            f'map, {needed} needed; runs alone')
            else:
                health.warn(f'rejected ({state.reason}): {state.result.detail}; runs alone')
            if state is not None:
                aligned = state.status == 'aligned'
                pose = conversions.transform_pose(state.transform) if aligned else ('',) * 3
                deviations = (np.sqrt(np.diag(state.covariance))[conversions.POSE_ORDER]
                              if aligned else ('',) * 3)
                for key, item in (
                        ('status', state.status), ('shared landmarks', state.shared_count),
                        ('aligned since step', '' if state.aligned_since_step is None
                         else state.aligned_since_step), ('reason', state.reason or ''),
                        ('x [m]', pose[0]), ('y [m]', pose[1]), ('yaw [rad]', pose[2]),
                        ('x std [m]', deviations[0]), ('y std [m]', deviations[1]),
                        ('yaw std [rad]', deviations[2])):
                    health.value(key, item)
            reports.append((f'alignment of {robot}', robot, health, ok))
        return reports


def main(args=None):
    return run_node(LandmarkBrokerNode, args, prog='landmark_broker', description=__doc__,
                    epilog='Parameters: see config/landmark_broker.yaml of this package.',
                    expected_errors=(ConfigError,))


if __name__ == '__main__':
    sys.exit(main())
