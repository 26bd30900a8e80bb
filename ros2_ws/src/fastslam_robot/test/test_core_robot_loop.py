"""The robot loop (core/robot_loop.py): inputs matched to steps, rejections counted, fused
maps taken or refused, without ROS."""
import math

import numpy as np
import pytest
from fastslam_robot.core import FastSlam, FastSlamConfig, Observations
from fastslam_robot.core.robot_loop import MAX_PENDING_OBSERVATIONS, RobotLoop

CONFIG = FastSlamConfig(num_particles=20).validate()


def make_loop(robot_id='robot1', **options):
    return RobotLoop(CONFIG, np.random.default_rng(4), robot_id, **options)


def sighting(*ids):
    return Observations(ids=np.array(ids), xy=np.tile([[1.0, 0.5]], (len(ids), 1)))


def test_the_filter_starts_at_the_first_odometry_pose_or_the_given_one():
    loop = make_loop()
    assert loop.slam is None
    assert loop.add_odometry(1.0, (2.0, 3.0, 0.5))
    np.testing.assert_allclose(loop.slam.pose_estimate()[0], (2.0, 3.0, 0.5))
    known = make_loop(initial_pose=(-1.0, 0.0, 0.0))
    known.add_odometry(1.0, (2.0, 3.0, 0.5))
    np.testing.assert_allclose(known.slam.pose_estimate()[0], (-1.0, 0.0, 0.0))


def test_a_step_waits_for_the_odometry_that_reaches_its_stamp():
    loop = make_loop()
    loop.add_odometry(1.0, (0.0, 0.0, 0.0))
    loop.queue_observations(1.1, 0, sighting(3))
    assert loop.next_ready() is None  # the odometry ends at 1.0
    loop.add_odometry(1.2, (0.2, 0.0, 0.0))
    ready = loop.next_ready()
    assert ready.step == 0
    outcome = loop.run_step(ready)
    assert (outcome.step, outcome.stamp) == (0, 1.1)
    assert loop.odometry.cursor_time == 1.1 and loop.last_step == 0
    np.testing.assert_allclose(loop.slam.pose_estimate()[0][0], 0.1, atol=0.05)
    assert outcome.observed_ids.tolist() == [3] and not loop.pending


def test_sets_run_in_stamp_order_and_a_late_one_is_dropped():
    loop = make_loop()
    loop.add_odometry(1.0, (0.0, 0.0, 0.0))
    loop.add_odometry(2.0, (0.1, 0.0, 0.0))
    loop.queue_observations(1.5, 1, sighting(1))
    loop.queue_observations(1.2, 0, sighting(2))
    assert [loop.run_step().step for _ in range(2)] == [0, 1]
    loop.queue_observations(1.4, 2, sighting(1))  # before the filter's time 1.5
    assert loop.next_ready() is None
    assert loop.rejections == {'observation_out_of_order': 1}


def test_the_step_equals_the_filters_own_predict_update_resample():
    """What the node and the offline pipeline run is the core's step, nothing more."""
    loop = make_loop()
    twin = FastSlam(CONFIG, np.random.default_rng(4), initial_pose=(0.0, 0.0, 0.0))
    loop.add_odometry(1.0, (0.0, 0.0, 0.0))
    pose = (0.0, 0.0, 0.0)
    for k in range(30):
        pose = (pose[0] + 0.1 * math.cos(pose[2]), pose[1] + 0.1 * math.sin(pose[2]),
                pose[2] + 0.05)
        loop.add_odometry(1.0 + 0.1 * (k + 1), pose)
        observations = sighting(k % 4, 7)
        loop.queue_observations(1.0 + 0.1 * (k + 1), k, observations)
        loop.run_step()
        twin.step((0.1, 0.05), observations)
    # (the controls recovered from the odometry poses differ from the given ones in the
    # last bits only)
    np.testing.assert_allclose(loop.slam.poses, twin.poses, atol=1e-9)
    np.testing.assert_allclose(loop.slam.landmark_means, twin.landmark_means, atol=1e-9)


def test_an_invalid_entry_costs_that_entry_and_is_not_reported_to_the_broker():
    loop = make_loop()
    loop.add_odometry(1.0, (0.0, 0.0, 0.0))
    loop.add_odometry(1.1, (0.1, 0.0, 0.0))
    observations = Observations(ids=np.array([4, -1, 5]),
                                xy=np.array([[1.0, 0.0], [1.0, 0.0], [np.nan, 0.0]]))
    loop.queue_observations(1.1, 0, observations)
    outcome = loop.run_step()
    assert outcome.observed_ids.tolist() == [4]
    assert loop.reported_estimates(outcome).ids.tolist() == [4]
    assert loop.rejections == {'landmark_id_negative': 1, 'observation_non_finite': 1}


def test_a_full_queue_drops_its_oldest_set():
    loop = make_loop()
    loop.add_odometry(1.0, (0.0, 0.0, 0.0))
    for k in range(MAX_PENDING_OBSERVATIONS + 1):
        loop.queue_observations(2.0 + k, k, sighting(1))
    assert len(loop.pending) == MAX_PENDING_OBSERVATIONS
    assert loop.pending[0].step == 1
    assert loop.rejections == {'observation_queue_overflow': 1}


def test_bad_odometry_is_rejected_and_counted():
    rejected = []
    loop = make_loop(on_reject=lambda reason, detail: rejected.append(reason))
    assert loop.add_odometry(1.0, (0.0, 0.0, 0.0))
    assert not loop.add_odometry(1.0, (0.1, 0.0, 0.0))
    assert not loop.add_odometry(1.1, (5.0, 0.0, 0.0))
    assert rejected == ['odometry_stamp_not_increasing', 'odometry_jump']
    assert loop.rejections.total() == 2


def test_prediction_ahead_on_odometry_alone_only_once_it_runs_far_enough():
    loop = make_loop(max_prediction_interval_s=0.5)
    loop.add_odometry(1.0, (0.0, 0.0, 0.0))
    loop.add_odometry(1.4, (0.4, 0.0, 0.0))
    assert not loop.predict_ahead()
    loop.add_odometry(1.6, (0.6, 0.0, 0.0))
    assert loop.predict_ahead()
    assert loop.odometry.cursor_time == 1.6
    assert not make_loop().predict_ahead()  # no filter yet


def fused_entry(landmark_id, mean, contributors, variance=0.01):
    return (landmark_id, np.array(mean, dtype=float), variance * np.eye(2), 2, contributors)


def stepped_loop(robot_id='robot1'):
    loop = make_loop(robot_id)
    loop.add_odometry(1.0, (0.0, 0.0, 0.0))
    loop.add_odometry(1.1, (0.1, 0.0, 0.0))
    loop.queue_observations(1.1, 0, sighting(1, 2))
    loop.run_step()
    return loop


def test_the_entries_of_landmarks_the_robot_holds_are_applied_whoever_fused_them():
    """Its own landmarks, whether it contributed or the broker fused them without it (a
    distrusted robot still takes the others' map); a landmark it never saw is not taken."""
    for contributors in (('robot1', 'robot2'), ('robot2', 'robot3')):
        loop = stepped_loop()
        before = loop.slam.landmark_estimates().means.copy()
        assert loop.apply_fused_map(0, [fused_entry(1, before[0] + 0.05, contributors),
                                        fused_entry(7, (3.0, 3.0), ('robot2', 'robot3'))])
        assert loop.fused_applied == 1, contributors
        assert not np.allclose(loop.slam.landmark_estimates().means[0], before[0])
        assert 7 not in loop.slam.landmark_ids
    blind = make_loop('robot4')  # has seen nothing: untouched
    blind.add_odometry(1.0, (0.0, 0.0, 0.0))
    assert blind.apply_fused_map(0, [fused_entry(1, (1.0, 0.0), ('robot1', 'robot2'))])
    assert blind.fused_applied == 0 and blind.slam.num_landmarks == 0


@pytest.mark.parametrize('entry,reason', [
    (fused_entry(1, (np.nan, 0.0), ('robot1',)), 'fused_estimate_non_finite'),
    (fused_entry(-3, (1.0, 0.0), ('robot1',)), 'fused_landmark_id_negative'),
    (fused_entry(1, (1.0, 0.0), ('robot1',), variance=-1.0), 'fused_covariance_not_positive_definite'),
])
def test_a_map_with_an_invalid_entry_is_dropped_whole(entry, reason):
    loop = stepped_loop()
    before = loop.slam.landmark_estimates().means.copy()
    good = fused_entry(2, before[1] + 0.05, ('robot1', 'robot2'))
    assert not loop.apply_fused_map(0, [good, entry])
    assert loop.rejections == {reason: 1} and loop.fused_applied == 0
    np.testing.assert_array_equal(loop.slam.landmark_estimates().means, before)


def test_an_older_map_is_dropped_and_none_is_taken_before_the_filter_exists():
    loop = stepped_loop()
    assert loop.apply_fused_map(5, [])
    assert not loop.apply_fused_map(4, [])
    assert loop.rejections == {'fused_out_of_order': 1}
    assert not make_loop().apply_fused_map(0, [fused_entry(1, (1.0, 0.0), ('robot1', 'x'))])


def test_a_map_that_contradicts_the_robot_is_refused_and_counted():
    loop = stepped_loop()
    before = loop.slam.landmark_estimates().means.copy()
    assert loop.apply_fused_map(0, [fused_entry(1, before[0] + 50.0, ('robot1', 'robot2'),
                                                variance=1e-4)])
    assert loop.rejections == {'fused_estimates_inconsistent': 1}
    np.testing.assert_array_equal(loop.slam.landmark_estimates().means, before)
