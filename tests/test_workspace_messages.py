"""fastslam_msgs builds, imports and round-trips through rclpy serialization."""
import numpy as np
from message_samples import fastslam_message_types, sample
from rclpy.serialization import deserialize_message, serialize_message

EXPECTED_TYPES = {'LandmarkObservation', 'LandmarkObservationArray', 'LandmarkEstimate',
                  'LandmarkEstimateArray', 'RobotStatus', 'BrokerStatus', 'FrameAlignment',
                  'FrameAlignmentArray'}


def test_every_documented_message_is_installed():
    assert {t.__name__ for t in fastslam_message_types()} == EXPECTED_TYPES


def test_every_message_round_trips_through_cdr():
    for message_type in fastslam_message_types():
        original = sample(message_type)
        data = serialize_message(original)
        restored = deserialize_message(data, message_type)
        assert restored == original, message_type.__name__


def test_observation_fields_hold_their_values():
    from fastslam_msgs.msg import LandmarkObservation
    obs = LandmarkObservation(landmark_id=12, x=1.25, y=-0.5, has_covariance=True,
                              covariance=[0.01, 0.002, 0.002, 0.02])
    restored = deserialize_message(serialize_message(obs), LandmarkObservation)
    assert restored.landmark_id == 12
    assert (restored.x, restored.y) == (1.25, -0.5)
    np.testing.assert_array_equal(restored.covariance, [0.01, 0.002, 0.002, 0.02])
