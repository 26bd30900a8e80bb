#!/usr/bin/env python3
"""The alignment study of docs/fusion.md: robots whose starts are unknown, against known starts.

    python tools/alignment_study.py [--scenarios paper_two_robots,four_robots,eight_robots]
        [--seeds 100-109] [--particles 100] [--correlation independent] [--jobs 2]
        [--save FILE] 2> progress.txt
    python tools/alignment_study.py --load progress.txt   # the tables of the runs it printed

Each run's figures go to stderr as it ends (``# SCENARIO seed N: JSON``), so that
``--load`` tabulates the runs of a study stopped early.

Runs each scenario and seed twice with the offline pipeline (fastslam_bringup.offline):
with known starts, and with no robot knowing its start (each maps in its own frame, the
broker aligns them into the fleet frame, robot1's; ``--correlation``: what the transform's
covariance assumes, ``AlignmentConfig.correlation``). Per robot it takes the step of its
first accepted alignment, whether it was refused again later, and at every step it is
aligned its transform's error against the truth (from the true start poses, in m and deg)
with its NEES, and its pose in the fleet frame (its own estimate moved by the transform,
the transform's uncertainty added) against the truth there. It prints markdown tables per
scenario over the robot-seeds other than robot1 (whose frame is the fleet frame):

- robots aligned, and the step of first alignment (mean and latest);
- the transform: rotation and translation error at the last step (mean, worst), its NEES
  over the aligned steps (3 dof: ideal 3) and the fraction inside the 95 % bound;
- the fleet-frame pose after alignment: RMSE [m], against the same robot's RMSE over the
  same steps with known starts (mean of the ratios, the worst ratio, how many worse than
  1.1), its NEES and fraction inside the 95 % bound; and the same for robot1 over the run.
"""
import argparse
import json
import math
import re
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from fastslam_bringup import offline
from fastslam_bringup.evaluation import POSE_NEES_BOUND_95, nees
from fastslam_util.rules import wrap_angle
from landmark_broker.core.alignment import (
    CORRELATIONS, AlignmentConfig, transform_between_poses, transform_error, transform_poses)

from consistency_study import parse_seeds

TARGET_RATIO = 1.1  # pose RMSE after alignment within 10 % of known starts
PROGRESS = re.compile(r'# (?P<scenario>\S+) seed (?P<seed>\d+): (?P<figures>\{.*\})')


def one_run(job):
    """Per robot, the figures of one scenario and seed (module docstring)."""
    scenario_name, seed, particles, alignment = job
    scenario = offline.as_scenario(scenario_name)
    names = [robot.name for robot in scenario.robots]
    starts = {robot.name: tuple(robot.start_pose.tolist()) for robot in scenario.robots}
    fleet = names[0]
    world_in_fleet = transform_between_poses(starts[fleet], (0.0, 0.0, 0.0))
    steps = {name: [] for name in names}  # (step, status, reason, transform, cov, pose, cov, truth)

    def observe(step, inputs, loops, broker):
        states = broker.alignment_states
        for name in names:
            state = states.get(name)
            pose, covariance = loops[name].slam.pose_estimate()
            steps[name].append((step, None if state is None else state.status,
                                None if state is None else state.reason,
                                None if state is None else state.transform,
                                None if state is None else state.covariance,
                                np.array(pose, dtype=float), np.array(covariance, dtype=float),
                                np.array(inputs[name].true_pose, dtype=float)))

    known = offline.scenario_run(scenario, seed, particles)
    offline.scenario_run(scenario, seed, particles, unknown_starts=names, observe=observe,
                         broker_options=dict(alignment=alignment))
    figures = {}
    for name in names:
        truth = transform_between_poses(starts[fleet], starts[name])
        robot_known = known.robots[name]
        known_error = dict(zip(robot_known.steps.tolist(), robot_known.position_error_m))
        aligned = [row for row in steps[name] if row[1] == 'aligned']
        first = aligned[0][0] if aligned else None
        reasons = sorted({row[2] for row in steps[name] if row[2] is not None
                          and first is not None and row[0] > first})
        entry = dict(first_aligned_step=first, refused_after=reasons,
                     steps_aligned=len(aligned), steps=len(steps[name]))
        if aligned:
            transform_nees, errors, fleet_nees, known_errors = [], [], [], []
            for step, _, _, transform, covariance, pose, pose_covariance, true_pose in aligned:
                if name != fleet:
                    rotation, translation, value = transform_error(transform, covariance, truth)
                    transform_nees.append(value)
                fleet_pose, fleet_covariance = transform_poses(transform, covariance, [pose],
                                                               [pose_covariance])
                true_fleet, _ = transform_poses(world_in_fleet, np.zeros((3, 3)), [true_pose],
                                                [np.zeros((3, 3))])
                error = fleet_pose[0] - true_fleet[0]
                error[2] = wrap_angle(error[2])
                errors.append(math.hypot(error[0], error[1]))
                fleet_nees.append(float(nees(error[None], fleet_covariance)[0]))
                known_errors.append(known_error[step])
            rmse = math.sqrt(np.mean(np.square(errors)))
            known_rmse = math.sqrt(np.mean(np.square(known_errors)))
            # NaN where a pose covariance is singular (collapsed particles, as the evaluation)
            fleet_nees = np.array(fleet_nees)[np.isfinite(fleet_nees)]
            entry.update(pose_rmse_m=rmse, known_pose_rmse_m=known_rmse,
                         pose_nees=float(np.mean(fleet_nees)),
                         pose_in95=float(np.mean(fleet_nees <= POSE_NEES_BOUND_95)))
            if name != fleet:
                rotation, translation, _ = transform_error(aligned[-1][3], aligned[-1][4], truth)
                entry.update(rotation_error_deg=math.degrees(rotation),
                             translation_error_m=translation,
                             transform_nees=float(np.mean(transform_nees)),
                             transform_in95=float(np.mean(np.array(transform_nees)
                                                          <= POSE_NEES_BOUND_95)))
        figures[name] = entry
    return figures


def table(scenario, seeds, results):
    """The markdown rows of one scenario (module docstring)."""
    robots = [(seed, name, entry) for seed in seeds
              for name, entry in results[scenario, seed].items()]
    fleet_name = next(iter(results[scenario, seeds[0]]))
    others = [(seed, name, e) for seed, name, e in robots if name != fleet_name]
    aligned = [(seed, name, e) for seed, name, e in others if e['first_aligned_step'] is not None]
    lines = [f'### {scenario}: {len(seeds)} seeds ({seeds[0]}-{seeds[-1]}), '
             f'{len(others)} robot-seeds besides {fleet_name}', '']
    first_steps = [e['first_aligned_step'] for _, _, e in aligned]
    refused = [(seed, name, e['refused_after']) for seed, name, e in aligned
               if e['refused_after']]
    lines.append(f'- aligned: {len(aligned)} of {len(others)}; first alignment at step '
                 f'{np.mean(first_steps):.0f} on average, latest {max(first_steps)}'
                 if aligned else f'- aligned: 0 of {len(others)}')
    lines.append(f'- refused again after aligning: {len(refused)} robot-seeds'
                 + (f' ({", ".join(f"seed {s} {n}: {r}" for s, n, r in refused[:5])})'
                    if refused else ''))
    if not aligned:
        return lines
    rotation = [e['rotation_error_deg'] for _, _, e in aligned]
    translation = [e['translation_error_m'] for _, _, e in aligned]
    transform_nees = [e['transform_nees'] for _, _, e in aligned]
    transform_in95 = [e['transform_in95'] for _, _, e in aligned]
    lines.append(f'- transform at the last step: rotation error {np.mean(rotation):.2f} deg '
                 f'(worst {max(rotation):.2f}), translation error {np.mean(translation):.3f} m '
                 f'(worst {max(translation):.3f}); NEES over the aligned steps '
                 f'{np.mean(transform_nees):.2f} (worst robot-seed {max(transform_nees):.1f}), '
                 f'in 95 % {np.mean(transform_in95):.3f} (lowest {min(transform_in95):.3f})')
    lines += ['', '| robots | pose RMSE after alignment [m] | known starts, same steps [m] | '
              'ratio (mean, worst) | ratio > 1.1 | pose NEES | pose in 95 % |',
              '|---|---:|---:|---:|---:|---:|---:|']
    fleet = [(seed, name, e) for seed, name, e in robots if name == fleet_name]
    for label, group in (('others (aligned)', aligned), (fleet_name, fleet)):
        ratios = [e['pose_rmse_m'] / e['known_pose_rmse_m'] for _, _, e in group]
        worst = int(np.argmax(ratios))
        lines.append(
            f'| {label} | {np.mean([e["pose_rmse_m"] for _, _, e in group]):.3f} | '
            f'{np.mean([e["known_pose_rmse_m"] for _, _, e in group]):.3f} | '
            f'{np.mean(ratios):.2f}, {ratios[worst]:.2f} (seed {group[worst][0]} '
            f'{group[worst][1]}) | {sum(r > TARGET_RATIO for r in ratios)} of {len(ratios)} | '
            f'{np.mean([e["pose_nees"] for _, _, e in group]):.2f} | '
            f'{np.mean([e["pose_in95"] for _, _, e in group]):.3f} |')
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenarios', default='paper_two_robots,four_robots,eight_robots')
    parser.add_argument('--seeds', default='100-109', help='e.g. 1,2,3 or 100-109')
    parser.add_argument('--particles', type=int, default=100)
    parser.add_argument('--correlation', choices=CORRELATIONS, default='unknown',
                        help='AlignmentConfig.correlation (default %(default)s, the broker\'s)')
    parser.add_argument('--max-rotation-std-deg', type=float,
                        default=math.degrees(AlignmentConfig.max_rotation_std_rad),
                        help='AlignmentConfig.max_rotation_std_rad, in degrees (default '
                        '%(default).2g)')
    parser.add_argument('--jobs', type=int, default=1, help='runs in parallel (processes)')
    parser.add_argument('--save', metavar='FILE', help='also write every run\'s figures (JSON)')
    parser.add_argument('--load', metavar='FILE', help='tabulate the runs a study printed to '
                        'stderr instead of running any')
    options = parser.parse_args(argv)
    results = {}
    if options.load:
        with open(options.load) as file:
            for line in file:
                match = PROGRESS.fullmatch(line.strip())
                if match:
                    results[match['scenario'], int(match['seed'])] = json.loads(match['figures'])
        scenarios = list(dict.fromkeys(scenario for scenario, _ in results))
    else:
        scenarios = options.scenarios.split(',')
        alignment = AlignmentConfig(
            correlation=options.correlation,
            max_rotation_std_rad=math.radians(options.max_rotation_std_deg)).validate()
        jobs = [(scenario, seed, options.particles, alignment)
                for scenario in scenarios for seed in parse_seeds(options.seeds)]
        with ProcessPoolExecutor(options.jobs) as pool:
            for job, figures in zip(jobs, pool.map(one_run, jobs)):
                results[job[:2]] = figures
                print(f'# {job[0]} seed {job[1]}: {json.dumps(figures)}', file=sys.stderr,
                      flush=True)
    if options.save:
        with open(options.save, 'w') as file:
            json.dump([[list(key), value] for key, value in results.items()], file, indent=1)
    for scenario in scenarios:
        seeds = sorted(seed for name, seed in results if name == scenario)
        print('\n'.join(table(scenario, seeds, results)), end='\n\n', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
