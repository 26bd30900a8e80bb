"""The shared node plumbing: conversions, QoS, descriptors, the log throttle, main(), health,
the serialised transforms and path."""
import math
import random
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseStamped
from nav_msgs.msg import Path
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from fastslam_util import cdr, conversions, diagnostics, node, parameters, qos, tf


@pytest.mark.parametrize('seconds', [0.0, 1.0, 12.5, 1e-9, 1234567.000000001, 1.9999999996])
def test_stamps_round_trip_through_seconds(seconds):
    stamp = conversions.seconds_to_stamp(seconds)
    assert isinstance(stamp, Time) and 0 <= stamp.nanosec < 1_000_000_000
    assert conversions.stamp_to_seconds(stamp) == pytest.approx(seconds, abs=1e-9)
    assert conversions.stamp_to_nanoseconds(stamp) == round(seconds * 1e9)


def test_stamp_readers_take_any_message_with_the_fields():
    decoded = SimpleNamespace(sec=3, nanosec=250_000_000)  # e.g. as rosbags decodes a bag
    assert conversions.stamp_to_seconds(decoded) == 3.25
    assert conversions.stamp_to_nanoseconds(decoded) == 3_250_000_000


@pytest.mark.parametrize('yaw', [0.0, 0.3, -2.0, math.pi - 1e-9, -math.pi + 1e-9])
def test_yaw_round_trips_through_a_quaternion_and_a_pose(yaw):
    assert conversions.yaw_of(conversions.quaternion_of_yaw(yaw)) == pytest.approx(yaw, abs=1e-12)
    pose = Pose(position=Point(z=4.0))
    assert conversions.set_pose(pose, (1.5, -2.0, yaw)) is pose
    assert (pose.position.x, pose.position.y, pose.position.z) == (1.5, -2.0, 0.0)
    assert conversions.yaw_of(pose.orientation) == pytest.approx(yaw, abs=1e-12)


def test_qos_profiles_are_reliable():
    stream = qos.reliable_keep_last(1000)
    assert (stream.depth, stream.history, stream.reliability, stream.durability) == (
        1000, HistoryPolicy.KEEP_LAST, ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
    latched = qos.LATCHED_QOS
    assert (latched.depth, latched.durability) == (1, DurabilityPolicy.TRANSIENT_LOCAL)
    everything = qos.reliable_keep_all(DurabilityPolicy.TRANSIENT_LOCAL)
    assert everything.history == HistoryPolicy.KEEP_ALL
    assert everything.reliability == ReliabilityPolicy.RELIABLE


def test_a_descriptor_is_read_only_with_its_range():
    described = parameters.descriptor('Particle count', integer_range=(1, 100))
    assert described.read_only and described.description == 'Particle count'
    assert (described.integer_range[0].from_value, described.integer_range[0].to_value) == (1, 100)
    assert not described.floating_point_range
    ranged = parameters.descriptor('Timeout [s]', read_only=False, float_range=(0, 3600))
    assert not ranged.read_only
    assert ranged.floating_point_range[0].to_value == 3600.0


def test_the_throttle_says_yes_once_per_period():
    throttle = node.Throttle(period_s=0.2)
    assert throttle.ready() and not throttle.ready()
    time.sleep(0.25)
    assert throttle.ready()


def test_a_node_main_answers_help_without_starting_ros():
    code = ('import sys\n'
            'from fastslam_util.node import run_node\n'
            'sys.exit(run_node(None, ["prog", "--help"], prog="some_node",'
            ' description="What it does."))\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'usage: some_node' in result.stdout and 'What it does.' in result.stdout


def test_health_is_as_bad_as_its_worst_reason_and_says_the_worst_first():
    health = diagnostics.Health()
    health.at_least(3, 10, 100, 'steps behind')
    assert health.level == diagnostics.OK and health.message('fine') == 'fine'
    health.at_least(10, 10, 100, 'steps behind')
    health.warn('no odometry yet')
    assert health.level == diagnostics.WARN
    health.at_least(100, 10, 100, 'sets waiting')
    assert health.level == diagnostics.ERROR
    assert health.message('fine') == '100 sets waiting; 10 steps behind; no odometry yet'


@pytest.mark.parametrize('frames', [[], [('map', 'r1/odom')],
                                    [('robot1/odom', 'robot1/base_link'), ('o', 'b'),
                                     ('a_longer_frame', 'x'), ('abc', 'abcd')]])
def test_serialised_transforms_are_what_rclpy_serialises(frames):
    from tf2_msgs.msg import TFMessage
    transforms = [(parent, child, 1700000000 + i, 123456789 * i % 10**9,
                   (1.5 * i, -2.25, 0.0), (0.0, 0.0, math.sin(0.3 * i), math.cos(0.3 * i)))
                  for i, (parent, child) in enumerate(frames)]
    messages = []
    for parent, child, sec, nanosec, translation, rotation in transforms:
        message = tf.transform_message(parent, child, Time(sec=sec, nanosec=nanosec), (0, 0, 0))
        message.transform.translation.x, message.transform.translation.y, \
            message.transform.translation.z = translation
        r = message.transform.rotation
        r.x, r.y, r.z, r.w = rotation
        messages.append(message)
    data, expected = tf.tf_message_cdr(transforms), tf.tf_message(messages)
    # Equal but for the padding, which rclpy leaves uninitialised.
    assert deserialize_message(data, TFMessage) == expected
    assert len(data) == len(serialize_message(expected))


@pytest.mark.parametrize('frame', ['map', 'm', '', 'abcdefg', 'world_frame_x'])
@pytest.mark.parametrize('max_poses', [0, 3])
def test_a_serialised_path_is_the_path_message_rclpy_reads(frame, max_poses):
    """Every frame length (the first pose's padding differs), the oldest poses dropped: the
    bytes deserialise to the Path built pose by pose, at the size rclpy serialises it to."""
    rng = random.Random(len(frame) + max_poses)
    path, expected = cdr.SerialisedPath(frame, max_poses), Path()
    expected.header.frame_id = frame
    for _ in range(7):
        path.stamp = (expected.header.stamp.sec, expected.header.stamp.nanosec)
        data = path.data()
        assert deserialize_message(data, Path) == expected
        assert len(data) == len(serialize_message(expected))
        pose = PoseStamped()
        pose.header.frame_id = frame
        pose.header.stamp.sec, pose.header.stamp.nanosec = rng.randint(-5, 10**6), rng.randint(
            0, 999_999_999)
        values = [rng.uniform(-10.0, 10.0) for _ in range(7)]
        position, orientation = pose.pose.position, pose.pose.orientation
        position.x, position.y, position.z = values[:3]
        orientation.x, orientation.y, orientation.z, orientation.w = values[3:]
        expected.poses.append(pose)
        if max_poses:
            del expected.poses[:-max_poses]
        expected.header.stamp = pose.header.stamp
        path.append(pose.header.stamp.sec, pose.header.stamp.nanosec, values[:3], values[3:])
    assert path.count == len(expected.poses) == (max_poses or 7)
