"""Publish, or receive, one sample of every fastslam_msgs type over DDS (a test helper).

    python dds_exchange.py publish      spins, publishing each sample once (latched)
    python dds_exchange.py subscribe    prints 'received TYPE equal' (or 'received TYPE differs: ...')
                                        per type, exits when all came
"""
import sys

import rclpy
from message_samples import fastslam_message_types, sample
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def topic_of(message_type):
    return f'/exchange/{message_type.__name__}'


def publish(node):
    publishers = []
    for message_type in fastslam_message_types():
        publisher = node.create_publisher(message_type, topic_of(message_type), LATCHED)
        publisher.publish(sample(message_type))
        publishers.append(publisher)
    print('published', flush=True)
    rclpy.spin(node)


def subscribe(node):
    types = fastslam_message_types()
    received = {}

    def on_message(message):
        name = type(message).__name__
        if name not in received:
            # Compare values: CDR padding bytes are not initialised, so bytes may differ.
            received[name] = 'equal' if message == sample(type(message)) else f'differs: {message}'
            print('received', name, received[name], flush=True)

    subscriptions = [node.create_subscription(t, topic_of(t), on_message, LATCHED) for t in types]
    while len(received) < len(types):
        rclpy.spin_once(node, timeout_sec=0.5)
    del subscriptions


def main():
    rclpy.init()
    node = rclpy.create_node(f'dds_exchange_{sys.argv[1]}')
    try:
        {'publish': publish, 'subscribe': subscribe}[sys.argv[1]](node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
