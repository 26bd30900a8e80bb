"""The vectorised FastSlam equals its slow per-particle twin, draw for draw."""
import dataclasses

import numpy as np
import pytest

from fastslam_robot.core import FastSlam, FastSlamConfig, Observations
from fastslam_robot.core.reference import ReferenceFastSlam

TOLERANCE = 1e-9
# Landmark ids are arbitrary labels; positions [m] on a field the robot drives through.
LANDMARKS = {7 * i + 3 if i % 5 else 1000 + i: (2.0 * (i // 4), -3.0 + 2.0 * (i % 4))
             for i in range(24)}
TRUE_R = np.diag([1e-4, 4e-5])
TRUE_Q = np.diag([0.01, 0.01])


def simulated_steps(seed, steps):
    """Controls and observations of a robot weaving along the field.

    Some observations carry their own anisotropic covariance, and some steps observe a
    landmark twice.
    """
    rng = np.random.default_rng(seed)
    ids = np.array(list(LANDMARKS))
    positions = np.array(list(LANDMARKS.values()))
    pose = np.array([-1.0, 0.0, 0.0])
    for t in range(steps):
        control = np.array([0.1, 0.04 * np.cos(t / 15.0)])
        v1, v2 = rng.multivariate_normal(np.zeros(2), TRUE_R)
        pose = pose + [(control[0] + v1) * np.cos(pose[2]), (control[0] + v1) * np.sin(pose[2]),
                       control[1] + v2]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        offset = positions - pose[:2]
        body = np.stack([c * offset[:, 0] + s * offset[:, 1],
                         -s * offset[:, 0] + c * offset[:, 1]], axis=1)  # report eqs. 4-5
        visible = (np.hypot(body[:, 0], body[:, 1]) < 4.0) & (body[:, 0] > 0.0)
        seen_ids, seen_xy = ids[visible], body[visible]
        if len(seen_ids) and t % 4 == 0:  # a duplicate sighting of the first landmark
            seen_ids = np.append(seen_ids, seen_ids[0])
            seen_xy = np.vstack([seen_xy, seen_xy[0]])
        count = len(seen_ids)
        covariances = np.tile(TRUE_Q, (count, 1, 1))
        has_covariance = rng.random(count) < 0.3
        for k in np.flatnonzero(has_covariance):
            a = rng.uniform(0.005, 0.03, size=2)
            rho = rng.uniform(-0.5, 0.5) * np.sqrt(a[0] * a[1])
            covariances[k] = [[a[0], rho], [rho, a[1]]]
        noisy = np.array([rng.multivariate_normal(z, q) for z, q in zip(seen_xy, covariances)])
        yield control, Observations(ids=seen_ids, xy=noisy.reshape(count, 2),
                                    covariances=covariances, has_covariance=has_covariance)


CONFIGS = {
    'defaults': FastSlamConfig(),
    'report': FastSlamConfig.as_in_report(),
    'ess_multinomial_plain_update': FastSlamConfig(resampler='multinomial', joseph_form=False),
    'every_step_systematic_linear_joseph': FastSlamConfig(resampling='every_step',
                                                          log_weights=False),
}


def assert_same_state(fast, slow):
    np.testing.assert_allclose(fast.poses[:, :2], slow.poses[:, :2], rtol=0, atol=TOLERANCE)
    heading_gap = np.angle(np.exp(1j * (fast.poses[:, 2] - slow.poses[:, 2])))
    np.testing.assert_allclose(heading_gap, 0.0, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(fast.weights, slow.weights, rtol=0, atol=TOLERANCE)
    means, covs, seen = slow.landmark_arrays(fast.landmark_ids.tolist())
    np.testing.assert_array_equal(fast.landmark_seen, seen)
    np.testing.assert_allclose(fast.landmark_means, means, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(fast.landmark_covariances, covs, rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize('name', CONFIGS)
def test_fast_filter_equals_slow_twin(name):
    config = dataclasses.replace(CONFIGS[name], num_particles=25,
                                 motion_noise=((2e-4, 0.0), (0.0, 1e-4)))
    fast = FastSlam(config, np.random.default_rng(11), initial_pose=(-1.0, 0.0, 0.0))
    slow = ReferenceFastSlam(config, np.random.default_rng(11), initial_pose=(-1.0, 0.0, 0.0))
    resampled_steps = 0
    for t, (control, observations) in enumerate(simulated_steps(seed=3, steps=120)):
        fast_result = fast.step(control, observations)
        slow_result = slow.step(control, observations)
        assert fast_result.resampled == slow_result.resampled
        assert fast_result.new_landmarks == slow_result.new_landmarks
        assert fast_result.updated_landmarks == slow_result.updated_landmarks
        assert not fast_result.degenerate_weights_recovered
        assert fast_result.effective_sample_size == pytest.approx(
            slow_result.effective_sample_size, rel=1e-9)
        resampled_steps += fast_result.resampled
        if t == 60:  # a fused estimate more certain than the robot, one less certain along y
            own = fast.landmark_estimates(fast.landmark_ids[:2])
            fast.apply_external_estimate(int(own.ids[0]), own.means[0] + 0.02,
                                         0.5 * own.covariances[0], mode='information_update')
            slow.apply_external_estimate(int(own.ids[0]), own.means[0] + 0.02,
                                         0.5 * own.covariances[0], mode='information_update')
            eigenvalues, eigenvectors = np.linalg.eigh(own.covariances[1])
            skewed = eigenvectors @ np.diag(eigenvalues * [0.5, 3.0]) @ eigenvectors.T
            for slam in (fast, slow):
                slam.apply_external_estimate(int(own.ids[1]), own.means[1] - 0.01, skewed,
                                             mode='information_update')
                slam.apply_external_estimate(555, (20.0, 1.0), np.diag([0.04, 0.09]))
        if t == 90:
            for slam in (fast, slow):
                slam.apply_external_estimate(int(fast.landmark_ids[3]), (3.0, -1.0),
                                             [[0.02, 0.001], [0.001, 0.03]], mode='replace')
        if t % 10 == 0:
            assert_same_state(fast, slow)
    assert_same_state(fast, slow)
    assert 0 < resampled_steps
    assert fast.num_landmarks > 10

    fast_mean, fast_cov = fast.pose_estimate()
    slow_mean, slow_cov = slow.pose_estimate()
    np.testing.assert_allclose(fast_mean, slow_mean, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(fast_cov, slow_cov, rtol=0, atol=TOLERANCE)
    estimates = fast.landmark_estimates()
    reference = slow.landmark_estimates(estimates.ids.tolist())
    np.testing.assert_allclose(estimates.means, reference.means, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(estimates.covariances, reference.covariances, rtol=0,
                               atol=TOLERANCE)
    np.testing.assert_array_equal(estimates.observation_counts, reference.observation_counts)


def test_the_twin_consumes_the_same_random_stream():
    config = FastSlamConfig(num_particles=8, resampling='every_step', resampler='multinomial')
    fast_rng, slow_rng = np.random.default_rng(5), np.random.default_rng(5)
    fast, slow = FastSlam(config, fast_rng), ReferenceFastSlam(config, slow_rng)
    for control, observations in simulated_steps(seed=1, steps=5):
        fast.step(control, observations)
        slow.step(control, observations)
    assert fast_rng.random() == slow_rng.random()
