"""The UTIAS MRCLAM dataset converted into the system's inputs (numpy only).

:func:`convert` turns a :class:`~fastslam_mrclam.mrclam_files.Dataset` into a
:class:`Conversion`: per robot the odometry poses, ground truth, one landmark observation
set per step and the robot-to-robot sightings, as numpy arrays that
:mod:`fastslam_mrclam.import_mrclam` writes as messages. Nothing here knows ROS.

Conventions of the conversion
-----------------------------
Times
    Kept as integer nanoseconds since the Unix epoch, rounded to the microsecond (the files
    have milliseconds), so step ends are exact. Rows are sorted by time (stable). An
    odometry row whose time equals the previous row's is moved 1 us later (k us for the
    k-th repeat): the robot node needs strictly increasing odometry stamps, and the earlier
    row's command then acts for 1 us instead of 0.
Odometry poses
    Integrated from the commanded velocities with the report's motion model (eqs. 1-3),
    ``x += v dt cos th, y += v dt sin th, th += w dt`` with ``dt`` to the next row,
    starting at the robot's ground-truth pose at its first odometry row (interpolated;
    Vicon runs before and while the robot is still). :func:`control_between` of two
    consecutive poses gives back exactly ``(v dt, w dt)``.
Odometry corrections (``odometry_lag_s``, ``turn_speed_scale``; defaults: none)
    The rows are the commands, not what the wheels did: the robots follow them late, and
    drive slower than commanded while turning. With a lag ``L`` every odometry row is
    taken to act from ``L`` after its time (its stamp is moved so, before the grid is laid),
    and the forward speed of every row that commands a turn (``|w| >`` 0.05 rad/s) is
    multiplied by ``turn_speed_scale``; the poses are integrated from the corrected rows.
    Optionally (defaults 1: off) the forward speed of every other row is multiplied by
    ``straight_speed_scale`` and every row's angular velocity by ``turn_rate_scale``.
Measurement time (``measurement_delay_s``; default 0)
    A measurement stamped ``t`` is taken as made at ``t - measurement_delay_s`` (the camera's
    image is older than its stamp): it is placed in the step of, and moved to the step's end
    from, the odometry pose at that time.
Steps
    The grid starts at ``t0``, the latest first odometry time of the chosen robots, and
    step ``k`` ends at ``t0 + (k + 1) P`` for the step period ``P``. Step 0 covers
    ``[t0, t0 + P]``, step ``k > 0`` covers ``(t0 + k P, t0 + (k + 1) P]``. The last step
    ends no later than the earliest last odometry time of the robots (and within
    ``duration_s`` of ``t0`` if given), so every robot's odometry covers every step end.
Landmark observations
    Each robot gets one observation set per step, stamped at the step's end, holding the
    landmark measurements of the step. A measurement ``(r, b)`` taken at time ``t`` is the
    point ``z = (r cos b, r sin b)`` in the body frame at ``t``, with covariance
    ``J diag(sigma_r^2, sigma_b^2) J^T``, ``J = d(r cos b, r sin b)/d(r, b)``, where
    ``sigma_r = range_std_m + range_std_per_m r`` may grow with range. It is moved
    into the body frame at the step end ``E`` with the robot's own odometry poses
    ``p(t)`` and ``p(E)``: ``z_E = Rot(th_E)^T (p_t - p_E + Rot(th_t) z)``, covariance
    rotated by ``Rot(th_t - th_E)``. What this leaves out is the odometry error over less
    than one step (at most ``P``).
Robot sightings
    A measurement of a robot's barcode (subject 1-5) is not a landmark: it is kept in the
    body frame at its own time, one set per measurement time, with the seen robot's subject
    as its id and the same covariance model.
Accounting
    Measurements of barcodes that Barcodes.dat lacks (or whose subject is neither a robot
    nor a landmark of the true map) and measurements outside the step grid are counted,
    never silently lost: see :class:`RobotConversion`.
"""
import math
from collections import Counter
from dataclasses import dataclass, replace
from typing import Dict, Optional

import numpy as np
from fastslam_util.rules import wrap_angle

from .mrclam_files import ROBOT_SUBJECTS, Dataset, MrclamError, RobotData
from .mrclam_geometry import (integrate_odometry, interpolate_poses, move_to_body_frame,
                              odometry_pose_at, range_bearing_to_xy)

NS_PER_S = 1_000_000_000
DEFAULT_STEP_PERIOD_S = 0.2
DUPLICATE_STAMP_SHIFT_NS = 1_000  # 1 us, see the module docstring
TURN_RATE_MIN_RAD_S = 0.05  # a row commanding |w| above this turns (turn_speed_scale)


def strictly_increasing(times_ns):
    """``times_ns`` (sorted) with each repeat of a time moved 1 us later per repeat.

    Returns
    -------
    numpy.ndarray of int64
        Strictly increasing if no time repeats 1000 times or more.
    int
        Number of rows moved.
    """
    times = np.array(times_ns, dtype=np.int64)
    repeat = np.zeros(times.size, dtype=np.int64)
    for index in np.flatnonzero(np.diff(times) == 0) + 1:  # ascending, so runs accumulate
        repeat[index] = repeat[index - 1] + 1
    return times + repeat * DUPLICATE_STAMP_SHIFT_NS, int(np.count_nonzero(repeat))


@dataclass(frozen=True)
class ConversionOptions:
    """How :func:`convert` cuts and models the data.

    Attributes
    ----------
    step_period_s : float
        Step period ``P`` [s], > 0.
    range_std_m, range_std_per_m, bearing_std_rad : float
        Measurement noise for the observation covariances: the range standard deviation
        is ``range_std_m + range_std_per_m * r`` [m] at range ``r``, the bearing's
        ``bearing_std_rad`` [rad].
    duration_s : float, optional
        Only steps ending within this many seconds of the grid start; default: all.
    max_range_m : float, optional
        Landmark measurements farther than this are dropped (counted); default: none.
    step_end_odometry : bool
        Add an odometry sample at every step end that no row has (see :func:`convert`).
    odometry_lag_s : float
        Delay [s] with which the robots follow their commands (module docstring).
    turn_speed_scale : float
        Factor on the forward speed of turning rows, > 0 (module docstring).
    straight_speed_scale : float
        Factor on the forward speed of the other rows, > 0 (module docstring).
    turn_rate_scale : float
        Factor on every row's angular velocity, > 0 (module docstring).
    measurement_delay_s : float
        How much earlier [s] than its stamp a measurement was made (module docstring).
    """

    step_period_s: float = DEFAULT_STEP_PERIOD_S
    range_std_m: float = 0.1
    range_std_per_m: float = 0.0
    bearing_std_rad: float = 0.05
    duration_s: Optional[float] = None
    max_range_m: Optional[float] = None
    step_end_odometry: bool = False
    odometry_lag_s: float = 0.0
    turn_speed_scale: float = 1.0
    straight_speed_scale: float = 1.0
    turn_rate_scale: float = 1.0
    measurement_delay_s: float = 0.0

    def validate(self):
        """Return ``self``; raise ``ValueError`` naming the first invalid field."""
        if not math.isfinite(self.measurement_delay_s):
            raise ValueError(f'measurement_delay_s must be finite, got {self.measurement_delay_s!r}')
        for name in ('step_period_s', 'range_std_m', 'bearing_std_rad', 'turn_speed_scale',
                     'straight_speed_scale', 'turn_rate_scale'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        for name in ('range_std_per_m', 'odometry_lag_s'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
        for name in ('duration_s', 'max_range_m'):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        return self


@dataclass(frozen=True)
class ObservationSets:
    """Observation sets of one robot, flattened: set ``i`` holds entries ``offsets[i]:offsets[i+1]``.

    Attributes
    ----------
    stamps_ns : numpy.ndarray of int64, shape (S,)
    steps : numpy.ndarray of int64, shape (S,)
    offsets : numpy.ndarray of int64, shape (S + 1,)
    ids : numpy.ndarray of int64, shape (E,)
        Landmark (or seen robot's) subject.
    xy : numpy.ndarray, shape (E, 2)
        Body-frame position [m].
    covariances : numpy.ndarray, shape (E, 2, 2)
        [m^2].
    measurement_ns : numpy.ndarray of int64, shape (E,)
        Time of the measurement each entry came from.
    """

    stamps_ns: np.ndarray
    steps: np.ndarray
    offsets: np.ndarray
    ids: np.ndarray
    xy: np.ndarray
    covariances: np.ndarray
    measurement_ns: np.ndarray

    def __len__(self):
        return int(self.stamps_ns.size)

    def entries(self, index):
        """``(ids, xy, covariances)`` of set ``index``."""
        part = slice(self.offsets[index], self.offsets[index + 1])
        return self.ids[part], self.xy[part], self.covariances[part]


@dataclass(frozen=True)
class RobotConversion:
    """One robot's inputs.

    Attributes
    ----------
    name : str
    odometry_ns : numpy.ndarray of int64, shape (K,)
        Stamps of the odometry messages, strictly increasing.
    odometry_poses : numpy.ndarray, shape (K, 3)
        Integrated poses (x, y, th) in the world frame.
    odometry_velocities : numpy.ndarray, shape (K, 2)
        Commanded (v [m/s], w [rad/s]) in force from each stamp on.
    odometry_rows : numpy.ndarray of bool, shape (K,)
        True for a row of the file, False for a sample added at a step end.
    ground_truth_ns : numpy.ndarray of int64, shape (G,)
    ground_truth : numpy.ndarray, shape (G, 3)
        x, y, th (wrapped) in the world frame.
    landmark_observations : ObservationSets
        One set per step.
    robot_sightings : ObservationSets
        One set per measurement time of a robot barcode.
    counts : dict of str to int
        ``odometry_rows``, ``odometry_rows_written``, ``odometry_stamps_moved`` (repeated
        times), ``step_end_odometry_samples``, ``ground_truth_rows``,
        ``ground_truth_rows_written``, ``measurement_rows``, ``landmark_measurements``
        (written), ``robot_sightings`` (written), ``unknown_barcode_measurements``,
        ``measurements_outside_steps`` (landmark or robot measurements before the grid
        start or after the last step end), ``measurements_beyond_max_range`` and
        ``unsorted_<kind>_rows``. Every measurement row is in exactly one of
        landmark_measurements, robot_sightings, unknown_barcode_measurements,
        measurements_outside_steps, measurements_beyond_max_range.
    unknown_barcodes : collections.Counter
        Barcode (or unmapped subject, as ``subject:N``) to number of measurements.
    """

    name: str
    odometry_ns: np.ndarray
    odometry_poses: np.ndarray
    odometry_velocities: np.ndarray
    odometry_rows: np.ndarray
    ground_truth_ns: np.ndarray
    ground_truth: np.ndarray
    landmark_observations: ObservationSets
    robot_sightings: ObservationSets
    counts: Dict[str, int]
    unknown_barcodes: Counter


@dataclass(frozen=True)
class Conversion:
    """A dataset as the system's inputs (see the module docstring for the conventions).

    Attributes
    ----------
    dataset_name : str
    start_ns : int
        ``t0``, the grid start.
    step_period_ns : int
    step_ends_ns : numpy.ndarray of int64, shape (S,)
        ``t0 + (k + 1) P`` for ``k = 0..S-1``.
    robots : dict of str to RobotConversion
    landmark_ids : numpy.ndarray of int64, shape (L,)
    landmark_positions : numpy.ndarray, shape (L, 2)
    landmark_covariances : numpy.ndarray, shape (L, 2, 2)
        ``diag(std_x^2, std_y^2)`` from the survey.
    options : ConversionOptions
    """

    dataset_name: str
    start_ns: int
    step_period_ns: int
    step_ends_ns: np.ndarray
    robots: Dict[str, RobotConversion]
    landmark_ids: np.ndarray
    landmark_positions: np.ndarray
    landmark_covariances: np.ndarray
    options: ConversionOptions

    @property
    def steps(self) -> int:
        return int(self.step_ends_ns.size)

    @property
    def duration_s(self) -> float:
        """Span of the step grid [s]."""
        return self.steps * self.step_period_ns / NS_PER_S


def step_grid(dataset: Dataset, step_period_ns: int, duration_s: Optional[float] = None):
    """``(t0, step ends)`` [ns] of the shared step grid of the dataset's robots.

    Raises
    ------
    MrclamError
        The robots' odometry has no common span of at least one step.
    """
    start = max(int(robot.odometry_ns[0]) for robot in dataset.robots.values())
    end = min(int(robot.odometry_ns[-1]) for robot in dataset.robots.values())
    if duration_s is not None:
        end = min(end, start + int(round(duration_s * NS_PER_S)))
    steps = (end - start) // step_period_ns
    if steps < 1:
        raise MrclamError(dataset.name, 'the robots\' odometry has no common span of one step '
                                        f'({(end - start) / NS_PER_S:.3f} s)')
    return start, start + step_period_ns * np.arange(1, steps + 1, dtype=np.int64)


def _observation_sets(stamps_ns, steps, set_index, ids, xy, covariances, measurement_ns):
    """Group entries by ``set_index`` (ascending, entries already in order) into sets."""
    counts = np.bincount(set_index, minlength=stamps_ns.size) if set_index.size else \
        np.zeros(stamps_ns.size, dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return ObservationSets(stamps_ns=stamps_ns.astype(np.int64), steps=steps.astype(np.int64),
                           offsets=offsets, ids=ids.astype(np.int64), xy=xy.reshape(-1, 2),
                           covariances=covariances.reshape(-1, 2, 2),
                           measurement_ns=measurement_ns.astype(np.int64))


def _convert_robot(robot: RobotData, start_ns, step_ends_ns, step_period_ns, landmark_ids,
                   barcodes, options: ConversionOptions, trim: bool):
    counts = {f'unsorted_{kind.lower()}_rows': n for kind, n in robot.unsorted_rows.items()}
    last_end = int(step_ends_ns[-1])
    odometry_ns, moved = strictly_increasing(robot.odometry_ns)
    velocities = robot.odometry
    truth_ns, truth = robot.ground_truth_ns, robot.ground_truth
    counts.update(odometry_rows=int(odometry_ns.size), odometry_stamps_moved=moved,
                  ground_truth_rows=int(truth_ns.size), measurement_rows=int(robot.measurement_ns.size))
    if trim:
        # Keep rows up to the first one at or after the last step end (odometry then
        # reaches it, and ground truth brackets it).
        keep = min(int(np.searchsorted(odometry_ns, last_end, side='left')) + 1, odometry_ns.size)
        odometry_ns, velocities = odometry_ns[:keep], velocities[:keep]
        keep = min(int(np.searchsorted(truth_ns, last_end, side='left')) + 1, truth_ns.size)
        truth_ns, truth = truth_ns[:keep], truth[:keep]
    origin = odometry_ns[0]  # seconds relative to it keep full precision
    times_s = (odometry_ns - origin) / NS_PER_S
    start_pose = interpolate_poses([odometry_ns[0]], truth_ns, truth)[0]
    poses = integrate_odometry(times_s, velocities, start_pose)
    rows = np.ones(odometry_ns.size, dtype=bool)

    def pose_at(t_ns):
        return odometry_pose_at((np.asarray(t_ns, dtype=np.int64) - origin) / NS_PER_S,
                                times_s, velocities, poses)

    # Measurements: classify, then place each in a step (or count it as outside).
    t_ns = robot.measurement_ns
    subjects = np.array([barcodes.get(int(b), -1) for b in robot.measurement_barcodes],
                        dtype=np.int64)
    is_robot = np.isin(subjects, list(ROBOT_SUBJECTS))
    is_landmark = np.isin(subjects, landmark_ids)
    unknown = ~(is_robot | is_landmark)
    unknown_barcodes = Counter(
        int(b) if subjects[i] < 0 else f'subject:{int(subjects[i])}'
        for i, b in enumerate(robot.measurement_barcodes.tolist()) if unknown[i])
    inside = (t_ns >= start_ns) & (t_ns <= last_end)
    step_of = np.maximum(0, -((start_ns - t_ns) // step_period_ns) - 1)  # ceil((t - t0)/P) - 1
    ranges, bearings = robot.measurements[:, 0], robot.measurements[:, 1]
    too_far = np.zeros(t_ns.size, dtype=bool)
    if options.max_range_m is not None:
        too_far = is_landmark & inside & (ranges > options.max_range_m)
    xy, covariances = range_bearing_to_xy(
        ranges, bearings, options.range_std_m + options.range_std_per_m * ranges,
        options.bearing_std_rad)

    landmark = np.flatnonzero(is_landmark & inside & ~too_far)
    steps = step_of[landmark]
    moved_xy, moved_cov = move_to_body_frame(
        xy[landmark], covariances[landmark], pose_at(t_ns[landmark]),
        pose_at(step_ends_ns[steps]))
    landmark_sets = _observation_sets(
        step_ends_ns, np.arange(step_ends_ns.size), steps, subjects[landmark], moved_xy,
        moved_cov, t_ns[landmark])

    sighting = np.flatnonzero(is_robot & inside)
    sighting_times, set_index = np.unique(t_ns[sighting], return_inverse=True)
    set_index = set_index.reshape(-1)
    sighting_steps = np.maximum(0, -((start_ns - sighting_times) // step_period_ns) - 1)
    sighting_sets = _observation_sets(
        sighting_times, sighting_steps, set_index, subjects[sighting], xy[sighting],
        covariances[sighting], t_ns[sighting])

    added = 0
    if options.step_end_odometry:
        missing = step_ends_ns[~np.isin(step_ends_ns, odometry_ns)]
        added = int(missing.size)
        if added:
            order_ns = np.concatenate([odometry_ns, missing])
            order = np.argsort(order_ns, kind='stable')
            row_index = np.searchsorted(odometry_ns, missing, side='right') - 1
            odometry_ns = order_ns[order]
            poses = np.concatenate([poses, pose_at(missing)])[order]
            velocities = np.concatenate([velocities, velocities[row_index]])[order]
            rows = np.concatenate([rows, np.zeros(added, dtype=bool)])[order]
    counts.update(
        odometry_rows_written=int(rows.sum()), step_end_odometry_samples=added,
        ground_truth_rows_written=int(truth_ns.size),
        landmark_measurements=int(landmark.size), robot_sightings=int(sighting.size),
        unknown_barcode_measurements=int(unknown.sum()),
        measurements_outside_steps=int(np.count_nonzero(~unknown & ~inside)),
        measurements_beyond_max_range=int(too_far.sum()))
    return RobotConversion(
        name=robot.name, odometry_ns=odometry_ns, odometry_poses=poses,
        odometry_velocities=velocities, odometry_rows=rows, ground_truth_ns=truth_ns,
        ground_truth=np.column_stack([truth[:, :2], wrap_angle(truth[:, 2])]),
        landmark_observations=landmark_sets, robot_sightings=sighting_sets, counts=counts,
        unknown_barcodes=unknown_barcodes)


def corrected_odometry(robot: RobotData, lag_s, turn_speed_scale, straight_speed_scale=1.0,
                       turn_rate_scale=1.0) -> RobotData:
    """``robot`` with its odometry rows ``lag_s`` later, speeds and turn rates scaled (module
    docstring)."""
    odometry = robot.odometry.copy()
    turning = np.abs(odometry[:, 1]) > TURN_RATE_MIN_RAD_S
    odometry[turning, 0] *= turn_speed_scale
    odometry[~turning, 0] *= straight_speed_scale
    odometry[:, 1] *= turn_rate_scale
    return replace(robot, odometry_ns=robot.odometry_ns + int(round(lag_s * NS_PER_S)),
                   odometry=odometry)


def delayed_measurements(robot: RobotData, delay_s) -> RobotData:
    """``robot`` with its measurement times ``delay_s`` earlier (module docstring)."""
    return replace(robot, measurement_ns=robot.measurement_ns - int(round(delay_s * NS_PER_S)))


def convert(dataset: Dataset, options: ConversionOptions = ConversionOptions()) -> Conversion:
    """Turn a dataset into per-robot inputs on a shared step grid (module docstring).

    Parameters
    ----------
    dataset : Dataset
    options : ConversionOptions
        With ``duration_s`` set, rows after the first one at or after the last step end
        are left out (odometry still reaches the last step end, ground truth brackets it);
        otherwise every row is kept. With ``step_end_odometry``, every step end without an
        odometry row gets a sample with the pose of the motion model of the row in
        progress (:func:`odometry_pose_at`) and that row's velocities, for a replay that
        delivers a step's inputs only up to its end stamp.

    Returns
    -------
    Conversion

    Raises
    ------
    MrclamError
        No common odometry span of one step.
    ValueError
        Invalid options.
    """
    options.validate()
    if (options.odometry_lag_s or options.turn_speed_scale != 1.0
            or options.straight_speed_scale != 1.0 or options.turn_rate_scale != 1.0):
        dataset = replace(dataset, robots={
            name: corrected_odometry(robot, options.odometry_lag_s, options.turn_speed_scale,
                                     options.straight_speed_scale, options.turn_rate_scale)
            for name, robot in dataset.robots.items()})
    if options.measurement_delay_s:
        dataset = replace(dataset, robots={
            name: delayed_measurements(robot, options.measurement_delay_s)
            for name, robot in dataset.robots.items()})
    period_ns = int(round(options.step_period_s * NS_PER_S))
    start_ns, step_ends_ns = step_grid(dataset, period_ns, options.duration_s)
    robots = {name: _convert_robot(robot, start_ns, step_ends_ns, period_ns,
                                   dataset.landmark_ids, dataset.barcodes, options,
                                   trim=options.duration_s is not None)
              for name, robot in dataset.robots.items()}
    std = dataset.landmark_std_devs
    covariances = np.zeros((std.shape[0], 2, 2))
    covariances[:, 0, 0], covariances[:, 1, 1] = std[:, 0] ** 2, std[:, 1] ** 2
    return Conversion(dataset_name=dataset.name, start_ns=start_ns, step_period_ns=period_ns,
                      step_ends_ns=step_ends_ns, robots=robots,
                      landmark_ids=dataset.landmark_ids.copy(),
                      landmark_positions=dataset.landmark_positions.copy(),
                      landmark_covariances=covariances, options=options)
