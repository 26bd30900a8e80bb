"""The one module of the broker that knows both ROS messages and the core's numpy types."""
import numpy as np
from builtin_interfaces.msg import Time
from fastslam_msgs.msg import LandmarkEstimate, LandmarkEstimateArray
from std_msgs.msg import Header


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
