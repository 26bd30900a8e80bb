"""Invariants of the stateless fusion rules, each checked against an obvious slow twin."""
import itertools

import numpy as np
import pytest

from landmark_broker.core import (
    FUSION_STRATEGIES, InvalidEstimateError, covariance_intersection_weights, fuse)


def random_covariance(rng, scale=1.0):
    """A random symmetric positive definite 2x2 covariance [m^2] of size about ``scale``."""
    factor = rng.normal(size=(2, 2))
    return scale * (factor @ factor.T + 0.05 * np.eye(2))


def random_estimates(rng, count):
    means = rng.normal(scale=3.0, size=(count, 2))
    covariances = np.array([random_covariance(rng, rng.uniform(0.1, 2.0)) for _ in range(count)])
    return means, covariances


def is_positive_semidefinite(matrix, atol):
    return np.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min() >= -atol


@pytest.mark.parametrize('strategy', ['mean', 'covariance_intersection'])
@pytest.mark.parametrize('count', [2, 3, 5])
def test_identical_estimates_fuse_to_that_estimate(strategy, count):
    rng = np.random.default_rng(count)
    mean, covariance = rng.normal(size=2), random_covariance(rng)
    fused_mean, fused_covariance = fuse(strategy, [mean] * count, [covariance] * count)
    np.testing.assert_allclose(fused_mean, mean, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fused_covariance, covariance, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize('count', [2, 3, 5])
def test_inverse_covariance_counts_identical_independent_estimates_n_times(count):
    # Stateless information fusion takes its inputs as independent: n identical ones are
    # n times the information. The broker's channel filter is what returns an adopted
    # estimate unchanged (test_broker_information.py).
    rng = np.random.default_rng(count)
    mean, covariance = rng.normal(size=2), random_covariance(rng)
    fused_mean, fused_covariance = fuse('inverse_covariance', [mean] * count, [covariance] * count)
    np.testing.assert_allclose(fused_mean, mean, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fused_covariance, covariance / count, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize('strategy', FUSION_STRATEGIES)
@pytest.mark.parametrize('count', [2, 3, 4])
def test_fusion_is_permutation_invariant(strategy, count):
    rng = np.random.default_rng(10 + count)
    for _ in range(20):
        means, covariances = random_estimates(rng, count)
        reference = fuse(strategy, means, covariances)
        for order in itertools.permutations(range(count)):
            permuted = fuse(strategy, means[list(order)], covariances[list(order)])
            np.testing.assert_allclose(permuted[0], reference[0], rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(permuted[1], reference[1], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize('strategy', FUSION_STRATEGIES)
def test_fused_covariance_is_symmetric_positive_definite(strategy):
    rng = np.random.default_rng(2)
    for count in range(1, 7):
        for _ in range(20):
            _, covariance = fuse(strategy, *random_estimates(rng, count))
            np.testing.assert_array_equal(covariance, covariance.T)
            assert np.linalg.eigvalsh(covariance).min() > 0.0


def test_inverse_covariance_of_two_independent_estimates_is_the_kalman_update():
    # Slow twin: the second estimate as a direct measurement of the first, in covariance
    # (Kalman) form, P = P1 - P1 (P1 + P2)^-1 P1, mu = mu1 + P1 (P1 + P2)^-1 (mu2 - mu1).
    rng = np.random.default_rng(3)
    for _ in range(50):
        (mu1, mu2), (p1, p2) = random_estimates(rng, 2)
        gain = p1 @ np.linalg.inv(p1 + p2)
        fused_mean, fused_covariance = fuse('inverse_covariance', [mu1, mu2], [p1, p2])
        np.testing.assert_allclose(fused_mean, mu1 + gain @ (mu2 - mu1), rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(fused_covariance, p1 - gain @ p1, rtol=1e-9, atol=1e-12)


def test_mean_averages_means_and_covariances():
    means = np.array([[0.0, 0.0], [2.0, 4.0], [1.0, -1.0]])
    covariances = np.array([np.eye(2), 2.0 * np.eye(2), [[3.0, 1.0], [1.0, 3.0]]])
    fused_mean, fused_covariance = fuse('mean', means, covariances)
    np.testing.assert_allclose(fused_mean, [1.0, 1.0])
    np.testing.assert_allclose(fused_covariance, [[2.0, 1.0 / 3.0], [1.0 / 3.0, 2.0]])


def test_covariance_intersection_is_consistent_for_any_correlation():
    # Two (or three) estimates of one landmark with a known joint error covariance C. CI
    # does not know the cross-covariances; the linear combination it uses,
    # mu = K1 mu1 + K2 mu2 (+ K3 mu3), K_i = P w_i Y_i, has true error covariance K C K^T,
    # which P must bound.
    rng = np.random.default_rng(4)
    for count in (2, 3):
        for _ in range(300):
            factor = rng.normal(size=(2 * count, 2 * count))
            joint = factor @ factor.T + 1e-3 * np.eye(2 * count)
            covariances = np.array([joint[2 * i:2 * i + 2, 2 * i:2 * i + 2] for i in range(count)])
            information = np.linalg.inv(covariances)
            weights = covariance_intersection_weights(information)
            _, fused_covariance = fuse('covariance_intersection', np.zeros((count, 2)),
                                       covariances)
            gains = np.hstack([fused_covariance @ (w * y) for w, y in zip(weights, information)])
            true_error_covariance = gains @ joint @ gains.T
            scale = np.abs(fused_covariance).max()
            assert is_positive_semidefinite(fused_covariance - true_error_covariance, 1e-9 * scale)
            smallest_determinant = np.linalg.det(covariances).min()
            assert np.linalg.det(fused_covariance) <= smallest_determinant * (1 + 1e-12)


def test_covariance_intersection_weights_lie_on_the_simplex():
    rng = np.random.default_rng(5)
    for count in range(1, 8):
        _, covariances = random_estimates(rng, count)
        weights = covariance_intersection_weights(np.linalg.inv(covariances))
        assert weights.min() >= 0.0
        assert weights.sum() == pytest.approx(1.0, abs=1e-12)


def _fused_determinants(information, weights):
    """det(P) = 1 / det(sum w_i Y_i) for each row of ``weights`` (the slow twin)."""
    combined = np.einsum('kn,nij->kij', weights, information)
    return 1.0 / np.linalg.det(combined)


@pytest.mark.parametrize('count', [2, 3])
def test_covariance_intersection_minimises_the_determinant_against_a_grid(count):
    rng = np.random.default_rng(6 + count)
    resolution = 20000 if count == 2 else 300
    steps = np.arange(resolution + 1) / resolution
    if count == 2:
        grid = np.column_stack([steps, 1.0 - steps])
    else:
        first, second = np.meshgrid(steps, steps, indexing='ij')
        inside = first + second <= 1.0 + 1e-12
        grid = np.column_stack([first[inside], second[inside],
                                np.clip(1.0 - first[inside] - second[inside], 0.0, None)])
    for _ in range(20):
        _, covariances = random_estimates(rng, count)
        information = np.linalg.inv(covariances)
        _, fused_covariance = fuse('covariance_intersection', np.zeros((count, 2)), covariances)
        grid_best = _fused_determinants(information, grid).min()
        assert np.linalg.det(fused_covariance) <= grid_best * (1.0 + 1e-9)


def test_covariance_intersection_keeps_a_dominating_estimate():
    # P1 <= P2: P2 adds nothing that CI may use, so the result is P1 itself.
    precise = np.array([[0.5, 0.1], [0.1, 0.3]])
    vague = precise + np.array([[1.0, 0.2], [0.2, 0.5]])
    mean, covariance = fuse('covariance_intersection', [[1.0, 2.0], [5.0, 5.0]], [vague, precise])
    np.testing.assert_allclose(mean, [5.0, 5.0], rtol=1e-12)
    np.testing.assert_allclose(covariance, precise, rtol=1e-12)


def test_covariance_intersection_of_crossing_ellipses_weighs_them_equally():
    mean, covariance = fuse('covariance_intersection', [[0.0, 0.0], [1.0, 1.0]],
                            [np.diag([1.0, 4.0]), np.diag([4.0, 1.0])])
    np.testing.assert_allclose(covariance, 1.6 * np.eye(2), rtol=1e-12)
    np.testing.assert_allclose(mean, [0.2, 0.8], rtol=1e-12)


@pytest.mark.parametrize('covariance, reason', [
    ([[np.nan, 0.0], [0.0, 1.0]], 'covariance_non_finite'),
    ([[1.0, 0.5], [0.0, 1.0]], 'covariance_not_symmetric'),
    ([[1.0, 2.0], [2.0, 1.0]], 'covariance_not_positive_definite'),
])
def test_fuse_rejects_invalid_covariances(covariance, reason):
    with pytest.raises(InvalidEstimateError) as raised:
        fuse('mean', [[0.0, 0.0], [1.0, 1.0]], [np.eye(2), covariance])
    assert raised.value.reason == reason
    assert isinstance(raised.value, ValueError)


def test_fuse_rejects_unknown_strategies_and_bad_shapes():
    with pytest.raises(ValueError):
        fuse('median', [[0.0, 0.0]], [np.eye(2)])
    with pytest.raises(ValueError):
        fuse('mean', [[0.0, 0.0, 0.0]], [np.eye(2)])
    with pytest.raises(ValueError):
        fuse('mean', np.zeros((0, 2)), np.zeros((0, 2, 2)))


@pytest.mark.parametrize('count', [5, 12])
def test_covariance_intersection_weights_are_optimal_for_many_elongated_estimates(count):
    # Optimality certificate of the concave problem (KKT): every g_i = tr(M^-1 Y_i) with
    # w_i > 0 equals max g, and max g = 2 (sum w_i g_i = tr I).
    rng = np.random.default_rng(count)
    for _ in range(30):
        angles = rng.uniform(0.0, np.pi, count)
        rotations = np.array([[[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]] for a in angles])
        variances = np.zeros((count, 2, 2))
        variances[:, 0, 0] = rng.uniform(1.0, 1e4, count)
        variances[:, 1, 1] = rng.uniform(0.5, 2.0, count)
        information = np.linalg.inv(rotations @ variances @ rotations.transpose(0, 2, 1))
        weights = covariance_intersection_weights(information)
        combined = np.einsum('n,nij->ij', weights, information)
        gradient = np.trace(np.linalg.inv(combined) @ information, axis1=1, axis2=2)
        assert gradient.max() == pytest.approx(2.0, abs=1e-9)
        np.testing.assert_allclose(gradient[weights > 0.0], 2.0, atol=1e-9)
