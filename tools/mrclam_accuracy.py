"""Pose RMSE of the FastSLAM core on a whole MRCLAM dataset, offline, per filter variant.

    python tools/mrclam_accuracy.py [DATASET_DIR] [--particles 100] [--seeds 0,1]
        [--true-map] [--lag-s L] [--turn-speed-scale S] [--motion-noise A,H] [--still-without-noise]

Runs each robot alone through the core as the robot node drives it
(estimate_mrclam_noise.offline_run) on the imported data, over every step (with the importer's
odometry corrections and R of config/mrclam.yaml unless overridden), and prints the pose RMSE
per robot, their mean and the time per robot run. Each robot's filter seed is
``1000 * seed + index + 1``, as run_scenario's.

--true-map  every particle starts with the surveyed map (the bound of what a map can give).
--lag-s L, --turn-speed-scale S  the importer's odometry corrections instead of
            import.odometry_lag_s and import.turn_speed_scale (0 and 1: uncorrected).
--still-without-noise  zero controls are not predicted (a still robot does not diffuse).
--motion-noise A,H  R = diag(A, H) per control instead of fastslam_node.motion_noise.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np
import yaml

sys.path[:0] = [str(Path(__file__).resolve().parent)]

import estimate_mrclam_noise as noise_tool  # noqa: E402
from estimate_mrclam_noise import mrclam  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('dataset', nargs='?', default=str(noise_tool.DEFAULT_DATASET))
    parser.add_argument('--particles', type=int, default=100)
    parser.add_argument('--seeds', default='0')
    parser.add_argument('--robots', default='')
    parser.add_argument('--true-map', action='store_true')
    parser.add_argument('--lag-s', type=float)
    parser.add_argument('--turn-speed-scale', type=float)
    parser.add_argument('--still-without-noise', action='store_true')
    parser.add_argument('--motion-noise', default='', help='along,heading variances per control')
    options = parser.parse_args(argv)
    dataset = mrclam.load_dataset(options.dataset)
    config = yaml.safe_load(noise_tool.CONFIG_PATH.read_text())
    noise, node = config['measurement_noise'], config['fastslam_node']
    if options.lag_s is None:
        options.lag_s = float(config['import'].get('odometry_lag_s', 0.0))
    if options.turn_speed_scale is None:
        options.turn_speed_scale = float(config['import'].get('turn_speed_scale', 1.0))
    conversion = mrclam.convert(dataset, mrclam.ConversionOptions(
        range_std_m=noise['range_std_m'], range_std_per_m=noise['range_std_per_m'],
        bearing_std_rad=noise['bearing_std_rad'], step_end_odometry=True,
        odometry_lag_s=options.lag_s, turn_speed_scale=options.turn_speed_scale))
    motion_noise = tuple(map(tuple, np.reshape(node['motion_noise'], (2, 2))))
    if options.motion_noise:
        along, heading = map(float, options.motion_noise.split(','))
        motion_noise = ((along, 0.0), (0.0, heading))
    filter_config = noise_tool.filter_config(num_particles=options.particles,
                                             motion_noise=motion_noise)
    names = options.robots.split(',') if options.robots else list(conversion.robots)
    print(f'{conversion.steps} steps; {options.particles} particles, '
          f'{"true map" if options.true_map else "alone"}, lag '
          f'{options.lag_s:g} s, turn speed x{options.turn_speed_scale:g}, still without noise '
          f'{options.still_without_noise}, R diag {motion_noise[0][0]:g}, {motion_noise[1][1]:g}')
    for seed in map(int, options.seeds.split(',')):
        rmse, seconds = [], []
        for name in names:
            index = list(conversion.robots).index(name)
            start = time.perf_counter()
            errors = noise_tool.offline_run(
                conversion, name, filter_config, np.random.default_rng(1000 * seed + index + 1),
                true_map=options.true_map, still_without_noise=options.still_without_noise)
            seconds.append(time.perf_counter() - start)
            rmse.append(float(np.sqrt(np.mean(errors ** 2))))
        print(f'seed {seed}: RMSE ' + ' '.join(f'{n} {r:.3f}' for n, r in zip(names, rmse))
              + f' | mean {np.mean(rmse):.3f} | {np.mean(seconds):.1f} s/robot',
              flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
