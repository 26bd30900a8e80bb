"""Controls from odometry: matching odometry poses to observation stamps.

A robot's odometry is a sequence of stamped poses integrated from its commanded motion.
The filter needs the controls ``u = (d, dth)`` of the report's motion model (eqs. 1-3)
between the time it last processed and the stamp of the next observation. Each odometry
increment is one control; an observation that falls between two odometry samples gets a
last, partial control up to the pose interpolated at its stamp.
"""
import bisect
import math

import numpy as np

from .errors import InvalidInputError
from .models import wrap_angle


class InvalidOdometryError(InvalidInputError):
    """An odometry sample that is non-finite, does not advance in time, or jumps."""


def control_between(start, end):
    """The control ``(d, dth)`` that moves ``start`` to ``end`` under eqs. 1-3.

    ``d`` is the displacement projected on the start heading (eqs. 1-2 move along it);
    ``dth`` the wrapped heading change (eq. 3). Exact for odometry integrated with the
    same model, as the simulator's is.

    Parameters
    ----------
    start, end : sequence of float, shape (3,)
        Poses ``(x [m], y [m], th [rad])`` in the odometry frame.

    Returns
    -------
    tuple of float
        ``(d [m], dth [rad])``.
    """
    dx, dy = end[0] - start[0], end[1] - start[1]
    return (dx * math.cos(start[2]) + dy * math.sin(start[2]), wrap_angle(end[2] - start[2]))


def interpolate_pose(t, t_a, pose_a, t_b, pose_b):
    """Pose at time ``t`` on the straight line from ``pose_a`` (time ``t_a``) to ``pose_b``."""
    fraction = (t - t_a) / (t_b - t_a)
    return (pose_a[0] + fraction * (pose_b[0] - pose_a[0]),
            pose_a[1] + fraction * (pose_b[1] - pose_a[1]),
            wrap_angle(pose_a[2] + fraction * wrap_angle(pose_b[2] - pose_a[2])))


class OdometryTrack:
    """Stamped odometry poses, consumed as controls up to requested times.

    The first sample sets the cursor: the time and pose the filter's particles stand at.
    :meth:`controls_until` then returns the controls from the cursor to a later time and
    moves the cursor there.

    Parameters
    ----------
    max_step_distance_m : float
        Largest distance [m] between consecutive samples (the filter's bound on ``|d|``).
    max_step_rotation_rad : float
        Largest ``|dth|`` [rad] between consecutive samples.
    """

    def __init__(self, max_step_distance_m=math.inf, max_step_rotation_rad=math.inf):
        self.max_step_distance_m = max_step_distance_m
        self.max_step_rotation_rad = max_step_rotation_rad
        self._stamps = []
        self._poses = []
        self.cursor_time = None
        self.cursor_pose = None

    @property
    def latest_stamp(self):
        """Stamp [s] of the newest sample, or None before the first."""
        return self._stamps[-1] if self._stamps else None

    def add(self, stamp, pose):
        """Append a sample, or raise with the state unchanged.

        A sample whose motion from the previous one exceeds the bounds would give
        controls the filter rejects, before and after it, so it is rejected here. The
        distance bound applies to the whole displacement: a control only sees its
        projection on the heading, so a sideways jump would otherwise pass.

        Parameters
        ----------
        stamp : float
            Time [s]; must be later than every earlier sample's.
        pose : sequence of float, shape (3,)
            ``(x [m], y [m], th [rad])`` in the odometry frame.

        Raises
        ------
        InvalidOdometryError
            ``odometry_non_finite``, ``odometry_stamp_not_increasing`` or
            ``odometry_jump``.
        """
        pose = tuple(float(v) for v in pose)
        if not (math.isfinite(stamp) and all(math.isfinite(v) for v in pose)):
            raise InvalidOdometryError('odometry_non_finite', f'stamp {stamp}, pose {pose}')
        if self._stamps and stamp <= self._stamps[-1]:
            raise InvalidOdometryError(
                'odometry_stamp_not_increasing', f'stamp {stamp} after {self._stamps[-1]}')
        if self._stamps:
            last = self._poses[-1]
            distance = math.hypot(pose[0] - last[0], pose[1] - last[1])
            rotation = wrap_angle(pose[2] - last[2])
            if distance > self.max_step_distance_m or abs(rotation) > self.max_step_rotation_rad:
                raise InvalidOdometryError(
                    'odometry_jump', f'moved {distance} m and {rotation} rad from {last}, '
                    f'bounds {self.max_step_distance_m} m and {self.max_step_rotation_rad} rad')
        self._stamps.append(stamp)
        self._poses.append(pose)
        if self.cursor_time is None:
            self.cursor_time, self.cursor_pose = stamp, pose

    def covers(self, t):
        """True when odometry reaches time ``t``, so :meth:`controls_until` can serve it."""
        return self.latest_stamp is not None and self.latest_stamp >= t

    def controls_until(self, t):
        """Controls from the cursor to time ``t``; the cursor moves to ``t``.

        Parameters
        ----------
        t : float
            Time [s], not before the cursor and covered by the samples (:meth:`covers`).

        Returns
        -------
        numpy.ndarray, shape (K, 2)
            One ``(d, dth)`` per odometry increment, the last one partial when ``t`` falls
            between two samples. Empty when ``t`` equals the cursor time.
        """
        if not self.covers(t) or t < self.cursor_time:
            raise ValueError(f'time {t} outside [{self.cursor_time}, {self.latest_stamp}]')
        first = bisect.bisect_right(self._stamps, self.cursor_time)
        last = bisect.bisect_right(self._stamps, t)
        controls = []
        pose = self.cursor_pose
        for index in range(first, last):
            controls.append(control_between(pose, self._poses[index]))
            pose = self._poses[index]
        if self._stamps[last - 1] < t:
            # t falls inside the increment [last - 1, last]: a partial control to it.
            before = last - 1
            t_before = self._stamps[before] if before >= first else self.cursor_time
            pose_before = self._poses[before] if before >= first else self.cursor_pose
            end = interpolate_pose(t, t_before, pose_before, self._stamps[last], self._poses[last])
            controls.append(control_between(pose, end))
            pose = end
        self.cursor_time, self.cursor_pose = t, pose
        # Samples before the cursor are no longer needed, but the one at or just before
        # it still anchors the next partial increment's interpolation.
        keep_from = max(0, bisect.bisect_right(self._stamps, t) - 1)
        del self._stamps[:keep_from], self._poses[:keep_from]
        return np.array(controls, dtype=float).reshape(-1, 2)
