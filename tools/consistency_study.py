#!/usr/bin/env python3
"""The consistency study of docs/consistency.md: every method on the simulator, one table.

    python tools/consistency_study.py [--scenarios paper_two_robots,four_robots]
        [--seeds 1,2,3,4,5] [--particles 100] [--methods default,report,...]

Runs each method (a broker strategy and FastSlamConfig fields) over the seeds with the
offline pipeline (fastslam_bringup.offline: a synchronous run's estimates without DDS) and
prints a markdown table: per scenario and method, the mean over seeds and robots of pose,
landmark and shared-landmark RMSE, the pose and landmark NEES means and the fraction of
poses (every step) and final-map landmarks inside their 95 % chi-square bound.
"""
import argparse
import sys
import time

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
    'alone': ('none', {}, 'FastSLAM 1.0 with the error model, no fusion'),
    'alone_fastslam2': ('none', dict(proposal='fastslam2'),
                        'FastSLAM 2.0 with the error model, no fusion'),
    'alone_particles': ('none', PARTICLE_COVARIANCE, 'FastSLAM 1.0, particle covariances, '
                        'no fusion'),
}
COLUMNS = ('pose RMSE [m]', 'landmark RMSE [m]', 'shared RMSE [m]', 'pose NEES',
           'pose in 95 %', 'landmark NEES', 'landmarks in 95 %')
ORDER = ('pose_rmse_m', 'landmark_rmse_m', 'shared_landmark_rmse_m', 'pose_nees_mean',
         'pose_nees_within_95', 'landmark_nees_mean', 'landmark_nees_within_95')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--scenarios', default='paper_two_robots,four_robots')
    parser.add_argument('--seeds', default='1,2,3,4,5')
    parser.add_argument('--particles', type=int, default=100)
    parser.add_argument('--methods', default=','.join(METHODS))
    options = parser.parse_args(argv)
    seeds = [int(s) for s in options.seeds.split(',')]
    print(f'Seeds {options.seeds}, {options.particles} particles; means over seeds and robots.')
    print()
    print('| scenario | method | ' + ' | '.join(COLUMNS) + ' |')
    print('|---|---|' + '---:|' * len(COLUMNS))
    for scenario in options.scenarios.split(','):
        for name in options.methods.split(','):
            strategy, fields, _ = METHODS[name]
            started = time.perf_counter()
            rows = [values for seed in seeds for values in offline.summary_rows(
                offline.scenario_run(scenario, seed, options.particles, strategy,
                                     overrides=fields)).values()]
            mean = dict(zip(offline.SUMMARY_KEYS, np.nanmean(np.array(rows, float), axis=0)))
            cells = [f'{mean[k]:.3f}' if 'rmse' in k or 'within' in k else f'{mean[k]:.2f}'
                     for k in ORDER]
            print(f'| {scenario} | {name} | ' + ' | '.join(cells) + ' |', flush=True)
            print(f'# {scenario} {name}: {time.perf_counter() - started:.0f} s',
                  file=sys.stderr, flush=True)
    print()
    for name, (strategy, _, what) in METHODS.items():
        print(f'- `{name}`: {what} (broker `{strategy}`).')
    return 0


if __name__ == '__main__':
    sys.exit(main())
