"""Message adapters of the broker node, tested on messages built directly (no rclpy.init)."""
import numpy as np
from landmark_broker import conversions
from landmark_broker.core import AlignmentTracker
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header


def tracked_states():
    """robot1 the fleet robot, robot2 aligned (its frame turned by 0.4 rad and moved by
    (2, -1)), robot3 waiting."""
    rng = np.random.default_rng(3)
    positions = rng.uniform(-8.0, 8.0, size=(8, 2))
    theta, translation = 0.4, np.array([2.0, -1.0])
    rotation = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    own = (positions - translation) @ rotation  # robot2's frame: R^T (p - t)
    covariances = np.repeat([np.diag([0.01, 0.02])], 8, axis=0)
    ids = np.arange(8, dtype=np.int64)
    tracker = AlignmentTracker('robot1')
    return tracker.update(5, {'robot1': (ids, positions, covariances),
                              'robot2': (ids, own, covariances),
                              'robot3': (ids[:1] + 100, own[:1], covariances[:1])})


def test_alignments_go_into_a_message_and_come_back_exactly():
    states = tracked_states()
    frames = {'robot1': 'robot1/map', 'robot2': 'robot2/map', 'robot3': 'robot3/map'}
    msg = conversions.alignment_message(states, frames, Header(frame_id='fleet'), 'robot1', 5)
    msg = deserialize_message(serialize_message(msg), type(msg))  # every field typed right
    assert (msg.header.frame_id, msg.fleet_robot, msg.step) == ('fleet', 'robot1', 5)
    fleet, aligned, waiting = msg.robots
    assert [r.robot_id for r in msg.robots] == ['robot1', 'robot2', 'robot3']
    assert (fleet.status, fleet.x, fleet.y, fleet.yaw) == ('aligned', 0.0, 0.0, 0.0)
    assert (aligned.status, aligned.frame_id, aligned.aligned_since_step, aligned.reason) == (
        'aligned', 'robot2/map', 5, '')
    assert aligned.shared_landmarks == 8
    # (x, y, yaw) is the pose of the robot's frame in the fleet frame: (2, -1, 0.4).
    np.testing.assert_allclose((aligned.x, aligned.y, aligned.yaw), (2.0, -1.0, 0.4),
                               atol=1e-9)
    transform, covariance = conversions.alignment_transform(aligned)
    np.testing.assert_array_equal(transform, states['robot2'].transform)
    np.testing.assert_array_equal(covariance, states['robot2'].covariance)
    # The message's covariance is over (x, y, yaw): its yaw variance is the transform's.
    assert aligned.covariance[8] == states['robot2'].covariance[0, 0]
    assert (waiting.status, waiting.reason, waiting.aligned_since_step) == (
        'waiting', 'too_few_shared', -1)
    assert (waiting.x, list(waiting.covariance)) == (0.0, [0.0] * 9)
