#!/usr/bin/env python3
"""The largest fleet this machine keeps in real time: generated fleets, free-running.

    python tools/bench_fleet.py [--sizes 4,8,16,32] [--with-64] [--steps 200]
                                [--particles 100] [--rate-hz 10] [--seed 1] [--keep DIR]
                                [--keep-going] [--round-trip-limit-ms 200] [--hosts K]
                                [--discovery subnet|localhost] [--quick]

For each fleet size N, a field of fastslam_sim.core.generator (``generate_scenario --robots
N --seed S``: one robot per cell on a loop reaching its neighbours', the field growing with
the fleet; tools/scenario_properties.py --fleets says what they share) and one recorded
free-running run of its first ``--steps`` steps at ``--rate-hz`` (run_scenario --mode
free_running --rate-hz R: the simulator steps on a timer and waits for nobody). Per size:

    fleet robots=N particles=P steps=S rate_hz=R hosts=K discovery=D real_time=yes|no
          fails=none|WHAT,...
          stepping_s=T behind_s=B lag_ms_p99=L lag_ms_max=M warm_up_lag_ms_max=W
          round_trip_ms_median=RM round_trip_ms_p99=RP dropped=D rejected=J fused_landmarks=F
          bring_up_s=U startup_s=V load_average=A
    fleet_cpu robots=N robots_total=.. per_robot=.. per_robot_max=.. landmark_broker=..
              feeder=.. recorder=.. total=.. machine=.. cores=K
              (percent of one core, over the stepping; machine: every process of the machine,
              beyond total: other work)
    fleet_memory robots=N per_robot_max=.. robots_total=.. landmark_broker=.. feeder=..
                 recorder=..                             (peak resident set [MB])
    fleet_hosts robots=N hosts=K robot_hosts_sent_mb=.. robot_hosts_received_mb=..
                udp_receive_buffer_errors=..
                (with --hosts: what the robots' hosts' veths carried, over the whole run, and the
                datagrams each host dropped for a full socket buffer, which DDS sends again:
                world:N,host1:N,...)

and last ``fleet_largest_real_time robots=N sizes=... rate_hz=R ... hosts=K`` (N=0: none).
A run that fails (run_scenario says why) is ``fleet robots=N ... real_time=no fails=run``.

Real time, each from the run itself:

- ``behind_s``: the stepping (run.yaml stepping_s: from the simulator's start, a period
  before its first step, to the tick at which it sees the robots' reports of the last step)
  less the (S + 1) periods it takes on time: the simulator kept its rate and the robots their
  pace if it is at most one period;
- ``lag``: per robot, the wall time from the simulator's publishing a step to its seeing the
  robot's report of it (run.yaml report_lag); no robot more than one period behind: every
  robot's 99th percentile at most one period (the max is printed beside it, and
  ``warm_up_lag_ms_max`` the longest in the first 10 steps, which carry the start's one-off
  costs and are left out of the lag and the round trip);
- ``round_trip``: each robot's fusion round trip (RobotStatus.fusion_round_trip_ms, free-
  running: from sending a step's estimates to applying the first fused map of that step or
  later). The broker fuses on each tick of the simulated clock, which starts the next step,
  so the answer comes about one period after the estimates however fast the broker is:
  the limit is ``--round-trip-limit-ms`` (default two periods: the answer comes with the
  broker's next fusion);
- ``dropped``: messages the bag lacks (each robot's observations, status, pose and map, and
  its estimates to the broker, one a step) and steps the simulator never saw reported;
  ``rejected``: inputs the robots and the broker rejected and statuses the simulator
  rejected (their last statuses). Both must be 0.

CPU is each process's CPU time (all threads) over the stepping (run.yaml stepping_cpu_s)
per wall second of it, in percent of one core; the machine has ``cores``. Sizes are run
in order and, unless --keep-going, stop after the first that fails. --with-64 adds 64 robots
(run only if every smaller size passed, unless --keep-going). --quick: two robots, 30 steps,
20 particles: a check that it runs, not a measurement. The runs take ROS domains as
run_scenario does (FASTSLAM_RUN_DOMAINS, or an exported ROS_DOMAIN_ID).

Discovery (``--discovery``): ``subnet`` by default, ROS 2 Jazzy's own (multicast), what a
run started from a shell gets; ``localhost`` (as the tests and bench_fusion_loop run) finds
at most 32 processes on a domain, so run_scenario refuses a fleet of more than 28 robots so.

``--hosts K`` splits each fleet over K hosts: network namespaces on one bridge
(tools/netns_hosts.py, as tests/test_multi_host.py; root needed), the robots dealt out in turn
(robot1 on host1, robot2 on host2, ...), the simulator, broker and recorder on one more
(``world``), discovering by multicast (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET): between hosts
everything goes over UDP through the veths, on a host through shared memory as before. The
nodes in namespaces bring themselves up (the runner cannot reach their lifecycle services):
``bring_up_s`` is then the runner's part only, and ``startup_s`` covers the discovery.
"""
import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from fastslam_bag.bag_reader import read_messages, topic_counts
from fastslam_sim import generate_scenario
from fastslam_util.dds import dds_environment
from fastslam_util.lockstep import WARM_UP_STEPS

from bench_fusion_loop import CORES, run_scenario  # noqa: E402 (tools/, beside this script)
from netns_hosts import Network, netns_unavailable  # noqa: E402

FULL = {'sizes': '4,8,16,32', 'steps': 200, 'particles': 100}
QUICK = {'sizes': '2', 'steps': 30, 'particles': 20}
# Per robot, one message a step on each of these (the recorder must have them all).
PER_STEP_TOPICS = ('landmark_observations', 'status', 'pose', 'landmarks')
STARTUP_TIMEOUT_S = 600  # bring-up and discovery of 64 robots take minutes on two cores


def fleet_scenario(robots, seed, folder):
    """The generated field's scenario file (generate_scenario's, with its command)."""
    path = Path(folder, f'fleet_{robots}.yaml')
    generate_scenario.main(['--robots', str(robots), '--seed', str(seed), '--out', str(path),
                            '--overwrite'])
    return path


def last_statuses(out, topics):
    """The last message on each of ``topics`` in the bag."""
    last = {}
    for topic, _, _, msg in read_messages(out, topics):
        last[topic] = msg
    return last


def placement(robots, network):
    """run_scenario's --netns options: the robots dealt out over the network's hosts but
    ``world``, which has every other node; none without a network."""
    if network is None:
        return []
    hosts = [host for host in network.hosts if host != 'world']
    return [f'--netns=robot{i + 1}={network.namespaces[hosts[i % len(hosts)]]}'
            for i in range(robots)] + [f'--netns=*={network.namespaces["world"]}']


def measure(robots, args, work, env, network=None):
    """One free-running run of the fleet: its figures (module docstring)."""
    scenario = fleet_scenario(robots, args.seed, work)
    out = Path(args.keep or work, f'fleet_{robots}')
    load_before = os.getloadavg()[0]
    before = {host: network.byte_counts(host) for host in network.hosts} if network else {}
    overflows = {host: network.udp_receive_buffer_errors(host)
                 for host in network.hosts} if network else {}
    try:
        record = run_scenario(scenario, args, out, env, args.steps, extra=(
            '--mode', 'free_running', '--rate-hz', str(args.rate_hz),
            '--startup-timeout-s', str(STARTUP_TIMEOUT_S), *placement(robots, network)))
    except subprocess.CalledProcessError as error:  # the runner said why, on stderr
        print(f'fleet robots={robots} particles={args.particles} real_time=no fails=run '
              f'(run_scenario exit {error.returncode})', flush=True)
        return False
    names, steps, period_s = record['robots'], record['steps'], 1.0 / args.rate_hz
    statuses = [f'/{robot}/status' for robot in names]
    round_trips = np.array([m.fusion_round_trip_ms for _, _, _, m in read_messages(out, statuses)
                            if m.fusion_round_trip_ms > 0 and m.step >= WARM_UP_STEPS]
                           or [np.nan])
    last = last_statuses(out, [*statuses, '/landmark_broker/status'])
    counts = topic_counts(out)
    expected = {f'/{robot}/{topic}': steps for robot in names for topic in PER_STEP_TOPICS}
    expected['/fleet/landmark_estimates'] = steps * len(names)
    lags = record['report_lag']
    dropped = (sum(max(n - counts.get(topic, 0), 0) for topic, n in expected.items())
               + sum(lag['unreported'] for lag in lags.values()))
    rejected = (sum(sum(m.rejected_counts) for m in last.values())
                + sum(record['rejected_statuses'].values()))
    lag_p99 = max((lag['p99_ms'] for lag in lags.values() if lag['p99_ms'] is not None),
                  default=np.inf)
    lag_max = max((lag['max_ms'] for lag in lags.values() if lag['max_ms'] is not None),
                  default=np.inf)
    warm_up_max = max((lag['warm_up_max_ms'] for lag in lags.values()
                       if lag['warm_up_max_ms'] is not None), default=np.nan)
    behind_s = record['stepping_s'] - (steps + 1) * period_s
    fails = [what for what, failed in (
        ('behind', behind_s > period_s), ('lag', lag_p99 > 1e3 * period_s),
        ('round_trip', not np.percentile(round_trips, 99) <= args.round_trip_limit_ms),
        ('dropped', dropped > 0), ('rejected', rejected > 0)) if failed]
    broker = last.get('/landmark_broker/status')
    print(f'fleet robots={robots} particles={args.particles} steps={steps} '
          f'rate_hz={args.rate_hz:g} hosts={args.hosts or 1} discovery={args.discovery} '
          f'real_time={"no" if fails else "yes"} '
          f'fails={",".join(fails) or "none"} stepping_s={record["stepping_s"]:.2f} '
          f'behind_s={behind_s:.2f} lag_ms_p99={lag_p99:.1f} lag_ms_max={lag_max:.1f} '
          f'warm_up_lag_ms_max={warm_up_max:.1f} '
          f'round_trip_ms_median={np.median(round_trips):.1f} '
          f'round_trip_ms_p99={np.percentile(round_trips, 99):.1f} dropped={dropped} '
          f'rejected={rejected} fused_landmarks={broker.fused_landmarks if broker else 0} '
          f'bring_up_s={record["bring_up_s"]:.1f} startup_s={record["startup_s"]:.1f} '
          f'load_average={load_before:.1f}-{os.getloadavg()[0]:.1f}', flush=True)
    cpu = {name: 100.0 * cpu_s / record['stepping_s']
           for name, cpu_s in record['stepping_cpu_s'].items()}
    robot_cpu = [cpu.get(robot, 0.0) for robot in names]
    machine = 100.0 * (record['machine_stepping_cpu_s'] or np.nan) / record['stepping_s']
    print(f'fleet_cpu robots={robots} robots_total={sum(robot_cpu):.1f} '
          f'per_robot={np.mean(robot_cpu):.1f} per_robot_max={max(robot_cpu):.1f} '
          + ' '.join(f'{name}={cpu.get(name, 0.0):.1f}'
                     for name in ('landmark_broker', 'feeder', 'recorder'))
          + f' total={sum(cpu.values()):.1f} machine={machine:.1f} cores={CORES}', flush=True)
    memory = record['peak_memory_mb']
    robot_mb = [memory.get(robot, 0.0) for robot in names]
    print(f'fleet_memory robots={robots} per_robot_max={max(robot_mb):.1f} '
          f'robots_total={sum(robot_mb):.1f} '
          + ' '.join(f'{name}={memory.get(name, 0.0):.1f}'
                     for name in ('landmark_broker', 'feeder', 'recorder')), flush=True)
    if network:
        sent, received = (sum(after[i] - before[host][i] for host, after in (
            (host, network.byte_counts(host)) for host in network.hosts if host != 'world'))
            / 1e6 for i in (0, 1))
        overflows = ','.join(f'{host}:{network.udp_receive_buffer_errors(host) - n}'
                             for host, n in overflows.items())
        print(f'fleet_hosts robots={robots} hosts={len(network.hosts) - 1} '
              f'robot_hosts_sent_mb={sent:.1f} robot_hosts_received_mb={received:.1f} '
              f'udp_receive_buffer_errors={overflows}', flush=True)
    return not fails


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--sizes', help='fleet sizes, in order (default 4,8,16,32)')
    parser.add_argument('--with-64', action='store_true', help='and 64 robots after them')
    parser.add_argument('--steps', type=int, help='steps of each run (default 200)')
    parser.add_argument('--particles', type=int, help='per robot (default 100)')
    parser.add_argument('--fusion', default='covariance_intersection')
    parser.add_argument('--rate-hz', type=float, default=10.0, help='(default %(default)s)')
    parser.add_argument('--seed', type=int, default=1, help='of the generated fields')
    parser.add_argument('--round-trip-limit-ms', type=float,
                        help='fusion round trip p99 at most this (default two periods)')
    parser.add_argument('--keep', metavar='DIR', help='keep each run in DIR/fleet_<N>')
    parser.add_argument('--keep-going', action='store_true',
                        help='run the larger sizes after one fails')
    parser.add_argument('--discovery', choices=('subnet', 'localhost'), default='subnet',
                        help='ROS_AUTOMATIC_DISCOVERY_RANGE of the runs (default %(default)s)')
    parser.add_argument('--hosts', type=int, metavar='K',
                        help='split each fleet over K network namespaces as hosts (root)')
    parser.add_argument('--quick', action='store_true',
                        help='two robots, 30 steps, 20 particles: a check that it runs')
    args = parser.parse_args()
    preset = QUICK if args.quick else FULL
    sizes = [int(n) for n in (args.sizes or preset['sizes']).split(',')] + [64] * args.with_64
    args.steps = args.steps or preset['steps']
    args.particles = args.particles or preset['particles']
    args.round_trip_limit_ms = args.round_trip_limit_ms or 2e3 / args.rate_hz
    network = None
    if args.hosts:
        reason = netns_unavailable()
        if reason:
            parser.error(f'--hosts: {reason}')
        network = Network(f'fsfl{os.getpid()}', ['world', *(f'host{i + 1}'
                                                           for i in range(args.hosts))])
    if network:
        args.discovery = 'subnet'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE=args.discovery.upper())
    for variable in ('ROS_DISCOVERY_SERVER', 'ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY'):
        env.pop(variable, None)  # the discovery is the range's alone
    env = dds_environment(env)
    largest = 0
    try:
        if network:
            network.create()
        with tempfile.TemporaryDirectory() as work:
            for robots in sizes:
                if measure(robots, args, work, env, network):
                    largest = max(largest, robots)
                elif not args.keep_going:
                    print(f'fleet: {robots} robots did not keep real time: the larger sizes '
                          'are not run (--keep-going runs them)', flush=True)
                    break
    finally:
        if network:
            network.destroy()
    print(f'fleet_largest_real_time robots={largest} sizes={",".join(map(str, sizes))} '
          f'rate_hz={args.rate_hz:g} particles={args.particles} steps={args.steps} '
          f'hosts={args.hosts or 1} load_average={os.getloadavg()[0]:.1f}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
