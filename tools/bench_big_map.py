#!/usr/bin/env python3
"""Benchmark of one robot's FastSLAM against the size of its map: time, memory and honesty.

The field: ``M`` landmarks scattered uniformly at 0.3 per m^2 over a square (about 7.5 in
view of the report's sensor, range 4 m and 180 degrees), driven over once by a lawnmower path
(rows 6 m apart along x, half-circle turns, 0.25 m per step), so that every landmark is seen
from one row and seen again from the next: ``M`` = 1,000 takes about 2,700 steps and 10,000
about 24,000. The world's noise: 1 cm and 0.057 deg (std) per step of odometry, 10 cm per axis of
observation; the filter is told it; 100 particles. Each (map size, mode) runs in its own process, so
its peak memory is its own. Output, one line per run::

    big_map landmarks=<M> mode=<mode> window=<W> steps=<T> mapped=<M'> peak_rss_mb=<...>
        ms_cpu_per_step=<median> late_ms_cpu_per_step=<median of the last 10 %>
        max_ms_cpu_per_step=<largest> pose_nees=<mean> pose_in95=<fraction of steps>
        map_nees=<mean> map_in95=<fraction of final landmarks> pose_rmse_m=<...>
        map_rmse_m=<...>

``mode``: ``error_model`` (the default reported covariance, with its window of
``FastSlamConfig.error_model_window`` landmarks), ``dense`` (the error model with no window:
the whole map jointly with the pose) and ``particles`` (the particles' own covariances, as the
report). CPU time is the process's (``time.process_time``) around ``FastSlam.step``; the
simulation is not counted. NEES: 3 dof for the pose at every step, 2 per landmark of the
final map (in 95 %: inside the chi-square bound). ``--quick`` runs the first 150 steps of
each size (a check that it runs). The source trees are put first on ``sys.path``.
"""
import argparse
import dataclasses
import json
import math
from pathlib import Path
import resource
import subprocess
import sys
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / 'ros2_ws' / 'src' / package)
                for package in ('fastslam_robot', 'fastslam_sim', 'fastslam_util')]

from fastslam_robot.core import FastSlam, FastSlamConfig, Observations  # noqa: E402
from fastslam_sim.core.scenario import (DEFAULT_FOV_DEG, DEFAULT_MAX_RANGE_M, Field,  # noqa: E402
                                        RobotSpec, Scenario)
from fastslam_sim.core.world import simulate  # noqa: E402
from fastslam_util.rules import wrap_angle  # noqa: E402

MAP_SIZES = (24, 1000, 10000)
MODES = ('error_model', 'dense', 'particles')
# The dense model's memory grows with the square of the map: beyond this it is not run.
DENSE_MAX_LANDMARKS = 3000
DENSITY = 0.3  # landmarks per m^2
ROW_SPACING_M = 6.0
STEP_M = 0.25
PARTICLES = 100
QUICK_STEPS = 150
# The odometry is better than the generated scenarios' (0.18 deg per step): over 24,000 steps
# of one pass, theirs leaves the filter tens of metres off, where no linearised covariance
# holds, and that is not what the bench is for.
MOTION_R = ((1e-4, 0.0), (0.0, 1e-6))
OBSERVATION_Q = ((0.01, 0.0), (0.0, 0.01))
CHI2_95 = {2: 5.991, 3: 7.815}


def lawnmower_scenario(landmarks, seed=1):
    """The field of the module docstring with ``landmarks`` landmarks."""
    side = math.sqrt(landmarks / DENSITY)
    rng = np.random.default_rng(seed)
    positions = rng.uniform(0.0, side, size=(landmarks, 2))
    rows = max(1, math.ceil(side / ROW_SPACING_M))
    straight = max(1, round(side / STEP_M))
    radius = 0.5 * ROW_SPACING_M
    turn = max(1, round(math.pi * radius / STEP_M))
    controls = []
    for row in range(rows):
        controls += [(STEP_M, 0.0)] * straight
        if row + 1 < rows:  # half a circle, left and right in turn
            rotation = math.pi / turn * (1.0 if row % 2 == 0 else -1.0)
            controls += [(math.pi * radius / turn, rotation)] * turn
    controls = np.array(controls)
    start = (0.0, 0.5 * ROW_SPACING_M, 0.0)
    margin = ROW_SPACING_M
    return Scenario(
        name=f'lawnmower_{landmarks}', description='bench_big_map field',
        field=Field(-margin, side + margin, -margin, rows * ROW_SPACING_M + margin),
        landmark_ids=np.arange(landmarks) + 1, landmark_positions=positions,
        robots=(RobotSpec(name='robot1', start_pose=start, controls=controls),),
        motion_noise=np.array(MOTION_R), observation_noise=np.array(OBSERVATION_Q),
        max_range_m=DEFAULT_MAX_RANGE_M, fov_rad=math.radians(DEFAULT_FOV_DEG),
        steps=len(controls), step_period_s=0.1, seed=seed)


def one_run(landmarks, mode, steps=None, window=None):
    """Figures of one run (module docstring) as a dict."""
    scenario = lawnmower_scenario(landmarks)
    if steps is not None and steps < scenario.steps:  # only the steps run are simulated
        robot = scenario.robots[0]
        scenario = dataclasses.replace(
            scenario, steps=steps,
            robots=(dataclasses.replace(robot, controls=robot.controls[:steps]),))
    run = simulate(scenario)
    controls = run.controls['robot1']
    observations = run.observations['robot1']
    truth = run.true_poses['robot1']
    fields = dict(num_particles=PARTICLES, max_landmarks=landmarks,
                  motion_noise=tuple(map(tuple, scenario.motion_noise)),
                  observation_noise=tuple(map(tuple, scenario.observation_noise)))
    if mode == 'particles':
        fields.update(reported_covariance='particles',
                      external_estimate_mode='information_update')
    elif mode == 'dense':
        fields['error_model_window'] = landmarks
    elif window is not None:
        fields['error_model_window'] = window
    config = FastSlamConfig(**fields).validate()
    slam = FastSlam(config, np.random.default_rng(1), truth[0])
    times, pose_nees, pose_errors = [], [], []
    for index, (control, (ids, xy)) in enumerate(zip(controls, observations)):
        start = time.process_time()
        slam.step(control, Observations(ids=ids, xy=xy))
        times.append(time.process_time() - start)
        mean, covariance = slam.pose_estimate()
        error = truth[index + 1] - mean
        error[2] = wrap_angle(error[2])
        pose_errors.append(error[:2])
        pose_nees.append(float(error @ np.linalg.pinv(covariance, hermitian=True) @ error))  # singular at first
    estimates = slam.landmark_estimates()
    ids, means, covariances = estimates.ids, estimates.means, estimates.covariances
    true_xy = scenario.landmark_positions[np.searchsorted(scenario.landmark_ids, ids)]
    map_errors = true_xy - means
    map_nees = np.einsum('ki,ki->k', map_errors,
                         np.linalg.solve(covariances, map_errors[..., None])[..., 0])
    times = 1e3 * np.array(times)
    late = times[int(0.9 * len(times)):]
    return dict(
        landmarks=landmarks, mode=mode, window=config.error_model_window, steps=len(times),
        mapped=len(ids), peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        ms_cpu_per_step=float(np.median(times)), late_ms_cpu_per_step=float(np.median(late)),
        max_ms_cpu_per_step=float(times.max()), pose_nees=float(np.mean(pose_nees)),
        pose_in95=float(np.mean(np.array(pose_nees) <= CHI2_95[3])),
        map_nees=float(np.mean(map_nees)), map_in95=float(np.mean(map_nees <= CHI2_95[2])),
        pose_rmse_m=float(np.sqrt(np.mean(np.sum(np.square(pose_errors), axis=1)))),
        map_rmse_m=float(np.sqrt(np.mean(np.sum(np.square(map_errors), axis=1)))))


def line(figures):
    text = ' '.join(f'{key}={value:.4g}' if isinstance(value, float) else f'{key}={value}'
                    for key, value in figures.items())
    return f'big_map {text}'


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true',
                        help=f'the first {QUICK_STEPS} steps of each size only')
    parser.add_argument('--sizes', default=','.join(map(str, MAP_SIZES)),
                        help='map sizes, comma-separated')
    parser.add_argument('--modes', default=','.join(MODES), help=f'of {",".join(MODES)}')
    parser.add_argument('--window', type=int, default=None,
                        help='error_model_window of mode error_model (default the config\'s)')
    parser.add_argument('--one', action='store_true', help=argparse.SUPPRESS)  # a child run
    args = parser.parse_args()
    sizes = [int(size) for size in args.sizes.split(',')]
    modes = args.modes.split(',')
    if set(modes) - set(MODES):
        parser.error(f'--modes must be some of {MODES}')
    steps = QUICK_STEPS if args.quick else None
    if args.one:
        print(json.dumps(one_run(sizes[0], modes[0], steps, args.window)))
        return
    for size in sizes:
        for mode in modes:
            if mode == 'dense' and size > DENSE_MAX_LANDMARKS:
                gigabytes = 8 * (3 + 2 * size) ** 2 / 1e9
                print(f'big_map landmarks={size} mode=dense skipped: its covariance alone '
                      f'needs {gigabytes:.1f} GB', flush=True)
                continue
            command = [sys.executable, __file__, '--one', '--sizes', str(size), '--modes', mode]
            command += ['--quick'] if args.quick else []
            command += ['--window', str(args.window)] if args.window else []
            result = subprocess.run(command, capture_output=True, text=True, check=True)
            print(line(json.loads(result.stdout.splitlines()[-1])), flush=True)


if __name__ == '__main__':
    main()
