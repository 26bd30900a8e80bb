"""Vectorised FastSLAM 1.0 (report, Algorithm 1) and 2.0 with known data association.

The particle set is a structure of arrays: poses ``(N, 3)``, weights ``(N,)``, landmark
means ``(N, M, 2)`` and covariances ``(N, M, 2, 2)``, where landmark ids map to slots
``0..M-1`` in the order they first appear. Every particle holds every slot in use: all
particles see a landmark for the first time in the same update, so a slot is either new
in an update or mapped by all of them. A step touches only the slots of the landmarks
observed in it (gather, update, scatter), so its cost is O(N K) for K observations;
resampling copies the maps, O(N M).

This module holds the filter's step and its estimates; its parts live in modules of their
own: :mod:`~fastslam_robot.core.observations` (the observation types and their screening),
:mod:`~fastslam_robot.core.landmark_slots` (the landmark arrays and their slots),
:mod:`~fastslam_robot.core.proposal` (FastSLAM 2.0's pose Gaussians),
:mod:`~fastslam_robot.core.external_estimates` (fused estimates and the joint correction)
and :mod:`~fastslam_robot.core.outlier_gate` (the chi-square gate on observations).

Because the observation Jacobian ``H = Rot(th)^T`` is a rotation, the EKF update is done
in the world frame: with the measured landmark position ``m = p + Rot(th) z`` and the
rotated noise ``Q_w = H^T Q H``, the innovation ``H^T (z - z_hat) = m - mu``, the
innovation covariance ``H^T S H = Sigma + Q_w`` and the gain ``K H = Sigma (Sigma +
Q_w)^-1`` give exactly the updates of Algorithm 1 (and the same likelihood, since
rotations keep Mahalanobis distances and determinants). The landmark update's 2x2
algebra is written out by components.

Proposals
---------
``fastslam1`` (the report): ``predict`` samples each pose from the motion model; an
observation weighs a particle by ``N(z; z_hat, H Sigma H^T + Q)``.

``fastslam2`` (Montemerlo et al., IJCAI 2003; Thrun, Burgard and Fox, Probabilistic
Robotics, table 13.3): ``predict`` moves each particle's pose Gaussian, mean through the
motion model and covariance ``Sigma_x <- F Sigma_x F^T + V R V^T`` (its Jacobians at that
mean), without sampling. ``update`` conditions each particle's Gaussian on the step's
observations of mapped landmarks, all linearised at the predicted mean and at the
particle's landmark estimates: in the world frame the innovation is ``nu = mu_p + Rot z -
m``, its pose Jacobian ``G = [[-1, 0, m_y - mu_y], [0, -1, -(m_x - mu_x)]]``, its covariance
``S = G Sigma_x G^T + Sigma_m + Q_w`` (stacked over the observations), and
``K = Sigma_x G^T S^-1``, ``mu <- mu + K nu``, ``Sigma_x <- Sigma_x - K S K^T``. The pose is
then drawn from that Gaussian (lower Cholesky factor, ``x = mu + L e``), the landmark EKFs
are updated from it as in FastSLAM 1.0, and the particle is weighed by the marginal
likelihood ``N(nu; 0, S)`` of the observations under the prediction. A pose read before
an update (``poses``, ``pose_estimate``, resampling) is first drawn from the predicted
Gaussian alone.

Random draws, in this order, shared with :mod:`fastslam_robot.core.reference`:
``fastslam1``: ``predict`` draws ``rng.standard_normal((N, 2))``; ``fastslam2``: every
draw of the pending poses (in ``update``, or on first reading) draws
``rng.standard_normal((N, 3))``; multinomial resampling draws ``rng.random(N)``,
systematic resampling one ``rng.random()``.

Reported uncertainty
--------------------
``reported_covariance='particles'`` reports the moments over the particles (the
report); ``'error_model'`` (default) the linearised error covariance of
:mod:`fastslam_robot.core.error_model`, which the particle set's diversity cannot keep.
Means are always the particles' weighted means.
"""
import dataclasses
import math

import numpy as np

from .config import FastSlamConfig
from .error_model import ErrorModel
from .errors import InvalidControlError, InvalidInputError
from .external_estimates import ExternalEstimates, FusedMapResult
from .landmark_slots import LandmarkSlots
from .models import LOG_TWO_PI, lower_cholesky_2x2, world_noise, wrap_angle
from .observations import DroppedObservation, ObservationNoise, Observations, screen
from .outlier_gate import OutlierGate
from .proposal import Fastslam2Proposal
from .resampling import effective_sample_size, RESAMPLER_FUNCTIONS

# The filter's types, wherever they are defined: `from fastslam_robot.core.fastslam import`
# any of them.
__all__ = ['DroppedObservation', 'FastSlam', 'FusedMapResult', 'LandmarkEstimates',
           'Observations', 'StepResult', 'UpdateResult']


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
    gated_landmarks : tuple of int
        Ids of observations left out as outliers (``outlier_gate_probability``), one
        entry per observation left out.
    ungated_landmarks : tuple of int
        Ids of observations beyond the gate taken anyway (``outlier_gate_recovery``).
    dropped : tuple of DroppedObservation
        Invalid entries left out, in the order given; the valid ones were used.
    """

    degenerate_weights_recovered: bool
    new_landmarks: tuple
    updated_landmarks: tuple
    gated_landmarks: tuple = ()
    ungated_landmarks: tuple = ()
    dropped: tuple = ()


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
    gated_landmarks, ungated_landmarks : tuple of int
        See :class:`UpdateResult`.
    dropped : tuple of DroppedObservation
        See :class:`UpdateResult` (over the updates this result closes).
    """

    effective_sample_size: float
    resampled: bool
    degenerate_weights_recovered: bool
    new_landmarks: tuple
    updated_landmarks: tuple
    gated_landmarks: tuple = ()
    ungated_landmarks: tuple = ()
    dropped: tuple = ()


@dataclasses.dataclass(frozen=True)
class LandmarkEstimates:
    """Landmark estimates of the filter, as the robot reports them.

    Attributes
    ----------
    ids : numpy.ndarray of int64, shape (M,)
    means : numpy.ndarray, shape (M, 2)
        Weighted mean of the particles' means [m], world frame.
    covariances : numpy.ndarray, shape (M, 2, 2)
        [m^2]: the error model's (``reported_covariance='error_model'``), or the weighted
        mean of the particles' covariances plus the spread of their means (``'particles'``).
    observation_counts : numpy.ndarray of int64, shape (M,)
        Times this robot observed each landmark (external estimates do not count).
    """

    ids: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    observation_counts: np.ndarray


class FastSlam:
    """FastSLAM particle filter of one robot (1.0 or 2.0, ``config.proposal``).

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
        self.set_noise_scales(1.0, 1.0)
        self._log_p0 = math.log(config.new_landmark_weight)
        # The parts of the filter that are there only when configured (else None).
        self._proposal = Fastslam2Proposal() if config.proposal == 'fastslam2' else None
        self._gate = OutlierGate(config) if config.outlier_gate_probability > 0.0 else None
        self._poses = np.empty((n, 3))
        self._poses[:] = pose
        self._poses[:, 2] = wrap_angle(pose[2])
        # Log-weights when config.log_weights, else linear weights; normalised after updates.
        self._weight_values = np.empty(n)
        self._set_uniform_weights()
        self._landmarks = LandmarkSlots(n, config.max_landmarks)
        self._error = (ErrorModel(self._poses[0], self._landmarks.capacity,
                                  min(config.error_model_window, config.max_landmarks))
                       if config.reported_covariance == 'error_model' else None)
        self._external = ExternalEstimates(config, self._landmarks, self._error)
        self._moments = None  # (mean, covariance) of the particle poses, until they change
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
        return len(self._landmarks)

    @property
    def poses(self):
        """numpy.ndarray, shape (N, 3): read-only view of the particle poses ``(x, y, th)``.

        With ``fastslam2``, pending predicted poses are drawn first (module docstring).
        """
        self._draw_pending_poses()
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
        return _read_only(self._landmarks.slot_ids[:self.num_landmarks])

    @property
    def landmark_means(self):
        """numpy.ndarray, shape (N, M, 2): read-only view of the particles' landmark means
        (it follows updates and resampling: copy it to keep it)."""
        return _read_only(self._landmarks.means[:, :self.num_landmarks])

    @property
    def landmark_covariances(self):
        """numpy.ndarray, shape (N, M, 2, 2): read-only view of the landmark covariances."""
        return _read_only(self._landmarks.covs[:, :self.num_landmarks])

    @property
    def error_covariance(self):
        """numpy.ndarray or None: the error model's joint covariance over ``(pose, map)``.

        Shape ``(3 + 2 M, 3 + 2 M)`` in the slot order of :attr:`landmark_ids` (a copy);
        None with ``reported_covariance='particles'``.
        """
        return None if self._error is None else self._error.covariance

    @property
    def noise_scales(self):
        """(float, float): the factors in use on the observation and the motion noise."""
        return self._observation_noise.scale, self._motion_scale

    @property
    def error_motion_scale(self):
        """float: the factor on the motion noise in the error model (the reported covariance)."""
        return self._motion_scale * (self._error_motion_ratio or 1.0)

    def set_noise_scales(self, observation_scale, motion_scale, error_motion_scale=None):
        """Use the configured noise times these factors from now on: every observation's
        covariance (its own, or Q) times ``observation_scale``, ``R(u)`` times
        ``motion_scale`` (what :class:`~fastslam_robot.core.noise_learning.NoiseLearner`
        learns). The error model follows, with ``R(u)`` times ``error_motion_scale`` if that
        is given and larger (a motion noise the data point to but do not yet establish: the
        reported covariance takes it, the particles do not)."""
        config = self._config
        self._observation_noise = ObservationNoise(config.observation_noise, observation_scale)
        self._motion_scale = float(motion_scale)
        self._error_motion_ratio = (
            float(error_motion_scale) / self._motion_scale
            if error_motion_scale is not None and error_motion_scale > self._motion_scale
            else None)
        (r00, r01), (r10, r11) = np.asarray(config.motion_noise, dtype=float).tolist()
        beta = self._motion_scale
        self._motion_noise = (beta * r00, beta * 0.5 * (r01 + r10), beta * r11)  # R (00, 01, 11)
        self._motion_factor = lower_cholesky_2x2(*self._motion_noise)  # L L^T = R
        # R(u) = R + diag(per_m) |d| + diag(per_rad) |dth|, or None: R for every control.
        scaled = tuple(beta * float(v) for v in (*config.motion_noise_per_m,
                                                  *config.motion_noise_per_rad))
        self._motion_noise_terms = scaled if any(scaled) else None

    # -- the algorithm -----------------------------------------------------------------

    def step(self, control, observations: Observations) -> StepResult:
        """One filter step: predict, update, resample per the configured policy.

        ``predict``, ``update`` and ``resample_if_needed``: invalid observation entries are
        left out (``dropped``) and the valid ones used, with the motion; an invalid control
        stops the step before anything changes.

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
        InvalidControlError
            With the state unchanged.
        """
        distance, rotation = self._checked_control(control)
        self._predict(distance, rotation)
        self._update(self._screened(observations))
        return self.resample_if_needed()

    def predict(self, control):
        """Move every particle's pose by the motion model (eqs. 1-3, module docstring).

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

        A landmark not in the map is initialised from the inverse observation model with
        covariance ``H^-1 Q H^-T`` and factor ``p0``; a mapped one gets an EKF update and
        the factor of the configured proposal (module docstring). Factors of several
        observations multiply. Weights are normalised afterwards; if none survives they
        are reset to uniform. With ``outlier_gate_probability``, an observation of a mapped
        landmark whose innovation is beyond that chi-square quantile under the reported
        covariances is left out (``gated_landmarks``), unless ``outlier_gate_recovery``
        observations in a row were.

        An invalid entry (a negative or too large id, a non-finite or too far position, an
        invalid covariance of its own, a new landmark the map has no room for) is left out
        and reported in ``dropped`` (:class:`DroppedObservation`); the others are used as if
        it had not been there (the same random draws, the same result bit for bit).

        Parameters
        ----------
        observations : Observations

        Returns
        -------
        UpdateResult
        """
        return self._update(self._screened(observations))

    def screen_observations(self, observations: Observations):
        """The entries :meth:`update` would use now and those it would leave out.

        Changes nothing. A later update can only leave out more (the map only fills up).

        Parameters
        ----------
        observations : Observations

        Returns
        -------
        kept : Observations
            The valid entries, in order (``observations`` itself when all are).
        dropped : tuple of DroppedObservation
        """
        screened = self._screened(observations)
        if screened.keep is None:
            return observations, screened.dropped
        return observations.subset(screened.keep), screened.dropped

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
                            updated_landmarks=tuple(self._step_updated_landmarks),
                            gated_landmarks=tuple(self._step_gated_landmarks),
                            ungated_landmarks=tuple(self._step_ungated_landmarks),
                            dropped=tuple(self._step_dropped))
        self._start_step_summary()
        return result

    def resample(self):
        """Draw ``N`` particles by the configured resampler; weights become uniform.

        The new arrays are copies (fancy indexing), so no two particles share memory.
        """
        self._draw_pending_poses()
        indices = self._resampler(self.weights, self._rng)
        self._poses = self._poses[indices]
        self._landmarks.resample(indices)
        self._set_uniform_weights()
        self._moments = None

    # -- estimates ---------------------------------------------------------------------

    def pose_estimate(self):
        """Weighted mean pose and its covariance.

        Returns
        -------
        mean : numpy.ndarray, shape (3,)
            ``(x [m], y [m], th [rad])``; ``th = atan2(sum w sin th, sum w cos th)``.
        covariance : numpy.ndarray, shape (3, 3)
            [m^2, m rad, rad^2]: the error model's (``reported_covariance='error_model'``),
            given the last fused map with ``condition_on_fused`` (:meth:`own_landmark_estimates`
            says why the broker gets the robot's own instead), or ``sum w r r^T`` of the
            particles' residuals ``r``, heading residual wrapped to ``[-pi, pi)``
            (``'particles'``).
        """
        mean, spread = self._pose_moments()
        if self._external.conditioning is not None:
            return mean.copy(), self._external.conditioned(np.empty(0, dtype=np.intp))[0]
        if self._error is not None:
            return mean.copy(), self._error.pose_covariance()
        return mean.copy(), spread.copy()

    def landmark_estimates(self, ids=None) -> LandmarkEstimates:
        """The filter's landmark estimates: particle means, reported covariances.

        ``mean = sum w mu_k``; covariance as :class:`LandmarkEstimates` says.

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
        if self._external.conditioning is None:
            return self.own_landmark_estimates(ids)
        slots = self._landmarks.slots_of(ids)
        means, _ = self._landmark_moments(slots)
        covariances = self._external.conditioned(slots)[1]
        return self._estimates(slots, means, covariances)

    def own_landmark_estimates(self, ids=None) -> LandmarkEstimates:
        """The landmark estimates with the robot's own covariance, what it sends the broker.

        The reported covariance (:meth:`landmark_estimates`) of a robot that
        ``condition_on_fused`` holds the fleet's information too; sent to the broker, it
        would come back fused and be counted again. This is the error model's own bound
        (or the particles' moments), as :meth:`landmark_estimates` is without fused maps.
        Parameters and errors as :meth:`landmark_estimates`.
        """
        slots = self._landmarks.slots_of(ids)
        means, covariances = self._landmark_moments(slots)
        if self._error is not None:
            covariances = self._error.landmark_covariances(slots)
        return self._estimates(slots, means, covariances)

    def particle_landmark_estimates(self, ids=None) -> LandmarkEstimates:
        """Moment-matched landmark estimates over the particles, whatever is reported.

        ``mean = sum w mu_k`` and ``cov = sum w (Sigma_k + (mu_k - mean)(mu_k - mean)^T)``.
        Parameters and errors as :meth:`landmark_estimates`.
        """
        slots = self._landmarks.slots_of(ids)
        means, covariances = self._landmark_moments(slots)
        return self._estimates(slots, means, covariances)

    def _estimates(self, slots, means, covariances):
        """LandmarkEstimates of ``slots`` with these means and covariances."""
        landmarks = self._landmarks
        return LandmarkEstimates(ids=landmarks.slot_ids[slots].copy(), means=means,
                                 covariances=covariances,
                                 observation_counts=landmarks.observation_counts[slots].copy())

    # -- multi-robot -------------------------------------------------------------------

    def apply_fused_map(self, landmark_ids, means, covariances, observation_counts):
        """Apply a broker's fused estimates of the landmarks this robot contributed to.

        ``joint_correction`` takes them all at once from every map: its correction is
        recomputed from each. The other modes add information to the particles, so each
        landmark is applied once per change of its fused observation count (a map sent
        again, or a landmark whose fusion did not change, is not applied twice).

        Parameters
        ----------
        landmark_ids : sequence of int, length L
        means : array_like, shape (L, 2)
        covariances : array_like, shape (L, 2, 2)
        observation_counts : sequence of int, length L
            The fused estimates' observation counts (summed over the contributors).

        Returns
        -------
        FusedMapResult

        Raises
        ------
        InvalidEstimateError
            As :meth:`apply_external_estimates`, with the state unchanged; estimates
            applied before the failing one (modes other than ``joint_correction``) stay.
        """
        return self._external.apply_fused_map(landmark_ids, means, covariances,
                                              observation_counts, self.weights, self._shift)

    def apply_external_estimate(self, landmark_id, mean, cov, mode=None):
        """Apply an external (e.g. fused multi-robot) estimate of one landmark.

        :meth:`apply_external_estimates` with one estimate.
        """
        self.apply_external_estimates([landmark_id], [mean], [cov], mode)

    def apply_external_estimates(self, landmark_ids, means, covariances, mode=None):
        """Apply external (e.g. fused multi-robot) landmark estimates.

        Weights are not changed. A landmark not in the map is initialised in every
        particle from the external estimate, in every mode (and taken as independent of
        the rest by the error model).

        ``'replace'`` (the report): every particle's mean and covariance of the landmark
        are set to the external estimate. This erases each particle's own conditioning
        on its path: all particles then agree on the landmark.

        ``'information_update'``: the external estimate is taken to hold this robot's own
        moment-matched estimate over the particles plus other robots' independent
        information. The novel information ``(dY, dy)`` (see
        :func:`~fastslam_robot.core.models.novel_information`: ``dY = Y_ext - Y_own``,
        ``dy = Y_ext mu_ext - Y_own mu_own``, projected to a positive semidefinite ``dY``
        and ``dy`` in its range) is added to every particle's own information form:
        ``Y_k' = Sigma_k^-1 + dY``, ``mu_k' = mu_k + Y_k'^-1 (dy - dY mu_k)``.

        ``'joint_correction'`` (default; needs ``reported_covariance='error_model'``): the
        given estimates, taken as measurements of their landmarks with their own
        covariances, correct the pose and the whole map at once along the error model's
        correlations (:meth:`~fastslam_robot.core.error_model.ErrorModel.correction`): a
        fused landmark says where it is, and the robot's pose and its other landmarks,
        mapped from the same drifted path, move with it. Every particle's pose and landmark
        means shift by the same amount, keeping the particles' relative geometry. The
        error model is not reduced: the fused estimates hold the robot's own information,
        in an unknown share, so the reported covariance stays the robot's own bound; and
        the correction is recomputed from each new fused map, so that the estimate follows
        it as it converges. With ``fused_landmark_gate_probability``, a mapped landmark's
        estimate that disagrees with the others given the robot's correlations is left
        out (:meth:`~fastslam_robot.core.error_model.ErrorModel.correction`) and returned.

        With the error model, ``replace`` makes the landmark's error independent of the
        rest with the external covariance; ``information_update`` leaves it alone.

        Parameters
        ----------
        landmark_ids : sequence of int, length L
            Landmark ids, >= 0; new ids are added to the map.
        means : array_like, shape (L, 2)
            External means [m], world frame.
        covariances : array_like, shape (L, 2, 2)
            External covariances [m^2], symmetric positive definite.
        mode : {'replace', 'information_update', 'joint_correction'}, optional
            Default: ``config.external_estimate_mode``.

        Raises
        ------
        InvalidEstimateError
            ``landmark_id_not_integer``, ``landmark_id_negative``,
            ``landmark_id_out_of_range``, ``estimate_shape_invalid``,
            ``estimate_non_finite``, ``estimate_out_of_range``, ``covariance_*``,
            ``map_full``, ``estimates_inconsistent`` (``joint_correction`` with estimates
            that contradict the correlations of the robot's own map); with the state
            unchanged.
        ValueError
            If ``mode`` is not one of the modes, or is ``joint_correction`` without the
            error model.

        Returns
        -------
        tuple of (int, float)
            ``joint_correction``: the ``(landmark id, statistic)`` of the estimates left out
            (they change nothing); empty otherwise.
        """
        return self._external.apply(landmark_ids, means, covariances, mode, self.weights,
                                    self._shift)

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
        self._external.check(landmark_ids, means, covariances)

    # -- internals ---------------------------------------------------------------------

    def _start_step_summary(self):
        """Forget the updates reported; the next resample_if_needed reports later ones."""
        self._step_recovered = False
        self._step_new_landmarks = {}  # ids in order of appearance (dicts keep order)
        self._step_updated_landmarks = {}
        self._step_gated_landmarks = []
        self._step_ungated_landmarks = []
        self._step_dropped = []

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

    def _landmark_moments(self, slots):
        """Weighted means (K, 2) and covariances (K, 2, 2) over the particles of ``slots``."""
        return self._landmarks.moments(slots, self.weights)

    def _pose_moments(self):
        """Cached :func:`_pose_moments` of the particles (pending poses drawn first)."""
        self._draw_pending_poses()
        if self._moments is None:
            self._moments = _pose_moments(self._poses, self.weights)
        return self._moments

    def _prior_pose_moments(self):
        """Mean and covariance of the pose before an update: of the particles, or (fastslam2,
        poses pending) of the mixture of their predicted Gaussians."""
        if self._error is not None:
            return self._error.prior()
        proposal = self._proposal
        if proposal is None or not proposal.pending:
            return self._pose_moments()
        weights = self.weights
        mean, spread = _pose_moments(proposal.means.T, weights)
        return mean, spread + proposal.covs @ weights

    def _motion_noise_of(self, distance, rotation):
        """``R(u)`` of one control as its (00, 01, 11) entries (config.motion_noise_per_*)."""
        if self._motion_noise_terms is None:
            return self._motion_noise
        along_m, heading_m, along_rad, heading_rad = self._motion_noise_terms
        r00, r01, r11 = self._motion_noise
        d, t = abs(distance), abs(rotation)
        return r00 + along_m * d + along_rad * t, r01, r11 + heading_m * d + heading_rad * t

    def _predict(self, distance, rotation):
        self._moments = None
        noise_terms = self._motion_noise_of(distance, rotation)
        if self._error is not None:
            ratio = self._error_motion_ratio
            self._error.predict((distance, rotation), noise_terms,
                                None if ratio is None else tuple(ratio * v for v in noise_terms))
        if self._proposal is None:
            noise = self._rng.standard_normal((self.num_particles, 2))
            l11, l21, l22 = (self._motion_factor if self._motion_noise_terms is None
                             else lower_cholesky_2x2(*noise_terms))
            heading = self._poses[:, 2]
            travelled = distance + l11 * noise[:, 0]  # d + v1, v = L n ~ N(0, R)
            self._poses[:, 0] += travelled * np.cos(heading)  # eq. 1
            self._poses[:, 1] += travelled * np.sin(heading)  # eq. 2
            heading += rotation + l21 * noise[:, 0] + l22 * noise[:, 1]  # eq. 3
            self._poses[:, 2] = wrap_angle(heading)
        else:
            self._proposal.predict(self._poses, distance, rotation, noise_terms)

    def _draw_pending_poses(self):
        if self._proposal is not None and self._proposal.pending:
            self._set_poses(self._proposal.draw_pending(self._rng))

    def _set_poses(self, poses):
        """Take newly drawn particle poses (N, 3)."""
        self._poses = poses
        self._moments = None

    def _within_gate(self, slots, xy, noise):
        """Which observations of mapped ``slots`` lie inside the gate (reported covariances)."""
        pose, pose_cov = self._prior_pose_moments()
        means, spreads = self._landmark_moments(slots)
        blocks = None if self._error is None else self._error.observation_blocks(slots)
        return self._gate.inside(pose, pose_cov, means, spreads, blocks, xy, noise)

    def _screened(self, observations):
        """:func:`~fastslam_robot.core.observations.screen` against this filter's map."""
        return screen(observations, self._config, self._landmarks.slot_of,
                      self._observation_noise)

    def _update(self, screened):
        """Update with the entries of a screened observation set."""
        ids, xy, noise, isotropic, dropped, _ = screened
        slot_of = self._landmarks.slot_of
        known = [slot_of.get(i) for i in ids.tolist()]  # slot, or None for a new landmark
        mapped = np.array([slot is not None for slot in known], dtype=bool)
        gated = ungated = ()
        if self._gate is not None and mapped.any():
            inside = np.ones(len(ids), dtype=bool)
            inside[mapped] = self._within_gate(np.array([k for k in known if k is not None]),
                                               xy[mapped], noise[mapped])
            taken = inside.copy()
            taken[mapped] = self._gate.recovered(inside[mapped])
            ungated = tuple(ids[taken & ~inside].tolist())
            inside = taken
            if not inside.all():
                gated = tuple(ids[~inside].tolist())
                ids, xy, noise, mapped = ids[inside], xy[inside], noise[inside], mapped[inside]
                known = [k for k, keep in zip(known, inside.tolist()) if keep]
        id_list = ids.tolist()
        new_landmarks = tuple(dict.fromkeys(i for i, k in zip(id_list, known) if k is None))
        updated_landmarks = tuple(dict.fromkeys(i for i, k in zip(id_list, known) if k is not None))
        mapped_slots = np.array([k for k in known if k is not None], dtype=np.intp)
        prior = None
        if self._error is not None and id_list:
            distinct = np.unique(mapped_slots)
            prior = self._error.prior(), distinct, self._landmark_moments(distinct)
        log_weights = self._config.log_weights
        factors = []  # per round, (K_r, N)
        if self._proposal is not None:
            poses, proposal = self._proposal.draw_conditioned(
                self._poses, self._landmarks, mapped_slots, xy[mapped], noise[mapped], isotropic,
                self._rng)
            self._set_poses(poses)
            factors.append(proposal if log_weights else np.exp(proposal))
        slots = np.array([self._landmarks.slot_for(i) if k is None else k
                          for i, k in zip(id_list, known)], dtype=np.intp)
        if len(new_landmarks) + len(updated_landmarks) == len(id_list):  # no duplicate ids
            if id_list:
                factors.append(self._update_round(slots, xy, noise, ~mapped, isotropic))
                self._landmarks.observation_counts[slots] += 1
        else:  # duplicate ids are sequential updates: round r, the r-th occurrence of each id
            occurrence, seen = np.zeros(len(id_list), dtype=np.intp), {}
            for index, landmark_id in enumerate(id_list):
                occurrence[index] = seen.get(landmark_id, 0)
                seen[landmark_id] = occurrence[index] + 1
            initialises = ~mapped & (occurrence == 0)
            for round_index in range(int(occurrence.max()) + 1):
                members = np.flatnonzero(occurrence == round_index)
                factors.append(self._update_round(slots[members], xy[members], noise[members],
                                                  initialises[members], isotropic))
                self._landmarks.observation_counts[slots[members]] += 1
        recovered = self._apply_weight_factors(factors)
        self._moments = None
        if prior is not None:
            self._update_error_model(prior, slots, noise, mapped, isotropic)
        elif self._error is not None:
            self._error.set_reference(*self._pose_moments())
        self._step_recovered |= recovered
        self._step_new_landmarks.update(dict.fromkeys(new_landmarks))
        self._step_updated_landmarks.update(dict.fromkeys(updated_landmarks))
        self._step_gated_landmarks.extend(gated)
        self._step_ungated_landmarks.extend(ungated)
        self._step_dropped.extend(dropped)
        return UpdateResult(degenerate_weights_recovered=recovered, new_landmarks=new_landmarks,
                            updated_landmarks=updated_landmarks, gated_landmarks=gated,
                            ungated_landmarks=ungated, dropped=dropped)

    def _update_round(self, slots, xy, noise, initialises, isotropic):
        """EKF-update (or initialise) K distinct landmark slots in every particle.

        Works on ``(K, N)`` component arrays (one row per observation, vectorised over the
        particles) so that the pose components broadcast along the long axis. In the world
        frame ``H = I`` and ``S = Sigma + Q_w``, so ``K = Sigma S^-1`` and
        ``(I - K) Sigma = Q_w S^-1 Sigma``. With isotropic noise ``Q_w = w I`` that is
        ``w/det(S) (det(Sigma) I + w Sigma)`` in closed form, exactly symmetric and positive
        definite, which is what the Joseph form protects (the two forms agree); otherwise
        the configured form is computed by components.

        Parameters
        ----------
        slots : numpy.ndarray of intp, shape (K,)
            Distinct map slots.
        xy : numpy.ndarray, shape (K, 2)
            Observations [m], robot frame.
        noise : numpy.ndarray, shape (K, 3)
            ``(xx, xy, yy)`` of each observation's ``Q`` [m^2], robot frame.
        initialises : numpy.ndarray of bool, shape (K,)
            The slot is new: initialise it from the observation instead of updating.
        isotropic : bool
            Every ``Q`` is a multiple of the identity (so ``Q_w = Q``).

        Returns
        -------
        numpy.ndarray, shape (K, N)
            Log-likelihood factors (log mode) or likelihood factors (linear mode); with
            ``fastslam2`` neutral for updated slots (the proposal weighs them).
        """
        poses = self._poses
        cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        zx, zy = xy[:, 0:1], xy[:, 1:2]
        measured_x = poses[:, 0] + (cos * zx - sin * zy)  # m = p + Rot(th) z = h^-1(z, x)
        measured_y = poses[:, 1] + (sin * zx + cos * zy)
        landmarks = self._landmarks
        means = np.take(landmarks.means, slots, axis=1).transpose(1, 2, 0).copy()  # (K, 2, N)
        covs = np.take(landmarks.covs, slots, axis=1).transpose(1, 2, 3, 0).copy()  # (K, 2, 2, N)
        mx, my = means[:, 0], means[:, 1]  # (K, N), contiguous rows
        pxx, pxy, pyy = covs[:, 0, 0], covs[:, 0, 1], covs[:, 1, 1]
        ex = measured_x - mx  # H^T (z - z_hat)
        ey = measured_y - my
        if isotropic:
            w = noise[:, 0:1]  # Q_w = w I
            sxx, syy, sxy = pxx + w, pyy + w, pxy  # H^T S H = Sigma + Q_w
            det = sxx * syy - sxy * sxy
            inv_det = 1.0 / det
            solved_x = (syy * ex - sxy * ey) * inv_det  # S^-1 e
            solved_y = (sxx * ey - sxy * ex) * inv_det
            new_mx = mx + (ex - w * solved_x)  # mu + K e,  K = I - w S^-1
            new_my = my + (ey - w * solved_y)
            scale = w * inv_det
            det_sigma = pxx * pyy - pxy * pxy
            new_pxx = scale * (det_sigma + w * pxx)
            new_pxy = scale * (w * pxy)
            new_pyy = scale * (det_sigma + w * pyy)
            wxx, wxy, wyy = w, 0.0, w
        else:
            qxx, qxy, qyy = noise[:, 0:1], noise[:, 1:2], noise[:, 2:3]
            cc, ss, cs = cos * cos, sin * sin, cos * sin
            wxx = cc * qxx - 2.0 * cs * qxy + ss * qyy  # Q_w = Rot Q Rot^T = H^-1 Q H^-T
            wxy = cs * (qxx - qyy) + (cc - ss) * qxy
            wyy = ss * qxx + 2.0 * cs * qxy + cc * qyy
            sxx, sxy, syy = pxx + wxx, pxy + wxy, pyy + wyy
            det = sxx * syy - sxy * sxy
            inv_det = 1.0 / det
            solved_x = (syy * ex - sxy * ey) * inv_det
            solved_y = (sxx * ey - sxy * ex) * inv_det
            kxx = (pxx * syy - pxy * sxy) * inv_det  # K H = Sigma (H^T S H)^-1
            kxy = (pxy * sxx - pxx * sxy) * inv_det
            kyx = (pxy * syy - pyy * sxy) * inv_det
            kyy = (pyy * sxx - pxy * sxy) * inv_det
            new_mx = mx + (kxx * ex + kxy * ey)  # mu + K (z - z_hat)
            new_my = my + (kyx * ex + kyy * ey)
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
                new_pxx = nxx * axx - nxy * kxy + txx * kxx + txy * kxy
                new_pxy = nxy * ayy - nxx * kyx + txx * kyx + txy * kyy
                new_pyy = nyy * ayy - nyx * kyx + tyx * kyx + tyy * kyy
            else:
                new_pxx, new_pxy, new_pyy = nxx, 0.5 * (nxy + nyx), nyy  # symmetrised
        if self._proposal is not None:
            factor = np.zeros_like(det) if self._config.log_weights else np.ones_like(det)
        else:
            mahalanobis = ex * solved_x + ey * solved_y  # e^T S^-1 e
            if self._config.log_weights:
                factor = -0.5 * (mahalanobis + np.log(det)) - LOG_TWO_PI  # log N(z; z_hat, S)
            else:
                factor = np.exp(-0.5 * mahalanobis) / (2.0 * math.pi * np.sqrt(det))
        if initialises.any():  # mu = h^-1(z, x), Sigma = H^-1 Q H^-T, factor p0
            for target, value in ((new_mx, measured_x), (new_my, measured_y), (new_pxx, wxx),
                                  (new_pxy, wxy), (new_pyy, wyy)):
                target[initialises] = np.broadcast_to(value, target.shape)[initialises]
            factor[initialises] = (self._log_p0 if self._config.log_weights
                                   else math.exp(self._log_p0))
        means[:, 0], means[:, 1] = new_mx, new_my
        covs[:, 0, 0], covs[:, 1, 1] = new_pxx, new_pyy
        covs[:, 0, 1] = covs[:, 1, 0] = new_pxy  # both entries: exactly symmetric
        landmarks.means[:, slots] = means.transpose(2, 0, 1)
        landmarks.covs[:, slots] = covs.transpose(3, 0, 1, 2)
        landmarks.mark_diverse(slots)
        return factor

    def _update_error_model(self, prior, slots, noise, mapped, isotropic):
        """Follow an update in the error model: its mapped, then its new landmarks.

        A new landmark observed several times in one update enters with the first
        observation only (the later ones add information it does not count: conservative).
        """
        (pose, pose_spread), mapped_slots, (landmark_means, landmark_spreads) = prior
        posterior = self._pose_moments()
        if mapped_slots.size:
            observed = slots[mapped]
            order = np.searchsorted(mapped_slots, observed)
            self._error.observe(pose, pose_spread, observed, landmark_means[order],
                                landmark_spreads[order],
                                self._world_noise_matrices(noise[mapped], pose[2], isotropic))
        if not mapped.all():
            new_slots, first = np.unique(slots[~mapped], return_index=True)
            offsets = self._landmark_moments(new_slots)[0] - posterior[0][:2]  # m - p
            self._error.add_landmarks(posterior[0], offsets, self._world_noise_matrices(
                noise[~mapped][first], posterior[0][2], isotropic))
        self._error.set_reference(*posterior)

    def _world_noise_matrices(self, noise, heading, isotropic):
        """``Q_w = Rot Q Rot^T`` (K, 2, 2) of robot-frame noises (K, 3) at one heading."""
        if isotropic:
            return noise[:, [0, 1, 1, 2]].reshape(-1, 2, 2)
        wxx, wxy, wyy = world_noise(noise, heading)
        return np.stack([wxx, wxy, wxy, wyy], -1).reshape(-1, 2, 2)

    def _apply_weight_factors(self, factors):
        """Multiply the weights by the update's factors ((K, N) or (N,) arrays, log or linear
        per ``config.log_weights``) and normalise; True if they were reset."""
        values = self._weight_values
        if self._config.log_weights:
            for factor in factors:
                values += factor.sum(axis=0) if factor.ndim == 2 else factor
            peak = values.max()
            if not math.isfinite(peak):
                self._set_uniform_weights()
                return True
            values -= peak  # normalise by subtracting the max, then log-sum-exp
            values -= math.log(np.exp(values).sum())
            return False
        for factor in factors:
            values *= factor.prod(axis=0) if factor.ndim == 2 else factor
        total = values.sum()
        if not (math.isfinite(total) and total > 0.0):
            self._set_uniform_weights()
            return True
        values /= total
        return False

    def _shift(self, delta):
        """Move every particle's pose and map by ``delta`` (pose (3,), then (x, y) per slot)."""
        self._moments = None
        self._poses += delta[:3]
        self._poses[:, 2] = wrap_angle(self._poses[:, 2])
        if self._proposal is not None:
            self._proposal.shift(delta)
        self._landmarks.means[:, :self.num_landmarks] += delta[3:].reshape(-1, 2)
        self._error.shift_reference(delta[:3])


def _pose_moments(poses, weights):
    """Weighted mean (circular heading) and covariance (wrapped residuals) of poses (N, 3)."""
    heading = math.atan2(weights @ np.sin(poses[:, 2]), weights @ np.cos(poses[:, 2]))
    mean = np.array([weights @ poses[:, 0], weights @ poses[:, 1], heading])
    residuals = poses - mean
    residuals[:, 2] = wrap_angle(residuals[:, 2])
    covariance = (residuals * weights[:, None]).T @ residuals
    return mean, 0.5 * (covariance + covariance.T)


def _read_only(array):
    view = array.view()
    view.flags.writeable = False
    return view

