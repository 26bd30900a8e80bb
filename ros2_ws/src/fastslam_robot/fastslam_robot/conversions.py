"""The one module that knows both ROS messages and the FastSLAM core's numpy types.

Everything here is a plain function of messages and arrays: no node, no ``rclpy.init()``.
The builders of the per-step outputs take the message they returned last time (``msg``)
and fill it again: a generated message's constructor builds every nested field's default
first, so building a pose or marker anew costs tens of times more than setting its fields
(publishing serialises the message at once, so it can be refilled after).
"""
import math

import numpy as np
from fastslam_msgs.msg import LandmarkEstimate, LandmarkEstimateArray
from fastslam_util.cdr import SerialisedPath, odometry_fields
# Shared with the other packages (and re-exported for the node).
from fastslam_util.conversions import quaternion_of_yaw, set_pose, stamp_to_seconds, yaw_of
from geometry_msgs.msg import Pose, PoseArray, PoseWithCovarianceStamped, Quaternion
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from .core import Observations

# Marker ellipses span this many standard deviations along each principal axis.
ELLIPSE_SIGMAS = 2.0
# Largest |q.q - 1| of an orientation taken as a rotation (tf2's normalisation tolerance).
QUATERNION_NORM_TOLERANCE = 0.01


def is_unit_quaternion(q: Quaternion) -> bool:
    """True for a quaternion of norm 1 within ``QUATERNION_NORM_TOLERANCE`` (False for NaN)."""
    return abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) <= QUATERNION_NORM_TOLERANCE


def odometry_sample(data: bytes):
    """``(fields, stamp [s], (x, y, th))`` of a serialised ``nav_msgs/Odometry``
    (fastslam_util.cdr.OdometryFields: read from the bytes, as building the message costs
    more than the filter's use of it, at tens of samples a step on real data).

    Raises
    ------
    ValueError
        Bytes that are not a serialised odometry message.
    """
    fields = odometry_fields(data)
    return fields, fields.sec + fields.nanosec * 1e-9, (fields.position[0], fields.position[1],
                                                       yaw_of(fields.orientation))


def observations_from_message(msg) -> Observations:
    """A ``LandmarkObservationArray`` as core :class:`Observations` (not yet validated)."""
    count = len(msg.observations)
    ids = np.fromiter((o.landmark_id for o in msg.observations), dtype=np.int64, count=count)
    xy = np.array([(o.x, o.y) for o in msg.observations], dtype=float).reshape(count, 2)
    has_covariance = np.fromiter((o.has_covariance for o in msg.observations), dtype=bool,
                                 count=count)
    covariances = None
    if has_covariance.any():
        covariances = np.array([o.covariance for o in msg.observations],
                               dtype=float).reshape(count, 2, 2)
    return Observations(ids=ids, xy=xy, covariances=covariances,
                        has_covariance=has_covariance if covariances is not None else None)


def pose_with_covariance_message(mean, covariance, header: Header) -> PoseWithCovarianceStamped:
    """Pose ``(3,)`` with covariance ``(3, 3)`` over ``(x, y, th)`` as the 6x6 ROS layout."""
    msg = PoseWithCovarianceStamped(header=header)
    set_pose(msg.pose.pose, mean)
    full = np.zeros((6, 6))
    index = [0, 1, 5]  # x, y and rotation about z in (x, y, z, roll, pitch, yaw)
    full[np.ix_(index, index)] = covariance
    msg.pose.covariance = full.ravel()
    return msg


def append_path_pose(path: SerialisedPath, mean, stamp):
    """Add the pose estimate ``mean`` (x [m], y [m], th [rad]) stamped ``stamp`` to a robot's
    path, as :func:`set_pose` fills a ``Pose`` (the path is kept serialised: it is re-sent
    whole)."""
    q = quaternion_of_yaw(float(mean[2]))
    path.append(stamp.sec, stamp.nanosec, (float(mean[0]), float(mean[1]), 0.0),
                (q.x, q.y, q.z, q.w))


def particle_cloud_message(poses, header: Header, msg: PoseArray = None) -> PoseArray:
    """Particle poses ``(N, 3)`` as ``geometry_msgs/PoseArray`` (``msg`` refilled if given)."""
    msg = PoseArray() if msg is None else msg
    msg.header = header
    half = 0.5 * poses[:, 2]
    _resize(msg.poses, len(poses), Pose)
    for pose, x, y, sin_half, cos_half in zip(msg.poses, poses[:, 0].tolist(),
                                              poses[:, 1].tolist(), np.sin(half).tolist(),
                                              np.cos(half).tolist()):
        position, orientation = pose.position, pose.orientation
        position.x, position.y = x, y
        orientation.z, orientation.w = sin_half, cos_half
    return msg


def landmark_estimates_message(estimates, header: Header, source: str, step: int,
                               contributing_robots=(),
                               msg: LandmarkEstimateArray = None) -> LandmarkEstimateArray:
    """Core ``LandmarkEstimates`` as ``fastslam_msgs/LandmarkEstimateArray`` (``msg``
    refilled if given)."""
    msg = LandmarkEstimateArray() if msg is None else msg
    msg.header, msg.source, msg.step = header, source, step
    robots = list(contributing_robots)
    _resize(msg.landmarks, len(estimates.ids), LandmarkEstimate)
    for landmark, landmark_id, (x, y), covariance, count in zip(
            msg.landmarks, estimates.ids.tolist(), estimates.means.tolist(),
            estimates.covariances.reshape(-1, 4), estimates.observation_counts.tolist()):
        landmark.landmark_id, landmark.x, landmark.y = landmark_id, x, y
        landmark.covariance, landmark.observation_count = covariance, count
        landmark.contributing_robots = robots
    return msg


def _resize(items: list, count: int, make):
    """Cut ``items`` to ``count`` or extend it with ``make()``."""
    del items[count:]
    items.extend(make() for _ in range(count - len(items)))


def estimate_arrays(msg):
    """Entries of a ``LandmarkEstimateArray`` as arrays.

    Returns
    -------
    tuple of numpy.ndarray
        ``(landmark_ids (K,) int64, means (K, 2), covariances (K, 2, 2))``.
    """
    count = len(msg.landmarks)
    ids = np.fromiter((e.landmark_id for e in msg.landmarks), dtype=np.int64, count=count)
    means = np.array([(e.x, e.y) for e in msg.landmarks], dtype=float).reshape(count, 2)
    covariances = np.array([e.covariance for e in msg.landmarks],
                           dtype=float).reshape(count, 2, 2)
    return ids, means, covariances


def external_estimates(msg):
    """Entries of a fused ``LandmarkEstimateArray`` as plain tuples.

    Yields
    ------
    tuple
        ``(landmark_id, mean (2,), covariance (2, 2), observation_count, contributing_robots)``.
    """
    for landmark in msg.landmarks:
        yield (landmark.landmark_id, np.array([landmark.x, landmark.y]),
               np.asarray(landmark.covariance, dtype=float).reshape(2, 2),
               landmark.observation_count, tuple(landmark.contributing_robots))


def landmark_markers(estimates, header: Header, color=(0.1, 0.4, 0.9),
                     msg: MarkerArray = None) -> MarkerArray:
    """Covariance ellipses (flat cylinders, ELLIPSE_SIGMAS wide) and id labels for RViz
    (``msg``, from an earlier call with the same color, refilled if given)."""
    msg = MarkerArray() if msg is None else msg
    markers = msg.markers
    del markers[2 * len(estimates.ids):]
    while len(markers) < 2 * len(estimates.ids):
        ellipse = Marker(ns='covariance', type=Marker.CYLINDER, action=Marker.ADD,
                         color=ColorRGBA(r=color[0], g=color[1], b=color[2], a=0.5))
        ellipse.scale.z = 0.01
        label = Marker(ns='ids', type=Marker.TEXT_VIEW_FACING, action=Marker.ADD,
                       color=ColorRGBA(r=0.1, g=0.1, b=0.1, a=1.0))
        label.scale.z = 0.25
        markers += [ellipse, label]
    eigenvalues, eigenvectors = np.linalg.eigh(estimates.covariances)
    diameters = 2 * (ELLIPSE_SIGMAS * np.sqrt(np.maximum(eigenvalues[:, ::-1], 0.0)))
    for ellipse, label, landmark_id, (x, y), (major_x, major_y), (major, minor) in zip(
            markers[0::2], markers[1::2], estimates.ids.tolist(), estimates.means.tolist(),
            eigenvectors[:, :, 1].tolist(), diameters.tolist()):
        ellipse.header = label.header = header
        ellipse.id = label.id = landmark_id
        set_pose(ellipse.pose, (x, y, math.atan2(major_y, major_x)))
        ellipse.scale.x, ellipse.scale.y = major, minor
        label.text = str(landmark_id)
        set_pose(label.pose, (x + 0.15, y + 0.15, 0.0))
    return msg
