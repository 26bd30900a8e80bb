"""Channel-filter bookkeeping of ``inverse_covariance`` fusion, for one landmark.

Information fusion adds information matrices, so information that came back from the
broker must not be added again. The broker is the hub of a star of channels, one per
robot (Grime and Durrant-Whyte, 1994, "Data fusion in decentralized sensor networks").

State, in information form (``Y = P^-1`` [m^-2], ``y = Y mu`` [m^-1]):

- the broker's own information ``(Y_b, y_b)`` about the landmark: everything fused so
  far, zero at first;
- per robot ``i``, the channel's common information ``(Y_c_i, y_c_i)``: what the broker
  last sent back to robot ``i``, zero if nothing, and which report of ``i`` was last
  added.

A fusion over the contributors ``S`` (two or more live robots that reported the
landmark):

1. For each ``i`` in ``S`` whose latest report has not been added yet, add its new
   information, its current information minus what it had received::

       Y_b += Y_i - Y_c_i
       y_b += y_i - y_c_i

   A report already added adds nothing: the robot has since adopted ``Y_b``.
2. The fused estimate is ``P = Y_b^-1``, ``mu = P y_b``. It is sent to every ``i`` in
   ``S``, so ``(Y_c_i, y_c_i) = (Y_b, y_b)`` for all of them.

Robots outside ``S`` (stale) keep their channels: one that comes back reports what it
held plus what it observed meanwhile, and only the latter is added. Their information
already in ``Y_b`` stays there, since the robots in ``S`` were sent it. When every
contributor takes part in every fusion all channels hold the same value, the common
information last sent back for the landmark; one channel per robot is what keeps a
robot that missed some fusions from being credited with information it never got.

Exact when (a) each contributor adopts the fused estimate before its next report (the
synchronous protocol: fuse step ``k``, robots apply it, then report ``k + 1``); (b) a
robot applies a fused estimate only if it is among its contributors and holds an
estimate of the landmark from its own observations since it (re)started; (c) what
robots add between fusions is independent between robots, as in the linear-Gaussian
case; (d) observation counts are the robot's own (the broker's restart rules). It does
not follow information that enters a landmark estimate along another path, e.g. through
a robot pose corrected by another fused landmark; use ``covariance_intersection`` when
that matters. A FastSLAM robot's moment-matched estimate after adopting a fused value
may hold slightly less or more information than was sent (particle spread); the
difference is counted as that robot's (possibly negative) new information.

When the assumptions fail (e.g. a robot reported before it adopted the fused estimate,
so ``Y_i - Y_c_i`` is indefinite), ``Y_b`` may stop being positive definite. The fusion
then falls back to covariance intersection of the contributors' latest reports,
restarts the hub and the contributors' channels from that result, and counts the event in
:attr:`ChannelFilter.fallback_count`.

A robot that restarts (see the broker's restart rules) holds none of what it was sent;
:meth:`ChannelFilter.forget` drops its channel so its next report counts in full.
"""
import dataclasses

import numpy as np
from fastslam_util.rules import positive_definite_problem

from .fusion import fuse_covariance_intersection, information_form, moment_form, symmetrised


@dataclasses.dataclass(frozen=True, eq=False)
class _Channel:
    """Common information of the broker and one robot about one landmark."""

    information: np.ndarray  # (2, 2) [m^-2]
    information_vector: np.ndarray  # (2,) [m^-1]
    added_version: int  # version of the robot's last report added to the hub


class ChannelFilter:
    """Hub information and per-robot channels of one landmark (module docstring)."""

    def __init__(self):
        self._information = np.zeros((2, 2))
        self._information_vector = np.zeros(2)
        self._channels = {}
        self.fallback_count = 0

    def fuse(self, reports):
        """Add the contributors' new information and return the fused estimate.

        Parameters
        ----------
        reports : Mapping[str, LandmarkReport]
            Latest report of each contributor, keyed by robot id (two or more).

        Returns
        -------
        mean : numpy.ndarray, shape (2,)
            Fused mean [m].
        covariance : numpy.ndarray, shape (2, 2)
            Fused covariance [m^2], symmetric positive definite.
        """
        information = self._information.copy()
        information_vector = self._information_vector.copy()
        for robot_id in sorted(reports):
            report = reports[robot_id]
            channel = self._channels.get(robot_id)
            if channel is not None and channel.added_version == report.version:
                continue
            robot_information, robot_vector = information_form(report.mean, report.covariance)
            information += robot_information
            information_vector += robot_vector
            if channel is not None:
                information -= channel.information
                information_vector -= channel.information_vector
        information = symmetrised(information)
        if positive_definite_problem(information) is None:
            mean, covariance = moment_form(information, information_vector)
        else:
            self.fallback_count += 1
            ordered = [reports[robot_id] for robot_id in sorted(reports)]
            mean, covariance = fuse_covariance_intersection(
                np.array([report.mean for report in ordered]),
                np.array([report.covariance for report in ordered]))
            information, information_vector = information_form(mean, covariance)
        self._information, self._information_vector = information, information_vector
        for robot_id, report in reports.items():
            self._channels[robot_id] = _Channel(information, information_vector, report.version)
        return mean, covariance

    def forget(self, robot_id):
        """Drop a robot's channel: its next report is new information in full.

        Parameters
        ----------
        robot_id : str
            Robot that restarted or was forgotten.
        """
        self._channels.pop(robot_id, None)
