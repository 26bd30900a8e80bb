"""FastSlam behaviour: analytic cases, invariants, map growth, determinism."""
import dataclasses
import itertools
import math

import numpy as np
import pytest

from fastslam_robot.core import ConfigError, FastSlam, FastSlamConfig, Observations

ZERO_MOTION_NOISE = ((0.0, 0.0), (0.0, 0.0))


def rotation(heading):
    c, s = math.cos(heading), math.sin(heading)
    return np.array([[c, -s], [s, c]])


def body_frame(pose, landmark):
    """Report eqs. 4-5 without noise."""
    return rotation(pose[2]).T @ (np.asarray(landmark, dtype=float) - pose[:2])


def assert_spd(covariances):
    assert np.isfinite(covariances).all()
    np.testing.assert_array_equal(covariances[..., 0, 1], covariances[..., 1, 0])
    determinant = (covariances[..., 0, 0] * covariances[..., 1, 1]
                   - covariances[..., 0, 1] * covariances[..., 1, 0])
    assert (covariances[..., 0, 0] > 0).all() and (determinant > 0).all()


def test_predict_follows_the_motion_model_without_noise():
    slam = FastSlam(FastSlamConfig(num_particles=3, motion_noise=ZERO_MOTION_NOISE),
                    np.random.default_rng(0), initial_pose=(1.0, 2.0, 0.0))
    slam.predict((0.5, 0.25))  # eqs. 1-3 move along the previous heading, then turn
    slam.predict((0.5, 0.0))
    expected = (1.5 + 0.5 * math.cos(0.25), 2.0 + 0.5 * math.sin(0.25), 0.25)
    np.testing.assert_allclose(slam.poses, np.tile(expected, (3, 1)), atol=1e-15)


def test_predict_spreads_particles_with_the_motion_noise():
    noise = ((0.01, 0.002), (0.002, 0.0009))
    slam = FastSlam(FastSlamConfig(num_particles=20000, motion_noise=noise),
                    np.random.default_rng(1))
    slam.predict((0.0, 0.0))  # from heading 0: x picks up v1, heading picks up v2
    sample = np.cov(np.stack([slam.poses[:, 0], slam.poses[:, 2]]))
    # Standard error of a sample covariance of Gaussian draws: sqrt((s_ii s_jj + s_ij^2) / n).
    r = np.array(noise)
    standard_error = np.sqrt((np.outer(np.diag(r), np.diag(r)) + r ** 2) / slam.num_particles)
    assert (np.abs(sample - r) <= 4.0 * standard_error).all(), (sample - r) / standard_error


@pytest.mark.parametrize('joseph_form,log_weights',
                         list(itertools.product([True, False], repeat=2)))
def test_a_landmark_seen_repeatedly_from_a_known_pose_is_the_kalman_average(joseph_form,
                                                                            log_weights):
    q = np.array([[0.02, 0.006], [0.006, 0.01]])
    config = FastSlamConfig(num_particles=4, motion_noise=ZERO_MOTION_NOISE,
                            observation_noise=tuple(map(tuple, q)), joseph_form=joseph_form,
                            log_weights=log_weights)
    pose = np.array([1.0, -2.0, 0.7])
    truth = np.array([3.0, 0.5])
    slam = FastSlam(config, np.random.default_rng(2), initial_pose=pose)
    noise_rng = np.random.default_rng(3)
    world_measurements = []
    count = 400
    for _ in range(count):
        z = noise_rng.multivariate_normal(body_frame(pose, truth), q)
        world_measurements.append(pose[:2] + rotation(pose[2]) @ z)
        slam.step((0.0, 0.0), Observations(ids=[5], xy=[z]))
    estimate = slam.landmark_estimates()
    world_q = rotation(pose[2]) @ q @ rotation(pose[2]).T  # H^-1 Q H^-T
    # A static linear-Gaussian landmark: the posterior is the average with covariance Q_w / n.
    np.testing.assert_allclose(estimate.means[0], np.mean(world_measurements, axis=0),
                               atol=1e-9)
    np.testing.assert_allclose(estimate.covariances[0], world_q / count, rtol=1e-6)
    sigma = np.sqrt(np.diag(estimate.covariances[0]))
    assert (np.abs(estimate.means[0] - truth) < 3.0 * sigma).all()
    assert estimate.observation_counts.tolist() == [count]
    np.testing.assert_allclose(slam.weights, 0.25)


def circling_steps(steps, seed):
    """A robot circling (radius 3 m) inside a ring of landmarks, observing those ahead."""
    rng = np.random.default_rng(seed)
    angles = np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)
    landmarks = np.stack([4.5 * np.cos(angles), 4.5 * np.sin(angles)], axis=1)
    pose = np.array([3.0, 0.0, math.pi / 2])
    control = (0.1, 0.1 / 3.0)
    for _ in range(steps):
        pose = pose + [control[0] * math.cos(pose[2]), control[0] * math.sin(pose[2]),
                       control[1]]
        body = (landmarks - pose[:2]) @ rotation(pose[2])  # rows: Rot^T (m - p)
        visible = np.flatnonzero((np.hypot(*body.T) < 4.0) & (body[:, 0] > 0.0))
        noise = rng.normal(0.0, 0.1, (len(visible), 2))
        yield control, Observations(ids=visible, xy=body[visible] + noise)


@pytest.mark.slow
@pytest.mark.parametrize('config', [FastSlamConfig(num_particles=10),
                                    FastSlamConfig.as_in_report(num_particles=10)],
                         ids=['defaults', 'report'])
def test_covariances_stay_spd_and_weights_normalised_over_10000_steps(config):
    config = dataclasses.replace(config, motion_noise=((1e-4, 0.0), (0.0, 1e-5)))
    slam = FastSlam(config, np.random.default_rng(4), initial_pose=(3.0, 0.0, math.pi / 2))
    for control, observations in circling_steps(10000, seed=5):
        result = slam.step(control, observations)
        assert abs(slam.weights.sum() - 1.0) < 1e-12
        assert not result.degenerate_weights_recovered
    assert slam.num_landmarks == 12
    assert_spd(slam.landmark_covariances)
    assert np.isfinite(slam.landmark_means).all() and np.isfinite(slam.poses).all()
    assert_spd(slam.landmark_estimates().covariances)


def particles_that_disagree(seed=6):
    """Particles spread by motion noise whose weights an observation makes very uneven."""
    config = FastSlamConfig(num_particles=8, motion_noise=((0.05, 0.0), (0.0, 0.01)),
                            resampling='every_step', resampler='multinomial')
    slam = FastSlam(config, np.random.default_rng(seed))
    slam.update(Observations(ids=[1, 2], xy=[[2.0, 0.5], [1.0, -1.0]]))
    slam.predict((0.5, 0.0))
    slam.update(Observations(ids=[1, 2], xy=[[1.5, 0.5], [0.5, -1.0]]))
    return slam


def test_resampled_particles_own_their_arrays():
    slam = particles_that_disagree()
    before = (slam.poses, slam.landmark_means, slam.landmark_covariances)
    weights = slam.weights
    assert weights.max() > 0.25  # resampling will duplicate the best particle
    slam.resample()
    poses = slam.poses
    duplicates = [(i, j) for i, j in itertools.combinations(range(8), 2)
                  if (poses[i] == poses[j]).all()]
    assert duplicates
    after = (slam.poses, slam.landmark_means, slam.landmark_covariances)
    assert not np.shares_memory(before[0], after[0])
    for old, new in zip(before[1:], after[1:]):  # maps resampled in place: the views follow
        np.testing.assert_array_equal(old, new)
    for new in after:
        for i, j in itertools.combinations(range(8), 2):
            assert not np.shares_memory(new[i], new[j])
    np.testing.assert_allclose(slam.weights, 1.0 / 8)
    # A later update moves duplicated particles apart: each has its own landmark EKF.
    slam.predict((0.5, 0.0))
    slam.update(Observations(ids=[1], xy=[[1.0, 0.5]]))
    i, j = duplicates[0]
    assert not np.array_equal(slam.landmark_means[i, 0], slam.landmark_means[j, 0])


def test_same_seed_same_run_other_seed_other_run():
    def run(seed):
        slam = FastSlam(FastSlamConfig(num_particles=30, resampling='every_step'),
                        np.random.default_rng(seed), initial_pose=(3.0, 0.0, math.pi / 2))
        for control, observations in circling_steps(60, seed=8):
            slam.step(control, observations)
        return slam

    first, second, other = run(1), run(1), run(2)
    np.testing.assert_array_equal(first.poses, second.poses)
    np.testing.assert_array_equal(first.weights, second.weights)
    np.testing.assert_array_equal(first.landmark_covariances, second.landmark_covariances)
    assert not np.array_equal(first.poses, other.poses)


def test_arbitrary_ids_grow_the_map():
    config = FastSlamConfig(num_particles=5, motion_noise=ZERO_MOTION_NOISE, max_landmarks=100)
    slam = FastSlam(config, np.random.default_rng(9))
    result = slam.step((0.0, 0.0), Observations(ids=[7, 1000, 3, 7], xy=[[1.0, 0.0],
                                                                         [2.0, 1.0],
                                                                         [3.0, -1.0],
                                                                         [1.2, 0.0]]))
    assert result.new_landmarks == (7, 1000, 3) and result.updated_landmarks == ()
    assert slam.landmark_ids.tolist() == [7, 1000, 3]
    estimates = slam.landmark_estimates()
    assert estimates.ids.tolist() == [3, 7, 1000]
    assert estimates.observation_counts.tolist() == [1, 2, 1]
    np.testing.assert_allclose(estimates.means[1], [1.1, 0.0])  # two sequential updates
    assert slam.landmark_estimates([1000, 3]).ids.tolist() == [1000, 3]
    kept = slam.landmark_estimates()
    for first in range(10, 60, 10):  # 50 more ids: the arrays grow past their first size
        ids = np.arange(first, first + 10) * 11
        slam.step((0.0, 0.0), Observations(ids=ids, xy=np.tile([2.0, 2.0], (10, 1))))
    assert slam.num_landmarks == 53
    assert slam.landmark_means.shape == (5, 53, 2)
    again = slam.landmark_estimates([3, 7, 1000])
    np.testing.assert_array_equal(again.means, kept.means)
    np.testing.assert_array_equal(again.covariances, kept.covariances)
    result = slam.step((0.0, 0.0), Observations(ids=[1000, 4], xy=[[2.0, 1.0], [1.0, 1.0]]))
    assert result.new_landmarks == (4,) and result.updated_landmarks == (1000,)
    with pytest.raises(KeyError):
        slam.landmark_estimates([12345])


def test_per_observation_covariance_replaces_q():
    q = ((0.01, 0.0), (0.0, 0.01))
    heading = 0.4
    slam = FastSlam(FastSlamConfig(num_particles=2, motion_noise=ZERO_MOTION_NOISE,
                                   observation_noise=q),
                    np.random.default_rng(10), initial_pose=(0.0, 0.0, heading))
    own = np.array([[0.04, 0.01], [0.01, 0.02]])
    slam.update(Observations(ids=[1, 2], xy=[[1.0, 0.0], [2.0, 0.0]],
                             covariances=np.stack([own, np.full((2, 2), np.nan)]),
                             has_covariance=[True, False]))
    covs = slam.landmark_covariances[0]
    np.testing.assert_allclose(covs[0], rotation(heading) @ own @ rotation(heading).T,
                               atol=1e-15)  # H^-1 Q H^-T
    np.testing.assert_allclose(covs[1], q, atol=1e-15)


def test_underflowing_linear_weights_are_reset_with_the_flag():
    config = FastSlamConfig(num_particles=20, log_weights=False,
                            motion_noise=((0.01, 0.0), (0.0, 0.001)))
    slam = FastSlam(config, np.random.default_rng(11))
    tiny = np.diag([1e-10, 1e-10])[None]  # 10 micrometre standard deviation
    slam.step((0.5, 0.0), Observations(ids=[1], xy=[[2.0, 0.0]], covariances=tiny))
    # The same landmark 3 m away from where every particle has it.
    result = slam.step((0.5, 0.0), Observations(ids=[1], xy=[[1.5, 3.0]], covariances=tiny))
    assert result.degenerate_weights_recovered
    np.testing.assert_allclose(slam.weights, 1.0 / 20)
    assert np.isfinite(slam.landmark_means).all()
    assert_spd(slam.landmark_covariances)

    log_config = dataclasses.replace(config, log_weights=True)
    log_slam = FastSlam(log_config, np.random.default_rng(11))
    log_slam.step((0.5, 0.0), Observations(ids=[1], xy=[[2.0, 0.0]], covariances=tiny))
    result = log_slam.step((0.5, 0.0), Observations(ids=[1], xy=[[1.5, 3.0]], covariances=tiny))
    assert not result.degenerate_weights_recovered  # log weights keep the ranking
    assert abs(log_slam.weights.sum() - 1.0) < 1e-12


def test_log_weights_all_minus_infinity_are_reset_with_the_flag():
    slam = FastSlam(FastSlamConfig(num_particles=4), np.random.default_rng(12))
    slam._weight_values[:] = -np.inf  # no valid input gets there; the guard must still hold
    result = slam.step((0.1, 0.0), Observations(ids=[1], xy=[[1.0, 0.0]]))
    assert result.degenerate_weights_recovered
    np.testing.assert_allclose(slam.weights, 0.25)
    np.testing.assert_allclose(slam.log_weights, math.log(0.25))


def test_pose_estimate_uses_the_circular_mean_of_headings():
    slam = FastSlam(FastSlamConfig(num_particles=400, motion_noise=((1e-4, 0.0), (0.0, 4e-4))),
                    np.random.default_rng(13), initial_pose=(1.0, 1.0, math.pi - 0.01))
    slam.predict((0.1, 0.0))
    headings = slam.poses[:, 2]
    assert (headings > 0).any() and (headings < 0).any()  # the cloud straddles +-pi
    mean, cov = slam.pose_estimate()
    w = slam.weights
    assert mean[2] == pytest.approx(math.atan2(w @ np.sin(headings), w @ np.cos(headings)))
    assert abs(abs(mean[2]) - math.pi) < 0.02
    assert cov[2, 2] == pytest.approx(4e-4, rel=0.2)  # wrapped residuals, not ~pi^2
    np.testing.assert_allclose(cov, cov.T)


def test_ess_policy_resamples_only_below_the_threshold():
    slam = particles_that_disagree()
    config = dataclasses.replace(slam.config, resampling='ess', ess_threshold=0.5)
    calm = FastSlam(config, np.random.default_rng(14))
    assert not calm.step((0.0, 0.0), Observations.empty()).resampled
    result = slam.resample_if_needed()
    assert result.resampled  # every_step
    assert result.effective_sample_size < 8
    assert result.updated_landmarks == (1, 2) and result.new_landmarks == (1, 2)


def test_report_configuration():
    config = FastSlamConfig.as_in_report(num_particles=50)
    assert (config.resampling, config.resampler, config.log_weights, config.joseph_form,
            config.external_estimate_mode) == ('every_step', 'multinomial', False, False,
                                               'replace')
    assert config.num_particles == 50
    defaults = FastSlamConfig()
    assert (defaults.resampling, defaults.ess_threshold, defaults.resampler,
            defaults.log_weights, defaults.joseph_form) == ('ess', 0.5, 'systematic', True, True)


@pytest.mark.parametrize('field,value', [
    ('num_particles', 0), ('num_particles', 2.5), ('max_landmarks', 0),
    ('motion_noise', ((-1.0, 0.0), (0.0, 1.0))), ('motion_noise', ((1.0, 0.5), (0.0, 1.0))),
    ('observation_noise', ((0.0, 0.0), (0.0, 1.0))), ('observation_noise', ((1.0, 0.0),)),
    ('new_landmark_weight', 0.0), ('resampling', 'sometimes'), ('resampler', 'stratified'),
    ('ess_threshold', 0.0), ('ess_threshold', 1.5), ('log_weights', 'yes'),
    ('external_estimate_mode', 'average'), ('max_observation_range_m', math.inf),
    ('max_step_distance_m', -1.0)])
def test_invalid_configuration_is_rejected(field, value):
    with pytest.raises(ConfigError) as error:
        FastSlamConfig(**{field: value}).validate()
    assert error.value.field == field
    with pytest.raises(ConfigError):
        FastSlam(FastSlamConfig(**{field: value}), np.random.default_rng(0))


def test_the_pieces_compose_to_a_step():
    config = FastSlamConfig(num_particles=30)
    whole = FastSlam(config, np.random.default_rng(15), initial_pose=(3.0, 0.0, math.pi / 2))
    pieces = FastSlam(config, np.random.default_rng(15), initial_pose=(3.0, 0.0, math.pi / 2))
    for control, observations in circling_steps(80, seed=16):
        expected = whole.step(control, observations)
        pieces.predict(control)
        update = pieces.update(observations)
        result = pieces.resample_if_needed()
        assert result == expected
        assert update.new_landmarks == result.new_landmarks
        assert update.updated_landmarks == result.updated_landmarks
    np.testing.assert_array_equal(whole.poses, pieces.poses)
    np.testing.assert_array_equal(whole.landmark_means, pieces.landmark_means)
    assert pieces.resample_if_needed().new_landmarks == ()  # reported once
