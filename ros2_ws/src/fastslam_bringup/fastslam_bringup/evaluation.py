"""Metrics of a recorded multi-robot FastSLAM run, computed from its bag alone.

The bag is read once (:func:`read_run`) into a :class:`RunSeries`: per robot the true and
estimated poses at every step, the error of every landmark of the true map after every
step and the final map. :func:`summarize` turns it into the JSON-ready summary;
:func:`save_series` / :func:`load_series` keep the series next to it (``series.npz``) for
the sweep report. Apart from reading the bag (fastslam_bag.bag_io, ROS-free) it needs
numpy, PyYAML for run.yaml, and fastslam_util (its rules, and the stamp and orientation
readers of its conversions, which import the standard message classes).

Matching
--------
* Robots are the names ``R`` of the ``/R/ground_truth`` topics (geometry_msgs/PoseStamped).
* The step of a stamp comes from ``/R/landmark_observations`` and ``/R/landmarks`` (both
  carry ``step`` and that step's stamp). An estimated pose (``/R/pose``) is evaluated at a
  step against the true pose (``/R/ground_truth``) with exactly its header stamp (simulated
  runs); when there is none (real data: ground truth has its own clock), against the true
  pose interpolated linearly between the two samples around the stamp, heading along the
  shorter way, if both exist and are at most ``MAX_TRUTH_GAP_S`` apart; else the step is
  not evaluated. Of several estimates with one stamp (a prediction, then the update) the
  last one logged counts.
* Landmark errors come from the whole map each robot publishes after every step
  (``/R/landmarks``) against the true map (``/landmarks/ground_truth``); a landmark not
  yet in a robot's map has a NaN error at that step.
* A robot whose poses (``/R/pose``) are in another frame than its ground truth estimates in
  its own frame (``R/map``: its start was unknown), whose origin is its start: its poses and
  maps are evaluated moved into the truth's frame by its first true pose (the feeders send
  it at the start), as the offline pipeline does with the true start.
* Only what a robot accepted counts. A robot publishes its map (``/R/landmarks``) after
  every step it runs, with that step's index and its observations' stamp; an observation
  set (``/R/landmark_observations``) is evaluated only if the robot ran it, i.e. published
  a map with the same step and stamp. Any other (one the robot rejected: injected, out of
  order, from the wrong frame, ...) is skipped and counted (``observation_sets_skipped``),
  so it can neither renumber a step nor add a sighting. What each robot itself says it
  rejected, by reason, is its last ``/R/status`` (``rejected_inputs``).
* A landmark is *shared* when two or more robots observe it during the run (from the
  observation sets they ran); ``first_common_landmark_step`` is the first step at which a robot
  observes a landmark another robot observed at an earlier or the same step, i.e. the
  smallest, over landmarks, second-earliest first sighting.

Summary (``summary.json``; ``null`` wherever a value is undefined, never NaN)
------------------------------------------------------------------------------
What the nodes themselves report, from the bag: ``particles``, the count every robot's
statuses give (``/R/status``; null if they differ, each robot's under ``robots.<name>``),
and ``fusion``, the strategy of the broker's status (``/landmark_broker/status``; ``none``
when the bag has robot statuses but no broker's). A bag without such reports (none recorded)
takes them from ``run.yaml``.

Run metadata, copied from ``run.yaml`` when present (else null): ``scenario``, ``seed``,
``fusion_mode``, ``mode``, ``replay_of``, ``wall_s`` [s] (whole run), ``stepping_s`` [s]
(stepping only, without start-up), ``status`` (``complete``, or ``interrupted``: stopped
early, the steps that ran evaluated) and ``start_step`` (a replay from a later step).

``steps``
    ``steps`` of run.yaml, else the number of steps evaluated (last matched step + 1).
``steps_evaluated``
    Highest number of steps with a matched estimated pose over the robots.
``steps_per_s``, ``steps_per_stepping_s``
    ``steps / wall_s`` and ``steps / stepping_s`` [1/s].
``bag``, ``bag_duration_s``
    Path of the bag and the span of the log times [s] of the topics evaluated.
``first_common_landmark_step``, ``shared_landmark_ids``
    As defined above; ``shared_landmark_ids`` sorted ascending.
``landmarks_total``, ``landmarks_covered``
    Landmarks in the true map, and those observed by at least one robot.
``messages``
    Topic name to number of messages in the bag (as its index states).
``nees_bound_95``
    ``{"pose_3dof": 7.8147, "landmark_2dof": 5.9915}``: 95 % chi-square quantiles.
``robots.<name>``
    ``particles``: the count its statuses report (the most frequent, null without one);
    ``pose_steps``: steps with a matched pose; ``pose_rmse_m``, ``heading_rmse_rad``,
    ``max_pose_error_m``, ``final_pose_error_m``, ``final_heading_error_rad`` (absolute,
    wrapped), ``final_step``; ``pose_nees_mean`` (3 dof: x, y, yaw) and
    ``pose_nees_within_95`` (fraction of steps with NEES <= the 3-dof bound);
    ``landmarks_seen`` (distinct landmarks it observed), ``landmarks_mapped`` (in its final
    map), ``landmarks_not_in_true_map`` (final-map ids the true map lacks, not scored);
    ``landmark_rmse_m`` over its final map; ``shared_landmarks_mapped`` and
    ``shared_landmark_rmse_m`` over the shared landmarks of its final map;
    ``landmark_nees_mean`` and ``landmark_nees_within_95`` (2 dof) over its final map;
    ``observation_sets_skipped`` (in the bag, not run by the robot: not evaluated) and
    ``rejected_inputs`` (reason to count, from its last status; null without one).
    ``alignment`` (null unless the broker aligned robots: ``/landmark_broker/alignment``):
    ``fleet_robot`` (whether its frame is the fleet frame), ``first_aligned_step`` and
    ``first_aligned_s`` (stamp [s] of that step), ``steps_aligned``, ``aligned_at_end``;
    against the true transform (from the true starts: the robots' first true poses) at the
    last step, if aligned then, ``final_rotation_error_deg``, ``final_translation_error_m``
    and ``final_transform_nees`` (3 dof); over the aligned steps ``transform_nees_mean`` and
    ``transform_nees_within_95``, and the robot's pose in the fleet frame (its own estimate
    moved by the broker's transform, the transform's covariance added, against the truth
    there): ``fleet_pose_rmse_m``, ``fleet_pose_nees_mean``, ``fleet_pose_within_95`` (null
    for the fleet robot, whose frame is the fleet frame).
    A consistent estimator has a mean NEES of the dof (3 or 2) and 95 % within the bound;
    a larger mean means overconfident covariances.
"""
import collections
import json
import math
import re
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import yaml

from fastslam_bag import bag_io
from fastslam_util.conversions import stamp_to_nanoseconds, yaw_of
from fastslam_util.rules import wrap_angle
from landmark_broker.conversions import alignment_transform
from landmark_broker.core.alignment import (transform_between_poses, transform_error,
                                            transform_estimates, transform_poses)

POSE_NEES_BOUND_95 = 7.814727903251178  # chi-square 95 % quantile, 3 dof
LANDMARK_NEES_BOUND_95 = 5.991464547107979  # chi-square 95 % quantile, 2 dof: -2 ln 0.05
POSE_COVARIANCE_INDICES = [0, 1, 5]  # x, y, yaw rows/columns of the 6x6 pose covariance
# Largest gap [s] between two ground-truth samples to interpolate a true pose between them.
MAX_TRUTH_GAP_S = 0.5
RUN_METADATA_KEYS = ('scenario', 'seed', 'particles', 'fusion', 'fusion_mode', 'mode',
                     'replay_of', 'steps', 'wall_s', 'stepping_s', 'status', 'start_step')
TRUE_MAP_TOPIC = '/landmarks/ground_truth'
BROKER_STATUS = ('/landmark_broker/status', 'fastslam_msgs/msg/BrokerStatus')
ALIGNMENT = ('/landmark_broker/alignment', 'fastslam_msgs/msg/FrameAlignmentArray')
# Per-robot topics read for the metrics, by topic suffix, and the type each must have.
ROBOT_TOPIC_TYPES = {
    'ground_truth': 'geometry_msgs/msg/PoseStamped',
    'pose': 'geometry_msgs/msg/PoseWithCovarianceStamped',
    'landmarks': 'fastslam_msgs/msg/LandmarkEstimateArray',
    'landmark_observations': 'fastslam_msgs/msg/LandmarkObservationArray',
    'status': 'fastslam_msgs/msg/RobotStatus',
}
ROBOT_TOPIC = re.compile(r'^/([^/]+)/(' + '|'.join(ROBOT_TOPIC_TYPES) + r')$')


class EvaluationError(Exception):
    """A bag or run folder that cannot be evaluated; the message names the file."""


# ------------------------------------------------------------------------ bag reading
def _read_bag(bag_path, wanted):
    """Message counts of a bag and its decoded messages of the wanted topics.

    Parameters
    ----------
    bag_path : pathlib.Path
        rosbag2 directory (with metadata.yaml) or a single .mcap file.
    wanted : callable
        ``wanted(topic) -> bool``: decode this topic's messages.

    Returns
    -------
    counts : dict of str to int
        Messages per topic, every topic of the bag.
    messages : iterator of (str, str, int, object)
        Topic, message type, log time [ns] and decoded message, in log-time order.

    Raises
    ------
    EvaluationError
        The bag is missing, truncated or corrupt (also while iterating ``messages``).
    """
    try:
        counts = bag_io.topic_counts(bag_path)
    except Exception as err:  # whatever the file makes the parsers raise: see _bag_error
        raise _bag_error(bag_path, err) from None
    return counts, _decoded_messages(bag_path, [topic for topic in counts if wanted(topic)])


def _decoded_messages(bag_path, topics):
    try:
        yield from bag_io.read_messages(bag_path, topics)
    except Exception as err:  # whatever the file makes the parsers raise: see _bag_error
        raise _bag_error(bag_path, err) from None


def _bag_error(bag_path, err):
    """The EvaluationError for an exception raised while reading a bag.

    Beyond what bag_io classifies (BagError), the parsers of a corrupt file raise almost
    anything: a chunk that does not decompress (ZstdError), a mangled type name in an
    embedded definition (KeyError), CDR lengths that index past the data or allocate
    absurdly (IndexError, OverflowError, MemoryError). Only the reading of the bag is
    guarded this way, so a failure there is the file's, reported with its name.
    """
    if isinstance(err, bag_io.BagError):
        return EvaluationError(str(err))
    return EvaluationError(f'{bag_path}: corrupt bag: {type(err).__name__}: {err}')


def _pose_xyyaw(pose):
    return (pose.position.x, pose.position.y, yaw_of(pose.orientation))


def _estimates(msg):
    """Ids (L,), means (L, 2) [m] and covariances (L, 2, 2) [m^2] of a LandmarkEstimateArray."""
    ids = np.array([entry.landmark_id for entry in msg.landmarks], dtype=np.int64)
    means = np.array([(entry.x, entry.y) for entry in msg.landmarks],
                     dtype=np.float64).reshape(-1, 2)
    covariances = np.array([np.asarray(entry.covariance, dtype=np.float64).reshape(2, 2)
                            for entry in msg.landmarks]).reshape(-1, 2, 2)
    return ids, means, covariances


# ------------------------------------------------------------------------- numerics
MIN_EIGENVALUE_RATIO = 1e-12


def nees(errors, covariances):
    """Normalised estimation error squared e^T P^-1 e of each error.

    Parameters
    ----------
    errors : numpy.ndarray, shape (..., D)
    covariances : numpy.ndarray, shape (..., D, D)
        Symmetric; NEES is NaN where one is not finite or not numerically positive
        definite (smallest eigenvalue at most ``MIN_EIGENVALUE_RATIO`` of the largest: a
        pose covariance collapsed onto one particle cannot be inverted meaningfully).

    Returns
    -------
    numpy.ndarray, shape (...)
    """
    errors = np.asarray(errors, dtype=np.float64)
    covariances = np.asarray(covariances, dtype=np.float64)
    result = np.full(errors.shape[:-1], np.nan)
    usable = np.isfinite(errors).all(-1) & np.isfinite(covariances).all((-2, -1))
    eigenvalues = np.linalg.eigvalsh(covariances[usable])
    usable[usable] = eigenvalues[..., 0] > MIN_EIGENVALUE_RATIO * eigenvalues[..., -1]
    solved = np.linalg.solve(covariances[usable], errors[usable][..., None])[..., 0]
    result[usable] = np.einsum('...i,...i->...', errors[usable], solved)
    return result


def rmse(errors):
    """Root mean square [units of ``errors``] of the finite entries; None if there are none."""
    errors = np.asarray(errors, dtype=np.float64)
    errors = errors[np.isfinite(errors)]
    return float(np.sqrt(np.mean(errors ** 2))) if errors.size else None


def _mean_or_none(values):
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else None


def _fraction_within(values, bound):
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    return float(np.mean(values <= bound)) if values.size else None


# --------------------------------------------------------------------------- series
@dataclass(frozen=True)
class RobotSeries:
    """What one robot did in a run, step by step.

    Attributes
    ----------
    true_path : numpy.ndarray, shape (G, 3)
        Every true pose (x [m], y [m], yaw [rad]) in stamp order, the start pose first.
    steps : numpy.ndarray of int64, shape (K,)
        Steps with both an estimated and a true pose, ascending.
    stamps_s : numpy.ndarray, shape (K,)
        Their stamps [s].
    true_poses, estimated_poses : numpy.ndarray, shape (K, 3)
        (x [m], y [m], yaw [rad]) at those steps.
    pose_covariances : numpy.ndarray, shape (K, 3, 3)
        Covariance of the estimate in (x, y, yaw) [m^2, m rad, rad^2].
    map_steps : numpy.ndarray of int64, shape (S,)
        Steps after which the robot published its map, ascending.
    landmark_errors_m : numpy.ndarray, shape (S, M)
        Distance [m] of each true-map landmark's estimate from the truth; NaN while the
        landmark is not in the map. Columns follow :attr:`RunSeries.landmark_ids`.
    landmark_nees : numpy.ndarray, shape (S, M)
        2-dof NEES of the same estimates; NaN where the error is.
    final_landmark_ids : numpy.ndarray of int64, shape (L,)
        Landmarks of the last published map, as published.
    final_landmark_means : numpy.ndarray, shape (L, 2)
        Their estimated positions [m].
    final_landmark_covariances : numpy.ndarray, shape (L, 2, 2)
        Their covariances [m^2].
    observed_landmark_ids : numpy.ndarray of int64, shape (J,)
        Landmarks the robot observed, ascending.
    first_observed_steps : numpy.ndarray of int64, shape (J,)
        Step of the first observation of each.
    """

    true_path: np.ndarray
    steps: np.ndarray
    stamps_s: np.ndarray
    true_poses: np.ndarray
    estimated_poses: np.ndarray
    pose_covariances: np.ndarray
    map_steps: np.ndarray
    landmark_errors_m: np.ndarray
    landmark_nees: np.ndarray
    final_landmark_ids: np.ndarray
    final_landmark_means: np.ndarray
    final_landmark_covariances: np.ndarray
    observed_landmark_ids: np.ndarray
    first_observed_steps: np.ndarray

    @property
    def position_error_m(self):
        """Distance [m] between estimated and true position at each step, shape (K,)."""
        return np.hypot(*(self.estimated_poses[:, :2] - self.true_poses[:, :2]).T)

    @property
    def heading_error_rad(self):
        """Estimated minus true heading [rad], wrapped to [-pi, pi), shape (K,)."""
        return wrap_angle(self.estimated_poses[:, 2] - self.true_poses[:, 2])

    @property
    def pose_nees(self):
        """3-dof NEES of (x, y, yaw) at each step, shape (K,)."""
        errors = self.estimated_poses - self.true_poses
        errors[:, 2] = wrap_angle(errors[:, 2])
        return nees(errors, self.pose_covariances)


@dataclass(frozen=True)
class AlignmentSeries:
    """Where the broker put one robot's frame in the fleet frame, step by step.

    Attributes
    ----------
    steps : numpy.ndarray of int64, shape (K,)
        Steps fused, ascending.
    stamps_s : numpy.ndarray, shape (K,)
        Their stamps [s].
    aligned : numpy.ndarray of bool, shape (K,)
        Whether the robot was aligned after each.
    transforms : numpy.ndarray, shape (K, 3)
        ``(theta [rad], tx [m], ty [m])`` of its frame in the fleet frame; NaN when not
        aligned.
    covariances : numpy.ndarray, shape (K, 3, 3)
        Their covariances; NaN when not aligned.
    true_transform : numpy.ndarray, shape (3,)
        The truth, from the true origins of its frame and of the fleet frame.
    fleet : numpy.ndarray of bool, shape ()
        Whether its frame is the fleet frame.
    origin : numpy.ndarray, shape (3,)
        The true origin ``(x, y, yaw)`` of its frame in the truth's frame (zeros when its
        frame is the truth's).
    """

    steps: np.ndarray
    stamps_s: np.ndarray
    aligned: np.ndarray
    transforms: np.ndarray
    covariances: np.ndarray
    true_transform: np.ndarray
    fleet: np.ndarray
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class RunSeries:
    """Everything the metrics of a run are computed from.

    Attributes
    ----------
    landmark_ids : numpy.ndarray of int64, shape (M,)
        Landmarks of the true map, ascending.
    landmark_positions : numpy.ndarray, shape (M, 2)
        Their true positions [m].
    robots : dict of str to RobotSeries
        In name order.
    message_counts : dict of str to int
        Messages per topic in the bag.
    bag_duration_s : float
        Span of the log times [s] of the evaluated topics.
    skipped_observations : dict of str to int
        Robot to the number of its observation sets not evaluated: the robot did not run
        them (see the module docstring).
    rejected_inputs : dict of str to dict of str to int
        Robot to what its last status says it rejected, by reason (robots without a
        status are left out).
    reported_particles : dict of str to int
        Robot to the particle count its statuses report, the most frequent one (robots
        without a status are left out).
    fusion_strategy : str or None
        The strategy the broker's status reports; None without a broker status.
    alignments : dict of str to AlignmentSeries
        Per robot the broker aligned (runs with unknown starts), in name order.
    """

    landmark_ids: np.ndarray
    landmark_positions: np.ndarray
    robots: dict
    message_counts: dict
    bag_duration_s: float
    skipped_observations: dict = field(default_factory=dict)
    rejected_inputs: dict = field(default_factory=dict)
    reported_particles: dict = field(default_factory=dict)
    fusion_strategy: str = None
    alignments: dict = field(default_factory=dict)

    def first_sightings(self):
        """Landmark id to ``{robot: first step it observed the landmark}``."""
        sightings = {}
        for name, robot in self.robots.items():
            for landmark_id, step in zip(robot.observed_landmark_ids.tolist(),
                                         robot.first_observed_steps.tolist()):
                sightings.setdefault(landmark_id, {})[name] = step
        return sightings

    @property
    def shared_landmark_ids(self):
        """Landmarks observed by two or more robots, ascending (int64, shape (C,))."""
        return np.array(sorted(landmark_id for landmark_id, by_robot
                               in self.first_sightings().items() if len(by_robot) >= 2),
                        dtype=np.int64)

    def poses_between(self, first_step, end_step=None):
        """The series with each robot's poses of steps in ``[first_step, end_step)`` only
        (the maps stay the run's): pose metrics over a part of a run."""
        def part(robot):
            keep = (robot.steps >= first_step) & (
                True if end_step is None else robot.steps < end_step)
            return replace(
                robot, steps=robot.steps[keep], stamps_s=robot.stamps_s[keep],
                true_poses=robot.true_poses[keep], estimated_poses=robot.estimated_poses[keep],
                pose_covariances=robot.pose_covariances[keep])
        return replace(self, robots={name: part(robot)
                                                 for name, robot in self.robots.items()})

    @property
    def first_common_landmark_step(self):
        """First step a robot observes a landmark another robot observed at that step or
        earlier; None if none does."""
        second_sightings = [sorted(by_robot.values())[1]
                            for by_robot in self.first_sightings().values()
                            if len(by_robot) >= 2]
        return min(second_sightings) if second_sightings else None


def true_poses_at(stamps_ns, truth, max_gap_s=MAX_TRUTH_GAP_S):
    """True poses at stamps: exact where a sample has the stamp, else interpolated.

    Parameters
    ----------
    stamps_ns : sequence of int
        Stamps [ns].
    truth : sequence of (int, (x, y, yaw))
        Ground-truth samples (stamp [ns], pose), any order; of samples sharing a stamp the
        last one counts.
    max_gap_s : float
        Interpolate only between samples at most this far apart [s].

    Returns
    -------
    dict of int to tuple
        Stamp to ``(x, y, yaw)`` for each stamp with a true pose: that of a sample with the
        stamp, or the linear interpolation between the samples just before and just after
        it (yaw along the shorter way, wrapped); stamps outside the samples or in a longer
        gap are left out.
    """
    exact = dict(truth)
    result = {stamp: exact[stamp] for stamp in stamps_ns if stamp in exact}
    others = np.array(sorted(set(stamps_ns) - result.keys()), dtype=np.int64)
    if others.size == 0 or len(exact) < 2:
        return result
    sample_stamps = np.array(sorted(exact), dtype=np.int64)
    poses = np.array([exact[stamp] for stamp in sample_stamps.tolist()], dtype=np.float64)
    after = np.searchsorted(sample_stamps, others)
    usable = (after > 0) & (after < sample_stamps.size)
    before, after, others = after[usable] - 1, after[usable], others[usable]
    span = (sample_stamps[after] - sample_stamps[before]).astype(np.float64)
    usable = span <= max_gap_s * 1e9
    before, after, others, span = before[usable], after[usable], others[usable], span[usable]
    fraction = (others - sample_stamps[before]) / span
    start, end = poses[before], poses[after]
    xy = start[:, :2] + fraction[:, None] * (end[:, :2] - start[:, :2])
    yaw = wrap_angle(start[:, 2] + fraction * wrap_angle(end[:, 2] - start[:, 2]))
    for stamp, (x, y), heading in zip(others.tolist(), xy.tolist(), yaw.tolist()):
        result[stamp] = (x, y, heading)
    return result


def _robot_series(landmark_ids, landmark_positions, truth, estimates, maps, first_seen,
                  step_of_stamp):
    """Assemble one robot's :class:`RobotSeries` from what :func:`read_run` collected."""
    true_by_stamp = true_poses_at([stamp for stamp in estimates if stamp in step_of_stamp],
                                  truth)
    matched = sorted((step_of_stamp[stamp], stamp) for stamp in estimates
                     if stamp in true_by_stamp and stamp in step_of_stamp)
    steps = np.array([step for step, _ in matched], dtype=np.int64)
    stamps = [stamp for _, stamp in matched]
    column = {landmark_id: index for index, landmark_id in enumerate(landmark_ids.tolist())}
    map_steps = np.array(sorted(maps), dtype=np.int64)
    errors = np.full((map_steps.size, landmark_ids.size), np.nan)
    landmark_nees = np.full_like(errors, np.nan)
    for row, step in enumerate(map_steps.tolist()):
        ids, means, covariances = maps[step]
        known = np.array([landmark_id in column for landmark_id in ids.tolist()], dtype=bool)
        columns = [column[landmark_id] for landmark_id in ids[known].tolist()]
        offsets = means[known] - landmark_positions[columns]
        errors[row, columns] = np.hypot(offsets[:, 0], offsets[:, 1])
        landmark_nees[row, columns] = nees(offsets, covariances[known])
    final = maps[map_steps[-1]] if map_steps.size else (
        np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2, 2)))
    observed = sorted(first_seen.items())
    return RobotSeries(
        true_path=np.array([pose for _, pose in sorted(truth)], dtype=np.float64).reshape(-1, 3),
        steps=steps,
        stamps_s=np.array(stamps, dtype=np.float64) * 1e-9,
        true_poses=np.array([true_by_stamp[s] for s in stamps], dtype=np.float64).reshape(-1, 3),
        estimated_poses=np.array([estimates[s][0] for s in stamps],
                                 dtype=np.float64).reshape(-1, 3),
        pose_covariances=np.array([estimates[s][1] for s in stamps],
                                  dtype=np.float64).reshape(-1, 3, 3),
        map_steps=map_steps,
        landmark_errors_m=errors,
        landmark_nees=landmark_nees,
        final_landmark_ids=final[0],
        final_landmark_means=final[1],
        final_landmark_covariances=final[2],
        observed_landmark_ids=np.array([i for i, _ in observed], dtype=np.int64),
        first_observed_steps=np.array([k for _, k in observed], dtype=np.int64),
    )


class RunRecords:
    """What a run's topics say, per robot, gathered for :meth:`series`.

    Filled by :func:`read_run` from a bag, or by anything that runs the cores without one
    (:mod:`fastslam_bringup.offline`). Stamps are integer nanoseconds.
    """

    def __init__(self):
        self.truth, self.estimates, self.maps = {}, {}, {}
        self.step_of_stamp, self.map_stamps = {}, {}
        self.observations = {}  # robot -> [(step, stamp [ns], landmark ids)], as logged
        self.rejected = {}  # robot -> {reason: count}, from its last status
        self.particles = {}  # robot -> Counter of the particle counts its statuses report
        self.fusion_strategy = None  # as the broker's last status says
        self.frames = {}  # robot -> origin (x, y, yaw) of the frame it estimates in
        self.alignments = {}  # robot -> {step: (stamp [ns], transform or None, covariance)}
        self.fleet_robot = None  # whose frame the alignments are in

    def set_frame(self, robot, origin_pose):
        """The robot estimates in its own frame, whose origin is ``origin_pose`` ``(x, y,
        yaw)`` in the truth's frame (its true start, when its start is unknown): its poses
        and maps are evaluated moved into the truth's frame by that exact transform."""
        self.frames[robot] = tuple(float(value) for value in origin_pose)

    def _in_truth_frame(self, robot):
        """The robot's estimates and maps, in the truth's frame (:meth:`set_frame`)."""
        estimates, maps = self.estimates.get(robot, {}), self.maps.get(robot, {})
        if robot not in self.frames:
            return estimates, maps
        transform = transform_between_poses((0.0, 0.0, 0.0), self.frames[robot])
        exact = np.zeros((3, 3))
        moved_estimates = {}
        for stamp, (pose, covariance) in estimates.items():
            poses, covariances = transform_poses(transform, exact, [pose], [covariance])
            moved_estimates[stamp] = (tuple(poses[0].tolist()), covariances[0])
        moved_maps = {step: (ids, *transform_estimates(transform, exact, means, covariances))
                      for step, (ids, means, covariances) in maps.items()}
        return moved_estimates, moved_maps

    def add_alignment(self, fleet_robot, robot, step, stamp_ns, transform=None, covariance=None):
        """Where the broker put ``robot``'s frame in ``fleet_robot``'s after ``step``: the
        transform ``(theta, tx, ty)`` with its (3, 3) covariance, None when not aligned (the
        last one given for a step counts)."""
        self.fleet_robot = fleet_robot
        self.alignments.setdefault(robot, {})[int(step)] = (stamp_ns, transform, covariance)

    def _alignment_series(self, robot):
        """The :class:`AlignmentSeries` of one robot's alignments."""
        rows = sorted(self.alignments[robot].items())
        aligned = np.array([transform is not None for _, (_, transform, _) in rows], dtype=bool)
        transforms = np.full((len(rows), 3), np.nan)
        covariances = np.full((len(rows), 3, 3), np.nan)
        for index, (_, (_, transform, covariance)) in enumerate(rows):
            if transform is not None:
                transforms[index], covariances[index] = transform, covariance
        origin = (0.0, 0.0, 0.0)  # of a frame that is the truth's
        return AlignmentSeries(
            steps=np.array([step for step, _ in rows], dtype=np.int64),
            stamps_s=np.array([stamp for _, (stamp, _, _) in rows], dtype=np.float64) * 1e-9,
            aligned=aligned, transforms=transforms, covariances=covariances,
            true_transform=transform_between_poses(self.frames.get(self.fleet_robot, origin),
                                                   self.frames.get(robot, origin)),
            fleet=np.array(robot == self.fleet_robot),
            origin=np.array(self.frames.get(robot, origin), dtype=np.float64))

    def add_truth(self, robot, stamp_ns, pose):
        """A true pose ``(x, y, yaw)``."""
        self.truth.setdefault(robot, []).append((stamp_ns, tuple(pose)))

    def add_estimate(self, robot, stamp_ns, pose, covariance):
        """An estimated pose ``(x, y, yaw)`` with its (3, 3) covariance."""
        self.estimates.setdefault(robot, {})[stamp_ns] = (tuple(pose), covariance)

    def add_map(self, robot, step, stamp_ns, ids, means, covariances):
        """A robot's whole map after ``step``: ids (L,), means (L, 2), covariances (L, 2, 2)."""
        self.maps.setdefault(robot, {})[int(step)] = (ids, means, covariances)
        self.step_of_stamp.setdefault(robot, {})[stamp_ns] = int(step)
        self.map_stamps.setdefault(robot, []).append((int(step), stamp_ns))

    def add_observations(self, robot, step, stamp_ns, landmark_ids):
        """An observation set of ``step``: the landmarks it holds. It counts only if the
        robot ran it (a map of the same step and stamp, :meth:`add_map`)."""
        self.observations.setdefault(robot, []).append(
            (int(step), stamp_ns, [int(landmark_id) for landmark_id in landmark_ids]))

    def add_rejections(self, robot, reasons, counts):
        """What a robot's status says it rejected so far (the last one counts)."""
        self.rejected[robot] = {str(reason): int(count) for reason, count in zip(reasons, counts)}

    def add_particles(self, robot, particles):
        """The particle count a robot's status reports (0, which no robot runs with, is a
        forged status's and does not count)."""
        if particles > 0:
            self.particles.setdefault(robot, collections.Counter())[int(particles)] += 1

    def accepted_observations(self, robot):
        """``(first_seen, skipped)``: landmark id to the first step the robot observed it,
        over the observation sets it ran, and how many of its sets it did not run."""
        ran = self._map_stamps(robot)
        first_seen, skipped = {}, 0
        for step, stamp_ns, landmark_ids in self.observations.get(robot, []):
            if stamp_ns not in ran.get(step, ()):
                skipped += 1
                continue
            for landmark_id in landmark_ids:
                if step < first_seen.get(landmark_id, step + 1):
                    first_seen[landmark_id] = step
        return first_seen, skipped

    def _map_stamps(self, robot):
        stamps = {}
        for step, stamp_ns in self.map_stamps.get(robot, []):
            stamps.setdefault(step, set()).add(stamp_ns)
        return stamps

    def series(self, true_ids, true_positions, message_counts=None, bag_duration_s=0.0):
        """The :class:`RunSeries` of the records against the true map (any order)."""
        order = np.argsort(true_ids, kind='stable')
        landmark_ids = np.asarray(true_ids)[order]
        landmark_positions = np.asarray(true_positions, dtype=np.float64)[order]
        accepted = {name: self.accepted_observations(name) for name in sorted(self.truth)}
        robots = {name: _robot_series(landmark_ids, landmark_positions, self.truth[name],
                                      *self._in_truth_frame(name), accepted[name][0],
                                      self.step_of_stamp.get(name, {}))
                  for name in sorted(self.truth)}
        return RunSeries(landmark_ids=landmark_ids, landmark_positions=landmark_positions,
                         robots=robots, message_counts=dict(sorted((message_counts or {}).items())),
                         bag_duration_s=bag_duration_s,
                         skipped_observations={name: skipped
                                               for name, (_, skipped) in accepted.items()},
                         rejected_inputs={name: dict(sorted(self.rejected[name].items()))
                                          for name in sorted(self.truth) if name in self.rejected},
                         reported_particles={name: self.particles[name].most_common(1)[0][0]
                                             for name in sorted(self.truth)
                                             if name in self.particles},
                         fusion_strategy=self.fusion_strategy,
                         alignments={name: self._alignment_series(name)
                                     for name in sorted(self.alignments)})


PROGRESS_PERIOD_S = 2.0


def read_run(bag_path, progress=None):
    """Read a run's bag into a :class:`RunSeries`.

    Parameters
    ----------
    bag_path : str or pathlib.Path
        rosbag2 directory (metadata.yaml + .mcap) or a single .mcap file.
    progress : callable, optional
        ``progress(text)`` every ``PROGRESS_PERIOD_S`` while the bag is read.

    Returns
    -------
    RunSeries

    Raises
    ------
    EvaluationError
        The bag cannot be read, or it lacks the true map or any robot's ground truth.
    """
    bag_path = Path(bag_path)
    log_times = []
    true_map = None
    records = RunRecords()
    wanted = (lambda topic: topic in (TRUE_MAP_TOPIC, BROKER_STATUS[0], ALIGNMENT[0])
              or ROBOT_TOPIC.match(topic) is not None)
    frames = {}  # (robot, kind) -> frame of its first pose and ground truth
    counts, messages = _read_bag(bag_path, wanted)
    total = sum(count for topic, count in counts.items() if wanted(topic))
    started = last_report = time.monotonic()
    for topic, msgtype, log_time_ns, msg in messages:
        log_times.append(log_time_ns)
        if progress is not None and len(log_times) % 256 == 0:
            now = time.monotonic()
            if now - last_report >= PROGRESS_PERIOD_S:
                last_report = now
                progress(f'read {len(log_times)} of {total} messages ({now - started:.0f} s)')
        robot_topic = ROBOT_TOPIC.match(topic)
        if (topic, msgtype) == (TRUE_MAP_TOPIC, 'fastslam_msgs/msg/LandmarkEstimateArray'):
            true_map = _estimates(msg)
            continue
        if (topic, msgtype) == BROKER_STATUS:
            records.fusion_strategy = msg.strategy
            continue
        if (topic, msgtype) == ALIGNMENT:
            stamp = stamp_to_nanoseconds(msg.header.stamp)
            for entry in msg.robots:
                records.add_alignment(msg.fleet_robot, entry.robot_id, msg.step, stamp,
                                      *(alignment_transform(entry) if entry.status == 'aligned'
                                        else ()))
            continue
        if robot_topic is None or ROBOT_TOPIC_TYPES[robot_topic.group(2)] != msgtype:
            continue  # e.g. /landmarks/ground_truth, which looks like a robot's
        robot, kind = robot_topic.groups()
        stamp = stamp_to_nanoseconds(msg.header.stamp)
        frames.setdefault((robot, kind), msg.header.frame_id)
        if kind == 'status':
            if hasattr(msg, 'rejected_reasons'):
                records.add_rejections(robot, msg.rejected_reasons, msg.rejected_counts)
                records.add_particles(robot, msg.particles)
        elif kind == 'ground_truth':
            records.add_truth(robot, stamp, _pose_xyyaw(msg.pose))
        elif kind == 'pose':
            covariance = np.asarray(msg.pose.covariance, dtype=np.float64).reshape(6, 6)
            records.add_estimate(robot, stamp, _pose_xyyaw(msg.pose.pose), covariance[
                np.ix_(POSE_COVARIANCE_INDICES, POSE_COVARIANCE_INDICES)])
        elif kind == 'landmarks':
            records.add_map(robot, msg.step, stamp, *_estimates(msg))
        else:
            records.add_observations(robot, msg.step, stamp,
                                     [o.landmark_id for o in msg.observations])
    if true_map is None:
        raise EvaluationError(f'{bag_path}: no true map ({TRUE_MAP_TOPIC}) in the bag')
    if not records.truth:
        raise EvaluationError(f'{bag_path}: no robot ground truth (/<robot>/ground_truth) '
                              'in the bag')
    for robot, truth in records.truth.items():
        if frames.get((robot, 'pose'), frames[robot, 'ground_truth']) != frames[
                robot, 'ground_truth']:  # its own frame, origin at its start (module docstring)
            records.set_frame(robot, min(truth)[1])
    return records.series(true_map[0], true_map[1], counts,
                          (log_times[-1] - log_times[0]) * 1e-9)


# ---------------------------------------------------------------- series.npz on disk
def save_series(series, path):
    """Write ``series`` to ``path`` (a compressed .npz; robot fields keyed ``<robot>.<field>``)."""
    arrays = {
        'landmark_ids': series.landmark_ids,
        'landmark_positions': series.landmark_positions,
        'robot_names': np.array(list(series.robots), dtype=str),
        'message_topics': np.array(list(series.message_counts), dtype=str),
        'message_counts': np.array(list(series.message_counts.values()), dtype=np.int64),
        'bag_duration_s': np.float64(series.bag_duration_s),
        'inputs_json': np.array(json.dumps({'skipped_observations': series.skipped_observations,
                                            'rejected_inputs': series.rejected_inputs,
                                            'reported_particles': series.reported_particles,
                                            'fusion_strategy': series.fusion_strategy})),
        'aligned_robots': np.array(list(series.alignments), dtype=str),
    }
    for name, robot in series.robots.items():
        for field in fields(RobotSeries):
            arrays[f'{name}.{field.name}'] = getattr(robot, field.name)
    for name, alignment in series.alignments.items():
        for field in fields(AlignmentSeries):
            arrays[f'alignment.{name}.{field.name}'] = getattr(alignment, field.name)
    np.savez_compressed(path, **arrays)


def load_series(path):
    """Read a :class:`RunSeries` written by :func:`save_series`.

    Raises
    ------
    EvaluationError
        The file is missing or not a series file.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            robots = {name: RobotSeries(**{field.name: data[f'{name}.{field.name}']
                                           for field in fields(RobotSeries)})
                      for name in data['robot_names'].tolist()}
            alignments = {name: AlignmentSeries(**{
                field.name: data[f'alignment.{name}.{field.name}']
                for field in fields(AlignmentSeries)})
                for name in (data['aligned_robots'].tolist() if 'aligned_robots' in data
                             else [])}
            return RunSeries(
                landmark_ids=data['landmark_ids'],
                landmark_positions=data['landmark_positions'],
                robots=robots,
                message_counts=dict(zip(data['message_topics'].tolist(),
                                        data['message_counts'].tolist())),
                bag_duration_s=float(data['bag_duration_s']),
                alignments=alignments,
                **(json.loads(str(data['inputs_json'])) if 'inputs_json' in data else {}))
    except (OSError, ValueError, KeyError) as err:
        raise EvaluationError(f'{path}: not a readable series file: {err}') from None


# -------------------------------------------------------------------------- summary
def load_run_metadata(run_dir):
    """The mapping in ``run_dir/run.yaml``, or an empty dict if there is none.

    Raises
    ------
    EvaluationError
        run.yaml exists but is not a YAML mapping.
    """
    path = Path(run_dir) / 'run.yaml'
    if not path.is_file():
        return {}
    try:
        metadata = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise EvaluationError(f'{path}: cannot read: {err}') from None
    if metadata is None:
        return {}
    if not isinstance(metadata, dict):
        raise EvaluationError(f'{path}: expected a mapping, got {type(metadata).__name__}')
    return metadata


def _robot_summary(robot, landmark_ids, shared_ids, skipped=0, rejected=None, particles=None):
    position_errors = robot.position_error_m
    heading_errors = robot.heading_error_rad
    pose_nees = robot.pose_nees
    final_errors = np.full(robot.final_landmark_ids.size, np.nan)
    final_nees = np.full(robot.final_landmark_ids.size, np.nan)
    known = np.isin(robot.final_landmark_ids, landmark_ids)
    if robot.map_steps.size:
        columns = np.searchsorted(landmark_ids, robot.final_landmark_ids[known])
        final_errors[known] = robot.landmark_errors_m[-1, columns]
        final_nees[known] = robot.landmark_nees[-1, columns]
    shared = known & np.isin(robot.final_landmark_ids, shared_ids)
    has_poses = robot.steps.size > 0
    return {
        'particles': particles,
        'pose_steps': int(robot.steps.size),
        'final_step': int(robot.steps[-1]) if has_poses else None,
        'pose_rmse_m': rmse(position_errors),
        'heading_rmse_rad': rmse(heading_errors),
        'max_pose_error_m': float(position_errors.max()) if has_poses else None,
        'final_pose_error_m': float(position_errors[-1]) if has_poses else None,
        'final_heading_error_rad': float(abs(heading_errors[-1])) if has_poses else None,
        'pose_nees_mean': _mean_or_none(pose_nees),
        'pose_nees_within_95': _fraction_within(pose_nees, POSE_NEES_BOUND_95),
        'landmarks_seen': int(robot.observed_landmark_ids.size),
        'landmarks_mapped': int(robot.final_landmark_ids.size),
        'landmarks_not_in_true_map': int((~known).sum()),
        'landmark_rmse_m': rmse(final_errors[known]),
        'shared_landmarks_mapped': int(shared.sum()),
        'shared_landmark_rmse_m': rmse(final_errors[shared]),
        'landmark_nees_mean': _mean_or_none(final_nees[known]),
        'landmark_nees_within_95': _fraction_within(final_nees[known], LANDMARK_NEES_BOUND_95),
        'observation_sets_skipped': int(skipped),
        'rejected_inputs': rejected,
    }


def _fleet_frame_poses(alignment, robot):
    """The robot's estimated poses and covariances and its true poses in the fleet frame at
    the aligned steps it has an estimate for: its estimates (evaluated moved into the
    truth's frame by its frame's true origin) moved back into its own frame, then by the
    broker's transform; the truth by the true transform."""
    steps = dict(zip(robot.steps.tolist(), range(len(robot.steps))))
    rows = [(steps[int(step)], transform, covariance) for step, transform, covariance, aligned
            in zip(alignment.steps, alignment.transforms, alignment.covariances,
                   alignment.aligned) if aligned and int(step) in steps]
    if not rows:
        return None
    exact = np.zeros((3, 3))
    to_own = transform_between_poses(alignment.origin, (0.0, 0.0, 0.0))  # truth -> its frame
    index = np.array([row for row, _, _ in rows])
    own, own_covariances = transform_poses(to_own, exact, robot.estimated_poses[index],
                                           robot.pose_covariances[index])
    true_own, _ = transform_poses(to_own, exact, robot.true_poses[index],
                                  np.zeros((len(index), 3, 3)))
    truth, _ = transform_poses(alignment.true_transform, exact, true_own,
                               np.zeros((len(index), 3, 3)))
    moved = [transform_poses(transform, covariance, own[[k]], own_covariances[[k]])
             for k, (_, transform, covariance) in enumerate(rows)]
    return (np.concatenate([pose for pose, _ in moved]),
            np.concatenate([covariance for _, covariance in moved]), truth)


def _alignment_summary(alignment, robot):
    """The ``alignment`` entry of a robot's summary (module docstring), None without one."""
    if alignment is None:
        return None
    aligned = alignment.aligned
    first = int(np.argmax(aligned)) if aligned.any() else None
    summary = {
        'fleet_robot': bool(alignment.fleet),
        'first_aligned_step': None if first is None else int(alignment.steps[first]),
        'first_aligned_s': None if first is None else float(alignment.stamps_s[first]),
        'steps_aligned': int(aligned.sum()),
        'aligned_at_end': bool(aligned.size and aligned[-1]),
        'final_rotation_error_deg': None, 'final_translation_error_m': None,
        'final_transform_nees': None, 'transform_nees_mean': None,
        'transform_nees_within_95': None, 'fleet_pose_rmse_m': None,
        'fleet_pose_nees_mean': None, 'fleet_pose_within_95': None}
    if alignment.fleet or first is None:
        return summary
    errors = np.array([transform_error(transform, covariance, alignment.true_transform)
                       for transform, covariance in zip(alignment.transforms[aligned],
                                                        alignment.covariances[aligned])])
    transform_nees = errors[:, 2]
    summary.update(transform_nees_mean=_mean_or_none(transform_nees),
                   transform_nees_within_95=_fraction_within(transform_nees,
                                                             POSE_NEES_BOUND_95))
    fleet_frame = _fleet_frame_poses(alignment, robot)
    if fleet_frame is not None:
        poses, covariances, truth = fleet_frame
        error = truth - poses
        error[:, 2] = wrap_angle(error[:, 2])
        pose_nees = nees(error, covariances)
        summary.update(fleet_pose_rmse_m=float(np.sqrt(np.mean(np.sum(error[:, :2] ** 2, 1)))),
                       fleet_pose_nees_mean=_mean_or_none(pose_nees),
                       fleet_pose_within_95=_fraction_within(pose_nees, POSE_NEES_BOUND_95))
    if summary['aligned_at_end']:
        summary.update(final_rotation_error_deg=math.degrees(errors[-1, 0]),
                       final_translation_error_m=float(errors[-1, 1]),
                       final_transform_nees=float(errors[-1, 2]))
    return summary


def summarize(series, metadata=None, bag_path=None):
    """The JSON-ready summary of a run (schema: this module's docstring).

    Parameters
    ----------
    series : RunSeries
    metadata : dict, optional
        Contents of run.yaml; only the keys of ``RUN_METADATA_KEYS`` are used.
    bag_path : str or pathlib.Path, optional
        Recorded in ``bag``.

    Returns
    -------
    dict
        Plain JSON types; None where a value is undefined.
    """
    metadata = metadata or {}
    shared_ids = series.shared_landmark_ids
    robots = {name: _robot_summary(robot, series.landmark_ids, shared_ids,
                                   series.skipped_observations.get(name, 0),
                                   series.rejected_inputs.get(name),
                                   series.reported_particles.get(name))
              for name, robot in series.robots.items()}
    for name, robot in robots.items():
        robot['alignment'] = _alignment_summary(series.alignments.get(name),
                                                series.robots[name])
    steps_evaluated = max(robot['pose_steps'] for robot in robots.values())
    final_steps = [robot['final_step'] for robot in robots.values()
                   if robot['final_step'] is not None]
    steps = metadata.get('steps', max(final_steps) + 1 if final_steps else None)
    wall_s, stepping_s = metadata.get('wall_s'), metadata.get('stepping_s')
    covered = set(series.first_sightings())
    summary = {key: metadata.get(key) for key in RUN_METADATA_KEYS}
    summary.update(_reported_settings(series, metadata))
    summary.update({
        'steps': steps,
        'steps_evaluated': steps_evaluated,
        'steps_per_s': steps / wall_s if steps is not None and wall_s else None,
        'steps_per_stepping_s': steps / stepping_s if steps is not None and stepping_s else None,
        'bag': None if bag_path is None else str(bag_path),
        'bag_duration_s': series.bag_duration_s,
        'first_common_landmark_step': series.first_common_landmark_step,
        'shared_landmark_ids': shared_ids.tolist(),
        'landmarks_total': int(series.landmark_ids.size),
        'landmarks_covered': len(covered & set(series.landmark_ids.tolist())),
        'messages': dict(series.message_counts),
        'nees_bound_95': {'pose_3dof': POSE_NEES_BOUND_95,
                          'landmark_2dof': LANDMARK_NEES_BOUND_95},
        'robots': robots,
    })
    return _json_safe(summary)


def _reported_settings(series, metadata):
    """``particles`` and ``fusion`` as the robots and the broker report them (the
    module docstring); run.yaml's for a bag without such reports."""
    counts = set(series.reported_particles.values())
    if not counts:
        return {key: metadata.get(key) for key in ('particles', 'fusion')}
    return {'particles': counts.pop() if len(counts) == 1 else None,
            'fusion': series.fusion_strategy or 'none'}


def _json_safe(value):
    """``value`` with numpy scalars made Python numbers and non-finite floats None."""
    if isinstance(value, dict):
        return {str(key): _json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def write_summary(summary, path):
    """Write ``summary`` as indented JSON (NaN is refused, not written)."""
    Path(path).write_text(json.dumps(summary, indent=2, allow_nan=False) + '\n')
