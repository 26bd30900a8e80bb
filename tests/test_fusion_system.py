"""Multi-robot FastSLAM across real processes: the report's claims and the system's guarantees.

Each test runs the simulator, one FastSLAM node per robot, the broker and the recorder as
separate processes over DDS (run_scenario), on a domain of its own, and reads the bags.
"""
import numpy as np
import pytest
from fastslam_bringup.evaluation import read_run, summarize
from run_helpers import map_rows, messages, pose_rows, run_scenario

STRATEGIES = ('mean', 'inverse_covariance', 'covariance_intersection')
PAPER_SEEDS = (1, 2, 3, 4, 5)
STEPS = 500


def test_disjoint_robots_with_fusion_behave_exactly_as_alone(ros_env, tmp_path):
    alone = run_scenario(ros_env, tmp_path / 'alone', '--scenario', 'two_robots_disjoint',
                         '--fusion', 'none', '--no-evaluate')
    for strategy in ('mean', 'covariance_intersection'):
        fused = run_scenario(ros_env, tmp_path / strategy, '--scenario', 'two_robots_disjoint',
                             '--fusion', strategy, '--no-evaluate')
        fused_maps = messages(fused, '/fleet/fused_landmarks')
        assert len(fused_maps) >= STEPS and all(not m.landmarks for m in fused_maps)
        for robot in ('robot1', 'robot2'):
            np.testing.assert_array_equal(pose_rows(fused, robot), pose_rows(alone, robot))
            np.testing.assert_array_equal(map_rows(fused, robot), map_rows(alone, robot))


def test_synchronous_runs_are_deterministic(ros_env, tmp_path):
    runs = [run_scenario(ros_env, tmp_path / f'run{i}', '--scenario', 'paper_two_robots',
                         '--fusion', 'covariance_intersection', '--seed', '3', '--no-evaluate')
            for i in range(2)]
    for robot in ('robot1', 'robot2'):
        np.testing.assert_array_equal(pose_rows(runs[0], robot), pose_rows(runs[1], robot))
        np.testing.assert_array_equal(map_rows(runs[0], robot), map_rows(runs[1], robot))
    fused = [[(e.landmark_id, e.x, e.y, *e.covariance) for m in messages(run, '/fleet/fused_landmarks')
              for e in m.landmarks] for run in runs]
    assert fused[0] == fused[1] and len(fused[0]) > 0


def test_nothing_is_dropped_in_synchronous_mode(ros_env, tmp_path):
    run = run_scenario(ros_env, tmp_path / 'run', '--scenario', 'paper_two_robots',
                       '--fusion', 'inverse_covariance', '--no-evaluate')
    counts = read_run(run).message_counts
    assert counts['/clock'] == STEPS + 1
    assert counts['/fleet/landmark_estimates'] == 2 * STEPS
    assert counts['/fleet/fused_landmarks'] == STEPS
    # Each step's fused map carries the stamp of the robots' reports of it, exactly.
    report_stamps = {(m.step, m.header.stamp.sec, m.header.stamp.nanosec)
                     for m in messages(run, '/fleet/landmark_estimates')}
    assert len(report_stamps) == STEPS
    assert {(m.step, m.header.stamp.sec, m.header.stamp.nanosec)
            for m in messages(run, '/fleet/fused_landmarks')} == report_stamps
    for robot in ('robot1', 'robot2'):
        assert counts[f'/{robot}/odom'] == STEPS + 1
        assert counts[f'/{robot}/landmark_observations'] == STEPS
        for output in ('pose', 'landmarks', 'status'):
            assert counts[f'/{robot}/{output}'] == STEPS, output
        for output in ('path', 'particles', 'landmark_markers'):
            assert counts[f'/{robot}/{output}'] == STEPS // 10, output
        statuses = messages(run, f'/{robot}/status')
        assert [s.step for s in statuses] == list(range(STEPS))
        assert statuses[-1].steps_processed == STEPS
        assert sum(statuses[-1].rejected_counts) == 0
        assert statuses[-1].broker_wait_timeouts == 0


@pytest.fixture(scope='module')
def paper_runs(tmp_path_factory, module_ros_env):
    """paper_two_robots over five seeds, alone and with each strategy: summaries and poses."""
    env = module_ros_env
    root = tmp_path_factory.mktemp('paper')
    results = {}
    for fusion in ('none', *STRATEGIES):
        for seed in PAPER_SEEDS:
            run = run_scenario(env, root / f'{fusion}_{seed}', '--scenario', 'paper_two_robots',
                               '--fusion', fusion, '--seed', str(seed), '--no-evaluate')
            results[fusion, seed] = (summarize(read_run(run)), run)
    return results


@pytest.mark.parametrize('strategy', STRATEGIES)
def test_fusion_lowers_the_error_of_landmarks_both_robots_observed(paper_runs, strategy):
    def shared_error(fusion):
        return np.mean([robot['shared_landmark_rmse_m'] for seed in PAPER_SEEDS
                        for robot in paper_runs[fusion, seed][0]['robots'].values()])
    assert shared_error(strategy) < shared_error('none')


@pytest.mark.parametrize('strategy', STRATEGIES)
def test_first_140_steps_are_identical_with_and_without_fusion(paper_runs, strategy):
    for seed in PAPER_SEEDS:
        alone, fused = paper_runs['none', seed][1], paper_runs[strategy, seed][1]
        for robot in ('robot1', 'robot2'):
            np.testing.assert_array_equal(pose_rows(fused, robot)[:140],
                                          pose_rows(alone, robot)[:140])
        first_common = paper_runs[strategy, seed][0]['first_common_landmark_step']
        assert 140 <= first_common <= 200
