"""Sweep particle counts, fusion strategies and seeds; tabulate and plot the results.

    run_experiment --out bags/experiment --particles 10,100,1000 --seeds 1,2,3

Runs every combination with run_scenario (one recorded, evaluated run folder each under
OUT/runs/), then writes OUT/report.md, OUT/report.json and OUT/figures/*.png (see
experiment_report). A single-robot scenario runs with --fusion none only. Runs that
already have a summary.json are kept, so an interrupted sweep resumes where it stopped.
"""
import argparse
import sys
import time
from pathlib import Path

from fastslam_sim.core.scenario import load_scenario, shipped_scenario_path

from . import experiment_report
from .run_scenario import FUSION_CHOICES, RunError, run


def comma_list(kind, choices=None):
    def parse(text):
        values = [kind(v) for v in text.split(',') if v.strip()]
        bad = [v for v in values if choices and v not in choices]
        if not values or bad:
            raise argparse.ArgumentTypeError(f'expected a comma-separated list'
                                             f'{" of " + ", ".join(choices) if choices else ""}')
        return values
    return parse


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='run_experiment', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', required=True, help='sweep folder')
    parser.add_argument('--scenarios', type=comma_list(str),
                        default=['paper_two_robots', 'paper_single_robot'])
    parser.add_argument('--particles', type=comma_list(int), default=[10, 100, 1000])
    parser.add_argument('--fusion', type=comma_list(str, FUSION_CHOICES),
                        default=list(FUSION_CHOICES))
    parser.add_argument('--seeds', type=comma_list(int), default=[1, 2, 3])
    return parser.parse_args(argv)


def planned_runs(options):
    """(run name, run_scenario arguments) of every run of the sweep."""
    runs = []
    for scenario in options.scenarios:
        robots = len(load_scenario(shipped_scenario_path(scenario)).robots)
        strategies = options.fusion if robots > 1 else ['none']
        for particles in options.particles:
            for fusion in strategies:
                for seed in options.seeds:
                    name = f'{scenario}_n{particles}_{fusion}_s{seed}'
                    runs.append((name, ['--scenario', scenario, '--particles', str(particles),
                                        '--fusion', fusion, '--seed', str(seed)]))
    return runs


def main(argv=None):
    options = parse_args(sys.argv[1:] if argv is None else argv)
    out = Path(options.out)
    runs = planned_runs(options)
    started = time.monotonic()
    run_dirs = []
    for index, (name, arguments) in enumerate(runs, start=1):
        run_dir = out / 'runs' / name
        run_dirs.append(run_dir)
        if (run_dir / 'summary.json').is_file():
            print(f'[{index}/{len(runs)}] {name}: done before, kept', flush=True)
            continue
        print(f'[{index}/{len(runs)}] {name} ({time.monotonic() - started:.0f} s elapsed)',
              flush=True)
        try:
            run([*arguments, '--out', str(run_dir), '--overwrite'])
        except RunError as error:
            print(f'run_experiment: {name} failed: {error}', file=sys.stderr)
            return 1
    markdown, _ = experiment_report.build_report(run_dirs, out)
    print(markdown)
    print(f'run_experiment: {len(runs)} runs in {time.monotonic() - started:.0f} s; '
          f'{out}/report.md, report.json, figures/')
    return 0


if __name__ == '__main__':
    sys.exit(main())
