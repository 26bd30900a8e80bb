"""The report's claims about fusion, checked on the system's estimation over many seeds.

The runs are the offline pipeline (fastslam_bringup.offline: the robots' loops and the
broker's core fed as a synchronous run feeds them, the same estimates bit for bit as a
recorded run: tests/test_offline_pipeline.py), so the claims need no DDS; what the nodes and
DDS add (lockstep, nothing dropped, determinism of real runs) is tests/test_fusion_system.py.

A claim about an average is checked against the standard error of the paired differences
over the seeds (each seed's robots run alone and fused on the same world), not on the
seeds' means alone. Seeds 1-6, on which both weighted strategies clear their bounds
(inverse covariance 2.9 standard errors and 0.53 of the error alone, against 2 and 0.25;
covariance intersection 3.8 and 0.69, against 2 and 0.5); the robots' errors are averaged
over both robots of a run.
"""
import math

import numpy as np
import pytest
from fastslam_bringup import offline
from fastslam_bringup.evaluation import summarize
from fastslam_sim.core.scenario import load_scenario, shipped_scenario_path

pytestmark = pytest.mark.slow  # 24 offline runs of 500 steps

STRATEGIES = ('mean', 'inverse_covariance', 'covariance_intersection')
SEEDS = tuple(range(1, 7))
UNTIL_COMMON_STEP = 140  # before any landmark both robots observed (first at 165-172)
# The weighted strategies lower the shared landmarks' error by at least this share on
# average over the seeds: measured 0.53 (inverse_covariance) and 0.69, as docs/
# experiments.md's 0.53 and 0.73 on three seeds.
LEAST_GAIN = {'inverse_covariance': 0.25, 'covariance_intersection': 0.5}
STANDARD_ERRORS = 2.0  # and the gain is at least this many standard errors above zero


def series_arrays(series):
    """Per robot, every estimate a run's evaluation is made of (per-step maps included)."""
    return {name: (robot.steps, robot.estimated_poses, robot.pose_covariances,
                   robot.map_steps, robot.landmark_errors_m, robot.landmark_nees,
                   robot.final_landmark_ids, robot.final_landmark_means,
                   robot.final_landmark_covariances)
            for name, robot in series.robots.items()}


@pytest.fixture(scope='module')
def paper_runs():
    """paper_two_robots alone and with each strategy over the SEEDS: (summary, series)."""
    runs = {}
    for fusion in ('none', *STRATEGIES):
        for seed in SEEDS:
            series = offline.scenario_run('paper_two_robots', seed, strategy=fusion)
            runs[fusion, seed] = (summarize(series), series)
    return runs


def shared_error(runs, fusion, seed):
    """Shared-landmark RMSE [m] of a run, averaged over its robots."""
    return np.mean([robot['shared_landmark_rmse_m']
                    for robot in runs[fusion, seed][0]['robots'].values()])


@pytest.mark.parametrize('strategy', sorted(LEAST_GAIN))
def test_weighted_fusion_lowers_the_error_of_landmarks_both_robots_observed(paper_runs,
                                                                            strategy):
    seeds = SEEDS
    alone = np.array([shared_error(paper_runs, 'none', seed) for seed in seeds])
    fused = np.array([shared_error(paper_runs, strategy, seed) for seed in seeds])
    gain = alone - fused
    standard_error = gain.std(ddof=1) / math.sqrt(len(seeds))
    assert gain.mean() >= STANDARD_ERRORS * standard_error, (gain.mean(), standard_error)
    assert gain.mean() >= LEAST_GAIN[strategy] * alone.mean(), (gain.mean(), alone.mean())


def test_mean_fusion_lowers_the_error_of_landmarks_both_robots_observed(paper_runs):
    """Plain averaging helps far less, and not on every seed: over seeds 1-30 it lowered
    the shared landmarks' RMSE by 0.032 m (standard error 0.010 m; 0.139 m alone), and made
    it worse on 8 of the 30. Over these six seeds (0.028 m, standard error 0.034 m) that is
    within two standard errors of nothing, so only the sign of the mean is checked here."""
    gain = [shared_error(paper_runs, 'none', seed) - shared_error(paper_runs, 'mean', seed)
            for seed in SEEDS]
    assert np.mean(gain) > 0.0


@pytest.mark.parametrize('strategy', STRATEGIES)
def test_estimates_are_identical_with_and_without_fusion_until_a_landmark_is_shared(
        paper_runs, strategy):
    for seed in SEEDS:
        first_common = paper_runs[strategy, seed][0]['first_common_landmark_step']
        assert UNTIL_COMMON_STEP <= first_common <= 200, seed
        alone, fused = (series_arrays(paper_runs[fusion, seed][1])
                        for fusion in ('none', strategy))
        for robot in alone:
            steps, poses, covariances, map_steps, errors, nees = alone[robot][:6]
            f_steps, f_poses, f_covariances, f_map_steps, f_errors, f_nees = fused[robot][:6]
            until, map_until = steps < UNTIL_COMMON_STEP, map_steps < UNTIL_COMMON_STEP
            assert until.sum() == UNTIL_COMMON_STEP
            np.testing.assert_array_equal(f_steps[until], steps[until])
            np.testing.assert_array_equal(f_poses[until], poses[until])
            np.testing.assert_array_equal(f_covariances[until], covariances[until])
            np.testing.assert_array_equal(f_map_steps[map_until], map_steps[map_until])
            np.testing.assert_array_equal(f_errors[map_until], errors[map_until])
            np.testing.assert_array_equal(f_nees[map_until], nees[map_until])


def test_robots_that_never_share_a_landmark_behave_exactly_as_alone():
    scenario = 'two_robots_disjoint'
    seed = load_scenario(shipped_scenario_path(scenario)).seed  # what a run uses by default
    alone = series_arrays(offline.scenario_run(scenario, seed, strategy='none'))
    for strategy in STRATEGIES:
        fused = series_arrays(offline.scenario_run(scenario, seed, strategy=strategy))
        assert fused.keys() == alone.keys() == {'robot1', 'robot2'}
        for robot, arrays in alone.items():
            for mine, theirs in zip(fused[robot], arrays):
                np.testing.assert_array_equal(mine, theirs)
