"""Evidence over time (core/consistency.py, DisagreementCusum): a robot whose estimates keep
disagreeing with the others' is distrusted and none of its estimates is fused; honest robots
are not; a distrusted robot that agrees again is fused again."""
import numpy as np
import pytest
from landmark_broker.core.broker import BrokerConfig, LandmarkBroker
from landmark_broker.core.consistency import (DisagreementCusum, disagreement,
                                              trace_weighted_intersection)
from landmark_broker.core.validation import InvalidConfigError

COV = 0.01 * np.eye(2)
LIMIT = 30.0
TRUTH = {i: np.array([float(i), 0.5 * i]) for i in range(1, 9)}


def report(broker, robot, step, ids, rng, offset=(0.0, 0.0), stated=1.0):
    """Robot's estimates of ``ids``: the truth plus an error drawn from COV, reported with
    the covariance ``stated`` x COV (1: honest)."""
    ids = sorted(ids)
    means = [TRUTH[i] + offset + rng.multivariate_normal([0.0, 0.0], COV) for i in ids]
    broker.receive(robot, step, float(step), float(step), ids, means,
                   [stated * COV] * len(ids), [step + 1] * len(ids))


def run(broker, steps, rng, offsets=None, first_step=0, stated=1.0):
    """Robots a, b, c, each seeing five of the eight landmarks at every step."""
    seen = {'a': range(1, 6), 'b': range(3, 8), 'c': range(2, 7)}
    fused = None
    for step in range(first_step, first_step + steps):
        for robot, ids in seen.items():
            report(broker, robot, step, ids, rng, (offsets or {}).get(robot, (0.0, 0.0)),
                   stated)
        fused = broker.fuse(float(step))
    return fused


def test_the_others_are_combined_by_a_consistent_intersection():
    """Against one other robot the test is that robot's own; against several, the weighted
    intersection's covariance bounds the actual spread of its mean (independent others)."""
    mean, other = np.array([0.3, 0.0]), np.array([0.0, 0.0])
    assert disagreement(mean, COV, other[None], COV[None],
                        trace_weighted_intersection) == pytest.approx(
        0.09 / 0.02)
    rng = np.random.default_rng(1)
    draws = np.array([disagreement(
        rng.multivariate_normal([0.0, 0.0], COV), COV,
        rng.multivariate_normal([0.0, 0.0], COV, size=3), np.tile(COV, (3, 1, 1)),
        trace_weighted_intersection)
        for _ in range(4000)])
    # honest and independent: the difference's covariance is COV + COV / 3, the test's
    # COV + COV (the intersection of three equal ones): T averages 4/3, under chi-square's 2
    assert draws.mean() == pytest.approx(4.0 / 3.0, rel=0.06)


def test_honest_robots_are_never_distrusted():
    broker = LandmarkBroker(BrokerConfig(disagreement_cusum_limit=LIMIT))
    run(broker, 300, np.random.default_rng(2))  # 4,500 tests
    assert broker.distrusted == {}
    assert broker.consistency_counts.get('distrusted', 0) == 0


@pytest.mark.parametrize('config', [BrokerConfig(),
                                    BrokerConfig(strategy='mean', disagreement_cusum_limit=10.0)],
                         ids=['the default: no limit', 'the report\'s averaging'])
def test_without_a_limit_or_with_the_reports_averaging_nothing_is_tested(config):
    broker = LandmarkBroker(config)
    fused = run(broker, 50, np.random.default_rng(3), offsets={'c': (0.5, 0.0)})
    assert broker.distrusted == {} and 'distrusted' not in broker.consistency_counts
    assert any('c' in landmark.contributors for landmark in fused.values())


def test_a_limit_of_10_distrusts_a_robot_whose_map_is_offset_and_no_other():
    """A limit of 10 with covariances stated twice too large, as the robots state theirs
    (landmark NEES about 1): the honest robots stay trusted over 4,500 tests; a map 0.5 m
    off is distrusted within three steps (15 of its tests)."""
    broker = LandmarkBroker(BrokerConfig(disagreement_cusum_limit=10.0))
    rng = np.random.default_rng(3)
    run(broker, 300, rng, stated=2.0)
    assert broker.distrusted == {}
    run(broker, 3, rng, offsets={'c': (0.5, 0.0)}, first_step=300, stated=2.0)
    assert set(broker.distrusted) == {'c'}


def test_a_robot_whose_map_is_offset_is_distrusted_and_fused_again_once_it_agrees():
    broker = LandmarkBroker(BrokerConfig(disagreement_cusum_limit=LIMIT))
    rng = np.random.default_rng(4)
    # 0.3 m off: T about 0.09 / 0.015 = 6 a test, inside a 99 % gate (9.2) most of the time
    fused = run(broker, 10, rng, offsets={'c': (0.3, 0.0)})
    assert set(broker.distrusted) == {'c'} and broker.distrusted['c'] > LIMIT
    assert broker.consistency_counts['distrusted'] == 1
    assert all('c' not in landmark.contributors for landmark in fused.values())
    assert {landmark.contributors for landmark in fused.values()} <= {('a', 'b')}
    # still off: still distrusted, counted once
    run(broker, 40, rng, offsets={'c': (0.3, 0.0)}, first_step=10)
    assert set(broker.distrusted) == {'c'} and broker.consistency_counts['distrusted'] == 1
    # it agrees again: the evidence (at its cap, 2 x LIMIT) falls by 2 - T a test (T about
    # 1.5 against two others), to 0 within 120 tests, and c is fused again
    fused = run(broker, 20, rng, first_step=50)
    assert 'c' in broker.distrusted
    fused = run(broker, 20, rng, first_step=70)
    assert broker.distrusted == {}
    assert any('c' in landmark.contributors for landmark in fused.values())


def test_two_robots_that_disagree_are_both_distrusted_until_they_agree():
    cusum = DisagreementCusum(LIMIT)
    broker_reports = {}

    class Report:  # what DisagreementCusum reads of a LandmarkReport
        def __init__(self, mean, version):
            self.mean, self.covariance, self.version = np.asarray(mean), COV, version

    version = 0
    for step in range(30):
        for robot, offset in (('a', 0.0), ('b', 0.4)):
            for landmark in (1, 2, 3):
                version += 1
                broker_reports.setdefault(landmark, {})[robot] = Report(
                    TRUTH[landmark] + [offset, 0.0], version)
        cusum.update(broker_reports, frozenset({'a', 'b'}))
    assert cusum.distrusted == {'a', 'b'}
    for step in range(30):
        for robot in ('a', 'b'):
            for landmark in (1, 2, 3):
                version += 1
                broker_reports[landmark][robot] = Report(TRUTH[landmark], version)
        cusum.update(broker_reports, frozenset({'a', 'b'}))
    assert cusum.distrusted == frozenset() and cusum.sums == {'a': 0.0, 'b': 0.0}
    # a report not new since the last update is not tested again
    before = cusum.sums
    cusum.update(broker_reports, frozenset({'a', 'b'}))
    assert cusum.sums == before


def test_a_restarted_robot_starts_without_evidence():
    broker = LandmarkBroker(BrokerConfig(disagreement_cusum_limit=LIMIT,
                                         staleness_timeout_s=5.0))
    rng = np.random.default_rng(5)
    run(broker, 10, rng, offsets={'c': (0.3, 0.0)})
    assert 'c' in broker.distrusted
    broker.forget_robot('c')
    assert broker.distrusted == {}


@pytest.mark.parametrize('limit', [-1.0, float('inf'), float('nan'), True])
def test_a_bad_limit_is_refused(limit):
    with pytest.raises(InvalidConfigError, match='disagreement_cusum_limit'):
        BrokerConfig(disagreement_cusum_limit=limit).validate()


def test_a_trusted_robot_is_not_judged_by_a_distrusted_one():
    """Once c is distrusted, b's landmarks that only c shares do not add to b's evidence."""
    broker = LandmarkBroker(BrokerConfig(disagreement_cusum_limit=LIMIT))
    rng = np.random.default_rng(6)
    run(broker, 10, rng, offsets={'c': (0.3, 0.0)})
    assert set(broker.distrusted) == {'c'}
    for step in range(10, 60):  # b and c alone share landmark 8
        report(broker, 'b', step, [8], rng)
        report(broker, 'c', step, [8], rng, (0.3, 0.0))
        broker.fuse(float(step))
    assert set(broker.distrusted) == {'c'}
