"""Where a short run's wall time goes: bringing the nodes up, the simulator finding them,
stepping, and stopping.

    source setup_env.bash
    python tools/bench_start_up.py [--scenario paper_two_robots] [--steps 50] [--runs 5]
        [--particles N] [--fusion STRATEGY] [--fast-dds-defaults] [--quick]

Runs ``run_scenario --steps S --no-evaluate`` R times (bench_fusion_loop's run), one after the other, and prints per
run, from its run.yaml and the runner's own wall time:

- ``bring_up_s``: from starting the processes until every managed node is active (their
  lifecycle services discovered, configured and activated);
- ``feeder_wait_s``: the simulator's wait, once started, for every node's endpoints;
- ``stepping_s``: the steps themselves;
- ``rest_s``: everything else: the simulator's own start, its exit (it waits for its
  readers to acknowledge what it sent), stopping the nodes, closing the bag;

then the median of each over the runs. ``--fast-dds-defaults`` runs the nodes with an empty
Fast DDS profile (Fast DDS's defaults) instead of the nodes' profile
(fastslam_util/config/fastdds_profiles.xml), so that the two can be compared; a profile
named by FASTRTPS_DEFAULT_PROFILES_FILE is used instead of the nodes' and named in the
lines. The ROS domain is the runner's choice (ROS_DOMAIN_ID if set). --quick: one run of 10
steps.
"""
import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from fastslam_bringup.run_plan import DEFAULTS
from fastslam_util.dds import PROFILES_VARIABLE, profiles_path

from bench_fusion_loop import run_scenario  # noqa: E402 (tools/, beside this script)

EMPTY_PROFILE = ('<?xml version="1.0" encoding="UTF-8" ?>\n'
                 '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"/>\n')
FIGURES = ('wall_s', 'bring_up_s', 'feeder_wait_s', 'stepping_s', 'rest_s')


def one_run(args, out, env):
    """Figures (FIGURES) of one run into ``out``."""
    started = time.monotonic()
    record = run_scenario(args.scenario, args, out, env, args.steps)
    figures = {'wall_s': time.monotonic() - started, 'bring_up_s': record['bring_up_s'],
               'feeder_wait_s': record['startup_s'], 'stepping_s': record['stepping_s']}
    figures['rest_s'] = figures['wall_s'] - sum(figures[name] for name in FIGURES[1:4])
    return figures


def line(prefix, figures):
    return prefix + ''.join(f' {name}={figures[name]:.2f}' for name in FIGURES)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--scenario', default='paper_two_robots')
    parser.add_argument('--steps', type=int, default=50)
    parser.add_argument('--particles', type=int, default=DEFAULTS['particles'])
    parser.add_argument('--fusion', default=DEFAULTS['fusion'])
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--fast-dds-defaults', action='store_true',
                        help="an empty Fast DDS profile instead of the nodes' one")
    parser.add_argument('--quick', action='store_true', help='one run of 10 steps')
    args = parser.parse_args()
    if args.quick:
        args.steps, args.runs = 10, 1
    named = os.environ.get(PROFILES_VARIABLE)  # a profile of the user's own replaces the nodes'
    profile = ('fast_dds_defaults' if args.fast_dds_defaults else
               Path(named).name if named and Path(named) != profiles_path() else 'nodes')
    with tempfile.TemporaryDirectory(prefix='bench_start_up_') as folder:
        env = dict(os.environ)
        if args.fast_dds_defaults:
            empty = Path(folder, 'empty_profile.xml')
            empty.write_text(EMPTY_PROFILE)
            env[PROFILES_VARIABLE] = str(empty)
        runs = []
        for index in range(args.runs):
            runs.append(one_run(args, Path(folder, 'run'), env))
            print(line(f'start_up scenario={args.scenario} steps={args.steps} profile={profile} '
                       f'run={index + 1}', runs[-1]), flush=True)
    medians = {name: statistics.median(run[name] for run in runs) for name in FIGURES}
    print(line(f'start_up_median scenario={args.scenario} steps={args.steps} profile={profile} '
               f'runs={args.runs} load_average={os.getloadavg()[0]:.1f}', medians))


if __name__ == '__main__':
    main()
