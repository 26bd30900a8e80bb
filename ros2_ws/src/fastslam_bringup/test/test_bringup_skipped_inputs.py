"""Evaluation and replay count only what the robots accepted, and say what they skipped.

The reference run's bag gets the observation set that `ros2 topic pub` put into a real
run: robot1, step 999, no frame, stamped as a step the robot ran. The robot rejected it
(its status counted it); before, the evaluation took step 999 as that stamp's step
(``final_step: 999``, the final error from the wrong step) and the player made it a step
no robot ever reports (the replay waited out its sync timeout).
"""
import numpy as np
import pytest
import synthetic_bag_helper as synthetic

from fastslam_bag.player_node import ReplaySteps
from fastslam_bringup import evaluation

INJECTED_STEP = 999


def inject(bag):
    bag.observations('robot1', INJECTED_STEP, [4], stamp_ns=synthetic.step_stamp_ns(0),
                     frame_id='')
    bag.status('robot1', synthetic.STEPS - 1, {'observation_wrong_frame': 1})


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('injected')
    return (synthetic.reference_bag(root / 'clean'),
            synthetic.reference_bag(root / 'injected', extra=inject))


def test_the_evaluation_skips_the_set_the_robot_did_not_run(bags):
    clean, injected = (evaluation.summarize(evaluation.read_run(bag)) for bag in bags)
    robot1, expected = injected['robots']['robot1'], clean['robots']['robot1']
    assert robot1['final_step'] == synthetic.STEPS - 1
    assert robot1['observation_sets_skipped'] == 1
    assert robot1['rejected_inputs'] == {'observation_wrong_frame': 1}
    assert clean['robots']['robot1']['observation_sets_skipped'] == 0
    assert clean['robots']['robot1']['rejected_inputs'] is None  # no status recorded
    for key in ('pose_steps', 'final_pose_error_m', 'pose_rmse_m', 'landmarks_seen',
                'landmark_rmse_m', 'shared_landmarks_mapped'):
        assert robot1[key] == expected[key], key
    # Landmark 4 (robot2's) is not shared: the injected set's sighting does not count.
    assert injected['shared_landmark_ids'] == clean['shared_landmark_ids']
    assert injected['first_common_landmark_step'] == clean['first_common_landmark_step']


def test_the_series_file_keeps_what_was_skipped(bags, tmp_path):
    series = evaluation.read_run(bags[1])
    evaluation.save_series(series, tmp_path / 'series.npz')
    loaded = evaluation.load_series(tmp_path / 'series.npz')
    assert loaded.skipped_observations == {'robot1': 1, 'robot2': 0}
    assert loaded.rejected_inputs == {'robot1': {'observation_wrong_frame': 1}}


def test_the_player_replays_only_the_sets_a_robot_takes(bags):
    clean, injected = (ReplaySteps(bag) for bag in bags)
    assert [step for step, _, _ in injected.steps] == list(range(synthetic.STEPS))
    assert [step for step, _, _ in injected.steps] == [step for step, _, _ in clean.steps]
    assert dict(injected.skipped) == {'observation_wrong_frame': 1}
    assert not clean.skipped
    assert [group for _, _, group in injected.steps] == [group for _, _, group in clean.steps]


@pytest.mark.parametrize('frame_id,stamp_step,step,reason', [
    ('', 0, INJECTED_STEP, 'observation_wrong_frame'),
    ('robot1/base_link', 0, INJECTED_STEP, 'observation_out_of_order'),  # an old stamp
    ('robot1/base_link', None, 2, 'observation_step_out_of_order'),  # a new stamp, old step
])
def test_the_player_applies_the_robot_s_rule(tmp_path, frame_id, stamp_step, step, reason):
    def extra(bag):
        stamp = (synthetic.step_stamp_ns(stamp_step) if stamp_step is not None
                 else synthetic.step_stamp_ns(3) + 1000)
        bag.observations('robot1', step, [1], stamp_ns=stamp, frame_id=frame_id)
    replay = ReplaySteps(synthetic.reference_bag(tmp_path / 'bag', extra=extra))
    assert dict(replay.skipped) == {reason: 1}
    assert [s for s, _, _ in replay.steps] == list(range(synthetic.STEPS))
    assert np.isfinite(replay.step_period_s)
