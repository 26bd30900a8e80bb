#!/usr/bin/env python3
"""The consistency study of docs/consistency.md and docs/mrclam.md: methods compared, one table.

    python tools/consistency_study.py [--scenarios paper_two_robots,four_robots]
        [--seeds 1,2,3,4,5] [--particles 100] [--methods default,report,...] [--jobs 2]
    python tools/consistency_study.py --mrclam path/to/MRCLAM_Dataset7 --seeds 0,1,2,3,4 \\
        --methods default,alone,report --split-step 2228 [--config mrclam.yaml]

Runs each method (a broker strategy and FastSlamConfig fields) over the seeds with the
offline pipeline (fastslam_bringup.offline: a synchronous run's estimates without DDS) and
prints markdown tables: per scenario and method, the mean over seeds and robots of pose,
landmark and shared-landmark RMSE, the pose and landmark NEES means and the fraction of
poses (every step) and final-map landmarks inside their 95 % chi-square bound; then each
robot's pose RMSE per method (mean and range over the seeds), and, for every fused method,
whether fusion never hurts: no robot-seed's pose RMSE worse than alone (method ``alone``,
when it is run) by more than 5 % + 1 cm. ``--split-step K`` adds the pose figures of the
steps before K and from K (MRCLAM: the half the parameters were fitted on, and the other).
"""
import argparse
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from fastslam_bringup import offline
from fastslam_robot.core.config import REPORT_ALGORITHM

PARTICLE_COVARIANCE = dict(reported_covariance='particles',
                           external_estimate_mode='information_update')
# name: (broker strategy, FastSlamConfig fields, what it is)
METHODS = {
    'report': ('mean', REPORT_ALGORITHM, "the report: FastSLAM 1.0, mean fusion, replace"),
    'previous': ('covariance_intersection', PARTICLE_COVARIANCE,
                 'the previous default: particle covariances, CI, information update'),
    'fastslam2_particles': ('covariance_intersection',
                            dict(PARTICLE_COVARIANCE, proposal='fastslam2'),
                            'FastSLAM 2.0 with particle covariances, CI, information update'),
    'default': ('covariance_intersection', {},
                'default: FastSLAM 1.0, error model, CI, joint correction'),
    'default_fastslam2': ('covariance_intersection', dict(proposal='fastslam2'),
                          'FastSLAM 2.0, error model, CI, joint correction'),
    'default_inverse_covariance': ('inverse_covariance', {},
                                   'error model, channel filter, joint correction'),
    'default_information_update': ('covariance_intersection',
                                   dict(external_estimate_mode='information_update'),
                                   'error model, CI, information update into the particles'),
    'default_no_gate': ('covariance_intersection', dict(outlier_gate_probability=0.0),
                        'default without the outlier gate'),
    'alone': ('none', {}, 'FastSLAM 1.0 with the error model, no fusion'),
    'alone_fastslam2': ('none', dict(proposal='fastslam2'),
                        'FastSLAM 2.0 with the error model, no fusion'),
    'alone_particles': ('none', PARTICLE_COVARIANCE, 'FastSLAM 1.0, particle covariances, '
                        'no fusion'),
}
SIMULATOR_METHODS = ('report', 'previous', 'fastslam2_particles', 'default', 'default_fastslam2',
                     'default_inverse_covariance', 'default_information_update', 'alone',
                     'alone_fastslam2', 'alone_particles')
COLUMNS = ('pose RMSE [m]', 'landmark RMSE [m]', 'shared RMSE [m]', 'pose NEES',
           'pose in 95 %', 'landmark NEES', 'landmarks in 95 %')
ORDER = ('pose_rmse_m', 'landmark_rmse_m', 'shared_landmark_rmse_m', 'pose_nees_mean',
         'pose_nees_within_95', 'landmark_nees_mean', 'landmark_nees_within_95')
HURT_RATIO, HURT_MARGIN_M = 1.05, 0.01


def one_run(job):
    """Per part, per robot, the summary values of one run (in a worker process)."""
    source, seed, particles, method, options = job
    strategy, fields, _ = METHODS[method]
    started = time.perf_counter()
    if options['mrclam']:
        series = offline.mrclam_run(source, seed, particles, strategy, options['config'],
                                    overrides=fields)
    else:
        series = offline.scenario_run(source, seed, particles, strategy, overrides=fields)
    parts = {'whole': (0, None)}
    if options['split_step'] is not None:
        parts.update(before=(0, options['split_step']), after=(options['split_step'], None))
    rows = {part: offline.summary_rows(series.poses_between(*steps))
            for part, steps in parts.items()}
    print(f'# {source} {method} seed {seed}: {time.perf_counter() - started:.0f} s',
          file=sys.stderr, flush=True)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group()
    source.add_argument('--scenarios', default='paper_two_robots,four_robots')
    source.add_argument('--mrclam', metavar='DATASET_DIR', help='an MRCLAM dataset instead')
    parser.add_argument('--config', help='with --mrclam: its mrclam.yaml (default the package\'s)')
    parser.add_argument('--seeds', default='1,2,3,4,5')
    parser.add_argument('--particles', type=int, default=100)
    parser.add_argument('--methods', default=None,
                        help=f'comma-separated (default {",".join(SIMULATOR_METHODS)}); of '
                        f'{",".join(METHODS)}')
    parser.add_argument('--split-step', type=int, metavar='K',
                        help='also the pose figures of steps < K and >= K')
    parser.add_argument('--jobs', type=int, default=1, help='runs in parallel (processes)')
    options = parser.parse_args(argv)
    seeds = [int(s) for s in options.seeds.split(',')]
    methods = (options.methods or ','.join(SIMULATOR_METHODS)).split(',')
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        parser.error(f'unknown methods {unknown}; known: {", ".join(METHODS)}')
    sources = [options.mrclam] if options.mrclam else options.scenarios.split(',')
    settings = dict(mrclam=bool(options.mrclam), config=options.config,
                    split_step=options.split_step)
    jobs = [(source, seed, options.particles, method, settings)
            for source in sources for method in methods for seed in seeds]
    with ProcessPoolExecutor(options.jobs) as pool:
        results = dict(zip([(j[0], j[3], j[1]) for j in jobs], pool.map(one_run, jobs)))
    parts = list(next(iter(results.values())))

    print(f'Seeds {options.seeds}, {options.particles} particles; means over seeds and robots.')
    print()
    split = len(parts) > 1
    print('| scenario | method | ' + ('part | ' if split else '') + ' | '.join(COLUMNS) + ' |')
    print('|---|---|' + ('---|' if split else '') + '---:|' * len(COLUMNS))
    for source in sources:
        for method in methods:
            for part in parts:
                rows = [values for seed in seeds
                        for values in results[source, method, seed][part].values()]
                with warnings.catch_warnings():  # a figure undefined in every run: NaN
                    warnings.simplefilter('ignore', RuntimeWarning)
                    mean = dict(zip(offline.SUMMARY_KEYS,
                                    np.nanmean(np.array(rows, float), axis=0)))
                cells = [f'{mean[k]:.3f}' if 'rmse' in k or 'within' in k else f'{mean[k]:.2f}'
                         for k in ORDER]
                name = f'**{method}**' if method == 'default' else method
                print(f'| {source.rstrip("/").split("/")[-1]} | {name} | '
                      + (f'{part} | ' if split else '') + ' | '.join(cells) + ' |')
    print()
    rmse = offline.SUMMARY_KEYS.index('pose_rmse_m')
    for source in sources:
        robots = list(results[source, methods[0], seeds[0]]['whole'])
        print(f'Pose RMSE [m] per robot, whole run, mean (min-max) over seeds; '
              f'{source.rstrip("/").split("/")[-1]}:')
        print()
        print('| method | ' + ' | '.join(robots) + ' |')
        print('|---|' + '---:|' * len(robots))
        for method in methods:
            cells = []
            for robot in robots:
                values = [results[source, method, seed]['whole'][robot][rmse] for seed in seeds]
                cells.append(f'{np.mean(values):.3f} ({min(values):.3f}-{max(values):.3f})')
            print(f'| {method} | ' + ' | '.join(cells) + ' |')
        print()
        if 'alone' not in methods:
            continue
        for method in methods:
            if METHODS[method][0] == 'none':
                continue
            hurt = [f'{robot} seed {seed} ({fused:.3f} fused, {alone:.3f} alone)'
                    for seed in seeds for robot in robots
                    for fused, alone in [(results[source, method, seed]['whole'][robot][rmse],
                                          results[source, 'alone', seed]['whole'][robot][rmse])]
                    if fused > HURT_RATIO * alone + HURT_MARGIN_M]
            print(f'- fusion never hurts, {method} against alone: '
                  + ('holds for every robot and seed' if not hurt
                     else 'exceeded by ' + ', '.join(hurt)))
        print()
    for method in methods:
        strategy, _, what = METHODS[method]
        print(f'- `{method}`: {what} (broker `{strategy}`).')
    return 0


if __name__ == '__main__':
    sys.exit(main())
