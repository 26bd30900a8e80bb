"""Message fields <-> plain numbers, shared by every package's own conversions module.

The readers take any message with the fields (rclpy's classes, or those ``rosbags``
decodes from a bag); the builders return rclpy messages.
"""
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, Quaternion

NS_PER_S = 1_000_000_000


def stamp_to_seconds(stamp) -> float:
    """A ``builtin_interfaces/Time`` as seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_to_nanoseconds(stamp) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds (exact)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def seconds_to_stamp(seconds: float) -> Time:
    """Seconds as a ``builtin_interfaces/Time``, rounded to the nanosecond."""
    nanoseconds = round(seconds * 1e9)
    return Time(sec=nanoseconds // NS_PER_S, nanosec=nanoseconds % NS_PER_S)


def yaw_of(q) -> float:
    """Heading [rad] of a quaternion (rotation about z)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_of_yaw(yaw: float) -> Quaternion:
    """A rotation of ``yaw`` [rad] about z."""
    return Quaternion(z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def set_pose(msg: Pose, pose) -> Pose:
    """Set ``msg`` (``geometry_msgs/Pose``, e.g. a field of a message being built) to a planar
    pose ``(x [m], y [m], th [rad])``; filling the Pose a message has already built is
    cheaper than building another."""
    msg.position.x, msg.position.y, msg.position.z = float(pose[0]), float(pose[1]), 0.0
    msg.orientation = quaternion_of_yaw(float(pose[2]))
    return msg
