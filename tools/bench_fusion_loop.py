#!/usr/bin/env python3
"""Speed of the distributed synchronous loop: simulator, robots and broker as processes.

    python tools/bench_fusion_loop.py [--scenarios paper_two_robots,four_robots,eight_robots]
                                      [--particles 100] [--fusion covariance_intersection]
                                      [--quick]

For each scenario, one recorded run through run_scenario; prints one line per scenario:

    fusion_loop scenario=S robots=R particles=N steps_per_s=X round_trip_ms_median=M
                round_trip_ms_p99=P steps_missed=D load_average=L
    peak_memory_mb feeder=F recorder=C landmark_broker=B robot1=R1 ...

steps_per_s counts the stepping only (first step to the robots' last report, without the
start-up discovery); the round trip is each robot's own measurement, per step, from
publishing its estimates to applying the broker's answer (RobotStatus.fusion_round_trip_ms).
steps_missed counts, over all robots, the steps of the run that a robot did not report as
processed (its RobotStatus); synchronous runs must give 0. Peak memory is each process's
peak resident set size (the launcher's sampled VmHWM, in the run's run.yaml).
load_average is the machine's 1-minute load when the run ended (other work slows it).

The load test of the reliability issue: --scenarios eight_robots --particles 500.
--quick runs paper_two_robots alone with 20 particles (the same lines; CI runs it so that
the benchmark cannot rot, and asserts no timing). The ROS domain is ROS_DOMAIN_ID's (42 if
unset).
"""
import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml
from fastslam_bag.bag_io import read_messages
from fastslam_bringup.launcher import executable

FULL = {'scenarios': 'paper_two_robots,four_robots,eight_robots', 'particles': 100}
QUICK = {'scenarios': 'paper_two_robots', 'particles': 20}

def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenarios', default=None,
                        help='comma-separated (default paper_two_robots,four_robots,eight_robots)')
    parser.add_argument('--particles', type=int, default=None, help='per robot (default 100)')
    parser.add_argument('--fusion', default='covariance_intersection')
    parser.add_argument('--keep', metavar='DIR',
                        help='keep each run (bag, logs) in DIR/<scenario> instead of discarding it')
    parser.add_argument('--quick', action='store_true',
                        help='paper_two_robots only, 20 particles (unless given): a check that '
                             'it runs, not a measurement')
    args = parser.parse_args()
    quick = QUICK if args.quick else FULL
    args.scenarios = args.scenarios or quick['scenarios']
    args.particles = args.particles or quick['particles']
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '42'))
    with tempfile.TemporaryDirectory() as work:
        for scenario in args.scenarios.split(','):
            out = Path(args.keep or work, scenario)
            subprocess.run([executable('fastslam_bringup', 'run_scenario'), '--scenario', scenario,
                            '--particles', str(args.particles), '--fusion', args.fusion,
                            '--out', str(out), '--overwrite', '--no-evaluate'], env=env,
                           check=True, stdout=subprocess.DEVNULL)
            record = yaml.safe_load((out / 'run.yaml').read_text())
            topics = [f'/{robot}/status' for robot in record['robots']]
            statuses = [m for _, _, _, m in read_messages(out, topics)]
            round_trips = np.array([m.fusion_round_trip_ms for m in statuses
                                    if m.fusion_round_trip_ms > 0])
            reported = {(m.robot_id, m.step) for m in statuses}
            missed = len(record['robots']) * record['steps'] - len(reported)
            print(f'fusion_loop scenario={scenario} robots={len(record["robots"])} '
                  f'particles={args.particles} '
                  f'steps_per_s={record["steps"] / record["stepping_s"]:.1f} '
                  f'round_trip_ms_median={np.median(round_trips):.2f} '
                  f'round_trip_ms_p99={np.percentile(round_trips, 99):.2f} '
                  f'steps_missed={missed} load_average={os.getloadavg()[0]:.1f}', flush=True)
            print('peak_memory_mb ' + ' '.join(f'{name}={mb}' for name, mb
                                               in record['peak_memory_mb'].items()), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
