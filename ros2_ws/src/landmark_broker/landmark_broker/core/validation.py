"""Checks of one landmark estimate, and the errors the broker core raises.

A landmark estimate is a world-frame mean ``(2,)`` [m], a covariance ``(2, 2)`` [m^2]
and an observation count. :func:`validate_estimate` raises
:class:`InvalidEstimateError` with one machine-readable ``reason``:

==================================== ================================================
reason                               raised when
==================================== ================================================
``landmark_id_negative``             the landmark id is below zero
``landmark_id_out_of_range``         the id exceeds ``BrokerConfig.max_landmark_id``
``estimate_non_finite``              the mean or the covariance holds NaN or infinity
``estimate_out_of_range``            a mean coordinate exceeds ``MAX_ABS_COORDINATE_M``
``covariance_not_symmetric``         ``|P01 - P10| > rtol * (|P00| + |P11|)``
``covariance_not_positive_definite`` an eigenvalue is <= 0, the condition number
                                     exceeds ``max_condition_number``, or the inverse
                                     overflows
``covariance_out_of_range``          an eigenvalue is outside ``[MIN_VARIANCE_M2,
                                     MAX_VARIANCE_M2]``
``observation_count_invalid``        the count is not a finite integer >= 1
==================================== ================================================

The broker adds message-level reasons of its own (see :mod:`.broker`).
"""
import math

import numpy as np

# Default relative tolerance of the symmetry check, scaled by |P00| + |P11|.
SYMMETRY_RTOL = 1e-9
# Default largest accepted ratio of a covariance's eigenvalues; beyond it the inverse
# (information) form loses all precision.
MAX_CONDITION_NUMBER = 1e12
# Largest accepted |coordinate| of a mean [m], and range of a covariance's eigenvalues
# [m^2]: within them information forms (Y = P^-1, y = Y mu) and their sums over robots
# cannot overflow, so every fused estimate is finite.
MAX_ABS_COORDINATE_M = 1e9
MIN_VARIANCE_M2 = 1e-12
MAX_VARIANCE_M2 = 1e12


class InvalidEstimateError(ValueError):
    """A landmark estimate that cannot be fused.

    Parameters
    ----------
    reason : str
        Machine-readable kind of rejection (see the module docstring).
    message : str
        Human-readable detail.
    """

    def __init__(self, reason: str, message: str):
        super().__init__(f'{reason}: {message}')
        self.reason = reason


class InvalidConfigError(ValueError):
    """A :class:`~landmark_broker.core.broker.BrokerConfig` field with an invalid value.

    Parameters
    ----------
    field : str
        Name of the offending field.
    message : str
        Human-readable detail.
    """

    def __init__(self, field: str, message: str):
        super().__init__(f'{field}: {message}')
        self.field = field


def covariance_problem(covariance, symmetry_rtol=SYMMETRY_RTOL,
                       max_condition_number=MAX_CONDITION_NUMBER):
    """Say what, if anything, makes a 2x2 covariance unusable.

    Parameters
    ----------
    covariance : numpy.ndarray, shape (2, 2)
        Candidate covariance [m^2].
    symmetry_rtol : float
        Relative tolerance of the symmetry check.
    max_condition_number : float
        Largest accepted ratio of the largest to the smallest eigenvalue.

    Returns
    -------
    str or None
        A reason of the module docstring, or None if the covariance is finite, symmetric
        and numerically positive definite.
    """
    p = covariance
    if not np.all(np.isfinite(p)):
        return 'estimate_non_finite'
    if abs(p[0, 1] - p[1, 0]) > symmetry_rtol * (abs(p[0, 0]) + abs(p[1, 1])):
        return 'covariance_not_symmetric'
    with np.errstate(over='ignore', invalid='ignore'):  # inf and NaN fail the checks
        # Eigenvalues of the symmetric part: tr/2 -+ sqrt(((a - d) / 2)^2 + b^2).
        off_diagonal = 0.5 * (p[0, 1] + p[1, 0])
        half_trace = 0.5 * (p[0, 0] + p[1, 1])
        radius = math.hypot(0.5 * (p[0, 0] - p[1, 1]), off_diagonal)
        smallest, largest = half_trace - radius, half_trace + radius
        if not smallest > 0.0 or largest > max_condition_number * smallest:
            return 'covariance_not_positive_definite'
        determinant = p[0, 0] * p[1, 1] - off_diagonal * off_diagonal
        if not (determinant > 0.0 and math.isfinite(max(p[0, 0], p[1, 1]) / determinant)):
            return 'covariance_not_positive_definite'
    return None


def validate_estimate(landmark_id, mean, covariance, observation_count, max_landmark_id,
                      symmetry_rtol=SYMMETRY_RTOL, max_condition_number=MAX_CONDITION_NUMBER):
    """Raise if one landmark estimate cannot be fused.

    Parameters
    ----------
    landmark_id : int
        Landmark label.
    mean : numpy.ndarray, shape (2,)
        World-frame position [m].
    covariance : numpy.ndarray, shape (2, 2)
        Covariance of ``mean`` [m^2].
    observation_count : int or float
        Times the reporting robot observed the landmark.
    max_landmark_id : int
        Largest accepted landmark id.
    symmetry_rtol, max_condition_number : float
        See :func:`covariance_problem`.

    Raises
    ------
    InvalidEstimateError
        With the first failing reason of the module docstring, checked in its order.
    """
    if landmark_id < 0:
        raise InvalidEstimateError('landmark_id_negative', f'landmark id {landmark_id} < 0')
    if landmark_id > max_landmark_id:
        raise InvalidEstimateError(
            'landmark_id_out_of_range', f'landmark id {landmark_id} > {max_landmark_id}')
    if not np.all(np.isfinite(mean)):
        raise InvalidEstimateError('estimate_non_finite', f'mean {mean} is not finite')
    if np.abs(mean).max() > MAX_ABS_COORDINATE_M:
        raise InvalidEstimateError('estimate_out_of_range',
                                   f'mean {mean} beyond {MAX_ABS_COORDINATE_M} m')
    problem = covariance_problem(covariance, symmetry_rtol, max_condition_number)
    if problem is not None:
        raise InvalidEstimateError(problem, f'covariance {covariance.tolist()}')
    eigenvalues = np.linalg.eigvalsh(covariance)
    if eigenvalues[0] < MIN_VARIANCE_M2 or eigenvalues[1] > MAX_VARIANCE_M2:
        raise InvalidEstimateError(
            'covariance_out_of_range', f'eigenvalues {eigenvalues} outside '
            f'[{MIN_VARIANCE_M2}, {MAX_VARIANCE_M2}] m^2')
    count = float(observation_count)
    if not (math.isfinite(count) and count >= 1.0 and count == math.floor(count)):
        raise InvalidEstimateError(
            'observation_count_invalid',
            f'observation count {observation_count} is not an integer >= 1')
