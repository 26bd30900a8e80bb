"""Alignment of robot frames from shared landmarks: which rigid motion maps one map onto another.

A robot whose start pose is unknown maps in its own frame (origin at its own start). The
broker finds that frame in the fleet frame from the landmarks both have mapped: the
transform ``T = (theta, tx, ty)`` with ``fleet = R(theta) robot + t``, estimated, with its
covariance, from the two sides' estimates of the shared landmarks, and accepted only when
the data determine it and would expose a forged landmark. (Zhou and Roumeliotis, 2006,
merge two robots' maps through the transform between their frames, measured when the
robots meet; here the landmarks both have mapped give it.)

The fit (:func:`fit_transform`)
-------------------------------
Robot-frame estimates ``a_i`` (covariance ``A_i``) and fleet-frame estimates ``b_i``
(``B_i``) of landmarks ``i = 1..n``, with independent Gaussian errors about true positions
``x_i`` (robot frame) and ``R x_i + t`` (fleet frame). Eliminating the ``x_i`` from the
maximum-likelihood problem (errors in both sides) leaves the weighted least-squares cost

    J(T) = sum_i r_i^T S_i^-1 r_i,  r_i = b_i - R a_i - t,  S_i = R A_i R^T + B_i,

whose minimum is chi-square distributed with ``2 n - 3`` degrees of freedom when the
covariances are honest (to first order). The start is closed form: the weighted Procrustes
solution (Horn, 1987; Umeyama, 1991, without scale) with the rotation-invariant scalar weights
``w_i = 2 / tr(S_i)``, exact when every covariance is isotropic. From there Gauss-Newton steps
``T += Lambda^-1 sum_i G_i^T S_i^-1 r_i`` with ``Lambda = sum_i G_i^T S_i^-1 G_i``,
``G_i = [R' x_i, I]`` (``R' = dR/dtheta``) and ``x_i = a_i + A_i R^T S_i^-1 r_i``, the
maximum-likelihood true position given ``T``, each step halved until ``J`` decreases. This is
Gauss-Newton on the full problem over ``(T, x_1..x_n)`` with the ``x_i`` eliminated: its fixed
point is the exact minimum of ``J`` (including how ``S_i`` turns with ``theta``), and
``Lambda^-1`` at the minimum is the transform's covariance, the marginal of the full
Gauss-Newton information. The test suite checks both against that full problem written
densely (``test_broker_alignment.py``).

Acceptance
----------
A fit is accepted when all of these hold, checked in this order; each failure is the
result's ``reason``:

========================== =================================================================
reason                     refused when
========================== =================================================================
``too_few_shared``         fewer than ``min_shared_landmarks`` (default 3) shared landmarks
``fit_not_converged``      Gauss-Newton did not converge within ``max_iterations``
``rotation_undetermined``  the rotation's standard deviation ``sqrt(Sigma_T[0, 0])`` exceeds
                           ``max_rotation_std_rad`` (default 0.05 rad): landmarks within a
                           small radius of each other, or coinciding
``outlier_undetectable``   one landmark could move the transform by more than
                           ``max_outlier_shift`` (default 8) of its standard deviations and
                           still pass the per-landmark test below (Baarda's external
                           reliability, :attr:`AlignmentResult.undetected_outlier_shift`): the
                           transform rests on too few landmarks for a forged one to be caught
``residuals_inconsistent`` ``J`` exceeds the chi-square quantile of ``2 n - 3`` degrees of
                           freedom at ``residual_probability`` (default 0.999): the two maps do
                           not agree up to a rigid motion (a mirrored or another map,
                           overconfident covariances)
``landmark_inconsistent``  a landmark's own residual statistic ``r_i^T Q_i^-1 r_i``, with
                           ``Q_i = S_i - G_i Lambda^-1 G_i^T`` the covariance of its fitted
                           residual, exceeds the chi-square quantile of 2 degrees of freedom at
                           ``1 - (1 - residual_probability) / n`` (Bonferroni over the ``n``
                           landmarks): one landmark disagrees with what the others predict
                           (moved, forged, mismatched). A single outlier is found by this test
                           at a fraction of the offset the global one needs (Baarda's data
                           snooping)
``collinear``              the mirror image of the robot's landmarks also passes the test of
                           ``J``: the landmarks lie so close to a line, for their noise, that
                           the data cannot tell the map from its reflection, and a mirrored or
                           forged map could not be caught
========================== =================================================================

Frames and uncertainty
----------------------
:func:`transform_estimates`: ``m_f = R m + t``, ``P_f = R P R^T + J Sigma_T J^T`` with
``J = [R' m, I]`` (2x3), for estimates independent of ``T``; :func:`inverse_transform_estimates`
back, ``m = R^T (m_f - t)``, ``P = R^T P_f R + K Sigma_T K^T`` with ``K = [R'^T (m_f - t),
-R^T]``. The landmarks ``T`` was fitted on are not independent of it:
:meth:`AlignmentResult.to_fleet_frame` gives them the first-order covariance that includes
that correlation; the correlation this leaves between a robot's transformed estimate and the
fleet's estimate of the same landmark is left to covariance intersection (docs/fusion.md,
section "Alignment", with the NEES that checks it).

Over time (:class:`AlignmentTracker`)
-------------------------------------
Per robot: waiting (too few shared landmarks), aligned (since a step; refitted at every
update from the current estimates) or rejected (why); any refusal drops the transform,
which is then found again from scratch. The fleet robot defines the fleet frame; a robot
aligns to the fleet map: the fleet robot's estimates and those of robots aligned before it,
transformed into the fleet frame.

References
----------
B. K. P. Horn, "Closed-form solution of absolute orientation using unit quaternions",
J. Opt. Soc. Am. A 4(4), 1987. S. Umeyama, "Least-squares estimation of transformation
parameters between two point patterns", IEEE TPAMI 13(4), 1991. X. S. Zhou and
S. I. Roumeliotis, "Multi-robot SLAM with unknown initial correspondence: the robot
rendezvous case", IEEE/RSJ IROS 2006. W. Baarda, "A testing procedure for use in geodetic
networks", Netherlands Geodetic Commission, 1968 (data snooping, reliability). S. J. Julier
and J. K. Uhlmann, "A non-divergent estimation algorithm in the presence of unknown
correlations", ACC 1997.
"""
import dataclasses
import functools
import math
import numbers

import numpy as np
from fastslam_util.rules import inverse_symmetric_2x2, symmetrised, wrap_angle

from .fusion import fuse_covariance_intersection
from .validation import InvalidConfigError

ALIGNMENT_REASONS = ('too_few_shared', 'fit_not_converged', 'rotation_undetermined',
                     'outlier_undetectable', 'residuals_inconsistent', 'landmark_inconsistent',
                     'collinear')
ALIGNMENT_STATUSES = ('waiting', 'aligned', 'rejected')
CORRELATIONS = ('independent', 'unknown')

# Gauss-Newton stops when a step moves every transformed landmark by less than this
# fraction of (1 m + the largest coordinate), about 5000 times the rounding of a coordinate.
STEP_TOLERANCE = 1e-12
# A step is halved until the cost decreases; a cost within this relative rounding of the
# previous one counts as not increased (near the minimum both are equal to rounding).
COST_RTOL = 1e-12
MAX_HALVINGS = 30
# The mirrored fit only has its cost compared with a bound: it stops when a step lowers the
# cost by less than this fraction.
MIRROR_COST_RTOL = 1e-6

_PERPENDICULAR = np.array([[0.0, -1.0], [1.0, 0.0]])  # R' = dR/dtheta = R @ _PERPENDICULAR
_MIRROR = np.diag([1.0, -1.0])


@dataclasses.dataclass(frozen=True)
class AlignmentConfig:
    """When a transform fitted from shared landmarks is accepted (module docstring).

    Attributes
    ----------
    min_shared_landmarks : int
        Fewest shared landmarks fitted, >= 3 (two determine a transform but leave one
        residual degree of freedom, and are collinear). Default 3.
    max_rotation_std_rad : float
        Largest accepted standard deviation of the rotation [rad]. Default 0.05 (2.9 deg):
        the transform's uncertainty enters the fused covariances linearised, and its
        second-order term (``theta^2 / 2`` of the first) stays below 3 % at one standard
        deviation.
    residual_probability : float
        Probability of the chi-square bound on the residual cost ``J``, in (0, 1). Default
        0.999: a correct alignment with honest covariances is refused at one test in a
        thousand, and a landmark moved by 10 standard deviations of its residual is
        caught.
    max_outlier_shift : float
        Largest accepted :attr:`AlignmentResult.undetected_outlier_shift`, in standard
        deviations of the transform, > 0. Default 8.0: on random fields it accepts 6 % of
        the fits over 3 landmarks (one of which could move the transform by a median 17
        standard deviations unnoticed), 23 % over 4 and 90 % over 8 (docs/fusion.md);
        ``math.inf`` turns the check off.
    max_iterations : int
        Gauss-Newton iterations before the fit is refused as not converged, >= 1.
        Default 50 (a few suffice from the closed-form start).
    correlation : {'independent', 'unknown'}
        What an accepted result's ``covariance`` and ``fitted_covariances`` assume of the
        errors of different landmarks. ``'independent'`` (default): ``Lambda^-1``, exact
        when they are independent. ``'unknown'``: a bound that holds whatever their
        correlation (a robot's landmarks share its path's errors; landmarks placed by
        one aligned robot share its transform's), :func:`unknown_correlation_bound` of the
        landmarks' contributions. The acceptance tests use ``Lambda^-1`` either way.
    """

    min_shared_landmarks: int = 3
    max_rotation_std_rad: float = 0.05
    residual_probability: float = 0.999
    max_outlier_shift: float = 8.0
    max_iterations: int = 50
    correlation: str = 'independent'

    def validate(self):
        """Check every field.

        Returns
        -------
        AlignmentConfig
            ``self``, so that ``AlignmentConfig(...).validate()`` can be chained.

        Raises
        ------
        InvalidConfigError
            A ``ValueError`` naming the first invalid field.
        """
        if not (_is_integer(self.min_shared_landmarks) and self.min_shared_landmarks >= 3):
            raise InvalidConfigError('min_shared_landmarks',
                                     f'{self.min_shared_landmarks!r} is not an integer >= 3')
        if not (_is_real(self.max_rotation_std_rad)
                and 0.0 < self.max_rotation_std_rad < math.inf):
            raise InvalidConfigError('max_rotation_std_rad',
                                     f'{self.max_rotation_std_rad!r} is not finite and > 0')
        if not (_is_real(self.residual_probability) and 0.0 < self.residual_probability < 1.0):
            raise InvalidConfigError('residual_probability',
                                     f'{self.residual_probability!r} is not in (0, 1)')
        if not (_is_real(self.max_outlier_shift) and 0.0 < self.max_outlier_shift):
            raise InvalidConfigError('max_outlier_shift',
                                     f'{self.max_outlier_shift!r} is not > 0')
        if not (_is_integer(self.max_iterations) and self.max_iterations >= 1):
            raise InvalidConfigError('max_iterations',
                                     f'{self.max_iterations!r} is not an integer >= 1')
        if self.correlation not in CORRELATIONS:
            raise InvalidConfigError('correlation',
                                     f'{self.correlation!r} is not one of {CORRELATIONS}')
        return self


@dataclasses.dataclass(frozen=True, eq=False)
class AlignmentResult:
    """Outcome of :func:`fit_transform`.

    Attributes
    ----------
    reason : str or None
        None when accepted, else the first failing reason of the module docstring.
    detail : str
        Human-readable account of the decision (figures and bounds), for logs.
    landmark_ids : numpy.ndarray of int, shape (n,)
        The shared landmarks, in increasing order.
    transform : numpy.ndarray, shape (3,), or None
        ``(theta [rad] in [-pi, pi), tx [m], ty [m])``, ``fleet = R(theta) robot + t``; the
        last iterate when refused after a fit, None when too few landmarks were shared.
    covariance : numpy.ndarray, shape (3, 3), or None
        Covariance of ``transform`` [rad^2, rad m, m^2], ``Lambda^-1``; None when not
        fitted or the information is singular (coinciding landmarks).
    chi_square : float
        Residual cost ``J`` at ``transform`` (NaN when not fitted).
    dof : int
        Its degrees of freedom, ``2 n - 3`` (0 when not fitted).
    chi_square_bound : float
        Its chi-square quantile at ``residual_probability`` (NaN when not fitted).
    mirrored_chi_square : float
        ``J`` of the fit of the mirrored robot landmarks (NaN when not computed: refused
        before the collinearity check).
    iterations : int
        Gauss-Newton iterations of the fit.
    landmark_chi_squares : numpy.ndarray, shape (n,), or None
        Each landmark's residual statistic ``r_i^T Q_i^-1 r_i`` (module docstring); None when
        refused before that test.
    landmark_chi_square_bound : float
        Its bound (NaN when not tested).
    undetected_outlier_shift : float
        The largest shift ``sqrt(dT^T Sigma_T^-1 dT)`` of the transform, in its standard
        deviations, that one landmark's offset could cause and still pass the per-landmark
        test, to first order: ``sqrt(bound * max_i h_i / (1 - h_i))`` with ``h_i`` the
        landmark's largest leverage (Baarda's external reliability); NaN when not tested.
    robot_means : numpy.ndarray, shape (n, 2), or None
        The robot-frame means of ``landmark_ids`` that were fitted [m].
    fitted_means, fitted_covariances : numpy.ndarray, shapes (n, 2), (n, 2, 2), or None
        Those estimates in the fleet frame [m, m^2], the covariance including the
        correlation between ``transform`` and the estimate it was fitted on (docs/fusion.md,
        "Alignment"); None when ``covariance`` is.
    """

    reason: str | None
    detail: str
    landmark_ids: np.ndarray
    transform: np.ndarray | None = None
    covariance: np.ndarray | None = None
    chi_square: float = math.nan
    dof: int = 0
    chi_square_bound: float = math.nan
    mirrored_chi_square: float = math.nan
    iterations: int = 0
    landmark_chi_squares: np.ndarray | None = None
    landmark_chi_square_bound: float = math.nan
    undetected_outlier_shift: float = math.nan
    robot_means: np.ndarray | None = None
    fitted_means: np.ndarray | None = None
    fitted_covariances: np.ndarray | None = None

    @property
    def accepted(self):
        """bool: the transform is well determined and consistent (``reason is None``)."""
        return self.reason is None

    @property
    def shared_count(self):
        """int: number of shared landmarks."""
        return len(self.landmark_ids)

    @property
    def rotation_std_rad(self):
        """float: standard deviation of the rotation [rad]; infinite when undetermined."""
        if self.covariance is None:
            return math.inf
        return math.sqrt(self.covariance[0, 0])

    def to_fleet_frame(self, landmark_ids, means, covariances):
        """A robot's estimates in the fleet frame, with the transform's uncertainty.

        Fitted landmarks get :attr:`fitted_means` and :attr:`fitted_covariances` (so pass
        the estimates that were fitted); the others :func:`transform_estimates`.

        Parameters
        ----------
        landmark_ids : array_like of int, shape (K,)
            Landmark ids, each once.
        means : array_like, shape (K, 2)
            Robot-frame means [m].
        covariances : array_like, shape (K, 2, 2)
            Their covariances [m^2].

        Returns
        -------
        means : numpy.ndarray, shape (K, 2)
            Fleet-frame means [m].
        covariances : numpy.ndarray, shape (K, 2, 2)
            Their covariances [m^2].

        Raises
        ------
        ValueError
            If there is no transform with a covariance, shapes disagree, or a fitted
            landmark's mean is not the one fitted.
        """
        self._require_transform()
        landmark_ids, means, covariances = _as_estimates(landmark_ids, means, covariances,
                                                         'robot')
        fleet_means, fleet_covariances = transform_estimates(self.transform, self.covariance,
                                                             means, covariances)
        _, fitted, given = np.intersect1d(self.landmark_ids, landmark_ids, assume_unique=True,
                                          return_indices=True)
        if not np.array_equal(means[given], self.robot_means[fitted]):
            raise ValueError('fitted landmarks given with means other than those fitted')
        fleet_means[given] = self.fitted_means[fitted]
        fleet_covariances[given] = self.fitted_covariances[fitted]
        return fleet_means, fleet_covariances

    def to_robot_frame(self, means, covariances):
        """Fleet-frame estimates (e.g. fused) in the robot's frame.

        :func:`inverse_transform_estimates` with this transform and its covariance.

        Parameters
        ----------
        means : array_like, shape (K, 2)
            Fleet-frame means [m].
        covariances : array_like, shape (K, 2, 2)
            Their covariances [m^2].

        Returns
        -------
        means : numpy.ndarray, shape (K, 2)
            Robot-frame means [m].
        covariances : numpy.ndarray, shape (K, 2, 2)
            Their covariances [m^2], the transform's uncertainty added.

        Raises
        ------
        ValueError
            If there is no transform with a covariance, or shapes disagree.
        """
        self._require_transform()
        return inverse_transform_estimates(self.transform, self.covariance, means, covariances)

    def _require_transform(self):
        if self.covariance is None:
            raise ValueError(f'no transform with a covariance ({self.reason})')


def fit_transform(robot_ids, robot_means, robot_covariances, fleet_ids, fleet_means,
                  fleet_covariances, config=AlignmentConfig()):
    """Fit and test the transform that maps a robot's landmarks onto the fleet's.

    Parameters
    ----------
    robot_ids : array_like of int, shape (K,)
        Landmark ids of the robot's estimates, each once.
    robot_means : array_like, shape (K, 2)
        Their means in the robot's frame [m].
    robot_covariances : array_like, shape (K, 2, 2)
        Their covariances [m^2], valid (:mod:`fastslam_util.rules`).
    fleet_ids, fleet_means, fleet_covariances : array_like, shapes (L,), (L, 2), (L, 2, 2)
        The same for the estimates in the fleet frame (or another robot's).
    config : AlignmentConfig
        Acceptance rules; validated.

    Returns
    -------
    AlignmentResult
        The fit over the landmarks in both sets and whether it is accepted.

    Raises
    ------
    InvalidConfigError
        If ``config`` is invalid.
    ValueError
        If shapes disagree or an id repeats within one set (programming errors).
    """
    config.validate()
    robot_ids, robot_means, robot_covariances = _as_estimates(
        robot_ids, robot_means, robot_covariances, 'robot')
    fleet_ids, fleet_means, fleet_covariances = _as_estimates(
        fleet_ids, fleet_means, fleet_covariances, 'fleet')
    shared, robot_index, fleet_index = np.intersect1d(robot_ids, fleet_ids, assume_unique=True,
                                                      return_indices=True)
    count = len(shared)
    if count < config.min_shared_landmarks:
        return AlignmentResult('too_few_shared', f'{count} shared landmarks, need '
                               f'{config.min_shared_landmarks}', shared)
    a, a_cov = robot_means[robot_index], robot_covariances[robot_index]
    b, b_cov = fleet_means[fleet_index], fleet_covariances[fleet_index]
    dof = 2 * count - 3
    bound = chi_square_quantile(dof, config.residual_probability)
    fit = _gauss_newton(a, a_cov, b, b_cov, config.max_iterations)
    figures = dict(landmark_ids=shared, transform=fit.transform, covariance=fit.covariance,
                   chi_square=fit.point.cost, dof=dof, chi_square_bound=bound,
                   iterations=fit.iterations, robot_means=a)
    if fit.covariance is not None:
        figures['fitted_means'] = a @ fit.point.rotation.T + fit.transform[1:]
        figures['fitted_covariances'] = _fitted_covariances(fit, a_cov, b_cov)
    if not fit.converged:
        return AlignmentResult('fit_not_converged', f'no convergence in {fit.iterations} '
                               'Gauss-Newton iterations', **figures)
    rotation_std = math.inf if fit.covariance is None else math.sqrt(fit.covariance[0, 0])
    if not rotation_std <= config.max_rotation_std_rad:
        return AlignmentResult(
            'rotation_undetermined', f'rotation standard deviation {rotation_std:.3g} rad > '
            f'{config.max_rotation_std_rad:.3g} rad over {count} landmarks', **figures)
    landmark_bound = -2.0 * math.log((1.0 - config.residual_probability) / count)
    leverage = _largest_leverages(fit)
    with np.errstate(divide='ignore'):  # a leverage of 1: the transform rests on one landmark
        shift = math.sqrt(landmark_bound * (leverage / (1.0 - leverage)).max())
    figures.update(landmark_chi_square_bound=landmark_bound, undetected_outlier_shift=shift)
    if not shift <= config.max_outlier_shift:
        return AlignmentResult(
            'outlier_undetectable', f'one landmark could move the transform by {shift:.3g} > '
            f'{config.max_outlier_shift:.3g} standard deviations unnoticed', **figures)
    if not fit.point.cost <= bound:
        return AlignmentResult(
            'residuals_inconsistent', f'chi-square {fit.point.cost:.4g} > {bound:.4g} '
            f'({dof} dof, p = {config.residual_probability})', **figures)
    statistics = _landmark_chi_squares(fit)
    figures['landmark_chi_squares'] = statistics
    worst = int(np.argmax(statistics))
    if not statistics[worst] <= landmark_bound:
        return AlignmentResult(
            'landmark_inconsistent', f'landmark {shared[worst]}: chi-square '
            f'{statistics[worst]:.4g} > {landmark_bound:.4g} (2 dof, p = 1 - '
            f'{1.0 - config.residual_probability:.3g} / {count})', **figures)
    mirrored = _gauss_newton(a @ _MIRROR, _MIRROR @ a_cov @ _MIRROR, b, b_cov,
                             config.max_iterations, MIRROR_COST_RTOL).point.cost
    figures['mirrored_chi_square'] = mirrored
    if mirrored <= bound:
        return AlignmentResult(
            'collinear', f'the mirrored landmarks fit too: chi-square {mirrored:.4g} <= '
            f'{bound:.4g} ({dof} dof)', **figures)
    if config.correlation == 'unknown':
        figures.update(_unknown_correlation_figures(fit, a_cov))
    return AlignmentResult(None, f'chi-square {fit.point.cost:.4g} <= {bound:.4g} ({dof} dof), '
                           f'mirrored {mirrored:.4g}, rotation standard deviation '
                           f'{rotation_std:.3g} rad', **figures)


def _fitted_covariances(fit, a_cov, b_cov):
    """First-order error covariances of ``R a_i + t`` for the fitted landmarks (n, 2, 2).

    With ``dT = Sigma sum_j G_j^T W_j (e_b_j - R e_a_j)`` (``W = S^-1``) the error of
    ``R a_i + t`` is ``R e_a_i + G_i dT``; with ``K_i = G_i Sigma G_i^T W_i`` its covariance
    is the sum of three positive semidefinite parts,
    ``(I - K_i) R A_i R^T (I - K_i)^T + K_i B_i K_i^T + G_i Sigma (Lambda - G_i^T W_i G_i)
    Sigma G_i^T``: landmark ``i``'s own errors, and the other landmarks' through ``dT``.
    """
    point, covariance = fit.point, fit.covariance
    jacobians, weights = point.jacobians, point.weights
    spread = jacobians @ covariance @ np.swapaxes(jacobians, 1, 2)  # G Sigma G^T
    gains = spread @ weights  # K_i
    own = np.eye(2) - gains
    rotated = point.rotation @ a_cov @ point.rotation.T
    others = point.information - np.swapaxes(jacobians, 1, 2) @ weights @ jacobians
    through_transform = (jacobians @ covariance @ others @ covariance
                         @ np.swapaxes(jacobians, 1, 2))
    return symmetrised(own @ rotated @ np.swapaxes(own, 1, 2)
                       + gains @ b_cov @ np.swapaxes(gains, 1, 2) + through_transform)


def unknown_correlation_bound(parts, metric=None):
    """A covariance of a sum of zero-mean terms that holds whatever their correlation.

    ``Cov(sum_k x_k) <= sum_k P_k / w_k`` for any weights on the simplex (the covariance
    intersection inequality, Julier and Uhlmann 1997); the weights ``w_k`` proportional to
    ``sqrt(tr(M P_k))`` make it exact for fully correlated scalar terms.

    Parameters
    ----------
    parts : numpy.ndarray, shape (n, d, d)
        The terms' covariances ``P_k``.
    metric : numpy.ndarray, shape (d, d), optional
        ``M``, which makes the traces of unlike units comparable (default the identity).

    Returns
    -------
    numpy.ndarray, shape (d, d)
        The bound, symmetrised.
    """
    sizes = np.sqrt(np.maximum(np.trace(parts if metric is None else metric @ parts,
                                        axis1=-2, axis2=-1), 0.0))
    used = sizes > 0.0
    weights = sizes[used] / sizes[used].sum()
    return symmetrised(np.einsum('n,nij->ij', 1.0 / weights, parts[used]))


def _unknown_correlation_figures(fit, a_cov):
    """``covariance`` and ``fitted_covariances`` bounds for landmarks of unknown correlation.

    To first order ``dT = sum_i L_i r_i`` with ``L_i = Sigma G_i^T S_i^-1``, each term of
    covariance ``L_i S_i L_i^T``, bounded whatever their correlation (weights by their
    whitened size, ``tr(Lambda L_i S_i L_i^T)``, the landmark's leverage); a fitted
    landmark's ``R a_i + t`` has the error ``R e_a_i + G_i dT``, bounded alike.
    """
    point, covariance = fit.point, fit.covariance
    gains = covariance @ np.swapaxes(point.jacobians, 1, 2) @ point.weights  # L_i (n, 3, 2)
    parts = gains @ point.combined @ np.swapaxes(gains, 1, 2)
    bound = unknown_correlation_bound(parts, point.information)
    rotated = point.rotation @ a_cov @ point.rotation.T
    through = point.jacobians @ bound @ np.swapaxes(point.jacobians, 1, 2)
    fitted = np.array([unknown_correlation_bound(np.array(pair))
                       for pair in zip(rotated, through)])
    return dict(covariance=bound, fitted_covariances=fitted)


def _spread(fit):
    """``G_i Sigma G_i^T`` (n, 2, 2): the part of ``S_i`` the transform absorbs."""
    jacobians = fit.point.jacobians
    return jacobians @ fit.covariance @ np.swapaxes(jacobians, 1, 2)


def _largest_leverages(fit):
    """Largest eigenvalue ``h_i`` of each landmark's leverage ``G_i Sigma G_i^T S_i^-1`` (n,).

    The eigenvalues are those of a symmetric matrix in [0, 1]; 1 where the transform rests
    on the landmark alone (the others do not fix it).
    """
    leverage = _spread(fit) @ fit.point.weights
    half_trace = 0.5 * np.trace(leverage, axis1=1, axis2=2)
    discriminant = np.maximum(half_trace ** 2 - np.linalg.det(leverage), 0.0)
    return np.minimum(half_trace + np.sqrt(discriminant), 1.0)


def _landmark_chi_squares(fit):
    """``r_i^T Q_i^-1 r_i`` (n,), ``Q_i = S_i - G_i Sigma G_i^T`` the covariance of ``r_i``.

    ``Q_i`` is positive definite when the leverages are below 1 (checked before).
    """
    residuals = fit.point.residuals
    return np.einsum('ni,nij,nj->n', residuals,
                     inverse_symmetric_2x2(fit.point.combined - _spread(fit)), residuals)


@dataclasses.dataclass(frozen=True)
class _Point:
    """The fit's quantities at one transform (:func:`_linearised`)."""

    rotation: np.ndarray  # R (2, 2)
    cost: float  # J
    information: np.ndarray  # Lambda (3, 3)
    gradient: np.ndarray  # sum G^T S^-1 r (3,)
    jacobians: np.ndarray  # G_i (n, 2, 3)
    residuals: np.ndarray  # r_i (n, 2)
    combined: np.ndarray  # S_i (n, 2, 2)
    weights: np.ndarray  # S_i^-1 (n, 2, 2)


@dataclasses.dataclass(frozen=True)
class _Fit:
    transform: np.ndarray
    covariance: np.ndarray | None  # Lambda^-1 at transform, None when not positive definite
    point: _Point  # at transform
    iterations: int
    converged: bool


def _gauss_newton(a, a_cov, b, b_cov, max_iterations, cost_rtol=None):
    """Minimise ``J(T)`` from the weighted Procrustes start (module docstring).

    Converged when a step moves no landmark by more than ``STEP_TOLERANCE`` (relative), or,
    if ``cost_rtol`` is given (where only ``J`` matters), lowers ``J`` by at most
    ``cost_rtol`` times its new value.
    """
    transform = procrustes_transform(a, b, 2.0 / (np.trace(a_cov, axis1=1, axis2=2)
                                                  + np.trace(b_cov, axis1=1, axis2=2)))
    scale = 1.0 + max(np.abs(a).max(), np.abs(b).max())
    reach = np.linalg.norm(a, axis=1).max()  # farthest landmark from the rotation's centre
    point = _linearised(transform, a, a_cov, b, b_cov)
    for iteration in range(1, max_iterations + 1):
        try:
            full_step = np.linalg.solve(point.information, point.gradient)
        except np.linalg.LinAlgError:  # coinciding landmarks: the rotation is undetermined
            return _Fit(transform, None, point, iteration, True)
        converged = (abs(full_step[0]) * reach + np.hypot(full_step[1], full_step[2])
                     <= STEP_TOLERANCE * scale)
        step = full_step
        for _ in range(MAX_HALVINGS):
            candidate = _moved(transform, step)
            if _cost(candidate, a, a_cov, b, b_cov) <= point.cost * (1.0 + COST_RTOL):
                break
            step = 0.5 * step
        else:  # no decrease along a descent direction: stationary to rounding
            return _Fit(transform, _covariance(point.information), point, iteration, True)
        transform, previous_cost = candidate, point.cost
        point = _linearised(transform, a, a_cov, b, b_cov)
        if converged or (cost_rtol is not None
                         and previous_cost - point.cost <= cost_rtol * point.cost):
            return _Fit(transform, _covariance(point.information), point, iteration, True)
    return _Fit(transform, _covariance(point.information), point, max_iterations, False)


def _moved(transform, step):
    moved = transform + step
    moved[0] = wrap_angle(moved[0])
    return moved


def _covariance(information):
    """``Lambda^-1``, or None when ``Lambda`` is not positive definite."""
    try:
        np.linalg.cholesky(information)
    except np.linalg.LinAlgError:
        return None
    return symmetrised(np.linalg.inv(information))


def _residuals(transform, a, a_cov, b, b_cov):
    """``R``, residuals ``r`` (n, 2), ``S`` and ``S^-1`` (n, 2, 2) at ``transform``."""
    rotation = rotation_matrix(transform[0])
    residuals = b - a @ rotation.T - transform[1:]
    combined = rotation @ a_cov @ rotation.T + b_cov  # S_i
    return rotation, residuals, combined, inverse_symmetric_2x2(combined)


def _cost(transform, a, a_cov, b, b_cov):
    _, residuals, _, weights = _residuals(transform, a, a_cov, b, b_cov)
    return float(np.einsum('ni,nij,nj->', residuals, weights, residuals))


def _linearised(transform, a, a_cov, b, b_cov):
    """The fit's :class:`_Point` at ``transform``."""
    rotation, residuals, combined, weights = _residuals(transform, a, a_cov, b, b_cov)
    whitened = np.einsum('nij,nj->ni', weights, residuals)  # S^-1 r
    true_positions = a + np.einsum('nij,nj->ni', a_cov @ rotation.T, whitened)  # x_i
    jacobians = _jacobians(true_positions @ (rotation @ _PERPENDICULAR).T, np.eye(2))  # G_i
    information = np.einsum('nia,nij,njb->ab', jacobians, weights, jacobians)
    return _Point(rotation=rotation, cost=float(np.einsum('ni,ni->', residuals, whitened)),
                  information=symmetrised(information),
                  gradient=np.einsum('nia,ni->a', jacobians, whitened),
                  jacobians=jacobians, residuals=residuals, combined=combined,
                  weights=weights)


def procrustes_transform(robot_points, fleet_points, weights):
    """Closed-form rigid transform minimising ``sum w_i |b_i - R a_i - t|^2``.

    The weighted Procrustes (Horn, 1987; Umeyama, 1991, without scale) solution in 2-D:
    ``theta = atan2(sum w (a' x b'), sum w (a' . b'))`` over the points about their
    weighted centroids, ``t = b_bar - R a_bar``.

    Parameters
    ----------
    robot_points, fleet_points : numpy.ndarray, shape (n, 2)
        Corresponding points ``a_i`` and ``b_i`` [m].
    weights : numpy.ndarray, shape (n,)
        Positive weights [any unit].

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``(theta [rad] in [-pi, pi), tx [m], ty [m])``.
    """
    total = weights.sum()
    robot_centre = weights @ robot_points / total
    fleet_centre = weights @ fleet_points / total
    a, b = robot_points - robot_centre, fleet_points - fleet_centre
    cross = weights @ (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    dot = weights @ np.einsum('ni,ni->n', a, b)
    theta = wrap_angle(math.atan2(cross, dot))
    return np.concatenate([[theta], fleet_centre - rotation_matrix(theta) @ robot_centre])


def rotation_matrix(theta):
    """``R(theta) = [[cos, -sin], [sin, cos]]`` (2, 2) for an angle [rad]."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def transform_estimates(transform, transform_covariance, means, covariances):
    """Robot-frame estimates in the fleet frame, with the transform's uncertainty added.

    ``m_f = R m + t``, ``P_f = R P R^T + J Sigma_T J^T``, ``J = d(R m + t)/d(theta, tx, ty)
    = [R' m, I]`` (first order; ``T`` independent of the estimates, see docs/fusion.md).

    Parameters
    ----------
    transform : array_like, shape (3,)
        ``(theta [rad], tx [m], ty [m])`` of the robot's frame in the fleet frame.
    transform_covariance : array_like, shape (3, 3)
        Its covariance ``Sigma_T`` (zeros for an exact transform).
    means : array_like, shape (K, 2)
        Robot-frame means [m].
    covariances : array_like, shape (K, 2, 2)
        Their covariances [m^2].

    Returns
    -------
    means : numpy.ndarray, shape (K, 2)
        Fleet-frame means [m].
    covariances : numpy.ndarray, shape (K, 2, 2)
        Their covariances [m^2], symmetrised.
    """
    transform, transform_covariance, means, covariances = _as_transform_inputs(
        transform, transform_covariance, means, covariances)
    rotation = rotation_matrix(transform[0])
    jacobians = _jacobians(means @ (rotation @ _PERPENDICULAR).T, np.eye(2))
    return (means @ rotation.T + transform[1:],
            _propagated(rotation, covariances, jacobians, transform_covariance))


def inverse_transform_estimates(transform, transform_covariance, means, covariances):
    """Fleet-frame estimates in the robot's frame, with the transform's uncertainty added.

    ``m = R^T (m_f - t)``, ``P = R^T P_f R + K Sigma_T K^T``, ``K = d(R^T (m_f - t))/d(theta,
    tx, ty) = [R'^T (m_f - t), -R^T]`` (first order).

    Parameters
    ----------
    transform, transform_covariance
        As :func:`transform_estimates`: the robot's frame in the fleet frame.
    means : array_like, shape (K, 2)
        Fleet-frame means [m].
    covariances : array_like, shape (K, 2, 2)
        Their covariances [m^2].

    Returns
    -------
    means : numpy.ndarray, shape (K, 2)
        Robot-frame means [m].
    covariances : numpy.ndarray, shape (K, 2, 2)
        Their covariances [m^2], symmetrised.
    """
    transform, transform_covariance, means, covariances = _as_transform_inputs(
        transform, transform_covariance, means, covariances)
    rotation = rotation_matrix(transform[0])
    offsets = means - transform[1:]
    jacobians = _jacobians(offsets @ (rotation @ _PERPENDICULAR), -rotation.T)
    return offsets @ rotation, _propagated(rotation.T, covariances, jacobians,
                                           transform_covariance)


def transform_poses(transform, transform_covariance, poses, covariances):
    """Robot-frame poses in the fleet frame, with the transform's uncertainty added.

    ``p_f = R p + t``, ``theta_f = theta + theta_T``; ``P_f = F P F^T + J Sigma_T J^T`` with
    ``F = diag(R, 1)`` and ``J = [[R' p, I], [1, 0, 0]]`` (first order; ``T`` independent of
    the poses).

    Parameters
    ----------
    transform, transform_covariance
        As :func:`transform_estimates`: the robot's frame in the fleet frame.
    poses : array_like, shape (K, 3)
        Robot-frame poses ``(x [m], y [m], theta [rad])``.
    covariances : array_like, shape (K, 3, 3)
        Their covariances [m^2, m rad, rad^2].

    Returns
    -------
    poses : numpy.ndarray, shape (K, 3)
        Fleet-frame poses, headings wrapped to [-pi, pi).
    covariances : numpy.ndarray, shape (K, 3, 3)
        Their covariances, symmetrised.
    """
    transform, transform_covariance, poses, covariances = _as_transform_inputs(
        transform, transform_covariance, poses, covariances, dimension=3, name='poses')
    rotation = rotation_matrix(transform[0])
    pose_jacobian = np.eye(3)
    pose_jacobian[:2, :2] = rotation
    jacobians = np.zeros((len(poses), 3, 3))
    jacobians[:, :2] = _jacobians(poses[:, :2] @ (rotation @ _PERPENDICULAR).T, np.eye(2))
    jacobians[:, 2, 0] = 1.0
    moved = np.empty_like(poses)
    moved[:, :2] = poses[:, :2] @ rotation.T + transform[1:]
    moved[:, 2] = wrap_angle(poses[:, 2] + transform[0])
    return moved, _propagated(pose_jacobian, covariances, jacobians, transform_covariance)


def _jacobians(rotation_column, translation_block):
    """``(K, 2, 3)`` Jacobians ``[rotation_column_k, translation_block]``."""
    jacobians = np.empty((len(rotation_column), 2, 3))
    jacobians[:, :, 0] = rotation_column
    jacobians[:, :, 1:] = translation_block
    return jacobians


def _propagated(rotation, covariances, jacobians, transform_covariance):
    """``rotation P rotation^T + J Sigma_T J^T`` for each estimate, symmetrised."""
    return symmetrised(rotation @ covariances @ rotation.T
                       + jacobians @ transform_covariance @ np.swapaxes(jacobians, 1, 2))


@dataclasses.dataclass(frozen=True, eq=False)
class RobotAlignment:
    """Where one robot's frame stands at one update of :class:`AlignmentTracker`.

    Attributes
    ----------
    robot_id : str
        The robot.
    status : {'waiting', 'aligned', 'rejected'}
        ``waiting``: too few landmarks shared with the fleet map; ``aligned``: the transform
        is accepted; ``rejected``: a fit was refused for ``reason``.
    shared_count : int
        Landmarks shared with the fleet map at the last fit (0 for the fleet robot).
    aligned_since_step : int or None
        First step of the current run of accepted fits (the fleet robot: its first update).
    reason : str or None
        Refusal reason of the last fit (:data:`ALIGNMENT_REASONS`), None when aligned.
    transform : numpy.ndarray, shape (3,), or None
        ``(theta [rad], tx [m], ty [m])`` of the robot's frame in the fleet frame when
        aligned (zeros for the fleet robot), else None.
    covariance : numpy.ndarray, shape (3, 3), or None
        Its covariance (zeros for the fleet robot), None when not aligned.
    result : AlignmentResult or None
        The last fit; None for the fleet robot.
    """

    robot_id: str
    status: str
    shared_count: int
    aligned_since_step: int | None
    reason: str | None
    transform: np.ndarray | None
    covariance: np.ndarray | None
    result: AlignmentResult | None


class AlignmentTracker:
    """The alignment of every robot's frame in the fleet frame, refitted at each update.

    The fleet robot's frame is the fleet frame. At each :meth:`update` every other robot
    with estimates is fitted (:func:`fit_transform`) to the fleet map and its state moves
    (module docstring): accepted, it is aligned (since the first step of the current run
    of accepted fits); refused, it is waiting (``too_few_shared``) or rejected, and its
    transform is dropped, to be found again from scratch. The fleet map a robot is fitted
    to is made of the fleet robot's estimates and those of the robots aligned before it,
    transformed into the fleet frame (:func:`transform_estimates`), a landmark held by
    several of them fused by covariance intersection (consistent whatever their
    correlation). "Before" is the order in which robots were first aligned, kept while they
    stay aligned: a robot is never fitted to landmarks placed by a transform that was fitted
    to its own, so no loop of robots can hold itself in a wrong place.

    Parameters
    ----------
    fleet_robot : str
        Robot whose frame is the fleet frame.
    config : AlignmentConfig
        Acceptance rules; validated on construction.

    Raises
    ------
    InvalidConfigError
        If ``config`` is invalid or ``fleet_robot`` is empty.
    """

    def __init__(self, fleet_robot, config=AlignmentConfig()):
        config.validate()
        if not (isinstance(fleet_robot, str) and fleet_robot):
            raise InvalidConfigError('fleet_robot', f'{fleet_robot!r} is not a non-empty string')
        self.fleet_robot = fleet_robot
        self.config = config
        self._states = {}  # robot id -> RobotAlignment
        self._order = []  # aligned robots other than the fleet robot, first aligned first

    @property
    def states(self):
        """dict of str to RobotAlignment: each robot's state after the last update, by id."""
        return dict(sorted(self._states.items()))

    def update(self, step, estimates):
        """Refit every robot with estimates to the fleet map.

        Parameters
        ----------
        step : int
            Step of the estimates, recorded in ``aligned_since_step``.
        estimates : mapping of str to (ids, means, covariances)
            Each robot's current landmark estimates in its own frame: ids (K,), means
            (K, 2) [m], covariances (K, 2, 2) [m^2] (valid, ids unique). A robot left out
            keeps its state, and its landmarks are not in the fleet map of this update.

        Returns
        -------
        dict of str to RobotAlignment
            :attr:`states`.
        """
        if self.fleet_robot in estimates and self.fleet_robot not in self._states:
            self._states[self.fleet_robot] = RobotAlignment(
                self.fleet_robot, 'aligned', 0, step, None, np.zeros(3), np.zeros((3, 3)), None)
        waiting = sorted(robot_id for robot_id in estimates
                         if robot_id != self.fleet_robot and robot_id not in self._order)
        for robot_id in [r for r in self._order if r in estimates] + waiting:
            predecessors = (self._order[:self._order.index(robot_id)]
                            if robot_id in self._order else list(self._order))
            reference = self._fleet_map(estimates, predecessors)
            result = fit_transform(*estimates[robot_id], *reference, self.config)
            self._record(robot_id, step, result)
        return self.states

    def forget_robot(self, robot_id):
        """Drop a robot's state (e.g. it restarted, so its frame is new); unknown ids are ignored.

        Parameters
        ----------
        robot_id : str
        """
        self._states.pop(robot_id, None)
        if robot_id in self._order:
            self._order.remove(robot_id)

    def _fleet_map(self, estimates, robot_ids):
        """Fleet-frame estimates of the fleet robot and the aligned ``robot_ids``."""
        sources = {}  # landmark id -> [(mean, covariance)] in the fleet frame
        for robot_id in [self.fleet_robot] + robot_ids:
            if robot_id not in estimates:
                continue
            ids, means, covariances = estimates[robot_id]
            if robot_id == self.fleet_robot:
                fleet_means, fleet_covariances = np.asarray(means), np.asarray(covariances)
            else:
                fleet_means, fleet_covariances = self._states[robot_id].result.to_fleet_frame(
                    ids, means, covariances)
            for landmark_id, mean, covariance in zip(np.asarray(ids).tolist(), fleet_means,
                                                     fleet_covariances):
                sources.setdefault(landmark_id, []).append((mean, covariance))
        ids = sorted(sources)
        fused = [fuse_covariance_intersection(*map(np.array, zip(*sources[i]))) for i in ids]
        return (np.array(ids, dtype=np.int64), np.array([m for m, _ in fused]).reshape(-1, 2),
                np.array([c for _, c in fused]).reshape(-1, 2, 2))

    def _record(self, robot_id, step, result):
        previous = self._states.get(robot_id)
        if result.accepted:
            since = (previous.aligned_since_step
                     if previous is not None and previous.status == 'aligned' else step)
            if robot_id not in self._order:
                self._order.append(robot_id)
            state = RobotAlignment(robot_id, 'aligned', result.shared_count, since, None,
                                   result.transform, result.covariance, result)
        else:
            if robot_id in self._order:
                self._order.remove(robot_id)
            status = 'waiting' if result.reason == 'too_few_shared' else 'rejected'
            state = RobotAlignment(robot_id, status, result.shared_count, None, result.reason,
                                   None, None, result)
        self._states[robot_id] = state


def transform_between_poses(fleet_start_pose, robot_start_pose):
    """The true transform of a robot's frame in the fleet frame, from two start poses.

    Each frame has its origin and x axis at a robot's start pose, given in one common
    (world) frame: ``fleet = R(theta) robot + t`` with ``theta = theta_r - theta_f`` and
    ``t = R(theta_f)^T (p_r - p_f)``. For evaluation against ground truth.

    Parameters
    ----------
    fleet_start_pose : array_like, shape (3,)
        ``(x [m], y [m], theta [rad])`` of the fleet frame's origin in the world.
    robot_start_pose : array_like, shape (3,)
        The same for the robot's frame.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``(theta [rad] in [-pi, pi), tx [m], ty [m])``.
    """
    fleet_start_pose = np.asarray(fleet_start_pose, dtype=float)
    robot_start_pose = np.asarray(robot_start_pose, dtype=float)
    offset = rotation_matrix(fleet_start_pose[2]).T @ (robot_start_pose[:2] - fleet_start_pose[:2])
    return np.concatenate([[wrap_angle(robot_start_pose[2] - fleet_start_pose[2])], offset])


def transform_error(transform, transform_covariance, true_transform):
    """Error of an estimated transform against the truth, and its NEES.

    Parameters
    ----------
    transform : array_like, shape (3,)
        Estimate ``(theta [rad], tx [m], ty [m])``.
    transform_covariance : array_like, shape (3, 3)
        Its covariance, positive definite.
    true_transform : array_like, shape (3,)
        The truth (e.g. :func:`transform_between_poses`).

    Returns
    -------
    rotation_error_rad : float
        ``|wrap(theta - theta_true)|`` [rad].
    translation_error_m : float
        ``|t - t_true|`` [m].
    nees : float
        ``e^T Sigma_T^-1 e`` with ``e = (wrap(theta - theta_true), t - t_true)``;
        chi-square with 3 degrees of freedom when the estimate is consistent.
    """
    error = np.asarray(transform, dtype=float) - np.asarray(true_transform, dtype=float)
    error[0] = wrap_angle(error[0])
    nees = float(error @ np.linalg.solve(np.asarray(transform_covariance, dtype=float), error))
    return abs(float(error[0])), float(np.hypot(error[1], error[2])), nees


def chi_square_survival(value, dof):
    """Upper tail ``P(X > value)`` of the chi-square distribution, exact for integer ``dof``.

    With ``h = value / 2``: for even ``dof``, ``exp(-h) sum_{j < dof/2} h^j / j!``; for odd,
    ``erfc(sqrt(h)) + exp(-h) sum_{j=1}^{(dof-1)/2} h^(j - 1/2) / Gamma(j + 1/2)``, each term
    summed from its logarithm, so that neither underflows early.

    Parameters
    ----------
    value : float
        ``>= 0``.
    dof : int
        Degrees of freedom, ``>= 1``.

    Returns
    -------
    float
        The tail probability in [0, 1].
    """
    if value <= 0.0:
        return 1.0
    half = 0.5 * value
    log_half = math.log(half)
    if dof % 2 == 0:
        terms = [j * log_half - math.lgamma(j + 1.0) for j in range(dof // 2)]
        head = 0.0
    else:
        terms = [(j - 0.5) * log_half - math.lgamma(j + 0.5) for j in range(1, (dof + 1) // 2)]
        head = math.erfc(math.sqrt(half))
    if not terms:
        return head
    largest = max(terms)
    total = sum(math.exp(term - largest) for term in terms)
    return min(1.0, head + math.exp(largest - half + math.log(total)))


@functools.lru_cache(maxsize=256)
def chi_square_quantile(dof, probability):
    """The value below which a chi-square variable lies with ``probability``.

    Solved by bisection on :func:`chi_square_survival` to the last bits.

    Parameters
    ----------
    dof : int
        Degrees of freedom, ``>= 1``.
    probability : float
        In (0, 1).

    Returns
    -------
    float
        The quantile, ``> 0``.
    """
    tail = 1.0 - probability
    low, high = 0.0, float(dof) + 10.0
    while chi_square_survival(high, dof) > tail:
        low, high = high, 2.0 * high
    for _ in range(200):
        middle = 0.5 * (low + high)
        if middle in (low, high):
            break
        if chi_square_survival(middle, dof) > tail:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def _as_estimates(ids, means, covariances, side):
    ids = np.asarray(ids)
    means = np.asarray(means, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    count = ids.size
    if count == 0 and means.size == covariances.size == 0:  # [] has shape (0,), whatever K = 0 was
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros((0, 2, 2))
    if ids.shape != (count,) or means.shape != (count, 2) or covariances.shape != (count, 2, 2):
        raise ValueError(f'{side} shapes disagree: ids {ids.shape}, means {means.shape}, '
                         f'covariances {covariances.shape}')
    if count and not np.issubdtype(ids.dtype, np.integer):
        raise ValueError(f'{side} landmark ids must be integers, got dtype {ids.dtype}')
    if len(np.unique(ids)) != count:
        raise ValueError(f'{side} landmark ids repeat')
    return ids.astype(np.int64), means, symmetrised(covariances)


def _as_transform_inputs(transform, transform_covariance, values, covariances, dimension=2,
                         name='means'):
    """The inputs of a transform of estimates (``dimension`` 2: landmark means, 3: poses) as
    float arrays, their shapes checked."""
    transform = np.asarray(transform, dtype=float)
    transform_covariance = np.asarray(transform_covariance, dtype=float)
    values = np.asarray(values, dtype=float).reshape(-1, dimension)
    covariances = np.asarray(covariances, dtype=float).reshape(-1, dimension, dimension)
    if (transform.shape != (3,) or transform_covariance.shape != (3, 3)
            or len(values) != len(covariances)):
        raise ValueError(f'shapes disagree: transform {transform.shape}, its covariance '
                         f'{transform_covariance.shape}, {name} {values.shape}, covariances '
                         f'{covariances.shape}')
    return transform, transform_covariance, values, covariances


def _is_integer(value):
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_real(value):
    return isinstance(value, numbers.Real) and not isinstance(value, bool)
