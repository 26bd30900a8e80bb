"""Checks of one landmark estimate, and the errors the broker core raises.

A landmark estimate is a world-frame mean ``(2,)`` [m], a covariance ``(2, 2)`` [m^2]
and an observation count. :func:`validate_estimate` (one) and :func:`validate_estimates`
(several at once) raise :class:`InvalidEstimateError` with one machine-readable ``reason``,
checked in this order:

==================================== ================================================
reason                               raised when
==================================== ================================================
``landmark_id_negative``             the landmark id is below zero
``landmark_id_out_of_range``         the id exceeds ``BrokerConfig.max_landmark_id``
``estimate_non_finite``              the mean holds NaN or infinity
``estimate_out_of_range``            a mean coordinate exceeds ``MAX_ABS_COORDINATE_M``
``covariance_*``                     the covariance breaks the shared rule of a valid
                                     covariance (:mod:`fastslam_util.rules`:
                                     ``covariance_non_finite``, ``_not_symmetric``,
                                     ``_out_of_range``, ``_not_positive_definite``)
``observation_count_invalid``        the count is not a finite integer >= 1
==================================== ================================================

The broker adds message-level reasons of its own (see :mod:`.broker`).
"""
import numpy as np
from fastslam_util.errors import ConfigError, InvalidInputError
from fastslam_util.rules import (MAX_ABS_COORDINATE_M, MAX_CONDITION_NUMBER, SYMMETRY_RTOL,
                                 covariance_problem)

__all__ = ['MAX_ABS_COORDINATE_M', 'MAX_CONDITION_NUMBER', 'SYMMETRY_RTOL',
           'InvalidConfigError', 'InvalidEstimateError', 'validate_estimate', 'validate_estimates']


class InvalidEstimateError(InvalidInputError):
    """A landmark estimate that cannot be fused (``reason``: see the module docstring)."""


class InvalidConfigError(ConfigError):
    """A :class:`~landmark_broker.core.broker.BrokerConfig` field with an invalid value."""


def validate_estimate(landmark_id, mean, covariance, observation_count, max_landmark_id,
                      symmetry_rtol=SYMMETRY_RTOL, max_condition_number=MAX_CONDITION_NUMBER):
    """Raise if one landmark estimate cannot be fused (:func:`validate_estimates` of one).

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
        See :func:`fastslam_util.rules.covariance_problem`.

    Raises
    ------
    InvalidEstimateError
        With the first failing reason of the module docstring, checked in its order.
    """
    validate_estimates(np.array([landmark_id]), np.asarray(mean, dtype=float)[np.newaxis],
                       np.asarray(covariance, dtype=float)[np.newaxis],
                       np.array([observation_count], dtype=float), max_landmark_id,
                       symmetry_rtol, max_condition_number)


def validate_estimates(landmark_ids, means, covariances, observation_counts, max_landmark_id,
                       symmetry_rtol=SYMMETRY_RTOL, max_condition_number=MAX_CONDITION_NUMBER):
    """Raise if any of K landmark estimates cannot be fused, checking them all at once.

    Parameters
    ----------
    landmark_ids : numpy.ndarray of int, shape (K,)
    means : numpy.ndarray, shape (K, 2)
    covariances : numpy.ndarray, shape (K, 2, 2)
    observation_counts : numpy.ndarray of float, shape (K,)
    max_landmark_id, symmetry_rtol, max_condition_number
        As :func:`validate_estimate`.

    Raises
    ------
    InvalidEstimateError
        With the first reason of the module docstring that any estimate fails (each check
        is applied to all of them before the next), naming the first estimate that fails it.
    """
    def first(bad):
        return int(np.flatnonzero(bad)[0])

    if (landmark_ids < 0).any():
        raise InvalidEstimateError(
            'landmark_id_negative', f'landmark id {landmark_ids[first(landmark_ids < 0)]} < 0')
    if (landmark_ids > max_landmark_id).any():
        raise InvalidEstimateError(
            'landmark_id_out_of_range',
            f'landmark id {landmark_ids[first(landmark_ids > max_landmark_id)]} > '
            f'{max_landmark_id}')
    finite = np.isfinite(means).all(axis=1)
    if not finite.all():
        raise InvalidEstimateError('estimate_non_finite',
                                   f'mean {means[first(~finite)]} is not finite')
    beyond = np.abs(means).max(axis=1) > MAX_ABS_COORDINATE_M
    if beyond.any():
        raise InvalidEstimateError('estimate_out_of_range',
                                   f'mean {means[first(beyond)]} beyond {MAX_ABS_COORDINATE_M} m')
    problem = covariance_problem(covariances, symmetry_rtol=symmetry_rtol,
                                 max_condition_number=max_condition_number)
    if problem is not None:
        failing = next(c for c in covariances if covariance_problem(
            c, symmetry_rtol=symmetry_rtol, max_condition_number=max_condition_number) == problem)
        raise InvalidEstimateError(problem, f'covariance {failing.tolist()}')
    with np.errstate(invalid='ignore'):
        counted = (np.isfinite(observation_counts) & (observation_counts >= 1.0)
                   & (observation_counts == np.floor(observation_counts)))
    if not counted.all():
        raise InvalidEstimateError(
            'observation_count_invalid',
            f'observation count {observation_counts[first(~counted)]} is not an integer >= 1')
