"""Bad input: 2,000 malformed messages on each node input, mixed into a run's valid ones,
and bad entries in the run's own observation sets.

paper_two_robots is run once cleanly and recorded. Its inputs, with bad entries added to
every other of robot1's observation sets (input_fuzzer.write_dirty_inputs; a robot drops
such an entry and uses the rest of the set), are then replayed to fresh
robots and a fresh broker (run_scenario --replay, same parameters and seeds) while
input_fuzzer.py, another process, publishes 2,000 garbage messages on each of robot1's
odom and landmark_observations, the fused map topic (both robots read it), the broker's
estimates topic and the bag player's lockstep input (robot1's status), spread over the
steps up to 400 of the 500 (the player's input from when the player, the last node to
start, is matched). The replay is synchronous and the fuzzer holds it: the player reads
robot1's status through the fuzzer (its /robot1/status remapped to GATE), which passes each
status on once the garbage due by that step is sent and acknowledged, so the run keeps to
the fuzzer's pace whatever the machine's. Each garbage message (and each bad entry) is built to fail one check, so the test knows
the reason its receiver must count: once per message, or per entry for the entries dropped
from an observation set. Garbage is rejected before it reaches the filter,
without using its random numbers, so the estimates must equal the clean run's exactly
(tolerance zero). The runs use UDP over loopback only (see loopback_udp_only).
"""
import collections
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from input_fuzzer import BAD_ENTRIES, BAD_OBSERVATIONS, write_dirty_inputs
from run_helpers import (LOOPBACK_UDP_ONLY_PROFILE, loopback_udp_only, map_rows, messages,
                         pose_rows, read_topics, run_scenario)

FUZZER = Path(__file__).resolve().parent / 'input_fuzzer.py'
ROBOTS = ('robot1', 'robot2')
STEPS = 500
# The accounting (each message rejected once, counted under its reason) is the same at any
# count; 2,000 give every kind many times (the large fused maps, one in 50, take turns).
PER_TOPIC = 2000
# The player's robot1 status input: the fuzzer passes robot1's statuses on there.
GATE = '/fuzz_gate/robot1/status'
# The fuzzer waits for each step's garbage to be acknowledged; a reliable writer's readers
# acknowledge on its heartbeat, every 100 ms in the nodes' profile: the fuzzer's writers beat
# every 20 ms.
NODES_HEARTBEAT = '<heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>'
FUZZER_HEARTBEAT = '<heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>'


def fuzzer_environment(env, folder):
    """``env`` (loopback UDP only) with the fuzzer's writers heartbeating every 20 ms."""
    profile = folder / 'fuzzer_profile.xml'
    text = LOOPBACK_UDP_ONLY_PROFILE.read_text()
    assert text.count(NODES_HEARTBEAT) == 1, 'the loopback profile sets no writer heartbeat'
    profile.write_text(text.replace(NODES_HEARTBEAT, FUZZER_HEARTBEAT))
    return dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))


# Odometry jumps of the garbage exceed these; the scenario's controls are below 0.1 m and
# 0.07 rad per step.
BOUNDS = {'max_step_distance_m': 0.5, 'max_step_rotation_rad': 0.5}
LOG_THROTTLE_S = 5.0
LOG_STAMP_JITTER_S = 0.1  # a line's stamp is taken after the node's throttle check
# A rejection line of each node and its wall-clock stamp (rcutils' console format).
REJECTION_LINE = {'robot1': 'rejected input (', 'robot2': 'rejected input (',
                  'landmark_broker': 'rejected from ', 'feeder': 'rejected status on '}
LOG_STAMP = re.compile(r'^\[\w+\] \[(\d+\.\d+)\]')


@pytest.fixture(scope='module')
def runs(tmp_path_factory, module_ros_env):
    """(clean run, fuzzed replay, the fuzzer's report: its batches, kinds sent, reasons, and
    under 'dirty' the bad entries added to the replayed inputs)."""
    root = tmp_path_factory.mktemp('fuzz')
    env = loopback_udp_only(module_ros_env)
    bounds = root / 'bounds.yaml'
    bounds.write_text(yaml.safe_dump(BOUNDS))
    clean = run_scenario(env, root / 'clean', '--scenario', 'paper_two_robots',
                         '--seed', '5', '--robot-params', str(bounds), '--no-evaluate')
    dirty_inputs = root / 'dirty_inputs'
    dirty = write_dirty_inputs(clean, dirty_inputs, 'robot1', seed=1)
    matched, run_over = root / 'fuzzer_matched', root / 'run_over'
    errors = root / 'fuzzer_stderr.txt'  # (a file: the test reads no pipe during the run)
    fuzzer = subprocess.Popen([sys.executable, str(FUZZER), '--bag', str(clean),
                               '--robot', 'robot1', '--per-topic', str(PER_TOPIC),
                               '--by-step', '400', '--gate', GATE, '--ready-file', str(matched),
                               '--run-over-file', str(run_over)],
                              env=fuzzer_environment(env, root), stdout=subprocess.PIPE,
                              stderr=errors.open('w'),
                              text=True)
    # The player starts once the fuzzer is matched with the other nodes (it would run a
    # few hundred steps before the fuzzer found it and them otherwise), with its robot1
    # status input remapped to the fuzzer's gate.
    hold = shlex.join(['sh', '-c', 'until [ -e "$0" ]; do sleep 0.05; done; '
                       'remap=$1; shift; exec "$@" -r "$remap"', str(matched),
                       f'/robot1/status:={GATE}'])
    try:
        fuzzed = run_scenario(env, root / 'fuzzed', '--replay', str(dirty_inputs),
                              '--node-prefix', f'feeder={hold}', '--timeout-s', '600',
                              '--no-evaluate')
        run_over.touch()
        output, _ = fuzzer.communicate(timeout=120)
    finally:
        if fuzzer.poll() is None:
            fuzzer.kill()
            fuzzer.wait()
    assert fuzzer.returncode == 0, output + errors.read_text()[-3000:]
    (report,) = [line for line in output.splitlines() if line.startswith('{')]
    (root / 'fuzzer_report.json').write_text(report)  # for a person looking at the runs
    for run in (clean, fuzzed):  # the topics the tests read, each bag decoded in one pass
        read_topics(run, [f'/{robot}/{topic}' for robot in ROBOTS
                          for topic in ('pose', 'landmarks', 'status')]
                    + ['/fleet/fused_landmarks', '/landmark_broker/status'])
    return clean, fuzzed, {**json.loads(report), 'dirty': dirty}


def robot_statuses(run, robot):
    """The robot's own statuses (forged ones carry particles = 0)."""
    return [m for m in messages(run, f'/{robot}/status') if m.particles > 0]


def rejections(status):
    return dict(zip(status.rejected_reasons, map(int, status.rejected_counts)))


def path(run, robot):
    """The robot's last published path: (sec, nanosec, x, y, qz, qw) of every step's pose."""
    return [(p.header.stamp.sec, p.header.stamp.nanosec, p.pose.position.x, p.pose.position.y,
             p.pose.orientation.z, p.pose.orientation.w)
            for p in messages(run, f'/{robot}/path')[-1].poses]


def feeder_rejections(run):
    return yaml.safe_load((run / 'run.yaml').read_text())['rejected_statuses']


def expected(report, *topics):
    """Rejections the fuzzer's messages on ``topics`` must cause, per reason."""
    total = collections.Counter()
    for topic in topics:
        total.update(report['topics'][topic]['expected_rejections'])
    return dict(total)


def test_two_thousand_garbage_messages_of_every_kind_on_each_input(runs):
    _, _, report = runs
    topics = report['topics']
    sent = {topic: set(counts['sent']) for topic, counts in topics.items()}
    assert {topic: sum(counts['sent'].values()) for topic, counts in topics.items()} == {
        'odom': PER_TOPIC, 'observations': PER_TOPIC, 'fused': PER_TOPIC,
        'estimates': PER_TOPIC, 'status': PER_TOPIC}
    assert sent['odom'] == {'non_finite', 'huge', 'jump', 'sideways_jump', 'turn',
                            'stamp_back', 'stamp_future', 'wrong_frame', 'orientation'}

    def bad_content(bad_values):
        return {f'{size}_{bad}' for bad in bad_values for size in ('content', 'large')}
    assert sent['observations'] == {'wrong_robot', 'wrong_frame', 'stamp_back', 'step_repeated',
                                    'stamp_future'}
    # Bad entries of every kind in the replayed sets, alone or many in a very large set.
    assert set(report['dirty']['kinds']) == bad_content(BAD_OBSERVATIONS)
    assert sum(report['dirty']['expected_rejections'].values()) > 1000
    assert sent['fused'] == {'wrong_frame', 'step_back'} | bad_content(BAD_ENTRIES)
    assert sent['estimates'] == {'unknown_robot', 'no_robot', 'stamp_stale', 'stamp_future',
                                 'old_step', 'stamp_back', 'step_huge'}
    assert sent['status'] == {'step_ahead', 'step_huge', 'step_behind', 'wrong_robot'}
    # Between the valid steps: in batches at many steps, ending before the last one.
    batch_steps = report['batch_steps']
    assert len(batch_steps) >= 100 and batch_steps[-1] < STEPS - 10


def test_the_fuzzer_held_the_replay_at_its_pace(runs):
    _, fuzzed, report = runs
    # Every status of robot1 reached the player through the fuzzer, in order, each once the
    # garbage due by its step was acknowledged; the player never went on without robot1.
    assert report['passed_on'] == list(range(STEPS))
    assert report['unacknowledged_bursts'] == 0
    assert 'no status from' not in (fuzzed / 'logs' / 'feeder.log').read_text()


def test_estimates_with_garbage_equal_the_clean_run_exactly(runs):
    clean, fuzzed, _ = runs
    for robot in ROBOTS:
        poses, landmarks = pose_rows(fuzzed, robot), map_rows(fuzzed, robot)
        assert np.isfinite(poses).all() and np.isfinite(landmarks).all()
        # Every step's pose is recorded, and equals the clean run's (a synchronous robot
        # publishes one pose a step); so does the path (latched) that holds them all.
        assert len(poses) == STEPS
        np.testing.assert_array_equal(poses, pose_rows(clean, robot))
        assert path(fuzzed, robot) == path(clean, robot)
        np.testing.assert_array_equal(landmarks, map_rows(clean, robot))
        statuses = robot_statuses(fuzzed, robot)
        assert [s.step for s in statuses] == list(range(STEPS))
        assert statuses[-1].broker_wait_timeouts == 0
        assert (statuses[-1].fused_estimates_applied
                == robot_statuses(clean, robot)[-1].fused_estimates_applied > 0)

    def fused(run):
        return [(m.step, [(e.landmark_id, e.x, e.y, *e.covariance) for e in m.landmarks])
                for m in messages(run, '/fleet/fused_landmarks') if m.source == 'landmark_broker']
    fused_maps = fused(fuzzed)
    assert [step for step, _ in fused_maps] == list(range(STEPS))
    assert np.isfinite([value for _, entries in fused_maps for entry in entries
                        for value in entry]).all()
    assert fused_maps == fused(clean)


def assert_rejected_once(counted, predicted):
    """Every message rejected exactly once, each for a reason its input can give.

    Per reason the counts can differ from the prediction by a few: the fuzzer builds each
    message against the step it last saw the robot report, and a message that fails two
    checks (say, bad content and, the robot having moved on meanwhile, an old step) is
    counted under the check that runs first.
    """
    assert sum(counted.values()) == sum(predicted.values())
    assert set(counted) <= set(predicted), set(counted) - set(predicted)


def test_every_garbage_message_is_rejected_once_and_counted(runs):
    clean, fuzzed, report = runs
    robot1 = rejections(robot_statuses(fuzzed, 'robot1')[-1])
    for topic, prefix in (('odom', 'odometry_'), ('fused', 'fused_')):
        assert_rejected_once({r: n for r, n in robot1.items() if r.startswith(prefix)},
                             expected(report, topic))
    entries = report['dirty']['expected_rejections']
    # Every bad entry dropped and counted once, by its reason, exactly: one entry each.
    assert {r: n for r, n in robot1.items() if r in entries} == entries
    assert_rejected_once({r: n for r, n in robot1.items()
                          if not r.startswith(('odometry_', 'fused_')) and r not in entries},
                         expected(report, 'observations'))
    assert_rejected_once(rejections(robot_statuses(fuzzed, 'robot2')[-1]),
                         expected(report, 'fused'))
    assert_rejected_once(rejections(messages(fuzzed, '/landmark_broker/status')[-1]),
                         expected(report, 'estimates'))
    assert_rejected_once(feeder_rejections(fuzzed), expected(report, 'status'))
    # The clean run rejected nothing: every rejection above is the garbage's.
    for robot in ROBOTS:
        assert rejections(robot_statuses(clean, robot)[-1]) == {}
    assert rejections(messages(clean, '/landmark_broker/status')[-1]) == {}
    assert feeder_rejections(clean) == {}


def test_nodes_stay_alive_and_log_rejections_throttled(runs):
    _, fuzzed, _ = runs
    for node in ('robot1', 'robot2', 'landmark_broker', 'feeder', 'recorder'):
        log = (fuzzed / 'logs' / f'{node}.log').read_text()
        assert 'Traceback' not in log, node
        if node in REJECTION_LINE:
            stamps = [float(LOG_STAMP.match(line).group(1)) for line in log.splitlines()
                      if REJECTION_LINE[node] in line]
            assert stamps, node
            assert all(b - a >= LOG_THROTTLE_S - LOG_STAMP_JITTER_S
                       for a, b in zip(stamps, stamps[1:])), node
