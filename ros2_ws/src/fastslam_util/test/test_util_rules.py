"""The shared rules: how an angle is wrapped, what a valid 2x2 covariance is."""
import math

import numpy as np
import pytest

from fastslam_util.rules import (MAX_CONDITION_NUMBER, MAX_VARIANCE, MIN_VARIANCE, SYMMETRY_RTOL,
                                 covariance_problem, positive_definite_problem, wrap_angle)


# ---------------------------------------------------------------------------- angles
@pytest.mark.parametrize('angle, expected', [
    (0.0, 0.0), (math.pi, -math.pi), (-math.pi, -math.pi), (3.0 * math.pi, -math.pi),
    (-3.0 * math.pi, -math.pi), (1.5 * math.pi, -0.5 * math.pi), (-1e-20, -1e-20),
    (2.0 * math.pi - 1e-12, -1e-12), (math.pi - 1e-12, math.pi - 1e-12)])
def test_wrap_angle_maps_into_minus_pi_inclusive_to_pi_exclusive(angle, expected):
    wrapped = wrap_angle(angle)
    assert isinstance(wrapped, float)
    assert wrapped == pytest.approx(expected, abs=1e-15)


def test_wrap_angle_never_returns_pi_even_where_the_remainder_rounds_up():
    below = np.nextafter(-np.pi, -np.inf)  # (below + pi) % 2 pi rounds to 2 pi
    assert (below + math.pi) % (2.0 * math.pi) - math.pi == math.pi
    assert wrap_angle(below) == -math.pi


def test_wrap_angle_of_an_array_keeps_its_shape_and_the_angles():
    angles = np.linspace(-20.0, 20.0, 9999).reshape(101, 99)
    wrapped = wrap_angle(angles)
    assert wrapped.shape == angles.shape
    assert np.all(wrapped >= -np.pi) and np.all(wrapped < np.pi)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)


def test_wrap_angle_is_bit_for_bit_the_formula_the_packages_used():
    """(a + pi) mod 2 pi - pi, in floats or arrays: the robot core's, evaluation's, MRCLAM's."""
    angles = np.random.default_rng(3).uniform(-50.0, 50.0, 20000)
    np.testing.assert_array_equal(wrap_angle(angles), (angles + np.pi) % (2.0 * np.pi) - np.pi)
    for angle in angles[:500].tolist():
        assert wrap_angle(angle) == (angle + math.pi) % (2.0 * math.pi) - math.pi


# ----------------------------------------------------------------------- covariances
GOOD = [[0.01, 0.002], [0.002, 0.02]]


@pytest.mark.parametrize('covariance, reason', [
    (GOOD, None),
    (np.diag([MIN_VARIANCE, MIN_VARIANCE]), None),
    (np.diag([MAX_VARIANCE, MAX_VARIANCE]), None),
    (np.diag([1.0, 1.0 / MAX_CONDITION_NUMBER]), None),
    ([[np.nan, 0.0], [0.0, 1.0]], 'covariance_non_finite'),
    ([[1.0, 0.0], [0.0, np.inf]], 'covariance_non_finite'),
    ([[0.01, 0.005], [0.0, 0.01]], 'covariance_not_symmetric'),
    ([[1.0, 0.5], [0.5 + 3e-9, 1.0]], 'covariance_not_symmetric'),  # beyond 1e-9 * (1 + 1)
    ([[1.0, 0.5], [0.5 + 1e-9, 1.0]], None),  # within it
    ([[1e13, 0.0], [0.0, 1e13]], 'covariance_out_of_range'),
    ([[1e13, 0.0], [0.0, 1.0]], 'covariance_out_of_range'),  # huge before ill-conditioned
    ([[1.0, 0.0], [0.0, 1e300]], 'covariance_out_of_range'),
    ([[1e300, 0.0], [0.0, 1e300]], 'covariance_out_of_range'),
    ([[1.0, 0.0], [0.0, -1.0]], 'covariance_not_positive_definite'),
    ([[-0.01, 0.0], [0.0, -0.02]], 'covariance_not_positive_definite'),
    ([[0.01, 0.02], [0.02, 0.01]], 'covariance_not_positive_definite'),
    ([[1.0, 1.0], [1.0, 1.0]], 'covariance_not_positive_definite'),
    ([[0.0, 0.0], [0.0, 0.0]], 'covariance_not_positive_definite'),
    ([[1.0, 0.0], [0.0, 1e-14]], 'covariance_not_positive_definite'),  # condition 1e14
    ([[1e-310, 0.0], [0.0, 1e-310]], 'covariance_not_positive_definite'),  # det underflows
    ([[1e-13, 0.0], [0.0, 1e-13]], 'covariance_out_of_range'),
    # Diagonal variances above MIN_VARIANCE, yet an eigenvalue below it: the eigenvalues count.
    ([[1e-12, 0.5e-12], [0.5e-12, 1e-12]], 'covariance_out_of_range'),
])
def test_covariance_rule(covariance, reason):
    assert covariance_problem(covariance) == reason
    assert covariance_problem(np.array([GOOD, covariance, GOOD])) == reason  # in a stack


def test_the_rule_does_not_depend_on_the_frame():
    """Eigenvalues, not diagonal entries: a rotated covariance is as valid as the original."""
    for angle in np.linspace(0.0, np.pi, 13):
        c, s = math.cos(angle), math.sin(angle)
        rotation = np.array([[c, -s], [s, c]])
        for diagonal in ([1.0, 1e-11], [1.0, 1e-13], [2e-12, 0.5e-12]):
            rotated = rotation @ np.diag(diagonal) @ rotation.T
            rotated = 0.5 * (rotated + rotated.T)
            assert covariance_problem(rotated) == covariance_problem(np.diag(diagonal))


def test_a_stack_reports_the_first_check_that_any_matrix_fails():
    stack = np.array([[[1.0, 0.5], [0.0, 1.0]], [[np.nan, 0.0], [0.0, 1.0]]])
    assert covariance_problem(stack) == 'covariance_non_finite'
    assert covariance_problem(np.tile(GOOD, (5, 3, 1, 1))) is None


@pytest.mark.parametrize('covariance, reason', [
    ([[0.0, 0.0], [0.0, 0.0]], None),  # zero noise
    ([[1e-4, 0.0], [0.0, 0.0]], None),
    ([[1.0, 1.0], [1.0, 1.0]], None),  # singular
    ([[1.0, 0.0], [0.0, -1e-8]], 'covariance_not_positive_definite'),
    ([[1.0, 0.0], [0.0, -1e-10]], None),  # zero up to SYMMETRY_RTOL * (|P00| + |P11|)
    ([[1.0, 2.0], [2.0, 1.0]], 'covariance_not_positive_definite'),
    ([[1e13, 0.0], [0.0, 0.0]], 'covariance_out_of_range'),
    ([[np.nan, 0.0], [0.0, 0.0]], 'covariance_non_finite'),
])
def test_a_semidefinite_covariance(covariance, reason):
    assert covariance_problem(covariance, positive_definite=False) == reason


def test_positive_definiteness_alone_has_no_range_for_information_matrices():
    assert positive_definite_problem(np.diag([1e20, 1e20])) is None  # [m^-2]: 1e-10 m std
    assert covariance_problem(np.diag([1e20, 1e20])) == 'covariance_out_of_range'
    assert positive_definite_problem(np.diag([1e20, 1e5])) == 'covariance_not_positive_definite'


def test_tolerances_can_be_given():
    skewed = [[1.0, 0.5], [0.5 + 1e-6, 1.0]]
    assert covariance_problem(skewed) == 'covariance_not_symmetric'
    assert covariance_problem(skewed, symmetry_rtol=1e-5) is None
    assert covariance_problem(np.diag([1.0, 1e-9]), max_condition_number=1e6) == \
        'covariance_not_positive_definite'
    assert SYMMETRY_RTOL == 1e-9


def test_a_matrix_that_is_not_2x2_is_a_programming_error():
    with pytest.raises(ValueError):
        covariance_problem(np.eye(3))
