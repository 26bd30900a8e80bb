"""A robot whose map is wrong is distrusted by a running broker, which says so on
/diagnostics and fuses the others' estimates without it (real processes over DDS;
tests/planted_reports.py feeds three robots' reports, robot3's map 0.4 m off; the core's
test is ros2_ws/src/landmark_broker/test/test_broker_disagreement_cusum.py)."""
import json
import sys
from pathlib import Path

from run_helpers import start_node

HELPER = Path(__file__).resolve().parent / 'planted_reports.py'
TIMEOUT_S = 90
WARN = 1


def test_a_robot_whose_map_is_offset_is_distrusted_and_said_so(nodes):
    start_node(nodes, 'broker', 'landmark_broker', 'landmark_broker', {
        'use_sim_time': 'true', 'synchronous': 'true',
        'allowed_robots': ['robot1', 'robot2', 'robot3'],
        'disagreement_cusum_limit': 10.0})
    helper = nodes.start('reports', [sys.executable, str(HELPER)])
    assert helper.wait(TIMEOUT_S) == 0, nodes.output(helper)
    (line,) = [line for line in nodes.output(helper).splitlines() if line.startswith('{')]
    got = json.loads(line)
    assert got['values']['distrusted robots'] == 'robot3', got
    assert got['level'] == WARN and 'distrusted' in got['message'] and 'robot3' in got['message']
    assert got['contributors'] == [['robot1', 'robot2']], got
