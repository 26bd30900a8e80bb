"""A node whose simulated clock has not started yet (its /clock subscription not matched, or
restarted mid-run) still knows an input stamped far ahead from the present.

Real processes over DDS: a robot and the broker with use_sim_time and no /clock anywhere get
valid inputs, then inputs stamped 100 s or 1000 s away from the newest valid one, then a
valid step (tests/clockless_inputs.py). Each far-off input is rejected and counted, and the
valid step after it is taken. Taking a report's own stamp as the present had the broker
accept forged reports as a robot's outage, and the robot's real ones after them as a
restart (a fresh-clone CI run of the fuzz test, its broker's clock not there yet when the
garbage began).
"""
import json
import sys
from pathlib import Path

from run_helpers import start_node

HELPER = Path(__file__).resolve().parent / 'clockless_inputs.py'
TIMEOUT_S = 90


def exchange(nodes, which):
    helper = nodes.start('inputs', [sys.executable, str(HELPER), which])
    assert helper.wait(TIMEOUT_S) == 0, nodes.output(helper)
    (line,) = [line for line in nodes.output(helper).splitlines() if line.startswith('{')]
    return json.loads(line)


def test_the_broker_rejects_reports_far_from_the_newest_it_accepted(nodes):
    start_node(nodes, 'broker', 'landmark_broker', 'landmark_broker', {
        'use_sim_time': 'true', 'synchronous': 'true', 'allowed_robots': ['robot1', 'robot2']})
    health = exchange(nodes, 'broker')
    assert health == {'step': '5', 'rejections': {'estimate_stale': 1, 'stamp_in_future': 1},
                      'live robots': 'robot1,robot2', 'stale robots': ''}


def test_the_robot_rejects_inputs_far_ahead_of_its_newest_odometry(nodes):
    start_node(nodes, 'robot1', 'fastslam_robot', 'fastslam_node', {
        'use_sim_time': 'true', 'fusion_enabled': 'false', 'max_prediction_interval_s': 0.0},
        namespace='robot1')
    health = exchange(nodes, 'robot')
    assert health == {'step': '3', 'rejections': {'odometry_stamp_in_future': 1,
                                                  'observation_stamp_in_future': 1}}
