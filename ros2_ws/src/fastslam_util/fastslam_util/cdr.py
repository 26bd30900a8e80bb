"""Fields read straight from CDR bytes, and messages written as them, where building the
whole rclpy message would cost more than the work done with it: the bag player's index and
transforms (hundreds of thousands of messages), a robot's odometry (tens of samples per step
on real data) and its path (re-sent whole, thousands of poses on real data).

Plain CDR (XCDR1) as Fast DDS and rosbag2 write it: a 4-byte encapsulation header (its
second byte says the byte order), then the fields, each aligned to its size counted from
after that header; a string is a uint32 length (with the terminating NUL) and its bytes.
"""
import collections
import struct

Quaternion = collections.namedtuple('Quaternion', ('x', 'y', 'z', 'w'))
# The leading fields of nav_msgs/Odometry; the order tf.tf_message_cdr takes a transform in.
OdometryFields = collections.namedtuple(
    'OdometryFields', ('frame_id', 'child_frame_id', 'sec', 'nanosec', 'position', 'orientation'))


def stamped_strings(data, count):
    """``(byte order, the first count strings after a header's stamp, where they end)`` of a
    message that starts with a ``std_msgs/Header``; the position is relative to the end of
    the encapsulation header.

    Raises
    ------
    ValueError
        Not plain CDR, or too short.
    """
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError('not plain CDR (XCDR1) data')
    order = '<' if data[1] == 1 else '>'
    position, strings = 8, []
    try:
        for _ in range(count):
            position = (position + 3) & ~3
            (length,) = struct.unpack_from(f'{order}I', data, 4 + position)
            if 4 + position + 4 + length > len(data):
                raise ValueError('a string runs past the end of the data')
            text = bytes(data[4 + position + 4:4 + position + 4 + length])
            strings.append(text.rstrip(b'\0').decode('utf-8', errors='replace'))
            position += 4 + length
    except struct.error as error:
        raise ValueError(f'truncated CDR data: {error}') from None
    return order, strings, position


def append_string(buffer, text):
    """Append a string to CDR bytes being built (``bytearray`` after the encapsulation
    header): 4-aligned, its uint32 length with the NUL, its bytes, the NUL."""
    buffer.extend(b'\0' * (-len(buffer) % 4))
    data = text.encode()
    buffer.extend(struct.pack('<I', len(data) + 1))
    buffer.extend(data)
    buffer.append(0)


def odometry_fields(data):
    """:data:`OdometryFields` of a serialised ``nav_msgs/Odometry``: the header (stamp,
    frame), the child frame, and the pose's position and orientation (seven float64,
    8-aligned).

    Raises
    ------
    ValueError
        Not plain CDR, or too short.
    """
    order, (frame_id, child_frame_id), position = stamped_strings(data, 2)
    position = (position + 7) & ~7
    try:
        sec, nanosec = struct.unpack_from(f'{order}iI', data, 4)
        values = struct.unpack_from(f'{order}7d', data, 4 + position)
    except struct.error as error:
        raise ValueError(f'truncated CDR data: {error}') from None
    return OdometryFields(frame_id, child_frame_id, sec, nanosec, values[:3],
                          Quaternion(*values[3:]))


class SerialisedPath:
    """A ``nav_msgs/Path`` kept serialised (plain CDR, little-endian: rclpy's bytes, but for
    the padding, which rclpy leaves unset and this zeroes), one pose appended at a time:
    re-sending a path re-converts every pose it holds, but kept as bytes a new pose costs its
    own 72 bytes and the message one copy.

    Every pose's header has the path's frame. In plain CDR a pose's seven float64 are
    8-aligned and each pose ends 8-aligned, so every pose after the first has the same layout
    (its "canonical" one, as from an 8-aligned offset); only the first may need other padding,
    and :meth:`data` lays it out where it falls.

    Parameters
    ----------
    frame_id : str
        The path's frame and its poses'.
    max_poses : int
        Poses kept, the latest; 0: all.
    """

    def __init__(self, frame_id, max_poses=0):
        self.max_poses = max_poses
        self.stamp = (0, 0)  # (sec, nanosec) of the path's header
        frame = bytearray()
        append_string(frame, frame_id)
        self._frame = bytes(frame)
        self._pose_size = len(self._pose_bytes(0, 0, 0, (0.0,) * 7))
        self._poses = bytearray()  # every pose, canonical layout
        self.count = 0

    def _pose_bytes(self, offset, sec, nanosec, values):
        """One ``geometry_msgs/PoseStamped`` laid out from ``offset`` (4-aligned)."""
        pose = bytearray(struct.pack('<iI', sec, nanosec))
        pose.extend(self._frame)
        pose.extend(b'\0' * (-(offset + len(pose)) % 8))
        pose.extend(struct.pack('<7d', *values))
        return pose

    def append(self, sec, nanosec, position, orientation):
        """Add a pose stamped ``(sec, nanosec)``: position (x, y, z) [m], orientation
        quaternion (x, y, z, w); the oldest goes beyond ``max_poses``."""
        self._poses.extend(self._pose_bytes(0, sec, nanosec, (*position, *orientation)))
        self.count += 1
        if 0 < self.max_poses < self.count:
            del self._poses[:self._pose_size]
            self.count -= 1

    def data(self):
        """The serialised message, with the header stamp :attr:`stamp`."""
        body = bytearray(struct.pack('<iI', *self.stamp))
        body.extend(self._frame)
        body.extend(b'\0' * (-len(body) % 4))
        body.extend(struct.pack('<I', self.count))
        if self.count and len(body) % 8:
            first = self._poses[:self._pose_size]
            sec, nanosec = struct.unpack_from('<iI', first)
            body.extend(self._pose_bytes(len(body), sec, nanosec,
                                         struct.unpack_from('<7d', first, len(first) - 56)))
            body.extend(memoryview(self._poses)[self._pose_size:])
        else:
            body.extend(self._poses)
        return b'\0\1\0\0' + bytes(body)
