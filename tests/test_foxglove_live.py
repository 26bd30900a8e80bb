"""The live view: foxglove_live serves a running system's topics to a Foxglove client.

Real processes over DDS: a node publishes a robot's status and its (latched) map, as the
FastSLAM node does; ``foxglove_live`` runs beside it; a WebSocket client speaking the
Foxglove protocol (what the Foxglove app does: subprotocol foxglove.sdk.v1, JSON
``serverInfo`` / ``advertise`` / ``subscribe``, binary message frames) subscribes to the
channels and decodes the custom fastslam_msgs messages from the schemas the server
advertised alone, with rosbags' type system on an empty typestore: nothing of the
workspace is used to decode.
"""
import asyncio
import json
import socket
import struct
import textwrap
import time

from types import SimpleNamespace

import pytest
from fastslam_bringup.launcher import executable

websockets = pytest.importorskip('websockets')
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

PUBLISHER = textwrap.dedent('''
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from fastslam_msgs.msg import LandmarkEstimate, LandmarkEstimateArray, RobotStatus
    rclpy.init()
    node = rclpy.create_node('fake_robot', namespace='robot1')
    status = node.create_publisher(RobotStatus, 'status', 10)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    landmarks = node.create_publisher(LandmarkEstimateArray, 'landmarks', latched)
    the_map = LandmarkEstimateArray(source='robot1', step=7, landmarks=[
        LandmarkEstimate(landmark_id=3, x=1.5, y=-2.25, covariance=[0.01, 0.0, 0.0, 0.02],
                         observation_count=4, contributing_robots=['robot1'])])
    the_map.header.frame_id = 'map'
    landmarks.publish(the_map)  # once: a late client gets it from the latched history
    step = 0
    def tick():
        global step
        status.publish(RobotStatus(robot_id='robot1', step=step, particles=100,
                                   rejected_reasons=['observation_wrong_frame'],
                                   rejected_counts=[1]))
        step += 1
    node.create_timer(0.05, tick)
    rclpy.spin(node)
''')


def free_port():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


async def receive_live(port, topics, deadline_s=120.0):
    """Connect as the Foxglove app does, subscribe to ``topics``, and return per topic the
    channel advertised and the first message decoded from its schema.

    ``deadline_s`` only bounds a failure: two processes start, discover each other and the
    server advertises; 40 s was not enough at a load of 9 on two cores."""
    decoded, channels, subscribed = {}, {}, {}
    end = time.monotonic() + deadline_s
    connection = None
    while connection is None:  # the server starts with the node
        try:
            connection = await websockets.connect(
                f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1', 'foxglove.websocket.v1'],
                max_size=None)
        except OSError:
            if time.monotonic() > end:
                raise
            await asyncio.sleep(0.2)
    async with connection as ws:
        assert ws.subprotocol == 'foxglove.sdk.v1'
        while set(decoded) != set(topics):
            # Bounded at every frame: a topic that keeps sending would otherwise keep a
            # missing one waiting for ever.
            try:
                frame = await asyncio.wait_for(ws.recv(), max(end - time.monotonic(), 0.0))
            except TimeoutError:
                raise TimeoutError(f'after {deadline_s} s: advertised {sorted(channels)}, '
                                   f'decoded {sorted(decoded)}, wanted {sorted(topics)}') from None
            if isinstance(frame, str):
                message = json.loads(frame)
                if message['op'] == 'unadvertise':  # the app then forgets those channels
                    gone = set(message['channelIds'])
                    channels = {t: c for t, c in channels.items() if c['id'] not in gone}
                if message['op'] == 'advertise':  # the app subscribes to the topics it shows
                    for channel in message['channels']:
                        if channel['topic'] in topics and channel['topic'] not in channels:
                            channels[channel['topic']] = channel
                            subscription = len(subscribed) + 1
                            subscribed[subscription] = channel
                            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                                {'id': subscription, 'channelId': channel['id']}]}))
                continue
            opcode, subscription, _ = struct.unpack_from('<BIQ', frame)
            assert opcode == 1  # message data
            channel = subscribed[subscription]
            if channel['topic'] in decoded:
                continue
            typestore = get_typestore(Stores.EMPTY)
            typestore.register(get_types_from_msg(channel['schema'], channel['schemaName']))
            decoded[channel['topic']] = typestore.deserialize_cdr(frame[13:],
                                                                  channel['schemaName'])
    return channels, decoded


def test_a_foxglove_client_decodes_the_live_custom_messages(nodes, ros_env):
    import sys
    nodes.start('fake_robot', [sys.executable, '-c', PUBLISHER])
    port = free_port()
    nodes.start('foxglove_live', [executable('fastslam_bringup', 'foxglove_live'),
                                  '--ros-args', '-p', f'port:={port}'])
    try:
        channels, decoded = asyncio.run(
            receive_live(port, ['/robot1/status', '/robot1/landmarks']))
    except TimeoutError as error:
        raise AssertionError(f'{error}\nfoxglove_live:\n{nodes.output("foxglove_live")}\n'
                             f'fake_robot:\n{nodes.output("fake_robot")}') from None
    for topic, name in [('/robot1/status', 'fastslam_msgs/msg/RobotStatus'),
                        ('/robot1/landmarks', 'fastslam_msgs/msg/LandmarkEstimateArray')]:
        channel = channels[topic]
        assert (channel['encoding'], channel['schemaEncoding'], channel['schemaName']) == (
            'cdr', 'ros2msg', name)
        assert 'MSG: std_msgs/Header' in channel['schema']  # dependencies travel along
    status = decoded['/robot1/status']
    assert status.robot_id == 'robot1' and status.particles == 100
    assert list(status.rejected_reasons) == ['observation_wrong_frame']
    assert list(status.rejected_counts) == [1]
    the_map = decoded['/robot1/landmarks']  # published once, before the client came
    assert (the_map.source, the_map.step, the_map.header.frame_id) == ('robot1', 7, 'map')
    [estimate] = the_map.landmarks
    assert (estimate.landmark_id, estimate.x, estimate.y) == (3, 1.5, -2.25)
    assert list(estimate.covariance) == [0.01, 0.0, 0.0, 0.02]
    assert list(estimate.contributing_robots) == ['robot1']


class GraphOfOneTopic:
    """What FoxgloveBridge asks of its node, without DDS: one topic with one publisher; the
    raw subscription's callback is kept, for the test to hand it a message."""

    def __init__(self, topic, msgtype):
        from rclpy.qos import QoSProfile
        self.topic, self.msgtype, self.qos = topic, msgtype, QoSProfile(depth=10)
        self.callbacks = {}

    def get_topic_names_and_types(self):
        return [(self.topic, [self.msgtype])]

    def get_publishers_info_by_topic(self, topic):
        return [SimpleNamespace(qos_profile=self.qos)]

    def create_subscription(self, cls, topic, callback, qos, raw):
        self.callbacks[topic] = callback
        return callback

    def get_logger(self):
        return SimpleNamespace(info=print, warning=print)


async def next_op(ws, op, timeout_s=10.0):
    while True:
        frame = await asyncio.wait_for(ws.recv(), timeout_s)
        if isinstance(frame, str) and json.loads(frame)['op'] == op:
            return json.loads(frame)


def test_a_refused_subscription_gets_the_channel_advertised_again():
    """foxglove-sdk refuses a subscription that comes before it has recorded the channel's
    advertisement to that client (foxglove_live's docstring); the bridge hears of it from
    the SDK's log and advertises the channel again, under a new id, which the client takes."""
    from fastslam_bringup.foxglove_live import FoxgloveBridge
    topic = '/robot1/status'
    graph = GraphOfOneTopic(topic, 'fastslam_msgs/msg/RobotStatus')
    bridge = FoxgloveBridge(graph, '127.0.0.1', 0)
    bridge.discover()

    async def client():
        async with websockets.connect(f'ws://127.0.0.1:{bridge.port}',
                                      subprotocols=['foxglove.sdk.v1']) as ws:
            [first] = (await next_op(ws, 'advertise'))['channels']
            # A subscription the SDK refuses: what it logs is what the bridge listens for.
            unknown = first['id'] + 1000
            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': 1, 'channelId': unknown}]}))
            assert 'Unknown channel ID' in (await next_op(ws, 'status'))['message']
            assert bridge.refused == {unknown}
            bridge.discover()  # not a channel of the bridge's: nothing happens
            bridge.subscription_refused(first['id'])  # as if the race had refused this one
            bridge.discover()
            assert (await next_op(ws, 'unadvertise'))['channelIds'] == [first['id']]
            [again] = (await next_op(ws, 'advertise'))['channels']
            assert again['id'] != first['id']
            assert {k: v for k, v in again.items() if k != 'id'} == {
                k: v for k, v in first.items() if k != 'id'}
            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': 2, 'channelId': again['id']}]}))
            end = time.monotonic() + 10.0
            while not bridge.channels[topic].has_sinks() and time.monotonic() < end:
                await asyncio.sleep(0.01)
            graph.callbacks[topic](b'\x00\x01\x00\x00raw cdr')
            frame = await asyncio.wait_for(ws.recv(), 10.0)
            assert struct.unpack_from('<BI', frame) == (1, 2) and frame[13:] == (
                b'\x00\x01\x00\x00raw cdr')

    try:
        asyncio.run(client())
    finally:
        bridge.close()


def test_the_shipped_views_show_topics_a_run_publishes():
    """The Foxglove layout and the RViz config name only topics of a run (robot1..robot4)."""
    from pathlib import Path

    import yaml
    from fastslam_bringup.run_plan import run_topics
    viz = Path(__file__).resolve().parents[1] / 'ros2_ws/src/fastslam_bringup/viz'
    published = {name for name, _, _ in run_topics([f'robot{i}' for i in range(1, 5)], 'mean')}
    published |= {'/tf', '/tf_static', '/diagnostics'}
    layout = json.loads((viz / 'fastslam.foxglove-layout.json').read_text())
    panels = layout['configById']
    shown = set(panels['3D!fastslam']['topics'])
    shown |= {path['value'].split('.')[0] for name, panel in panels.items()
              if name.startswith('Plot!') for path in panel['paths']}
    assert shown and shown <= published, shown - published
    rviz = yaml.safe_load((viz / 'fastslam.rviz').read_text())
    assert rviz['Visualization Manager']['Global Options']['Fixed Frame'] == 'map'
    topics = {display['Topic']['Value'] for display in rviz['Visualization Manager']['Displays']
              if 'Topic' in display}
    assert topics and topics <= published, topics - published
