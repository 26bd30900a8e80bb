"""Fusion of several robots' estimates of one landmark.

Each robot ``i`` reports a world-frame mean ``mu_i`` (2,) [m] and covariance ``P_i``
(2, 2) [m^2]; ``Y_i = P_i^-1`` is its information matrix. :func:`fuse` is the stateless
rule of each strategy; :class:`~landmark_broker.core.broker.LandmarkBroker` adds, per
strategy, the bookkeeping of what each robot already got back from the broker.

Strategies
----------
``mean`` (the report, section 4.1)
    ``mu = (1/n) sum mu_i``, ``P = (1/n) sum P_i``. It ignores how certain each robot
    is, and averaging covariances neither gains nor counts information: ``n`` identical
    estimates fuse to themselves, and a precise and a vague estimate fuse to a mediocre
    one.

``inverse_covariance`` (the report's future work: weights from the covariances)
    ``P = (sum Y_i)^-1``, ``mu = P sum Y_i mu_i``: the optimal (minimum-variance) fusion of
    *independent* estimates. Applied naively to estimates that already hold fused
    information it counts that information again on every round and the map becomes
    overconfident; the broker therefore runs a channel filter (:mod:`.channel_filter`).

``covariance_intersection``
    ``P^-1 = sum w_i Y_i``, ``mu = P sum w_i Y_i mu_i`` with ``w`` on the simplex
    (``w_i >= 0``, ``sum w_i = 1``) chosen to minimise ``det(P)`` (Julier and Uhlmann,
    1997). Whatever the correlation between the estimates, ``P`` bounds the error
    covariance of ``mu`` if each ``P_i`` bounds its own (consistency). ``det`` rather
    than ``trace``: ``log det P^-1`` is concave in ``w`` and invariant to any linear change
    of world coordinates, so the weights do not depend on axes or units, and ``det P`` is
    the area of the uncertainty ellipse (its entropy up to a constant); ``trace`` would
    favour whichever axis has the larger variance. The weights are found by
    :func:`covariance_intersection_weights`: for two estimates one exact step (the
    optimum of a quadratic), for more an ascent over the simplex that combines vertex
    exchange with Newton steps, each with an exact line search.

How each strategy treats information a robot already got back from the broker
----------------------------------------------------------------------------------
(As docs/fusion.md says it.) After each fusion the broker assumes that every contributing
robot adopted the fused estimate (by replacing its particles' EKFs with it, or by an
information update) before its next report.

- ``mean``: as in the report, the fused estimate is what every contributor now holds, so
  the broker's record of each contributor's estimate becomes the fused value until that
  robot reports again. Re-fusing unchanged adopted estimates returns them unchanged, but
  nothing separates returned from new information: each new report is averaged, with
  weight ``1/n``, against the others' last fused value, and precise and vague estimates
  count alike.
- ``inverse_covariance``: channel-filter bookkeeping. The broker keeps, per landmark, its
  own information (everything fused so far) and, per robot, the common information on
  that robot's channel: what it last sent back to that robot, which is also the most that
  robot's reports can have received. A report adds only ``Y_i - Y_channel_i`` (and
  ``y_i - y_channel_i``): a robot that adopted the fused estimate and made no new
  observation adds nothing; one that made new observations adds exactly their
  information. This is exact for linear-Gaussian robots whose new information is
  independent between robots; it does not see information that reaches a landmark
  estimate along another path, e.g. through a robot's pose corrected by another fused
  landmark. Details and the recovery when the assumptions fail are in
  :mod:`.channel_filter`.
- ``covariance_intersection``: needs no bookkeeping. It fuses the robots' latest reports
  as they are, fused information included, because its result is consistent whatever
  the (unknown) correlation between them; identical adopted estimates fuse to
  themselves. The price is that the information two robots really hold independently
  is not fully added either.
"""
import numpy as np
from fastslam_util.rules import covariance_problem, symmetrised

from .validation import InvalidEstimateError

FUSION_STRATEGIES = ('mean', 'inverse_covariance', 'covariance_intersection')

# Stop the covariance-intersection ascent when the largest and the smallest (among
# weights > 0) partial derivatives of log det(sum w_i Y_i) differ by less than this;
# they are dimensionless and average 2 (the dimension), so the weights are then optimal
# to about this relative accuracy in det(P).
CI_GRADIENT_GAP_TOLERANCE = 1e-10
CI_MAX_ITERATIONS = 500


def information_form(means, covariances):
    """Information matrices ``Y = P^-1`` and vectors ``y = Y mu``.

    Parameters
    ----------
    means : numpy.ndarray, shape (..., 2)
        Means [m].
    covariances : numpy.ndarray, shape (..., 2, 2)
        Symmetric positive definite covariances [m^2].

    Returns
    -------
    information : numpy.ndarray, shape (..., 2, 2)
        ``Y`` [m^-2].
    information_vector : numpy.ndarray, shape (..., 2)
        ``y`` [m^-1].
    """
    information = symmetrised(np.linalg.inv(covariances))
    return information, np.einsum('...ij,...j->...i', information, means)


def moment_form(information, information_vector):
    """Mean and covariance of an estimate given in information form.

    Parameters
    ----------
    information : numpy.ndarray, shape (2, 2)
        Symmetric positive definite ``Y`` [m^-2].
    information_vector : numpy.ndarray, shape (2,)
        ``y`` [m^-1].

    Returns
    -------
    mean : numpy.ndarray, shape (2,)
        ``Y^-1 y`` [m].
    covariance : numpy.ndarray, shape (2, 2)
        ``Y^-1`` [m^2], symmetrised.
    """
    covariance = symmetrised(np.linalg.inv(information))
    return covariance @ information_vector, covariance


def fuse_mean(means, covariances):
    """The report's fusion: average of the means and of the covariances.

    Parameters
    ----------
    means : numpy.ndarray, shape (n, 2)
        Contributors' means [m].
    covariances : numpy.ndarray, shape (n, 2, 2)
        Contributors' covariances [m^2].

    Returns
    -------
    mean : numpy.ndarray, shape (2,)
        Fused mean [m].
    covariance : numpy.ndarray, shape (2, 2)
        Fused covariance [m^2].
    """
    return means.mean(axis=0), symmetrised(covariances.mean(axis=0))


def fuse_inverse_covariance(means, covariances):
    """Information-weighted fusion of independent estimates.

    ``P = (sum P_i^-1)^-1``, ``mu = P sum P_i^-1 mu_i``.

    Parameters
    ----------
    means : numpy.ndarray, shape (n, 2)
        Contributors' means [m].
    covariances : numpy.ndarray, shape (n, 2, 2)
        Contributors' covariances [m^2], symmetric positive definite.

    Returns
    -------
    mean : numpy.ndarray, shape (2,)
        Fused mean [m].
    covariance : numpy.ndarray, shape (2, 2)
        Fused covariance [m^2].
    """
    information, information_vector = information_form(means, covariances)
    return moment_form(information.sum(axis=0), information_vector.sum(axis=0))


def fuse_covariance_intersection(means, covariances):
    """Covariance intersection with the determinant-minimising weights.

    ``P^-1 = sum w_i P_i^-1``, ``mu = P sum w_i P_i^-1 mu_i``, ``w`` from
    :func:`covariance_intersection_weights`.

    Parameters
    ----------
    means : numpy.ndarray, shape (n, 2)
        Contributors' means [m].
    covariances : numpy.ndarray, shape (n, 2, 2)
        Contributors' covariances [m^2], symmetric positive definite.

    Returns
    -------
    mean : numpy.ndarray, shape (2,)
        Fused mean [m].
    covariance : numpy.ndarray, shape (2, 2)
        Fused covariance [m^2]; consistent whatever the cross-covariances.
    """
    information, information_vector = information_form(means, covariances)
    weights = covariance_intersection_weights(information)
    return moment_form(np.einsum('n,nij->ij', weights, information), weights @ information_vector)


def covariance_intersection_weights(information, tolerance=CI_GRADIENT_GAP_TOLERANCE,
                                    max_iterations=CI_MAX_ITERATIONS):
    """Weights on the simplex that maximise ``log det(sum w_i Y_i)``.

    Maximising ``f(w) = log det M(w)``, ``M(w) = sum w_i Y_i``, minimises ``det(P)`` of
    covariance intersection. ``f`` is concave, so the optimum is global and the optimal
    ``M`` unique; it is the D-optimal design problem. With the gradient
    ``g_i = tr(M^-1 Y_i)`` the weights are optimal (KKT) when every ``g_i`` with
    ``w_i > 0`` equals the largest ``g``; the ascent stops when their gap is below
    ``tolerance``. Each iteration tries two ascent directions and keeps the better:

    - vertex exchange (Boehning, 1986): move weight from the contributor with the
      smallest ``g`` among ``w > 0`` to the one with the largest ``g``; this alone
      converges, slowly when it zig-zags;
    - a Newton step over the contributors with ``w > 0`` and the best one, with the
      constraint ``sum w = 1`` (least squares, as the Hessian
      ``-tr(M^-1 Y_i M^-1 Y_j)`` is singular beyond three contributors); it converges
      fast once the contributors that matter are found.

    Along any direction ``d`` (``sum d = 0``) ``det(M + t sum d_i Y_i)`` is a quadratic in
    ``t`` for 2x2 matrices, so the line search is exact; it stops at the simplex
    boundary, which sets a weight to zero. For two contributors both directions lie on
    the one line of the simplex and the first step reaches the optimum; five need about
    six iterations, twenty about twenty-five.
    Starting from equal weights keeps them equal when the objective is flat (e.g.
    identical covariances), so the result does not depend on the order of the
    contributors.

    Parameters
    ----------
    information : numpy.ndarray, shape (n, 2, 2)
        Contributors' information matrices ``Y_i`` [m^-2], symmetric positive definite.
    tolerance : float
        Largest accepted gap of the (dimensionless) gradient components.
    max_iterations : int
        Bound on the number of iterations; the weights reached are returned (any
        weights on the simplex give a consistent, if larger, ``P``).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Weights, ``>= 0``, summing to 1.
    """
    count = len(information)
    weights = np.full(count, 1.0 / count)
    for _ in range(max_iterations):
        combined = np.einsum('n,nij->ij', weights, information)
        relative = np.linalg.inv(combined) @ information  # M^-1 Y_i, (n, 2, 2)
        gradient = np.trace(relative, axis1=1, axis2=2)
        gainer = int(np.argmax(gradient))
        support = np.flatnonzero(weights > 0.0)
        loser = int(support[np.argmin(gradient[support])])
        if gradient[gainer] - gradient[loser] <= tolerance:
            break
        exchange = np.zeros(count)
        exchange[gainer], exchange[loser] = 1.0, -1.0
        directions = [exchange]
        newton = _newton_direction(relative, gradient, np.union1d(support, [gainer]))
        if gradient @ newton > 0.0:
            directions.append(newton)
        candidates = [_line_search(weights, information, combined, d) for d in directions]
        weights = max(candidates,
                      key=lambda w: np.linalg.det(np.einsum('n,nij->ij', w, information)))
    return weights


def _newton_direction(relative, gradient, active):
    """Newton direction of ``log det M(w)`` over ``active`` weights, with ``sum d = 0``.

    Solves ``H d + lambda 1 = -g``, ``1^T d = 0`` with ``H_ij = -tr(A_i A_j)``,
    ``A_i = M^-1 Y_i``, in the least-squares sense.
    """
    active_relative = relative[active]
    size = len(active)
    kkt = np.ones((size + 1, size + 1))
    kkt[:size, :size] = -np.einsum('iab,jba->ij', active_relative, active_relative)
    kkt[size, size] = 0.0
    rhs = np.append(-gradient[active], 0.0)
    direction = np.zeros(len(relative))
    direction[active] = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:size]
    return direction


def _line_search(weights, information, combined, direction):
    """Weights ``w + t d`` with the ``t`` in ``(0, t_max]`` that maximises ``det M``.

    ``t_max`` is where the first weight reaches zero; it is then set to exactly zero.
    """
    shrinking = np.flatnonzero(direction < 0.0)
    ratios = weights[shrinking] / -direction[shrinking]
    largest_step = ratios.min()
    step = _best_step(combined, np.einsum('n,nij->ij', direction, information), largest_step)
    moved = weights + step * direction
    if step == largest_step:
        moved[shrinking[np.argmin(ratios)]] = 0.0
    moved = np.clip(moved, 0.0, None)
    return moved / moved.sum()


def _best_step(combined, direction, largest_step):
    """Step ``t`` in ``(0, largest_step]`` that maximises ``det(combined + t direction)``.

    For 2x2 matrices ``det(M + t D) = det M + b t + det(D) t^2`` with
    ``b = M00 D11 + M11 D00 - M01 D10 - M10 D01``. The caller guarantees ``b > 0`` (an
    ascent direction), so the maximum is the parabola's vertex when ``det D < 0`` and it
    lies inside the interval, otherwise the far end.
    """
    m, d = combined, direction
    linear = m[0, 0] * d[1, 1] + m[1, 1] * d[0, 0] - m[0, 1] * d[1, 0] - m[1, 0] * d[0, 1]
    quadratic = d[0, 0] * d[1, 1] - d[0, 1] * d[1, 0]
    if quadratic < 0.0:
        vertex = -linear / (2.0 * quadratic)
        if vertex < largest_step:
            return vertex
    return largest_step


_FUSERS = {
    'mean': fuse_mean,
    'inverse_covariance': fuse_inverse_covariance,
    'covariance_intersection': fuse_covariance_intersection,
}


def fuse(strategy, means, covariances):
    """Fuse estimates of one landmark with one strategy, without any bookkeeping.

    ``inverse_covariance`` here treats the estimates as independent: ``n`` identical
    estimates fuse to the same mean with covariance ``P / n``. The broker's channel
    filter is what keeps returned information from being counted twice.

    Parameters
    ----------
    strategy : {'mean', 'inverse_covariance', 'covariance_intersection'}
        Fusion rule (module docstring).
    means : array_like, shape (n, 2)
        Estimates' means [m], ``n >= 1``.
    covariances : array_like, shape (n, 2, 2)
        Estimates' covariances [m^2].

    Returns
    -------
    mean : numpy.ndarray, shape (2,)
        Fused mean [m].
    covariance : numpy.ndarray, shape (2, 2)
        Fused covariance [m^2], symmetric positive definite.

    Raises
    ------
    ValueError
        Unknown strategy or wrong shapes.
    InvalidEstimateError
        A mean is not finite or a covariance is not valid (fastslam_util.rules).
    """
    if strategy not in _FUSERS:
        raise ValueError(
            f'unknown fusion strategy {strategy!r}; expected one of {FUSION_STRATEGIES}')
    means = np.asarray(means, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    if means.ndim != 2 or means.shape[1:] != (2,) or len(means) == 0 \
            or covariances.shape != (len(means), 2, 2):
        raise ValueError(f'expected means (n, 2) and covariances (n, 2, 2) with n >= 1, got '
                         f'{means.shape} and {covariances.shape}')
    if not np.all(np.isfinite(means)):
        raise InvalidEstimateError('estimate_non_finite', 'a mean is not finite')
    for covariance in covariances:
        problem = covariance_problem(covariance)
        if problem is not None:
            raise InvalidEstimateError(problem, f'covariance {covariance.tolist()}')
    return _FUSERS[strategy](means, symmetrised(covariances))
