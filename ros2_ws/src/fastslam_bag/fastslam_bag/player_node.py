"""Bag player node: feeds a recorded run's inputs to fresh robots, step by step.

    ros2 run fastslam_bag bag_player --ros-args -p bag:=bags/demo -p "robots:=[robot1, robot2]"

Publishes, from the bag, what the simulator (or a data importer) published: each robot's
odom, landmark_observations and ground_truth, the true map and /clock. The messages are
republished byte for byte, grouped into steps: step k is everything stamped up to the
observations of step k. Each odometry message's transform (its frame -> its child frame)
goes on /tf, one TFMessage a step, as a robot's driver would publish it. Synchronous mode publishes step k + 1 once every robot reported
step k, like the simulator, so a replay with the same parameters reproduces a run exactly.

An observation set that a robot drops whole (from another robot or frame, out of order, a
step not after the last: fastslam_util.observation_rules, the robot's own rule) is not
replayed: it would be a step no robot ever reports. The player skips it, logs what it
skipped by reason, and lists it in its timing file (``skipped_inputs``).
"""
import collections
import sys

from rosgraph_msgs.msg import Clock

from builtin_interfaces.msg import Time
from fastslam_util.conversions import seconds_to_stamp, stamp_to_seconds, yaw_of
from fastslam_util.input_feeder import InputFeeder, run_feeder
from fastslam_util.observation_rules import ObservationSequence
from fastslam_util.parameters import StringList, descriptor
from fastslam_util.tf import transform_message

from .bag_io import BagError, read_raw_messages

PLAYER_PARAMETERS = [
    ('bag', '', descriptor('Bag folder (rosbag2, MCAP) to replay')),
    ('robots', StringList(), descriptor('Robots to replay; empty: all in the bag')),
]
INPUTS = ('odom', 'landmark_observations', 'ground_truth')  # per robot, in publishing order
OBSERVATIONS_TYPE = 'fastslam_msgs/msg/LandmarkObservationArray'


class ReplaySteps:
    """A bag's input messages for some robots, grouped into the steps of the run.

    Attributes
    ----------
    robots : list of str
    truth_map : bytes or None
        Raw ``/landmarks/ground_truth`` message.
    steps : list of (step index, stamp [s], list of (robot, input, raw bytes))
        Step k holds every robot input stamped up to its observations of step k, in
        stamp order (odometry before truth before observations at equal stamps); the last
        step also holds the inputs stamped after it (the tail of a dataset's odometry).
    odometry_transforms : list of list of tuple
        Per step, ``(frame, child frame, (sec, nanosec), (x, y, yaw))`` of its odometry
        messages, in order.
    step_period_s : float
        Median time between steps (for free-running replay at the data's own rate).
    skipped : collections.Counter
        Observation sets left out, by the reason the robots would reject them (a robot's
        body frame is its odometry's child frame: it checks both against it).
    """

    def __init__(self, bag, robots=None):
        inputs = []  # (stamp, order, robot, input, raw, step or None)
        self.truth_map = None
        found = set()
        for topic, msgtype, raw, message in read_raw_messages(bag, decode=lambda topic: (
                topic.count('/') == 2 and topic.rsplit('/', 1)[1] in INPUTS)):
            if topic == '/landmarks/ground_truth':
                self.truth_map = raw
                continue
            parts = topic.split('/')
            if len(parts) != 3 or parts[2] not in INPUTS or message is None:
                continue
            robot, kind = parts[1], parts[2]
            found.add(robot)
            if robots and robot not in robots:
                continue
            step = message.step if msgtype == OBSERVATIONS_TYPE else None
            if kind == 'odom':
                pose = message.pose.pose
                raw = (raw, (message.header.frame_id, message.child_frame_id,
                             (message.header.stamp.sec, message.header.stamp.nanosec),
                             (pose.position.x, pose.position.y, yaw_of(pose.orientation))))
            inputs.append((stamp_to_seconds(message.header.stamp), INPUTS.index(kind), robot,
                           kind, raw, step, message))
        self.robots = list(robots) if robots else sorted(found)
        missing = sorted(set(self.robots) - found)
        if missing:
            raise BagError(bag, f'no inputs of {", ".join(missing)} '
                                f'(robots in the bag: {", ".join(sorted(found)) or "none"})')
        inputs.sort(key=lambda entry: entry[:2])
        inputs = self._without_rejected_observations(inputs)
        self.steps = []
        # A step ends when every robot has published its observations of that step.
        step_stamps = {}
        for stamp, _, _, _, _, step, _ in inputs:
            if step is not None:
                step_stamps[step] = max(stamp, step_stamps.get(step, stamp))
        position = 0
        for step, end in sorted(step_stamps.items()):
            group = []
            while position < len(inputs) and inputs[position][0] <= end:
                _, _, robot, kind, raw, _, _ = inputs[position]
                group.append((robot, kind, raw))
                position += 1
            self.steps.append((step, end, group))
        if self.steps:
            self.steps[-1][2].extend((robot, kind, raw) for _, _, robot, kind, raw, _, _
                                     in inputs[position:])
        self.odometry_transforms = []
        for index, (step, end, group) in enumerate(self.steps):
            self.odometry_transforms.append([raw[1] for _, kind, raw in group if kind == 'odom'])
            self.steps[index] = (step, end, [(robot, kind, raw[0] if kind == 'odom' else raw)
                                             for robot, kind, raw in group])
        stamps = sorted(step_stamps.values())
        gaps = sorted(b - a for a, b in zip(stamps, stamps[1:])) or [1.0]
        self.step_period_s = gaps[len(gaps) // 2] or 1.0

    def _without_rejected_observations(self, inputs):
        """``inputs`` (in stamp order) less the observation sets a robot would reject."""
        base_frames = {}
        for _, _, robot, kind, _, _, message in inputs:
            if kind == 'odom':
                base_frames.setdefault(robot, message.child_frame_id)
        sequences = {robot: ObservationSequence(robot, base_frames.get(robot, f'{robot}/base_link'))
                     for robot in self.robots}
        self.skipped = collections.Counter()
        kept = []
        for entry in inputs:
            stamp, _, robot, kind, _, step, message = entry
            if kind == 'landmark_observations':
                rejection = sequences[robot].take(message.robot_id, message.header.frame_id,
                                                  stamp, step)
                if rejection is not None:
                    self.skipped[rejection[0]] += 1
                    continue
            kept.append(entry)
        return kept


class BagPlayerNode(InputFeeder):
    """Republishes a bag's robot inputs step by step."""

    def __init__(self):
        super().__init__('bag_player', PLAYER_PARAMETERS)
        bag = self.value('bag')
        if not bag:
            raise ValueError('parameter bag is required')
        selection = [r.strip() for r in self.value('robots') if r.strip()]
        self.replay = ReplaySteps(bag, selection)
        self.setup_feeder(self.replay.robots, self.replay.step_period_s, len(self.replay.steps))
        self.skipped_inputs = dict(sorted(self.replay.skipped.items()))
        self.get_logger().info(f'replaying {bag}: {len(self.replay.robots)} robot(s), '
                               f'{len(self.replay.steps)} steps, {self.mode}')
        if self.skipped_inputs:
            self.get_logger().warning(
                f'skipping {sum(self.skipped_inputs.values())} observation set(s) the robots '
                f'would reject, by reason: {self.skipped_inputs}')

    def publish_start(self):
        if self.replay.truth_map is not None:
            self.map_pub.publish(self.replay.truth_map)

    def publish_next_step(self):
        step, stamp, group = self.replay.steps[self.steps_published]
        self.clock_pub.publish(Clock(clock=seconds_to_stamp(stamp)))
        self.publish_odometry_tf([
            transform_message(frame, child, Time(sec=sec, nanosec=nanosec), pose)
            for frame, child, (sec, nanosec), pose
            in self.replay.odometry_transforms[self.steps_published]])
        for robot, kind, raw in group:
            self.pubs[robot][INPUTS.index(kind)].publish(raw)
        return step


def main(args=None):
    return run_feeder(BagPlayerNode, args, 'bag_player', __doc__, (BagError, ValueError))


if __name__ == '__main__':
    sys.exit(main())
