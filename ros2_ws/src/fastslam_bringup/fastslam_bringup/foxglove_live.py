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

foxglove-sdk 0.30.3 sends a new channel's advertisement to a client before it records the
channel as advertised to that client: a client that subscribes in between (seen on a busy
machine) is refused with "Unknown channel ID" and, like the Foxglove app, does not ask again.
The SDK logs the refusal (through Python's logging); the bridge then advertises that channel
again, under a new id, at its next look for topics.
"""
import importlib
import logging
import re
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
SDK_CLIENT_LOGGER = 'foxglove.websocket.connected_client'
REFUSED_SUBSCRIPTION = re.compile(r'attempted to subscribe to unknown channel: (\d+)')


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


class _RefusedSubscriptions(logging.Handler):
    """Hands the ids of channels the SDK refused a subscription to over to the bridge."""

    def __init__(self, bridge):
        super().__init__()
        self.bridge = bridge

    def emit(self, record):
        match = REFUSED_SUBSCRIPTION.search(record.getMessage())
        if match:
            self.bridge.subscription_refused(int(match.group(1)))


class FoxgloveBridge:
    """Forwards raw ROS 2 messages to Foxglove channels (ROS-free but for the node given).

    The SDK is never called with ``self.lock`` held: the SDK calls back into the bridge (a
    subscription, a log record) while holding locks of its own."""

    def __init__(self, node, host, port, topics=()):
        import foxglove
        from fastslam_bag.bag_io import typestore_with_workspace_types
        self.foxglove = foxglove
        self.node = node
        self.wanted = set(topics)
        self.typestore = typestore_with_workspace_types()
        self.channels = {}  # topic -> foxglove channel
        self.schemas = {}  # topic -> (type name, ros2msg definition)
        self.subscriptions = {}  # topic -> raw ROS subscription
        self.skipped = {}  # topic -> why it is not served
        self.latched = {}  # topic -> last raw message, of latched topics
        self.refused = set()  # ids of channels a client was refused a subscription to
        self.lock = threading.Lock()
        bridge = self

        class Listener(foxglove.ServerListener):
            def on_subscribe(self, client, channel):
                bridge.resend_latched(channel.topic)

        self.refusals = _RefusedSubscriptions(self)
        logging.getLogger(SDK_CLIENT_LOGGER).addHandler(self.refusals)
        self.server = foxglove.start_server(name='fastslam', host=host, port=port,
                                            server_listener=Listener())

    def subscription_refused(self, channel_id):
        with self.lock:
            self.refused.add(channel_id)

    def resend_latched(self, topic):
        """Send a latched topic's last message again (to a client that just subscribed).

        The server calls this once the client's subscription is in place, so nothing falls
        between: a message that comes later goes to the client from :meth:`forward`."""
        with self.lock:
            last = self.latched.get(topic)
            channel = self.channels.get(topic)
        if last is not None and channel is not None:
            channel.log(last)

    def forward(self, topic, latched, raw):
        data = bytes(raw)
        if latched:
            with self.lock:
                first = topic not in self.latched
                self.latched[topic] = data
            if first:
                self.node.get_logger().info(f'{topic}: first message ({len(data)} bytes), '
                                            'sent again to each client that subscribes')
        self.channels[topic].log(data)

    def open_channel(self, topic):
        name, schema = self.schemas[topic]
        channel = self.foxglove.Channel(
            topic, schema=self.foxglove.Schema(name=name, encoding='ros2msg', data=schema.encode()),
            message_encoding='cdr')
        with self.lock:
            self.channels[topic] = channel

    def advertise_refused_again(self):
        """Close each channel a client was refused and open it again (a new advertisement)."""
        with self.lock:
            refused, self.refused = self.refused, set()
        for topic in [topic for topic, channel in self.channels.items() if channel.id() in refused]:
            self.channels[topic].close()
            self.open_channel(topic)
            self.node.get_logger().warning(
                f'{topic}: a client was refused its subscription (it came before the SDK had '
                f'recorded the advertisement); advertised again as channel '
                f'{self.channels[topic].id()}')

    @property
    def port(self):
        return self.server.port

    def definition(self, msgtype):
        """Full ros2msg text of a type (its dependencies after lines of '=')."""
        return self.typestore.generate_msgdef(msgtype, ros_version=2)[0]

    def discover(self):
        """Serve the graph's new topics (and advertise again the channels clients were refused)."""
        self.advertise_refused_again()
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
            self.schemas[topic] = (types[0], schema)
            self.open_channel(topic)
            qos = subscription_qos(publishers)
            latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            self.subscriptions[topic] = self.node.create_subscription(
                cls, topic, lambda raw, t=topic, l=latched: self.forward(t, l, raw), qos, raw=True)
            self.node.get_logger().info(f'serving {topic} ({types[0]})')

    def close(self):
        logging.getLogger(SDK_CLIENT_LOGGER).removeHandler(self.refusals)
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
