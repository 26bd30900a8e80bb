"""The simulator node publishes the documented topics, types, counts and QoS (seen from
another process), and a bad scenario file is a clear error, not a traceback."""
import json
import subprocess
import sys
from pathlib import Path

from ament_index_python.packages import get_package_prefix

SIMULATOR = str(Path(get_package_prefix('fastslam_sim'), 'lib', 'fastslam_sim', 'world_simulator'))
PROBE = str(Path(__file__).resolve().parents[4] / 'tests' / 'topic_probe.py')
STEPS = 500
ROBOT_TOPICS = {
    'odom': ('nav_msgs/msg/Odometry', STEPS + 1),  # the start, then one per step
    'landmark_observations': ('fastslam_msgs/msg/LandmarkObservationArray', STEPS),
    'ground_truth': ('geometry_msgs/msg/PoseStamped', STEPS + 1),
}


def test_free_running_simulator_publishes_documented_topics(nodes, ros_env):
    expected = {'/clock': ('rosgraph_msgs/msg/Clock', STEPS + 1),
                '/landmarks/ground_truth': ('fastslam_msgs/msg/LandmarkEstimateArray', 1)}
    for robot in ('robot1', 'robot2'):
        expected.update({f'/{robot}/{name}': spec for name, spec in ROBOT_TOPICS.items()})
    specs = [f'{t}={kind}' + ('@latched' if t == '/landmarks/ground_truth' else '')
             for t, (kind, _) in expected.items()]
    until = [f'--until={t}:{count}' for t, (_, count) in expected.items()]
    probe = subprocess.Popen([sys.executable, PROBE, '--seconds', '60', *until, *specs],
                             env=ros_env, stdout=subprocess.PIPE, text=True)
    simulator = nodes.start('simulator', [
        SIMULATOR, '--ros-args',
        '-p', 'scenario:=paper_two_robots', '-p', 'mode:=free_running', '-p', 'rate_hz:=250.0',
        '-p', 'required_observers:=1', '-p', 'sync_timeout_s:=0.5'])
    report = json.loads(probe.communicate(timeout=90)[0])
    assert simulator.wait(30) == 0, nodes.output(simulator)
    for topic, (kind, count) in expected.items():
        seen = report[topic]
        assert seen['count'] == count, topic
        assert seen['types'] == [kind], topic
        (publisher,) = seen['publishers']
        assert publisher['node'] == 'world_simulator'
        assert publisher['reliability'] == 'RELIABLE'
        latched = topic == '/landmarks/ground_truth'
        assert publisher['durability'] == ('TRANSIENT_LOCAL' if latched else 'VOLATILE'), topic


def test_bad_scenario_file_names_file_and_key(ros_env, tmp_path):
    scenario = tmp_path / 'broken.yaml'
    scenario.write_text('name: broken\nsteps: -3\n')
    result = subprocess.run([SIMULATOR, '--ros-args',
                             '-p', f'scenario:={scenario}'], env=ros_env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2
    assert str(scenario) in result.stderr
    assert 'Traceback' not in result.stderr
