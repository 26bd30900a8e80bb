#!/usr/bin/env python3
"""Speed of the distributed synchronous loop against its floor: simulator, robots and
broker as processes.

    python tools/bench_fusion_loop.py [--scenarios paper_two_robots,four_robots,eight_robots]
                                      [--particles 100] [--fusion covariance_intersection]
                                      [--no-breakdown] [--no-protocol-floor] [--quick]

For each scenario, one recorded run through run_scenario; prints one line per scenario:

    fusion_loop scenario=S robots=R particles=N steps_per_s=X round_trip_ms_median=M
                round_trip_ms_p99=P steps_missed=D load_average=L floor_steps_per_s=F
                ratio_to_floor=X/F
    peak_memory_mb feeder=F recorder=C landmark_broker=B robot1=R1 ...
    step_cpu scenario=S recorder=C landmark_broker=B robot1=R1 ... feeder=F
             total_ms_per_step=T cores=K cpu_bound_steps_per_s=1000*K/T
    step_breakdown scenario=S node=NODE ms_per_step=T core=.. messages=.. publish=..
                   executor=.. waiting=..   (one line per node)
    fusion_loop_scaling scenario=S ratio_to_paper_two_robots=X   (with paper_two_robots run)

steps_per_s counts the stepping only (first step to the robots' last report, without the
start-up discovery); the round trip is each robot's own measurement, per step, from
publishing its estimates to applying the broker's answer (RobotStatus.fusion_round_trip_ms).
steps_missed counts, over all robots, the steps of the run that a robot did not report as
processed (its RobotStatus); synchronous runs must give 0. Peak memory is each process's
peak resident set size (the launcher's sampled VmHWM, in the run's run.yaml).
load_average is the machine's 1-minute load when the run ended (other work slows it).

**CPU per step**, unprofiled, from the same run: each process's CPU time (all its threads)
over the stepping, per step [ms] (the runner's ``stepping_cpu_s`` in run.yaml, sampled by
the launcher from /proc), their total, and the rate at which the machine's cores would run
out if every process's CPU per step stayed as measured: ``cpu_bound_steps_per_s``. A loop
near it is bound by CPU, not by waiting, and gains only from less work per step.

**The floor** of one synchronous step, measured in the same run of this script: the DDS
round trip of a minimal ping-pong between two rclpy processes with the nodes' QoS (reliable,
keep last 1000), Fast DDS profile (fastslam_util.dds) and executor (EventsExecutor, spun as
every node is), first line
``fusion_loop_floor dds_round_trip_ms_median=T``, plus the filter's own time per step (the
median ``FastSlam.step`` of the scenario's first robot, default configuration, in this
process): ``floor_steps_per_s = 1000 / (T + filter_ms)``. A step of the system cannot be
faster than one message there and back and one filter step.

**The breakdown** comes from a second run of the scenario with every node's spin loop under
cProfile timed by CPU time (``FASTSLAM_PROFILE_DIR``, fastslam_util.node), per node and
step [ms]: ``core`` in the ROS-free cores (the filter of a robot, the fusion of the broker,
the world of the simulator), ``publish`` in rclpy's publish (serialising and handing to
DDS), ``messages`` the rest of the callbacks (reading and building messages, conversions,
logging), ``executor`` the CPU outside the callbacks (the executor in the main thread, and
the DDS threads), ``waiting`` the loop's wall time off the CPU (idle, waiting for other
nodes or, on a loaded machine, for a core). The profiler slows Python code, so its shares
say where the time goes; its ``ms_per_step`` is not the unprofiled rate.

**The protocol's floor** (tools/protocol_floor.py, unless --no-protocol-floor), measured
after each scenario: the loop's exchange of messages alone (observations, estimates, the
fused map, the step's report, all recorded) with the real filter step and nothing else, a
rate no implementation of the nodes in rclpy exceeds on this machine::

    protocol_floor scenario=S ... steps_per_s=P ...       step_cpu_protocol scenario=S ...
    protocol_ratio scenario=S protocol_ratio_to_floor=P/F loop_ratio_to_protocol=X/P

and ``protocol_ratio_to_paper_two_robots`` in the scaling line.

The load test of the reliability issue: --scenarios eight_robots --particles 500.
--quick runs the first 100 steps of paper_two_robots only, with 20 particles (the run, the
profiled run and the protocol's floor), and 200 round trips: the same lines; CI runs it so
that the benchmark cannot rot, and asserts no timing. The ROS domain is ROS_DOMAIN_ID's (42
if unset).
"""
import argparse
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from fastslam_bag.bag_reader import read_messages
from fastslam_bringup.launcher import executable
from fastslam_robot.core.fastslam import Observations
from fastslam_util.dds import dds_environment

import protocol_floor  # noqa: E402 (tools/, beside this script)

FULL = {'scenarios': 'paper_two_robots,four_robots,eight_robots', 'particles': 100,
        'round_trips': 1000, 'steps': None}
QUICK = {'scenarios': 'paper_two_robots', 'particles': 20, 'round_trips': 200, 'steps': 100}
PING_TOPIC, PONG_TOPIC = '/bench_floor/ping', '/bench_floor/pong'
WARM_UP_ROUND_TRIPS = 20
RESEND_AFTER_S, MAX_RESENDS = 1.0, 30
CORES = len(os.sched_getaffinity(0))
CORE_FOLDERS = ('/fastslam_robot/core/', '/landmark_broker/core/', '/fastslam_sim/core/')


def ping_pong(role, count):
    """One side of the floor's ping-pong (run in its own process by :func:`dds_round_trip`),
    its node set up, spun and shut down as the protocol floor's (tools/protocol_floor.py).

    A ping whose echo has not come back within ``RESEND_AFTER_S`` is sent again: the pong's
    echo publisher can match the ping's reader after the first pings went out (discovery is
    not symmetric), and the ping would wait for ever for an echo that was never delivered."""
    from fastslam_msgs.msg import RobotStatus
    from fastslam_util.qos import reliable_keep_last

    node, executor = protocol_floor.start_node(f'bench_floor_{role}')
    qos = reliable_keep_last(protocol_floor.DEPTH)
    received = []
    if role == 'pong':
        echo = node.create_publisher(RobotStatus, PONG_TOPIC, qos)
        node.create_subscription(RobotStatus, PING_TOPIC,
                                 lambda msg: (echo.publish(msg), received.append(msg.step)), qos)
        protocol_floor.spin_until(executor, lambda: received and received[-1] == count - 1)
    else:
        ping = node.create_publisher(RobotStatus, PING_TOPIC, qos)
        node.create_subscription(RobotStatus, PONG_TOPIC, lambda msg: received.append(msg.step),
                                 qos)
        protocol_floor.spin_until(executor, lambda: ping.get_subscription_count() >= 1
                                  and node.count_publishers(PONG_TOPIC) >= 1)
        times, resent = [], 0
        for step in range(count):
            msg = RobotStatus(robot_id='bench', step=step)
            started = time.perf_counter()
            ping.publish(msg)
            while not protocol_floor.spin_until(
                    executor, lambda: received and received[-1] == step, RESEND_AFTER_S):
                resent += 1
                if resent > MAX_RESENDS:
                    sys.exit(f'ping-pong: no echo after {MAX_RESENDS} resends')
                ping.publish(msg)
            times.append(time.perf_counter() - started)
        if resent:
            print(f'ping-pong: {resent} pings sent again', file=sys.stderr)
        print(1e3 * np.median(times[WARM_UP_ROUND_TRIPS:]), flush=True)
    protocol_floor.finish(node, executor)  # the last echo acknowledged before the pong exits


def dds_round_trip(env, count):
    """Median round trip [ms] of the ping-pong between two processes."""
    command = [sys.executable, __file__, '--ping-pong']
    total = str(count + WARM_UP_ROUND_TRIPS)
    pong = subprocess.Popen([*command, 'pong', total], env=env)
    try:
        ping = subprocess.run([*command, 'ping', total], env=env, check=True,
                              stdout=subprocess.PIPE, text=True, timeout=300)
        pong.wait(timeout=30)
    finally:
        if pong.poll() is None:
            pong.kill()
            pong.wait()
    return float(ping.stdout.strip().splitlines()[-1])


def filter_ms_per_step(scenario_name, particles):
    """Median ``FastSlam.step`` [ms] of the scenario's first robot, default configuration."""
    scenario, run = protocol_floor.simulated(scenario_name)
    name = run.robot_names[0]
    slam = protocol_floor.scenario_filter(scenario, run, name, particles)
    times = []
    for control, (ids, xy) in zip(run.controls[name], run.observations[name]):
        started = time.perf_counter()
        slam.step(control, Observations(ids=ids, xy=xy))
        times.append(time.perf_counter() - started)
    return 1e3 * float(np.median(times))


def run_scenario(scenario, args, out, env, steps=None, extra=()):
    """A recorded run of the scenario (its first ``steps`` only, if given; ``extra``
    run_scenario arguments): its run.yaml."""
    subprocess.run([executable('fastslam_bringup', 'run_scenario'), '--scenario', str(scenario),
                    '--particles', str(args.particles), '--fusion', args.fusion,
                    *(['--steps', str(steps)] if steps else []), *extra,
                    '--out', str(out), '--overwrite', '--no-evaluate'], env=env, check=True,
                   stdout=subprocess.DEVNULL)
    return yaml.safe_load((out / 'run.yaml').read_text())


def _entered(stats, inside, callers_outside):
    """Time [s] spent in functions matching ``inside``, counted where it is entered from a
    caller matching ``callers_outside`` (so nested calls are not counted twice)."""
    total = 0.0
    for function, (_, _, _, _, callers) in stats.items():
        if inside(function):
            total += sum(timing[3] for caller, timing in callers.items()
                         if callers_outside(caller))
    return total


def breakdown(profile, steps):
    """Per-step times [ms] of one node's profiled spin loop (module docstring)."""
    stats = pstats.Stats(str(profile) + '.prof').stats
    times = yaml.safe_load(Path(str(profile) + '.times').read_text())
    in_core = lambda f: any(folder in f[0] for folder in CORE_FOLDERS)  # noqa: E731
    is_publish = lambda f: f[0].endswith('rclpy/publisher.py') and f[2] == 'publish'  # noqa
    spun = lambda f: 'spin_once' in f[2]  # noqa: E731
    # Profile times are the main thread's CPU time.
    callbacks = _entered(stats, lambda f: not spun(f), spun)
    core_s = _entered(stats, in_core, lambda f: not in_core(f))
    publish_s = _entered(stats, is_publish, lambda f: not is_publish(f))
    dds_threads_s = max(times['cpu_s'] - times['thread_cpu_s'], 0.0)
    parts = dict(core=core_s, messages=max(callbacks - core_s - publish_s, 0.0),
                 publish=publish_s,
                 executor=max(times['thread_cpu_s'] - callbacks, 0.0) + dds_threads_s,
                 waiting=max(times['wall_s'] - times['thread_cpu_s'], 0.0))
    return 1e3 * times['wall_s'] / steps, {k: 1e3 * v / steps for k, v in parts.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenarios', default=None,
                        help='comma-separated (default paper_two_robots,four_robots,eight_robots)')
    parser.add_argument('--particles', type=int, default=None, help='per robot (default 100)')
    parser.add_argument('--fusion', default='covariance_intersection')
    parser.add_argument('--round-trips', type=int, default=None,
                        help='ping-pong round trips of the floor (default 1000)')
    parser.add_argument('--no-breakdown', action='store_true',
                        help='skip the profiled second run of each scenario')
    parser.add_argument('--no-protocol-floor', action='store_true',
                        help="skip the protocol's floor after each scenario")
    parser.add_argument('--keep', metavar='DIR',
                        help='keep each run (bag, logs) in DIR/<scenario> instead of discarding it')
    parser.add_argument('--quick', action='store_true',
                        help='paper_two_robots only, 20 particles (unless given): a check that '
                             'it runs, not a measurement')
    parser.add_argument('--ping-pong', nargs=2, metavar=('ROLE', 'COUNT'), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.ping_pong:
        return ping_pong(args.ping_pong[0], int(args.ping_pong[1]))
    quick = QUICK if args.quick else FULL
    args.scenarios = args.scenarios or quick['scenarios']
    args.particles = args.particles or quick['particles']
    env = dds_environment(dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '42')))
    round_trip_ms = dds_round_trip(env, args.round_trips or quick['round_trips'])
    print(f'fusion_loop_floor dds_round_trip_ms_median={round_trip_ms:.3f}', flush=True)
    rates, protocol_rates = {}, {}
    with tempfile.TemporaryDirectory() as work:
        for scenario in args.scenarios.split(','):
            filter_ms = filter_ms_per_step(scenario, args.particles)
            floor = 1e3 / (round_trip_ms + filter_ms)
            out = Path(args.keep or work, scenario)
            record = run_scenario(scenario, args, out, env, quick['steps'])
            topics = [f'/{robot}/status' for robot in record['robots']]
            statuses = [m for _, _, _, m in read_messages(out, topics)]
            # None without fusion (--fusion none): no step waits for a broker.
            round_trips = np.array([m.fusion_round_trip_ms for m in statuses
                                    if m.fusion_round_trip_ms > 0]) if args.fusion != 'none' \
                else np.full(1, np.nan)
            reported = {(m.robot_id, m.step) for m in statuses}
            missed = len(record['robots']) * record['steps'] - len(reported)
            rate = rates[scenario] = record['steps'] / record['stepping_s']
            print(f'fusion_loop scenario={scenario} robots={len(record["robots"])} '
                  f'particles={args.particles} steps_per_s={rate:.1f} '
                  f'round_trip_ms_median={np.median(round_trips):.2f} '
                  f'round_trip_ms_p99={np.percentile(round_trips, 99):.2f} '
                  f'steps_missed={missed} load_average={os.getloadavg()[0]:.1f} '
                  f'filter_ms_per_step={filter_ms:.3f} floor_steps_per_s={floor:.1f} '
                  f'ratio_to_floor={rate / floor:.2f}', flush=True)
            print('peak_memory_mb ' + ' '.join(f'{name}={mb}' for name, mb
                                               in record['peak_memory_mb'].items()), flush=True)
            cpu_ms = {name: 1e3 * cpu_s / record['steps']
                      for name, cpu_s in record['stepping_cpu_s'].items()}
            total_ms = sum(cpu_ms.values())
            print(f'step_cpu scenario={scenario} ' + ' '.join(
                f'{name}={ms:.2f}' for name, ms in cpu_ms.items())
                + f' total_ms_per_step={total_ms:.2f} cores={CORES} '
                f'cpu_bound_steps_per_s={CORES * 1e3 / total_ms:.1f}', flush=True)
            if not args.no_protocol_floor:
                protocol = protocol_floor.measure(scenario, args.particles, steps=quick['steps'],
                                                  env=env)
                protocol_rates[scenario] = protocol['steps_per_s']
                for line in protocol_floor.report_lines(protocol):
                    print(line, flush=True)
                print(f'protocol_ratio scenario={scenario} protocol_ratio_to_floor='
                      f'{protocol["steps_per_s"] / floor:.2f} loop_ratio_to_protocol='
                      f'{rate / protocol["steps_per_s"]:.2f}', flush=True)
            if args.no_breakdown:
                continue
            profiles = Path(work, f'{scenario}_profiles')
            profiles.mkdir()
            run_scenario(scenario, args, Path(work, f'{scenario}_profiled'),
                         dict(env, FASTSLAM_PROFILE_DIR=str(profiles)), quick['steps'])
            for profile in sorted(profiles.glob('*.prof')):
                node = profile.stem
                total, parts = breakdown(profile.with_suffix(''), record['steps'])
                print(f'step_breakdown scenario={scenario} node={node} ms_per_step={total:.3f} '
                      + ' '.join(f'{k}={v:.3f}' for k, v in parts.items()), flush=True)
    for scenario, rate in rates.items():
        if 'paper_two_robots' in rates and scenario != 'paper_two_robots':
            protocol = (f' protocol_ratio_to_paper_two_robots='
                        f'{protocol_rates[scenario] / protocol_rates["paper_two_robots"]:.2f}'
                        if protocol_rates else '')
            print(f'fusion_loop_scaling scenario={scenario} ratio_to_paper_two_robots='
                  f'{rate / rates["paper_two_robots"]:.2f}{protocol}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
