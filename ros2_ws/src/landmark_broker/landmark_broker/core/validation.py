"""Checks of one landmark estimate, and the errors the broker core raises.

A landmark estimate is a world-frame mean ``(2,)`` [m], a covariance ``(2, 2)`` [m^2]
and an observation count. :func:`validate_estimate` raises
:class:`InvalidEstimateError` with one machine-readable ``reason``, checked in this order:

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
import math

import numpy as np
from fastslam_util.errors import ConfigError, InvalidInputError
from fastslam_util.rules import (MAX_ABS_COORDINATE_M, MAX_CONDITION_NUMBER, SYMMETRY_RTOL,
                                 covariance_problem)

__all__ = ['MAX_ABS_COORDINATE_M', 'MAX_CONDITION_NUMBER', 'SYMMETRY_RTOL',
           'InvalidConfigError', 'InvalidEstimateError', 'all_valid', 'validate_estimate']


class InvalidEstimateError(InvalidInputError):
    """A landmark estimate that cannot be fused (``reason``: see the module docstring)."""


class InvalidConfigError(ConfigError):
    """A :class:`~landmark_broker.core.broker.BrokerConfig` field with an invalid value."""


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
        See :func:`fastslam_util.rules.covariance_problem`.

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
    problem = covariance_problem(covariance, symmetry_rtol=symmetry_rtol,
                                 max_condition_number=max_condition_number)
    if problem is not None:
        raise InvalidEstimateError(problem, f'covariance {np.asarray(covariance).tolist()}')
    count = float(observation_count)
    if not (math.isfinite(count) and count >= 1.0 and count == math.floor(count)):
        raise InvalidEstimateError(
            'observation_count_invalid',
            f'observation count {observation_count} is not an integer >= 1')


def all_valid(landmark_ids, means, covariances, observation_counts, max_landmark_id,
              symmetry_rtol=SYMMETRY_RTOL, max_condition_number=MAX_CONDITION_NUMBER):
    """True if :func:`validate_estimate` passes every one of K estimates (checked at once).

    Parameters
    ----------
    landmark_ids : numpy.ndarray of int, shape (K,)
    means : numpy.ndarray, shape (K, 2)
    covariances : numpy.ndarray, shape (K, 2, 2)
    observation_counts : numpy.ndarray of float, shape (K,)
    max_landmark_id, symmetry_rtol, max_condition_number
        As :func:`validate_estimate`.
    """
    with np.errstate(invalid='ignore'):
        return bool(
            ((landmark_ids >= 0) & (landmark_ids <= max_landmark_id)).all()
            and np.isfinite(means).all() and (np.abs(means) <= MAX_ABS_COORDINATE_M).all()
            and covariance_problem(covariances, symmetry_rtol=symmetry_rtol,
                                   max_condition_number=max_condition_number) is None
            and (np.isfinite(observation_counts) & (observation_counts >= 1.0)
                 & (observation_counts == np.floor(observation_counts))).all())
