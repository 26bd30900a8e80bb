"""MRCLAM import on a small dataset written by the test: every message against values worked
out by hand, the accounting of every row, run.yaml, and clear errors for bad files."""
import math
import subprocess
import sys
import threading

import numpy as np
import pytest
import yaml

import mrclam_helper as small
from fastslam_mrclam import import_mrclam, mrclam_conversion, mrclam_files, mrclam_geometry
from mrclam_helper import T, read_bag, stamp_ns, yaw_of

NS = 1_000_000_000
SIGMA_R0, SIGMA_R1, SIGMA_B = 0.05, 0.02, 0.01  # small.SMALL_CONFIG


def ns(t):
    return round(t * 1e6) * 1000


def rot(theta):
    return np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def measurement_covariance(r, b):
    """J diag(sigma_r^2, sigma_b^2) J^T, written out."""
    sr = SIGMA_R0 + SIGMA_R1 * r
    c, s = math.cos(b), math.sin(b)
    return np.array([[c * c * sr ** 2 + r * r * s * s * SIGMA_B ** 2,
                      c * s * sr ** 2 - r * r * s * c * SIGMA_B ** 2],
                     [c * s * sr ** 2 - r * r * s * c * SIGMA_B ** 2,
                      s * s * sr ** 2 + r * r * c * c * SIGMA_B ** 2]])


@pytest.fixture(scope='module')
def small_dataset(tmp_path_factory):
    folder = small.write_small_dataset(tmp_path_factory.mktemp('data') / 'MRCLAM_Small')
    config = folder.parent / 'mrclam.yaml'
    config.write_text(small.SMALL_CONFIG)
    return folder, config


def import_small(small_dataset, out, *extra):
    folder, config = small_dataset
    assert import_mrclam.main([str(folder), str(out), '--config', str(config), *extra]) == 0
    return read_bag(out)


@pytest.fixture(scope='module')
def bag(small_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp('bag') / 'small'
    return out, import_small(small_dataset, out)


# ------------------------------------------------------------------------------ topics
def test_topics_and_counts(bag):
    _, messages = bag
    counts = {topic: len(entries) for topic, entries in messages.items()}
    assert counts == {
        '/landmarks/ground_truth': 1,
        '/robot1/odom': 5 + 3,  # five rows and a sample at each of the three step ends
        '/robot2/odom': 6,  # six rows, one at each step end already
        '/robot1/ground_truth': 5, '/robot2/ground_truth': 4,
        '/robot1/landmark_observations': 3, '/robot2/landmark_observations': 3,
        '/robot1/robot_observations': 1, '/robot2/robot_observations': 0,
        '/tf': 5 + 3 + 6,  # a transform per odometry message
    }


def test_every_odometry_message_has_its_transform_on_tf(bag):
    _, messages = bag
    transforms = [t for _, msg in messages['/tf'] for t in msg.transforms]
    for robot in ('robot1', 'robot2'):
        odometry = [msg for _, msg in messages[f'/{robot}/odom']]
        mine = [t for t in transforms if t.header.frame_id == f'{robot}/odom']
        assert {t.child_frame_id for t in mine} == {f'{robot}/base_link'}
        assert [(stamp_ns(t), t.transform.translation.x, t.transform.translation.y,
                 t.transform.rotation.z, t.transform.rotation.w) for t in mine] == [
            (stamp_ns(m), m.pose.pose.position.x, m.pose.pose.position.y,
             m.pose.pose.orientation.z, m.pose.pose.orientation.w) for m in odometry]


def test_log_times_are_the_stamps_in_order(bag):
    _, messages = bag
    for topic, entries in messages.items():
        stamps = [stamp_ns(msg) for _, msg in entries]
        assert [log_time for log_time, _ in entries] == stamps, topic
        assert stamps == sorted(stamps), topic


# ---------------------------------------------------------------------------- odometry
def test_robot1_odometry_is_integrated_from_the_sorted_commands(bag):
    _, messages = bag
    expected = [  # stamp, x, y, th, v, w
        (T + 0.0, 1.0, 2.0, 0.0, 0.1, 0.0),
        (T + 0.1, 1.01, 2.0, 0.0, 0.1, 0.5),
        (T + 0.25, 1.025, 2.0, 0.075, 0.1, 0.5),  # step end: 0.15 s into the turning row
        (T + 0.3, 1.03, 2.0, 0.1, 0.0, 0.0),  # 0.2 s at 0.1 m/s along th = 0, 0.5 rad/s
        (T + 0.45, 1.03, 2.0, 0.1, 0.0, 0.0),
        (T + 0.5, 1.03, 2.0, 0.1, 0.0, 0.0),
        (T + 0.65, 1.03, 2.0, 0.1, 0.0, 0.0),
        (T + 0.7, 1.03, 2.0, 0.1, 0.0, 0.0),
    ]
    odometry = [msg for _, msg in messages['/robot1/odom']]
    assert [stamp_ns(m) for m in odometry] == [ns(e[0]) for e in expected]
    for msg, (_, x, y, th, v, w) in zip(odometry, expected):
        assert msg.header.frame_id == 'robot1/odom'
        assert msg.child_frame_id == 'robot1/base_link'
        assert msg.pose.pose.position.x == pytest.approx(x, abs=1e-12)
        assert msg.pose.pose.position.y == pytest.approx(y, abs=1e-12)
        assert yaw_of(msg.pose.pose.orientation) == pytest.approx(th, abs=1e-12)
        assert (msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (v, w)


def test_robot_node_recovers_the_commanded_controls(bag):
    # control_between as the robot node computes it, on consecutive file rows
    _, messages = bag
    poses = [(m.pose.pose.position.x, m.pose.pose.position.y, yaw_of(m.pose.pose.orientation))
             for _, m in messages['/robot1/odom']]
    rows = [poses[i] for i in (0, 1, 3)]  # T, T + 0.1, T + 0.3
    np.testing.assert_allclose(mrclam_geometry.control_between(rows[0], rows[1]), [0.01, 0.0],
                               atol=1e-12)
    np.testing.assert_allclose(mrclam_geometry.control_between(rows[1], rows[2]), [0.02, 0.1],
                               atol=1e-12)


def test_repeated_odometry_time_moves_one_microsecond(bag):
    _, messages = bag
    stamps = [stamp_ns(m) for _, m in messages['/robot2/odom']]
    assert stamps == [ns(T + 0.05), ns(T + 0.25), ns(T + 0.45), ns(T + 0.65), ns(T + 0.75),
                      ns(T + 0.75) + 1000]
    for _, msg in messages['/robot2/odom']:  # started at the true pose, standing still
        assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == pytest.approx((3.0, 4.0))
        assert yaw_of(msg.pose.pose.orientation) == pytest.approx(math.pi / 2)


def test_without_step_end_odometry_one_message_per_row(small_dataset, tmp_path):
    messages = import_small(small_dataset, tmp_path / 'rows', '--no-step-end-odometry')
    assert len(messages['/robot1/odom']) == 5
    assert len(messages['/robot2/odom']) == 6


# ------------------------------------------------------------------------ ground truth
def test_ground_truth_one_per_row_sorted_and_wrapped(bag):
    _, messages = bag
    truth = [msg for _, msg in messages['/robot2/ground_truth']]
    assert [stamp_ns(m) for m in truth] == [ns(T + t) for t in (0.0, 0.3, 0.5, 0.9)]
    assert all(m.header.frame_id == 'map' for m in truth)
    for msg in truth:  # pi/2 + 2 pi is pi/2
        assert yaw_of(msg.pose.orientation) == pytest.approx(math.pi / 2, abs=1e-8)  # 8 decimals
    first = messages['/robot1/ground_truth'][0][1]
    assert stamp_ns(first) == ns(T - 0.1)


# ------------------------------------------------------------------------ observations
def test_one_observation_array_per_step_stamped_at_its_end(bag):
    _, messages = bag
    for robot in ('robot1', 'robot2'):
        arrays = [msg for _, msg in messages[f'/{robot}/landmark_observations']]
        assert [stamp_ns(m) for m in arrays] == [ns(T + 0.25), ns(T + 0.45), ns(T + 0.65)]
        assert [m.step for m in arrays] == [0, 1, 2]
        assert all(m.robot_id == robot and m.header.frame_id == f'{robot}/base_link'
                   for m in arrays)
    robot1 = [[o.landmark_id for o in m.observations]
              for _, m in messages['/robot1/landmark_observations']]
    robot2 = [[o.landmark_id for o in m.observations]
              for _, m in messages['/robot2/landmark_observations']]
    assert robot1 == [[6], [], [7]]
    assert robot2 == [[], [6], [7]]


def test_measurement_moved_to_the_body_frame_at_the_step_end(bag):
    # Robot1 sees landmark 6 at T + 0.2 (2 m, 0.3 rad) from its odometry pose
    # (1.02, 2, 0.05); the step ends at T + 0.25 at (1.025, 2, 0.075).
    _, messages = bag
    (observation,) = messages['/robot1/landmark_observations'][0][1].observations
    r, b = 2.0, 0.3
    at_measurement = np.array([r * math.cos(b), r * math.sin(b)])
    world = np.array([1.02, 2.0]) + rot(0.05) @ at_measurement
    expected = rot(0.075).T @ (world - np.array([1.025, 2.0]))
    assert (observation.x, observation.y) == pytest.approx(tuple(expected), abs=1e-12)
    turn = rot(0.05 - 0.075)
    covariance = turn @ measurement_covariance(r, b) @ turn.T
    assert observation.has_covariance
    np.testing.assert_allclose(np.reshape(observation.covariance, (2, 2)), covariance,
                               rtol=1e-12, atol=1e-15)


def test_measurements_of_a_still_robot_and_at_a_step_end_are_unchanged(bag):
    _, messages = bag
    (still,) = messages['/robot1/landmark_observations'][2][1].observations
    assert (still.x, still.y) == pytest.approx((3.0 * math.cos(0.1), 3.0 * math.sin(0.1)))
    np.testing.assert_allclose(np.reshape(still.covariance, (2, 2)),
                               measurement_covariance(3.0, 0.1), rtol=1e-9)
    (at_end,) = messages['/robot2/landmark_observations'][1][1].observations
    assert (at_end.x, at_end.y) == pytest.approx((math.cos(0.2), math.sin(0.2)))


def test_robot_sighting_is_kept_apart_at_its_own_stamp(bag):
    _, messages = bag
    (sighting,) = [msg for _, msg in messages['/robot1/robot_observations']]
    assert stamp_ns(sighting) == ns(T + 0.2)
    assert sighting.step == 0 and sighting.header.frame_id == 'robot1/base_link'
    (entry,) = sighting.observations
    assert entry.landmark_id == 2
    assert (entry.x, entry.y) == pytest.approx((1.5 * math.cos(-0.2), 1.5 * math.sin(-0.2)))
    np.testing.assert_allclose(np.reshape(entry.covariance, (2, 2)),
                               measurement_covariance(1.5, -0.2), rtol=1e-12)


def test_true_map_from_the_survey(bag):
    _, messages = bag
    ((_, true_map),) = messages['/landmarks/ground_truth']
    assert true_map.source == 'ground_truth' and true_map.header.frame_id == 'map'
    assert stamp_ns(true_map) == ns(T + 0.05)  # the grid start
    entries = [(e.landmark_id, e.x, e.y, list(e.covariance)) for e in true_map.landmarks]
    assert entries == [(6, 2.5, 2.6, [0.001 ** 2, 0.0, 0.0, 0.002 ** 2]),
                       (7, 3.0, 5.0, [0.003 ** 2, 0.0, 0.0, 0.004 ** 2])]


# ------------------------------------------------------------------- run.yaml, counts
def test_run_yaml_for_replay(bag, small_dataset):
    out, _ = bag
    record = yaml.safe_load((out / 'run.yaml').read_text())
    assert record['scenario'] == 'mrclam_MRCLAM_Small'
    assert record['robots'] == ['robot1', 'robot2']
    assert (record['steps'], record['step_period_s'], record['seed']) == (3, 0.2, 0)
    expected = yaml.safe_load(small.SMALL_CONFIG)['fastslam_node']
    assert record['robot_parameters'] == {'robot1': expected, 'robot2': expected}
    assert '&id' not in (out / 'run.yaml').read_text()  # no YAML aliases


def test_every_measurement_row_is_accounted_for(bag):
    out, _ = bag
    counts = yaml.safe_load((out / 'run.yaml').read_text())['mrclam_import']['counts']
    robot1 = counts['robot1']
    assert (robot1['landmark_measurements'], robot1['robot_sightings'],
            robot1['unknown_barcode_measurements'], robot1['measurements_outside_steps']) == (
        2, 1, 1, 1)
    assert robot1['unsorted_odometry_rows'] == 1 and robot1['unsorted_groundtruth_rows'] == 1
    assert counts['robot2']['odometry_stamps_moved'] == 1
    unknown = yaml.safe_load((out / 'run.yaml').read_text())['mrclam_import']['unknown_barcodes']
    assert unknown == {'robot1': {'99': 1}, 'robot2': {}}


def test_duration_keeps_rows_up_to_the_first_after_the_last_step(small_dataset, tmp_path):
    messages = import_small(small_dataset, tmp_path / 'short', '--duration-s', '0.4')
    assert len(messages['/robot1/landmark_observations']) == 2  # steps end at T+.25, T+.45
    rows = [stamp_ns(m) for _, m in messages['/robot1/odom']]
    assert rows == [ns(T + t) for t in (0.0, 0.1, 0.25, 0.3, 0.45, 0.5)]
    assert [stamp_ns(m) for _, m in messages['/robot1/ground_truth']] == [
        ns(T + t) for t in (-0.1, 0.0, 0.2, 0.4, 0.8)]


def test_robot_selection(small_dataset, tmp_path):
    messages = import_small(small_dataset, tmp_path / 'one', '--robots', 'robot2')
    assert '/robot1/odom' not in messages
    # the grid starts at robot2's first odometry, and robot2's last steps remain
    assert len(messages['/robot2/landmark_observations']) == 3


# ------------------------------------------------------------------------------ errors
def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'fastslam_mrclam.import_mrclam', *map(str, args)],
                          capture_output=True, text=True, timeout=60)


def test_malformed_row_names_file_and_line(small_dataset, tmp_path):
    folder = small.write_small_dataset(tmp_path / 'bad')
    path = folder / 'Robot2_Odometry.dat'
    lines = path.read_text().splitlines()
    lines[6] = '1000.450  0.0'  # a value missing on line 7
    path.write_text('\n'.join(lines) + '\n')
    result = run_cli(folder, tmp_path / 'out', '--config', small_dataset[1])
    assert result.returncode == 1
    assert f'{path}:7: expected 3 values, found 2' in result.stderr
    assert 'Traceback' not in result.stderr
    assert not (tmp_path / 'out').exists()


def test_missing_file_and_folder_are_clear_errors(small_dataset, tmp_path):
    folder = small.write_small_dataset(tmp_path / 'incomplete')
    (folder / 'Barcodes.dat').unlink()
    result = run_cli(folder, tmp_path / 'out', '--config', small_dataset[1])
    assert result.returncode == 1
    assert f'{folder / "Barcodes.dat"}: no such file' in result.stderr
    assert 'Traceback' not in result.stderr
    result = run_cli(tmp_path / 'nowhere', tmp_path / 'out')
    assert result.returncode == 1 and 'no such dataset folder' in result.stderr


def test_non_numeric_value_and_bad_barcode(tmp_path):
    folder = small.write_small_dataset(tmp_path / 'words')
    path = folder / 'Robot1_Measurement.dat'
    lines = path.read_text().splitlines()
    lines[4] = '1000.200  63.5  2.0  0.3'
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(mrclam_files.MrclamError,
                       match=r'Robot1_Measurement.dat:5: column 2 must be'):
        mrclam_files.load_dataset(folder)
    lines[4] = '1000.200  63  two  0.3'
    path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(mrclam_files.MrclamError, match=r':5: not a number'):
        mrclam_files.load_dataset(folder)


def test_an_existing_output_is_refused_before_the_dataset_is_read(bag, tmp_path):
    out, _ = bag
    result = run_cli(tmp_path / 'not_read', out)  # no such dataset: it would say so if read
    assert result.returncode == 1
    assert result.stderr == (f'import_mrclam: error: {out} exists: choose another OUT_BAG (make '
                             'mrclam OUT=...) or pass --overwrite (make mrclam OVERWRITE=1)\n')
    assert result.stdout == ''


def test_overwrite_replaces_the_output_and_the_import_says_what_it_does(small_dataset, tmp_path):
    out = tmp_path / 'again'
    (out / 'stale').mkdir(parents=True)
    result = run_cli(small_dataset[0], out, '--config', small_dataset[1], '--overwrite')
    assert result.returncode == 0, result.stderr
    assert not (out / 'stale').exists() and (out / 'metadata.yaml').is_file()
    lines = result.stdout.splitlines()
    assert lines[:3] == [f'import_mrclam: reading {small_dataset[0]}',
                         'import_mrclam: converting to steps of 0.2 s',
                         f'import_mrclam: writing {out}']


def test_progress_comes_at_least_every_period_while_a_stage_lasts():
    """The stage's line again, from the heartbeat thread, with its count."""
    said, enough = [], threading.Event()

    def say(text):
        said.append(text)
        if text.startswith('writing out: 4096 of 9000 messages, '):
            enough.set()
    progress = import_mrclam.Progress(say, period_s=0.01)
    progress.stage('writing out')
    progress.counted(4096, 9000)
    assert enough.wait(60)
    progress.close()
    assert said[0] == 'writing out'
    assert all(line.startswith('writing out: ') for line in said[1:])


def test_bad_options_are_usage_errors(small_dataset, tmp_path):
    for args in (['--robots', '7'], ['--step-period-s', '0'], ['--duration-s', 'x']):
        result = run_cli(small_dataset[0], tmp_path / 'o', *args)
        assert result.returncode == 2 and 'Traceback' not in result.stderr, args


def test_bad_config_is_a_clear_error(small_dataset, tmp_path):
    config = tmp_path / 'bad.yaml'
    config.write_text('measurement_noise: {range_std_m: 0.1}\nfastslam_node: {}\n')
    result = run_cli(small_dataset[0], tmp_path / 'o', '--config', config)
    assert result.returncode == 1
    assert 'measurement_noise.range_std_per_m must be a number' in result.stderr


def test_no_common_odometry_span(small_dataset, tmp_path):
    with pytest.raises(mrclam_files.MrclamError, match='no common span'):
        mrclam_conversion.convert(mrclam_files.load_dataset(small_dataset[0]),
                                  mrclam_conversion.ConversionOptions(step_period_s=5.0))


def test_odometry_corrections_delay_the_rows_and_slow_the_turns(small_dataset):
    dataset = mrclam_files.load_dataset(small_dataset[0])
    plain = mrclam_conversion.convert(dataset, mrclam_conversion.ConversionOptions())
    corrected = mrclam_conversion.convert(dataset, mrclam_conversion.ConversionOptions(
        odometry_lag_s=0.1, turn_speed_scale=0.5))
    assert corrected.start_ns == plain.start_ns + ns(0.1)  # the grid follows the odometry
    robot1 = corrected.robots['robot1']
    np.testing.assert_array_equal(robot1.odometry_ns,
                                  [ns(T + t) for t in (0.1, 0.2, 0.4, 0.6, 0.8)])
    # Only the turning row (0.1 m/s at 0.5 rad/s) is slowed; the poses integrate the result.
    np.testing.assert_allclose(robot1.odometry_velocities,
                               [[0.1, 0.0], [0.05, 0.5], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    x, y, heading = robot1.odometry_poses[2] - robot1.odometry_poses[0]
    assert (math.hypot(x, y), heading) == pytest.approx((0.01 + 0.05 * 0.2, 0.5 * 0.2), abs=1e-12)
    for options in (dict(odometry_lag_s=-0.1), dict(turn_speed_scale=0.0),
                    dict(odometry_lag_s=math.nan)):
        with pytest.raises(ValueError):
            mrclam_conversion.convert(dataset, mrclam_conversion.ConversionOptions(**options))


# ----------------------------------------------------------------------------- numerics
def test_odometry_pose_at_rows_and_between():
    times = np.array([0.0, 1.0, 3.0])
    velocities = np.array([[1.0, 0.5], [0.0, -0.25], [0.0, 0.0]])
    poses = mrclam_geometry.integrate_odometry(times, velocities, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(poses, [[0, 0, 0], [1, 0, 0.5], [1, 0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(
        mrclam_geometry.odometry_pose_at([0.5, 1.0, 2.0], times, velocities, poses),
        [[0.5, 0, 0.25], [1, 0, 0.5], [1, 0, 0.25]], atol=1e-12)
    with pytest.raises(ValueError):
        mrclam_geometry.odometry_pose_at([3.5], times, velocities, poses)
