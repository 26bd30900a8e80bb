"""A tiny dataset in the MRCLAM file format with every value known, and bag reading for the tests.

Two robots, two landmarks, rows out of order, a repeated odometry time, a robot sighting,
an unknown barcode and a measurement before the step grid; the expected conversion is
worked out by hand in test_mrclam_import.py.
"""
import math
from pathlib import Path

from conftest import MRCLAM_DATASET7 as DATASET7  # noqa: F401 (the tests' import of it)
from fastslam_util.conversions import stamp_to_nanoseconds, yaw_of  # noqa: F401 (yaw_of: tests)
from rosbags.highlevel import AnyReader

HEADER = ['# UTIAS Multi-Robot Cooperative Localization and Mapping Dataset',
          '# written by the fastslam_mrclam tests',
          '# Data Format:',
          '# columns']

T = 1000.0  # time origin of the small dataset [s]

BARCODES = [(1, 5), (2, 14), (6, 63), (7, 81)]
LANDMARKS = [(6, 2.5, 2.6, 0.001, 0.002), (7, 3.0, 5.0, 0.003, 0.004)]
# Robot1 drives straight at 0.1 m/s from (1, 2, 0), turns at 0.5 rad/s from T + 0.1, stops at
# T + 0.3. Rows are listed out of order (the file has T + 0.3 before T + 0.1).
ROBOT1_ODOMETRY = [(T + 0.0, 0.1, 0.0), (T + 0.3, 0.0, 0.0), (T + 0.1, 0.1, 0.5),
                   (T + 0.5, 0.0, 0.0), (T + 0.7, 0.0, 0.0)]
ROBOT1_TRUTH = [(T - 0.1, 1.0, 2.0, 0.0), (T + 0.0, 1.0, 2.0, 0.0), (T + 0.4, 1.04, 2.0, 0.1),
                (T + 0.2, 1.02, 2.0, 0.05), (T + 0.8, 1.04, 2.0, 0.1)]
ROBOT1_MEASUREMENTS = [
    (T + 0.2, 63, 2.0, 0.3),    # landmark 6 in step 0, moved to the body frame at T + 0.25
    (T + 0.2, 14, 1.5, -0.2),   # robot 2: a sighting at T + 0.2
    (T + 0.6, 81, 3.0, 0.1),    # landmark 7 in step 2, robot still: unchanged
    (T + 0.4, 99, 1.0, 0.0),    # unknown barcode
    (T + 0.0, 63, 2.1, 0.3),    # before the grid start (T + 0.05)
]
# Robot2 stands at (3, 4, pi/2) (one truth row says pi/2 + 2 pi); a repeated odometry time.
ROBOT2_ODOMETRY = [(T + 0.05, 0.0, 0.0), (T + 0.25, 0.0, 0.0), (T + 0.45, 0.0, 0.0),
                   (T + 0.65, 0.0, 0.0), (T + 0.75, 0.0, 0.0), (T + 0.75, 0.0, 0.0)]
ROBOT2_TRUTH = [(T + 0.0, 3.0, 4.0, math.pi / 2), (T + 0.5, 3.0, 4.0, math.pi / 2 + 2 * math.pi),
                (T + 0.3, 3.0, 4.0, math.pi / 2), (T + 0.9, 3.0, 4.0, math.pi / 2)]
ROBOT2_MEASUREMENTS = [
    (T + 0.46, 81, 2.5, -0.4),  # step 2
    (T + 0.45, 63, 1.0, 0.2),   # exactly at the end of step 1
]


def _write(path, rows, formats):
    lines = HEADER + ['  '.join(f.format(v) for f, v in zip(formats, row)) for row in rows]
    path.write_text('\n'.join(lines) + '\n')


def write_small_dataset(folder):
    """Write the small dataset into ``folder`` (created); returns it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _write(folder / 'Barcodes.dat', BARCODES, ['{:d}', '{:d}'])
    _write(folder / 'Landmark_Groundtruth.dat', LANDMARKS, ['{:d}'] + ['{:.6f}'] * 4)
    for subject, odometry, truth, measurements in (
            (1, ROBOT1_ODOMETRY, ROBOT1_TRUTH, ROBOT1_MEASUREMENTS),
            (2, ROBOT2_ODOMETRY, ROBOT2_TRUTH, ROBOT2_MEASUREMENTS)):
        _write(folder / f'Robot{subject}_Odometry.dat', odometry, ['{:.3f}', '{:.3f}', '{:.3f}'])
        _write(folder / f'Robot{subject}_Groundtruth.dat', truth, ['{:.3f}'] + ['{:.8f}'] * 3)
        _write(folder / f'Robot{subject}_Measurement.dat', measurements,
               ['{:.3f}', '{:d}', '{:.3f}', '{:.3f}'])
    return folder


SMALL_CONFIG = """\
measurement_noise:
  range_std_m: 0.05
  range_std_per_m: 0.02
  bearing_std_rad: 0.01
import:
  step_period_s: 0.2
fastslam_node:
  motion_noise: [1.0e-05, 0.0, 0.0, 2.0e-05]
  observation_noise: [0.04, 0.0, 0.0, 0.04]
  max_observation_range_m: 12.0
  num_particles_hint: 7
"""


def read_bag(bag):
    """Every message of a bag with rosbags' AnyReader: topic -> list of (log time [ns], msg)."""
    messages = {}
    with AnyReader([Path(bag)]) as reader:
        for connection in reader.connections:
            messages.setdefault(connection.topic, [])
        for connection, log_time, data in reader.messages():
            messages[connection.topic].append(
                (log_time, reader.deserialize(data, connection.msgtype)))
    return messages


def stamp_ns(msg):
    """A message's stamp [ns]; a TFMessage's is its first transform's."""
    header = msg.transforms[0].header if hasattr(msg, 'transforms') else msg.header
    return stamp_to_nanoseconds(header.stamp)
