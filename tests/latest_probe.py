"""A separate process that subscribes late and reports what it got, as JSON (a test helper).

    python latest_probe.py --seconds 3 [--until-file FILE] /fleet/fused_landmarks \
        /robot1/landmarks /robot1/path /diagnostics

Subscribes as a viewer would (reliable, transient local for all but /diagnostics, depth
1000) and prints, per topic, what each message received says: a LandmarkEstimateArray's
step and size, a Path's pose count, a DiagnosticArray's (name, level, message) statuses.
"""
import argparse
import json
import time
import pathlib

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from fastslam_msgs.msg import LandmarkEstimateArray
from nav_msgs.msg import Path
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

TYPES = {'/diagnostics': DiagnosticArray}


def summary(message):
    if isinstance(message, LandmarkEstimateArray):
        return {'step': message.step, 'landmarks': len(message.landmarks)}
    if isinstance(message, Path):
        return {'poses': len(message.poses)}
    return [{'name': s.name, 'level': s.level[0], 'message': s.message,
             'values': {kv.key: kv.value for kv in s.values}} for s in message.status]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--until-file', type=pathlib.Path,
                        help='stop (before --seconds) once this file exists')
    parser.add_argument('topics', nargs='+')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('latest_probe')
    received = {topic: [] for topic in args.topics}
    for topic in args.topics:
        message_type = TYPES.get(topic) or (Path if topic.endswith('/path')
                                            else LandmarkEstimateArray)
        qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=(DurabilityPolicy.VOLATILE if topic == '/diagnostics'
                                     else DurabilityPolicy.TRANSIENT_LOCAL))
        node.create_subscription(message_type, topic,
                                 lambda m, t=topic: received[t].append(summary(m)), qos)
    deadline = time.monotonic() + args.seconds
    while time.monotonic() < deadline and not (args.until_file and args.until_file.exists()):
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps(received), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
