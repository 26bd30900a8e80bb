"""Message adapters of the robot node, tested on messages built directly (no rclpy.init)."""
import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from fastslam_msgs.msg import LandmarkEstimate, LandmarkEstimateArray, LandmarkObservation
from fastslam_msgs.msg import LandmarkObservationArray
from fastslam_robot import conversions
from fastslam_robot.core import LandmarkEstimates
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from std_msgs.msg import Header


def test_observations_without_covariance_leave_q_to_the_filter():
    msg = LandmarkObservationArray(observations=[
        LandmarkObservation(landmark_id=4, x=1.0, y=-0.5),
        LandmarkObservation(landmark_id=9, x=2.0, y=0.25)])
    observations = conversions.observations_from_message(msg)
    np.testing.assert_array_equal(observations.ids, [4, 9])
    np.testing.assert_array_equal(observations.xy, [[1.0, -0.5], [2.0, 0.25]])
    assert observations.covariances is None


def test_per_observation_covariance_is_carried_row_major():
    msg = LandmarkObservationArray(observations=[
        LandmarkObservation(landmark_id=1, x=1.0, y=0.0, has_covariance=True,
                            covariance=[0.04, 0.01, 0.01, 0.09]),
        LandmarkObservation(landmark_id=2, x=1.0, y=1.0)])
    observations = conversions.observations_from_message(msg)
    np.testing.assert_array_equal(observations.has_covariance, [True, False])
    np.testing.assert_array_equal(observations.covariances[0], [[0.04, 0.01], [0.01, 0.09]])


def test_empty_observation_array():
    observations = conversions.observations_from_message(LandmarkObservationArray())
    assert observations.ids.shape == (0,) and observations.xy.shape == (0, 2)


def test_odometry_yaw_and_stamp():
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 500_000_000
    msg.pose.pose.position.x, msg.pose.pose.position.y = 1.5, -2.0
    msg.pose.pose.orientation = conversions.quaternion_of_yaw(-2.5)
    msg.header.frame_id, msg.child_frame_id = 'robot1/odom', 'robot1/base_link'
    fields, stamp, (x, y, th) = conversions.odometry_sample(serialize_message(msg))
    assert stamp == 12.5 and (x, y) == (1.5, -2.0)
    assert math.isclose(th, -2.5, abs_tol=1e-12)
    assert (fields.frame_id, fields.child_frame_id) == ('robot1/odom', 'robot1/base_link')
    assert fields.orientation == (msg.pose.pose.orientation.x, msg.pose.pose.orientation.y,
                                  msg.pose.pose.orientation.z, msg.pose.pose.orientation.w)


@pytest.mark.parametrize('data', [b'', b'\x00\x01\x00\x00', b'\x00\x07\x00\x00' + bytes(100),
                                  b'\x00\x01\x00\x00' + bytes(8) + b'\xff\xff\xff\x0f'])
def test_bytes_that_are_no_odometry_are_a_clear_error(data):
    with pytest.raises(ValueError):
        conversions.odometry_sample(data)


def test_stamp_to_seconds():
    assert math.isclose(conversions.stamp_to_seconds(Time(sec=123456, nanosec=1)),
                        123456.000000001, rel_tol=0.0, abs_tol=1e-11)


def test_pose_covariance_goes_to_x_y_yaw_of_the_ros_layout():
    covariance = np.array([[1.0, 0.1, 0.2], [0.1, 2.0, 0.3], [0.2, 0.3, 3.0]])
    msg = conversions.pose_with_covariance_message((1.0, 2.0, 0.5), covariance, Header())
    full = np.reshape(msg.pose.covariance, (6, 6))
    np.testing.assert_array_equal(full[np.ix_([0, 1, 5], [0, 1, 5])], covariance)
    assert full[2, 2] == 0.0 and full[3, 3] == 0.0
    assert math.isclose(conversions.yaw_of(msg.pose.pose.orientation), 0.5)


def test_particle_cloud_has_one_pose_per_particle():
    poses = np.array([[0.0, 1.0, 0.0], [2.0, 3.0, math.pi / 2]])
    msg = conversions.particle_cloud_message(poses, Header(frame_id='map'))
    assert len(msg.poses) == 2
    assert math.isclose(conversions.yaw_of(msg.poses[1].orientation), math.pi / 2)


def estimates():
    return LandmarkEstimates(ids=np.array([3, 7]), means=np.array([[1.0, 2.0], [3.0, 4.0]]),
                             covariances=np.array([np.diag([0.04, 0.01]), np.eye(2) * 0.09]),
                             observation_counts=np.array([5, 1]))


def test_landmark_estimates_round_trip_through_messages():
    msg = conversions.landmark_estimates_message(estimates(), Header(frame_id='map'),
                                                 'robot1', 12, ('robot1',))
    assert msg.source == 'robot1' and msg.step == 12
    assert [e.landmark_id for e in msg.landmarks] == [3, 7]
    assert list(msg.landmarks[0].covariance) == [0.04, 0.0, 0.0, 0.01]
    assert msg.landmarks[1].observation_count == 1
    entries = list(conversions.external_estimates(msg))
    landmark_id, mean, covariance, count, robots = entries[0]
    assert landmark_id == 3 and count == 5 and robots == ('robot1',)
    np.testing.assert_array_equal(mean, [1.0, 2.0])
    np.testing.assert_array_equal(covariance, np.diag([0.04, 0.01]))


def test_markers_are_two_sigma_ellipses_along_the_principal_axes():
    msg = conversions.landmark_markers(estimates(), Header(frame_id='map'))
    ellipses = [m for m in msg.markers if m.ns == 'covariance']
    labels = [m for m in msg.markers if m.ns == 'ids']
    assert [m.id for m in ellipses] == [3, 7] and [m.text for m in labels] == ['3', '7']
    # sigma_x = 0.2, sigma_y = 0.1: a 2-sigma ellipse is 0.8 by 0.4, its major axis along x.
    assert math.isclose(ellipses[0].scale.x, 0.8) and math.isclose(ellipses[0].scale.y, 0.4)
    assert math.isclose(abs(conversions.yaw_of(ellipses[0].pose.orientation)) % math.pi, 0.0,
                        abs_tol=1e-9)


def test_fused_entries_keep_their_contributors():
    msg = LandmarkEstimateArray(landmarks=[LandmarkEstimate(
        landmark_id=5, x=1.0, y=1.0, covariance=[0.1, 0.0, 0.0, 0.1], observation_count=9,
        contributing_robots=['robot1', 'robot2'])])
    (entry,) = conversions.external_estimates(msg)
    assert entry[4] == ('robot1', 'robot2') and entry[3] == 9


def test_only_unit_quaternions_are_rotations():
    assert conversions.is_unit_quaternion(conversions.quaternion_of_yaw(2.5))
    assert conversions.is_unit_quaternion(Quaternion(z=0.6, w=0.801))
    for q in (Quaternion(w=0.0), Quaternion(z=1e200, w=1e200), Quaternion(z=math.nan),
              Quaternion(x=math.inf), Quaternion(z=0.7, w=0.8)):
        assert not conversions.is_unit_quaternion(q)


def test_estimate_arrays_of_a_fused_map():
    msg = LandmarkEstimateArray(landmarks=[
        LandmarkEstimate(landmark_id=3, x=1.0, y=2.0, covariance=[0.1, 0.01, 0.01, 0.2]),
        LandmarkEstimate(landmark_id=-1, x=-1.0, y=0.5, covariance=[1.0, 0.0, 0.0, 1.0])])
    ids, means, covariances = conversions.estimate_arrays(msg)
    np.testing.assert_array_equal(ids, [3, -1])
    np.testing.assert_array_equal(means, [[1.0, 2.0], [-1.0, 0.5]])
    np.testing.assert_array_equal(covariances[0], [[0.1, 0.01], [0.01, 0.2]])
    empty = conversions.estimate_arrays(LandmarkEstimateArray())
    assert [a.shape for a in empty] == [(0,), (0, 2), (0, 2, 2)]


def test_refilled_messages_equal_fresh_ones_as_the_count_changes():
    rng = np.random.default_rng(4)
    cloud = landmarks = markers = None
    for count in (3, 5, 1, 0, 4):
        root = rng.normal(size=(count, 2, 2))
        found = LandmarkEstimates(ids=np.arange(count) * 2 + count,
                                  means=rng.normal(size=(count, 2)),
                                  covariances=root @ root.transpose(0, 2, 1) + 0.01 * np.eye(2),
                                  observation_counts=np.arange(count) + 1)
        header, poses = Header(frame_id=f'map{count}'), rng.normal(size=(count + 1, 3))
        cloud = conversions.particle_cloud_message(poses, header, cloud)
        assert cloud == conversions.particle_cloud_message(poses, header)
        landmarks = conversions.landmark_estimates_message(found, header, 'r', count, ('r',),
                                                           landmarks)
        assert landmarks == conversions.landmark_estimates_message(found, header, 'r', count,
                                                                   ('r',))
        markers = conversions.landmark_markers(found, header, msg=markers)
        assert markers == conversions.landmark_markers(found, header)
        assert [m.text for m in markers.markers[1::2]] == [str(i) for i in found.ids]
