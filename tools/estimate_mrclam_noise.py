"""Estimate the odometry and measurement noise of an MRCLAM dataset against its ground truth.

    python tools/estimate_mrclam_noise.py [DATASET_DIR] [--write] [--filter-check]

Prints the figures behind ros2_ws/src/fastslam_mrclam/config/mrclam.yaml and, with --write,
rewrites that file with them (its comments say how each value was chosen). DATASET_DIR
defaults to ../shared/datasets/mrclam/MRCLAM_Dataset7 beside the repository.

Odometry corrections
    The robots follow their commands late and drive slower than commanded in turns. The lag
    is the candidate (0-0.4 s) that minimises the mean square error of the commanded heading
    change against the true one over 1 s windows; the turn speed scale, at that lag, is the
    true over the commanded distance over the 1 s windows whose middle commands a turn
    (true distance: the chord of the window, which Vicon jitter does not lengthen as it does
    a path; within 0.7 % of the arc at 0.4 rad/s). Both are fitted on the same data the
    filter is then evaluated on. The odometry statistics below are of the corrected
    odometry (the one import_mrclam writes).
Odometry
    Each odometry increment (one row to the next, ~15 ms) is one control of the robot
    node: ``(d, dth) = (v dt, w dt)``. The same increment of the ground truth (Vicon,
    interpolated at the two row times) gives the true control; the residual covariance
    of ``(d, dth)`` per increment is printed, but at 15 ms it is mostly Vicon jitter
    (millimetres, milliradians) and says little about how odometry drifts. The drift is
    measured over windows of n increments (one step, 1 s, 5 s, 10 s): the mean square
    residual of the window's motion (along-track distance, heading change) divided by n
    is the per-control variance of a random walk that would spread as far over that
    window. R is taken from the 5 s window, the order of the time between landmark
    sightings: it includes the systematic part (commanded, not measured, velocities).
Measurements
    Range and bearing of every landmark measurement against those predicted from the
    true pose (interpolated at the measurement time) and the surveyed landmark. Outliers
    are residuals beyond 5 robust standard deviations (1.4826 MAD) in range or bearing;
    they are counted and left out of the fit. The range standard deviation is fitted as
    ``a + b r`` over 1 m range bins (weighted by count), the bearing's is the inlier
    standard deviation. Robot-to-robot sightings are compared with the seen robot's
    true position and printed for information.
--filter-check
    Runs the FastSLAM core (fastslam_robot, as the node would) offline over the first
    300 s of each robot with the chosen parameters and prints pose RMSE against dead
    reckoning; a check, not a fit.
"""
import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / 'ros2_ws' / 'src' / package)
                for package in ('fastslam_util', 'fastslam_mrclam', 'fastslam_robot')]

from fastslam_robot.core import FastSlam, FastSlamConfig, Observations  # noqa: E402
from fastslam_robot.core.odometry import OdometryTrack  # noqa: E402
from fastslam_mrclam import mrclam  # noqa: E402
from fastslam_util.rules import wrap_angle  # noqa: E402

DEFAULT_DATASET = REPO.parent / 'shared' / 'datasets' / 'mrclam' / 'MRCLAM_Dataset7'
CONFIG_PATH = REPO / 'ros2_ws' / 'src' / 'fastslam_mrclam' / 'config' / 'mrclam.yaml'
# Input bounds of the robot nodes on this data: written into CONFIG_PATH, used offline.
NODE_BOUNDS = dict(max_observation_range_m=12.0, max_step_distance_m=0.5,
                   max_step_rotation_rad=1.0)
WINDOWS = (1, 13, 67, 335, 670)  # increments: one, one 0.2 s step, ~1 s, ~5 s, ~10 s
CHOSEN_WINDOW = 335
MAX_INCREMENT_S = 0.1  # increments across longer odometry gaps are left out of the statistics
OUTLIER_SIGMAS = 5.0
RANGE_BINS_M = np.arange(0.0, 10.0, 1.0)
MIN_BIN_COUNT = 50
LAGS_S = np.round(np.arange(0.0, 0.41, 0.02), 2)  # candidate lags behind the commands [s]
FIT_WINDOW_S = 1.0


def robust_std(values, axis=0):
    values = np.asarray(values)
    median = np.median(values, axis=axis)
    return 1.4826 * np.median(np.abs(values - median), axis=axis)


def relative_motion(start, end):
    """(along, lateral, heading change) of ``end`` in the frame of ``start``, shape (..., 3)."""
    dx, dy = end[..., 0] - start[..., 0], end[..., 1] - start[..., 1]
    c, s = np.cos(start[..., 2]), np.sin(start[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy,
                     wrap_angle(end[..., 2] - start[..., 2])], -1)


def odometry_corrections(dataset):
    """``(lag [s], turn speed scale, per-lag heading MSE, per-robot scales)`` of the commands."""
    def windows(robot, lag):
        t = (robot.odometry_ns - robot.odometry_ns[0]) / 1e9 + lag
        dt = np.diff(t)
        heading = np.concatenate([[0.0], np.cumsum(robot.odometry[:-1, 1] * dt)])
        distance = np.concatenate([[0.0], np.cumsum(robot.odometry[:-1, 0] * dt)])
        truth_t = (robot.ground_truth_ns - robot.odometry_ns[0]) / 1e9
        grid = np.arange(t[0], t[-1] - FIT_WINDOW_S, FIT_WINDOW_S)
        true = np.column_stack([np.interp(grid, truth_t, robot.ground_truth[:, 0]),
                                np.interp(grid, truth_t, robot.ground_truth[:, 1]),
                                np.interp(grid, truth_t, np.unwrap(robot.ground_truth[:, 2]))])
        heading_error = np.diff(true[:, 2]) - np.diff(np.interp(grid, t, heading))
        turning = np.abs(np.interp(grid[:-1] + FIT_WINDOW_S / 2, t, robot.odometry[:, 1])
                         ) > mrclam.TURN_RATE_MIN_RAD_S
        chord = np.hypot(*np.diff(true[:, :2], axis=0).T)
        commanded = np.diff(np.interp(grid, t, distance))
        return heading_error, chord[turning].sum(), commanded[turning].sum()

    mse = [float(np.mean(np.concatenate([windows(r, lag)[0] for r in dataset.robots.values()])
                         ** 2)) for lag in LAGS_S]
    lag = float(LAGS_S[int(np.argmin(mse))])
    sums = {name: windows(robot, lag)[1:] for name, robot in dataset.robots.items()}
    scale = sum(s[0] for s in sums.values()) / sum(s[1] for s in sums.values())
    return lag, float(scale), mse, {name: s[0] / s[1] for name, s in sums.items()}


def odometry_statistics(dataset):
    """Per-increment and windowed odometry residuals over all robots."""
    increments, windows = [], {n: [] for n in WINDOWS}
    stationary, rows = 0, 0
    for robot in dataset.robots.values():
        stamps, _ = mrclam.strictly_increasing(robot.odometry_ns)
        truth = mrclam.interpolate_poses(stamps, robot.ground_truth_ns, robot.ground_truth)
        times = (stamps - stamps[0]) / 1e9
        dt = np.diff(times)
        odometry = mrclam.integrate_odometry(times, robot.odometry, truth[0])
        commanded = np.stack([robot.odometry[:-1, 0] * dt, robot.odometry[:-1, 1] * dt], -1)
        true_controls = mrclam.control_between(truth[:-1], truth[1:])
        residual = true_controls - commanded
        residual[:, 1] = wrap_angle(residual[:, 1])
        increments.append(residual[dt < MAX_INCREMENT_S])
        stationary += int(np.count_nonzero(np.all(robot.odometry == 0.0, axis=1)))
        rows += robot.odometry.shape[0]
        for n in WINDOWS:
            start = np.arange(0, stamps.size - n, n)
            span = times[start + n] - times[start]
            good = span < n * MAX_INCREMENT_S
            error = (relative_motion(truth[start], truth[start + n])
                     - relative_motion(odometry[start], odometry[start + n]))
            error[:, 2] = wrap_angle(error[:, 2])
            windows[n].append(np.column_stack([error[good], span[good]]))
    increments = np.concatenate(increments)
    return {'increments': increments,
            'windows': {n: np.concatenate(w) for n, w in windows.items()},
            'stationary_fraction': stationary / rows,
            'increment_s': float(np.mean(np.concatenate([
                np.diff(r.odometry_ns) for r in dataset.robots.values()])) / 1e9)}


def measurement_residuals(dataset):
    """Landmark and robot-sighting residuals: rows (range residual, bearing residual, range)."""
    truth = dict(zip(dataset.landmark_ids.tolist(), dataset.landmark_positions))
    landmark_rows, robot_rows, gaps = [], [], []
    for robot in dataset.robots.values():
        subjects = np.array([dataset.barcodes.get(int(b), -1)
                             for b in robot.measurement_barcodes], dtype=np.int64)
        seen = np.isin(subjects, list(truth))
        poses = mrclam.interpolate_poses(robot.measurement_ns[seen], robot.ground_truth_ns,
                                         robot.ground_truth)
        predicted = mrclam.predicted_range_bearing(
            poses, np.array([truth[s] for s in subjects[seen].tolist()]).reshape(-1, 2))
        residual = robot.measurements[seen] - predicted
        residual[:, 1] = wrap_angle(residual[:, 1])
        landmark_rows.append(np.column_stack([residual, robot.measurements[seen, 0]]))
        gaps.append(np.diff(np.unique(robot.measurement_ns[seen])) / 1e9)
        for index in np.flatnonzero(np.isin(subjects, list(mrclam.ROBOT_SUBJECTS))):
            other = dataset.robots.get(f'robot{subjects[index]}')
            if other is None:
                continue
            t = robot.measurement_ns[index:index + 1]
            me = mrclam.interpolate_poses(t, robot.ground_truth_ns, robot.ground_truth)
            them = mrclam.interpolate_poses(t, other.ground_truth_ns, other.ground_truth)
            e = robot.measurements[index] - mrclam.predicted_range_bearing(me, them[:, :2])[0]
            robot_rows.append((e[0], wrap_angle(e[1]), robot.measurements[index, 0]))
    return (np.concatenate(landmark_rows), np.array(robot_rows).reshape(-1, 3),
            np.concatenate(gaps))


def inliers_of(rows):
    median = np.median(rows[:, :2], axis=0)
    scale = robust_std(rows[:, :2])
    return np.all(np.abs(rows[:, :2] - median) <= OUTLIER_SIGMAS * scale, axis=1), median, scale


def fit_range_noise(rows):
    """(a, b) of sigma_r = a + b r from per-bin inlier standard deviations, and the bins."""
    bins = []
    for low in RANGE_BINS_M:
        members = (rows[:, 2] >= low) & (rows[:, 2] < low + 1.0)
        if members.sum() >= MIN_BIN_COUNT:
            bins.append((low + 0.5, rows[members, 0].std(), rows[members, 1].std(),
                         int(members.sum())))
    bins = np.array(bins)
    weights = np.sqrt(bins[:, 3])
    design = np.column_stack([np.ones(len(bins)), bins[:, 0]]) * weights[:, None]
    (a, b), *_ = np.linalg.lstsq(design, bins[:, 1] * weights, rcond=None)
    return float(a), float(b), bins


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('dataset', nargs='?', default=str(DEFAULT_DATASET))
    parser.add_argument('--write', action='store_true', help=f'rewrite {CONFIG_PATH.name}')
    parser.add_argument('--filter-check', action='store_true',
                        help='run the FastSLAM core offline with the chosen parameters')
    options = parser.parse_args(argv)
    try:
        dataset = mrclam.load_dataset(options.dataset)
    except mrclam.MrclamError as err:
        print(f'estimate_mrclam_noise: error: {err}', file=sys.stderr)
        return 1
    print(f'dataset {dataset.name}: robots {", ".join(dataset.robots)}')

    lag, turn_scale, lag_mse, robot_scales = odometry_corrections(dataset)
    lag, turn_scale = round(lag, 2), round(turn_scale, 3)
    print(f'\nodometry corrections: heading MSE over {FIT_WINDOW_S:g} s windows per lag: '
          + ', '.join(f'{l:.2f} s {m:.2e}' for l, m in zip(LAGS_S, lag_mse)))
    print(f'  chosen lag {lag:.2f} s (heading MSE {min(lag_mse):.2e} rad^2, {lag_mse[0]:.2e} '
          f'without); turn speed true/commanded {turn_scale:.3f} (per robot '
          + ', '.join(f'{s:.3f}' for s in robot_scales.values()) + ')')
    corrected = dataclasses.replace(dataset, robots={
        name: mrclam.corrected_odometry(robot, lag, turn_scale)
        for name, robot in dataset.robots.items()})
    odo = odometry_statistics(corrected)
    uncorrected = odometry_statistics(dataset)['windows'][CHOSEN_WINDOW]
    uncorrected = [float(np.mean(uncorrected[:, i] ** 2) / CHOSEN_WINDOW) for i in (0, 2)]
    print(f'  uncorrected odometry, window {CHOSEN_WINDOW}: along {uncorrected[0]:.2e} m^2, '
          f'heading {uncorrected[1]:.2e} rad^2 per control')
    inc = odo['increments']
    cov = np.cov(inc.T)
    print(f'\nodometry: {inc.shape[0]} increments (mean {odo["increment_s"] * 1e3:.1f} ms; '
          f'{odo["stationary_fraction"]:.0%} of rows command v = w = 0)')
    print(f'  per increment, true - commanded: mean d {inc[:, 0].mean():+.2e} m, '
          f'dth {inc[:, 1].mean():+.2e} rad')
    print(f'  per increment covariance [[{cov[0, 0]:.3e}, {cov[0, 1]:.3e}], '
          f'[{cov[1, 0]:.3e}, {cov[1, 1]:.3e}]]  (mostly Vicon jitter)')
    print('  windows: n increments, span, per-increment MSE of along-track / heading error, '
          'mean along / heading error')
    chosen = None
    for n, rows in odo['windows'].items():
        mse = np.mean(rows[:, :3] ** 2, axis=0) / n
        mean = rows[:, :3].mean(axis=0)
        print(f'    n {n:4d} ({rows[:, 3].mean():5.2f} s, {rows.shape[0]:6d} windows): '
              f'along {mse[0]:.2e} m^2, heading {mse[2]:.2e} rad^2; mean along '
              f'{mean[0]:+.4f} m, heading {mean[2]:+.4f} rad')
        if n == CHOSEN_WINDOW:
            chosen = (float(mse[0]), float(mse[2]))
    motion_noise = [round(chosen[0], 8), 0.0, 0.0, round(chosen[1], 7)]
    rate = 1.0 / odo['increment_s']
    print(f'  chosen R (window {CHOSEN_WINDOW}): diag({motion_noise[0]:.2e} m^2, '
          f'{motion_noise[3]:.2e} rad^2) per control; a still robot diffuses '
          f'{np.sqrt(rate * 100 * motion_noise[0]):.2f} m and '
          f'{np.sqrt(rate * 100 * motion_noise[3]):.2f} rad (1 sigma) in 100 s')

    landmarks, robots, gaps = measurement_residuals(dataset)
    inliers, median, scale = inliers_of(landmarks)
    a, b, bins = fit_range_noise(landmarks[inliers])
    bearing_std = float(landmarks[inliers, 1].std())
    print(f'\nlandmark measurements: {landmarks.shape[0]}, outliers (> {OUTLIER_SIGMAS:g} '
          f'robust sigma) {int((~inliers).sum())} ({(~inliers).mean():.1%})')
    print(f'  median residual range {median[0]:+.3f} m, bearing {median[1]:+.4f} rad; robust '
          f'std {scale[0]:.3f} m, {scale[1]:.4f} rad; inlier std {landmarks[inliers, 0].std():.3f} m, '
          f'{bearing_std:.4f} rad')
    for centre, range_std, bearing_bin_std, count in bins:
        print(f'    range {centre - 0.5:.0f}-{centre + 0.5:.0f} m: {int(count):5d}, range std '
              f'{range_std:.3f} m (fit {a + b * centre:.3f}), bearing std {bearing_bin_std:.4f} rad')
    print(f'  chosen sigma_r = {a:.3f} m + {b:.4f} r, sigma_b = {bearing_std:.4f} rad')
    print(f'  time between landmark sightings: median {np.median(gaps):.2f} s, 95 % '
          f'{np.percentile(gaps, 95):.1f} s, max {gaps.max():.1f} s')
    if robots.size:
        r_in, r_median, r_scale = inliers_of(robots)
        print(f'robot sightings: {robots.shape[0]}, outliers {int((~r_in).sum())}; median '
              f'{r_median[0]:+.3f} m, {r_median[1]:+.4f} rad; inlier std '
              f'{robots[r_in, 0].std():.3f} m, {robots[r_in, 1].std():.4f} rad')

    figures = dict(motion_noise=motion_noise, uncorrected=uncorrected, odometry_lag_s=lag,
                   turn_speed_scale=turn_scale, lag_mse=lag_mse, robot_scales=robot_scales,
                   range_std_m=round(a, 4), range_std_per_m=round(b, 4),
                   bearing_std_rad=round(bearing_std, 4), dataset=dataset.name, odo=odo, chosen=chosen, landmarks=landmarks,
                   inliers=inliers, median=median, scale=scale, bins=bins, gaps=gaps)
    if options.write:
        CONFIG_PATH.write_text(config_text(figures))
        print(f'\nwrote {CONFIG_PATH}')
    if options.filter_check:
        filter_check(dataset, figures)
    return 0


def config_text(f):
    """mrclam.yaml with the chosen values and how they were chosen."""
    windows = f['odo']['windows']
    window_lines = '\n'.join(
        f'  #   {n:4d} increments ({rows[:, 3].mean():5.2f} s): along {np.mean(rows[:, 0] ** 2) / n:.2e} m^2, '
        f'heading {np.mean(rows[:, 2] ** 2) / n:.2e} rad^2'
        for n, rows in windows.items())
    bins = '\n'.join(f'  #   {c - 0.5:.0f}-{c + 0.5:.0f} m: {int(k):5d} measurements, range std {s:.3f} m, '
                     f'bearing std {t:.4f} rad' for c, s, t, k in f['bins'])
    landmarks, inliers = f['landmarks'], f['inliers']
    mn = f['motion_noise']
    return f"""\
# Noise and FastSLAM node parameters for the UTIAS MRCLAM datasets (import_mrclam).
# import_mrclam reads this file: measurement_noise sets each observation's covariance, import
# the step period, and fastslam_node goes into OUT_BAG/run.yaml as every robot's node parameters
# (run_scenario --replay OUT_BAG applies them).
#
# Chosen on {f['dataset']} by tools/estimate_mrclam_noise.py --write (run it to see every figure),
# comparing the data with its Vicon ground truth and the surveyed landmarks.

measurement_noise:
  # Range/bearing residuals of {landmarks.shape[0]} landmark measurements against the range and bearing
  # predicted from the true pose: {int((~inliers).sum())} ({(~inliers).mean():.1%}) are outliers beyond 5 robust sigma
  # (misread barcodes, occlusions) and are left out of the fit; the filter has no gate, so they
  # stay in the data (see docs/mrclam.md). Inlier standard deviation per range bin:
{bins}
  # The range noise grows with range: sigma_r = range_std_m + range_std_per_m * r, a weighted
  # least-squares line through the bins. Bearing: the inlier standard deviation. Not inflated:
  # the residual the importer adds by moving a measurement to the step's end (odometry over
  # < 0.2 s, ~1 mm and ~1 mrad) is far below these.
  range_std_m: {f['range_std_m']}
  range_std_per_m: {f['range_std_per_m']}
  bearing_std_rad: {f['bearing_std_rad']}

import:
  # Step period [s]: the camera reports every ~0.23 s (median time between landmark sightings
  # {np.median(f['gaps']):.2f} s), so a 0.2 s step holds at most about one camera frame, the
  # motion between a measurement and its step's end stays under 2 cm, and the 900 s of a dataset
  # are 4500 steps to replay. import_mrclam --step-period-s overrides it.
  step_period_s: 0.2
  max_range_m: null               # drop landmark measurements beyond this [m]; null keeps all
  # Odometry corrections (fastslam_mrclam/mrclam.py): the rows are commands, which the robots follow
  # late and, in turns, slower than commanded. odometry_lag_s: the lag (0-0.4 s, 0.02 s steps)
  # that minimises the mean square error of the commanded heading change against the true one
  # over 1 s windows ({min(f['lag_mse']):.2e} rad^2; {f['lag_mse'][0]:.2e} without). turn_speed_scale: true over
  # commanded distance at that lag over the 1 s windows that turn (|w| > 0.05 rad/s); per robot
  # {', '.join(f'{v:.3f}' for v in f['robot_scales'].values())}. Both are fitted on {f['dataset']}, the data the results
  # are evaluated on; no other dataset was checked.
  odometry_lag_s: {f['odometry_lag_s']}
  turn_speed_scale: {f['turn_speed_scale']}

fastslam_node:
  # R, per control = per odometry increment (mean {f['odo']['increment_s'] * 1e3:.1f} ms) of the corrected odometry
  # (import above). At 15 ms the residual of the commanded (v dt, w dt) against the true
  # increment is Vicon jitter; what matters is how odometry drifts between landmark sightings,
  # so the mean square residual of the motion over windows of n increments, divided by n, is
  # the per-control variance of a random walk that spreads as far:
{window_lines}
  # Uncorrected, the 5 s values are {f['uncorrected'][0]:.2e} m^2 and {f['uncorrected'][1]:.2e} rad^2; the along-track one
  # keeps growing with the window (speed in turns), the heading one peaks at one step (the lag).
  # R is the 5 s value, bias included (the order of the time between sightings), not inflated
  # further. The node adds R per control whatever the motion, so a still robot (~{f['odo']['stationary_fraction']:.0%} of the
  # rows) diffuses too: 1 sigma over 100 s, {np.sqrt(100 / f['odo']['increment_s'] * mn[0]):.2f} m and {np.sqrt(100 / f['odo']['increment_s'] * mn[3]):.2f} rad.
  motion_noise: [{mn[0]}, 0.0, 0.0, {mn[3]}]
  # Q for observations without a covariance of their own; every imported one has its own.
  observation_noise: [0.04, 0.0, 0.0, 0.04]
  max_observation_range_m: {NODE_BOUNDS['max_observation_range_m']}   # ranges in the data reach 8.4 m; a farther one would reject its whole set
  max_step_distance_m: {NODE_BOUNDS['max_step_distance_m']}        # |d| of one increment: at most 0.086 m/s over a 1.4 s odometry gap
  max_step_rotation_rad: {NODE_BOUNDS['max_step_rotation_rad']}      # |dth| of one increment: at most 0.57 rad/s over 1.4 s
  initial_pose_from_odometry: true  # odometry starts at the true start pose (the dataset gives it)
  resampling: "ess"
  ess_threshold: 0.5
  visualization_every_n_steps: 25  # particles, path and markers every 5 s of data
"""


def filter_check(dataset, figures, duration_s=300.0, particles=100):
    """Offline FastSLAM (the fastslam_robot core) against dead reckoning, first 300 s."""
    conversion = mrclam.convert(dataset, mrclam.ConversionOptions(
        range_std_m=figures['range_std_m'], range_std_per_m=figures['range_std_per_m'],
        bearing_std_rad=figures['bearing_std_rad'], duration_s=duration_s,
        step_end_odometry=True, odometry_lag_s=figures['odometry_lag_s'],
        turn_speed_scale=figures['turn_speed_scale']))
    mn = figures['motion_noise']
    config = filter_config(num_particles=particles, motion_noise=((mn[0], 0.0), (0.0, mn[3])))
    print(f'\nfilter check: {particles} particles, first {duration_s:g} s, pose RMSE [m]')
    for name, robot in conversion.robots.items():
        truth = mrclam.interpolate_poses(conversion.step_ends_ns, robot.ground_truth_ns,
                                         robot.ground_truth)
        dead_reckoning = mrclam.odometry_pose_at(
            (conversion.step_ends_ns - robot.odometry_ns[0]) / 1e9,
            (robot.odometry_ns - robot.odometry_ns[0]) / 1e9, robot.odometry_velocities,
            robot.odometry_poses)
        errors = offline_run(conversion, name, config, np.random.default_rng(1))
        dr = np.hypot(*(dead_reckoning[:, :2] - truth[:, :2]).T)
        print(f'  {name}: FastSLAM {np.sqrt(np.mean(np.square(errors))):.3f}, dead reckoning '
              f'{np.sqrt(np.mean(dr ** 2)):.3f}')


def filter_config(**fields):
    """FastSlamConfig with the bounds of config/mrclam.yaml (NODE_BOUNDS) and ``fields``."""
    return FastSlamConfig(**{**NODE_BOUNDS, **fields}).validate()


def offline_run(conversion, name, config, rng, true_map=False, still_without_noise=False):
    """Drive the FastSLAM core over one robot of ``conversion`` as the robot node does.

    One predict per odometry increment up to each step end, the step's observations, then
    resample_if_needed. ``true_map`` first sets every particle's map to the survey
    (``replace``); ``still_without_noise`` skips zero controls (no diffusion at rest).
    Returns the position error [m] at each step end, shape (steps,).
    """
    robot = conversion.robots[name]
    truth = mrclam.interpolate_poses(conversion.step_ends_ns, robot.ground_truth_ns,
                                     robot.ground_truth)
    track, slam, row, errors = OdometryTrack(), None, 0, []
    for step, end in enumerate(conversion.step_ends_ns.tolist()):
        while row < robot.odometry_ns.size and robot.odometry_ns[row] <= end:
            track.add(robot.odometry_ns[row] / 1e9, robot.odometry_poses[row])
            if slam is None:
                slam = FastSlam(config, rng, robot.odometry_poses[row])
                if true_map:
                    for landmark, mean, cov in zip(conversion.landmark_ids.tolist(),
                                                   conversion.landmark_positions,
                                                   conversion.landmark_covariances):
                        slam.apply_external_estimate(landmark, mean, cov, mode='replace')
            row += 1
        for control in track.controls_until(end / 1e9):
            if not (still_without_noise and not control.any()):
                slam.predict(control)
        ids, xy, covariances = robot.landmark_observations.entries(step)
        if len(ids):
            slam.update(Observations(ids=ids, xy=xy, covariances=covariances))
        slam.resample_if_needed()
        errors.append(np.hypot(*(slam.pose_estimate()[0][:2] - truth[step, :2])))
    return np.array(errors)


if __name__ == '__main__':
    sys.exit(main())
