"""Live view of a running system in Foxglove, without a full ROS install.

    ros2 run fastslam_bringup foxglove_live --ros-args -p port:=8765
    run_scenario --scenario paper_two_robots --live 8765 --rate-hz 20

Serves every topic of the ROS graph (on this ROS_DOMAIN_ID) on a Foxglove WebSocket server
(the foxglove-sdk package): each topic is subscribed raw and its messages are forwarded as
they came, CDR, on a channel whose schema is the type's full ros2msg definition (the
message's own and those it uses, as rosbag2 embeds them), so the Foxglove app at
ws://localhost:PORT decodes every type, the workspace's fastslam_msgs included. New topics
are picked up as they appear. A latched topic's last message (a map, a path, the true
map: transient local, published when it changes) is sent again to each client that
subscribes, as a late ROS subscriber gets it. A client connects with the WebSocket
subprotocol foxglove.sdk.v1 (what the Foxglove app offers).
"""
import importlib
import sys
import threading

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from fastslam_util.node import run_node
from fastslam_util.parameters import declare_parameters, descriptor

LIVE_PARAMETERS = [
    ('port', 8765, descriptor('TCP port of the Foxglove WebSocket server (0: any free port)',
                              integer_range=(0, 65535))),
    ('host', '127.0.0.1', descriptor(
        'Address to listen on: 127.0.0.1 for a Foxglove app on this machine, 0.0.0.0 for any')),
    ('topics', [''], descriptor(
        'Topics to serve (string_array); empty: every topic of the graph')),
    ('discovery_period_s', 1.0, descriptor('How often to look for new topics [s]',
                                           float_range=(0.05, 3600.0))),
]
QUEUE_DEPTH = 50
RESEND_DELAY_S = 0.2  # after a client subscribes: its subscription is then in place


def message_class(msgtype):
    """The generated Python class of ``pkg/msg/Name`` (subscribing needs it, even raw)."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def subscription_qos(publishers):
    """A QoS that matches every publisher of a topic and gets a latched topic's last
    samples: reliable and transient local only where all publishers are."""
    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = bool(publishers) and all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(
        depth=QUEUE_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _log_later(channel, data):
    """Send ``data`` on ``channel`` once RESEND_DELAY_S has passed (a latched message again)."""
    threading.Timer(RESEND_DELAY_S, channel.log, (data,)).start()


class FoxgloveBridge:
    """Forwards raw ROS 2 messages to Foxglove channels (ROS-free but for the node given)."""

    def __init__(self, node, host, port, topics=()):
        import foxglove
        from fastslam_bag.bag_io import typestore_with_workspace_types
        self.foxglove = foxglove
        self.node = node
        self.wanted = set(topics)
        self.typestore = typestore_with_workspace_types()
        self.channels = {}  # topic -> (foxglove channel, subscription)
        self.skipped = {}  # topic -> why it is not served
        self.latched = {}  # topic -> last raw message, of latched topics
        self.lock = threading.Lock()
        bridge = self

        class Listener(foxglove.ServerListener):
            def on_subscribe(self, client, channel):
                bridge.resend_latched(channel.topic)

        self.server = foxglove.start_server(name='fastslam', host=host, port=port,
                                            server_listener=Listener())

    def resend_latched(self, topic):
        """Send a latched topic's last message again (to a client that just subscribed)."""
        with self.lock:
            last = self.latched.get(topic)
            channel = self.channels.get(topic, (None,))[0]
        if last is not None and channel is not None:
            _log_later(channel, last)

    def forward(self, topic, channel, latched, raw):
        data = bytes(raw)
        first = False
        if latched:
            with self.lock:
                first = topic not in self.latched
                self.latched[topic] = data
        channel.log(data)
        if first:
            # Once more a little later: a client whose subscription was on its way when the
            # first message came (its resend found nothing yet) would miss it for good. A
            # client that got it gets the same state twice.
            _log_later(channel, data)

    @property
    def port(self):
        return self.server.port

    def definition(self, msgtype):
        """Full ros2msg text of a type (its dependencies after lines of '=')."""
        return self.typestore.generate_msgdef(msgtype, ros_version=2)[0]

    def discover(self):
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.channels or topic in self.skipped:
                continue
            if self.wanted and topic not in self.wanted:
                continue
            if len(types) != 1:
                self.skipped[topic] = f'several types {types}'
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # subscribers only: nothing to forward (yet)
            try:
                schema = self.definition(types[0])
                cls = message_class(types[0])
            except Exception as error:  # an unknown type: say so once, serve the rest
                self.skipped[topic] = f'{types[0]}: {error}'
                self.node.get_logger().warning(f'not serving {topic}: {self.skipped[topic]}')
                continue
            channel = self.foxglove.Channel(
                topic, schema=self.foxglove.Schema(name=types[0], encoding='ros2msg',
                                                   data=schema.encode()),
                message_encoding='cdr')
            qos = subscription_qos(publishers)
            latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            with self.lock:
                self.channels[topic] = (channel, None)
            subscription = self.node.create_subscription(
                cls, topic, lambda raw, t=topic, c=channel, l=latched: self.forward(t, c, l, raw),
                qos, raw=True)
            self.channels[topic] = (channel, subscription)
            self.node.get_logger().info(f'serving {topic} ({types[0]})')

    def close(self):
        self.server.stop()


class FoxgloveLiveNode(Node):
    def __init__(self):
        super().__init__('foxglove_live')
        declare_parameters(self, LIVE_PARAMETERS)
        value = lambda name: self.get_parameter(name).value  # noqa: E731
        topics = [topic for topic in value('topics') if topic]
        self.bridge = FoxgloveBridge(self, value('host'), value('port'), topics)
        self.get_logger().info(f'Foxglove WebSocket server on ws://{value("host")}:'
                               f'{self.bridge.port} (open it in Foxglove: Open connection, '
                               'Foxglove WebSocket)')
        self.bridge.discover()
        self.create_timer(value('discovery_period_s'), self.bridge.discover)

    def destroy_node(self):
        self.bridge.close()
        return super().destroy_node()


def main(args=None):
    return run_node(FoxgloveLiveNode, args, prog='foxglove_live', description=__doc__,
                    expected_errors=(OSError, RuntimeError), error_status=2)


if __name__ == '__main__':
    sys.exit(main())
