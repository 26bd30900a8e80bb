"""Run evaluation from a bag: every metric against a hand-computed value, the files that
evaluate_run writes, and a clear error for bad bags."""
import dataclasses
import json
import math
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import fastslam_bringup
import synthetic_bag_helper as synthetic
from fastslam_bringup import evaluate_run, evaluation
from fastslam_sim.core.scenario import load_scenario, shipped_scenario_path
from fastslam_sim.core.world import simulate

REQUIRED_KEYS = {'scenario', 'seed', 'particles', 'fusion', 'steps', 'wall_s', 'steps_per_s',
                 'first_common_landmark_step', 'messages', 'robots'}
REQUIRED_ROBOT_KEYS = {'pose_rmse_m', 'final_pose_error_m', 'landmark_rmse_m',
                       'shared_landmark_rmse_m', 'landmarks_seen'}
RUN_YAML = {'scenario': 'paper_two_robots', 'seed': 7, 'particles': 100, 'fusion': 'mean',
            'fusion_mode': 'information_update', 'robots': ['robot1', 'robot2'], 'steps': 6,
            'wall_s': 3.0, 'robot_parameters': {'robot1': {'alpha': 1.0}}}


@pytest.fixture(scope='module')
def reference_bag(tmp_path_factory):
    return synthetic.reference_bag(tmp_path_factory.mktemp('reference') / 'run')


@pytest.fixture(scope='module')
def series(reference_bag):
    return evaluation.read_run(reference_bag)


@pytest.fixture(scope='module')
def summary(series):
    return evaluation.summarize(series)


# --------------------------------------------------------------------------- poses
def test_constant_offset_gives_that_rmse_and_final_error(summary):
    robot1 = summary['robots']['robot1']
    assert robot1['pose_rmse_m'] == pytest.approx(0.3)
    assert robot1['final_pose_error_m'] == pytest.approx(0.3)
    assert robot1['max_pose_error_m'] == pytest.approx(0.3)


def test_alternating_errors_give_their_rms(summary):
    robot2 = summary['robots']['robot2']
    assert robot2['pose_rmse_m'] == pytest.approx(math.sqrt((0.3 ** 2 + 0.4 ** 2) / 2))
    assert robot2['final_pose_error_m'] == pytest.approx(0.4)  # step 5 is odd


def test_heading_error_is_wrapped_across_pi(series, summary):
    # truth pi - 0.05, estimate -pi + 0.05: 0.1 rad apart, not 2 pi - 0.1
    np.testing.assert_allclose(series.robots['robot1'].heading_error_rad, 0.1, atol=1e-9)
    assert summary['robots']['robot1']['heading_rmse_rad'] == pytest.approx(0.1)
    assert summary['robots']['robot1']['final_heading_error_rad'] == pytest.approx(0.1)


def test_poses_are_matched_by_stamp_and_the_last_estimate_of_a_stamp_counts(series):
    robot1 = series.robots['robot1']
    np.testing.assert_array_equal(robot1.steps, np.arange(synthetic.STEPS))
    np.testing.assert_allclose(robot1.stamps_s,
                               [synthetic.step_stamp_ns(k) * 1e-9 for k in range(6)])
    # the prediction logged first at each stamp is 5 m off; the update replaces it
    np.testing.assert_allclose(robot1.position_error_m, 0.3)
    assert robot1.true_path.shape == (synthetic.STEPS + 1, 3)  # the start pose first
    np.testing.assert_allclose(robot1.true_path[0], synthetic.robot1_true_pose(-1))


def test_wrap_angle_range():
    np.testing.assert_allclose(evaluation.wrap_angle([np.pi, -np.pi, 3 * np.pi, 0.5]),
                               [-np.pi, -np.pi, -np.pi, 0.5])


# ----------------------------------------------------------------------- landmarks
def test_landmark_error_is_nan_until_the_landmark_is_mapped(series):
    robot1 = series.robots['robot1']
    np.testing.assert_array_equal(robot1.map_steps, np.arange(synthetic.STEPS))
    errors = robot1.landmark_errors_m  # columns: ids 1, 2, 3, 4
    np.testing.assert_allclose(errors[:, 0], 0.5)
    np.testing.assert_allclose(errors[:, 1], 0.0, atol=1e-12)
    assert np.isnan(errors[:2, 2]).all()
    np.testing.assert_allclose(errors[2:, 2], 0.2)
    assert np.isnan(errors[:, 3]).all()  # robot1 never maps landmark 4


def test_landmark_rmse_is_over_the_final_map(summary):
    robot1, robot2 = summary['robots']['robot1'], summary['robots']['robot2']
    assert robot1['landmark_rmse_m'] == pytest.approx(math.sqrt((0.5 ** 2 + 0 + 0.2 ** 2) / 3))
    assert robot2['landmark_rmse_m'] == pytest.approx(math.sqrt((0.1 ** 2 + 0.6 ** 2) / 2))
    assert (robot1['landmarks_seen'], robot1['landmarks_mapped']) == (3, 3)
    assert (robot2['landmarks_seen'], robot2['landmarks_mapped']) == (2, 2)
    assert robot1['landmarks_not_in_true_map'] == 0


def test_a_landmark_seen_by_two_robots_is_shared(summary):
    assert summary['shared_landmark_ids'] == [3]
    assert summary['robots']['robot1']['shared_landmark_rmse_m'] == pytest.approx(0.2)
    assert summary['robots']['robot2']['shared_landmark_rmse_m'] == pytest.approx(0.6)
    assert summary['robots']['robot1']['shared_landmarks_mapped'] == 1
    assert (summary['landmarks_total'], summary['landmarks_covered']) == (4, 4)


def test_first_common_landmark_step_of_the_reference_run(summary):
    assert summary['first_common_landmark_step'] == 4  # robot2 sees 3, robot1's since 2


@pytest.mark.parametrize('sightings,expected', [
    ({'robot1': {1: 0}, 'robot2': {2: 0}}, None),
    ({'robot1': {1: 3}, 'robot2': {1: 3}}, 3),  # the same step counts
    ({'robot1': {1: 5, 2: 1}, 'robot2': {1: 2, 3: 0}}, 5),  # robot1 comes to 1 at 5
    ({'robot1': {1: 9}, 'robot2': {2: 4}, 'robot3': {1: 7, 2: 6}}, 6),
])
def test_first_common_landmark_step(sightings, expected):
    series = synthetic.series_with_sightings(sightings)
    assert series.first_common_landmark_step == expected


def test_first_common_landmark_step_agrees_with_the_simulator():
    scenario = load_scenario(shipped_scenario_path('paper_two_robots'))
    run = simulate(scenario)
    sightings = {}
    for name in run.robot_names:
        first = sightings.setdefault(name, {})
        for step, (ids, _) in enumerate(run.observations[name]):
            for landmark_id in ids.tolist():
                first.setdefault(landmark_id, step)
    series = synthetic.series_with_sightings(sightings, scenario.landmark_ids.tolist())
    assert series.first_common_landmark_step == run.first_common_landmark_step()
    assert 150 < series.first_common_landmark_step < 200  # "about step 170" (scenario file)


# ---------------------------------------------------------------------- consistency
def test_pose_nees_of_known_errors(series, summary):
    # robot1: (0.3 m)^2 / 0.09 + (0.1 rad)^2 / 0.01 = 2; robot2: 0.3^2 or 0.4^2 over 0.01
    np.testing.assert_allclose(series.robots['robot1'].pose_nees, 2.0)
    assert summary['robots']['robot1']['pose_nees_within_95'] == 1.0
    assert summary['robots']['robot2']['pose_nees_mean'] == pytest.approx((9.0 + 16.0) / 2)
    assert summary['robots']['robot2']['pose_nees_within_95'] == 0.0


def test_landmark_nees_of_known_errors(summary):
    # robot1: 0.25 / 0.04, 0, 0.04 / 0.04; robot2: 0.01 / 0.04, 0.36 / 0.04
    robot1, robot2 = summary['robots']['robot1'], summary['robots']['robot2']
    assert robot1['landmark_nees_mean'] == pytest.approx((6.25 + 0.0 + 1.0) / 3)
    assert robot1['landmark_nees_within_95'] == pytest.approx(2 / 3)
    assert robot2['landmark_nees_mean'] == pytest.approx((0.25 + 9.0) / 2)
    assert robot2['landmark_nees_within_95'] == pytest.approx(1 / 2)


def test_nees_of_gaussian_samples_is_chi_square():
    rng = np.random.default_rng(3)
    covariance = np.array([[0.5, 0.2, 0.0], [0.2, 0.3, 0.05], [0.0, 0.05, 0.1]])
    errors = rng.multivariate_normal(np.zeros(3), covariance, size=20000)
    values = evaluation.nees(errors, np.broadcast_to(covariance, (20000, 3, 3)))
    assert values.mean() == pytest.approx(3.0, abs=0.06)  # E = dof; std of mean 0.017
    assert np.mean(values <= evaluation.POSE_NEES_BOUND_95) == pytest.approx(0.95, abs=0.005)


def test_nees_is_nan_for_a_covariance_that_is_not_positive_definite():
    errors = np.array([[0.1, 0.1], [0.1, 0.1], [np.nan, 0.0]])
    covariances = np.array([np.zeros((2, 2)), np.diag([1.0, -1.0]), np.eye(2)])
    assert np.isnan(evaluation.nees(errors, covariances)).all()


# ------------------------------------------------------------------ summary, series
def test_message_counts_per_topic(summary):
    assert summary['messages'] == {
        '/clock': 6, '/landmarks/ground_truth': 1,
        '/robot1/ground_truth': 7, '/robot1/landmark_observations': 6,
        '/robot1/landmarks': 6, '/robot1/pose': 12,
        '/robot2/ground_truth': 7, '/robot2/landmark_observations': 6,
        '/robot2/landmarks': 6, '/robot2/pose': 6}


def test_series_survive_a_round_trip_through_npz(series, tmp_path):
    evaluation.save_series(series, tmp_path / 'series.npz')
    loaded = evaluation.load_series(tmp_path / 'series.npz')
    assert loaded.message_counts == series.message_counts
    assert list(loaded.robots) == list(series.robots)
    for name, robot in series.robots.items():
        for field in dataclasses.fields(evaluation.RobotSeries):
            np.testing.assert_array_equal(getattr(loaded.robots[name], field.name),
                                          getattr(robot, field.name))
    assert loaded.first_common_landmark_step == series.first_common_landmark_step


def test_a_robot_without_estimates_gets_nulls(tmp_path):
    bag = synthetic.SyntheticBag()
    bag.true_map(synthetic.TRUE_MAP)
    for step in range(-1, 3):
        bag.ground_truth('robot1', synthetic.START_NS if step < 0 else
                         synthetic.step_stamp_ns(step), *synthetic.robot1_true_pose(step))
    summary = evaluation.summarize(evaluation.read_run(bag.write(tmp_path / 'run')))
    robot1 = summary['robots']['robot1']
    assert robot1['pose_rmse_m'] is None and robot1['landmark_rmse_m'] is None
    assert robot1['shared_landmark_rmse_m'] is None and robot1['pose_nees_mean'] is None
    assert summary['first_common_landmark_step'] is None and summary['steps'] is None
    json.dumps(summary, allow_nan=False)


def test_a_bag_without_the_true_map_is_an_error_naming_it(tmp_path):
    bag = synthetic.SyntheticBag()
    bag.ground_truth('robot1', synthetic.START_NS, 0.0, 0.0, 0.0)
    path = bag.write(tmp_path / 'run')
    with pytest.raises(evaluation.EvaluationError, match='ground_truth') as error:
        evaluation.read_run(path)
    assert str(path) in str(error.value)


# ------------------------------------------------------------------- evaluate_run
def png_size(path):
    """(width, height) [px] from a PNG's IHDR chunk."""
    data = Path(path).read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    return struct.unpack('>II', data[16:24])


@pytest.fixture(scope='module')
def evaluated_run(reference_bag, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('evaluated') / 'run'
    shutil.copytree(reference_bag, run_dir)
    (run_dir / 'run.yaml').write_text(yaml.safe_dump(RUN_YAML))
    assert evaluate_run.main([str(run_dir)]) == 0
    return run_dir


def test_evaluate_run_writes_a_complete_summary_without_nan(evaluated_run):
    text = (evaluated_run / 'summary.json').read_text()
    summary = json.loads(text, parse_constant=lambda name: pytest.fail(f'{name} in JSON'))
    assert REQUIRED_KEYS <= set(summary)
    for robot in summary['robots'].values():
        assert REQUIRED_ROBOT_KEYS <= set(robot)
    assert {key: summary[key] for key in ('scenario', 'seed', 'particles', 'fusion', 'steps',
                                          'wall_s')} == {
        'scenario': 'paper_two_robots', 'seed': 7, 'particles': 100, 'fusion': 'mean',
        'steps': 6, 'wall_s': 3.0}
    assert summary['steps_per_s'] == pytest.approx(2.0)
    assert summary['robots']['robot1']['pose_rmse_m'] == pytest.approx(0.3)


def test_particles_and_fusion_are_what_the_robots_and_the_broker_report(tmp_path):
    """Not run.yaml's: a launched run has none, and a run.yaml can be wrong."""
    def reports(bag):
        for step in range(synthetic.STEPS):
            bag.status('robot1', step, {}, particles=30)
            bag.status('robot2', step, {}, particles=30)
            bag.status('robot2', step, {}, particles=0)  # forged, as often as the robot's own
            bag.broker_status(step, 'covariance_intersection')
    run_dir = synthetic.reference_bag(tmp_path / 'run', extra=reports)
    (run_dir / 'run.yaml').write_text(yaml.safe_dump(RUN_YAML))  # says 100 and mean
    summary = evaluate_run.evaluate(run_dir)
    assert (summary['particles'], summary['fusion']) == (30, 'covariance_intersection')
    assert {name: robot['particles'] for name, robot in summary['robots'].items()} == {
        'robot1': 30, 'robot2': 30}
    series = evaluation.load_series(run_dir / 'series.npz')
    assert series.reported_particles == {'robot1': 30, 'robot2': 30}
    assert series.fusion_strategy == 'covariance_intersection'


def test_robots_without_a_broker_status_ran_without_fusion(tmp_path):
    run_dir = synthetic.reference_bag(tmp_path / 'run', extra=lambda bag: [
        bag.status(robot, 0, {}, particles=20) for robot in ('robot1', 'robot2')])
    summary = evaluation.summarize(evaluation.read_run(run_dir), RUN_YAML)
    assert (summary['particles'], summary['fusion']) == (20, 'none')


def test_evaluate_run_writes_series_and_figures(evaluated_run):
    series = evaluation.load_series(evaluated_run / 'series.npz')
    assert list(series.robots) == ['robot1', 'robot2']
    sizes = {'map.png': (1300, 750), 'pose_error.png': (1000, 700),
             'shared_landmark_errors.png': (1000, 700)}
    for name, size in sizes.items():
        path = evaluated_run / 'figures' / name
        assert 10_000 < path.stat().st_size < 500_000
        assert png_size(path) == size


def test_evaluate_run_prints_the_summary(reference_bag, tmp_path, capsys):
    assert evaluate_run.main([str(tmp_path), '--bag', str(reference_bag)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((tmp_path / 'summary.json').read_text())
    assert printed['scenario'] is None  # no run.yaml in tmp_path


def truncated(bag_dir):
    mcap = next(bag_dir.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])
    return mcap


def garbage(bag_dir):
    mcap = next(bag_dir.glob('*.mcap'))
    mcap.write_bytes(bytes(range(256)) * 40)
    return mcap


def without_metadata(bag_dir):
    (bag_dir / 'metadata.yaml').unlink()
    return bag_dir


@pytest.mark.parametrize('damage', [truncated, garbage, without_metadata])
def test_a_bad_bag_is_a_clear_error(damage, reference_bag, tmp_path, capsys):
    run_dir = tmp_path / 'run'
    shutil.copytree(reference_bag, run_dir)
    damage(run_dir)
    assert evaluate_run.main([str(run_dir)]) == 1
    err = capsys.readouterr().err
    assert err.startswith('evaluate_run: error: ') and str(run_dir) in err
    assert 'Traceback' not in err
    assert not (run_dir / 'summary.json').exists()


def test_a_truncated_bag_exits_non_zero_without_traceback(reference_bag, tmp_path):
    run_dir = tmp_path / 'run'
    shutil.copytree(reference_bag, run_dir)
    truncated(run_dir)
    package_root = Path(fastslam_bringup.__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        filter(None, [str(package_root), os.environ.get('PYTHONPATH')])))
    result = subprocess.run([sys.executable, '-m', 'fastslam_bringup.evaluate_run', str(run_dir)],
                            capture_output=True, text=True, env=env, timeout=60)
    assert result.returncode == 1
    assert str(run_dir) in result.stderr and 'Traceback' not in result.stderr
    assert result.stdout == ''


def test_nees_is_nan_for_a_collapsed_covariance_instead_of_failing():
    # A pose covariance of particles that are all copies of one (seen on MRCLAM Dataset 7):
    # positive eigenvalues of 1e-48 to 1e-22, numerically singular.
    collapsed = np.diag([1e-22, 1e-35, 1e-48])
    values = evaluation.nees(np.ones((2, 3)), np.stack([collapsed, np.eye(3)]))
    assert np.isnan(values[0]) and values[1] == pytest.approx(3.0)


def test_evaluation_interpolates_ground_truth_between_samples():
    ns = 1_000_000_000
    step = int(0.4 * ns)  # samples 0.4 s apart, within MAX_TRUTH_GAP_S
    truth = [(10 * ns, (0.0, 0.0, math.pi - 0.1)), (10 * ns + step, (1.0, 2.0, -math.pi + 0.1)),
             (20 * ns, (5.0, 5.0, 0.0)), (30 * ns, (9.0, 9.0, 0.0))]
    quarter = 10 * ns + step // 4
    poses = evaluation.true_poses_at([10 * ns, quarter, 25 * ns, 31 * ns, 9 * ns], truth)
    assert poses[10 * ns] == (0.0, 0.0, math.pi - 0.1)  # exact where a sample has the stamp
    x, y, yaw = poses[quarter]  # a quarter of the way, heading the short way round
    assert (x, y) == pytest.approx((0.25, 0.5))
    assert yaw == pytest.approx(math.pi - 0.05)
    # 25 s lies in a 10 s gap (> MAX_TRUTH_GAP_S); 31 s and 9 s lie outside the samples
    assert set(poses) == {10 * ns, quarter}


def test_fleet_frame_pose_errors_after_alignment_are_the_estimates_moved_by_the_transform():
    """A robot whose frame starts at ``origin`` in the world, aligned exactly (the broker's
    transform the true one, with no uncertainty) from step 40: its fleet-frame position
    errors are its world-frame errors over those steps (rigid motions keep distances); a
    transform off by 0.3 m along x adds that error."""
    steps = np.arange(100)
    rng = np.random.default_rng(2)
    truth = np.column_stack([np.cos(steps / 20), np.sin(steps / 20), steps / 20 + np.pi / 2])
    estimates = truth + rng.normal(0, [0.05, 0.05, 0.01], truth.shape)
    covariances = np.repeat(np.diag([0.0025, 0.0025, 1e-4])[None], len(steps), axis=0)
    robot = evaluation.RobotSeries(
        true_path=truth, steps=steps, stamps_s=steps * 0.1, true_poses=truth,
        estimated_poses=estimates, pose_covariances=covariances, map_steps=steps,
        landmark_errors_m=np.zeros((100, 0)), landmark_nees=np.zeros((100, 0)),
        final_landmark_ids=np.zeros(0, dtype=np.int64), final_landmark_means=np.zeros((0, 2)),
        final_landmark_covariances=np.zeros((0, 2, 2)),
        observed_landmark_ids=np.zeros(0, dtype=np.int64),
        first_observed_steps=np.zeros(0, dtype=np.int64))
    origin = np.array([2.0, -1.0, 0.7])
    true_transform = evaluation.transform_between_poses((0.5, 0.5, -0.3), origin)

    def alignment(offset):
        aligned = steps >= 40
        transforms = np.where(aligned[:, None], true_transform + (0.0, offset, 0.0), np.nan)
        return evaluation.AlignmentSeries(
            steps=steps, stamps_s=steps * 0.1, aligned=aligned, transforms=transforms,
            covariances=np.where(aligned[:, None, None], np.eye(3) * 1e-12, np.nan),
            true_transform=true_transform, fleet=np.array(False), origin=origin)

    exact = evaluation._alignment_summary(alignment(0.0), robot)
    world_rmse = np.sqrt(np.mean(np.sum((estimates - truth)[40:, :2] ** 2, axis=1)))
    assert exact['fleet_pose_rmse_m'] == pytest.approx(world_rmse, rel=1e-9)
    assert exact['first_aligned_step'] == 40 and exact['steps_aligned'] == 60
    assert 1.0 < exact['fleet_pose_nees_mean'] < 6.0  # the robot's own covariance, honest
    shifted = evaluation._alignment_summary(alignment(0.3), robot)
    assert shifted['fleet_pose_rmse_m'] > 0.25
    assert shifted['fleet_pose_within_95'] < 0.1  # the transform says it is exact
