"""The UTIAS MRCLAM dataset's files: reading a dataset folder (numpy only).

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

:func:`load_dataset` reads a folder into a :class:`Dataset` (rows sorted by time, every
malformed row an :class:`MrclamError` naming its file and line);
:mod:`fastslam_mrclam.mrclam_conversion` turns it into the system's inputs and
:mod:`fastslam_mrclam.mrclam_geometry` holds the kinematics it uses. Nothing here knows
ROS.
"""
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
from fastslam_util.errors import FileError

ROBOT_SUBJECTS = range(1, 6)  # subjects 1-5 are robots
COMMENT_PREFIX = '#'
ROBOT_FILE = re.compile(r'^Robot(\d+)_(Groundtruth|Odometry|Measurement)\.dat$')


class MrclamError(FileError):
    """A dataset folder or file that cannot be read; the message names the file (and line):
    ``MrclamError(path, reason, line=None)``."""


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
