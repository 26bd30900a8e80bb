"""The UTIAS MRCLAM dataset: parsing and conversion into the system's inputs (numpy only).

K. Y. K. Leung, Y. Halpern, T. D. Barfoot, H. H. T. Liu, "The UTIAS Multi-Robot Cooperative
Localization and Mapping Dataset", IJRR 30(8), 2011. Each of its nine dataset folders holds,
after four comment lines per file:

=========================  ==================================================================
``Barcodes.dat``           subject, barcode (subjects 1-5 robots, 6-20 landmarks)
``Landmark_Groundtruth``   subject, x [m], y [m], x std-dev [m], y std-dev [m]
``RobotN_Groundtruth``     time [s], x [m], y [m], orientation [rad] (Vicon, ~100 Hz)
``RobotN_Odometry``        time [s], forward velocity [m/s], angular velocity [rad/s] (~67 Hz)
``RobotN_Measurement``     time [s], barcode, range [m], bearing [rad]
=========================  ==================================================================

:func:`load_dataset` reads a folder into a :class:`Dataset`; :func:`convert` turns it into a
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
import re
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
from fastslam_util.errors import FileError
from fastslam_util.rules import wrap_angle

ROBOT_SUBJECTS = range(1, 6)  # subjects 1-5 are robots
NS_PER_S = 1_000_000_000
DEFAULT_STEP_PERIOD_S = 0.2
DUPLICATE_STAMP_SHIFT_NS = 1_000  # 1 us, see the module docstring
TURN_RATE_MIN_RAD_S = 0.05  # a row commanding |w| above this turns (turn_speed_scale)
COMMENT_PREFIX = '#'
ROBOT_FILE = re.compile(r'^Robot(\d+)_(Groundtruth|Odometry|Measurement)\.dat$')


class MrclamError(FileError):
    """A dataset folder or file that cannot be read; the message names the file (and line):
    ``MrclamError(path, reason, line=None)``."""


# ------------------------------------------------------------------------------ parsing
def seconds_to_ns(seconds):
    """Seconds (float or array) as integer nanoseconds, rounded to the microsecond."""
    return np.round(np.asarray(seconds, dtype=np.float64) * 1e6).astype(np.int64) * 1_000


def read_table(path, columns, integer_columns=()):
    """Rows of an MRCLAM ``.dat`` file: whitespace-separated numbers, ``#`` comment lines.

    Parameters
    ----------
    path : path-like
    columns : int
        Number of values each data row must have.
    integer_columns : sequence of int
        Columns whose values must be integers (e.g. barcodes).

    Returns
    -------
    numpy.ndarray, shape (R, columns), float64
        Values in file order.
    numpy.ndarray, shape (R,), int64
        1-based line number of each row (for messages about a row).

    Raises
    ------
    MrclamError
        The file is missing or unreadable, or a row has the wrong number of values, a value
        that is not a finite number, or a non-integer where an integer belongs.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise MrclamError(path, 'no such file') from None
    except (OSError, UnicodeDecodeError) as err:
        raise MrclamError(path, f'cannot read: {err}') from None
    rows, line_numbers = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith(COMMENT_PREFIX):
            continue
        parts = stripped.split()
        if len(parts) != columns:
            raise MrclamError(path, f'expected {columns} values, found {len(parts)}: '
                                    f'{stripped!r}', number)
        try:
            values = [float(part) for part in parts]
        except ValueError:
            raise MrclamError(path, f'not a number in {stripped!r}', number) from None
        if not all(math.isfinite(value) for value in values):
            raise MrclamError(path, f'non-finite value in {stripped!r}', number)
        for column in integer_columns:
            if values[column] != int(values[column]):
                raise MrclamError(path, f'column {column + 1} must be an integer: '
                                        f'{stripped!r}', number)
        rows.append(values)
        line_numbers.append(number)
    return (np.array(rows, dtype=np.float64).reshape(-1, columns),
            np.array(line_numbers, dtype=np.int64))


@dataclass(frozen=True)
class RobotData:
    """One robot's files, rows sorted by time (stable: equal times keep file order).

    Attributes
    ----------
    name : str
        ``robotN`` for ``RobotN_*.dat``.
    subject : int
        ``N``.
    ground_truth_ns : numpy.ndarray of int64, shape (G,)
    ground_truth : numpy.ndarray, shape (G, 3)
        x [m], y [m], orientation [rad] (as in the file, not wrapped).
    odometry_ns : numpy.ndarray of int64, shape (K,)
        Times of the odometry rows, as in the file (see :func:`strictly_increasing`).
    odometry : numpy.ndarray, shape (K, 2)
        Commanded forward [m/s] and angular [rad/s] velocity.
    measurement_ns : numpy.ndarray of int64, shape (J,)
    measurement_barcodes : numpy.ndarray of int64, shape (J,)
    measurements : numpy.ndarray, shape (J, 2)
        Range [m], bearing [rad].
    unsorted_rows : dict of str to int
        Per file kind (``Groundtruth``, ...), rows whose time was earlier than the row before.
    """

    name: str
    subject: int
    ground_truth_ns: np.ndarray
    ground_truth: np.ndarray
    odometry_ns: np.ndarray
    odometry: np.ndarray
    measurement_ns: np.ndarray
    measurement_barcodes: np.ndarray
    measurements: np.ndarray
    unsorted_rows: Dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Dataset:
    """An MRCLAM dataset folder.

    Attributes
    ----------
    name : str
        Folder name, e.g. ``MRCLAM_Dataset7``.
    barcodes : dict of int to int
        Barcode to subject.
    landmark_ids : numpy.ndarray of int64, shape (L,)
        Landmark subjects of Landmark_Groundtruth.dat, in file order.
    landmark_positions : numpy.ndarray, shape (L, 2)
        x, y [m] in the world frame.
    landmark_std_devs : numpy.ndarray, shape (L, 2)
        x, y standard deviations [m] of the surveyed positions.
    robots : dict of str to RobotData
        The robots read, by name, in subject order.
    """

    name: str
    barcodes: Dict[int, int]
    landmark_ids: np.ndarray
    landmark_positions: np.ndarray
    landmark_std_devs: np.ndarray
    robots: Dict[str, RobotData]


def robot_subjects_in(folder):
    """Subjects ``N`` with all three ``RobotN_*.dat`` files in ``folder``, ascending."""
    kinds = {}
    for path in Path(folder).iterdir():
        match = ROBOT_FILE.match(path.name)
        if match:
            kinds.setdefault(int(match.group(1)), set()).add(match.group(2))
    return sorted(subject for subject, found in kinds.items() if len(found) == 3)


def _sorted_rows(times_ns, *arrays):
    order = np.argsort(times_ns, kind='stable')
    unsorted = int(np.count_nonzero(np.diff(times_ns) < 0))
    return unsorted, times_ns[order], [array[order] for array in arrays]


def read_robot(folder, subject):
    """Read ``Robot<subject>_{Groundtruth,Odometry,Measurement}.dat`` into :class:`RobotData`.

    Raises
    ------
    MrclamError
        A file is missing or malformed.
    """
    folder = Path(folder)
    unsorted = {}
    truth, _ = read_table(folder / f'Robot{subject}_Groundtruth.dat', 4)
    unsorted['Groundtruth'], truth_ns, (truth_values,) = _sorted_rows(
        seconds_to_ns(truth[:, 0]), truth[:, 1:])
    odometry, _ = read_table(folder / f'Robot{subject}_Odometry.dat', 3)
    unsorted['Odometry'], odometry_ns, (odometry_values,) = _sorted_rows(
        seconds_to_ns(odometry[:, 0]), odometry[:, 1:])
    path = folder / f'Robot{subject}_Measurement.dat'
    measured, _ = read_table(path, 4, integer_columns=(1,))
    unsorted['Measurement'], measured_ns, (barcodes, measured_values) = _sorted_rows(
        seconds_to_ns(measured[:, 0]), measured[:, 1].astype(np.int64), measured[:, 2:])
    for kind, times in (('Groundtruth', truth_ns), ('Odometry', odometry_ns)):
        if times.size == 0:
            raise MrclamError(folder / f'Robot{subject}_{kind}.dat', 'no data rows')
    return RobotData(name=f'robot{subject}', subject=subject, ground_truth_ns=truth_ns,
                     ground_truth=truth_values, odometry_ns=odometry_ns,
                     odometry=odometry_values, measurement_ns=measured_ns,
                     measurement_barcodes=barcodes, measurements=measured_values,
                     unsorted_rows=unsorted)


def load_dataset(folder, robots: Optional[Sequence[int]] = None) -> Dataset:
    """Read an MRCLAM dataset folder.

    Parameters
    ----------
    folder : path-like
        E.g. ``MRCLAM_Dataset7``.
    robots : sequence of int, optional
        Robot subjects to read (e.g. ``[1, 2]``); default: every ``RobotN`` with all three
        files in the folder.

    Returns
    -------
    Dataset

    Raises
    ------
    MrclamError
        The folder, a file or a row is missing or malformed, a barcode is listed twice, or a
        robot subject is out of 1-5.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise MrclamError(folder, 'no such dataset folder')
    rows, lines = read_table(folder / 'Barcodes.dat', 2, integer_columns=(0, 1))
    barcodes = {}
    for (subject, barcode), line in zip(rows.astype(np.int64).tolist(), lines.tolist()):
        if barcode in barcodes:
            raise MrclamError(folder / 'Barcodes.dat', f'barcode {barcode} listed twice', line)
        barcodes[barcode] = subject
    landmarks, _ = read_table(folder / 'Landmark_Groundtruth.dat', 5, integer_columns=(0,))
    subjects = robot_subjects_in(folder) if robots is None else sorted(set(robots))
    if not subjects:
        raise MrclamError(folder, 'no RobotN_Groundtruth/Odometry/Measurement.dat files')
    for subject in subjects:
        if subject not in ROBOT_SUBJECTS:
            raise MrclamError(folder, f'robot {subject}: MRCLAM robots are 1-5')
    return Dataset(
        name=folder.resolve().name,
        barcodes=barcodes,
        landmark_ids=landmarks[:, 0].astype(np.int64),
        landmark_positions=landmarks[:, 1:3].copy(),
        landmark_std_devs=landmarks[:, 3:5].copy(),
        robots={f'robot{subject}': read_robot(folder, subject) for subject in subjects})


# ----------------------------------------------------------------------------- geometry
def rotation(theta):
    """Rotation matrices ``[[c, -s], [s, c]]`` of angles ``theta``, shape ``theta.shape + (2, 2)``."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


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


# --------------------------------------------------------------------------- conversion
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


def parse_robot_selection(text: str) -> Tuple[int, ...]:
    """``'1,2'`` or ``'robot1,robot2'`` as robot subjects ``(1, 2)``; ValueError if malformed."""
    subjects = []
    for part in (p.strip() for p in text.split(',')):
        if not part:
            continue
        number = part[len('robot'):] if part.lower().startswith('robot') else part
        if not number.isdigit() or int(number) not in ROBOT_SUBJECTS:
            raise ValueError(f'robot {part!r}: expected 1-5 or robot1-robot5')
        subjects.append(int(number))
    if not subjects:
        raise ValueError('no robots given')
    return tuple(sorted(set(subjects)))
