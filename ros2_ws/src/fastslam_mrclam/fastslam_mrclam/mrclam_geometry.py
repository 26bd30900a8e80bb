"""Kinematics and frames of the MRCLAM conversion (numpy only): the report's motion model
integrated over commanded velocities, poses between samples, range-bearing measurements as
body-frame points, and points moved between body frames."""
import numpy as np
from fastslam_util.rules import wrap_angle


def rotation(theta):
    """Rotation matrices ``[[c, -s], [s, c]]`` of angles ``theta``, shape ``theta.shape + (2, 2)``."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def integrate_odometry(times_s, velocities, start_pose):
    """Poses at each odometry row from the commanded velocities (report eqs. 1-3).

    Parameters
    ----------
    times_s : numpy.ndarray, shape (K,)
        Row times [s], strictly increasing.
    velocities : numpy.ndarray, shape (K, 2)
        Forward [m/s] and angular [rad/s] velocity commanded from each row to the next.
    start_pose : sequence of float, shape (3,)
        Pose (x [m], y [m], th [rad]) at the first row.

    Returns
    -------
    numpy.ndarray, shape (K, 3)
        Pose at each row, heading wrapped to [-pi, pi). Row ``i + 1`` is row ``i`` moved by
        ``d = v dt`` along its heading, then turned by ``w dt``, ``dt = t[i+1] - t[i]``.
    """
    times_s = np.asarray(times_s, dtype=np.float64)
    dt = np.diff(times_s)
    distance = velocities[:-1, 0] * dt
    turn = velocities[:-1, 1] * dt
    # The heading before increment i is the start heading plus all earlier turns.
    headings = start_pose[2] + np.concatenate([[0.0], np.cumsum(turn)])
    poses = np.empty((times_s.size, 3))
    poses[:, 0] = start_pose[0] + np.concatenate([[0.0], np.cumsum(distance * np.cos(headings[:-1]))])
    poses[:, 1] = start_pose[1] + np.concatenate([[0.0], np.cumsum(distance * np.sin(headings[:-1]))])
    poses[:, 2] = wrap_angle(headings)
    return poses


def odometry_pose_at(t_s, times_s, velocities, poses):
    """Odometry poses at times inside the rows' span, by the motion model of the row in progress.

    Parameters
    ----------
    t_s : numpy.ndarray, shape (T,)
        Times [s] within ``[times_s[0], times_s[-1]]``.
    times_s, velocities, poses
        As for and from :func:`integrate_odometry`.

    Returns
    -------
    numpy.ndarray, shape (T, 3)
        The pose of row ``i`` (``times_s[i] <= t < times_s[i+1]``) moved by ``v_i a`` along
        its heading and turned by ``w_i a``, ``a = t - times_s[i]``; exactly ``poses[i]``
        at ``t = times_s[i]``.
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    if t_s.size and (t_s.min() < times_s[0] or t_s.max() > times_s[-1]):
        raise ValueError(f'times outside the odometry span [{times_s[0]}, {times_s[-1]}]')
    row = np.clip(np.searchsorted(times_s, t_s, side='right') - 1, 0, times_s.size - 1)
    elapsed = t_s - times_s[row]
    distance = velocities[row, 0] * elapsed
    heading = poses[row, 2]
    return np.stack([poses[row, 0] + distance * np.cos(heading),
                     poses[row, 1] + distance * np.sin(heading),
                     wrap_angle(heading + velocities[row, 1] * elapsed)], axis=-1)


def interpolate_poses(t_ns, times_ns, poses):
    """Poses at ``t_ns`` interpolated linearly (heading wrapped) between samples; shape (T, 3).

    Times outside the samples take the first or last sample.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    after = np.clip(np.searchsorted(times_ns, t, side='left'), 1, max(times_ns.size - 1, 1))
    before = after - 1
    if times_ns.size == 1:
        return np.repeat(poses[:1], t.size, axis=0)
    span = (times_ns[after] - times_ns[before]).astype(np.float64)
    fraction = np.clip((t - times_ns[before]) / span, 0.0, 1.0)
    start, end = poses[before], poses[after]
    result = start + fraction[:, None] * (end - start)
    result[:, 2] = wrap_angle(start[:, 2] + fraction * wrap_angle(end[:, 2] - start[:, 2]))
    return result


def range_bearing_to_xy(ranges, bearings, sigma_r, sigma_b):
    """Body-frame points and their covariances of range/bearing measurements.

    Parameters
    ----------
    ranges, bearings : numpy.ndarray, shape (J,)
        [m], [rad].
    sigma_r : float or numpy.ndarray, shape (J,)
        Standard deviation of range [m] (one for all, or one per measurement).
    sigma_b : float
        Standard deviation of bearing [rad].

    Returns
    -------
    xy : numpy.ndarray, shape (J, 2)
        ``(r cos b, r sin b)`` [m].
    covariances : numpy.ndarray, shape (J, 2, 2)
        ``J diag(sigma_r^2, sigma_b^2) J^T`` [m^2], ``J = [[cos b, -r sin b], [sin b, r cos b]]``.
    """
    r, b = np.asarray(ranges, dtype=np.float64), np.asarray(bearings, dtype=np.float64)
    c, s = np.cos(b), np.sin(b)
    jacobian = np.stack([np.stack([c, -r * s], -1), np.stack([s, r * c], -1)], -2)
    noise = np.zeros(r.shape + (2, 2))
    noise[..., 0, 0] = np.broadcast_to(np.asarray(sigma_r, dtype=np.float64) ** 2, r.shape)
    noise[..., 1, 1] = sigma_b ** 2
    covariances = jacobian @ noise @ np.swapaxes(jacobian, -1, -2)
    return np.stack([r * c, r * s], -1), 0.5 * (covariances + np.swapaxes(covariances, -1, -2))


def move_to_body_frame(xy, covariances, pose_from, pose_to):
    """Points (and covariances) in the body frame at ``pose_from`` expressed at ``pose_to``.

    ``z_to = Rot(th_to)^T (p_from - p_to + Rot(th_from) z_from)``; covariances are rotated by
    ``Rot(th_from - th_to)``.

    Parameters
    ----------
    xy : numpy.ndarray, shape (J, 2)
    covariances : numpy.ndarray, shape (J, 2, 2)
    pose_from, pose_to : numpy.ndarray, shape (J, 3)
        Poses (x, y, th) in one world frame (here: odometry).

    Returns
    -------
    tuple of numpy.ndarray
        ``(J, 2)`` points and ``(J, 2, 2)`` covariances.
    """
    world = pose_from[:, :2] + np.einsum('jab,jb->ja', rotation(pose_from[:, 2]), xy)
    moved = np.einsum('jba,jb->ja', rotation(pose_to[:, 2]), world - pose_to[:, :2])
    turn = rotation(pose_from[:, 2] - pose_to[:, 2])
    rotated = turn @ covariances @ np.swapaxes(turn, -1, -2)
    return moved, 0.5 * (rotated + np.swapaxes(rotated, -1, -2))


def control_between(start, end):
    """Control ``(d, dth)`` moving pose ``start`` to ``end`` under eqs. 1-3 (as the robot node).

    Used by tests and the noise estimate; ``d`` is the displacement projected on the start
    heading, ``dth`` the wrapped heading change. Works on arrays of poses, shape (..., 3).
    """
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    dx, dy = end[..., 0] - start[..., 0], end[..., 1] - start[..., 1]
    return np.stack([dx * np.cos(start[..., 2]) + dy * np.sin(start[..., 2]),
                     wrap_angle(end[..., 2] - start[..., 2])], -1)


def predicted_range_bearing(poses, points):
    """Range [m] and bearing [rad] of world points seen from poses; shapes (J, 3), (J, 2) -> (J, 2)."""
    offset = np.asarray(points) - np.asarray(poses)[:, :2]
    return np.stack([np.hypot(offset[:, 0], offset[:, 1]),
                     wrap_angle(np.arctan2(offset[:, 1], offset[:, 0]) - poses[:, 2])], -1)
