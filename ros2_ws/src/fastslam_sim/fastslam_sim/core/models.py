"""Motion and observation models of the simulated world (report eqs. 1-5).

Pure functions on numpy arrays, shared by the world simulator of this package. They are
the simulator's own, independent of the robots' filter (a bug shared by both could cancel
itself out); only the generic rule of angle wrapping is the shared one
(:func:`fastslam_util.rules.wrap_angle`, ``[-pi, pi)``).
Units: metres and radians; poses are ``(x, y, theta)`` in the world frame, landmark
observations are ``(x, y)`` in the robot's body frame (x forward, y to the left).

Visibility boundary convention (see :func:`visible`): a landmark is in view when its
noise-free body-frame position lies within ``max_range_m`` *inclusive* and its bearing
within ``fov_rad / 2`` *inclusive*. With the default 180 degree field of view a
landmark exactly abeam (bearing +-90 degrees) is visible; one a hair behind is not.
"""

import numpy as np
from fastslam_util.rules import wrap_angle


def motion_step(pose, control, noise):
    """Advance a pose by one control with additive control noise (report eqs. 1-3).

    ``x_t = x_{t-1} + (d + v1) cos(theta_{t-1})``,
    ``y_t = y_{t-1} + (d + v1) sin(theta_{t-1})``,
    ``theta_t = theta_{t-1} + dtheta + v2``, wrapped to [-pi, pi).

    Parameters
    ----------
    pose : array_like, shape (..., 3)
        Previous pose(s) ``(x [m], y [m], theta [rad])``.
    control : array_like, shape (..., 2)
        Commanded ``(d [m], dtheta [rad])`` for the step.
    noise : array_like, shape (..., 2)
        Control noise ``(v1 [m], v2 [rad])``; zeros for the noise-free motion.

    Returns
    -------
    numpy.ndarray, shape broadcast of the inputs' leading dims + (3,)
        New pose(s).
    """
    pose = np.asarray(pose, dtype=float)
    effective = np.asarray(control, dtype=float) + np.asarray(noise, dtype=float)
    theta = pose[..., 2]
    return np.stack(
        [
            pose[..., 0] + effective[..., 0] * np.cos(theta),
            pose[..., 1] + effective[..., 0] * np.sin(theta),
            wrap_angle(theta + effective[..., 1]),
        ],
        axis=-1,
    )


def relative_positions(pose, landmark_positions):
    """Noise-free body-frame positions of landmarks (report eqs. 4-5 without w).

    ``z = Rot(-theta) (m - p)``: x along the robot's heading, y to its left.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Robot pose ``(x [m], y [m], theta [rad])``.
    landmark_positions : array_like, shape (M, 2)
        Landmark positions [m] in the world frame.

    Returns
    -------
    numpy.ndarray, shape (M, 2)
        Landmark positions [m] in the body frame.
    """
    x, y, theta = np.asarray(pose, dtype=float)
    delta = np.asarray(landmark_positions, dtype=float).reshape(-1, 2) - (x, y)
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    return np.column_stack(
        [
            cos_t * delta[:, 0] + sin_t * delta[:, 1],
            -sin_t * delta[:, 0] + cos_t * delta[:, 1],
        ]
    )


def visible(relative_xy, max_range_m, fov_rad):
    """Which body-frame positions the sensor sees.

    In view means ``hypot(x, y) <= max_range_m`` and ``|atan2(y, x)| <= fov_rad / 2``,
    both boundaries inclusive. A landmark at the sensor's origin counts as bearing 0.

    Parameters
    ----------
    relative_xy : array_like, shape (M, 2)
        Noise-free body-frame positions [m].
    max_range_m : float
        Sensor range [m], > 0.
    fov_rad : float
        Full angular field of view [rad], in (0, 2 pi], centred on the heading.

    Returns
    -------
    numpy.ndarray of bool, shape (M,)
        True where the position is in view.
    """
    relative_xy = np.asarray(relative_xy, dtype=float).reshape(-1, 2)
    distance = np.hypot(relative_xy[:, 0], relative_xy[:, 1])
    bearing = np.arctan2(relative_xy[:, 1], relative_xy[:, 0])
    return (distance <= max_range_m) & (np.abs(bearing) <= 0.5 * fov_rad)


def observe(pose, landmark_positions, max_range_m, fov_rad):
    """Noise-free observation of every landmark in view from a pose.

    Parameters
    ----------
    pose : array_like, shape (3,)
        True robot pose ``(x [m], y [m], theta [rad])``.
    landmark_positions : array_like, shape (M, 2)
        Landmark positions [m] in the world frame.
    max_range_m : float
        Sensor range [m].
    fov_rad : float
        Full angular field of view [rad].

    Returns
    -------
    indices : numpy.ndarray of int, shape (K,)
        Indices into ``landmark_positions`` of the landmarks in view, ascending.
    relative_xy : numpy.ndarray, shape (K, 2)
        Their noise-free body-frame positions [m]; add ``w ~ N(0, Q)`` to simulate.
    """
    relative_xy = relative_positions(pose, landmark_positions)
    indices = np.flatnonzero(visible(relative_xy, max_range_m, fov_rad))
    return indices, relative_xy[indices]


def noise_factor(covariance):
    """Lower-triangular ``L`` with ``L @ L.T == covariance`` for a 2x2 PSD covariance.

    The closed-form Cholesky factor, extended to singular covariances (e.g. zero
    noise); being closed-form it is bit-for-bit reproducible across LAPACK builds.
    ``standard_normal((K, 2)) @ L.T`` then draws ``K`` samples of ``N(0, covariance)``.

    Parameters
    ----------
    covariance : array_like, shape (2, 2)
        Symmetric positive semi-definite covariance.

    Returns
    -------
    numpy.ndarray, shape (2, 2)
        The factor ``L``.
    """
    (a, b), (_, c) = np.asarray(covariance, dtype=float)
    l11 = np.sqrt(a)
    l21 = b / l11 if l11 > 0.0 else 0.0  # a == 0 forces b == 0 for a PSD matrix
    l22 = np.sqrt(max(c - l21 * l21, 0.0))
    return np.array([[l11, 0.0], [l21, l22]])
