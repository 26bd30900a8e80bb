"""Applying external (fused multi-robot) landmark estimates."""
import numpy as np
import pytest

from fastslam_robot.core import (ConfigError, FastSlam, FastSlamConfig, InvalidEstimateError,
                                 Observations)
from fastslam_robot.core.config import EXTERNAL_ESTIMATE_MODES
from fastslam_robot.core.models import novel_information


def spread_slam(**fields):
    """Particles with different poses, hence different landmark means and covariances."""
    config = FastSlamConfig(num_particles=12, motion_noise=((0.02, 0.0), (0.0, 0.02)),
                            resampling='ess', ess_threshold=0.01, **fields)
    slam = FastSlam(config, np.random.default_rng(21), initial_pose=(0.0, 0.0, 0.2))
    slam.step((0.3, 0.1), Observations(ids=[4, 9], xy=[[2.0, 0.5], [1.5, -1.0]]))
    slam.step((0.3, 0.1), Observations(ids=[4, 9], xy=[[1.7, 0.4], [1.3, -1.2]]))
    return slam


def particle_state(slam, landmark_id):
    slot = slam.landmark_ids.tolist().index(landmark_id)
    return slam.landmark_means[:, slot].copy(), slam.landmark_covariances[:, slot].copy()


def test_replace_sets_every_particle_to_the_external_estimate():
    slam = spread_slam()
    weights = slam.weights
    mean, cov = np.array([2.1, 1.0]), np.array([[0.003, 0.001], [0.001, 0.002]])
    slam.apply_external_estimate(4, mean, cov, mode='replace')
    means, covs = particle_state(slam, 4)
    np.testing.assert_array_equal(means, np.tile(mean, (12, 1)))
    np.testing.assert_array_equal(covs, np.tile(cov, (12, 1, 1)))
    estimate = slam.landmark_estimates([4])
    np.testing.assert_allclose(estimate.means[0], mean, atol=1e-15)
    np.testing.assert_allclose(estimate.covariances[0], cov, atol=1e-15)
    np.testing.assert_array_equal(slam.weights, weights)


def test_information_update_adds_the_other_robots_information_to_each_particle():
    slam = spread_slam()
    weights = slam.weights
    own = slam.particle_landmark_estimates([9])  # the information update's own estimate
    own_info = np.linalg.inv(own.covariances[0])
    # Another robot's independent information about landmark 9: a Gaussian likelihood.
    other_info = np.linalg.inv(np.array([[0.004, -0.001], [-0.001, 0.006]]))
    other_position = own.means[0] + [0.05, -0.03]
    external_cov = np.linalg.inv(own_info + other_info)  # the information filter's fusion
    external_mean = external_cov @ (own_info @ own.means[0] + other_info @ other_position)
    means, covs = particle_state(slam, 9)
    assert np.ptp(means, axis=0).min() > 1e-3  # the particles disagree
    slam.apply_external_estimate(9, external_mean, external_cov, mode='information_update')
    new_means, new_covs = particle_state(slam, 9)
    for k in range(12):
        information = np.linalg.inv(covs[k]) + other_info  # Y_k + dY
        expected_cov = np.linalg.inv(information)
        expected_mean = expected_cov @ (np.linalg.inv(covs[k]) @ means[k]
                                        + other_info @ other_position)  # y_k + dy
        np.testing.assert_allclose(new_covs[k], expected_cov, rtol=1e-9)
        np.testing.assert_allclose(new_means[k], expected_mean, atol=1e-12)
    # Each particle keeps its own offset, shrunk by the extra information, not erased.
    offsets, new_offsets = means - means[0], new_means - new_means[0]
    assert np.linalg.norm(new_offsets, axis=1)[1:].min() > 0.1 * np.linalg.norm(
        offsets, axis=1)[1:].min()
    assert (np.linalg.norm(new_offsets, axis=1) <= np.linalg.norm(offsets, axis=1) + 1e-12).all()
    np.testing.assert_array_equal(slam.weights, weights)
    np.testing.assert_array_equal(slam.landmark_estimates([9]).observation_counts, [2])
    error_covariance = slam.error_covariance
    slam.apply_external_estimate(9, external_mean, external_cov, mode='information_update')
    np.testing.assert_array_equal(slam.error_covariance, error_covariance)  # not counted


def test_information_update_with_no_novel_information_changes_nothing():
    slam = spread_slam()
    means, covs = particle_state(slam, 4)
    own = slam.particle_landmark_estimates([4])
    slam.apply_external_estimate(4, own.means[0], own.covariances[0], mode='information_update')
    new_means, new_covs = particle_state(slam, 4)
    np.testing.assert_allclose(new_means, means, atol=1e-12)
    np.testing.assert_allclose(new_covs, covs, rtol=1e-9)
    # An external estimate less certain in every direction brings nothing either.
    slam.apply_external_estimate(4, own.means[0] + 0.1, 3.0 * own.covariances[0],
                                 mode='information_update')
    np.testing.assert_allclose(particle_state(slam, 4)[0], means, atol=1e-12)


def test_novel_information_is_the_exact_difference_when_consistent():
    own_mean, own_cov = np.array([1.0, 2.0]), np.array([[0.02, 0.005], [0.005, 0.01]])
    other_info = np.array([[40.0, 5.0], [5.0, 60.0]])
    external_cov = np.linalg.inv(np.linalg.inv(own_cov) + other_info)
    external_mean = own_mean + [0.03, -0.01]
    matrix, vector = novel_information(own_mean, own_cov, external_mean, external_cov)
    np.testing.assert_allclose(matrix, other_info, rtol=1e-9)
    expected = (np.linalg.inv(external_cov) @ external_mean
                - np.linalg.inv(own_cov) @ own_mean)
    np.testing.assert_allclose(vector, expected, rtol=1e-9)


def test_novel_information_is_clipped_to_the_more_certain_directions():
    own_mean, own_cov = np.array([1.0, 2.0]), np.diag([0.01, 0.01])
    # More certain than the robot along x, less certain along y (e.g. a plain average).
    external_mean, external_cov = np.array([1.1, 2.2]), np.diag([0.005, 0.04])
    matrix, vector = novel_information(own_mean, own_cov, external_mean, external_cov)
    np.testing.assert_allclose(matrix, np.diag([100.0, 0.0]), atol=1e-9)  # 1/0.005 - 1/0.01
    np.testing.assert_allclose(vector, [1.1 / 0.005 - 1.0 / 0.01, 0.0], atol=1e-9)
    assert np.linalg.eigvalsh(matrix).min() >= 0.0


def test_information_update_leaves_less_certain_directions_alone():
    config = FastSlamConfig(num_particles=3, motion_noise=((0.0, 0.0), (0.0, 0.0)))
    slam = FastSlam(config, np.random.default_rng(0))
    slam.update(Observations(ids=[1], xy=[[2.0, 0.0]]))  # landmark at (2, 0), cov 0.01 I
    slam.apply_external_estimate(1, (2.1, 0.2), np.diag([0.005, 0.04]),
                                 mode='information_update')
    means, covs = particle_state(slam, 1)
    np.testing.assert_allclose(covs, np.tile(np.diag([0.005, 0.01]), (3, 1, 1)), rtol=1e-9)
    np.testing.assert_allclose(means, np.tile([2.1, 0.0], (3, 1)), atol=1e-12)


@pytest.mark.parametrize('mode', EXTERNAL_ESTIMATE_MODES)
def test_a_landmark_the_robot_has_not_seen_is_initialised(mode):
    slam = spread_slam()  # a restarted node: nothing of landmark 30 in the particles
    weights = slam.weights
    mean, cov = np.array([-1.0, 3.0]), np.array([[0.01, 0.002], [0.002, 0.02]])
    slam.apply_external_estimate(30, mean, cov, mode=mode)
    assert slam.num_landmarks == 3
    means, covs = particle_state(slam, 30)
    np.testing.assert_array_equal(means, np.tile(mean, (12, 1)))
    np.testing.assert_array_equal(covs, np.tile(cov, (12, 1, 1)))
    np.testing.assert_array_equal(slam.error_covariance[7:9, 7:9], cov)
    assert not slam.error_covariance[7:9, :7].any()  # independent of the rest
    assert slam.landmark_estimates([30]).observation_counts.tolist() == [0]
    np.testing.assert_array_equal(slam.weights, weights)
    # Seeing it afterwards is an EKF update of the external estimate, not a new landmark.
    pose = slam.pose_estimate()[0]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    offset = mean - pose[:2]
    z = [c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1]]
    result = slam.step((0.0, 0.0), Observations(ids=[30], xy=[z]))
    assert result.new_landmarks == () and result.updated_landmarks == (30,)
    assert np.linalg.det(slam.landmark_estimates([30]).covariances[0]) < np.linalg.det(cov)


def test_default_mode_comes_from_the_config():
    slam = spread_slam(external_estimate_mode='information_update')
    means, _ = particle_state(slam, 4)
    own = slam.particle_landmark_estimates([4])
    slam.apply_external_estimate(4, own.means[0], 0.5 * own.covariances[0])
    assert np.ptp(particle_state(slam, 4)[0], axis=0).min() > 0.0  # not replaced
    assert FastSlamConfig().external_estimate_mode == 'joint_correction'


def test_joint_correction_moves_pose_and_map_along_the_error_correlations():
    slam = spread_slam()
    poses, weights = slam.poses.copy(), slam.weights
    landmark_means = slam.landmark_means.copy()
    error = slam.error_covariance
    own = slam.landmark_estimates([4, 9])
    fused_means = own.means + [[0.05, -0.02], [-0.01, 0.03]]
    fused_covs = 0.3 * own.covariances
    slam.apply_external_estimates([4, 9], fused_means, fused_covs)
    # delta = P[:, F] (P_FF + R)^-1 (m_ext - m_F), F the rows of landmarks 4 and 9
    rows = [3, 4, 5, 6]
    system = error[np.ix_(rows, rows)] + np.block([[fused_covs[0], np.zeros((2, 2))],
                                                   [np.zeros((2, 2)), fused_covs[1]]])
    delta = error[:, rows] @ np.linalg.solve(system, (fused_means - own.means).ravel())
    shifted = poses + delta[:3]
    shifted[:, 2] = np.angle(np.exp(1j * shifted[:, 2]))
    np.testing.assert_allclose(slam.poses, shifted, atol=1e-12)
    np.testing.assert_allclose(slam.landmark_means, landmark_means + delta[3:].reshape(2, 2),
                               atol=1e-12)
    assert np.abs(delta[:3]).max() > 1e-4  # the pose moved, not only the landmarks
    np.testing.assert_array_equal(slam.weights, weights)
    np.testing.assert_array_equal(slam.error_covariance, error)  # own bound, not reduced
    # The relative geometry of the particles is kept: one shift for all.
    np.testing.assert_allclose(np.ptp(slam.poses[:, :2], axis=0), np.ptp(poses[:, :2], axis=0),
                               atol=1e-12)


def test_joint_correction_rejects_estimates_that_contradict_the_map():
    slam = spread_slam()
    before = (slam.poses.copy(), slam.landmark_means.copy(), slam.error_covariance)
    own = slam.landmark_estimates([4, 9])
    with pytest.raises(InvalidEstimateError) as error:
        slam.apply_external_estimates([4, 9, 30], [*(own.means + 50.0), (1.0, 1.0)],
                                      [np.eye(2) * 1e-4] * 3)
    assert error.value.reason == 'estimates_inconsistent'
    np.testing.assert_array_equal(slam.poses, before[0])
    np.testing.assert_array_equal(slam.landmark_means, before[1])
    assert slam.num_landmarks == 2  # landmark 30 was not added either


def test_joint_correction_needs_the_error_model():
    with pytest.raises(ConfigError):
        FastSlamConfig(reported_covariance='particles').validate()
    slam = spread_slam(reported_covariance='particles', external_estimate_mode='replace')
    with pytest.raises(ValueError):
        slam.apply_external_estimate(4, (1.0, 1.0), np.eye(2), mode='joint_correction')
