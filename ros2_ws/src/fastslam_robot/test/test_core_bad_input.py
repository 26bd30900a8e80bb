"""Bad input raises its ValueError subclass with a machine-readable reason, changing nothing;
a bad entry of an observation set is left out with its reason, and costs nothing else."""
import copy

import numpy as np
import pytest

from fastslam_robot.core.config import EXTERNAL_ESTIMATE_MODES
from fastslam_robot.core import (DroppedObservation, FastSlam, FastSlamConfig, InvalidControlError,
                                 InvalidEstimateError, InvalidInputError,
                                 InvalidObservationError, Observations)

GOOD_CONTROL = (0.1, 0.05)
NOT_SYMMETRIC = [[0.01, 0.002], [0.0, 0.01]]
NOT_POSITIVE_DEFINITE = [[0.01, 0.02], [0.02, 0.01]]


def observations(ids=(1,), xy=((1.0, 0.5),), covariances=None, has_covariance=None):
    return Observations(ids=np.array(ids), xy=np.array(xy, dtype=float),
                        covariances=None if covariances is None else np.array(covariances),
                        has_covariance=has_covariance)


@pytest.fixture
def slam():
    """A filter with three landmarks mapped, a cap of four, and uneven weights."""
    config = FastSlamConfig(num_particles=6, max_landmarks=4, max_step_distance_m=0.5,
                            max_step_rotation_rad=0.5, max_observation_range_m=5.0)
    filter_ = FastSlam(config, np.random.default_rng(1), initial_pose=(0.0, 0.0, 0.3))
    filter_.step(GOOD_CONTROL, observations(ids=[1, 2, 3], xy=[[1.0, 0.5], [2.0, -1.0],
                                                               [3.0, 0.0]]))
    filter_.step(GOOD_CONTROL, observations(ids=[1, 2], xy=[[0.9, 0.5], [1.9, -1.1]]))
    return filter_


def snapshot(slam):
    return {
        'poses': slam.poses.copy(), 'weights': slam.weights,
        'means': slam.landmark_means.copy(), 'covs': slam.landmark_covariances.copy(),
        'error': slam.error_covariance, 'ids': slam.landmark_ids.copy(),
        'estimates': slam.landmark_estimates(),
        'rng': slam._rng.bit_generator.state,
    }


def assert_unchanged(slam, before):
    after = snapshot(slam)
    assert after['rng'] == before['rng']  # not even a random draw was consumed
    for key in ('poses', 'weights', 'means', 'covs', 'error', 'ids'):
        np.testing.assert_array_equal(after[key], before[key])
    np.testing.assert_array_equal(after['estimates'].observation_counts,
                                  before['estimates'].observation_counts)


BAD_CONTROLS = {
    'control_non_finite': (np.nan, 0.0),
    'control_infinite': (0.1, np.inf),
    'control_out_of_range': (0.6, 0.0),
    'control_rotation_out_of_range': (0.1, -0.7),
    'control_shape_invalid': (0.1, 0.0, 0.0),
}
GOOD_ENTRIES = dict(ids=[1, 2, 5], xy=[[1.0, 0.5], [2.0, -1.0], [0.5, 0.5]])
# One bad entry each (landmark id, xy, own covariance or None), inserted among GOOD_ENTRIES.
BAD_ENTRIES = {
    'observation_non_finite': (4, (np.nan, 1.0), None),
    'observation_infinite': (4, (1.0, -np.inf), None),
    'observation_out_of_range': (2, (4.0, 3.1), None),
    'observation_huge': (2, (1e300, 1e300), None),
    'landmark_id_negative': (-4, (2.0, 0.0), None),
    'landmark_id_out_of_range': (2**40, (2.0, 0.0), None),
    'covariance_out_of_range': (1, (1.0, 0.5), [[1e13, 0.0], [0.0, 1.0]]),
    'covariance_not_symmetric': (1, (1.0, 0.5), NOT_SYMMETRIC),
    'covariance_not_positive_definite': (1, (1.0, 0.5), NOT_POSITIVE_DEFINITE),
    'covariance_non_finite': (1, (1.0, 0.5), [[np.nan, 0.0], [0.0, 1.0]]),
}


def reason_of(case):
    return (case.replace('_infinite', '_non_finite').replace('_rotation', '')
            .replace('observation_huge', 'observation_out_of_range'))


def with_entry(entry, at, ids=GOOD_ENTRIES['ids'], xy=GOOD_ENTRIES['xy']):
    """Observations of ``ids, xy`` (the default covariance) with ``entry`` inserted at ``at``."""
    landmark_id, z, covariance = entry
    ids, xy = list(ids), [list(v) for v in xy]
    ids.insert(at, landmark_id)
    xy.insert(at, list(z))
    covariances = np.tile(np.eye(2), (len(ids), 1, 1))
    has_covariance = np.zeros(len(ids), dtype=bool)
    if covariance is not None:
        covariances[at], has_covariance[at] = covariance, True
    return observations(ids=ids, xy=xy, covariances=covariances, has_covariance=has_covariance)


@pytest.mark.parametrize('case', BAD_CONTROLS)
def test_bad_control_raises_its_reason_and_changes_nothing(slam, case):
    before = snapshot(slam)
    with pytest.raises(InvalidControlError) as error:
        slam.step(BAD_CONTROLS[case], observations())
    assert isinstance(error.value, InvalidInputError) and isinstance(error.value, ValueError)
    assert error.value.reason == reason_of(case)
    assert_unchanged(slam, before)


@pytest.mark.parametrize('at', [0, 2, 3])
@pytest.mark.parametrize('case', BAD_ENTRIES)
def test_a_bad_entry_costs_that_entry_only(slam, case, at):
    """The step with a bad entry is the step without it, bit for bit (random draws too),
    and reports the entry dropped with its reason."""
    clean = copy.deepcopy(slam)
    clean_result = clean.step(GOOD_CONTROL, observations(**GOOD_ENTRIES))
    result = slam.step(GOOD_CONTROL, with_entry(BAD_ENTRIES[case], at))
    assert result.dropped == (DroppedObservation(at, BAD_ENTRIES[case][0], reason_of(case)),)
    assert clean_result.dropped == ()
    assert_unchanged(slam, snapshot(clean))
    assert (result.new_landmarks, result.updated_landmarks) == (
        clean_result.new_landmarks, clean_result.updated_landmarks) == ((5,), (1, 2))


@pytest.mark.parametrize('case', BAD_ENTRIES)
def test_update_drops_a_bad_entry_as_step_does(slam, case):
    clean = copy.deepcopy(slam)
    clean.update(observations(**GOOD_ENTRIES))
    result = slam.update(with_entry(BAD_ENTRIES[case], 1))
    assert [(d.index, d.reason) for d in result.dropped] == [(1, reason_of(case))]
    assert_unchanged(slam, snapshot(clean))


def test_a_set_of_bad_entries_only_is_a_step_without_observations(slam):
    """The motion is kept: the particles move, the map stays as it was."""
    bad = list(BAD_ENTRIES.values())
    given = observations(ids=[b[0] for b in bad], xy=[b[1] for b in bad],
                         covariances=[b[2] if b[2] is not None else np.eye(2) for b in bad],
                         has_covariance=np.array([b[2] is not None for b in bad]))
    clean = copy.deepcopy(slam)
    clean.step(GOOD_CONTROL, Observations.empty())
    before = snapshot(slam)
    result = slam.step(GOOD_CONTROL, given)
    assert [d.reason for d in result.dropped] == [reason_of(case) for case in BAD_ENTRIES]
    assert [d.index for d in result.dropped] == list(range(len(bad)))
    assert_unchanged(slam, snapshot(clean))
    assert not np.array_equal(slam.poses, before['poses'])


def test_entries_beyond_the_maps_room_are_dropped_the_rest_kept(slam):
    """Three landmarks of four mapped: of the new ids 8 and 9 (in order of appearance) 8
    fits, every entry of 9 is dropped; the mapped landmark's entry is used."""
    clean = copy.deepcopy(slam)
    clean_result = clean.step(GOOD_CONTROL, observations(ids=[1, 8, 8], xy=[[1, 0]] * 3))
    result = slam.step(GOOD_CONTROL, observations(ids=[1, 8, 9, 8, 9], xy=[[1, 0]] * 5))
    assert result.dropped == (DroppedObservation(2, 9, 'map_full'),
                              DroppedObservation(4, 9, 'map_full'))
    assert result.new_landmarks == clean_result.new_landmarks == (8,)
    assert_unchanged(slam, snapshot(clean))
    assert slam.num_landmarks == 4


def test_an_entry_fails_its_first_check_only(slam):
    result = slam.update(observations(ids=[-1, 2**40, 3], xy=[[np.nan, 0.0], [50.0, 0.0],
                                                               [np.inf, 1.0]]))
    assert [d.reason for d in result.dropped] == [
        'landmark_id_negative', 'landmark_id_out_of_range', 'observation_non_finite']


def test_screen_observations_says_what_update_would_use_and_changes_nothing(slam):
    given = with_entry(BAD_ENTRIES['covariance_not_symmetric'], 1)
    before = snapshot(slam)
    kept, dropped = slam.screen_observations(given)
    assert_unchanged(slam, before)
    assert [(d.index, d.landmark_id, d.reason) for d in dropped] == [
        (1, 1, 'covariance_not_symmetric')]
    assert kept.ids.tolist() == GOOD_ENTRIES['ids'] and not kept.has_covariance.any()
    twin = copy.deepcopy(slam)
    assert twin.update(kept).dropped == ()
    slam.update(given)
    assert_unchanged(slam, snapshot(twin))
    clean = observations(**GOOD_ENTRIES)
    assert slam.screen_observations(clean) == (clean, ())


def test_a_far_landmark_in_a_large_world_costs_itself_not_the_step():
    """A 20 m world with the default 10 m range (PythonRobotics' example): the far reading
    is dropped, the near one and the control are used."""
    slam = FastSlam(FastSlamConfig(num_particles=10), np.random.default_rng(0))
    result = slam.step((0.5, 0.1), Observations(ids=[0, 1], xy=[[15.0, 5.0], [3.0, 1.0]]))
    assert [(d.landmark_id, d.reason) for d in result.dropped] == [
        (0, 'observation_out_of_range')]
    assert result.new_landmarks == (1,) and slam.num_landmarks == 1
    assert slam.pose_estimate()[0][0] > 0.4


def test_bad_predict_changes_nothing(slam):
    before = snapshot(slam)
    with pytest.raises(InvalidControlError) as error:
        slam.predict((np.nan, 0.0))
    assert error.value.reason == 'control_non_finite'
    assert_unchanged(slam, before)


def test_the_map_may_fill_up_exactly(slam):
    result = slam.step(GOOD_CONTROL, observations(ids=[7, 7], xy=[[1.0, 0.0], [1.0, 0.1]]))
    assert result.new_landmarks == (7,) and slam.num_landmarks == 4
    with pytest.raises(InvalidEstimateError) as error:
        slam.apply_external_estimate(8, (1.0, 1.0), np.eye(2))
    assert error.value.reason == 'map_full'
    slam.apply_external_estimate(7, (1.0, 1.0), np.eye(2))  # a mapped landmark is fine


def test_unused_covariance_rows_are_not_checked(slam):
    """A row whose has_covariance is False is neither checked nor used: the step with an
    invalid covariance there equals, bit for bit, the step with a valid one there."""
    def stepped(unused_row):
        twin = copy.deepcopy(slam)
        twin.step(GOOD_CONTROL, observations(
            ids=[1, 2], xy=[[1.0, 0.5], [2.0, -1.0]],
            covariances=[unused_row, [[0.02, 0.0], [0.0, 0.02]]],
            has_covariance=np.array([False, True])))
        return twin

    before = snapshot(slam)
    with_garbage = stepped(NOT_POSITIVE_DEFINITE)
    with_valid = stepped([[0.5, 0.1], [0.1, 0.5]])
    assert_unchanged(with_valid, snapshot(with_garbage))  # the same state after the step
    assert not np.array_equal(with_garbage.poses, before['poses'])  # and the step ran
    assert not np.array_equal(with_garbage.landmark_covariances, before['covs'])


@pytest.mark.parametrize('kwargs,reason', [
    (dict(ids=np.array([1.5]), xy=[[1.0, 0.0]]), 'landmark_id_not_integer'),
    (dict(ids=np.array([1, 2]), xy=[[1.0, 0.0]]), 'observation_shape_invalid'),
    (dict(ids=np.array([[1]]), xy=[[1.0, 0.0]]), 'observation_shape_invalid'),
    (dict(ids=np.array([1]), xy=[[1.0, 0.0]], covariances=np.eye(2)),
     'observation_shape_invalid'),
    (dict(ids=np.array([1]), xy=[[1.0, 0.0]], covariances=np.eye(2)[None],
          has_covariance=np.array([1])), 'observation_shape_invalid'),
    (dict(ids=np.array([1]), xy=[[1.0, 0.0]], has_covariance=np.array([True])),
     'observation_shape_invalid'),
])
def test_malformed_observations_are_rejected_on_construction(kwargs, reason):
    with pytest.raises(InvalidObservationError) as error:
        Observations(**kwargs)
    assert error.value.reason == reason


def test_empty_observations_are_fine(slam):
    assert len(Observations(ids=[], xy=[])) == 0
    result = slam.step(GOOD_CONTROL, Observations.empty())
    assert result.new_landmarks == () and result.updated_landmarks == ()


BAD_ESTIMATES = {
    'landmark_id_negative': (-1, (1.0, 1.0), np.eye(2)),
    'landmark_id_not_integer': (2.0, (1.0, 1.0), np.eye(2)),
    'landmark_id_bool': (True, (1.0, 1.0), np.eye(2)),
    'landmark_id_out_of_range': (65536, (1.0, 1.0), np.eye(2)),
    'estimate_non_finite': (2, (np.nan, 1.0), np.eye(2)),
    'estimate_out_of_range': (2, (1.0, -2e9), np.eye(2)),
    'covariance_out_of_range': (2, (1.0, 1.0), [[1.0, 0.0], [0.0, 1e300]]),
    'estimate_shape_invalid': (2, (1.0, 1.0, 0.0), np.eye(2)),
    'covariance_not_symmetric': (2, (1.0, 1.0), NOT_SYMMETRIC),
    'covariance_not_positive_definite': (2, (1.0, 1.0), NOT_POSITIVE_DEFINITE),
    'covariance_non_finite': (2, (1.0, 1.0), [[np.inf, 0.0], [0.0, 1.0]]),
    'map_full': (99, (1.0, 1.0), np.eye(2)),
}


@pytest.mark.parametrize('case', BAD_ESTIMATES)
@pytest.mark.parametrize('mode', EXTERNAL_ESTIMATE_MODES)
def test_bad_external_estimate_raises_its_reason_and_changes_nothing(slam, case, mode):
    slam.apply_external_estimate(4, (5.0, 5.0), np.eye(2))  # fill the map
    landmark_id, mean, cov = BAD_ESTIMATES[case]
    before = snapshot(slam)
    with pytest.raises(InvalidEstimateError) as error:
        slam.apply_external_estimate(landmark_id, mean, cov, mode=mode)
    assert error.value.reason == case.replace('_bool', '_not_integer')
    assert_unchanged(slam, before)


@pytest.mark.parametrize('case', [c for c in BAD_ESTIMATES if c != 'map_full'])
def test_check_external_estimates_raises_as_apply_would_and_changes_nothing(slam, case):
    bad, good = BAD_ESTIMATES[case], (3, (2.0, 1.0), np.eye(2))
    # One bad estimate among good ones; alone where an array could not hold it (a bool
    # among ints becomes an int, a longer mean makes a ragged list).
    estimates = [bad] if case in ('landmark_id_bool', 'estimate_shape_invalid') else [
        good, bad, good]
    before = snapshot(slam)
    with pytest.raises(InvalidEstimateError) as error:
        slam.check_external_estimates(*map(list, zip(*estimates)))
    assert error.value.reason == case.replace('_bool', '_not_integer')
    assert_unchanged(slam, before)


def test_check_external_estimates_does_not_check_the_capacity(slam):
    slam.check_external_estimates([99, 100], [(1.0, 1.0), (2.0, 2.0)], [np.eye(2)] * 2)
    slam.check_external_estimates([], np.empty((0, 2)), np.empty((0, 2, 2)))


def test_landmark_ids_beyond_int64_are_out_of_range(slam):
    with pytest.raises(InvalidEstimateError) as error:
        slam.apply_external_estimate(2**64, (1.0, 1.0), np.eye(2))
    assert error.value.reason == 'landmark_id_out_of_range'


@pytest.mark.parametrize('mode', EXTERNAL_ESTIMATE_MODES)
def test_random_garbage_never_makes_an_estimate_non_finite(mode):
    rng = np.random.default_rng(0)
    values = [0.0, 1.0, -2.0, 1e-12, 1e-6, 1e9, 1e12, 1e150, 1e300, 1.7e308, np.nan, np.inf]
    for trial in range(40):
        slam = FastSlam(FastSlamConfig(num_particles=20, external_estimate_mode=mode,
                                       max_landmarks=16), np.random.default_rng(trial))
        for _ in range(40):
            try:
                kind = rng.integers(3)
                if kind == 0:
                    slam.predict(rng.choice(values, 2) * rng.choice([1.0, 1e-3]))
                elif kind == 1:
                    count = int(rng.integers(4))
                    covariances = rng.choice(values, (count, 2, 2))
                    covariances[:, 1, 0] = covariances[:, 0, 1]
                    slam.update(Observations(
                        ids=rng.integers(-1, 20, count),
                        xy=rng.choice(values, (count, 2)) * rng.choice([1.0, 1e-6]),
                        covariances=covariances if rng.random() < 0.5 else None))
                    slam.resample_if_needed()
                else:
                    covariance = np.diag(rng.choice(values, 2))
                    slam.apply_external_estimate(int(rng.integers(-1, 20)),
                                                 rng.choice(values, 2), covariance)
            except InvalidInputError:
                pass
            mean, covariance = slam.pose_estimate()
            estimates = slam.landmark_estimates()
            for array in (mean, covariance, slam.weights, estimates.means,
                          estimates.covariances):
                assert np.isfinite(array).all()


def test_unknown_mode_is_a_programming_error(slam):
    with pytest.raises(ValueError) as error:
        slam.apply_external_estimate(1, (1.0, 1.0), np.eye(2), mode='average')
    assert not isinstance(error.value, InvalidInputError)


def test_invalid_initial_pose():
    with pytest.raises(InvalidInputError) as error:
        FastSlam(FastSlamConfig(), np.random.default_rng(0), initial_pose=(0.0, np.nan, 0.0))
    assert error.value.reason == 'initial_pose_invalid'
    with pytest.raises(TypeError):
        FastSlam(FastSlamConfig(), rng=np.random.RandomState(0))
