"""How fast the bag player loads a bag: seconds and MB/s of the .mcap file.

    source setup_env.bash
    python tools/bench_bag_load.py bags/mrclam7 [--robots robot1,robot2] [--repeat 3]

Times what the player does before it can wait for the other nodes: building its
``ReplaySteps`` (reading the bag, grouping the inputs into steps). Prints one line per
repeat and the best of them, e.g.

    bench_bag_load: bags/mrclam7: 33.5 MB, 633436 messages, 4456 steps: 3.1 s (10.8 MB/s)

A measurement, not a test: run it on a quiet machine (``uptime``) to compare loaders.
"""
import argparse
import os
import sys
import time
from pathlib import Path


def mcap_megabytes(bag):
    bag = Path(bag)
    files = sorted(bag.glob('*.mcap')) if bag.is_dir() else [bag]
    return sum(path.stat().st_size for path in files) / 1e6


def main(argv=None):
    parser = argparse.ArgumentParser(prog='bench_bag_load', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', help='bag folder (rosbag2, MCAP)')
    parser.add_argument('--robots', default='', help='comma-separated robots (default: all)')
    parser.add_argument('--repeat', type=int, default=1, help='loads to time (default 1)')
    parser.add_argument('--read', action='store_true',
                        help='also time reading every step\'s messages back, as a whole replay '
                             'does while it publishes')
    options = parser.parse_args(argv)
    try:  # after --help: needs the workspace
        from fastslam_bag.replay import ReplaySteps
    except ImportError:  # before the index (the decoding loader), to compare
        from fastslam_bag.player_node import ReplaySteps
    robots = [name.strip() for name in options.robots.split(',') if name.strip()]
    megabytes = mcap_megabytes(options.bag)
    print(f'bench_bag_load: load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs',
          flush=True)
    best = None
    for repeat in range(options.repeat):
        started = time.perf_counter()
        replay = ReplaySteps(options.bag, robots)
        seconds = time.perf_counter() - started
        messages = getattr(replay, 'message_count', None)
        if messages is None:
            messages = sum(len(group) for _, _, group in replay.steps)
        steps = len(replay) if hasattr(replay, 'group') else len(replay.steps)
        print(f'bench_bag_load: {options.bag}: {megabytes:.1f} MB, {messages} input messages '
              f'of {len(replay.robots)} robot(s), {steps} steps: {seconds:.2f} s '
              f'({megabytes / seconds:.1f} MB/s)', flush=True)
        best = seconds if best is None else min(best, seconds)
        if options.read and hasattr(replay, 'group'):
            started = time.perf_counter()
            read = sum(len(data) for k in range(len(replay)) for _, _, data in replay.group(k))
            seconds = time.perf_counter() - started
            print(f'bench_bag_load: read back {read / 1e6:.0f} MB of messages in {seconds:.2f} s '
                  f'({megabytes / seconds:.1f} MB/s of the bag)', flush=True)
        del replay
    if options.repeat > 1:
        print(f'bench_bag_load: best of {options.repeat}: {best:.2f} s '
              f'({megabytes / best:.1f} MB/s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
