"""Motion and observation models of the report, and small 2x2 helpers.

Motion (report eqs. 1-3), control ``u = (d, dth)``, noise ``v ~ N(0, R)``::

    x  += (d + v1) cos(th)
    y  += (d + v1) sin(th)
    th += dth + v2

Observation (report eqs. 4-5), landmark ``m`` in the robot frame, noise ``w ~ N(0, Q)``::

    z = Rot(th)^T (m - p) + w,   Rot(th) = [[cos th, -sin th], [sin th, cos th]]

Its Jacobian with respect to the landmark is ``H = Rot(th)^T``, a rotation, so
``H^-1 = H^T``.
"""
import math

import numpy as np

# Largest variance [m^2] of a covariance (a 1000 km standard deviation) and largest
# |coordinate| [m] of a landmark estimate: within them the filter's squares, determinants
# and inverses cannot overflow.
MAX_VARIANCE = 1e12
MAX_ABS_COORDINATE_M = 1e9
# Relative tolerance of the symmetry check of a covariance, scaled by its largest diagonal.
SYMMETRY_RTOL = 1e-9
# Smallest variance of a positive definite covariance [m^2] (a 1 micrometre standard deviation).
MIN_VARIANCE = 1e-12
# A positive definite covariance has det > PD_RTOL * cxx * cyy: correlation^2 < 1 - PD_RTOL.
PD_RTOL = 1e-12
# Eigenvalues of novel information below this fraction of the information scale count as 0.
INFORMATION_RTOL = 1e-12


def wrap_angle(angle):
    """Wrap angles to ``[-pi, pi)``.

    Parameters
    ----------
    angle : float or numpy.ndarray
        Angles [rad].

    Returns
    -------
    float or numpy.ndarray
        The same angles in ``[-pi, pi)`` [rad].
    """
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def lower_cholesky_2x2(matrix):
    """Lower-triangular factor ``L`` with ``L L^T = A`` of a symmetric PSD 2x2 matrix.

    Unlike ``numpy.linalg.cholesky`` this accepts singular matrices (e.g. zero noise).

    Parameters
    ----------
    matrix : array_like, shape (2, 2)
        Symmetric positive semidefinite matrix.

    Returns
    -------
    numpy.ndarray, shape (2, 2)
        ``[[l11, 0], [l21, l22]]``.
    """
    a = np.asarray(matrix, dtype=float)
    l11 = math.sqrt(a[0, 0])
    l21 = a[1, 0] / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(a[1, 1] - l21 * l21, 0.0))
    return np.array([[l11, 0.0], [l21, l22]])


def covariance_problem(covariances, positive_definite=True):
    """Say what, if anything, is wrong with a stack of 2x2 covariances.

    Positive definite here means numerically so: both variances at least
    ``MIN_VARIANCE`` and ``det > PD_RTOL * cxx * cyy`` (correlation below 1 by a margin),
    which keeps every determinant the filter forms far from underflow. Either way both
    variances must be at most ``MAX_VARIANCE``.

    Parameters
    ----------
    covariances : numpy.ndarray, shape (..., 2, 2)
        Candidate covariances [m^2, or the units of the quantity].
    positive_definite : bool
        Require positive definite (True) or only positive semidefinite (False).

    Returns
    -------
    str or None
        ``'covariance_non_finite'``, ``'covariance_out_of_range'``,
        ``'covariance_not_symmetric'``, ``'covariance_not_positive_definite'``, or None
        when all are valid.
    """
    c = np.asarray(covariances, dtype=float)
    if not np.isfinite(c).all():
        return 'covariance_non_finite'
    cxx, cxy, cyx, cyy = c[..., 0, 0], c[..., 0, 1], c[..., 1, 0], c[..., 1, 1]
    if (cxx > MAX_VARIANCE).any() or (cyy > MAX_VARIANCE).any():
        return 'covariance_out_of_range'
    scale = np.maximum(np.abs(cxx), np.abs(cyy))
    if (np.abs(cxy - cyx) > SYMMETRY_RTOL * scale).any():
        return 'covariance_not_symmetric'
    with np.errstate(over='ignore', invalid='ignore'):  # an overflow fails the checks below
        det = cxx * cyy - cxy * cyx
    if positive_definite:
        valid = (cxx >= MIN_VARIANCE) & (cyy >= MIN_VARIANCE) & (det > PD_RTOL * cxx * cyy)
    else:
        valid = (cxx >= 0.0) & (cyy >= 0.0) & (det >= -SYMMETRY_RTOL * scale * scale)
    return None if valid.all() else 'covariance_not_positive_definite'


def novel_information(own_mean, own_cov, external_mean, external_cov):
    """Information an external landmark estimate holds beyond the robot's own estimate.

    The external estimate is taken to be the robot's own estimate fused with other
    robots' independent information, ``Y_ext = Y_own + dY`` and ``y_ext = y_own + dy``
    (information form ``Y = Sigma^-1``, ``y = Sigma^-1 mu``). Then ``(dY, dy)`` is the
    information form of a Gaussian likelihood of the landmark position given the other
    robots' measurements, which each particle can multiply into its own EKF.

    A fused estimate need not be consistent with that model (e.g. a plain average, or
    covariance intersection, can be less certain than the robot in some direction), so
    ``dY`` is projected onto the positive semidefinite cone by clipping its negative
    eigenvalues to 0, and ``dy`` is projected onto the range of the clipped ``dY``. The
    pair stays the information form of a proper (possibly degenerate) Gaussian
    pseudo-measurement: it adds information only along directions where the external
    estimate is more certain than the robot, and changes nothing along the others. When
    ``dY`` is already positive semidefinite both projections are the identity and the
    result is the exact information-filter difference.

    Parameters
    ----------
    own_mean : numpy.ndarray, shape (2,)
        The robot's moment-matched landmark mean [m], world frame.
    own_cov : numpy.ndarray, shape (2, 2)
        Its covariance [m^2], symmetric positive definite.
    external_mean : numpy.ndarray, shape (2,)
        External (fused) landmark mean [m], world frame.
    external_cov : numpy.ndarray, shape (2, 2)
        Its covariance [m^2], symmetric positive definite.

    Returns
    -------
    information_matrix : numpy.ndarray, shape (2, 2)
        ``dY`` [m^-2], symmetric positive semidefinite.
    information_vector : numpy.ndarray, shape (2,)
        ``dy`` [m^-1], in the range of ``dY``.
    """
    external_information = np.linalg.inv(external_cov)
    own_information = np.linalg.inv(own_cov)
    difference = external_information - own_information  # dY = Y_ext - Y_own
    eigenvalues, eigenvectors = np.linalg.eigh(0.5 * (difference + difference.T))
    scale = np.trace(external_information) + np.trace(own_information)
    positive = eigenvalues > INFORMATION_RTOL * scale
    basis = eigenvectors[:, positive]  # orthonormal basis of the range of dY+
    information_matrix = (basis * eigenvalues[positive]) @ basis.T  # dY+ = V max(L, 0) V^T
    vector_difference = external_information @ external_mean - own_information @ own_mean
    information_vector = basis @ (basis.T @ vector_difference)  # dy+ = P_range(dY+) dy
    return information_matrix, information_vector
