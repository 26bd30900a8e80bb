"""Vectorised FastSLAM 1.0 (report, Algorithm 1) with known data association.

The particle set is a structure of arrays: poses ``(N, 3)``, weights ``(N,)``, landmark
means ``(N, M, 2)``, covariances ``(N, M, 2, 2)`` and a ``seen`` mask ``(N, M)``, where
landmark ids map to slots ``0..M-1`` in the order they first appear. A step touches only
the slots of the landmarks observed in it (gather, update, scatter), so its cost is
O(N K) for K observations; resampling copies the maps, O(N M).

Because the observation Jacobian ``H = Rot(th)^T`` is a rotation, the EKF update is done
in the world frame: with the measured landmark position ``m = p + Rot(th) z`` and the
rotated noise ``Q_w = H^T Q H``, the innovation ``H^T (z - z_hat) = m - mu``, the
innovation covariance ``H^T S H = Sigma + Q_w`` and the gain ``K H = Sigma (Sigma +
Q_w)^-1`` give exactly the updates of Algorithm 1 (and the same likelihood, since
rotations keep Mahalanobis distances and determinants). All 2x2 algebra is written out
by components.

Random draws, in this order, shared with :mod:`fastslam_robot.core.reference`:
``predict`` draws ``rng.standard_normal((N, 2))``; multinomial resampling draws
``rng.random(N)``, systematic resampling one ``rng.random()``.
"""
import dataclasses
import math

import numpy as np

from .config import EXTERNAL_ESTIMATE_MODES, FastSlamConfig
from .errors import (InvalidControlError, InvalidEstimateError, InvalidInputError,
                     InvalidObservationError)
from .models import (MAX_ABS_COORDINATE_M, covariance_problem, lower_cholesky_2x2,
                     novel_information, wrap_angle)
from .resampling import effective_sample_size, RESAMPLER_FUNCTIONS

INITIAL_LANDMARK_CAPACITY = 16
INT64_MIN, INT64_MAX = int(np.iinfo(np.int64).min), int(np.iinfo(np.int64).max)
LOG_TWO_PI = math.log(2.0 * math.pi)


@dataclasses.dataclass(frozen=True)
class Observations:
    """Landmarks observed at one instant, in the robot frame (report eqs. 4-5).

    Shapes are checked on construction; values are checked against the configuration by
    :meth:`FastSlam.update`.

    Attributes
    ----------
    ids : numpy.ndarray of int64, shape (K,)
        Landmark ids (known data association), >= 0; any integer dtype is converted.
        Duplicates are processed in order, as sequential updates.
    xy : numpy.ndarray, shape (K, 2)
        Landmark positions [m] in the robot frame (x forward, y left).
    covariances : numpy.ndarray or None, shape (K, 2, 2)
        Per-observation covariances [m^2]; where given (see ``has_covariance``) they
        replace the configured ``Q``.
    has_covariance : numpy.ndarray of bool or None, shape (K,)
        Which rows of ``covariances`` apply; None means all of them (when
        ``covariances`` is given). Rows that do not apply are ignored, not checked.

    Raises
    ------
    InvalidObservationError
        ``observation_shape_invalid`` or ``landmark_id_not_integer``.
    """

    ids: np.ndarray
    xy: np.ndarray
    covariances: np.ndarray = None
    has_covariance: np.ndarray = None

    def __post_init__(self):
        ids = np.asarray(self.ids)
        if ids.ndim != 1:
            raise InvalidObservationError('observation_shape_invalid',
                                          f'ids must be 1-D, got shape {ids.shape}')
        if ids.size == 0:
            ids = ids.astype(np.int64)  # an empty list has dtype float
        if ids.dtype.kind not in 'iu':
            raise InvalidObservationError('landmark_id_not_integer',
                                          f'ids must be integers, got dtype {ids.dtype}')
        if ids.dtype.kind == 'u' and ids.size and ids.max() > np.iinfo(np.int64).max:
            raise InvalidObservationError('landmark_id_not_integer', 'ids beyond int64')
        ids = ids.astype(np.int64, copy=False)
        count = ids.shape[0]
        xy = np.asarray(self.xy, dtype=float)
        if count == 0 and xy.size == 0:
            xy = xy.reshape(0, 2)
        if xy.shape != (count, 2):
            raise InvalidObservationError('observation_shape_invalid',
                                          f'xy must be ({count}, 2), got {xy.shape}')
        covariances, has_covariance = self.covariances, self.has_covariance
        if covariances is None:
            if has_covariance is not None and np.any(has_covariance):
                raise InvalidObservationError('observation_shape_invalid',
                                              'has_covariance set without covariances')
            has_covariance = None
        else:
            covariances = np.asarray(covariances, dtype=float)
            if count == 0 and covariances.size == 0:
                covariances = covariances.reshape(0, 2, 2)
            if covariances.shape != (count, 2, 2):
                raise InvalidObservationError(
                    'observation_shape_invalid',
                    f'covariances must be ({count}, 2, 2), got {covariances.shape}')
            if has_covariance is None:
                has_covariance = np.ones(count, dtype=bool)
            has_covariance = np.asarray(has_covariance)
            if has_covariance.shape != (count,) or has_covariance.dtype != bool:
                raise InvalidObservationError(
                    'observation_shape_invalid',
                    f'has_covariance must be bool ({count},), got {has_covariance.dtype} '
                    f'{has_covariance.shape}')
        object.__setattr__(self, 'ids', ids)
        object.__setattr__(self, 'xy', xy)
        object.__setattr__(self, 'covariances', covariances)
        object.__setattr__(self, 'has_covariance', has_covariance)

    @classmethod
    def empty(cls):
        """Observations of a step in which nothing was in view."""
        return cls(ids=np.empty(0, dtype=np.int64), xy=np.empty((0, 2)))

    def __len__(self):
        return self.ids.shape[0]


@dataclasses.dataclass(frozen=True)
class UpdateResult:
    """Outcome of :meth:`FastSlam.update`.

    Attributes
    ----------
    degenerate_weights_recovered : bool
        All weights underflowed (or were NaN) and were reset to uniform.
    new_landmarks : tuple of int
        Observed ids that were not in the map before this update (initialised).
    updated_landmarks : tuple of int
        Observed ids already in the map (EKF-updated), in order of first appearance.
    """

    degenerate_weights_recovered: bool
    new_landmarks: tuple
    updated_landmarks: tuple


@dataclasses.dataclass(frozen=True)
class StepResult:
    """Outcome of :meth:`FastSlam.step`, or of the updates a ``resample_if_needed`` closes.

    Attributes
    ----------
    effective_sample_size : float
        ``1 / sum(w^2)`` after the update, before resampling; in ``[1, N]``.
    resampled : bool
        Whether the particles were resampled in this step.
    degenerate_weights_recovered : bool
        See :class:`UpdateResult`.
    new_landmarks : tuple of int
        See :class:`UpdateResult`.
    updated_landmarks : tuple of int
        See :class:`UpdateResult`.
    """

    effective_sample_size: float
    resampled: bool
    degenerate_weights_recovered: bool
    new_landmarks: tuple
    updated_landmarks: tuple


@dataclasses.dataclass(frozen=True)
class LandmarkEstimates:
    """Moment-matched landmark estimates of the particle set.

    Attributes
    ----------
    ids : numpy.ndarray of int64, shape (M,)
    means : numpy.ndarray, shape (M, 2)
        Weighted mean of the particles' means [m], world frame.
    covariances : numpy.ndarray, shape (M, 2, 2)
        Weighted mean of the particles' covariances plus the spread of their means [m^2].
    observation_counts : numpy.ndarray of int64, shape (M,)
        Times this robot observed each landmark (external estimates do not count).
    """

    ids: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    observation_counts: np.ndarray


class FastSlam:
    """FastSLAM 1.0 particle filter of one robot.

    Parameters
    ----------
    config : FastSlamConfig
        Validated on construction.
    rng : numpy.random.Generator
        The only source of randomness (see the module docstring for the draw order).
    initial_pose : array_like, shape (3,)
        Known start pose ``(x [m], y [m], th [rad])`` of every particle.

    Raises
    ------
    ConfigError
        If ``config`` is invalid.
    InvalidInputError
        ``initial_pose_invalid``.
    """

    def __init__(self, config: FastSlamConfig, rng: np.random.Generator,
                 initial_pose=(0.0, 0.0, 0.0)):
        config.validate()
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
        pose = np.asarray(initial_pose, dtype=float)
        if pose.shape != (3,) or not np.isfinite(pose).all():
            raise InvalidInputError('initial_pose_invalid',
                                    f'need three finite numbers, got {initial_pose!r}')
        n = config.num_particles
        self._config = config
        self._rng = rng
        self._resampler = RESAMPLER_FUNCTIONS[config.resampler]
        self._motion_factor = lower_cholesky_2x2(config.motion_noise)  # L L^T = R
        q = np.asarray(config.observation_noise, dtype=float)
        self._default_noise = (q[0, 0], 0.5 * (q[0, 1] + q[1, 0]), q[1, 1])
        self._log_p0 = math.log(config.new_landmark_weight)
        self._poses = np.empty((n, 3))
        self._poses[:] = pose
        self._poses[:, 2] = wrap_angle(pose[2])
        # Log-weights when config.log_weights, else linear weights; normalised after updates.
        self._weight_values = np.empty(n)
        self._set_uniform_weights()
        capacity = min(INITIAL_LANDMARK_CAPACITY, config.max_landmarks)
        self._means = np.zeros((n, capacity, 2))
        self._covs = np.zeros((n, capacity, 2, 2))
        self._seen = np.zeros((n, capacity), dtype=bool)
        self._slot_ids = np.zeros(capacity, dtype=np.int64)
        self._observation_counts = np.zeros(capacity, dtype=np.int64)
        self._slot_of = {}
        self._start_step_summary()

    # -- state -------------------------------------------------------------------------

    @property
    def config(self):
        """FastSlamConfig: the configuration."""
        return self._config

    @property
    def num_particles(self):
        """int: ``N``."""
        return self._poses.shape[0]

    @property
    def num_landmarks(self):
        """int: landmarks in the map (observed, or set from an external estimate)."""
        return len(self._slot_of)

    @property
    def poses(self):
        """numpy.ndarray, shape (N, 3): read-only view of the particle poses ``(x, y, th)``."""
        return _read_only(self._poses)

    @property
    def weights(self):
        """numpy.ndarray, shape (N,): normalised weights (a copy)."""
        if self._config.log_weights:
            return np.exp(self._weight_values)
        return self._weight_values.copy()

    @property
    def log_weights(self):
        """numpy.ndarray, shape (N,): normalised log-weights (a copy)."""
        if self._config.log_weights:
            return self._weight_values.copy()
        with np.errstate(divide='ignore'):
            return np.log(self._weight_values)

    @property
    def effective_sample_size(self):
        """float: ``1 / sum(w^2)`` of the current weights, in ``[1, N]``."""
        return effective_sample_size(self.weights)

    @property
    def landmark_ids(self):
        """numpy.ndarray of int64, shape (M,): landmark id of each map slot."""
        return _read_only(self._slot_ids[:self.num_landmarks])

    @property
    def landmark_means(self):
        """numpy.ndarray, shape (N, M, 2): read-only view of the particles' landmark means."""
        return _read_only(self._means[:, :self.num_landmarks])

    @property
    def landmark_covariances(self):
        """numpy.ndarray, shape (N, M, 2, 2): read-only view of the landmark covariances."""
        return _read_only(self._covs[:, :self.num_landmarks])

    @property
    def landmark_seen(self):
        """numpy.ndarray of bool, shape (N, M): read-only view of the ``seen`` mask."""
        return _read_only(self._seen[:, :self.num_landmarks])

    # -- Algorithm 1 -------------------------------------------------------------------

    def step(self, control, observations: Observations) -> StepResult:
        """One filter step: predict, update, resample per the configured policy.

        Equivalent to ``predict``, ``update`` and ``resample_if_needed``, except that
        both inputs are validated before anything changes.

        Parameters
        ----------
        control : array_like, shape (2,)
            ``(d [m], dth [rad])``, the motion since the previous step.
        observations : Observations
            Landmarks observed after the motion.

        Returns
        -------
        StepResult

        Raises
        ------
        InvalidControlError, InvalidObservationError
            With the state unchanged.
        """
        distance, rotation = self._checked_control(control)
        prepared = self._checked_observations(observations)
        self._predict(distance, rotation)
        self._update(*prepared)
        return self.resample_if_needed()

    def predict(self, control):
        """Sample every particle's pose from the motion model (eqs. 1-3).

        Parameters
        ----------
        control : array_like, shape (2,)
            ``(d [m], dth [rad])``.

        Raises
        ------
        InvalidControlError
            ``control_shape_invalid``, ``control_non_finite`` or ``control_out_of_range``.
        """
        self._predict(*self._checked_control(control))

    def update(self, observations: Observations) -> UpdateResult:
        """Weight the particles and update their landmark EKFs with one observation set.

        A landmark a particle has not seen is initialised from the inverse observation
        model with covariance ``H^-1 Q H^-T`` and factor ``p0``; a seen one gets an EKF
        update and the factor ``N(z; z_hat, H Sigma H^T + Q)``. Factors of several
        observations multiply. Weights are normalised afterwards; if none survives they
        are reset to uniform.

        Parameters
        ----------
        observations : Observations

        Returns
        -------
        UpdateResult

        Raises
        ------
        InvalidObservationError
            With the state unchanged (reasons in :mod:`fastslam_robot.core.errors`).
        """
        return self._update(*self._checked_observations(observations))

    def check_observations(self, observations: Observations):
        """Raise as :meth:`update` would, without updating (e.g. to drop bad input early).

        Parameters
        ----------
        observations : Observations

        Raises
        ------
        InvalidObservationError
            The reason :meth:`update` would raise now; a later update can only find
            more (the map only fills up).
        """
        self._checked_observations(observations)

    def resample_if_needed(self):
        """Finish a step: resample if the policy says so (every step, or ESS < threshold).

        Returns
        -------
        StepResult
            The ESS before resampling, whether resampling took place, and the outcome
            of the updates since the previous call (none: no recovery, no landmarks).
        """
        ess = self.effective_sample_size
        config = self._config
        resampled = (config.resampling == 'every_step'
                     or ess < config.ess_threshold * self.num_particles)
        if resampled:
            self.resample()
        result = StepResult(effective_sample_size=ess, resampled=resampled,
                            degenerate_weights_recovered=self._step_recovered,
                            new_landmarks=tuple(self._step_new_landmarks),
                            updated_landmarks=tuple(self._step_updated_landmarks))
        self._start_step_summary()
        return result

    def resample(self):
        """Draw ``N`` particles by the configured resampler; weights become uniform.

        The new arrays are copies (fancy indexing), so no two particles share memory.
        """
        indices = self._resampler(self.weights, self._rng)
        self._poses = self._poses[indices]
        self._means = self._means[indices]
        self._covs = self._covs[indices]
        self._seen = self._seen[indices]
        self._set_uniform_weights()

    # -- estimates ---------------------------------------------------------------------

    def pose_estimate(self):
        """Weighted mean pose and its covariance.

        Returns
        -------
        mean : numpy.ndarray, shape (3,)
            ``(x [m], y [m], th [rad])``; ``th = atan2(sum w sin th, sum w cos th)``.
        covariance : numpy.ndarray, shape (3, 3)
            ``sum w r r^T`` of the residuals ``r``, heading residual wrapped to
            ``[-pi, pi)`` [m^2, m rad, rad^2].
        """
        w = self.weights
        heading = math.atan2(w @ np.sin(self._poses[:, 2]), w @ np.cos(self._poses[:, 2]))
        mean = np.array([w @ self._poses[:, 0], w @ self._poses[:, 1], heading])
        residuals = self._poses - mean
        residuals[:, 2] = wrap_angle(residuals[:, 2])
        covariance = (residuals * w[:, None]).T @ residuals
        return mean, 0.5 * (covariance + covariance.T)

    def landmark_estimates(self, ids=None) -> LandmarkEstimates:
        """Moment-matched landmark estimates over the particles that have seen each one.

        With weights renormalised over those particles: ``mean = sum w mu_k`` and
        ``cov = sum w (Sigma_k + (mu_k - mean)(mu_k - mean)^T)``.

        Parameters
        ----------
        ids : sequence of int, optional
            Landmarks to report, in this order. Default: every landmark in the map,
            sorted by id.

        Returns
        -------
        LandmarkEstimates

        Raises
        ------
        KeyError
            If an asked id is not in the map.
        """
        if ids is None:
            slots = np.argsort(self._slot_ids[:self.num_landmarks], kind='stable')
        else:
            slots = np.array([self._slot_of[int(i)] for i in ids], dtype=np.intp)
        w = self.weights[:, None] * np.take(self._seen, slots, axis=1)
        w /= w.sum(axis=0)  # renormalise over the particles that have seen the landmark
        means_k = np.take(self._means, slots, axis=1)
        covs_k = np.take(self._covs, slots, axis=1)
        mx, my = means_k[..., 0], means_k[..., 1]
        mean_x, mean_y = (w * mx).sum(axis=0), (w * my).sum(axis=0)  # sum w mu_k
        dx, dy = mx - mean_x, my - mean_y
        cov_xx = (w * (covs_k[..., 0, 0] + dx * dx)).sum(axis=0)  # sum w (Sigma_k + d d^T)
        cov_xy = (w * (covs_k[..., 0, 1] + dx * dy)).sum(axis=0)
        cov_yy = (w * (covs_k[..., 1, 1] + dy * dy)).sum(axis=0)
        means = np.stack([mean_x, mean_y], axis=-1)
        covariances = np.stack([cov_xx, cov_xy, cov_xy, cov_yy], axis=-1).reshape(-1, 2, 2)
        return LandmarkEstimates(ids=self._slot_ids[slots].copy(), means=means,
                                 covariances=covariances,
                                 observation_counts=self._observation_counts[slots].copy())

    # -- multi-robot -------------------------------------------------------------------

    def apply_external_estimate(self, landmark_id, mean, cov, mode=None):
        """Apply an external (e.g. fused multi-robot) estimate of one landmark.

        Weights are not changed. A particle that has not seen the landmark (e.g. after a
        restart) is initialised from the external estimate in both modes.

        ``'replace'`` (the report): every particle's mean and covariance of the landmark
        are set to the external estimate. This erases each particle's own conditioning
        on its path: all particles then agree on the landmark.

        ``'information_update'``: the external estimate is taken to hold this robot's own
        moment-matched estimate plus other robots' independent information. The novel
        information ``(dY, dy)`` (see :func:`~fastslam_robot.core.models.novel_information`:
        ``dY = Y_ext - Y_own``, ``dy = Y_ext mu_ext - Y_own mu_own``, projected to a
        positive semidefinite ``dY`` and ``dy`` in its range) is added to every particle's
        own information form: ``Y_k' = Sigma_k^-1 + dY``, ``mu_k' = mu_k + Y_k'^-1 (dy -
        dY mu_k)``. Each particle keeps its own offset (shrunk as Bayes says) while gaining
        the others' information. When ``dY`` needs no projection, the same update applied
        to the robot's own moment-matched estimate gives the external estimate exactly.

        Parameters
        ----------
        landmark_id : int
            Landmark id, >= 0; a new id is added to the map.
        mean : array_like, shape (2,)
            External mean [m], world frame.
        cov : array_like, shape (2, 2)
            External covariance [m^2], symmetric positive definite.
        mode : {'replace', 'information_update'}, optional
            Default: ``config.external_estimate_mode``.

        Raises
        ------
        InvalidEstimateError
            ``landmark_id_not_integer``, ``landmark_id_negative``,
            ``landmark_id_out_of_range``, ``estimate_shape_invalid``,
            ``estimate_non_finite``, ``estimate_out_of_range``, ``covariance_*``,
            ``map_full``; with the state unchanged.
        ValueError
            If ``mode`` is not one of the two modes.
        """
        mode = self._config.external_estimate_mode if mode is None else mode
        if mode not in EXTERNAL_ESTIMATE_MODES:
            raise ValueError(f'mode must be one of {EXTERNAL_ESTIMATE_MODES}, got {mode!r}')
        landmark_id, mean, cov = self._checked_estimate(landmark_id, mean, cov)
        if landmark_id not in self._slot_of and self.num_landmarks >= self._config.max_landmarks:
            raise InvalidEstimateError('map_full',
                                       f'max_landmarks={self._config.max_landmarks}')
        slot = self._slot_for(landmark_id)
        seen = self._seen[:, slot]
        if mode == 'information_update' and seen.any():
            own = self.landmark_estimates([landmark_id])
            info_matrix, info_vector = novel_information(own.means[0], own.covariances[0],
                                                         mean, cov)
            self._add_information(slot, seen, info_matrix, info_vector)
            unseen = ~seen
            self._means[unseen, slot] = mean
            self._covs[unseen, slot] = cov
        else:
            self._means[:, slot] = mean
            self._covs[:, slot] = cov
        self._seen[:, slot] = True

    def check_external_estimates(self, landmark_ids, means, covariances):
        """Raise if any of several external estimates is invalid, changing nothing.

        The checks of :meth:`apply_external_estimate`, vectorised (e.g. over a fused map
        before applying any of it), except the map's capacity (``map_full``), which
        depends on which estimates are applied.

        Parameters
        ----------
        landmark_ids : array_like of int, shape (K,)
        means : array_like, shape (K, 2)
            [m], world frame.
        covariances : array_like, shape (K, 2, 2)
            [m^2].

        Raises
        ------
        InvalidEstimateError
            The first reason of :meth:`apply_external_estimate` but ``map_full`` that any
            of the estimates fails.
        """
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

    # -- internals ---------------------------------------------------------------------

    def _start_step_summary(self):
        """Forget the updates reported; the next resample_if_needed reports later ones."""
        self._step_recovered = False
        self._step_new_landmarks = {}  # ids in order of appearance (dicts keep order)
        self._step_updated_landmarks = {}

    def _set_uniform_weights(self):
        n = self._weight_values.shape[0]
        self._weight_values[:] = -math.log(n) if self._config.log_weights else 1.0 / n

    def _checked_control(self, control):
        values = np.asarray(control, dtype=float)
        if values.shape != (2,):
            raise InvalidControlError('control_shape_invalid',
                                      f'need (d, dth), got shape {values.shape}')
        distance, rotation = float(values[0]), float(values[1])
        if not (math.isfinite(distance) and math.isfinite(rotation)):
            raise InvalidControlError('control_non_finite', f'got ({distance}, {rotation})')
        if (abs(distance) > self._config.max_step_distance_m
                or abs(rotation) > self._config.max_step_rotation_rad):
            raise InvalidControlError(
                'control_out_of_range',
                f'|d| <= {self._config.max_step_distance_m} m and |dth| <= '
                f'{self._config.max_step_rotation_rad} rad, got ({distance}, {rotation})')
        return distance, rotation

    def _checked_observations(self, observations):
        """Validate an observation set; return ``(ids, xy, noise)``, noise ``(K, 3)``."""
        ids, xy = observations.ids, observations.xy
        if (ids < 0).any():
            raise InvalidObservationError('landmark_id_negative', f'ids {ids[ids < 0]}')
        if (ids > self._config.max_landmark_id).any():
            raise InvalidObservationError(
                'landmark_id_out_of_range',
                f'ids {ids[ids > self._config.max_landmark_id]} above max_landmark_id='
                f'{self._config.max_landmark_id}')
        if not np.isfinite(xy).all():
            raise InvalidObservationError('observation_non_finite', 'xy has NaN or inf')
        with np.errstate(over='ignore'):  # an overflow gives inf: too far
            too_far = np.hypot(xy[:, 0], xy[:, 1]) > self._config.max_observation_range_m
        if too_far.any():
            raise InvalidObservationError(
                'observation_out_of_range',
                f'ids {ids[too_far]} beyond {self._config.max_observation_range_m} m')
        noise = np.empty((len(ids), 3))  # (xx, xy, yy) of Q per observation, robot frame
        noise[:] = self._default_noise
        if observations.has_covariance is not None and observations.has_covariance.any():
            own = observations.has_covariance
            given = observations.covariances[own]
            problem = covariance_problem(given)
            if problem is not None:
                raise InvalidObservationError(problem, f'ids {ids[own]}')
            noise[own, 0] = given[:, 0, 0]
            noise[own, 1] = 0.5 * (given[:, 0, 1] + given[:, 1, 0])
            noise[own, 2] = given[:, 1, 1]
        new_ids = set(ids.tolist()) - self._slot_of.keys()
        if self.num_landmarks + len(new_ids) > self._config.max_landmarks:
            raise InvalidObservationError(
                'map_full', f'{len(new_ids)} new landmarks, {self.num_landmarks} of '
                f'max_landmarks={self._config.max_landmarks} in use')
        return ids, xy, noise

    def _checked_estimate(self, landmark_id, mean, cov):
        if isinstance(landmark_id, (bool, np.bool_)) or not isinstance(
                landmark_id, (int, np.integer)):
            raise InvalidEstimateError('landmark_id_not_integer', f'got {landmark_id!r}')
        landmark_id = int(landmark_id)
        if not INT64_MIN <= landmark_id <= INT64_MAX:
            raise InvalidEstimateError('landmark_id_out_of_range', f'got {landmark_id}')
        mean = np.asarray(mean, dtype=float)
        cov = np.asarray(cov, dtype=float)
        self.check_external_estimates(np.array([landmark_id]), mean[np.newaxis],
                                      cov[np.newaxis])
        return landmark_id, mean, 0.5 * (cov + cov.T)

    def _slot_for(self, landmark_id):
        """Slot of a landmark id, adding it to the map (growing the arrays) if new."""
        slot = self._slot_of.get(landmark_id)
        if slot is None:
            slot = len(self._slot_of)
            if slot == self._slot_ids.shape[0]:
                self._grow(min(2 * slot, self._config.max_landmarks))
            self._slot_of[landmark_id] = slot
            self._slot_ids[slot] = landmark_id
        return slot

    def _grow(self, capacity):
        used = self.num_landmarks
        n = self.num_particles
        for name, shape, dtype in (('_means', (n, capacity, 2), float),
                                   ('_covs', (n, capacity, 2, 2), float),
                                   ('_seen', (n, capacity), bool)):
            grown = np.zeros(shape, dtype=dtype)
            grown[:, :used] = getattr(self, name)[:, :used]
            setattr(self, name, grown)
        for name in ('_slot_ids', '_observation_counts'):
            grown = np.zeros(capacity, dtype=np.int64)
            grown[:used] = getattr(self, name)[:used]
            setattr(self, name, grown)

    def _predict(self, distance, rotation):
        noise = self._rng.standard_normal((self.num_particles, 2))
        (l11, _), (l21, l22) = self._motion_factor
        heading = self._poses[:, 2]
        travelled = distance + l11 * noise[:, 0]  # d + v1, v = L n ~ N(0, R)
        self._poses[:, 0] += travelled * np.cos(heading)  # eq. 1
        self._poses[:, 1] += travelled * np.sin(heading)  # eq. 2
        heading += rotation + l21 * noise[:, 0] + l22 * noise[:, 1]  # eq. 3
        self._poses[:, 2] = wrap_angle(heading)

    def _update(self, ids, xy, noise):
        """Update with validated observations: ids (K,), xy (K, 2), noise (K, 3)."""
        id_list = ids.tolist()
        new_landmarks = tuple(dict.fromkeys(i for i in id_list if i not in self._slot_of))
        updated_landmarks = tuple(dict.fromkeys(i for i in id_list if i in self._slot_of))
        slots = np.array([self._slot_for(i) for i in id_list], dtype=np.intp)
        # Duplicate ids are sequential updates: round r holds the r-th occurrence of each id.
        occurrence = np.zeros(len(id_list), dtype=np.intp)
        occurrences = {}
        for index, landmark_id in enumerate(id_list):
            occurrence[index] = occurrences.get(landmark_id, 0)
            occurrences[landmark_id] = occurrence[index] + 1
        isotropic = not noise[:, 1].any() and (noise[:, 0] == noise[:, 2]).all()
        log_factor = np.zeros(self.num_particles)
        linear_factor = np.ones(self.num_particles)
        for round_index in range(max(occurrences.values(), default=0)):
            members = (slice(None) if round_index == 0 and len(occurrences) == len(id_list)
                       else np.flatnonzero(occurrence == round_index))
            factor = self._update_round(slots[members], xy[members], noise[members], isotropic)
            if self._config.log_weights:
                log_factor += factor.sum(axis=0)
            else:
                linear_factor *= factor.prod(axis=0)
            self._observation_counts[slots[members]] += 1
        result = UpdateResult(
            degenerate_weights_recovered=self._apply_weight_factor(log_factor, linear_factor),
            new_landmarks=new_landmarks, updated_landmarks=updated_landmarks)
        self._step_recovered |= result.degenerate_weights_recovered
        self._step_new_landmarks.update(dict.fromkeys(new_landmarks))
        self._step_updated_landmarks.update(dict.fromkeys(updated_landmarks))
        return result

    def _update_round(self, slots, xy, noise, isotropic):
        """EKF-update K distinct landmark slots in every particle.

        Works on ``(K, N)`` component arrays (one row per observation, vectorised over the
        particles) so that the pose components broadcast along the long axis.

        Parameters
        ----------
        slots : numpy.ndarray of intp, shape (K,)
            Distinct map slots.
        xy : numpy.ndarray, shape (K, 2)
            Observations [m], robot frame.
        noise : numpy.ndarray, shape (K, 3)
            ``(xx, xy, yy)`` of each observation's ``Q`` [m^2], robot frame.
        isotropic : bool
            Every ``Q`` is a multiple of the identity (so ``Q_w = Q``).

        Returns
        -------
        numpy.ndarray, shape (K, N)
            Log-likelihood factors (log mode) or likelihood factors (linear mode).
        """
        heading = self._poses[:, 2]
        cos, sin = np.cos(heading), np.sin(heading)
        zx, zy = xy[:, 0:1], xy[:, 1:2]
        measured_x = self._poses[:, 0] + cos * zx - sin * zy  # m = p + Rot(th) z = h^-1(z, x)
        measured_y = self._poses[:, 1] + sin * zx + cos * zy
        qxx, qxy, qyy = noise[:, 0:1], noise[:, 1:2], noise[:, 2:3]
        if isotropic:
            wxx, wxy, wyy = qxx, 0.0, qyy  # Q_w = Rot Q Rot^T = Q
        else:
            cc, ss, cs = cos * cos, sin * sin, cos * sin
            wxx = cc * qxx - 2.0 * cs * qxy + ss * qyy  # Q_w = Rot Q Rot^T = H^-1 Q H^-T
            wxy = cs * (qxx - qyy) + (cc - ss) * qxy
            wyy = ss * qxx + 2.0 * cs * qxy + cc * qyy

        means = np.take(self._means, slots, axis=1).transpose(1, 2, 0).copy()  # (K, 2, N)
        covs = np.take(self._covs, slots, axis=1).transpose(1, 2, 3, 0).copy()  # (K, 2, 2, N)
        mx, my = means[:, 0], means[:, 1]
        pxx, pxy, pyy = covs[:, 0, 0], covs[:, 0, 1], covs[:, 1, 1]
        ex = measured_x - mx  # H^T (z - z_hat)
        ey = measured_y - my
        sxx = pxx + wxx  # H^T S H = Sigma + Q_w,  S = H Sigma H^T + Q
        sxy = pxy + wxy
        syy = pyy + wyy
        det = sxx * syy - sxy * sxy
        inv_det = 1.0 / det
        kxx = (pxx * syy - pxy * sxy) * inv_det  # K H = Sigma (H^T S H)^-1
        kxy = (pxy * sxx - pxx * sxy) * inv_det
        kyx = (pxy * syy - pyy * sxy) * inv_det
        kyy = (pyy * sxx - pxy * sxy) * inv_det
        mahalanobis = (syy * ex * ex - 2.0 * sxy * ex * ey + sxx * ey * ey) * inv_det
        if self._config.log_weights:
            factor = -0.5 * (mahalanobis + np.log(det)) - LOG_TWO_PI  # log N(z; z_hat, S)
        else:
            factor = np.exp(-0.5 * mahalanobis) / (2.0 * math.pi * np.sqrt(det))
        axx, ayy = 1.0 - kxx, 1.0 - kyy  # I - KH
        nxx = axx * pxx - kxy * pxy  # (I - KH) Sigma
        nxy = axx * pxy - kxy * pyy
        nyx = ayy * pxy - kyx * pxx
        nyy = ayy * pyy - kyx * pxy
        if self._config.joseph_form:
            # (I - KH) Sigma (I - KH)^T + K Q K^T, with T = K Q
            txx = kxx * wxx + kxy * wxy
            txy = kxx * wxy + kxy * wyy
            tyx = kyx * wxx + kyy * wxy
            tyy = kyx * wxy + kyy * wyy
            pxx[...] = nxx * axx - nxy * kxy + txx * kxx + txy * kxy
            pxy[...] = nxy * ayy - nxx * kyx + txx * kyx + txy * kyy
            pyy[...] = nyy * ayy - nyx * kyx + tyx * kyx + tyy * kyy
        else:
            pxx[...] = nxx
            pxy[...] = 0.5 * (nxy + nyx)  # symmetrise
            pyy[...] = nyy
        mx += kxx * ex + kxy * ey  # mu + K (z - z_hat)
        my += kyx * ex + kyy * ey

        seen = np.take(self._seen, slots, axis=1).T
        if not seen.all():
            unseen = ~seen  # initialise: mu = h^-1(z, x), Sigma = H^-1 Q H^-T, factor p0
            for target, value in ((mx, measured_x), (my, measured_y), (pxx, wxx), (pxy, wxy),
                                  (pyy, wyy)):
                target[unseen] = np.broadcast_to(value, target.shape)[unseen]
            factor[unseen] = self._log_p0 if self._config.log_weights else math.exp(self._log_p0)
            self._seen[:, slots] = True
        covs[:, 1, 0] = pxy  # the off-diagonal is written to both entries: exactly symmetric
        self._means[:, slots] = means.transpose(2, 0, 1)
        self._covs[:, slots] = covs.transpose(3, 0, 1, 2)
        return factor

    def _apply_weight_factor(self, log_factor, linear_factor):
        """Multiply the weights by the step's factors and normalise; True if reset."""
        values = self._weight_values
        if self._config.log_weights:
            values += log_factor
            peak = values.max()
            if not math.isfinite(peak):
                self._set_uniform_weights()
                return True
            values -= peak  # normalise by subtracting the max, then log-sum-exp
            values -= math.log(np.exp(values).sum())
            return False
        values *= linear_factor
        total = values.sum()
        if not (math.isfinite(total) and total > 0.0):
            self._set_uniform_weights()
            return True
        values /= total
        return False

    def _add_information(self, slot, particles, info_matrix, info_vector):
        """Add ``(dY, dy)`` to the information form of the given particles' landmark EKF."""
        means = self._means[particles, slot]
        information = np.linalg.inv(self._covs[particles, slot]) + info_matrix  # Y_k + dY
        covs = np.linalg.inv(information)
        covs = 0.5 * (covs + covs.transpose(0, 2, 1))
        residual = info_vector - means @ info_matrix.T  # dy - dY mu_k
        self._means[particles, slot] = means + np.einsum('nij,nj->ni', covs, residual)
        self._covs[particles, slot] = covs


def _read_only(array):
    view = array.view()
    view.flags.writeable = False
    return view
