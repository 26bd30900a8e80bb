"""What a ROS user's tools rely on, over real DDS: /tf (REP 105) in a run's bag composes to
the published pose (a simulated run and its replay); every robot and the broker report on
/diagnostics with levels and reasons; a late joiner of a latest-state topic gets the latest
state, not the run's first step."""
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from fastslam_sim.core.scenario import shipped_scenario_path
from run_helpers import messages, run_scenario, start_node

PROBE = Path(__file__).resolve().parent / 'latest_probe.py'
ROBOTS = ('robot1', 'robot2')
STEPS = 200  # past the first common landmark (step ~170)
TIMEOUT_S = 120
OK, WARN, ERROR = 0, 1, 2


def short_scenario(folder, steps=STEPS, name='paper_two_robots'):
    """A shipped scenario cut to ``steps`` steps (its file name is its name)."""
    scenario = yaml.safe_load(shipped_scenario_path(name).read_text())
    scenario['steps'] = steps
    for robot in scenario['robots']:
        segments, left = [], steps
        for segment in robot['controls']['segments']:
            if left > 0:
                segments.append({**segment, 'steps': min(segment['steps'], left)})
                left -= segment['steps']
        robot['controls'] = {'segments': segments}
    path = Path(folder) / f'{name}.yaml'
    path.write_text(yaml.safe_dump(scenario))
    return path


@pytest.fixture(scope='module')
def runs(tmp_path_factory, module_ros_env):
    root = tmp_path_factory.mktemp('ros_native')
    run = run_scenario(module_ros_env, root / 'run', '--scenario', str(short_scenario(root)),
                       '--no-evaluate')
    replay = run_scenario(module_ros_env, root / 'replay', '--replay', str(run), '--no-evaluate')
    return {'run': run, 'replay': replay}


def planar(transform):
    q = transform.rotation
    return (transform.translation.x, transform.translation.y,
            2.0 * math.atan2(q.z, q.w))


def stamp_ns(header):
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def transforms(run):
    """{(parent, child, stamp [ns]): (x, y, yaw)} of every transform on /tf."""
    found = {}
    for message in messages(run, '/tf'):
        for t in message.transforms:
            found[(t.header.frame_id, t.child_frame_id, stamp_ns(t.header))] = planar(t.transform)
    return found


def then(first, second):
    """``first * second`` of planar transforms, written with complex numbers."""
    position = complex(first[0], first[1]) + np.exp(1j * first[2]) * complex(second[0], second[1])
    return position.real, position.imag, first[2] + second[2]


@pytest.mark.parametrize('which', ['run', 'replay'])
def test_the_transforms_in_the_bag_compose_to_the_published_pose(runs, which):
    tf = transforms(runs[which])
    for robot in ROBOTS:
        poses = messages(runs[which], f'/{robot}/pose')
        assert len(poses) == STEPS
        corrections = []
        for pose in poses:
            stamp = stamp_ns(pose.header)
            correction = tf[('map', f'{robot}/odom', stamp)]
            odometry = tf[(f'{robot}/odom', f'{robot}/base_link', stamp)]
            x, y, yaw = then(correction, odometry)
            p = pose.pose.pose
            assert (x, y) == pytest.approx((p.position.x, p.position.y), abs=1e-9)
            assert math.remainder(yaw - 2.0 * math.atan2(p.orientation.z, p.orientation.w),
                                  2 * math.pi) == pytest.approx(0.0, abs=1e-9)
            corrections.append(correction)
        # The filter corrects the odometry: map -> odom is not the identity throughout.
        assert np.abs(np.array(corrections)).max() > 1e-3
    # The odometry's transform comes at every odometry sample (start pose included).
    for robot in ROBOTS:
        assert sum(1 for parent, child, _ in tf if parent == f'{robot}/odom') == STEPS + 1


def statuses_by_node(run):
    found = {}
    for message in messages(run, '/diagnostics'):
        for status in message.status:
            found.setdefault(status.name, []).append(status)
    return found


def test_every_robot_and_the_broker_report_their_health_on_diagnostics(runs):
    found = statuses_by_node(runs['run'])
    assert set(found) == {'robot1/fastslam: FastSLAM', 'robot2/fastslam: FastSLAM',
                          'landmark_broker: fusion'}
    for name, statuses in found.items():
        assert len(statuses) >= 2, name
        assert {s.level for s in statuses} <= {OK, WARN, ERROR}
        assert all(s.message for s in statuses)
        keys = {kv.key for kv in statuses[-1].values}
        assert {'step', 'steps behind', 'fusion round trip [ms]', 'rejected'} <= keys, name
    for robot in ROBOTS:
        assert {s.hardware_id for s in found[f'{robot}/fastslam: FastSLAM']} == {robot}
        # Stepping normally: OK, or WARN only while the run brings the node up (configure,
        # then activate) or it waits for the first odometry.
        def bringing_up(status):
            state = {kv.key: kv.value for kv in status.values}.get('lifecycle state')
            return state != 'active' or status.message == 'waiting for the first odometry'
        statuses = found[f'{robot}/fastslam: FastSLAM']
        assert all(s.level == OK or (s.level == WARN and bringing_up(s)) for s in statuses)
        assert statuses[-1].level == OK


def probe(nodes, name, seconds, *topics, until_file=None, then=0, until_each=False):
    until = ['--until-file', str(until_file), '--then', str(then)] if until_file else []
    until += ['--until-each'] if until_each else []
    return nodes.start(name, [sys.executable, str(PROBE), '--seconds', str(seconds), *until,
                              *topics])


def probe_result(nodes, process):
    process.wait(TIMEOUT_S)
    (line,) = [line for line in nodes.output(process).splitlines() if line.startswith('{')]
    return json.loads(line)


def start_fleet(nodes, scenario, robots=ROBOTS, broker=True, robot_parameters=None):
    """A synchronous fleet whose waits are set as run_scenario sets them (a third and two
    thirds of a sync timeout, here 12 s): the node defaults of 1 and 2 s run out on a busy
    machine."""
    if broker:
        start_node(nodes, 'broker', 'landmark_broker', 'landmark_broker', {
            'use_sim_time': 'true', 'synchronous': 'true', 'allowed_robots': list(robots),
            'sync_wait_timeout_s': 4.0})
    for index, robot in enumerate(robots):
        start_node(nodes, robot, 'fastslam_robot', 'fastslam_node', {
            'use_sim_time': 'true', 'seed': index, 'wait_for_fusion': 'true',
            'max_prediction_interval_s': 0.0, 'fusion_wait_timeout_s': 8.0,
            **(robot_parameters or {}).get(robot, {})}, namespace=robot)
    return start_node(nodes, 'simulator', 'fastslam_sim', 'world_simulator', {
        'scenario': str(scenario), 'mode': 'synchronous'})


def test_a_late_joiner_gets_the_latest_state(nodes, tmp_path):
    """The run is over, its nodes still up: a subscriber joining now gets one message per
    latest-state topic, of the last step; and a robot that drops far readings reports them
    (per entry, by reason) in its status and on /diagnostics."""
    scenario = short_scenario(tmp_path)
    run_over = tmp_path / 'run_over'
    # ... until six more health reports after the run is over (each node's, the broker's too)
    during = probe(nodes, 'during', TIMEOUT_S, '/diagnostics', until_file=run_over, then=6)
    simulator = start_fleet(nodes, scenario, robot_parameters={
        'robot1': {'max_observation_range_m': 2.0}})  # the sensor sees 4 m
    assert simulator.wait(TIMEOUT_S) == 0, nodes.output(simulator)
    run_over.touch()
    late = probe(nodes, 'late', TIMEOUT_S, '/fleet/fused_landmarks', '/robot1/landmarks',
                 '/robot2/landmarks', '/robot1/path', until_each=True)
    got = probe_result(nodes, late)
    for topic in ('/fleet/fused_landmarks', '/robot1/landmarks', '/robot2/landmarks'):
        assert [m['step'] for m in got[topic]] == [STEPS - 1], topic
    assert len(got['/robot1/path']) == 1 and got['/robot1/path'][0]['poses'] > 100
    health = [s for message in probe_result(nodes, during)['/diagnostics'] for s in message]
    # ... the fused map of the broker's last step, as large as the broker says (under load
    # the broker may hold a robot's estimates back, so its size is read, not assumed)
    broker = [s for s in health if s['name'] == 'landmark_broker: fusion'][-1]
    assert broker['values']['step'] == str(STEPS - 1), broker
    assert got['/fleet/fused_landmarks'][0]['landmarks'] == int(
        broker['values']['fused landmarks']), broker

    statuses = [s for s in health if s['name'] == 'robot1/fastslam: FastSLAM']
    warned = [s for s in statuses if s['level'] == WARN and 'rejected' in s['message']]
    assert warned and all('observation_out_of_range' in s['message'] for s in warned)
    final = statuses[-1]['values']
    dropped = int(final['rejected observation_out_of_range'])
    assert dropped > 0 and int(final['rejected']) == dropped
    # ... each status's count of its last period within what the total rose since the status
    # received before it (equal when none was lost between them: under load the probe misses
    # some /diagnostics messages, so the periods' sum may fall short of the total)
    counted = [int(s['values'].get('rejected observation_out_of_range (last period)', 0))
               for s in statuses]
    totals = [int(s['values'].get('rejected observation_out_of_range', 0)) for s in statuses]
    for before, total, period in zip([0] + totals, totals, counted):
        assert 0 <= period <= total - before
    assert 0 < sum(counted) <= dropped


def test_a_robot_whose_broker_is_silent_reports_an_error(nodes, tmp_path):
    watcher = probe(nodes, 'diagnostics', 12, '/diagnostics')
    start_fleet(nodes, short_scenario(tmp_path, 30, 'paper_single_robot'), robots=('robot1',),
                broker=False,
                robot_parameters={'robot1': {'fusion_wait_timeout_s': 0.5}})
    statuses = [s for message in probe_result(nodes, watcher)['/diagnostics'] for s in message]
    errors = [s for s in statuses if s['level'] == ERROR]
    assert errors and all('the broker is silent' in s['message'] for s in errors)
