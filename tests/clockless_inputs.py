"""Inputs to a robot or the broker before its simulated clock has started (a test helper).

    python clockless_inputs.py robot     feeds /robot1/odom and /robot1/landmark_observations
    python clockless_inputs.py broker    feeds /fleet/landmark_estimates as robot1 and robot2

No /clock is published, so a node with use_sim_time reads 0 all along, as it does before its
clock subscription is matched. Valid steps go first, each answered (on the node's latched
map) before the next; then inputs stamped 100 s or 1000 s away from the newest valid one;
then the next valid step. Prints, as one JSON object, what the node's /diagnostics says once
it has taken that step (or, after 30 s without it, its last status): the step, the
rejections per reason and, for the broker, its live and stale robots.
"""
import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from fastslam_msgs.msg import (LandmarkEstimate, LandmarkEstimateArray,
                               LandmarkObservationArray)
from fastslam_util.conversions import seconds_to_stamp
from fastslam_util.qos import LATEST_QOS, reliable_keep_last
from nav_msgs.msg import Odometry
from std_msgs.msg import Header

QOS = reliable_keep_last(1000)
T0 = 1000.0  # [s] stamp of the first step
DT = 0.1
TIMEOUT_S = 30.0
PER_PERIOD = ' (last period)'


class NodeUnderTest:
    """What the node under test answers: its latched map's steps and its health reports."""

    def __init__(self, node, map_topic, status_name):
        self.node, self.status_name = node, status_name
        self.map_steps, self.health, self.messages = [], [], []  # values; (level, message)
        node.create_subscription(LandmarkEstimateArray, map_topic,
                                 lambda msg: self.map_steps.append(msg.step), LATEST_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, QOS)

    def on_diagnostics(self, msg):
        mine = [status for status in msg.status if status.name == self.status_name]
        self.health += [{kv.key: kv.value for kv in status.values} for status in mine]
        self.messages += [(status.level[0], status.message) for status in mine]

    def wait(self, condition):
        """Spin until ``condition()`` holds (True) or TIMEOUT_S has passed (False)."""
        deadline = time.monotonic() + TIMEOUT_S
        while not condition():
            if time.monotonic() > deadline:
                return False
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return True

    def matched(self, publishers):
        if not self.wait(lambda: all(p.get_subscription_count() for p in publishers)):
            sys.exit(f'not matched with the node under test within {TIMEOUT_S} s')

    def answered(self, step):
        self.wait(lambda: self.map_steps and self.map_steps[-1] >= step)

    def report(self, step, *keys):
        """The node's health once it reports ``step``: step, rejections, and ``keys``."""
        self.wait(lambda: self.health and self.health[-1].get('step') == str(step))
        values = self.health[-1] if self.health else {}
        rejections = {key[len('rejected '):]: int(value) for key, value in values.items()
                      if key.startswith('rejected ') and not key.endswith(PER_PERIOD)}
        return {'step': values.get('step'), 'rejections': rejections,
                **{key: values.get(key) for key in keys}}


def odometry(t, x):
    msg = Odometry(header=Header(stamp=seconds_to_stamp(t), frame_id='robot1/odom'),
                   child_frame_id='robot1/base_link')
    msg.pose.pose.position.x, msg.pose.pose.orientation.w = x, 1.0
    return msg


def observations(t, step):
    header = Header(stamp=seconds_to_stamp(t), frame_id='robot1/base_link')
    return LandmarkObservationArray(header=header, robot_id='robot1', step=step)


def robot(node):
    robot1 = NodeUnderTest(node, '/robot1/landmarks', 'robot1/fastslam: FastSLAM')
    odom = node.create_publisher(Odometry, '/robot1/odom', QOS)
    sets = node.create_publisher(LandmarkObservationArray, '/robot1/landmark_observations', QOS)
    robot1.matched([odom, sets])
    for step in range(3):
        t = T0 + DT * step
        odom.publish(odometry(t, 0.05 * step))
        sets.publish(observations(t, step))
        robot1.answered(step)
    # 1000 s ahead of the newest odometry: in the future, not the present.
    odom.publish(odometry(T0 + 1000.0, 0.15))
    sets.publish(observations(T0 + 1000.0, 3))
    t = T0 + DT * 3
    odom.publish(odometry(t, 0.15))
    sets.publish(observations(t, 3))
    return robot1.report(3)


def estimates(source, t, step):
    return LandmarkEstimateArray(
        header=Header(stamp=seconds_to_stamp(t), frame_id='map'), source=source, step=step,
        landmarks=[LandmarkEstimate(landmark_id=3, x=1.0, y=2.0,
                                    covariance=[0.01, 0.0, 0.0, 0.01],
                                    observation_count=step + 1, contributing_robots=[source])])


def broker(node):
    fusion = NodeUnderTest(node, '/fleet/fused_landmarks', 'landmark_broker: fusion')
    reports = node.create_publisher(LandmarkEstimateArray, '/fleet/landmark_estimates', QOS)
    fusion.matched([reports])
    for step in range(5):
        for source in ('robot1', 'robot2'):
            reports.publish(estimates(source, T0 + DT * step, step))
        fusion.answered(step)
    t = T0 + DT * 4
    reports.publish(estimates('robot1', t + 100.0, 1005))  # in the future
    reports.publish(estimates('robot2', t - 100.0, 1005))  # stale
    for source in ('robot1', 'robot2'):
        reports.publish(estimates(source, T0 + DT * 5, 5))
    return fusion.report(5, 'live robots', 'stale robots')


def main():
    rclpy.init()
    node = rclpy.create_node('clockless_inputs')
    try:
        print(json.dumps({'robot': robot, 'broker': broker}[sys.argv[1]](node)), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
