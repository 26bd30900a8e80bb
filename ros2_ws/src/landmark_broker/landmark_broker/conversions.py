"""The one module of the broker that knows both ROS messages and the core's numpy types."""
import numpy as np
from builtin_interfaces.msg import Time
from fastslam_msgs.msg import (FrameAlignment, FrameAlignmentArray, LandmarkEstimate,
                               LandmarkEstimateArray)
from std_msgs.msg import Header

# (x, y, yaw) of a message from the core's transform (theta, tx, ty).
POSE_ORDER = [1, 2, 0]


def stamp_to_seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def estimate_arrays(msg: LandmarkEstimateArray):
    """A robot's report as ``(ids (K,), means (K, 2), covariances (K, 2, 2), counts (K,))``."""
    count = len(msg.landmarks)
    ids = np.fromiter((e.landmark_id for e in msg.landmarks), dtype=np.int64, count=count)
    means = np.array([(e.x, e.y) for e in msg.landmarks], dtype=float).reshape(count, 2)
    covariances = np.array([e.covariance for e in msg.landmarks], dtype=float).reshape(count, 2, 2)
    counts = np.fromiter((e.observation_count for e in msg.landmarks), dtype=np.int64, count=count)
    return ids, means, covariances, counts


def fused_map_message(fused, header: Header, source: str, step: int) -> LandmarkEstimateArray:
    """The fused map (landmark id -> ``FusedLandmark``) as a ``LandmarkEstimateArray``."""
    landmarks = [
        LandmarkEstimate(landmark_id=int(landmark.landmark_id), x=float(landmark.mean[0]),
                         y=float(landmark.mean[1]), covariance=np.ravel(landmark.covariance),
                         observation_count=int(landmark.observation_count),
                         contributing_robots=list(landmark.contributors))
        for _, landmark in sorted(fused.items())]
    return LandmarkEstimateArray(header=header, source=source, step=step, landmarks=landmarks)


def transform_pose(transform):
    """A core transform ``(theta, tx, ty)`` as the pose ``(x, y, yaw)`` of the robot's frame in
    the fleet frame (what ``/tf`` and FrameAlignment carry)."""
    return tuple(float(value) for value in np.asarray(transform)[POSE_ORDER])


def alignment_transform(entry):
    """A FrameAlignment's transform as the core's ``(theta, tx, ty)`` (3,) with its (3, 3)
    covariance (the inverse of :func:`alignment_message`'s layout)."""
    transform, covariance = np.empty(3), np.empty((3, 3))
    transform[POSE_ORDER] = (entry.x, entry.y, entry.yaw)
    covariance[np.ix_(POSE_ORDER, POSE_ORDER)] = np.reshape(entry.covariance, (3, 3))
    return transform, covariance


def alignment_message(states, frames, header: Header, fleet_robot: str,
                      step: int) -> FrameAlignmentArray:
    """Every robot's alignment (robot id -> ``RobotAlignment``) as a ``FrameAlignmentArray``;
    ``frames``: robot id -> the robot's frame."""
    robots = []
    for robot_id, state in sorted(states.items()):
        aligned = state.status == 'aligned'
        x, y, yaw = transform_pose(state.transform) if aligned else (0.0, 0.0, 0.0)
        covariance = (np.asarray(state.covariance)[np.ix_(POSE_ORDER, POSE_ORDER)] if aligned
                      else np.zeros((3, 3)))
        robots.append(FrameAlignment(
            robot_id=robot_id, frame_id=frames[robot_id], status=state.status,
            shared_landmarks=int(state.shared_count),
            aligned_since_step=-1 if state.aligned_since_step is None
            else int(state.aligned_since_step),
            reason=state.reason or '', x=x, y=y, yaw=yaw,
            covariance=[float(v) for v in np.ravel(covariance)]))
    return FrameAlignmentArray(header=header, fleet_robot=fleet_robot, step=step, robots=robots)
