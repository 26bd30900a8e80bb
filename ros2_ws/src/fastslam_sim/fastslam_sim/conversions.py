"""The one module of the simulator that knows both ROS messages and the core's numpy types."""
import numpy as np
from fastslam_msgs.msg import (LandmarkEstimate, LandmarkEstimateArray, LandmarkObservation,
                               LandmarkObservationArray)
from fastslam_util.conversions import set_pose
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Header

ZERO_COVARIANCE = np.zeros(4)


def odometry_message(pose, control, step_period_s, header: Header, child_frame: str) -> Odometry:
    """Odometry integrated from the commanded controls; twist = the last control per second."""
    msg = Odometry(header=header, child_frame_id=child_frame)
    set_pose(msg.pose.pose, pose)
    msg.twist.twist.linear.x = float(control[0]) / step_period_s
    msg.twist.twist.angular.z = float(control[1]) / step_period_s
    return msg


def observations_message(robot_id, step, ids, xy, header: Header) -> LandmarkObservationArray:
    """Body-frame observations; noise is the receiver's default Q, so no covariance is set."""
    return LandmarkObservationArray(header=header, robot_id=robot_id, step=step, observations=[
        LandmarkObservation(landmark_id=landmark_id, x=x, y=y)
        for landmark_id, (x, y) in zip(ids.tolist(), xy.tolist())])


def ground_truth_message(pose, header: Header) -> PoseStamped:
    msg = PoseStamped(header=header)
    set_pose(msg.pose, pose)
    return msg


def landmark_map_message(ids, positions, header: Header, step=0) -> LandmarkEstimateArray:
    """The true map: exact positions, zero covariance, source ``ground_truth``."""
    return LandmarkEstimateArray(header=header, source='ground_truth', step=step, landmarks=[
        LandmarkEstimate(landmark_id=landmark_id, x=x, y=y, covariance=ZERO_COVARIANCE)
        for landmark_id, (x, y) in zip(ids.tolist(), positions.tolist())])
