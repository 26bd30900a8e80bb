"""Transforms on ``/tf`` (``tf2_msgs/msg/TFMessage``), REP 105: ``map -> <robot>/odom`` from
each robot's filter, ``<robot>/odom -> <robot>/base_link`` from whoever plays the robot's
driver (the simulator, the bag player). A robot whose start is unknown has a map frame of its
own, :func:`own_map_frame`, and the broker places it in the fleet frame
(``fleet -> <robot>/map``).

Planar poses ``(x [m], y [m], th [rad])`` throughout; :func:`odometry_correction` is plain
arithmetic, the builders return rclpy messages, and :func:`tf_message_cdr` the serialised
message itself (for a publisher that sends many transforms a step, the bag player).
"""
import math
import struct

from geometry_msgs.msg import Quaternion, TransformStamped
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from .cdr import append_string
from .qos import reliable_keep_last

TF_TOPIC = '/tf'


def own_map_frame(robot_id):
    """``<robot>/map``: the map frame of a robot whose start is unknown (origin at its start)."""
    return f'{robot_id}/map'


def tf_qos(depth):
    """``/tf`` as tf2's broadcasters offer it (reliable, volatile), ``depth`` deep (see
    fastslam_util.qos for why depths are a matter of time)."""
    return reliable_keep_last(depth)


def compose(a, b):
    """The planar transform ``a * b`` (``b`` expressed in ``a``'s frame, then ``a``)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1],
            math.atan2(math.sin(a[2] + b[2]), math.cos(a[2] + b[2])))


def inverse(a):
    """The planar transform ``a^-1``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


def odometry_correction(map_pose, odometry_pose):
    """``map -> odom``: the transform that takes the odometry pose of the base to its
    estimated pose in the map, ``T_map_base * T_odom_base^-1``."""
    return compose(map_pose, inverse(odometry_pose))


def transform_message(parent, child, stamp, pose) -> TransformStamped:
    """``parent -> child`` at ``stamp`` (builtin_interfaces/Time) for a planar ``pose``."""
    message = TransformStamped(header=Header(stamp=stamp, frame_id=parent), child_frame_id=child)
    message.transform.translation.x = float(pose[0])
    message.transform.translation.y = float(pose[1])
    message.transform.rotation = Quaternion(z=math.sin(0.5 * pose[2]), w=math.cos(0.5 * pose[2]))
    return message


def tf_message(transforms) -> TFMessage:
    return TFMessage(transforms=list(transforms))


def tf_message_cdr(transforms) -> bytes:
    """``tf2_msgs/msg/TFMessage`` serialised as rclpy serialises it (plain CDR,
    little-endian) from ``(parent, child, sec, nanosec, translation (x, y, z), rotation
    (x, y, z, w))`` tuples (as fastslam_util.cdr.OdometryFields: an odometry sample's
    transform), without building the message. Alignment counts from after the 4-byte
    encapsulation header."""
    body = bytearray(struct.pack('<I', len(transforms)))
    for parent, child, sec, nanosec, translation, rotation in transforms:
        body.extend(b'\0' * (-len(body) % 4))
        body.extend(struct.pack('<iI', sec, nanosec))
        append_string(body, parent)
        append_string(body, child)
        body.extend(b'\0' * (-len(body) % 8))
        body.extend(struct.pack('<7d', *translation, *rotation))
    return b'\0\1\0\0' + bytes(body)
