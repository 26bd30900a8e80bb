"""External (fused multi-robot) landmark estimates: their checks and how they enter a map.

The modes (``config.external_estimate_mode``) are described by
:meth:`~fastslam_robot.core.fastslam.FastSlam.apply_external_estimates`.
"""
import dataclasses
import math

import numpy as np

from .config import EXTERNAL_ESTIMATE_MODES
from .errors import InvalidEstimateError
from .models import MAX_ABS_COORDINATE_M, covariance_problem, novel_information, symmetrised

INT64_MIN, INT64_MAX = int(np.iinfo(np.int64).min), int(np.iinfo(np.int64).max)


@dataclasses.dataclass(frozen=True)
class FusedMapResult:
    """Outcome of :meth:`FastSlam.apply_fused_map`.

    Attributes
    ----------
    applied : int
        Estimates applied.
    refused : tuple of (int, float)
        ``(landmark id, statistic)`` of each fused estimate left out because it disagrees
        with the robot's other fused landmarks (``fused_landmark_gate_probability``).
    """

    applied: int
    refused: tuple = ()


class ExternalEstimates:
    """What a filter's map has taken from external estimates, and the taking.

    Parameters
    ----------
    config : FastSlamConfig
    landmarks : LandmarkSlots
        The particles' landmark EKFs, which the estimates change.
    error : ErrorModel or None
        The filter's error model (``reported_covariance='error_model'``).

    Attributes
    ----------
    conditioning : tuple or None
        ``condition_on_fused``: ``(slots, covariances)`` of the last fused map's estimates
        used by ``joint_correction``, which the reported covariances are conditioned on.
    """

    def __init__(self, config, landmarks, error):
        self._config = config
        self._landmarks = landmarks
        self._error = error
        self._correlated = config.fused_map_correlation == 'as_own'
        self._gate = (-2.0 * math.log(1.0 - config.fused_landmark_gate_probability)
                      if config.fused_landmark_gate_probability > 0.0 else math.inf)
        self._applied_counts = {}  # landmark id -> fused observation count applied
        self.conditioning = None

    def conditioned(self, slots):
        """The error model's pose covariance (3, 3) and landmark covariances (K, 2, 2) of
        ``slots``, given the estimates of :attr:`conditioning` (which must be set)."""
        return self._error.conditioned(*self.conditioning, slots, self._correlated)

    def apply_fused_map(self, landmark_ids, means, covariances, observation_counts, weights,
                        shift):
        """:meth:`FastSlam.apply_fused_map`; ``weights`` and ``shift`` as :meth:`apply`."""
        if self._config.external_estimate_mode == 'joint_correction':
            refused = (self.apply(landmark_ids, means, covariances, None, weights, shift)
                       if len(landmark_ids) else ())
            return FusedMapResult(len(landmark_ids) - len(refused), refused)
        applied = 0
        for landmark_id, mean, cov, count in zip(landmark_ids, means, covariances,
                                                 observation_counts):
            if self._applied_counts.get(int(landmark_id)) != count:
                self.apply([landmark_id], [mean], [cov], None, weights, shift)
                self._applied_counts[int(landmark_id)] = count
                applied += 1
        return FusedMapResult(applied)

    def apply(self, landmark_ids, means, covariances, mode, weights, shift):
        """:meth:`FastSlam.apply_external_estimates`.

        ``weights`` (N,): the particles' normalised weights (which estimates do not change);
        ``shift``: called with ``joint_correction``'s correction, moves the filter's poses
        and map by it (:meth:`~fastslam_robot.core.error_model.ErrorModel.correction`).
        """
        mode = self._config.external_estimate_mode if mode is None else mode
        if mode not in EXTERNAL_ESTIMATE_MODES:
            raise ValueError(f'mode must be one of {EXTERNAL_ESTIMATE_MODES}, got {mode!r}')
        if mode == 'joint_correction' and self._error is None:
            raise ValueError("mode 'joint_correction' needs reported_covariance='error_model'")
        checked = self._checked_estimates(landmark_ids, means, covariances)
        landmarks = self._landmarks
        new_ids = set(i for i, _, _ in checked) - landmarks.slot_of.keys()
        if len(landmarks) + len(new_ids) > self._config.max_landmarks:
            raise InvalidEstimateError('map_full',
                                       f'max_landmarks={self._config.max_landmarks}')
        refused = ()
        if mode == 'joint_correction':
            mapped = [(landmarks.slot_of[i], mean, cov) for i, mean, cov in checked
                      if i in landmarks.slot_of]
            if mapped:
                refused = self._correct(mapped, weights, shift)
        for landmark_id, mean, cov in checked:
            slot = landmarks.slot_of.get(landmark_id)
            if slot is None:
                slot = landmarks.slot_for(landmark_id)
                landmarks.means[:, slot] = mean
                landmarks.covs[:, slot] = cov
                landmarks.mark_diverse(slot)
                if self._error is not None:
                    self._error.add_landmark_estimate(cov)
            elif mode == 'information_update':
                own_mean, own_cov = landmarks.moments(np.array([slot]), weights)
                info_matrix, info_vector = novel_information(own_mean[0], own_cov[0], mean, cov)
                self._add_information(slot, info_matrix, info_vector)
            elif mode == 'replace':
                landmarks.means[:, slot] = mean
                landmarks.covs[:, slot] = cov
                landmarks.mark_diverse(slot)
                if self._error is not None:
                    self._error.replace_landmark(slot, cov)
        return refused

    def check(self, landmark_ids, means, covariances):
        """:meth:`FastSlam.check_external_estimates`."""
        ids = np.asarray(landmark_ids)
        means = np.asarray(means, dtype=float)
        covariances = np.asarray(covariances, dtype=float)
        if ids.size and ids.dtype.kind not in 'iu':
            raise InvalidEstimateError('landmark_id_not_integer', f'ids of dtype {ids.dtype}')
        count = len(ids) if ids.ndim == 1 else -1
        if means.shape != (count, 2) or covariances.shape != (count, 2, 2):
            raise InvalidEstimateError(
                'estimate_shape_invalid',
                f'ids {ids.shape}, means {means.shape}, covariances {covariances.shape}')
        if (ids < 0).any():
            raise InvalidEstimateError('landmark_id_negative', f'ids {ids[ids < 0]}')
        if (ids > self._config.max_landmark_id).any():
            raise InvalidEstimateError(
                'landmark_id_out_of_range', f'ids {ids[ids > self._config.max_landmark_id]} '
                f'above max_landmark_id={self._config.max_landmark_id}')
        if not np.isfinite(means).all():
            raise InvalidEstimateError('estimate_non_finite', f'means {means.tolist()}')
        if (np.abs(means) > MAX_ABS_COORDINATE_M).any():
            raise InvalidEstimateError('estimate_out_of_range',
                                       f'a mean beyond {MAX_ABS_COORDINATE_M} m')
        problem = covariance_problem(covariances)
        if problem is not None:
            raise InvalidEstimateError(problem, f'ids {ids.tolist()}')

    def _correct(self, estimates, weights, shift):
        """joint_correction by ``[(slot, mean, cov)]`` of mapped landmarks (distinct slots);
        returns the ``(id, statistic)`` of those the landmark test left out."""
        slots = np.array([slot for slot, _, _ in estimates], dtype=np.intp)
        correction = self._error.correction(slots, self._landmarks.moments(slots, weights)[0],
                                            np.array([mean for _, mean, _ in estimates]),
                                            np.array([cov for _, _, cov in estimates]),
                                            self._gate, self._correlated)
        delta = correction.delta
        if delta is None or not np.isfinite(delta).all() or (
                np.abs(delta) > MAX_ABS_COORDINATE_M).any():
            raise InvalidEstimateError(
                'estimates_inconsistent', f'landmarks {self._landmarks.slot_ids[slots].tolist()} '
                'contradict the map and its correlations')
        shift(delta)
        if self._config.condition_on_fused:
            kept = correction.kept
            self.conditioning = (slots[kept], np.array([cov for _, _, cov in estimates])[kept])
        return tuple((int(self._landmarks.slot_ids[slots[index]]), statistic)
                     for index, statistic in correction.refused.items())

    def _checked_estimates(self, landmark_ids, means, covariances):
        """``[(id, mean, symmetrised cov)]`` of external estimates, checked at once when
        they are all valid; else entry by entry, raising the first entry's first problem."""
        try:
            ids = [_checked_id(landmark_id) for landmark_id in landmark_ids]
            mean_array = np.asarray(means, dtype=float)
            cov_array = np.asarray(covariances, dtype=float)
            self.check(np.array(ids, dtype=np.int64), mean_array, cov_array)
        except (InvalidEstimateError, ValueError, TypeError):
            return [self._checked_estimate(*estimate)
                    for estimate in zip(landmark_ids, means, covariances)]
        return list(zip(ids, mean_array, symmetrised(cov_array)))

    def _checked_estimate(self, landmark_id, mean, cov):
        landmark_id = _checked_id(landmark_id)
        mean = np.asarray(mean, dtype=float)
        cov = np.asarray(cov, dtype=float)
        self.check(np.array([landmark_id]), mean[np.newaxis], cov[np.newaxis])
        return landmark_id, mean, symmetrised(cov)

    def _add_information(self, slot, info_matrix, info_vector):
        """Add ``(dY, dy)`` to the information form of every particle's landmark EKF."""
        landmarks = self._landmarks
        means = landmarks.means[:, slot].copy()
        information = np.linalg.inv(landmarks.covs[:, slot]) + info_matrix  # Y_k + dY
        covs = np.linalg.inv(information)
        covs = 0.5 * (covs + covs.transpose(0, 2, 1))
        residual = info_vector - means @ info_matrix.T  # dy - dY mu_k
        landmarks.means[:, slot] = means + np.einsum('nij,nj->ni', covs, residual)
        landmarks.covs[:, slot] = covs
        landmarks.mark_diverse(slot)


def _checked_id(landmark_id):
    """An external estimate's landmark id as an int; InvalidEstimateError if it is none."""
    if isinstance(landmark_id, (bool, np.bool_)) or not isinstance(
            landmark_id, (int, np.integer)):
        raise InvalidEstimateError('landmark_id_not_integer', f'got {landmark_id!r}')
    landmark_id = int(landmark_id)
    if not INT64_MIN <= landmark_id <= INT64_MAX:
        raise InvalidEstimateError('landmark_id_out_of_range', f'got {landmark_id}')
    return landmark_id
