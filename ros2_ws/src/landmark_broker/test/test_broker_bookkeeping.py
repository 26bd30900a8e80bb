"""LandmarkBroker bookkeeping: who contributes, input validation, staleness, restarts, sync."""
import numpy as np
import pytest

from landmark_broker.core import (
    FUSION_STRATEGIES, BrokerConfig, InvalidConfigError, InvalidEstimateError, LandmarkBroker,
    validate_estimate, validate_estimates)

TIMEOUT_S = 5.0
GOOD_COVARIANCE = [[0.5, 0.1], [0.1, 0.4]]


def make_broker(strategy='covariance_intersection', **overrides):
    return LandmarkBroker(
        BrokerConfig(strategy=strategy, staleness_timeout_s=TIMEOUT_S, **overrides))


def send(broker, robot_id, step, landmark_ids, now_s=None, stamp_s=None, mean_offset=0.0,
         counts=None):
    """Report valid estimates of ``landmark_ids`` at ``step``, stamped ``step`` seconds."""
    stamp_s = float(step) if stamp_s is None else stamp_s
    now_s = stamp_s if now_s is None else now_s
    count = len(landmark_ids)
    means = np.array([[float(i), 2.0 * i] for i in landmark_ids]).reshape(count, 2) + mean_offset
    return broker.receive(robot_id, step, stamp_s, now_s, np.array(landmark_ids, dtype=np.int64),
                          means, np.array([GOOD_COVARIANCE] * count).reshape(count, 2, 2),
                          np.ones(count, dtype=np.int64) if counts is None else np.array(counts))


@pytest.mark.parametrize('strategy', FUSION_STRATEGIES)
def test_a_landmark_seen_by_one_robot_is_never_fused(strategy):
    broker = make_broker(strategy)
    send(broker, 'r1', 0, [1, 2, 3])
    assert broker.fuse(0.0) == {}
    send(broker, 'r2', 0, [4, 5])  # no landmark in common
    for step in range(1, 4):
        send(broker, 'r1', step, [1, 2])
        send(broker, 'r2', step, [4])
        assert broker.fuse(float(step)) == {}


@pytest.mark.parametrize('strategy', FUSION_STRATEGIES)
def test_only_robots_that_reported_a_landmark_contribute_to_it(strategy):
    broker = make_broker(strategy)
    send(broker, 'r1', 0, [1, 2], counts=[3, 1])
    send(broker, 'r2', 0, [1], counts=[4])
    send(broker, 'r3', 0, [2, 9])
    fused = broker.fuse(0.0)
    assert sorted(fused) == [1, 2]
    assert fused[1].contributors == ('r1', 'r2')
    assert fused[1].observation_count == 7
    assert fused[2].contributors == ('r1', 'r3')
    assert fused[2].landmark_id == 2


def test_a_stale_robot_is_excluded_and_the_others_keep_fusing():
    broker = make_broker()
    for robot_id in ('r1', 'r2', 'r3'):
        send(broker, robot_id, 0, [1])
    assert broker.fuse(0.0)[1].contributors == ('r1', 'r2', 'r3')
    for step in range(1, 8):  # r3 falls silent
        send(broker, 'r1', step, [1])
        send(broker, 'r2', step, [1])
    assert broker.live_robots(7.0) == {'r1', 'r2'}
    assert broker.stale_robots(7.0) == {'r3'}
    assert broker.fuse(7.0)[1].contributors == ('r1', 'r2')


def test_a_landmark_left_with_one_live_contributor_drops_out_of_the_map():
    broker = make_broker()
    send(broker, 'r1', 0, [1])
    send(broker, 'r2', 0, [1])
    assert list(broker.fuse(0.0)) == [1]
    send(broker, 'r1', 6, [1])  # r2 silent for 6 s > 5 s
    assert broker.fuse(6.0) == {}
    send(broker, 'r2', 7, [])  # r2 back: its report of landmark 1 counts again
    assert broker.fuse(7.0)[1].contributors == ('r1', 'r2')


def test_a_late_joiner_just_works():
    broker = make_broker()
    for step in range(10):
        send(broker, 'r1', step, [1])
        send(broker, 'r2', step, [1])
        broker.fuse(float(step))
    send(broker, 'r3', 0, [1], now_s=10.0, stamp_s=10.0)  # its own step count, from 0
    fused = broker.fuse(10.0)
    assert fused[1].contributors == ('r1', 'r2', 'r3')
    assert broker.live_robots(10.0) == {'r1', 'r2', 'r3'}


def test_the_allow_list_rejects_other_robots():
    broker = make_broker(allowed_robots=('r1', 'r2'))
    send(broker, 'r1', 0, [1])
    result = send(broker, 'intruder', 0, [1])
    assert result.accepted == 0 and not result.message_accepted
    assert result.rejected_reasons == ('robot_not_allowed',)
    assert broker.rejection_counts == {'robot_not_allowed': 1}
    assert broker.live_robots(0.0) == {'r1'}
    assert broker.fuse(0.0) == {}


BAD_ESTIMATES = [
    ([np.nan, 0.0], GOOD_COVARIANCE, 5, 1, 'estimate_non_finite'),
    ([np.inf, 0.0], GOOD_COVARIANCE, 5, 1, 'estimate_non_finite'),
    ([0.0, 0.0], [[np.nan, 0.0], [0.0, 1.0]], 5, 1, 'covariance_non_finite'),
    ([0.0, 0.0], [[1.0, 0.2], [0.1, 1.0]], 5, 1, 'covariance_not_symmetric'),
    ([0.0, 0.0], [[1.0, 0.0], [0.0, -1.0]], 5, 1, 'covariance_not_positive_definite'),
    ([0.0, 0.0], [[1.0, 1.0], [1.0, 1.0]], 5, 1, 'covariance_not_positive_definite'),
    ([0.0, 0.0], [[1.0, 0.0], [0.0, 1e-14]], 5, 1, 'covariance_not_positive_definite'),
    ([0.0, 0.0], [[0.0, 0.0], [0.0, 0.0]], 5, 1, 'covariance_not_positive_definite'),
    ([0.0, 0.0], [[1e-310, 0.0], [0.0, 1e-310]], 5, 1, 'covariance_not_positive_definite'),
    ([-2e9, 0.0], GOOD_COVARIANCE, 5, 1, 'estimate_out_of_range'),
    ([0.0, 1.7e308], GOOD_COVARIANCE, 5, 1, 'estimate_out_of_range'),
    ([0.0, 0.0], [[1e13, 0.0], [0.0, 1e13]], 5, 1, 'covariance_out_of_range'),
    ([0.0, 0.0], [[1e-13, 0.0], [0.0, 1e-13]], 5, 1, 'covariance_out_of_range'),
    ([0.0, 0.0], GOOD_COVARIANCE, -1, 1, 'landmark_id_negative'),
    ([0.0, 0.0], GOOD_COVARIANCE, 1001, 1, 'landmark_id_out_of_range'),
    ([0.0, 0.0], GOOD_COVARIANCE, 5, 0, 'observation_count_invalid'),
    ([0.0, 0.0], GOOD_COVARIANCE, 5, 2.5, 'observation_count_invalid'),
    ([0.0, 0.0], GOOD_COVARIANCE, 5, np.nan, 'observation_count_invalid'),
]


@pytest.mark.parametrize('mean, covariance, landmark_id, count, reason', BAD_ESTIMATES)
def test_a_bad_estimate_is_rejected_and_counted_and_the_others_are_kept(
        mean, covariance, landmark_id, count, reason):
    broker = make_broker(max_landmark_id=1000)
    send(broker, 'r2', 0, [1, 2])
    result = broker.receive(
        'r1', 0, 0.0, 0.0, np.array([1, landmark_id, 2], dtype=np.int64),
        np.array([[1.0, 2.0], mean, [2.0, 4.0]]),
        np.array([GOOD_COVARIANCE, covariance, GOOD_COVARIANCE]), np.array([1, count, 1]))
    assert result.accepted == 2
    assert result.message_accepted
    assert [(r.reason, r.landmark_id) for r in result.rejections] == [(reason, landmark_id)]
    assert broker.rejection_counts == {reason: 1}
    assert broker.estimates_accepted == 4
    fused = broker.fuse(0.0)
    assert sorted(fused) == [1, 2]
    assert all(np.all(np.isfinite(f.covariance)) for f in fused.values())


def test_repeated_landmark_ids_in_one_message_are_all_rejected():
    broker = make_broker()
    result = send(broker, 'r1', 0, [3, 1, 3])
    assert result.accepted == 1
    assert result.rejected_reasons == ('landmark_id_duplicate', 'landmark_id_duplicate')
    assert broker.rejection_counts == {'landmark_id_duplicate': 2}


def test_each_kind_of_bad_message_is_rejected_whole_and_counted_once():
    broker = make_broker()
    send(broker, 'r1', 10, [1], now_s=10.0, stamp_s=10.0)
    bad_messages = [
        ('', 11, 10.5, 'robot_id_empty'),
        ('r1', -1, 10.5, 'step_invalid'),
        ('r1', 11.0, 10.5, 'step_invalid'),
        ('r1', 11, np.nan, 'stamp_invalid'),
        ('r1', 11, 4.0, 'estimate_stale'),  # older than now - 5 s
        ('r1', 11, 16.0, 'stamp_in_future'),  # newer than now + 5 s
        ('r1', 10, 10.5, 'step_out_of_order'),  # duplicate step
        ('r1', 9, 10.5, 'step_out_of_order'),
        ('r1', 11, 9.5, 'stamp_out_of_order'),
    ]
    for robot_id, step, stamp_s, reason in bad_messages:
        result = broker.receive(robot_id, step, stamp_s, 10.5, [1, 2], [[0.0, 0.0], [1.0, 1.0]],
                                [GOOD_COVARIANCE] * 2, [1, 1])
        assert result.accepted == 0
        assert result.rejections[0].landmark_id is None
        assert result.rejected_reasons == (reason,)
    assert broker.rejection_counts == {
        'estimate_stale': 1, 'robot_id_empty': 1, 'stamp_in_future': 1, 'stamp_invalid': 1,
        'stamp_out_of_order': 1, 'step_invalid': 2, 'step_out_of_order': 2}
    assert broker.estimates_accepted == 1


def test_rejected_messages_do_not_keep_a_robot_live():
    broker = make_broker()
    send(broker, 'r1', 10, [1])
    for now_s in (12.0, 14.0, 15.0):
        assert send(broker, 'r1', 3, [1], now_s=now_s, stamp_s=now_s).rejected_reasons == (
            'step_out_of_order',)
    assert broker.stale_robots(15.5) == {'r1'}
    assert send(broker, 'r1', 3, [1], now_s=15.5, stamp_s=15.5).accepted == 1


def test_garbage_never_raises():
    rng = np.random.default_rng(0)
    broker = make_broker()
    for step in range(200):
        size = int(rng.integers(0, 6))
        ids = rng.integers(-3, 10, size)
        means = rng.choice([0.0, 1.0, np.nan, np.inf, -np.inf, 1e308], size=(size, 2))
        covariances = rng.choice([0.0, 1.0, -1.0, np.nan, 1e-300, 1e300], size=(size, 2, 2))
        counts = rng.choice([-1, 0, 1, 5], size=size)
        result = broker.receive(str(rng.choice(['r1', 'r2', ''])), step, float(step), float(step),
                                ids, means, covariances, counts)
        assert result.accepted + len(result.rejections) in (size, 1, 0)
        for fused in broker.fuse(float(step)).values():
            assert np.all(np.isfinite(fused.mean)) and np.all(np.isfinite(fused.covariance))
            assert np.linalg.eigvalsh(fused.covariance).min() > 0.0


@pytest.mark.parametrize('strategy', FUSION_STRATEGIES)
def test_extreme_accepted_estimates_fuse_to_finite_ones(strategy):
    """Means and variances at the accepted bounds, in any mix, never overflow fusion."""
    rng = np.random.default_rng(1)
    coordinates = [0.0, 3.0, -1e9, 1e9, 1.7e308]
    variances = [1e-13, 1e-12, 1e-6, 1.0, 1e6, 1e12, 1e300]
    for _ in range(300):
        broker = make_broker(strategy)
        for step in range(3):
            for robot in range(int(rng.integers(2, 5))):
                xx, yy = rng.choice(variances, 2)
                xy = rng.choice([0.0, 0.5, -0.999999]) * np.sqrt(xx) * np.sqrt(yy)
                broker.receive(f'r{robot}', step, 0.0, 0.0, [1],
                               [rng.choice(coordinates, 2)], [[[xx, xy], [xy, yy]]], [1])
            for fused in broker.fuse(0.0).values():
                assert np.all(np.isfinite(fused.mean)) and np.all(np.isfinite(fused.covariance))


def test_malformed_arrays_are_programming_errors():
    broker = make_broker()
    with pytest.raises(ValueError):
        broker.receive('r1', 0, 0.0, 0.0, [1, 2], [[0.0, 0.0]], [GOOD_COVARIANCE], [1])
    with pytest.raises(TypeError):
        broker.receive('r1', 0, 0.0, 0.0, [1.5], [[0.0, 0.0]], [GOOD_COVARIANCE], [1])
    with pytest.raises(ValueError):
        broker.receive('r1', 0, 0.0, float('nan'), [1], [[0.0, 0.0]], [GOOD_COVARIANCE], [1])
    assert broker.estimates_accepted == 0 and broker.rejection_counts == {}


def test_an_empty_report_is_a_valid_step():
    broker = make_broker()
    result = broker.receive('r1', 0, 0.0, 0.0, [], [], [], [])
    assert result.accepted == 0 and result.message_accepted and not result.rejections
    assert broker.live_robots(0.0) == {'r1'}
    assert broker.pending_robots(0, 0.0) == frozenset()


def test_a_robot_that_restarts_after_being_stale_is_accepted_and_starts_afresh():
    broker = make_broker()
    for step in range(11):
        send(broker, 'r1', step, [1, 2])
        send(broker, 'r2', step, [1])
    assert sorted(broker.fuse(10.0)) == [1]
    # r1 restarts at once: step 0 again while still live is rejected...
    assert send(broker, 'r1', 0, [3], now_s=11.0, stamp_s=11.0).rejected_reasons == (
        'step_out_of_order',)
    # ...until it has been stale; then the report is accepted and its old reports dropped.
    send(broker, 'r2', 16, [2], now_s=16.0)
    result = send(broker, 'r1', 0, [3], now_s=16.0, stamp_s=16.0)
    assert result.accepted == 1
    assert broker.fuse(16.0) == {}  # r1 no longer holds landmarks 1 and 2
    send(broker, 'r1', 1, [2], now_s=17.0, stamp_s=17.0)
    assert broker.fuse(17.0)[2].contributors == ('r1', 'r2')


def test_a_robot_back_from_an_outage_keeps_its_reports():
    broker = make_broker()
    send(broker, 'r1', 0, [1])
    send(broker, 'r2', 0, [1])
    send(broker, 'r2', 20, [], now_s=20.0)
    assert broker.fuse(20.0) == {}
    send(broker, 'r1', 20, [], now_s=20.0)  # higher step after the silence: not a restart
    assert broker.fuse(20.0)[1].contributors == ('r1', 'r2')


def test_a_clock_that_jumps_back_restarts_every_robot():
    broker = make_broker()
    for step in range(100, 103):
        send(broker, 'r1', step, [1])
        send(broker, 'r2', step, [1])
    assert list(broker.fuse(102.0)) == [1]
    assert broker.stale_robots(1.0) == {'r1', 'r2'}  # the simulation restarted at t = 0
    send(broker, 'r1', 1, [2], now_s=1.0, stamp_s=1.0)
    send(broker, 'r2', 1, [2], now_s=1.0, stamp_s=1.0)
    assert broker.live_robots(1.0) == {'r1', 'r2'}
    assert list(broker.fuse(1.0)) == [2]


def test_forget_robot_drops_its_reports_and_its_history():
    broker = make_broker()
    send(broker, 'r1', 5, [1])
    send(broker, 'r2', 5, [1])
    broker.forget_robot('r1')
    broker.forget_robot('never_seen')
    assert broker.fuse(5.0) == {}
    assert broker.live_robots(5.0) == {'r2'}
    assert send(broker, 'r1', 0, [1], now_s=5.0, stamp_s=5.0).accepted == 1


@pytest.mark.parametrize('strategy', FUSION_STRATEGIES)
def test_fuse_is_idempotent_and_only_changed_landmarks_change(strategy):
    broker = make_broker(strategy)
    send(broker, 'r1', 0, [1, 2])
    send(broker, 'r2', 0, [1, 2], mean_offset=0.3)
    first = broker.fuse(0.0)
    again = broker.fuse(0.5)
    assert all(again[i] is first[i] for i in first)
    with pytest.raises(ValueError):
        first[1].mean[0] = 0.0  # the cached value cannot be changed by a caller
    send(broker, 'r1', 1, [2], mean_offset=1.0)
    changed = broker.fuse(1.0)
    assert changed[1] is first[1]
    assert not np.array_equal(changed[2].mean, first[2].mean)
    assert broker.fuse(1.0)[2] is changed[2]


@pytest.mark.parametrize('strategy', FUSION_STRATEGIES)
def test_the_order_in_which_robots_report_does_not_matter(strategy):
    results = []
    for order in (('r1', 'r2', 'r3'), ('r3', 'r1', 'r2')):
        broker = make_broker(strategy)
        for robot_id in order:
            send(broker, robot_id, 0, [1], mean_offset=0.1 * int(robot_id[1]),
                 counts=[int(robot_id[1])])
        results.append(broker.fuse(0.0)[1])
    np.testing.assert_array_equal(results[0].mean, results[1].mean)
    np.testing.assert_array_equal(results[0].covariance, results[1].covariance)
    assert results[0].contributors == results[1].contributors == ('r1', 'r2', 'r3')


def test_pending_robots_lists_who_a_synchronous_step_waits_for():
    broker = make_broker()
    assert broker.pending_robots(0, 0.0) == frozenset()
    send(broker, 'r1', 0, [1])
    send(broker, 'r2', 0, [])
    assert broker.pending_robots(0, 0.0) == frozenset()
    assert broker.pending_robots(1, 1.0) == {'r1', 'r2'}
    send(broker, 'r2', 1, [1])
    assert broker.pending_robots(1, 1.0) == {'r1'}
    send(broker, 'r1', 1, [])
    assert broker.pending_robots(1, 1.0) == frozenset()
    send(broker, 'r1', 2, [])
    assert broker.pending_robots(2, 2.0) == {'r2'}
    assert broker.pending_robots(2, 6.5) == frozenset()  # r2 stale: not waited for


def test_pending_robots_waits_for_every_allowed_robot_even_before_it_is_heard():
    broker = make_broker(allowed_robots=('r1', 'r2', 'r3'))
    send(broker, 'r1', 0, [])
    assert broker.pending_robots(0, 0.0) == {'r2', 'r3'}
    send(broker, 'r2', 0, [])
    send(broker, 'r3', 0, [])
    assert broker.pending_robots(0, 0.0) == frozenset()


@pytest.mark.parametrize('field, value', [
    ('strategy', 'median'),
    ('staleness_timeout_s', 0.0),
    ('staleness_timeout_s', float('inf')),
    ('staleness_timeout_s', True),
    ('allowed_robots', ['r1']),
    ('allowed_robots', ('r1', '')),
    ('max_landmark_id', -1),
    ('max_landmark_id', 10.0),
    ('symmetry_rtol', -1e-9),
    ('max_condition_number', 0.5),
])
def test_an_invalid_config_raises_a_value_error_naming_the_field(field, value):
    config = BrokerConfig(**{field: value})
    with pytest.raises(InvalidConfigError) as raised:
        config.validate()
    assert raised.value.field == field
    assert isinstance(raised.value, ValueError)
    with pytest.raises(InvalidConfigError):
        LandmarkBroker(config)


def test_a_valid_config_validates_to_itself():
    config = BrokerConfig(allowed_robots=('r1', 'r2'), max_landmark_id=np.int64(23))
    assert config.validate() is config


@pytest.mark.parametrize('mean, covariance, landmark_id, count, reason', BAD_ESTIMATES)
def test_estimates_checked_at_once_fail_as_the_bad_one_alone(
        mean, covariance, landmark_id, count, reason):
    """validate_estimates over good estimates and one bad one raises the bad one's reason and
    message, as validate_estimate of it alone; over the good ones alone, nothing."""
    ids = np.array([1, landmark_id, 2], dtype=np.int64)
    means = np.array([[1.0, 2.0], mean, [2.0, 4.0]])
    covariances = np.array([GOOD_COVARIANCE, covariance, GOOD_COVARIANCE])
    counts = np.array([1, count, 1], dtype=float)
    with pytest.raises(InvalidEstimateError) as alone:
        validate_estimate(landmark_id, means[1], covariances[1], counts[1], 1000)
    with pytest.raises(InvalidEstimateError) as together:
        validate_estimates(ids, means, covariances, counts, 1000)
    assert together.value.reason == alone.value.reason == reason
    assert str(together.value) == str(alone.value)
    validate_estimates(ids[[0, 2]], means[[0, 2]], covariances[[0, 2]], counts[[0, 2]], 1000)
