"""Estimate the odometry and measurement noise of an MRCLAM dataset against its ground truth.

    python tools/estimate_mrclam_noise.py [DATASET_DIR] [--write | --write-to FILE]
        [--fit-span A,B | --fit-until-s S] [--robots 1,2,...]
        [--reference sightings | --reference slam [--passes N]]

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
--fit-span A,B, --fit-until-s S
    Fit on part of the data only: the rows (odometry, ground truth, measurements) whose time
    lies in fractions ``[A, B)`` of the step grid's span (the robots' common odometry span,
    as import_mrclam lays it), or in its first S seconds. Fitting on one part (e.g.
    ``--fit-span 0,0.5``) and evaluating on another is how the figures are checked to
    transfer. Every figure printed (and written) is then of that part.
--reference sightings
    Without the ground truth and without a filter: the odometry corrections under which each
    landmark, seen twice by a robot, is seen at one place (:func:`corrections_from_sightings`);
    the camera's timing goes into the lag. Writes the shipped file with those corrections.
--reference slam
    Without the ground truth: the odometry and timing corrections are fitted against the
    fleet's own SLAM estimates (poses and final map) instead of Vicon and the survey,
    starting from none and iterating (:func:`self_calibrate`); the noise is kept from the
    shipped file (NOISE_KEYS). Needs the workspace (``source setup_env.bash``).
How the filter does with these figures: ``offline_run --mrclam`` (docs/mrclam.md).
"""
import argparse
import dataclasses
import itertools
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / 'ros2_ws' / 'src' / package)
                for package in ('fastslam_util', 'fastslam_mrclam')]

from fastslam_mrclam import mrclam_conversion, mrclam_files, mrclam_geometry  # noqa: E402
from fastslam_util.rules import wrap_angle  # noqa: E402

DEFAULT_DATASET = REPO.parent / 'shared' / 'datasets' / 'mrclam' / 'MRCLAM_Dataset7'
CONFIG_PATH = REPO / 'ros2_ws' / 'src' / 'fastslam_mrclam' / 'config' / 'mrclam.yaml'
# Input bounds of the robot nodes on this data, written into CONFIG_PATH.
NODE_BOUNDS = dict(max_observation_range_m=12.0, max_step_distance_m=0.5,
                   max_step_rotation_rad=1.0)
WINDOWS = (1, 13, 67, 335, 670)  # increments: one, one 0.2 s step, ~1 s, ~5 s, ~10 s
CHOSEN_WINDOW = 335
# The node's motion noise is the fitted motion model times this (config_text; docs/mrclam.md).
MOTION_NOISE_MARGIN = 1.5
GATE_PROBABILITY = 0.999
GATE_RECOVERY = 5
PROPOSAL = 'fastslam2'  # chosen on the fitted part (docs/mrclam.md)
MAX_INCREMENT_S = 0.1  # increments across longer odometry gaps are left out of the statistics
OUTLIER_SIGMAS = 5.0
RANGE_BINS_M = np.arange(0.0, 10.0, 1.0)
MIN_BIN_COUNT = 50
LAGS_S = np.round(np.arange(0.0, 0.41, 0.02), 2)  # candidate lags behind the commands [s]
FIT_WINDOW_S = 1.0
# --reference slam: where the first pass starts, before anything is fitted (a user's first
# guess): no odometry or timing correction.
FIRST_GUESS = dict(odometry_lag_s=0.0, turn_speed_scale=1.0, straight_speed_scale=1.0,
                   turn_rate_scale=1.0, measurement_delay_s=0.0)
# The noise is not fitted against a SLAM estimate: the estimate's own error (~0.1 m, slowly
# varying) swamps the odometry's drift over the windows (~2 cm over 5 s), and residuals of
# measurements the estimate was fitted to understate the camera's noise (Dataset 7's first
# half, four passes: along-track variance 40 times Vicon's fit, range std 0.015 + 0.029 r m
# against 0.065 + 0.025 r). It stays the shipped file's: properties of the robots' odometry
# and camera, measured once against Vicon (docs/mrclam.md).
# --reference sightings: each landmark sighting paired with the up to PAIR_NEIGHBOURS earlier
# sightings of the same landmark by the same robot that are PAIR_GAPS_S apart; a pair's
# chi-square counts at most PAIR_CHI2_CAP (0.999 of 2 dof: a misread label is not evidence);
# the fit is a coordinate search with these steps (lag [s], turn speed, straight speed, turn
# rate), each refined to the next.
PAIR_GAPS_S = (0.3, 3.0)
PAIR_NEIGHBOURS = 5
PAIR_CHI2_CAP = 13.8
SEARCH_STEPS = ((0.08, 0.08, 0.04, 0.04), (0.02, 0.02, 0.01, 0.01), (0.01, 0.005, 0.005, 0.005))
NOISE_KEYS = {'measurement_noise': ('range_std_m', 'range_std_per_m', 'bearing_std_rad'),
              'fastslam_node': ('motion_noise', 'motion_noise_per_m', 'motion_noise_per_rad')}
NOISE_KEPT = """\
  # The noise values of this file (range_std_m, range_std_per_m, bearing_std_rad and
  # fastslam_node's motion_noise*) are not fitted here: properties of the robots' camera and
  # odometry, fitted once against Vicon (tools/estimate_mrclam_noise.py --fit-span 0,0.5 on
  # Dataset 7). The residual figures in the comments are against the SLAM estimates.
"""
SLAM_PASSES = 8
# How much farther than a pass's fit the next pass's corrections move: the speed scales move
# slowly (a third of the way a pass from none), twice as far converges from either side;
# doubled, the lag and the turn rate swing (Dataset 7, from no lag and from 0.4 s).
RELAXATION = dict(odometry_lag_s=1.0, turn_speed_scale=2.0, straight_speed_scale=2.0,
                  turn_rate_scale=1.0, measurement_delay_s=1.0)


def dataset_span(dataset, start_fraction=0.0, end_fraction=1.0, until_s=None):
    """``dataset`` with only the rows in a part of its step grid's span, and the part [ns].

    The span is the robots' common odometry span (``mrclam_conversion.step_grid``'s ``t0`` to the
    earliest last odometry time); the part is fractions ``[start_fraction, end_fraction)``
    of it, or its first ``until_s`` seconds. Odometry, ground truth and measurement rows
    outside the part are left out (the landmark survey and barcodes are kept).
    """
    start = max(int(robot.odometry_ns[0]) for robot in dataset.robots.values())
    end = min(int(robot.odometry_ns[-1]) for robot in dataset.robots.values())
    if until_s is not None:
        low, high = start, min(end, start + int(round(until_s * 1e9)))
    else:
        low = start + int(round(start_fraction * (end - start)))
        high = start + int(round(end_fraction * (end - start)))
    if start_fraction <= 0.0 and until_s is None:
        low = min(int(r.odometry_ns[0]) for r in dataset.robots.values())  # keep the lead-in

    def cut(robot):
        def keep(times):
            return (times >= low) & (times < high)
        odometry, truth, measured = (keep(robot.odometry_ns), keep(robot.ground_truth_ns),
                                     keep(robot.measurement_ns))
        return dataclasses.replace(
            robot, odometry_ns=robot.odometry_ns[odometry], odometry=robot.odometry[odometry],
            ground_truth_ns=robot.ground_truth_ns[truth], ground_truth=robot.ground_truth[truth],
            measurement_ns=robot.measurement_ns[measured],
            measurement_barcodes=robot.measurement_barcodes[measured],
            measurements=robot.measurements[measured])

    return (dataclasses.replace(dataset, robots={name: cut(robot)
                                                 for name, robot in dataset.robots.items()}),
            (low, high))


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


def odometry_corrections(dataset, noisy_reference=False):
    """``(lag [s], turn speed scale, per-lag heading MSE, per-robot scales)`` of the commands.

    The speed scales compare the reference's distance over each window with the commanded
    one: with Vicon, the chord's length; with a ``noisy_reference`` (a SLAM estimate, whose
    pose jitters by centimetres where Vicon's does by millimetres), the chord's length would
    grow with the jitter (in a turn the robot moves centimetres a second), so the reference's
    displacement is projected on the commanded one instead, which zero-mean jitter leaves
    unbiased."""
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
                         ) > mrclam_conversion.TURN_RATE_MIN_RAD_S
        chord = np.hypot(*np.diff(true[:, :2], axis=0).T)
        commanded = np.diff(np.interp(grid, t, distance))
        if noisy_reference:  # displacement along the commanded one, each in its start frame
            track = mrclam_geometry.integrate_odometry(t, robot.odometry, (0.0, 0.0, 0.0))
            track = np.column_stack([np.interp(grid, t, track[:, 0]),
                                     np.interp(grid, t, track[:, 1]),
                                     np.interp(grid, t, np.unwrap(track[:, 2]))])
            moved = relative_motion(true[:-1], true[1:])[:, :2]
            ordered = relative_motion(track[:-1], track[1:])[:, :2]
            length = np.hypot(*ordered.T)
            chord = np.sum(moved * ordered, axis=1) / np.maximum(length, 1e-12)
            commanded = length
        # time spent turning in each window: straight windows have none, turning ones all
        turn_time = np.concatenate([[0.0], np.cumsum(
            (np.abs(robot.odometry[:-1, 1]) > mrclam_conversion.TURN_RATE_MIN_RAD_S) * dt)])
        turned = np.diff(np.interp(grid, t, turn_time))
        speed = np.interp(grid[:-1] + FIT_WINDOW_S / 2, t, robot.odometry[:, 0])
        straight = (turned < 1e-6) & (speed > 0.01)
        whole_turn = turned > 0.99 * FIT_WINDOW_S
        true_turn, commanded_turn = np.diff(true[:, 2]), np.diff(np.interp(grid, t, heading))
        return (heading_error, chord[turning].sum(), commanded[turning].sum(),
                chord[straight].sum(), commanded[straight].sum(),
                float(np.sum(true_turn[whole_turn] * commanded_turn[whole_turn])),
                float(np.sum(commanded_turn[whole_turn] ** 2)))

    mse = [float(np.mean(np.concatenate([windows(r, lag)[0] for r in dataset.robots.values()])
                         ** 2)) for lag in LAGS_S]
    lag = float(LAGS_S[int(np.argmin(mse))])
    sums = {name: windows(robot, lag)[1:] for name, robot in dataset.robots.items()}
    if not all(sum(s[k] for s in sums.values()) for k in (1, 3, 5)):
        raise ValueError('the fitted part has no 1 s window that turns, goes straight or turns '
                         'throughout: fit on more of the data')

    def ratio(a, b):  # per robot: NaN where a robot has no such window
        return a / b if b else float('nan')
    scale = sum(s[0] for s in sums.values()) / sum(s[1] for s in sums.values())
    straight = sum(s[2] for s in sums.values()) / sum(s[3] for s in sums.values())
    turn_rate = sum(s[4] for s in sums.values()) / sum(s[5] for s in sums.values())
    return (lag, float(scale), mse, {name: ratio(s[0], s[1]) for name, s in sums.items()},
            float(straight), float(turn_rate),
            {name: (ratio(s[2], s[3]), ratio(s[4], s[5])) for name, s in sums.items()})


def dead_reckoning(robot, start_pose):
    """A robot's odometry stamps [ns] (made strictly increasing, as the conversion does),
    their times [s] from its first row, and its poses dead-reckoned from ``start_pose``."""
    stamps, _ = mrclam_conversion.strictly_increasing(robot.odometry_ns)
    times = (stamps - stamps[0]) / 1e9
    return stamps, times, mrclam_geometry.integrate_odometry(times, robot.odometry, start_pose)


def odometry_track(robot):
    """A robot's odometry times [s] from its first row, increments dt, the true poses at its
    rows and its dead-reckoned poses from the first true one."""
    start = mrclam_geometry.interpolate_poses(robot.odometry_ns[:1], robot.ground_truth_ns,
                                              robot.ground_truth)[0]
    stamps, times, poses = dead_reckoning(robot, start)
    truth = mrclam_geometry.interpolate_poses(stamps, robot.ground_truth_ns, robot.ground_truth)
    return times, np.diff(times), truth, poses


def window_errors(truth, odometry, times, n):
    """True-minus-odometry relative motion over consecutive windows of n increments (along,
    lateral, heading), their spans [s], and which windows have no odometry gap."""
    start = np.arange(0, times.size - n, n)
    span = times[start + n] - times[start]
    error = (relative_motion(truth[start], truth[start + n])
             - relative_motion(odometry[start], odometry[start + n]))
    error[:, 2] = wrap_angle(error[:, 2])
    return start, error, span, span < n * MAX_INCREMENT_S


def motion_windows(dataset, n):
    """Per window of n odometry increments (all robots), columns: true-minus-odometry motion
    (0 along-track [m], 1 lateral [m], 2 heading [rad]) and, over the window, (3) the sum of
    |d| [m], (4) the sum of |dth| [rad], (5) the number of increments."""
    rows = []
    for robot in dataset.robots.values():
        times, dt, truth, odometry = odometry_track(robot)
        distance = np.concatenate([[0.0], np.cumsum(np.abs(robot.odometry[:-1, 0] * dt))])
        turn = np.concatenate([[0.0], np.cumsum(np.abs(robot.odometry[:-1, 1] * dt))])
        start, error, _, good = window_errors(truth, odometry, times, n)
        rows.append(np.column_stack([error, distance[start + n] - distance[start],
                                     turn[start + n] - turn[start],
                                     np.full(start.size, n)])[good])
    return np.concatenate(rows)


def nonnegative_least_squares(design, target):
    """argmin |design c - target|^2 over c >= 0 (few columns: every active set tried)."""
    from itertools import combinations
    columns = design.shape[1]
    best_cost, best = np.inf, np.zeros(columns)
    for size in range(1, columns + 1):
        for subset in combinations(range(columns), size):
            coefficients, *_ = np.linalg.lstsq(design[:, subset], target, rcond=None)
            if (coefficients < 0).any():
                continue
            full = np.zeros(columns)
            full[list(subset)] = coefficients
            cost = float(np.sum((design @ full - target) ** 2))
            if cost < best_cost:
                best_cost, best = cost, full
    return best


def fit_motion_model(dataset, n=CHOSEN_WINDOW):
    """Motion-proportional R per control ``(d, dth)``: ``var_d = a |d| + b``,
    ``var_th = c |dth| + e |d| + f``, fitted (non-negative least squares) to the squared
    window errors of n increments, whose variance is the sum of the per-control ones (a random
    walk per metre, per radian and per control). Returns dict of a..f by name."""
    w = motion_windows(dataset, n)
    along = nonnegative_least_squares(np.column_stack([w[:, 3], w[:, 5]]), w[:, 0] ** 2)
    heading = nonnegative_least_squares(np.column_stack([w[:, 4], w[:, 3], w[:, 5]]),
                                        w[:, 2] ** 2)
    return dict(along_per_m=float(along[0]), along_floor=float(along[1]),
                heading_per_rad=float(heading[0]), heading_per_m=float(heading[1]),
                heading_floor=float(heading[2]))


def motion_model_ratios(dataset, model, n):
    """Mean of squared window error over the model's variance (1: consistent), along, heading."""
    w = motion_windows(dataset, n)
    var_along = model['along_per_m'] * w[:, 3] + model['along_floor'] * w[:, 5]
    var_heading = (model['heading_per_rad'] * w[:, 4] + model['heading_per_m'] * w[:, 3]
                   + model['heading_floor'] * w[:, 5])
    tiny = 1e-9
    return (float(np.mean(w[:, 0] ** 2 / (var_along + tiny))),
            float(np.mean(w[:, 2] ** 2 / (var_heading + tiny))))


def measurement_delay(dataset, half_window_s=0.05, command_rates=None):
    """How much older [s] than their stamps the landmark measurements are: the least-squares
    slope of the inlier bearing residual on the true turn rate (Vicon, over +-50 ms), as a
    turn of ``w`` over a delay ``tau`` makes the bearing ``w tau`` too large.

    ``command_rates=(lag, turn rate scale)``: take the turn rate from the commands so
    corrected instead, for a reference whose heading jitters (a SLAM estimate: the rate of
    its heading over 100 ms is mostly the jitter's)."""
    truth = dict(zip(dataset.landmark_ids.tolist(), dataset.landmark_positions))
    residuals, rates = [], []
    offset = int(round(half_window_s * 1e9))
    for robot in dataset.robots.values():
        subjects = np.array([dataset.barcodes.get(int(b), -1) for b in robot.measurement_barcodes],
                            dtype=np.int64)
        seen = np.isin(subjects, list(truth))
        t = robot.measurement_ns[seen]
        poses = mrclam_geometry.interpolate_poses(t, robot.ground_truth_ns, robot.ground_truth)
        before, after = (mrclam_geometry.interpolate_poses(t + shift, robot.ground_truth_ns,
                                                           robot.ground_truth)
                         for shift in (-offset, offset))
        predicted = mrclam_geometry.predicted_range_bearing(
            poses, np.array([truth[s] for s in subjects[seen].tolist()]).reshape(-1, 2))
        residual = robot.measurements[seen] - predicted
        residual[:, 1] = wrap_angle(residual[:, 1])
        residuals.append(np.column_stack([residual, robot.measurements[seen, 0]]))
        if command_rates is None:
            rates.append(wrap_angle(after[:, 2] - before[:, 2]) / (2 * half_window_s))
        else:
            lag, turn_rate_scale = command_rates
            row = np.searchsorted(robot.odometry_ns + int(round(lag * 1e9)), t, side='right') - 1
            rates.append(turn_rate_scale * robot.odometry[np.clip(row, 0, None), 1])
    residuals, rates = np.concatenate(residuals), np.concatenate(rates)
    inliers = inliers_of(residuals)[0]
    bearing, rate = residuals[inliers, 1], rates[inliers]
    return float(np.sum(bearing * rate) / np.sum(rate ** 2))


def odometry_statistics(dataset):
    """Per-increment and windowed odometry residuals over all robots."""
    increments, windows = [], {n: [] for n in WINDOWS}
    stationary, rows = 0, 0
    for robot in dataset.robots.values():
        times, dt, truth, odometry = odometry_track(robot)
        commanded = np.stack([robot.odometry[:-1, 0] * dt, robot.odometry[:-1, 1] * dt], -1)
        true_controls = mrclam_geometry.control_between(truth[:-1], truth[1:])
        residual = true_controls - commanded
        residual[:, 1] = wrap_angle(residual[:, 1])
        increments.append(residual[dt < MAX_INCREMENT_S])
        stationary += int(np.count_nonzero(np.all(robot.odometry == 0.0, axis=1)))
        rows += robot.odometry.shape[0]
        for n in WINDOWS:
            _, error, span, good = window_errors(truth, odometry, times, n)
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
        poses = mrclam_geometry.interpolate_poses(robot.measurement_ns[seen], robot.ground_truth_ns,
                                                  robot.ground_truth)
        predicted = mrclam_geometry.predicted_range_bearing(
            poses, np.array([truth[s] for s in subjects[seen].tolist()]).reshape(-1, 2))
        residual = robot.measurements[seen] - predicted
        residual[:, 1] = wrap_angle(residual[:, 1])
        landmark_rows.append(np.column_stack([residual, robot.measurements[seen, 0]]))
        gaps.append(np.diff(np.unique(robot.measurement_ns[seen])) / 1e9)
        for index in np.flatnonzero(np.isin(subjects, list(mrclam_files.ROBOT_SUBJECTS))):
            other = dataset.robots.get(f'robot{subjects[index]}')
            if other is None:
                continue
            t = robot.measurement_ns[index:index + 1]
            me = mrclam_geometry.interpolate_poses(t, robot.ground_truth_ns, robot.ground_truth)
            them = mrclam_geometry.interpolate_poses(t, other.ground_truth_ns, other.ground_truth)
            e = (robot.measurements[index]
                 - mrclam_geometry.predicted_range_bearing(me, them[:, :2])[0])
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


def slam_reference(dataset, series):
    """``dataset`` with a SLAM run's estimates as its reference, for :func:`fit_figures`:
    each robot's estimated poses (at the step ends) in place of its Vicon poses, and the
    robots' final landmark estimates (the mean over the robots that mapped each) in place of
    the survey; a landmark no robot mapped is left out, and so are its measurements."""
    robots = {}
    for name, robot in dataset.robots.items():
        estimate = series.robots[name]
        robots[name] = dataclasses.replace(
            robot, ground_truth_ns=np.round(estimate.stamps_s * 1e9).astype(np.int64),
            ground_truth=np.array(estimate.estimated_poses, dtype=float))
    mapped = {}
    for estimate in series.robots.values():
        for landmark_id, mean in zip(estimate.final_landmark_ids.tolist(),
                                     estimate.final_landmark_means):
            mapped.setdefault(landmark_id, []).append(mean)
    ids = np.array(sorted(mapped), dtype=np.int64)
    return dataclasses.replace(
        dataset, robots=robots, landmark_ids=ids,
        landmark_positions=np.array([np.mean(mapped[i], axis=0) for i in ids.tolist()]
                                    ).reshape(-1, 2),
        landmark_std_devs=np.zeros((ids.size, 2)))


def sighting_pairs(dataset, sensor):
    """Per robot, its landmark sightings as points in its body frame with their variance
    (``sensor``: the range/bearing noise, NOISE_KEYS' ``measurement_noise``) and the index
    pairs of sightings of one landmark PAIR_GAPS_S apart. Only which subjects are landmarks
    is taken from the survey, not where they are."""
    landmarks = set(dataset.landmark_ids.tolist())
    low, high = PAIR_GAPS_S
    robots = []
    for robot in dataset.robots.values():
        subjects = np.array([dataset.barcodes.get(int(b), -1) for b in robot.measurement_barcodes],
                            dtype=np.int64)
        seen = np.isin(subjects, list(landmarks))
        t, subjects, z = robot.measurement_ns[seen], subjects[seen], robot.measurements[seen]
        xy, covariances = mrclam_geometry.range_bearing_to_xy(
            z[:, 0], z[:, 1], sensor['range_std_m'] + sensor['range_std_per_m'] * z[:, 0],
            sensor['bearing_std_rad'])
        variance = np.trace(covariances, axis1=1, axis2=2)  # of either coordinate, summed
        first, second = [], []
        for subject in np.unique(subjects):
            index = np.flatnonzero(subjects == subject)
            for k in range(1, PAIR_NEIGHBOURS + 1):
                gap = (t[index[k:]] - t[index[:-k]]) / 1e9
                keep = (gap >= low) & (gap <= high)
                first.append(index[:-k][keep])
                second.append(index[k:][keep])
        robots.append((robot, t, xy, variance, np.concatenate(first), np.concatenate(second)))
    return robots


def sighting_cost(pairs, lag, turn_speed, straight_speed, turn_rate):
    """Mean (capped) chi-square of the pairs' disagreement: each sighting placed in the
    odometry frame through the odometry so corrected (its pose at the sighting's time),
    the two of a pair should coincide, a landmark being where it was."""
    total, count = 0.0, 0
    for robot, t, xy, variance, first, second in pairs:
        corrected = mrclam_conversion.corrected_odometry(robot, lag, turn_speed, straight_speed,
                                                         turn_rate)
        stamps, times, poses = dead_reckoning(corrected, (0.0, 0.0, 0.0))
        at = mrclam_geometry.odometry_pose_at(np.clip((t - stamps[0]) / 1e9, times[0], times[-1]),
                                              times, corrected.odometry, poses)
        points = at[:, :2] + np.einsum('jab,jb->ja', mrclam_geometry.rotation(at[:, 2]), xy)
        miss = points[second] - points[first]
        chi2 = np.sum(miss ** 2, axis=1) / (variance[first] + variance[second])
        total += float(np.minimum(chi2, PAIR_CHI2_CAP).sum())
        count += chi2.size
    return total / count


def corrections_from_sightings(dataset, sensor):
    """The odometry corrections under which each landmark, seen twice, is seen at one place
    (:func:`sighting_cost`), by a coordinate search from none (SEARCH_STEPS): no ground truth
    and no filter. Only the camera's delay relative to the odometry can be told from the
    sightings, so it is all in the lag (``measurement_delay_s`` 0); the estimate then runs
    that delay (~30 ms) behind the truth. Returns the corrections and the costs (at none,
    at the fit)."""
    pairs = sighting_pairs(dataset, sensor)
    x = np.array([0.0, 1.0, 1.0, 1.0])
    start = best = sighting_cost(pairs, *x)
    for steps in SEARCH_STEPS:
        improved = True
        while improved:
            improved = False
            for i, sign in itertools.product(range(x.size), (1.0, -1.0)):
                trial = x.copy()
                trial[i] += sign * steps[i]
                cost = sighting_cost(pairs, *trial)
                if cost < best:
                    x, best, improved = trial, cost, True
                    break
    names = ('odometry_lag_s', 'turn_speed_scale', 'straight_speed_scale', 'turn_rate_scale')
    corrections = {name: rounded(name, float(v)) for name, v in zip(names, x)}
    return ({**corrections, 'measurement_delay_s': 0.0},
            (start, best, sum(p[4].size for p in pairs)))


def rounded(key, value):
    """A correction as the configuration writes it: the lag to 10 ms, the rest to 3 places."""
    return round(value, 2 if key == 'odometry_lag_s' else 3)


def shipped_config():
    """config/mrclam.yaml as a dict."""
    import yaml
    return yaml.safe_load(CONFIG_PATH.read_text())


def config_with_corrections(corrections, header=''):
    """The shipped configuration with these odometry and timing corrections (YAML; the
    shipped comments are not kept, ``header`` comes first)."""
    import yaml
    config = shipped_config()
    config['import'].update(corrections)
    return header + yaml.safe_dump(config, sort_keys=False)


def first_guess_config(path):
    """The configuration a user of new data of these robots starts from: the shipped file
    with its odometry and timing corrections off (FIRST_GUESS)."""
    path.write_text(config_with_corrections(FIRST_GUESS))
    return path


def keep_shipped_noise(figures):
    """``figures`` with the noise of the shipped file (see NOISE_KEYS)."""
    shipped = shipped_config()
    kept = {key: shipped[section][key] for section, keys in NOISE_KEYS.items() for key in keys}
    return {**figures, **kept, 'noise_kept': True}


def self_calibrate(dataset_dir, dataset, duration_s, passes, margin, workdir, robots=None,
                   say=print):
    """Fit the odometry and timing corrections without the ground truth: start from
    :func:`first_guess_config`, run the fleet's SLAM (offline, the shipped filter choices,
    seed 0; ``robots`` as ``--robots``, default all) over the fitted part, fit the corrections against the run's own estimates
    (:func:`slam_reference`; the noise kept, NOISE_KEYS), and run again with the
    corrections moved RELAXATION times as far as the fit says, ``passes`` times (the
    estimates follow the odometry they were run with, so each fit moves only part of the
    way: from no lag, 0.06 s a pass). Returns the last pass's reference and the corrections
    it gives."""
    import yaml
    from fastslam_bringup import offline
    config_path = first_guess_config(Path(workdir) / 'pass0.yaml')
    for index in range(1, passes + 1):
        used = yaml.safe_load(config_path.read_text())['import']
        series = offline.mrclam_run(dataset_dir, seed=0, config_path=config_path,
                                    robots=robots, duration_s=duration_s)
        rmse = [row[offline.SUMMARY_KEYS.index('pose_rmse_m')]
                for row in offline.summary_rows(series).values()]
        reference = slam_reference(dataset, series)
        figures = keep_shipped_noise(fit_figures(
            reference, margin, f'{series.robots[next(iter(series.robots))].stamps_s.size} steps',
            say=lambda text: None, noisy_reference=True))
        corrections = {key: rounded(key, used[key] + RELAXATION[key] * (figures[key] - used[key]))
                       for key in FIRST_GUESS}
        say(f'pass {index}: pose RMSE (for information only) '
            + ', '.join(f'{v:.3f}' for v in rmse) + ' m; fitted '
            + ', '.join(f'{key} {figures[key]:g}' for key in FIRST_GUESS) + '; next '
            + ', '.join(f'{corrections[key]:g}' for key in FIRST_GUESS))
        config_path = Path(workdir) / f'pass{index}.yaml'
        config_path.write_text(config_text({**figures, **corrections}))
    return reference, corrections


def fit_figures(dataset, margin, fitted_on, say=print, noisy_reference=False):
    """Every figure of the configuration, fitted on ``dataset`` against its reference
    (``ground_truth`` poses and ``landmark_positions``: Vicon and the survey, or a SLAM
    run's estimates, :func:`slam_reference`, a ``noisy_reference``); ``say`` gets the printed
    lines."""
    (lag, turn_scale, lag_mse, robot_scales, straight_scale, turn_rate_scale,
     robot_straight) = odometry_corrections(dataset, noisy_reference)
    lag, turn_scale = round(lag, 2), round(turn_scale, 3)
    straight_scale, turn_rate_scale = round(straight_scale, 3), round(turn_rate_scale, 3)
    delay = round(measurement_delay(dataset, command_rates=(lag, turn_rate_scale)
                                    if noisy_reference else None), 3)
    say(f'\nodometry corrections: heading MSE over {FIT_WINDOW_S:g} s windows per lag: '
          + ', '.join(f'{l:.2f} s {m:.2e}' for l, m in zip(LAGS_S, lag_mse)))
    say(f'  chosen lag {lag:.2f} s (heading MSE {min(lag_mse):.2e} rad^2, {lag_mse[0]:.2e} '
          f'without); turn speed true/commanded {turn_scale:.3f} (per robot '
          + ', '.join(f'{s:.3f}' for s in robot_scales.values()) + ')')
    say(f'  straight speed true/commanded {straight_scale:.3f}, turn rate true/commanded '
          f'{turn_rate_scale:.3f} (per robot ' + ', '.join(
              f'{a:.3f}/{b:.3f}' for a, b in robot_straight.values()) + ')')
    say(f'  measurement delay (bearing residual against the true turn rate): {delay * 1e3:.0f} ms')
    corrected = dataclasses.replace(dataset, robots={
        name: mrclam_conversion.delayed_measurements(mrclam_conversion.corrected_odometry(
            robot, lag, turn_scale, straight_scale, turn_rate_scale), delay)
        for name, robot in dataset.robots.items()})
    odo = odometry_statistics(corrected)
    uncorrected = odometry_statistics(dataset)['windows'][CHOSEN_WINDOW]
    uncorrected = [float(np.mean(uncorrected[:, i] ** 2) / CHOSEN_WINDOW) for i in (0, 2)]
    say(f'  uncorrected odometry, window {CHOSEN_WINDOW}: along {uncorrected[0]:.2e} m^2, '
          f'heading {uncorrected[1]:.2e} rad^2 per control')
    inc = odo['increments']
    cov = np.cov(inc.T)
    say(f'\nodometry: {inc.shape[0]} increments (mean {odo["increment_s"] * 1e3:.1f} ms; '
          f'{odo["stationary_fraction"]:.0%} of rows command v = w = 0)')
    say(f'  per increment, true - commanded: mean d {inc[:, 0].mean():+.2e} m, '
          f'dth {inc[:, 1].mean():+.2e} rad')
    say(f'  per increment covariance [[{cov[0, 0]:.3e}, {cov[0, 1]:.3e}], '
          f'[{cov[1, 0]:.3e}, {cov[1, 1]:.3e}]]  (mostly Vicon jitter)')
    say('  windows: n increments, span, per-increment MSE of along-track / heading error, '
          'mean along / heading error')
    chosen = None
    for n, rows in odo['windows'].items():
        mse = np.mean(rows[:, :3] ** 2, axis=0) / n
        mean = rows[:, :3].mean(axis=0)
        say(f'    n {n:4d} ({rows[:, 3].mean():5.2f} s, {rows.shape[0]:6d} windows): '
              f'along {mse[0]:.2e} m^2, heading {mse[2]:.2e} rad^2; mean along '
              f'{mean[0]:+.4f} m, heading {mean[2]:+.4f} rad')
        if n == CHOSEN_WINDOW:
            chosen = (float(mse[0]), float(mse[2]))
    model = fit_motion_model(corrected)
    say('  motion-proportional R per control (d, dth), fitted on the same windows: var_d = '
          f'{model["along_per_m"]:.3g} |d| + {model["along_floor"]:.3g}, var_th = '
          f'{model["heading_per_rad"]:.3g} |dth| + {model["heading_per_m"]:.3g} |d| + '
          f'{model["heading_floor"]:.3g}')
    constant = dict(along_per_m=0.0, along_floor=chosen[0], heading_per_rad=0.0,
                    heading_per_m=0.0, heading_floor=chosen[1])
    for n in WINDOWS[1:]:
        fitted, flat = (motion_model_ratios(corrected, m, n) for m in (model, constant))
        say(f'    window {n:4d}: mean error^2 / variance, along {fitted[0]:.2f} (constant R '
              f'{flat[0]:.2f}), heading {fitted[1]:.2f} ({flat[1]:.2f})')
    motion_noise = [margin * model['along_floor'], 0.0, 0.0, margin * model['heading_floor']]
    per_m = [margin * model['along_per_m'], margin * model['heading_per_m']]
    per_rad = [0.0, margin * model['heading_per_rad']]
    rate = 1.0 / odo['increment_s']
    say(f'  chosen R(u) (the fit x {margin:g}): diag({motion_noise[0]:.3g}, '
          f'{motion_noise[3]:.3g}) + diag({per_m[0]:.3g}, {per_m[1]:.3g}) |d| + '
          f'diag({per_rad[0]:.3g}, {per_rad[1]:.3g}) |dth| per control; a still robot diffuses '
          f'{np.sqrt(rate * 100 * motion_noise[0]):.2f} m and '
          f'{np.sqrt(rate * 100 * motion_noise[3]):.2f} rad (1 sigma) in 100 s')

    landmarks, robots, gaps = measurement_residuals(dataclasses.replace(dataset, robots={
        name: mrclam_conversion.delayed_measurements(robot, delay)
        for name, robot in dataset.robots.items()}))
    inliers, median, scale = inliers_of(landmarks)
    a, b, bins = fit_range_noise(landmarks[inliers])
    bearing_std = float(landmarks[inliers, 1].std())
    say(f'\nlandmark measurements: {landmarks.shape[0]}, outliers (> {OUTLIER_SIGMAS:g} '
          f'robust sigma) {int((~inliers).sum())} ({(~inliers).mean():.1%})')
    say(f'  median residual range {median[0]:+.3f} m, bearing {median[1]:+.4f} rad; robust '
          f'std {scale[0]:.3f} m, {scale[1]:.4f} rad; inlier std {landmarks[inliers, 0].std():.3f} m, '
          f'{bearing_std:.4f} rad')
    for centre, range_std, bearing_bin_std, count in bins:
        say(f'    range {centre - 0.5:.0f}-{centre + 0.5:.0f} m: {int(count):5d}, range std '
              f'{range_std:.3f} m (fit {a + b * centre:.3f}), bearing std {bearing_bin_std:.4f} rad')
    say(f'  chosen sigma_r = {a:.3f} m + {b:.4f} r, sigma_b = {bearing_std:.4f} rad')
    say(f'  time between landmark sightings: median {np.median(gaps):.2f} s, 95 % '
          f'{np.percentile(gaps, 95):.1f} s, max {gaps.max():.1f} s')
    if robots.size:
        r_in, r_median, r_scale = inliers_of(robots)
        say(f'robot sightings: {robots.shape[0]}, outliers {int((~r_in).sum())}; median '
              f'{r_median[0]:+.3f} m, {r_median[1]:+.4f} rad; inlier std '
              f'{robots[r_in, 0].std():.3f} m, {robots[r_in, 1].std():.4f} rad')

    figures = dict(motion_noise=motion_noise, motion_noise_per_m=per_m,
                   motion_noise_per_rad=per_rad, uncorrected=uncorrected, odometry_lag_s=lag,
                   turn_speed_scale=turn_scale, lag_mse=lag_mse, robot_scales=robot_scales,
                   straight_speed_scale=straight_scale, turn_rate_scale=turn_rate_scale,
                   measurement_delay_s=delay, motion_model=model,
                   range_std_m=round(a, 4), range_std_per_m=round(b, 4),
                   bearing_std_rad=round(bearing_std, 4), dataset=dataset.name,
                   fitted_on=fitted_on, motion_noise_margin=margin, odo=odo, chosen=chosen,
                   landmarks=landmarks, inliers=inliers, median=median, scale=scale, bins=bins,
                   gaps=gaps)
    return figures


def main(argv=None):
    try:
        return _main(argv)
    except ValueError as err:  # too little data to fit
        print(f'estimate_mrclam_noise: error: {err}', file=sys.stderr)
        return 1


def _main(argv):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('dataset', nargs='?', default=str(DEFAULT_DATASET))
    parser.add_argument('--write', action='store_true', help=f'rewrite {CONFIG_PATH.name}')
    parser.add_argument('--write-to', help='write the configuration to this file instead')
    parser.add_argument('--motion-noise-margin', type=float, default=MOTION_NOISE_MARGIN,
                        help='factor on the fitted motion noise (default %(default)s)')
    part = parser.add_mutually_exclusive_group()
    part.add_argument('--fit-span', help='fit on fractions A,B of the span only (e.g. 0,0.5)')
    part.add_argument('--fit-until-s', type=float, help='fit on the first S seconds only')
    parser.add_argument('--reference', choices=('truth', 'sightings', 'slam'), default='truth',
                        help='fit against the ground truth (Vicon, the survey); without it, '
                             'the odometry corrections under which every landmark seen twice '
                             "is seen at one place (sightings), or against the fleet's own SLAM "
                             'estimates, iterating from none (slam; needs the workspace: '
                             'source setup_env.bash)')
    parser.add_argument('--robots', help='fit on these robots only, e.g. 1,2,3 (default all)')
    parser.add_argument('--passes', type=int, default=SLAM_PASSES,
                        help='SLAM runs of --reference slam (default %(default)s)')
    options = parser.parse_args(argv)
    try:
        dataset = mrclam_files.load_dataset(options.dataset, options.robots and
                                            mrclam_files.parse_robot_selection(options.robots))
    except mrclam_files.MrclamError as err:
        print(f'estimate_mrclam_noise: error: {err}', file=sys.stderr)
        return 1
    except ValueError as err:  # a malformed --robots
        parser.error(str(err))
    whole = dataset
    fitted_on = 'the whole of it'
    if options.fit_span or options.fit_until_s is not None:
        fractions = ((0.0, 1.0) if options.fit_span is None
                     else tuple(float(v) for v in options.fit_span.split(',')))
        dataset, (low, high) = dataset_span(dataset, *fractions, until_s=options.fit_until_s)
        start = max(int(robot.odometry_ns[0]) for robot in whole.robots.values())
        fitted_on = (f'{(max(low, start) - start) / 1e9:.1f}-{(high - start) / 1e9:.1f} s of its '
                     f'step grid' + (f', fractions {fractions[0]:g}-{fractions[1]:g}'
                                     if options.fit_span else ''))
    print(f'dataset {dataset.name}: robots {", ".join(dataset.robots)}; fitted on {fitted_on}')
    if options.reference == 'sightings':
        sensor = shipped_config()['measurement_noise']
        corrections, (before, after, count) = corrections_from_sightings(dataset, sensor)
        print(f'{count} pairs of landmark sightings; mean chi-square of their disagreement '
              f'{before:.3f} without corrections, {after:.3f} with: ' + ', '.join(
                  f'{key} {value:g}' for key, value in corrections.items()))
        print(f'(the noise and the filter choices: those of {CONFIG_PATH.name})')
        write_config(options, config_with_corrections(corrections, (
            f'# config/mrclam.yaml with the odometry corrections fitted on {dataset.name}, '
            f'{fitted_on},\n# without the ground truth: tools/estimate_mrclam_noise.py '
            '--reference sightings (docs/mrclam.md).\n')))
        return 0
    if options.reference == 'slam':
        import tempfile
        if options.fit_span and fractions[0] > 0.0:
            parser.error('--reference slam fits a part that starts with the data (--fit-span 0,B)')
        duration_s = (None if not (options.fit_span or options.fit_until_s)
                      else (high - start) / 1e9)
        with tempfile.TemporaryDirectory() as workdir:
            dataset, corrections = self_calibrate(options.dataset, dataset, duration_s,
                                                  options.passes, options.motion_noise_margin,
                                                  workdir, options.robots)
        print('\nthe last pass in full (its "true" poses and landmarks: the SLAM estimates):')

    figures = fit_figures(dataset, options.motion_noise_margin, fitted_on,
                          noisy_reference=options.reference == 'slam')
    if options.reference == 'slam':
        figures = {**keep_shipped_noise(figures), **corrections}
        print(f'\nthe noise is kept from {CONFIG_PATH.name} (NOISE_KEYS: properties of the '
              'robots, fitted once against Vicon), not the fits printed above; the corrections '
              'are the last pass\'s relaxed ones: ' + ', '.join(
                  f'{key} {value:g}' for key, value in corrections.items()))
        figures['reference'] = (f'its own SLAM estimates (--reference slam, {options.passes} '
                                'passes from no correction; the noise kept)')
    write_config(options, config_text(figures))
    return 0


def write_config(options, text):
    """Write ``text`` where --write / --write-to say, if they do."""
    if options.write or options.write_to:
        target = Path(options.write_to) if options.write_to else CONFIG_PATH
        target.write_text(text)
        print(f'\nwrote {target}')


def _real(value):
    """``value`` to 3 digits as a YAML float (``0.0``, not the integer ``0``: the node's
    parameter is a double array)."""
    text = f'{value:.3g}'
    return text if any(c in text for c in '.en') else text + '.0'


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
    mn, m = f['motion_noise'], f['motion_model']
    return f"""\
# Noise and FastSLAM node parameters for the UTIAS MRCLAM datasets (import_mrclam).
# import_mrclam reads this file: measurement_noise sets each observation's covariance, import
# the step period, and fastslam_node goes into OUT_BAG/run.yaml as every robot's node parameters
# (run_scenario --replay OUT_BAG applies them).
#
# Chosen on {f['dataset']}, {f['fitted_on']},
# by tools/estimate_mrclam_noise.py --write (run it to see every figure), comparing the data
# with {f.get('reference', 'its Vicon ground truth and the surveyed landmarks')}.

measurement_noise:
{NOISE_KEPT if f.get('noise_kept') else ''}  # Range/bearing residuals of {landmarks.shape[0]} landmark measurements against the range and bearing
  # predicted from the true pose: {int((~inliers).sum())} ({(~inliers).mean():.1%}) are outliers beyond 5 robust sigma
  # (misread barcodes, occlusions) and are left out of the fit; they stay in the data, for the
  # filter's gate (fastslam_node below). Inlier standard deviation per range bin:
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
  # Odometry corrections (fastslam_mrclam/mrclam_conversion.py): the rows are commands, which the robots follow
  # late and, in turns, slower than commanded. odometry_lag_s: the lag (0-0.4 s, 0.02 s steps)
  # that minimises the mean square error of the commanded heading change against the true one
  # over 1 s windows ({min(f['lag_mse']):.2e} rad^2; {f['lag_mse'][0]:.2e} without). turn_speed_scale: true over
  # commanded distance at that lag over the 1 s windows that turn (|w| > 0.05 rad/s); per robot
  # {', '.join(f'{v:.3f}' for v in f['robot_scales'].values())}. Fitted on {f['dataset']},
  # {f['fitted_on']}.
  odometry_lag_s: {f['odometry_lag_s']}
  turn_speed_scale: {f['turn_speed_scale']}
  # straight_speed_scale: true over commanded distance over the 1 s windows without a turning
  # row; turn_rate_scale: least-squares slope of the true on the commanded heading change over
  # the 1 s windows that turn throughout (both at the lag above).
  straight_speed_scale: {f['straight_speed_scale']}
  turn_rate_scale: {f['turn_rate_scale']}
  # measurement_delay_s: the camera's measurements are older than their stamps: least-squares
  # slope of the inlier bearing residual on the true (Vicon) turn rate.
  measurement_delay_s: {f['measurement_delay_s']}

fastslam_node:
  # R(u), per control = per odometry increment (mean {f['odo']['increment_s'] * 1e3:.1f} ms) of the corrected odometry
  # (import above). At 15 ms the residual of the commanded (v dt, w dt) against the true
  # increment is Vicon jitter; what matters is how odometry drifts between landmark sightings,
  # so the mean square residual of the motion over windows of n increments, divided by n, is
  # the per-control variance of a random walk that spreads as far:
{window_lines}
  # Uncorrected, the 5 s values are {f['uncorrected'][0]:.2e} m^2 and {f['uncorrected'][1]:.2e} rad^2. The heading error
  # comes from turning, not from time: a variance per control, per metre and per radian is
  # fitted (non-negative least squares) to the 5 s windows' squared errors:
  #   var_d  = {m['along_floor']:.3g} + {m['along_per_m']:.3g} |d|
  #   var_th = {m['heading_floor']:.3g} + {m['heading_per_m']:.3g} |d| + {m['heading_per_rad']:.3g} |dth|
  # (moving time and distance are nearly collinear here: the robots drive at one speed, so the
  # split of var_d between "per control" and "per metre" is not determined, its size is).
  # The node's R(u) = motion_noise + diag(motion_noise_per_m) |d| + diag(motion_noise_per_rad) |dth|
  # is that fit times {f['motion_noise_margin']:g}, the margin for what a random walk does not model (the
  # robots' slow heading drift, the timing jitter), chosen in docs/mrclam.md on the same part.
  motion_noise: [{_real(mn[0])}, 0.0, 0.0, {_real(mn[3])}]
  motion_noise_per_m: [{', '.join(map(_real, f['motion_noise_per_m']))}]
  motion_noise_per_rad: [{', '.join(map(_real, f['motion_noise_per_rad']))}]
  # The measurements have heavy tails (misread barcodes, occlusions: the outliers above): an
  # observation beyond the 0.999 chi-square quantile of its innovation is left out, and after
  # {GATE_RECOVERY} in a row the next ones are taken until one falls inside (a robot that lost lock
  # takes the map again). docs/mrclam.md measures both.
  outlier_gate_probability: {GATE_PROBABILITY}
  outlier_gate_recovery: {GATE_RECOVERY}
  # Q for observations without a covariance of their own; every imported one has its own.
  observation_noise: [0.04, 0.0, 0.0, 0.04]
  max_observation_range_m: {NODE_BOUNDS['max_observation_range_m']}   # ranges in the data reach 8.4 m; a farther one would reject its whole set
  max_step_distance_m: {NODE_BOUNDS['max_step_distance_m']}        # |d| of one increment: at most 0.086 m/s over a 1.4 s odometry gap
  max_step_rotation_rad: {NODE_BOUNDS['max_step_rotation_rad']}      # |dth| of one increment: at most 0.57 rad/s over 1.4 s
  initial_pose_from_odometry: true  # odometry starts at the true start pose (the dataset gives it)
  # FastSLAM 2.0's proposal (each pose sampled given the step's observations): on the fitted
  # part more accurate than 1.0 at the same consistency (docs/mrclam.md).
  proposal: "{PROPOSAL}"
  resampling: "ess"
  ess_threshold: 0.5
  visualization_every_n_steps: 25  # particles, path and markers every 5 s of data
"""


if __name__ == '__main__':
    sys.exit(main())
