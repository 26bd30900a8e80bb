"""tools/estimate_mrclam_noise.py without the ground truth (--reference sightings, slam).

A synthetic robot whose true motion follows its commands late and scaled. With landmark
sightings from its true poses, the corrections under which each landmark seen twice is seen
at one place are the true ones. With a reference pose sampled at the SLAM's step rate, exact
(as Vicon is, nearly) and with a SLAM estimate's centimetres of jitter: the chord of a window
grows with the jitter, so the speed scales fitted from it are biased; projected on the
commanded displacement (``noisy_reference``) they are not. And :func:`slam_reference` hands
the fits a run's estimates as their truth.
"""
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tools'))
estimate = pytest.importorskip('estimate_mrclam_noise')
from fastslam_mrclam import mrclam_conversion, mrclam_files, mrclam_geometry  # noqa: E402

START_NS = 10 ** 18
EMPTY = np.zeros(0, dtype=np.int64)


TRUE_CORRECTIONS = dict(lag_s=0.2, turn_speed=0.75, straight_speed=1.04, turn_rate=0.95)


def true_motion(t, lag_s, turn_speed, straight_speed, turn_rate, alternate=True):
    """Commands at the times ``t`` (3 s straight, then 2 s turning: left then right, or always
    left) and the true poses of a robot that follows them ``lag_s`` late with its speeds and
    turn rate scaled."""
    turning = np.mod(t, 5.0) >= 3.0
    sign = (np.where(np.mod(np.floor(t / 5.0), 2) == 0, 1.0, -1.0) if alternate
            else np.ones_like(t))
    commands = np.column_stack([np.where(turning, 0.05, 0.1), np.where(turning, 0.4 * sign, 0.0)])
    acting = commands[np.clip(np.searchsorted(t + lag_s, t, side='right') - 1, 0, None)].copy()
    turns = np.abs(acting[:, 1]) > mrclam_conversion.TURN_RATE_MIN_RAD_S
    acting[:, 0] *= np.where(turns, turn_speed, straight_speed)
    acting[:, 1] *= turn_rate
    return commands, mrclam_geometry.integrate_odometry(t, acting, (0.0, 0.0, 0.0))


def synthetic_robot(rng, jitter_m, duration_s=400.0, **corrections):
    """The robot of :func:`true_motion` (commands at 64 Hz); the reference: its true pose
    every 13 rows (~5 Hz, as a SLAM run's steps) plus ``jitter_m`` of noise (half as many
    radians on the heading)."""
    t = np.arange(0.0, duration_s, 1 / 64)
    commands, truth = true_motion(t, **{**TRUE_CORRECTIONS, **corrections})
    truth = truth[::13]
    reference = truth + rng.normal(size=truth.shape) * [jitter_m, jitter_m, jitter_m / 2]
    ns = START_NS + np.round(t * 1e9).astype(np.int64)
    return mrclam_files.RobotData('robot1', 1, ns[::13], reference, ns, commands, EMPTY, EMPTY,
                                  np.zeros((0, 2)))


def corrections(robot, noisy_reference):
    dataset = mrclam_files.Dataset('synthetic', {}, EMPTY, np.zeros((0, 2)), np.zeros((0, 2)),
                                   {'robot1': robot})
    lag, turn_speed, _, _, straight_speed, turn_rate, _ = estimate.odometry_corrections(
        dataset, noisy_reference)
    return np.array([lag, turn_speed, straight_speed, turn_rate])


def sighting_world(rng, duration_s=300.0):
    """The robot of :func:`true_motion` driving loops (always left, about 1 m across) among
    12 landmarks on a ring 2.5 m out, seen every 0.25 s from its true pose within 5 m and
    90 degrees of its heading, with 5 cm and 0.01 rad of noise."""
    t = np.arange(0.0, duration_s, 1 / 64)
    commands, truth = true_motion(t, **TRUE_CORRECTIONS, alternate=False)
    centre = truth[:, :2].mean(axis=0)
    angles = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    positions = centre + 2.5 * np.column_stack([np.cos(angles), np.sin(angles)])
    ids = np.arange(6, 18)
    sighted = np.arange(0, t.size, 16)
    rows = []
    for k in sighted:
        seen = mrclam_geometry.predicted_range_bearing(np.repeat(truth[k:k + 1], ids.size, axis=0),
                                                       positions)
        inside = (seen[:, 0] < 5.0) & (np.abs(seen[:, 1]) < np.pi / 2)
        for index in np.flatnonzero(inside):
            rows.append((k, ids[index], *(seen[index] + rng.normal(size=2) * [0.05, 0.01])))
    rows = np.array(rows)
    ns = START_NS + np.round(t * 1e9).astype(np.int64)
    robot = mrclam_files.RobotData('robot1', 1, ns, truth, ns, commands, ns[rows[:, 0].astype(int)],
                                   rows[:, 1].astype(np.int64), rows[:, 2:4])
    return mrclam_files.Dataset('synthetic', {int(i): int(i) for i in ids}, ids, positions,
                                np.zeros_like(positions), {'robot1': robot})


def test_landmarks_seen_twice_give_the_odometry_corrections_without_the_truth():
    sensor = dict(range_std_m=0.05, range_std_per_m=0.0, bearing_std_rad=0.01)
    found, (before, after, pairs) = estimate.corrections_from_sightings(
        sighting_world(np.random.default_rng(4)), sensor)
    assert pairs > 1000 and after < before
    assert found['odometry_lag_s'] == pytest.approx(TRUE_CORRECTIONS['lag_s'], abs=0.02)
    # the least determined: a turn moves the robot 10 cm (0.72 and 0.75 at two seeds)
    assert found['turn_speed_scale'] == pytest.approx(TRUE_CORRECTIONS['turn_speed'], abs=0.05)
    assert found['straight_speed_scale'] == pytest.approx(TRUE_CORRECTIONS['straight_speed'],
                                                          abs=0.02)
    assert found['turn_rate_scale'] == pytest.approx(TRUE_CORRECTIONS['turn_rate'], abs=0.01)
    assert found['measurement_delay_s'] == 0.0  # the sightings hold it in the lag


def test_projected_speed_scales_are_not_biased_by_a_jittering_reference():
    exact = corrections(synthetic_robot(np.random.default_rng(1), 0.0), noisy_reference=True)
    jittered = synthetic_robot(np.random.default_rng(2), 0.03)
    projected = corrections(jittered, noisy_reference=True)
    chord = corrections(jittered, noisy_reference=False)
    assert exact[0] == pytest.approx(0.2)  # the lag is found
    assert projected == pytest.approx(exact, abs=0.015)
    # the chord's length takes the jitter for motion: a turn (5 cm/s) looks far faster
    assert chord[1] > exact[1] + 0.2 and chord[2] > exact[2] + 0.03


def test_the_slam_reference_replaces_the_poses_and_the_survey():
    robot = synthetic_robot(np.random.default_rng(3), 0.0)
    dataset = mrclam_files.Dataset('synthetic', {}, np.array([6, 7, 8]), np.zeros((3, 2)),
                                   np.zeros((3, 2)), {'robot1': robot})
    stamps_s = np.array([1.0e9, 1.0e9 + 0.2])
    poses = np.array([[1.0, 2.0, 0.1], [1.1, 2.0, 0.2]])
    series = SimpleNamespace(robots={'robot1': SimpleNamespace(
        stamps_s=stamps_s, estimated_poses=poses, final_landmark_ids=np.array([8, 6]),
        final_landmark_means=np.array([[5.0, 1.0], [3.0, -1.0]]))})
    reference = estimate.slam_reference(dataset, series)
    assert reference.robots['robot1'].ground_truth_ns.tolist() == [10 ** 18, 10 ** 18 + 200_000_000]
    np.testing.assert_array_equal(reference.robots['robot1'].ground_truth, poses)
    np.testing.assert_array_equal(reference.robots['robot1'].odometry, robot.odometry)
    assert reference.landmark_ids.tolist() == [6, 8]  # landmark 7 was never mapped
    np.testing.assert_array_equal(reference.landmark_positions, [[3.0, -1.0], [5.0, 1.0]])
