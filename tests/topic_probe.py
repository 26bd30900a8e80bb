"""A separate process that watches topics and reports what it saw, as JSON (a test helper).

    python topic_probe.py --seconds 30 --until /robot1/odom:501 TOPIC=TYPE[@latched] ...

Prints one JSON object: per topic the message count, the types the graph offers, and each
publisher's offered QoS (reliability, durability, history depth). Stops after --seconds or
once every --until topic reached its count.
"""
import argparse
import importlib
import json
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def message_class(type_name):
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--seconds', type=float, default=30.0)
    parser.add_argument('--until', action='append', default=[], help='TOPIC:COUNT')
    parser.add_argument('topics', nargs='+', help='TOPIC=TYPE, @latched for transient local')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('topic_probe')
    counts, subscriptions = {}, []
    for spec in args.topics:
        topic, _, type_name = spec.partition('=')
        latched = type_name.endswith('@latched')
        qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                         else DurabilityPolicy.VOLATILE)
        counts[topic] = 0
        subscriptions.append(node.create_subscription(
            message_class(type_name.removesuffix('@latched')), topic,
            lambda _msg, t=topic: counts.__setitem__(t, counts[t] + 1), qos))
    until = {t: int(c) for t, _, c in (u.rpartition(':') for u in args.until)}
    graph_of = {}  # topic -> the graph's entry, last read while its publishers were known

    def look_at_graph(topic):
        publishers = node.get_publishers_info_by_topic(topic)
        if topic in graph_of and (not publishers or any(
                p.node_name == '_NODE_NAME_UNKNOWN_' for p in publishers)):
            return  # gone (a node that has finished) or not fully known yet: keep the last
        graph_of[topic] = {
            'types': dict(node.get_topic_names_and_types()).get(topic, []),
            'publishers': [{'node': p.node_name, 'reliability': p.qos_profile.reliability.name,
                            'durability': p.qos_profile.durability.name,
                            'depth': p.qos_profile.depth} for p in publishers]}

    deadline = time.monotonic() + args.seconds
    while time.monotonic() < deadline and any(counts[t] < c for t, c in until.items()):
        rclpy.spin_once(node, timeout_sec=0.05)
        for topic in counts:
            if counts[topic]:  # a message came: its publisher is on the graph
                look_at_graph(topic)
    for topic in counts:
        look_at_graph(topic)
    report = {topic: {'count': counts[topic], **graph_of[topic]} for topic in counts}
    print(json.dumps(report), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
