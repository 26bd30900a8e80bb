"""A separate process that subscribes late and reports what it got, as JSON (a test helper).

    python latest_probe.py --seconds 30 [--until-file FILE [--then N]] [--until-each]
        /fleet/fused_landmarks /robot1/landmarks /robot1/path /diagnostics

Subscribes as a viewer would (reliable, transient local for all but /diagnostics, depth
1000) and prints, per topic, what each message received says: a LandmarkEstimateArray's
step and size, a Path's pose count, a DiagnosticArray's (name, level, message) statuses.
It stops after --seconds at the latest; before that once --until-file exists and every topic
has had --then more messages since, or (--until-each) once every topic has had one and
SETTLE_S has passed without another (so that a second message would be seen).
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
SETTLE_S = 1.0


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
    parser.add_argument('--then', type=int, default=0,
                        help='with --until-file: and every topic had this many more messages')
    parser.add_argument('--until-each', action='store_true',
                        help='stop once every topic had a message and then none for a while')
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
    at_file = None  # message counts when the file appeared
    last = (0, time.monotonic())  # (messages so far, when the last came)
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        counts = {topic: len(messages) for topic, messages in received.items()}
        if args.until_file and at_file is None and args.until_file.exists():
            at_file = counts
        if at_file is not None and all(counts[t] >= at_file[t] + args.then for t in counts):
            break
        total = sum(counts.values())
        if total != last[0]:
            last = (total, time.monotonic())
        if args.until_each and all(counts.values()) and time.monotonic() - last[1] > SETTLE_S:
            break
    print(json.dumps(received), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
