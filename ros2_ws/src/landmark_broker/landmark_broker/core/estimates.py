"""Value types: one robot's report of a landmark, and a fused landmark.

Both hold read-only numpy arrays, so a value handed to the node cannot change the
broker's state. They compare by identity (``eq=False``): compare their fields.
"""
import dataclasses

import numpy as np


def read_only_array(values):
    """A float64 copy of ``values`` that cannot be written to."""
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class LandmarkReport:
    """The latest estimate of one landmark accepted from one robot.

    Attributes
    ----------
    mean : numpy.ndarray, shape (2,)
        World-frame position [m].
    covariance : numpy.ndarray, shape (2, 2)
        Covariance [m^2], symmetric positive definite.
    observation_count : int
        Times the robot observed the landmark.
    step : int
        Step of the message that carried the report.
    stamp_s : float
        Stamp of that message [s].
    version : int
        Broker-wide sequence number of the report; a new report has a larger one.
    """

    mean: np.ndarray
    covariance: np.ndarray
    observation_count: int
    step: int
    stamp_s: float
    version: int


@dataclasses.dataclass(frozen=True, eq=False)
class FusedLandmark:
    """The broker's fused estimate of one landmark.

    Attributes
    ----------
    landmark_id : int
        Landmark label, ``>= 0``.
    mean : numpy.ndarray, shape (2,)
        World-frame position [m].
    covariance : numpy.ndarray, shape (2, 2)
        Covariance [m^2], symmetric positive definite.
    observation_count : int
        Sum of the contributors' observation counts.
    contributors : tuple of str
        Sorted ids of the (two or more) robots whose latest reports were fused; the
        robots that should apply this estimate.
    """

    landmark_id: int
    mean: np.ndarray
    covariance: np.ndarray
    observation_count: int
    contributors: tuple[str, ...]
