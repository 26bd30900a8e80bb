"""The default configuration is consistent on the simulator, and fusion does not hurt.

The runs are the system's estimation without DDS (fastslam_bringup.offline, equal to a
recorded synchronous run: tests/test_offline_pipeline.py), evaluated as a recorded run is.
Thresholds are those docs/consistency.md states; today's figures clear them with a margin
that a real regression (a planted bug, a configuration that no longer carries the pose's
uncertainty into the map) does not.

The NEES bands are two-sided. Above: issue 22's bounds of honesty (pose 3.8, landmarks 2.6,
ideal 3 and 2): a filter more confident than that is overconfident. Below: three standard
errors (over the robot-seeds) under today's means, which are conservative (over seeds 1-10
of paper_two_robots: pose NEES 1.78, standard error 0.16; landmarks 0.64, 0.10): a change
that makes the covariances larger still fails, and honest ones (issue 22's lower bounds, 2.2
and 1.4) are not reached yet.
"""
import numpy as np
import pytest
from fastslam_bringup import offline

PAPER_SEEDS = tuple(range(1, 11))
FOUR_ROBOT_SEEDS = (1, 2, 3)
SHIPPED_SEED = 7  # every shipped scenario's own seed


def mean_summary(scenario, seeds, strategy='covariance_intersection', **overrides):
    """Each SUMMARY_KEYS value averaged over the seeds and the robots."""
    rows = [values for seed in seeds for values in offline.summary_rows(
        offline.scenario_run(scenario, seed, strategy=strategy, overrides=overrides)).values()]
    return dict(zip(offline.SUMMARY_KEYS, np.nanmean(np.array(rows, dtype=float), axis=0)))


@pytest.fixture(scope='module')
def paper_default():
    return mean_summary('paper_two_robots', PAPER_SEEDS)


def test_the_pose_is_inside_its_95_percent_bound_at_90_percent_of_the_steps(paper_default):
    assert paper_default['pose_nees_within_95'] >= 0.90
    assert 1.3 <= paper_default['pose_nees_mean'] <= 3.8  # ideal 3 (module docstring)


def test_final_map_landmarks_are_inside_their_bound_at_90_percent(paper_default):
    assert paper_default['landmark_nees_within_95'] >= 0.90
    assert 0.35 <= paper_default['landmark_nees_mean'] <= 2.6  # ideal 2 (module docstring)


def test_accuracy_does_not_pay_for_it(paper_default):
    assert paper_default['shared_landmark_rmse_m'] <= 0.085
    assert paper_default['pose_rmse_m'] <= 0.150


def test_four_robots_are_consistent_too():
    summary = mean_summary('four_robots', FOUR_ROBOT_SEEDS)
    assert summary['pose_nees_within_95'] >= 0.90
    assert summary['landmark_nees_within_95'] >= 0.90
    # (seeds 1-3: pose NEES 2.56, standard error 0.56; landmarks 1.27, 0.27)
    assert 1.0 <= summary['pose_nees_mean'] <= 3.8
    assert 0.45 <= summary['landmark_nees_mean'] <= 2.6


def test_the_reports_configuration_stays_available_and_is_overconfident():
    report = dict(proposal='fastslam1', reported_covariance='particles',
                  resampling='every_step', resampler='multinomial', log_weights=False,
                  joseph_form=False, external_estimate_mode='replace')
    summary = mean_summary('paper_two_robots', PAPER_SEEDS[:2], strategy='mean', **report)
    assert summary['landmark_nees_within_95'] < 0.5  # what docs/consistency.md measured


@pytest.mark.parametrize('scenario', ['paper_two_robots', 'four_robots', 'eight_robots'])
def test_fusion_does_not_make_any_robot_worse_than_alone(scenario):
    alone = offline.summary_rows(offline.scenario_run(scenario, SHIPPED_SEED, strategy='none'))
    fused = offline.summary_rows(offline.scenario_run(scenario, SHIPPED_SEED))
    for robot in alone:
        allowed = 1.05 * alone[robot][0] + 0.01  # pose RMSE: 5 % + 1 cm
        assert fused[robot][0] <= allowed, (robot, alone[robot][0], fused[robot][0])
