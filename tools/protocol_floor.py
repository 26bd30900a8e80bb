#!/usr/bin/env python3
"""The protocol's floor: the synchronous fusion loop's exchange of messages and nothing else.

    python tools/protocol_floor.py [--scenario paper_two_robots] [--particles 100]
                                   [--no-recorder] [--steps K]

One run of the loop's message pattern, with every process an rclpy node of the same QoS
(reliable, keep last 1000), Fast DDS profile and executor (EventsExecutor, spun) as the
nodes: per step the feeder sends each robot its observations; each robot runs the real
filter step (``FastSlam.step`` of the scenario's data, default configuration) and sends its
estimates of the landmarks it saw; once every robot's estimates of the step are in, the
broker sends them back unfused as the fused map; each robot reports the step to the feeder,
which starts the next once every robot has. The real recorder (``bag_recorder``) records
all of it unless --no-recorder; its bag's counts are checked (nothing lost).

This is strictly less than the system does: no odometry, ground truth, clock, ``/tf``, pose,
path, map or marker messages, no conversions of messages to or from arrays, no fusion, no
correction by the fused map, no error-model moments for the estimates. So nodes in rclpy
with this executor and these QoS that do all the system does step no faster on this
machine. Robots and broker stay up after their last step until stopped, the feeder exits
after its window. Prints::

    protocol_floor scenario=S robots=R particles=N recorder=on steps=K steps_per_s=X
                   messages_per_step=M recorded_per_step=C
    step_cpu_protocol scenario=S recorder=.. broker=.. robot1=.. .. feeder=..
                      total_ms_per_step=T cores=K cpu_bound_steps_per_s=1000K/T

(:func:`measure` gives the same as a dict, for tools/bench_fusion_loop.py). The ROS domain
is ROS_DOMAIN_ID's (42 if unset).
"""
import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import yaml

PREFIX = '/protocol_floor'
ESTIMATES_TOPIC = f'{PREFIX}/estimates'
FUSED_TOPIC = f'{PREFIX}/fused'
CORES = len(os.sched_getaffinity(0))
DEPTH = 1000
# Robots and broker stay up after their last step until stopped, so that the launcher's CPU
# samples cover the feeder's whole stepping window; blocked before any thread starts.
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}
FEEDER_POLL_S = 0.5  # how often the others are checked for an early exit while stepping


def input_topic(name):
    return f'{PREFIX}/{name}/observations'


def status_topic(name):
    return f'{PREFIX}/{name}/status'


def start_node(name):
    """A node ``name`` and the nodes' executor (EventsExecutor) spinning it (this module's
    processes and the bench's ping-pong)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    rclpy.init()
    node = rclpy.create_node(name)
    executor = EventsExecutor()
    executor.add_node(node)
    return node, executor


def spin_until(executor, condition, timeout_s=None):
    """Spin until ``condition()`` (True) or ``timeout_s`` has passed (False); exit on a stop
    signal that a blocked process holds."""
    from fastslam_util.node import SPIN_TIMEOUT_S
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while not condition():
        if deadline is not None and time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        stopped = STOP_SIGNALS & signal.sigpending()  # blocked in robots and broker
        if stopped:
            sys.exit(128 + min(stopped))  # stopped before the last step
    return True


def finish(node, executor, until_stopped=False):
    """Wait for every reader's acknowledgement (and, ``until_stopped``, for a stop signal),
    then shut down."""
    import rclpy
    from fastslam_util.node import wait_for_acknowledgements
    wait_for_acknowledgements(node)
    if until_stopped:
        signal.sigwait(STOP_SIGNALS)
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()


def _scenario(scenario_name):
    from fastslam_sim.core.scenario import load_scenario, shipped_scenario_path
    return load_scenario(shipped_scenario_path(scenario_name))


def simulated(scenario_name):
    """A shipped scenario and its simulated run at the scenario's own seed."""
    from fastslam_sim.core.world import simulate
    scenario = _scenario(scenario_name)
    return scenario, simulate(scenario, seed=scenario.seed)


def scenario_filter(scenario, run, name, particles):
    """Robot ``name``'s filter in its default configuration with the scenario's noise,
    started at its true pose (filter seed 1)."""
    import numpy as np
    from fastslam_robot.core import FastSlam, FastSlamConfig
    config = FastSlamConfig(num_particles=particles,
                            motion_noise=tuple(map(tuple, scenario.motion_noise)),
                            observation_noise=tuple(map(tuple, scenario.observation_noise)))
    return FastSlam(config, np.random.default_rng(1), run.true_poses[name][0])


def robot(name, scenario_name, particles, steps, readers):
    """A robot that runs its filter and exchanges the loop's messages, nothing else."""
    from fastslam_msgs.msg import (LandmarkEstimate, LandmarkEstimateArray,
                                   LandmarkObservationArray, RobotStatus)
    from fastslam_robot.core.fastslam import Observations
    from fastslam_util.qos import reliable_keep_last
    scenario, run = simulated(scenario_name)
    slam = scenario_filter(scenario, run, name, particles)
    node, executor = start_node(f'protocol_floor_{name}')
    qos = reliable_keep_last(DEPTH)
    estimates_pub = node.create_publisher(LandmarkEstimateArray, ESTIMATES_TOPIC, qos)
    status_pub = node.create_publisher(RobotStatus, status_topic(name), qos)
    done = []

    def on_fused(msg):
        status_pub.publish(RobotStatus(robot_id=name, step=msg.step, steps_processed=msg.step + 1))
        done.append(msg.step)

    def on_input(msg):
        ids, xy = run.observations[name][msg.step]
        slam.step(run.controls[name][msg.step], Observations(ids=ids, xy=xy))
        estimates_pub.publish(LandmarkEstimateArray(
            source=name, step=msg.step,
            landmarks=[LandmarkEstimate(landmark_id=int(i), x=float(x), y=float(y),
                                        covariance=[0.01, 0.0, 0.0, 0.01], observation_count=1,
                                        contributing_robots=[name])
                       for i, (x, y) in zip(ids, xy)]))

    node.create_subscription(LandmarkEstimateArray, FUSED_TOPIC, on_fused, qos)
    # The input is subscribed once this robot's own readers are matched: a feeder that sees
    # it can start.
    spin_until(executor, lambda: estimates_pub.get_subscription_count() >= 1 + readers
                and status_pub.get_subscription_count() >= 1 + readers)
    node.create_subscription(LandmarkObservationArray, input_topic(name), on_input, qos)
    spin_until(executor, lambda: len(done) >= steps)
    finish(node, executor, until_stopped=True)


def broker(robots, steps, readers):
    """Sends each step's estimates of every robot back, unfused, once all are in."""
    from fastslam_msgs.msg import LandmarkEstimateArray
    from fastslam_util.qos import reliable_keep_last
    node, executor = start_node('protocol_floor_broker')
    qos = reliable_keep_last(DEPTH)
    fused_pub = node.create_publisher(LandmarkEstimateArray, FUSED_TOPIC, qos)
    pending, sent = {}, []

    def on_estimates(msg):
        reports = pending.setdefault(msg.step, [])
        reports.append(msg)
        if len(reports) == robots:
            fused_pub.publish(LandmarkEstimateArray(
                source='broker', step=msg.step,
                landmarks=[estimate for report in pending.pop(msg.step)
                           for estimate in report.landmarks]))
            sent.append(msg.step)

    spin_until(executor, lambda: fused_pub.get_subscription_count() >= robots + readers)
    node.create_subscription(LandmarkEstimateArray, ESTIMATES_TOPIC, on_estimates, qos)
    spin_until(executor, lambda: len(sent) >= steps)
    finish(node, executor, until_stopped=True)


def feeder(scenario_name, steps, readers):
    """Steps the loop; prints its stepping window (CLOCK_MONOTONIC) and its own CPU time in
    it (all threads) as one JSON line."""
    from fastslam_msgs.msg import LandmarkObservation, LandmarkObservationArray, RobotStatus
    from fastslam_util.qos import LATCHED_QOS, reliable_keep_last
    from std_msgs.msg import Bool
    scenario, run = simulated(scenario_name)
    names = run.robot_names
    node, executor = start_node('protocol_floor_feeder')
    qos = reliable_keep_last(DEPTH)
    inputs = {name: node.create_publisher(LandmarkObservationArray, input_topic(name), qos)
              for name in names}
    reported = {name: -1 for name in names}

    def on_status(msg):
        reported[msg.robot_id] = msg.step

    for name in names:
        node.create_subscription(RobotStatus, status_topic(name), on_status, qos)
    ready = []
    if readers:
        node.create_subscription(Bool, '/recorder/ready', lambda msg: ready.append(msg.data),
                                 LATCHED_QOS)
    # Every message is built before the stepping: the floor counts none of the conversions.
    messages = {name: [LandmarkObservationArray(
        robot_id=name, step=step,
        observations=[LandmarkObservation(landmark_id=int(i), x=float(x), y=float(y))
                      for i, (x, y) in zip(ids, xy)])
        for step, (ids, xy) in enumerate(run.observations[name][:steps])] for name in names}
    spin_until(executor, lambda: (ready or not readers) and all(
        publisher.get_subscription_count() >= 1 + readers for publisher in inputs.values()))
    started, cpu_started = time.monotonic(), time.process_time()
    for step in range(steps):
        for name in names:
            inputs[name].publish(messages[name][step])
        spin_until(executor, lambda: min(reported.values()) >= step)
    ended, cpu_ended = time.monotonic(), time.process_time()
    print(json.dumps({'start_monotonic_s': started, 'end_monotonic_s': ended,
                      'cpu_s': cpu_ended - cpu_started, 'steps': steps}), flush=True)
    finish(node, executor)


def measure(scenario_name, particles=100, recorder=True, steps=None, env=None):
    """One run of the protocol's loop; its rate, messages and CPU per step (module docstring)."""
    from fastslam_bag.bag_reader import topic_counts
    from fastslam_bringup.launcher import Launcher, executable
    scenario = _scenario(scenario_name)  # the processes simulate it, each for itself
    names = scenario.robot_names
    steps = min(steps or scenario.steps, scenario.steps)
    readers = 1 if recorder else 0
    me = [sys.executable, os.path.abspath(__file__), '--role']
    with tempfile.TemporaryDirectory() as work:
        launcher = Launcher(Path(work, 'logs'), env=env)
        try:
            topics = {**{input_topic(n): 'fastslam_msgs/msg/LandmarkObservationArray'
                         for n in names},
                      ESTIMATES_TOPIC: 'fastslam_msgs/msg/LandmarkEstimateArray',
                      FUSED_TOPIC: 'fastslam_msgs/msg/LandmarkEstimateArray',
                      **{status_topic(n): 'fastslam_msgs/msg/RobotStatus' for n in names}}
            bag = Path(work, 'bag')
            if recorder:
                params = Path(work, 'recorder.yaml')
                params.write_text(yaml.safe_dump({'bag_recorder': {'ros__parameters': {
                    'output': str(bag),
                    'topics': [f'{topic}={kind}' for topic, kind in topics.items()]}}}))
                launcher.start('recorder', [executable('fastslam_bag', 'bag_recorder'),
                                            '--ros-args', '--params-file', str(params)])
            common = [str(steps), str(readers)]
            launcher.start('broker', [*me, 'broker', str(len(names)), *common])
            for name in names:
                launcher.start(name, [*me, 'robot', name, scenario_name, str(particles),
                                      *common])
            launcher.start('feeder', [*me, 'feeder', scenario_name, *common])
            others = [*(['recorder'] if recorder else []), 'broker', *names]
            while launcher.wait('feeder', timeout_s=FEEDER_POLL_S) is None:
                _check_running(launcher, others)
            _check_exit(launcher, 'feeder', launcher.poll('feeder'))
            window = json.loads(launcher.log_path('feeder').read_text().strip().splitlines()[-1])
            start, end = window['start_monotonic_s'], window['end_monotonic_s']
            cpu_ms = {name: 1e3 * launcher.cpu_seconds_between(name, start, end) / steps
                      for name in others}
            cpu_ms['feeder'] = 1e3 * window['cpu_s'] / steps
            for name, code in launcher.stop_many(others, timeout_s=60).items():
                _check_exit(launcher, name, code)
            counts = topic_counts(bag) if recorder else {}
        finally:
            launcher.stop_all()
    robots = len(names)
    expected = {**{input_topic(n): steps for n in names}, ESTIMATES_TOPIC: robots * steps,
                FUSED_TOPIC: steps, **{status_topic(n): steps for n in names}}
    if recorder and counts != expected:
        raise RuntimeError(f'protocol floor: the bag holds {counts}, expected {expected}')
    total_ms = sum(cpu_ms.values())
    return {'scenario': scenario_name, 'robots': robots, 'particles': particles,
            'recorder': recorder, 'steps': steps, 'steps_per_s': steps / (end - start),
            'messages_per_step': 3 * robots + 1, 'recorded_per_step': sum(counts.values()) / steps,
            'cpu_ms': cpu_ms, 'total_ms_per_step': total_ms,
            'cpu_bound_steps_per_s': CORES * 1e3 / total_ms}


def _check_running(launcher, names):
    for name in names:
        _check_exit(launcher, name, launcher.poll(name), running=True)


def _check_exit(launcher, name, code, running=False):
    """Raise with the end of the process's log if it failed (or, ``running``, exited)."""
    if code is not None and (running or code != 0):
        raise RuntimeError(f'protocol floor: {name} exited with {code}: '
                           f'{launcher.log_path(name).read_text()[-2000:]}')


def report_lines(result):
    """The two lines of the module docstring for a :func:`measure` result."""
    r = result
    return [f'protocol_floor scenario={r["scenario"]} robots={r["robots"]} '
            f'particles={r["particles"]} recorder={"on" if r["recorder"] else "off"} '
            f'steps={r["steps"]} steps_per_s={r["steps_per_s"]:.1f} '
            f'messages_per_step={r["messages_per_step"]} '
            f'recorded_per_step={r["recorded_per_step"]:.0f}',
            f'step_cpu_protocol scenario={r["scenario"]} '
            + ' '.join(f'{name}={ms:.2f}' for name, ms in r['cpu_ms'].items())
            + f' total_ms_per_step={r["total_ms_per_step"]:.2f} cores={CORES} '
            f'cpu_bound_steps_per_s={r["cpu_bound_steps_per_s"]:.1f}']


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenario', default='paper_two_robots')
    parser.add_argument('--particles', type=int, default=100)
    parser.add_argument('--steps', type=int, default=None, help="default: the scenario's")
    parser.add_argument('--no-recorder', action='store_true')
    parser.add_argument('--role', nargs='+', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role:
        role, *rest = args.role
        if role in ('robot', 'broker'):
            signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        if role == 'robot':
            name, scenario, particles, steps, readers = rest
            return robot(name, scenario, int(particles), int(steps), int(readers))
        if role == 'broker':
            robots, steps, readers = map(int, rest)
            return broker(robots, steps, readers)
        scenario, steps, readers = rest
        return feeder(scenario, int(steps), int(readers))
    from fastslam_util.dds import dds_environment
    env = dds_environment(dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '42')))
    try:
        result = measure(args.scenario, args.particles, not args.no_recorder, args.steps, env)
    except KeyboardInterrupt:  # the processes were stopped on the way out (measure)
        print('protocol_floor: interrupted', file=sys.stderr)
        return 130
    for line in report_lines(result):
        print(line, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
