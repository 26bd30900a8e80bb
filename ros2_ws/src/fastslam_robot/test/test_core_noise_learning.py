"""Noise learned from re-sighted landmarks (core/noise_learning.py)."""
import math

import numpy as np
import pytest
from fastslam_robot.core import FastSlam, FastSlamConfig, Observations
from fastslam_robot.core.noise_learning import (MAX_ERROR_MOTION_FACTOR, MIN_FACTOR,
                                                ControlLog, NoiseLearner,
                                                error_motion_factor, factor_in_use)
from fastslam_robot.core.robot_loop import RobotLoop

TOLD_R = np.diag([1e-4, 1e-5])
TOLD_Q = 0.01 * np.eye(2)
LANDMARKS = np.array([[x, y] for x in np.arange(-6.0, 7.0, 2.0) for y in (-3.0, -1.0, 1.0, 3.0)])


def circle_run(seed, r_scale, q_scale, steps=500, noise_free=False):
    """A robot on a circle through a field of landmarks: (controls (T, 2), sightings per step
    (ids, xy)), the motion noise r_scale x TOLD_R and the sensor's q_scale x TOLD_Q."""
    rng = np.random.default_rng(seed)
    control = np.array([0.1, 2 * math.pi / 250])
    pose = np.array([0.0, -4.0, 0.0])
    controls, sightings = [], []
    r_factor = np.linalg.cholesky(r_scale * TOLD_R)
    q_factor = np.linalg.cholesky(q_scale * TOLD_Q)
    for _ in range(steps):
        noise = np.zeros(2) if noise_free else r_factor @ rng.standard_normal(2)
        d, dth = control + noise
        pose = np.array([pose[0] + d * math.cos(pose[2]), pose[1] + d * math.sin(pose[2]),
                         pose[2] + dth])
        c, s = math.cos(pose[2]), math.sin(pose[2])
        relative = (LANDMARKS - pose[:2]) @ np.array([[c, -s], [s, c]])
        seen = np.flatnonzero((np.hypot(*relative.T) <= 4.0) & (relative[:, 0] >= 0.0))
        xy = relative[seen] + (0.0 if noise_free else
                               rng.standard_normal((len(seen), 2)) @ q_factor.T)
        controls.append(control)
        sightings.append((seen, xy))
    return np.array(controls), sightings


def learn(controls, sightings):
    learner = NoiseLearner((0.0, -4.0, 0.0), TOLD_R)
    for control, (ids, xy) in zip(controls, sightings):
        learner.add_controls([control])
        learner.observe(ids, xy, np.tile(TOLD_Q, (len(ids), 1, 1)))
    return learner.estimate


def test_the_motion_sums_equal_the_sum_over_the_controls():
    """ControlLog.motion against the plain sum of t t^T R_dd + n n^T R_tt + (t n^T + n t^T)
    R_dt over the controls, with R(u) = R + diag(per_m) |d| + diag(per_rad) |dth|."""
    rng = np.random.default_rng(1)
    told = np.array([[2e-4, 3e-5, 1e-5], [1e-3, 0.0, 2e-4], [5e-4, 0.0, 3e-3]])
    log = ControlLog((0.5, -1.0, 0.3), told)
    controls = np.column_stack([rng.uniform(0.0, 0.2, 40), rng.uniform(-0.3, 0.3, 40)])
    log.add(controls[:15])
    log.add(controls[15:])
    poses, (x, y, th) = [], (0.5, -1.0, 0.3)
    for d, dth in controls:
        heading = (math.cos(th), math.sin(th))
        x, y, th = x + d * heading[0], y + d * heading[1], th + dth
        poses.append((np.array(heading), np.array([x, y]), d, dth))
    m = np.array([[2.0, 1.5], [-1.0, 4.0]])
    first, last = np.array([3, 10]), np.array([30, 40])
    got = log.motion(first, last, m)
    for k in range(2):
        expected = np.zeros((2, 2))
        for t, p, d, dth in poses[first[k]:last[k]]:
            dd, dt, tt = told[0] + told[1] * abs(d) + told[2] * abs(dth)
            n = np.array([-(m[k] - p)[1], (m[k] - p)[0]])
            expected += dd * np.outer(t, t) + tt * np.outer(n, n) + dt * (
                np.outer(t, n) + np.outer(n, t))
        np.testing.assert_allclose(got[k], expected, rtol=1e-9, atol=1e-15)


def test_noise_free_sightings_teach_a_smaller_noise_down_to_the_floor():
    controls, sightings = circle_run(0, 1.0, 1.0, noise_free=True)
    estimate = learn(controls, sightings)
    assert estimate.pairs > 1000
    assert abs(estimate.observation_estimate) < 1e-9
    assert estimate.observation_scale == MIN_FACTOR  # rejected: smaller, but not zero


@pytest.mark.parametrize('q_scale', [0.25, 4.0])
def test_a_sensor_noise_four_times_off_is_learned(q_scale):
    """Told half or twice the sensor's standard deviation, the learner finds the factor to
    within 15 % over 500 steps and the filter takes it (or, smaller, its upper bound)."""
    for seed in (1, 2, 3):
        estimate = learn(*circle_run(seed, 1.0, q_scale))
        assert estimate.observation_estimate == pytest.approx(q_scale, rel=0.15)
        if q_scale > 1.0:  # larger: taken as learned
            assert estimate.observation_scale == estimate.observation_estimate
        else:  # smaller: the upper end of its interval, below the told
            assert estimate.observation_estimate < estimate.observation_scale < 1.0


def test_the_told_noise_stays_when_the_data_do_not_reject_it():
    kept = [learn(*circle_run(seed, 1.0, 1.0)).observation_scale == 1.0 for seed in range(6)]
    assert sum(kept) >= 5


def test_a_larger_motion_noise_than_told_is_taken_where_it_shows():
    """Told half the motion noise's standard deviation (a quarter of its variance), with a
    precise sensor the gaps between sightings show it and the learned factor is used."""
    for seed in (1, 2, 3):
        estimate = learn(*circle_run(seed, 4.0, 0.25))
        assert estimate.motion_scale == estimate.motion_estimate
        assert estimate.motion_estimate == pytest.approx(4.0, rel=0.5)


def test_where_the_sensor_hides_the_motion_noise_it_stays_as_told():
    """The report's world: 1 cm per step against 10 cm of sensor noise. A robot's path holds
    too few independent samples of the motion noise to tell it from the told one."""
    kept = [learn(*circle_run(seed, 1.0, 1.0)).motion_scale == 1.0 for seed in range(6)]
    assert sum(kept) >= 5


def test_the_factor_in_use_replaces_the_told_only_outside_its_interval():
    assert factor_in_use(1.3, 0.2, 10) == 1.0
    assert factor_in_use(3.0, 0.2, 10) == 3.0
    assert factor_in_use(0.3, 0.1, 10) == pytest.approx(0.3 + 2.228 * 0.1)
    assert factor_in_use(3.0, 0.9, 2) == 1.0  # 3 standard errors, but 2 dof: t = 4.30
    assert factor_in_use(math.nan, 0.1, 5) == factor_in_use(2.0, math.nan, 5) == 1.0


def learn_until(controls, sightings, steps):
    """The learner's estimate after each of the first ``steps`` steps."""
    learner, estimates = NoiseLearner((0.0, -4.0, 0.0), TOLD_R), []
    for control, (ids, xy) in list(zip(controls, sightings))[:steps]:
        learner.add_controls([control])
        estimates.append(learner.observe(ids, xy, np.tile(TOLD_Q, (len(ids), 1, 1))))
    return estimates


def test_the_covariance_takes_a_larger_motion_noise_long_before_the_particles_do():
    """Told half the motion noise's standard deviation in the report's world, the particles
    keep the told noise for most of a run (the data do not reject it yet: test above); the
    error model takes the estimate from its first pairs on."""
    for seed in range(4):
        estimates = learn_until(*circle_run(seed, 4.0, 1.0), 250)
        late = estimates[100:]
        assert all(e.error_motion_scale >= e.motion_scale for e in estimates)
        assert np.mean([e.error_motion_scale for e in late]) > 2.0, seed
        assert np.mean([e.motion_scale for e in late]) < 2.0, seed


def test_a_noisier_sensor_than_told_is_taken_within_the_first_steps_a_sharper_one_later():
    """Before three blocks (130 steps) give the sensor factor's standard error, the cautious
    one from the information decides, and only for a noisier sensor than told."""
    for seed in range(3):
        noisier = learn_until(*circle_run(seed, 1.0, 4.0), 30)[-1]
        assert math.isnan(noisier.motion_error)  # before the blocks
        assert noisier.observation_scale == noisier.observation_estimate > 3.0, seed
        told = learn_until(*circle_run(seed, 1.0, 1.0), 120)
        assert all(e.observation_scale == 1.0 for e in told), seed
        sharper = learn_until(*circle_run(seed, 1.0, 0.25), 120)
        assert all(e.observation_scale == 1.0 for e in sharper), seed
        assert learn(*circle_run(seed, 1.0, 0.25)).observation_scale < 0.5, seed


def test_the_error_models_factor_is_the_larger_one_and_capped():
    assert error_motion_factor(1.0, 2.5) == 2.5
    assert error_motion_factor(1.0, 0.4) == error_motion_factor(1.0, -7.0) == 1.0
    assert error_motion_factor(0.3, 0.2) == 0.3  # the particles' factor when the data say less
    assert error_motion_factor(3.0, 2.0) == 3.0
    assert error_motion_factor(1.0, 50.0) == MAX_ERROR_MOTION_FACTOR
    assert error_motion_factor(1.0, math.nan) == 1.0


def test_a_larger_error_motion_noise_changes_the_covariance_and_no_particle():
    config = FastSlamConfig(num_particles=30, motion_noise=tuple(map(tuple, TOLD_R)),
                            observation_noise=tuple(map(tuple, TOLD_Q))).validate()
    filters = [FastSlam(config, np.random.default_rng(5)) for _ in range(3)]
    filters[1].set_noise_scales(1.0, 1.0, 4.0)
    filters[2].set_noise_scales(1.0, 1.0, 0.5)  # not larger: nothing changes
    controls, sightings = circle_run(4, 4.0, 1.0, steps=80)
    for control, (ids, xy) in zip(controls, sightings):
        for slam in filters:
            slam.step(control, Observations(ids=ids, xy=xy))
    np.testing.assert_array_equal(filters[1].poses, filters[0].poses)
    np.testing.assert_array_equal(filters[2].pose_estimate()[1], filters[0].pose_estimate()[1])
    told, larger = (np.trace(slam.pose_estimate()[1][:2, :2]) for slam in filters[:2])
    assert larger > 1.5 * told
    assert (filters[1].error_motion_scale, filters[0].error_motion_scale) == (4.0, 1.0)


def test_noise_scales_of_one_change_nothing_and_others_equal_a_filter_told_so():
    config = FastSlamConfig(num_particles=30, motion_noise=tuple(map(tuple, TOLD_R)),
                            observation_noise=tuple(map(tuple, TOLD_Q))).validate()
    told_twice = FastSlamConfig(num_particles=30, motion_noise=tuple(map(tuple, 3 * TOLD_R)),
                                observation_noise=tuple(map(tuple, 2 * TOLD_Q))).validate()
    filters = [FastSlam(config, np.random.default_rng(5)),
               FastSlam(config, np.random.default_rng(5)),
               FastSlam(told_twice, np.random.default_rng(5))]
    filters[0].set_noise_scales(1.0, 1.0)
    filters[1].set_noise_scales(2.0, 3.0)
    controls, sightings = circle_run(4, 1.0, 1.0, steps=60)
    for control, (ids, xy) in zip(controls, sightings):
        for slam in filters:
            slam.step(control, Observations(ids=ids, xy=xy))
    plain = FastSlam(config, np.random.default_rng(5))
    for control, (ids, xy) in zip(controls, sightings):
        plain.step(control, Observations(ids=ids, xy=xy))
    np.testing.assert_array_equal(filters[0].poses, plain.poses)
    np.testing.assert_allclose(filters[1].poses, filters[2].poses, atol=1e-12)
    np.testing.assert_allclose(filters[1].pose_estimate()[1], filters[2].pose_estimate()[1],
                               rtol=1e-9)
    assert filters[1].noise_scales == (2.0, 3.0)


def test_the_robot_loop_learns_and_tells_its_filter():
    config = FastSlamConfig(num_particles=20, motion_noise=tuple(map(tuple, TOLD_R)),
                            observation_noise=tuple(map(tuple, TOLD_Q)),
                            learn_noise=True).validate()
    loop = RobotLoop(config, np.random.default_rng(2), 'robot1')
    controls, sightings = circle_run(7, 1.0, 4.0, steps=300)
    pose, t = np.array([0.0, -4.0, 0.0]), 1.0
    loop.add_odometry(t, pose)
    for k, (control, (ids, xy)) in enumerate(zip(controls, sightings)):
        pose = pose + [control[0] * math.cos(pose[2]), control[0] * math.sin(pose[2]),
                       control[1]]
        t += 0.1
        loop.add_odometry(t, pose)
        loop.queue_observations(t, k, Observations(ids=ids, xy=xy))
        loop.run_step()
    assert loop.noise.estimate.observation_estimate == pytest.approx(4.0, rel=0.2)
    assert loop.slam.noise_scales[0] == loop.noise.estimate.observation_scale > 3.0
