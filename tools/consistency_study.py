#!/usr/bin/env python3
"""The study of docs/consistency.md and docs/mrclam.md: methods compared, means and tails.

    python tools/consistency_study.py [--scenarios paper_two_robots,four_robots]
        [--seeds 1-5] [--particles 100] [--methods default,alone,...] [--jobs 2]
        [--told-noise motion=0.5,observation=2] [--plant robot2:covariance_scale=0.1]
    python tools/consistency_study.py --mrclam path/to/MRCLAM_Dataset7 --seeds 0-4 \\
        --methods default,alone,report --split-step 2228 [--config mrclam.yaml]

Runs each method (a broker strategy, broker and FastSlamConfig fields) over the seeds with
the offline pipeline (fastslam_bringup.offline: a synchronous run's estimates without DDS)
and prints markdown tables:

- per scenario and method, the mean over seeds and robots of pose, landmark and
  shared-landmark RMSE, the pose and landmark NEES means and the fractions of poses (every
  step) and final-map landmarks inside their 95 % chi-square bound;
- the tails, per scenario and method: the lowest of those fractions over the robot-seeds,
  and, against the method ``alone`` when it is run, the worst ratio of a robot-seed's pose
  RMSE to its RMSE alone and how many robot-seeds fusion made worse beyond 5 % + 1 cm and
  beyond 25 % + 2 cm;
- each robot's pose RMSE per method (mean and range over the seeds).

Scenarios are shipped names, scenario files, or generated fields
``gen:robots=3,seed=5,layout=clusters`` (fields of fastslam_sim.core.generator.FieldSpec).
``--told-noise`` scales the standard deviations of the noise the filters are told (the
world keeps its own); ``--plant`` makes one robot report wrong estimates to the broker
(``covariance_scale=S``: its covariances times S; ``offset=D``: its means moved D m along
x). ``--split-step K`` adds the pose figures of the steps before K and from K (MRCLAM: the
half the parameters were fitted on, and the other).
"""
import argparse
import ast
import dataclasses
import json
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from fastslam_bringup import offline
from fastslam_robot.core.config import REPORT_ALGORITHM
from fastslam_sim.core.generator import FieldSpec, generate_scenario

PARTICLE_COVARIANCE = dict(reported_covariance='particles',
                           external_estimate_mode='information_update')
# name: (broker strategy, FastSlamConfig fields, what it is); a strategy may carry broker
# fields as 'strategy:field=value,...'.
METHODS = {
    'report': ('mean', REPORT_ALGORITHM, "the report: FastSLAM 1.0, mean fusion, replace"),
    'previous': ('covariance_intersection', PARTICLE_COVARIANCE,
                 'the previous default: particle covariances, CI, information update'),
    'fastslam2_particles': ('covariance_intersection',
                            dict(PARTICLE_COVARIANCE, proposal='fastslam2'),
                            'FastSLAM 2.0 with particle covariances, CI, information update'),
    'default': ('covariance_intersection', {},
                'the default: error model, CI, joint correction, the run\'s proposal (the '
                'simulator: FastSLAM 1.0; MRCLAM\'s config: 2.0)'),
    'default_fastslam2': ('covariance_intersection', dict(proposal='fastslam2'),
                          'FastSLAM 2.0, error model, CI, joint correction'),
    'default_inverse_covariance': ('inverse_covariance', {},
                                   'error model, channel filter, joint correction'),
    'default_information_update': ('covariance_intersection',
                                   dict(external_estimate_mode='information_update'),
                                   'error model, CI, information update into the particles'),
    'default_no_gate': ('covariance_intersection', dict(outlier_gate_probability=0.0),
                        'default without the outlier gate'),
    'fused_gate_99': ('covariance_intersection', dict(fused_landmark_gate_probability=0.99),
                      'default, a fused landmark that disagrees with the others left out (0.99)'),
    'fused_gate_999': ('covariance_intersection', dict(fused_landmark_gate_probability=0.999),
                       'default, a fused landmark that disagrees with the others left out '
                       '(0.999)'),
    'ic_fused_gate_99': ('inverse_covariance', dict(fused_landmark_gate_probability=0.99),
                         'channel filter, a fused landmark that disagrees with the others left '
                         'out (0.99)'),
    'conditioned': ('covariance_intersection', dict(condition_on_fused=True),
                    'default, reporting the covariance given the last fused map'),
    'ic_conditioned': ('inverse_covariance', dict(condition_on_fused=True),
                       'channel filter, reporting the covariance given the last fused map'),
    'conditioned_gate_99': ('covariance_intersection', dict(
        condition_on_fused=True, fused_landmark_gate_probability=0.99),
        'default, conditioned, fused landmark gate 0.99'),
    'learn': ('covariance_intersection', dict(learn_noise=True), 'default, learning its noise'),
    'ic_learn': ('inverse_covariance', dict(learn_noise=True),
                 'channel filter, learning its noise'),
    'alone_learn': ('none', dict(learn_noise=True), 'alone, learning its noise'),
    'consistent_99': ('covariance_intersection:consistency_gate_probability=0.99', {},
                      'default, the broker holding back estimates that disagree (0.99)'),
    'consistent_999': ('covariance_intersection:consistency_gate_probability=0.999', {},
                       'default, the broker holding back estimates that disagree (0.999)'),
    'ic_consistent_99': ('inverse_covariance:consistency_gate_probability=0.99',
                         dict(fused_landmark_gate_probability=0.99),
                         'channel filter, both gates (0.99)'),
    'trusting': ('covariance_intersection:disagreement_cusum_limit=0', {},
                 'the default, named for comparisons with the test over time: the broker '
                 'trusting every robot'),
    'cusum_2': ('covariance_intersection:disagreement_cusum_limit=2', {},
                'default, the broker distrusting a robot that disagrees over time (CUSUM 2)'),
    'cusum_10': ('covariance_intersection:disagreement_cusum_limit=10', {},
                 'default, the broker distrusting a robot that disagrees over time (CUSUM 10)'),
    'cusum_30': ('covariance_intersection:disagreement_cusum_limit=30', {},
                 'default, the broker distrusting a robot that disagrees over time (CUSUM 30)'),
    'candidate_ci': ('covariance_intersection:consistency_gate_probability=0.99', dict(
        learn_noise=True, condition_on_fused=True, fused_landmark_gate_probability=0.99),
        'CI, noise learned, covariance given the fused map, both gates (0.99)'),
    'candidate_ic': ('inverse_covariance:consistency_gate_probability=0.99', dict(
        learn_noise=True, condition_on_fused=True, fused_landmark_gate_probability=0.99),
        'channel filter, noise learned, covariance given the fused map, both gates (0.99)'),
    'candidate_ic_own_bound': ('inverse_covariance:consistency_gate_probability=0.99', dict(
        learn_noise=True, fused_landmark_gate_probability=0.99),
        'candidate_ic reporting its own bound, not the one given the fused map'),
    'candidate_ic_told': ('inverse_covariance:consistency_gate_probability=0.99', dict(
        condition_on_fused=True, fused_landmark_gate_probability=0.99),
        'candidate_ic with the told noise'),
    'alone': ('none', {}, 'the default without fusion'),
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
# Fusion hurts a robot-seed beyond RATIO x alone + MARGIN: the soft and the hard bound.
HURT_BOUNDS = ((1.05, 0.01), (1.25, 0.02))
PLANTS = ('covariance_scale', 'offset')


def parse_seeds(text):
    """``1,2,5-9`` as a list of ints."""
    seeds = []
    for part in text.split(','):
        first, _, last = part.partition('-')
        seeds.extend(range(int(first), int(last or first) + 1))
    return seeds


def parse_fields(text, what):
    """``a=1,b=x`` as a dict of Python literals (bare words as strings)."""
    fields = {}
    for item in filter(None, text.split(',')):
        name, _, value = item.partition('=')
        if not value:
            raise argparse.ArgumentTypeError(f'{what}: expected name=value, got {item!r}')
        try:
            fields[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            fields[name] = value
    return fields


def scenario_of(source):
    """A shipped name or file as it is; ``gen:...`` as the generated Scenario."""
    if not source.startswith('gen:'):
        return source
    fields = parse_fields(source[4:], 'gen')
    fields.setdefault('name', 'generated')
    return generate_scenario(FieldSpec(**fields))


def method_parts(method):
    """(strategy, broker fields, FastSlamConfig fields) of a method name."""
    strategy, fields, _ = METHODS[method]
    strategy, _, broker = strategy.partition(':')
    return strategy, parse_fields(broker, method), fields


def tamper_of(plant):
    """``{robot: f(estimates)}`` of a ``robot:kind=value`` plant, or None."""
    if not plant:
        return None
    robot, _, spec = plant.partition(':')
    (kind, value), = parse_fields(spec, 'plant').items()
    if kind not in PLANTS:
        raise argparse.ArgumentTypeError(f'plant: {kind!r} is not one of {PLANTS}')

    def tampered(estimates):
        if kind == 'covariance_scale':
            return dataclasses.replace(estimates, covariances=value * estimates.covariances)
        return dataclasses.replace(estimates, means=estimates.means + np.array([value, 0.0]))
    return {robot: tampered}


def one_run(job):
    """Per part, per robot, the summary values of one run (in a worker process)."""
    source, seed, particles, method, options = job
    strategy, broker, fields = method_parts(method)
    started = time.perf_counter()
    if options['mrclam']:
        series = offline.mrclam_run(source, seed, particles, strategy, options['config'],
                                    overrides=fields, broker_options=broker)
    else:
        series = offline.scenario_run(
            scenario_of(source), seed, particles, strategy, overrides=fields,
            told_noise=options['told_noise'], broker_options=broker,
            tamper=None if strategy == 'none' else tamper_of(options['plant']))
    parts = {'whole': (0, None)}
    if options['split_step'] is not None:
        parts.update(before=(0, options['split_step']), after=(options['split_step'], None))
    rows = {part: offline.summary_rows(series.poses_between(*steps))
            for part, steps in parts.items()}
    rmse = offline.SUMMARY_KEYS.index('pose_rmse_m')
    print(f'# {source} {method} seed {seed}: {time.perf_counter() - started:.0f} s; pose RMSE '
          + ' '.join(f'{robot} {values[rmse]:.3f}' for robot, values in rows['whole'].items()),
          file=sys.stderr, flush=True)
    return rows


def label(source):
    return source.rstrip('/').split('/')[-1]


def print_means(results, sources, methods, seeds, parts):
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
                print(f'| {label(source)} | {name} | ' + (f'{part} | ' if split else '')
                      + ' | '.join(cells) + ' |')
    print()


def print_tails(results, sources, methods, seeds, baseline='alone'):
    """The worst robot-seeds: honesty, and against ``baseline`` (alone), what fusion did to
    the pose."""
    key = offline.SUMMARY_KEYS.index
    header = ['robot-seeds', 'pose in 95 % min', 'landmarks in 95 % min',
              'pose in 95 % < 0.8', 'landmarks in 95 % < 0.8']
    if baseline in methods:
        header += ['worst fused / alone'] + [f'> {r:g} x alone + {100 * m:g} cm'
                                             for r, m in HURT_BOUNDS]
    print('| scenario | method | ' + ' | '.join(header) + ' |')
    print('|---|---|' + '---:|' * len(header))
    worst = {}
    for source in sources:
        for method in methods:
            runs = [(seed, robot, values) for seed in seeds
                    for robot, values in results[source, method, seed]['whole'].items()]
            cells = [str(len(runs))]
            for name in ('pose_nees_within_95', 'landmark_nees_within_95'):
                seed, robot, values = min(runs, key=lambda run: np.nan_to_num(
                    run[2][key(name)], nan=np.inf))
                cells.append(f'{values[key(name)]:.3f} ({robot} seed {seed})')
            for name in ('pose_nees_within_95', 'landmark_nees_within_95'):
                cells.append(str(sum(values[key(name)] < 0.8 for _, _, values in runs)))
            if baseline in methods:
                ratios = []
                for seed, robot, values in runs:
                    alone = results[source, baseline, seed]['whole'][robot][key('pose_rmse_m')]
                    ratios.append((values[key('pose_rmse_m')], alone, robot, seed))
                fused, alone, robot, seed = max(ratios, key=lambda r: r[0] / r[1])
                cells.append(f'{fused / alone:.2f} ({robot} seed {seed}: {fused:.3f} / '
                             f'{alone:.3f} m)')
                for ratio, margin in HURT_BOUNDS:
                    hurt = [r for r in ratios if r[0] > ratio * r[1] + margin]
                    cells.append(str(len(hurt)))
                    worst.setdefault((source, method), []).extend(
                        (r, ratio) for r in hurt if ratio == HURT_BOUNDS[0][0])
            name = f'**{method}**' if method == 'default' else method
            print(f'| {label(source)} | {name} | ' + ' | '.join(cells) + ' |')
    print()
    for (source, method), hurt in sorted(worst.items()):
        if method != baseline and hurt:
            print(f'- {label(source)} {method}: fusion worse than 5 % + 1 cm for '
                  + ', '.join(f'{robot} seed {seed} ({fused:.3f} fused, {alone:.3f} alone)'
                              for (fused, alone, robot, seed), _ in hurt))
    print()


def print_per_robot(results, sources, methods, seeds):
    rmse = offline.SUMMARY_KEYS.index('pose_rmse_m')
    for source in sources:
        robots = list(results[source, methods[0], seeds[0]]['whole'])
        if len(robots) > 8:
            continue
        print(f'Pose RMSE [m] per robot, whole run, mean (min-max) over seeds; '
              f'{label(source)}:')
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


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group()
    source.add_argument('--scenarios', default='paper_two_robots,four_robots',
                        help='shipped names, files or gen:FIELD=VALUE,... (separated by ;)')
    source.add_argument('--mrclam', metavar='DATASET_DIR', help='an MRCLAM dataset instead')
    parser.add_argument('--config', help='with --mrclam: its mrclam.yaml (default the package\'s)')
    parser.add_argument('--seeds', default='1-5', help='e.g. 1,2,3 or 100-129')
    parser.add_argument('--particles', type=int, default=100)
    parser.add_argument('--methods', default=None,
                        help=f'comma-separated (default {",".join(SIMULATOR_METHODS)}); of '
                        f'{",".join(METHODS)}')
    parser.add_argument('--told-noise', default='',
                        help='motion=F,observation=G: the filters are told F and G times the '
                        'world\'s noise standard deviations')
    parser.add_argument('--plant', default='',
                        help='ROBOT:covariance_scale=S or ROBOT:offset=D (fused methods)')
    parser.add_argument('--split-step', type=int, metavar='K',
                        help='also the pose figures of steps < K and >= K')
    parser.add_argument('--jobs', type=int, default=1, help='runs in parallel (processes)')
    parser.add_argument('--baseline', default='alone',
                        help='the method fusion is held to (default %(default)s)')
    parser.add_argument('--save', metavar='FILE', help='also write every run\'s figures (JSON)')
    parser.add_argument('--load', metavar='FILE', help='tabulate a saved study instead of '
                        'running one (its seeds, methods and scenarios)')
    options = parser.parse_args(argv)
    seeds = parse_seeds(options.seeds)
    methods = (options.methods or ','.join(SIMULATOR_METHODS)).split(',')
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        parser.error(f'unknown methods {unknown}; known: {", ".join(METHODS)}')
    told = parse_fields(options.told_noise, '--told-noise')
    if set(told) - {'motion', 'observation'}:
        parser.error(f'--told-noise: only motion and observation, got {sorted(told)}')
    tamper_of(options.plant)  # a bad plant fails here, not in a worker
    sources = [options.mrclam] if options.mrclam else options.scenarios.split(
        ';' if ';' in options.scenarios or 'gen:' in options.scenarios else ',')
    settings = dict(mrclam=bool(options.mrclam), config=options.config,
                    split_step=options.split_step, plant=options.plant,
                    told_noise=(told.get('motion', 1.0), told.get('observation', 1.0)))
    if options.load:
        with open(options.load) as file:
            saved = json.load(file)
        results = {tuple(key): rows for key, rows in saved['results']}
        sources, methods, seeds = saved['sources'], saved['methods'], saved['seeds']
        contiguous = seeds == list(range(min(seeds), max(seeds) + 1))
        options.seeds = (f'{min(seeds)}-{max(seeds)}' if contiguous
                         else ','.join(map(str, seeds)))
    else:
        jobs = [(source, seed, options.particles, method, settings)
                for source in sources for method in methods for seed in seeds]
        with ProcessPoolExecutor(options.jobs) as pool:
            results = dict(zip([(j[0], j[3], j[1]) for j in jobs], pool.map(one_run, jobs)))
    if options.save:
        with open(options.save, 'w') as file:
            json.dump({'sources': sources, 'methods': methods, 'seeds': seeds,
                       'results': [[list(key), {part: {robot: [float(v) for v in values]
                                                       for robot, values in rows.items()}
                                                for part, rows in parts_rows.items()}]
                                   for key, parts_rows in results.items()]}, file)
    parts = list(next(iter(results.values())))

    print(f'Seeds {options.seeds}, {options.particles} particles'
          + (f', filters told {options.told_noise} x the noise std' if told else '')
          + (f', planted {options.plant}' if options.plant else '')
          + '; means over seeds and robots.')
    print()
    print_means(results, sources, methods, seeds, parts)
    print('Tails over the robot-seeds:')
    print()
    print_tails(results, sources, methods, seeds, options.baseline)
    print_per_robot(results, sources, methods, seeds)
    for method in methods:
        strategy, _, what = METHODS[method]
        print(f'- `{method}`: {what} (broker `{strategy}`).')
    return 0


if __name__ == '__main__':
    sys.exit(main())
