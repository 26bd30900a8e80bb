"""Mutual consistency (core/consistency.py): estimates that disagree are held back, a robot
that disagrees with everyone it meets is quarantined, and both come back once they agree."""
import numpy as np
import pytest
from landmark_broker.core.broker import BrokerConfig, LandmarkBroker
from landmark_broker.core.consistency import (agreeing_reports, chi_square_2_quantile,
                                              disagreement)

GATE = chi_square_2_quantile(0.99)
COV = 0.01 * np.eye(2)


def test_the_quantile_is_the_chi_square_one():
    assert chi_square_2_quantile(0.95) == pytest.approx(5.991, abs=1e-3)
    assert chi_square_2_quantile(0.999) == pytest.approx(13.816, abs=1e-3)


def test_agreeing_robots_are_all_kept_at_the_gates_rate():
    """Honest, independent estimates: each robot is held back at about the gate's tail."""
    rng = np.random.default_rng(0)
    held = 0
    for _ in range(2000):
        means = rng.multivariate_normal([1.0, 2.0], COV, size=4)
        held += len(agreeing_reports(('a', 'b', 'c', 'd'), means, np.tile(COV, (4, 1, 1)),
                                     GATE).held_back)
    # T_i <= chi-square 2 under CI of the others (conservative): at most the tail, 1 %.
    assert held / 8000 < 0.012


def test_one_robot_off_among_three_is_the_one_held_back():
    means = np.array([[1.0, 2.0], [1.02, 1.97], [1.6, 2.0]])
    agreement = agreeing_reports(('a', 'b', 'c'), means, np.tile(COV, (3, 1, 1)), GATE)
    assert agreement.kept == ('a', 'b')
    assert set(agreement.held_back) == {'c'} and agreement.held_back['c'] > GATE


def test_two_that_disagree_are_both_held_back():
    means = np.array([[1.0, 2.0], [1.6, 2.0]])
    agreement = agreeing_reports(('a', 'b'), means, np.tile(COV, (2, 1, 1)), GATE)
    assert agreement.kept == () and set(agreement.held_back) == {'a', 'b'}
    assert disagreement(means[0], COV, means[1:], COV[None]) == pytest.approx(0.36 / 0.02)


def report(broker, robot, step, estimates):
    ids = sorted(estimates)
    broker.receive(robot, step, float(step), float(step), ids,
                   [estimates[i] for i in ids], [COV] * len(ids), [3] * len(ids))


def field(offset=(0.0, 0.0), ids=range(1, 7), noise=0.0, rng=None):
    return {i: np.array([float(i), 0.5 * i]) + offset
            + (rng.normal(0.0, noise, 2) if rng is not None else 0.0) for i in ids}


def test_a_robot_whose_map_is_offset_is_quarantined_and_its_partners_kept():
    broker = LandmarkBroker(BrokerConfig(consistency_gate_probability=0.99,
                                         disagreement_cusum_limit=0.0))
    rng = np.random.default_rng(4)
    report(broker, 'a', 1, field(ids=range(1, 5), noise=0.02, rng=rng))
    report(broker, 'b', 1, field(ids=range(3, 7), noise=0.02, rng=rng))
    report(broker, 'c', 1, field(offset=(0.5, 0.0), ids=range(2, 6)))
    fused = broker.fuse(1.0)
    assert broker.quarantined == {'c'}
    assert all('c' not in entry.contributors for entry in fused.values())
    assert {3, 4} <= set(fused)  # a and b agree where they meet
    assert broker.consistency_counts['quarantined'] == 1
    assert broker.consistency_counts['held_back'] >= 2
    # Once c's estimates agree with the others' again, it takes part again.
    report(broker, 'a', 2, field(ids=range(1, 5)))
    report(broker, 'b', 2, field(ids=range(3, 7)))
    report(broker, 'c', 2, field(ids=range(2, 6)))
    broker.fuse(2.0)
    assert not broker.quarantined
    assert any('c' in entry.contributors for entry in broker.fuse(2.0).values())


def test_without_the_gate_nothing_is_held_back():
    broker = LandmarkBroker(BrokerConfig(consistency_gate_probability=0.0,
                                         disagreement_cusum_limit=0.0))
    report(broker, 'a', 1, field())
    report(broker, 'c', 1, field(offset=(0.5, 0.0)))
    fused = broker.fuse(1.0)
    assert all(entry.contributors == ('a', 'c') for entry in fused.values())
    assert not broker.held_back and not broker.consistency_counts


def test_held_back_estimates_are_counted_once_while_they_disagree():
    broker = LandmarkBroker(BrokerConfig(consistency_gate_probability=0.99,
                                         disagreement_cusum_limit=0.0))
    for step in (1, 2, 3):
        report(broker, 'a', step, {7: np.array([1.0, 1.0])})
        report(broker, 'b', step, {7: np.array([1.5, 1.0])})
        assert 7 not in broker.fuse(float(step))
    assert broker.held_back == {'a': {7: pytest.approx(12.5)}, 'b': {7: pytest.approx(12.5)}}
    assert broker.consistency_counts == {'held_back': 2}
