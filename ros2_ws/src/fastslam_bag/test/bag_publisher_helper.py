"""Test helper process: publishes known messages for the recorder tests (not a test module).

    python bag_publisher_helper.py --count N [--topics clock,status,...] [--poses P]
        [--watch-ready TOPIC]

Publishes the latched topic at once, waits until each topic's publisher is matched by a
subscription (the recorder's) and the latched message is acknowledged, then publishes
``--count`` messages per topic, round robin, with values derived from the index i (see
:func:`expected_fields`), waits until all are acknowledged and stays alive until
SIGINT/SIGTERM. Prints one line per event, for the test to wait on: ``matched``, ``acked``,
``ready`` (True seen on --watch-ready).
"""
import argparse
import signal

import rclpy
from fastslam_msgs.msg import LandmarkEstimate, LandmarkEstimateArray, RobotStatus
from geometry_msgs.msg import Pose, PoseArray
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool

VOLATILE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

# key: (topic, type name, message class, latched)
TOPICS = {
    'clock': ('/clock', 'rosgraph_msgs/msg/Clock', Clock, False),
    'status': ('/robot1/status', 'fastslam_msgs/msg/RobotStatus', RobotStatus, False),
    'odom': ('/robot1/odom', 'nav_msgs/msg/Odometry', Odometry, False),
    'particles': ('/robot1/particles', 'geometry_msgs/msg/PoseArray', PoseArray, False),
    'ground_truth': ('/landmarks/ground_truth', 'fastslam_msgs/msg/LandmarkEstimateArray',
                     LandmarkEstimateArray, True),
}
LATCHED_LANDMARK_IDS = (3, 7, 11)


def build_message(key: str, i: int, poses: int):
    """Message number i of a topic; :func:`expected_fields` reads it back."""
    if key == 'clock':
        msg = Clock()
        msg.clock.sec = i
        return msg
    if key == 'status':
        return RobotStatus(robot_id='robot1', step=i, particles=poses,
                           effective_sample_size=0.5 * i, resampled=i % 2 == 1,
                           rejected_reasons=['observation_non_finite'], rejected_counts=[i])
    if key == 'odom':
        msg = Odometry(child_frame_id='robot1/base_link')
        msg.pose.pose.position.x = float(i)
        msg.twist.twist.angular.z = -0.25 * i
        return msg
    if key == 'particles':
        msg = PoseArray(poses=[Pose() for _ in range(poses)])
        msg.header.frame_id = f'particles_{i}'
        msg.poses[-1].position.y = float(i)
        return msg
    return LandmarkEstimateArray(source='ground_truth', landmarks=[
        LandmarkEstimate(landmark_id=landmark_id, x=float(landmark_id), y=-1.0,
                         covariance=[1.0, 0.0, 0.0, 1.0], contributing_robots=['robot1'])
        for landmark_id in LATCHED_LANDMARK_IDS])


def expected_fields(key: str, msg) -> int:
    """The index i of a decoded message (rosbags or rclpy), after checking its other fields."""
    if key == 'clock':
        return msg.clock.sec
    if key == 'status':
        assert msg.robot_id == 'robot1' and list(msg.rejected_counts) == [msg.step]
        assert msg.effective_sample_size == 0.5 * msg.step
        assert bool(msg.resampled) == (msg.step % 2 == 1)
        return msg.step
    if key == 'odom':
        i = int(msg.pose.pose.position.x)
        assert msg.child_frame_id == 'robot1/base_link' and msg.twist.twist.angular.z == -0.25 * i
        return i
    if key == 'particles':
        i = int(msg.header.frame_id.split('_')[1])
        assert msg.poses[-1].position.y == float(i)
        return i
    assert [lm.landmark_id for lm in msg.landmarks] == list(LATCHED_LANDMARK_IDS)
    assert msg.landmarks[1].x == 7.0 and list(msg.landmarks[1].covariance) == [1, 0, 0, 1]
    return 0


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--count', type=int, default=0, help='messages per volatile topic')
    parser.add_argument('--topics', default=','.join(TOPICS), help='comma-separated keys')
    parser.add_argument('--poses', type=int, default=3, help='poses per PoseArray')
    parser.add_argument('--watch-ready', help='print "ready" when True arrives here')
    args = parser.parse_args()
    keys = args.topics.split(',')

    rclpy.init()
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.append(True))
    node = rclpy.create_node('bag_publisher_helper')
    if args.watch_ready:
        def on_ready(msg):
            if msg.data:
                print('ready', flush=True)
        node.create_subscription(Bool, args.watch_ready, on_ready, LATCHED)
    publishers = {}
    for key in keys:
        topic, _, message_class, latched = TOPICS[key]
        publishers[key] = node.create_publisher(message_class, topic,
                                                LATCHED if latched else VOLATILE)
        if latched:
            publishers[key].publish(build_message(key, 0, args.poses))
    while not stop and any(p.get_subscription_count() == 0 for p in publishers.values()):
        rclpy.spin_once(node, timeout_sec=0.05)
    for key in keys:  # the latched message reaches the recorder before the stream
        if TOPICS[key][3]:
            publishers[key].wait_for_all_acked(Duration(seconds=20))
    print('matched', flush=True)
    volatile = [key for key in keys if not TOPICS[key][3]]
    for i in range(args.count):
        for key in volatile:
            publishers[key].publish(build_message(key, i, args.poses))
    for publisher in publishers.values():
        publisher.wait_for_all_acked(Duration(seconds=20))
    print('acked', flush=True)
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
