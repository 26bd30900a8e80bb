"""Configuration of the FastSLAM core: one frozen dataclass, validated in one place."""
import dataclasses
import math

import numpy as np

from .errors import ConfigError
from .models import covariance_problem

PROPOSALS = ('fastslam1', 'fastslam2')
REPORTED_COVARIANCES = ('particles', 'error_model')
RESAMPLING_POLICIES = ('ess', 'every_step')
RESAMPLERS = ('systematic', 'multinomial')
EXTERNAL_ESTIMATE_MODES = ('replace', 'information_update', 'joint_correction')
FUSED_MAP_CORRELATIONS = ('independent', 'as_own')
# Fields the FastSLAM node sets from parameters of the same name.
NODE_PARAMETER_FIELDS = (
    'num_particles', 'proposal', 'reported_covariance', 'new_landmark_weight', 'resampling',
    'ess_threshold', 'resampler', 'log_weights', 'joseph_form', 'outlier_gate_probability',
    'outlier_gate_recovery', 'fused_landmark_gate_probability', 'fused_map_correlation',
    'condition_on_fused', 'learn_noise', 'max_landmarks', 'error_model_window',
    'max_landmark_id', 'max_observation_range_m', 'max_step_distance_m',
    'max_step_rotation_rad')


# The report's algorithm (FastSlamConfig.as_in_report): the fields that differ from the
# defaults, leaving noise, particle count and limits to the caller.
REPORT_ALGORITHM = dict(
    proposal='fastslam1', reported_covariance='particles', resampling='every_step',
    resampler='multinomial', log_weights=False, joseph_form=False,
    external_estimate_mode='replace', outlier_gate_probability=0.0, outlier_gate_recovery=0,
    motion_noise_per_m=(0.0, 0.0), motion_noise_per_rad=(0.0, 0.0), learn_noise=False,
    fused_landmark_gate_probability=0.0, fused_map_correlation='independent',
    condition_on_fused=False)


@dataclasses.dataclass(frozen=True)
class FastSlamConfig:
    """Parameters of one robot's FastSLAM filter.

    The defaults are chosen for the running system; :meth:`as_in_report` gives the
    report's exact algorithm. Each option that departs from the report keeps the report's
    behaviour available.

    Attributes
    ----------
    num_particles : int
        Number of particles ``N``.
    proposal : {'fastslam1', 'fastslam2'}
        ``'fastslam1'`` (default) samples poses from the motion model (the report);
        ``'fastslam2'`` from the motion model conditioned on the step's observations (see
        :mod:`fastslam_robot.core.fastslam`), which keeps more particles alive for the same
        ``N`` and is more accurate, at about twice the cost per step.
    reported_covariance : {'particles', 'error_model'}
        What :meth:`~fastslam_robot.core.fastslam.FastSlam.pose_estimate` and
        ``landmark_estimates`` report as covariance: the moments over the particles (the
        report), or (default) the linearised error covariance of the estimate
        (:mod:`fastslam_robot.core.error_model`), which stays honest when resampling has
        made the particles share one past.
    motion_noise : tuple of tuple of float, shape (2, 2)
        ``R``, covariance of ``(v1 [m], v2 [rad])`` added to the control (eqs. 1-3);
        symmetric positive semidefinite (zero noise is allowed); the noise of a control
        that does not move the robot, with the two terms below.
    motion_noise_per_m : tuple of float, shape (2,)
        Variances ``(m^2, rad^2)`` added to ``R``'s diagonal per metre of ``|d|``: odometry
        drifts with the distance driven, not with the number of controls. Default zero.
    motion_noise_per_rad : tuple of float, shape (2,)
        Variances ``(m^2, rad^2)`` added to ``R``'s diagonal per radian of ``|dth|`` (a
        robot's heading error grows with how far it turns). Default zero. So each control
        ``u`` gets ``R(u) = R + diag(per_m) |d| + diag(per_rad) |dth|``.
    observation_noise : tuple of tuple of float, shape (2, 2)
        ``Q`` [m^2], covariance of an observation in the robot frame (eqs. 4-5);
        symmetric positive definite. An observation that carries its own covariance
        uses that instead.
    new_landmark_weight : float
        ``p0``, importance factor of a particle for a landmark it sees for the first
        time (Algorithm 1, line 10). All particles see a landmark for the first time in
        the same step, so ``p0`` cancels when the weights are normalised; it only scales
        linear weights. Default 1.0 (no scaling).
    resampling : {'ess', 'every_step'}
        ``'every_step'`` resamples after every update (the report). ``'ess'`` (default)
        resamples only when the effective sample size ``1 / sum(w^2)`` falls below
        ``ess_threshold * N``, which keeps particle diversity when observations carry
        little information and saves the O(N M) copy of the maps.
    ess_threshold : float
        Fraction of ``N`` in ``(0, 1]`` below which ``'ess'`` resamples. Default 0.5, the
        usual choice (e.g. Doucet et al.).
    resampler : {'systematic', 'multinomial'}
        ``'systematic'`` (low-variance, default) draws one uniform number and adds less
        resampling noise; ``'multinomial'`` draws ``N`` (the report's plain "resample").
    log_weights : bool
        Keep weights in log space (default) so products of many likelihoods cannot
        underflow; False keeps linear weights as the report does.
    joseph_form : bool
        Covariance update ``(I-KH) S (I-KH)^T + K Q K^T`` (default), which stays positive
        semidefinite under rounding; False uses the report's ``(I-KH) S``.
    external_estimate_mode : {'replace', 'information_update', 'joint_correction'}
        Default mode of :meth:`FastSlam.apply_external_estimates`. ``'replace'`` is the
        report's; ``'information_update'`` adds the novel information to each particle's
        landmark EKF; ``'joint_correction'`` (default; needs ``reported_covariance=
        'error_model'``) corrects the pose and the whole map by the novel information,
        along the error model's correlations.
    outlier_gate_probability : float
        In ``[0, 1)``. An observation of a mapped landmark whose innovation lies beyond this
        quantile of the chi-square distribution (2 dof) under the reported covariances
        (pose, landmark and noise) is left out of the update (``gated_landmarks``): a
        misread label or a reflection. 0 (default) gates nothing.
    learn_noise : bool
        Learn factors on the observation and motion noise from the robot's own sightings
        (:mod:`fastslam_robot.core.noise_learning`, through
        :class:`~fastslam_robot.core.robot_loop.RobotLoop`); a factor departs from 1 only
        once the data reject the told noise. Default False.
    fused_map_correlation : {'independent', 'as_own'}
        ``joint_correction``: how the fused estimates' errors are taken to relate to each
        other, independent (block-diagonal measurement covariance) or correlated as the
        robot's own estimates of those landmarks are
        (:meth:`~fastslam_robot.core.error_model.ErrorModel.measurement_covariance`).
        Default ``'independent'``.
    condition_on_fused : bool
        ``joint_correction``: report (:meth:`FastSlam.pose_estimate`, ``landmark_estimates``)
        the error model's covariance given the last fused map applied, a bound whatever the
        map's correlation with the robot
        (:meth:`~fastslam_robot.core.error_model.ErrorModel.conditioned`), instead of the
        robot's own bound; the broker still gets the own bound (``own_landmark_estimates``).
        Default False.
    fused_landmark_gate_probability : float
        In ``[0, 1)``. ``joint_correction``: a fused landmark whose estimate disagrees with
        the robot's other fused landmarks, given the robot's own correlations, beyond this
        chi-square quantile (2 dof) is left out of the correction
        (:meth:`~fastslam_robot.core.error_model.ErrorModel.correction`). 0 (default)
        tests nothing.
    outlier_gate_recovery : int
        After this many observations in a row were left out by the gate, the next ones are
        taken without it until one falls inside: a filter that has lost lock (its own error
        beyond its covariance) takes the map again instead of gating it for good. 0
        (default) never.
    max_landmarks : int
        Upper bound on the map size; a new landmark beyond it is rejected (``map_full``).
        Memory: 49 bytes per particle per landmark slot (twice that while resampling).
    error_model_window : int
        Landmarks the error model keeps jointly with the pose (``error_model``): beyond,
        the least recently observed keep their own covariance and their correlation with
        the pose only, so that memory and cost stay bounded
        (:mod:`fastslam_robot.core.error_model`, "Big maps"; docs/big_maps.md). Default
        1024, the default ``max_landmarks``: a map within it is the exact dense model.
    max_landmark_id : int
        Largest accepted landmark id (``landmark_id_out_of_range``); default 65535, the
        landmark broker's bound.
    max_observation_range_m : float
        Observations farther than this [m] are rejected (``observation_out_of_range``).
        Default 10.0, 2.5 times the report's 4 m sensor range.
    max_step_distance_m : float
        Bound on ``|d|`` [m] of one control (``control_out_of_range``).
    max_step_rotation_rad : float
        Bound on ``|dth|`` [rad] of one control (``control_out_of_range``).
    """

    num_particles: int = 100
    proposal: str = 'fastslam1'
    reported_covariance: str = 'error_model'
    motion_noise: tuple = ((0.01, 0.0), (0.0, 0.0003))
    motion_noise_per_m: tuple = (0.0, 0.0)
    motion_noise_per_rad: tuple = (0.0, 0.0)
    observation_noise: tuple = ((0.01, 0.0), (0.0, 0.01))
    new_landmark_weight: float = 1.0
    resampling: str = 'ess'
    ess_threshold: float = 0.5
    resampler: str = 'systematic'
    log_weights: bool = True
    joseph_form: bool = True
    external_estimate_mode: str = 'joint_correction'
    outlier_gate_probability: float = 0.0
    outlier_gate_recovery: int = 0
    fused_landmark_gate_probability: float = 0.0
    learn_noise: bool = False
    fused_map_correlation: str = 'independent'
    condition_on_fused: bool = False
    max_landmarks: int = 1024
    error_model_window: int = 1024
    max_landmark_id: int = 65535
    max_observation_range_m: float = 10.0
    max_step_distance_m: float = 1.0
    max_step_rotation_rad: float = math.pi

    @classmethod
    def from_node_parameters(cls, parameters):
        """The configuration the FastSLAM node builds from its parameters.

        Parameters
        ----------
        parameters : mapping of str to value
            Node parameters (``config/fastslam_robot.yaml``): the fields of the same name,
            ``motion_noise`` and ``observation_noise`` as row-major 4-lists, the
            ``motion_noise_per_*`` as 2-lists, and
            ``fusion_mode`` for ``external_estimate_mode``. Others are ignored; missing ones
            keep their defaults.

        Returns
        -------
        FastSlamConfig
            Not yet validated.
        """
        fields = {name: parameters[name] for name in NODE_PARAMETER_FIELDS if name in parameters}
        for name in ('motion_noise', 'observation_noise'):
            if name in parameters:
                fields[name] = tuple(map(tuple, np.reshape(parameters[name], (2, 2))))
        for name in ('motion_noise_per_m', 'motion_noise_per_rad'):
            if name in parameters:
                fields[name] = tuple(float(v) for v in parameters[name])
        if 'fusion_mode' in parameters:
            fields['external_estimate_mode'] = parameters['fusion_mode']
        return cls(**fields)

    @classmethod
    def as_in_report(cls, **overrides):
        """Configuration of the report's exact algorithm.

        FastSLAM 1.0 reporting the particles' moments, resampling every step,
        multinomial resampler, linear weights, ``(I-KH) S`` covariance update, external
        estimates replacing the particles' own, no outlier gate, a constant ``R``.

        Parameters
        ----------
        **overrides
            Other fields to set, e.g. ``num_particles``, ``motion_noise``.

        Returns
        -------
        FastSlamConfig
        """
        return cls(**dict(REPORT_ALGORITHM, **overrides))

    def validate(self):
        """Check every field.

        Returns
        -------
        FastSlamConfig
            ``self``, so that ``FastSlamConfig(...).validate()`` can be chained.

        Raises
        ------
        ConfigError
            Naming the first invalid field.
        """
        _require_int(self, 'num_particles', 1)
        _require_int(self, 'max_landmarks', 1)
        _require_int(self, 'error_model_window', 1)
        _require_int(self, 'max_landmark_id', 0)
        for name, positive_definite in (('motion_noise', False), ('observation_noise', True)):
            matrix = np.asarray(getattr(self, name), dtype=float)
            if matrix.shape != (2, 2):
                raise ConfigError(name, f'must be 2x2, got shape {matrix.shape}')
            problem = covariance_problem(matrix, positive_definite)
            if problem is not None:
                raise ConfigError(name, problem)
        for name in ('motion_noise_per_m', 'motion_noise_per_rad'):
            terms = np.asarray(getattr(self, name), dtype=float)
            if terms.shape != (2,) or not (np.isfinite(terms).all() and (terms >= 0.0).all()):
                raise ConfigError(name, f'must be two finite variances >= 0, got '
                                        f'{getattr(self, name)!r}')
        _require_int(self, 'outlier_gate_recovery', 0)
        _require_positive(self, 'new_landmark_weight')
        _require_choice(self, 'resampling', RESAMPLING_POLICIES)
        _require_choice(self, 'resampler', RESAMPLERS)
        _require_choice(self, 'external_estimate_mode', EXTERNAL_ESTIMATE_MODES)
        _require_choice(self, 'proposal', PROPOSALS)
        _require_choice(self, 'reported_covariance', REPORTED_COVARIANCES)
        _require_choice(self, 'fused_map_correlation', FUSED_MAP_CORRELATIONS)
        if (self.external_estimate_mode == 'joint_correction'
                and self.reported_covariance != 'error_model'):
            raise ConfigError('external_estimate_mode',
                              "'joint_correction' needs reported_covariance='error_model'")
        for name in ('outlier_gate_probability', 'fused_landmark_gate_probability'):
            gate = getattr(self, name)
            if not (isinstance(gate, (int, float, np.integer, np.floating))
                    and 0.0 <= gate < 1.0):
                raise ConfigError(name, f'must be in [0, 1), got {gate!r}')
        if not 0.0 < self.ess_threshold <= 1.0:
            raise ConfigError('ess_threshold', f'must be in (0, 1], got {self.ess_threshold}')
        for name in ('max_observation_range_m', 'max_step_distance_m', 'max_step_rotation_rad'):
            _require_positive(self, name)
        for name in ('log_weights', 'joseph_form', 'condition_on_fused', 'learn_noise'):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ConfigError(name, 'must be a bool')
        return self


def _require_int(config, name, minimum):
    value = getattr(config, name)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ConfigError(name, f'must be an integer, got {value!r}')
    if value < minimum:
        raise ConfigError(name, f'must be >= {minimum}, got {value}')


def _require_positive(config, name):
    value = getattr(config, name)
    if not (isinstance(value, (int, float, np.integer, np.floating))
            and math.isfinite(value) and value > 0):
        raise ConfigError(name, f'must be a finite number > 0, got {value!r}')


def _require_choice(config, name, choices):
    value = getattr(config, name)
    if value not in choices:
        raise ConfigError(name, f'must be one of {choices}, got {value!r}')
