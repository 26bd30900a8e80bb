"""A run is recorded to a standard rosbag2 MCAP bag, evaluated, and replays exactly."""
import json
import os
import shutil
import subprocess

import numpy as np
import pytest
import yaml
from fastslam_bringup.launcher import executable
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from run_helpers import map_rows, messages, pose_rows, run_scenario

SUMMARY_KEYS = {'scenario', 'seed', 'particles', 'fusion', 'steps', 'wall_s', 'steps_per_s',
                'first_common_landmark_step', 'messages', 'robots'}
ROBOT_KEYS = {'pose_rmse_m', 'final_pose_error_m', 'landmark_rmse_m', 'shared_landmark_rmse_m',
              'landmarks_seen'}
PATH_POSES = 50  # path_max_poses of a replay
OTHER_PARAMETERS_STEPS = 120  # of a replay with other parameters: past PATH_POSES


@pytest.fixture(scope='module')
def recorded(tmp_path_factory, module_ros_env):
    root = tmp_path_factory.mktemp('recorded')
    run = run_scenario(module_ros_env, root / 'run', '--scenario', 'paper_two_robots',
                       '--seed', '11', '--fusion', 'mean')
    return module_ros_env, run


def test_run_folder_is_a_rosbag2_mcap_bag_with_its_record(recorded):
    _, run = recorded
    metadata = yaml.safe_load((run / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['storage_identifier'] == 'mcap'
    (mcap_file,) = run.glob('*.mcap')
    assert metadata['relative_file_paths'] == [mcap_file.name]
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert {chunk.compression for chunk in summary.chunk_indexes} == {'zstd'}
        assert {schema.encoding for schema in summary.schemas.values()} == {'ros2msg'}
        names = {schema.name for schema in summary.schemas.values()}
        assert 'fastslam_msgs/msg/LandmarkEstimateArray' in names
        assert sum(summary.statistics.channel_message_counts.values()) == metadata['message_count']
        # Logged in simulated time, which starts at 1 s; nothing at 0 (before the clock ran).
        statistics = summary.statistics
        assert 1e9 <= statistics.message_start_time <= statistics.message_end_time <= 52e9
    run_record = yaml.safe_load((run / 'run.yaml').read_text())
    assert run_record['scenario'] == 'paper_two_robots' and run_record['seed'] == 11
    assert run_record['robot_parameters']['robot1']['num_particles'] == 100
    assert (run / 'scenario.yaml').is_file()


def test_the_record_holds_each_process_cpu_time_over_the_stepping(recorded):
    """Sampled from /proc by the launcher over the feeder's stepping window: every process,
    none above what the machine's cores could give in that time."""
    _, run = recorded
    record = yaml.safe_load((run / 'run.yaml').read_text())
    cpu = record['stepping_cpu_s']
    assert set(cpu) == {'recorder', 'feeder', 'landmark_broker', 'robot1', 'robot2'}
    assert all(cpu_s > 0.0 for cpu_s in cpu.values()), cpu  # each worked every step
    # one clock tick and one sample period of slack either side
    cores = len(os.sched_getaffinity(0))
    assert sum(cpu.values()) <= cores * (record['stepping_s'] + 0.1) + 0.02 * len(cpu)
    # the machine's, sampled alongside: at least the run's, at most what the cores give
    machine = record['machine_stepping_cpu_s']
    assert sum(cpu.values()) - 0.02 * len(cpu) <= machine <= cores * (record['stepping_s'] + 0.1)


def test_bag_decodes_from_its_own_definitions(recorded):
    _, run = recorded
    with AnyReader([run]) as reader:  # rosbags alone: no workspace types registered
        topics = {connection.topic for connection in reader.connections}
        connection = next(c for c in reader.connections if c.topic == '/fleet/fused_landmarks')
        last = None
        for _, _, data in reader.messages(connections=[connection]):
            last = reader.deserialize(data, connection.msgtype)
    assert {'/clock', '/robot1/pose', '/robot2/landmark_markers', '/fleet/landmark_estimates',
            '/landmark_broker/status', '/landmarks/ground_truth'} <= topics
    assert last.landmarks and set(last.landmarks[0].contributing_robots) == {'robot1', 'robot2'}


def test_summary_and_figures(recorded):
    _, run = recorded
    summary = json.loads((run / 'summary.json').read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary['steps'] == 500 and 140 <= summary['first_common_landmark_step'] <= 200
    assert summary['messages']['/robot1/pose'] == 500
    for robot in ('robot1', 'robot2'):
        metrics = summary['robots'][robot]
        assert ROBOT_KEYS <= set(metrics)
        assert 0.0 < metrics['pose_rmse_m'] < 0.5  # a working filter on this scenario
        assert metrics['landmarks_seen'] == 18
    for figure in ('map.png', 'pose_error.png', 'shared_landmark_errors.png'):
        assert (run / 'figures' / figure).stat().st_size > 10_000


def test_replay_with_its_own_parameters_reproduces_the_estimates(recorded, tmp_path):
    env, run = recorded
    replay = run_scenario(env, tmp_path / 'replay', '--replay', str(run), '--no-evaluate')
    for robot in ('robot1', 'robot2'):
        np.testing.assert_array_equal(pose_rows(replay, robot), pose_rows(run, robot))
        np.testing.assert_array_equal(map_rows(replay, robot), map_rows(run, robot))
    assert yaml.safe_load((replay / 'run.yaml').read_text())['replay_of'] == str(run)


def test_replay_with_other_parameters(recorded, tmp_path):
    env, run = recorded
    robot_params = tmp_path / 'robot.yaml'
    robot_params.write_text(yaml.safe_dump({'path_max_poses': PATH_POSES}))
    replay = run_scenario(env, tmp_path / 'replay', '--replay', str(run), '--particles', '30',
                          '--fusion', 'none', '--robot-params', str(robot_params),
                          '--steps', str(OTHER_PARAMETERS_STEPS))
    summary = json.loads((replay / 'summary.json').read_text())
    assert summary['particles'] == 30 and summary['fusion'] == 'none'
    assert '/fleet/fused_landmarks' not in summary['messages']
    poses = pose_rows(replay, 'robot1')
    assert len(poses) == OTHER_PARAMETERS_STEPS
    assert not np.array_equal(poses, pose_rows(run, 'robot1')[:OTHER_PARAMETERS_STEPS])
    # The path holds the latest PATH_POSES poses only.
    last_path = messages(replay, '/robot1/path')[-1]
    kept = np.array([[p.header.stamp.sec + p.header.stamp.nanosec * 1e-9, p.pose.position.x,
                      p.pose.position.y] for p in last_path.poses])
    (end,) = np.flatnonzero(poses[:, 0] == kept[-1, 0])
    assert len(kept) == PATH_POSES < end
    np.testing.assert_array_equal(kept, poses[end + 1 - PATH_POSES:end + 1, :3])


@pytest.mark.parametrize('damage', ['truncated', 'garbage', 'missing'])
def test_damaged_bag_is_a_clear_error_for_replay_and_evaluation(recorded, tmp_path, damage):
    env, run = recorded
    broken = tmp_path / 'broken'
    shutil.copytree(run, broken, ignore=shutil.ignore_patterns('logs', 'figures'))
    (mcap_file,) = broken.glob('*.mcap')
    if damage == 'truncated':
        mcap_file.write_bytes(mcap_file.read_bytes()[: mcap_file.stat().st_size // 2])
    elif damage == 'garbage':
        mcap_file.write_bytes(b'not a bag at all' * 100)
    else:
        mcap_file.unlink()
    for argv in ([executable('fastslam_bringup', 'evaluate_run'), str(broken)],
                 [executable('fastslam_bringup', 'run_scenario'), '--replay', str(broken),
                  '--out', str(tmp_path / 'out'), '--overwrite']):
        result = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120)
        assert result.returncode != 0, argv
        assert 'Traceback' not in result.stderr, result.stderr
        assert str(broken) in result.stderr, result.stderr
