"""Table and figures of an experiment sweep, from its evaluated runs.

    experiment_report OUT_DIR RUN_DIR [RUN_DIR ...]

Each RUN_DIR must hold the ``summary.json`` and ``series.npz`` that evaluate_run wrote.
:func:`build_report` writes into OUT_DIR:

  report.md, report.json  the table: mean +- std over the runs (seeds) of each
                          (scenario, particles, fusion) cell
  figures/pose_error_vs_particles_<scenario>_<fusion>.png
                          first robot's position error by particle count (report fig. 4),
                          for each (scenario, fusion) swept over two or more counts
  figures/single_vs_two_robots.png
                          robot1 of paper_single_robot against robot1 of paper_two_robots,
                          one line per fusion, at the largest common particle count (fig. 5)
  figures/shared_landmark_errors_<scenario>_p<particles>.png (and _2, _3, ... pages)
                          error of each landmark two or more robots observed, one line per
                          fusion and robot (figs. 6-10), for each multi-robot
                          (scenario, particles) with two or more fusion settings

Per run, the table's pose, landmark and shared-landmark RMSE are the mean over the robots
that have one; a cell's ``std`` is the sample standard deviation (ddof 1) over its runs,
null for a single run. Curves are the mean over runs at each step; pose curves carry a
+-1 std band.
No ROS is needed: only summaries, series files, numpy and matplotlib.
"""
import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from fastslam_bringup import evaluation, figures

SUMMARY_FILE = 'summary.json'
SERIES_FILE = 'series.npz'
FUSION_ORDER = ('none', 'mean', 'inverse_covariance', 'covariance_intersection')
SINGLE_ROBOT_SCENARIO = 'paper_single_robot'
TWO_ROBOT_SCENARIO = 'paper_two_robots'
# Table columns: (cell key, markdown heading, number format).
TABLE_METRICS = (
    ('pose_rmse_m', 'pose RMSE [m]', '.3f'),
    ('landmark_rmse_m', 'landmark RMSE [m]', '.3f'),
    ('shared_landmark_rmse_m', 'shared landmark RMSE [m]', '.3f'),
    ('steps_per_s', 'steps/s', '.1f'),
)
ROBOT_METRICS = ('pose_rmse_m', 'landmark_rmse_m', 'shared_landmark_rmse_m')


@dataclass(frozen=True)
class Run:
    """An evaluated run: its folder, summary (dict) and series (evaluation.RunSeries)."""

    run_dir: Path
    summary: dict
    series: evaluation.RunSeries


def load_runs(run_dirs):
    """Read the summary and series of each run folder.

    Returns
    -------
    runs : list of Run
        In the order given.
    skipped : list of dict
        ``{"run_dir": str, "reason": str}`` for each folder that could not be read.
    """
    runs, skipped = [], []
    for run_dir in map(Path, run_dirs):
        try:
            summary = json.loads((run_dir / SUMMARY_FILE).read_text())
            series = evaluation.load_series(run_dir / SERIES_FILE)
        except (OSError, ValueError, evaluation.EvaluationError) as err:
            skipped.append({'run_dir': str(run_dir), 'reason': str(err)})
            continue
        runs.append(Run(run_dir, summary, series))
    return runs, skipped


# -------------------------------------------------------------------------- table
def run_metrics(summary):
    """A run's table values: robot-averaged RMSEs [m] and steps per second [1/s].

    Returns
    -------
    dict of str to float or None
    """
    robots = summary.get('robots') or {}
    metrics = {}
    for key in ROBOT_METRICS:
        values = [robot[key] for robot in robots.values() if robot.get(key) is not None]
        metrics[key] = float(np.mean(values)) if values else None
    metrics['steps_per_s'] = summary.get('steps_per_s')
    return metrics


def _cell_key(summary):
    return summary.get('scenario'), summary.get('particles'), summary.get('fusion')


def _fusion_key(fusion):
    """Fusion settings in ``FUSION_ORDER``, unknown ones after them by name."""
    rank = FUSION_ORDER.index(fusion) if fusion in FUSION_ORDER else len(FUSION_ORDER)
    return rank, fusion or ''


def _sort_key(cell_key):
    scenario, particles, fusion = cell_key
    return (scenario is None, scenario or '', particles is None, particles or 0,
            *_fusion_key(fusion))


def _mean_std(values):
    values = [value for value in values if value is not None]
    return {'mean': float(np.mean(values)) if values else None,
            'std': float(np.std(values, ddof=1)) if len(values) >= 2 else None,
            'n': len(values)}


def summary_table(summaries):
    """Cells of the sweep table, one per (scenario, particles, fusion).

    Parameters
    ----------
    summaries : list of dict
        Run summaries (summary.json contents).

    Returns
    -------
    list of dict
        Sorted by scenario, particles and fusion (in ``FUSION_ORDER``). Each holds
        ``scenario``, ``particles``, ``fusion``, ``runs`` (count), ``seeds`` (distinct,
        ascending) and, for each metric of ``TABLE_METRICS``, ``{"mean", "std", "n"}``
        (``n``: runs with a value; ``std`` null below two).
    """
    groups = {}
    for summary in summaries:
        groups.setdefault(_cell_key(summary), []).append(summary)
    cells = []
    for key in sorted(groups, key=_sort_key):
        members = groups[key]
        per_run = [run_metrics(summary) for summary in members]
        cell = dict(zip(('scenario', 'particles', 'fusion'), key))
        cell['runs'] = len(members)
        cell['seeds'] = sorted({summary['seed'] for summary in members
                                if summary.get('seed') is not None})
        for metric, _, _ in TABLE_METRICS:
            cell[metric] = _mean_std([values[metric] for values in per_run])
        cells.append(cell)
    return cells


def _format_statistic(statistic, number_format, runs):
    if statistic['mean'] is None:
        return '–'
    text = format(statistic['mean'], number_format)
    if statistic['std'] is not None:
        text += f' ± {format(statistic["std"], number_format)}'
    if statistic['n'] < runs:
        text += f' (n={statistic["n"]})'
    return text


def markdown_table(cells):
    """The cells of :func:`summary_table` as a GitHub-flavoured markdown table."""
    headings = ['scenario', 'particles', 'fusion', 'runs'] + [h for _, h, _ in TABLE_METRICS]
    lines = ['| ' + ' | '.join(headings) + ' |',
             '|' + '---|' * 3 + '---:|' * (1 + len(TABLE_METRICS))]
    for cell in cells:
        row = ['–' if cell[key] is None else str(cell[key])
               for key in ('scenario', 'particles', 'fusion')]
        row.append(str(cell['runs']))
        row += [_format_statistic(cell[metric], number_format, cell['runs'])
                for metric, _, number_format in TABLE_METRICS]
        lines.append('| ' + ' | '.join(row) + ' |')
    return '\n'.join(lines) + '\n'


# ------------------------------------------------------------------------- curves
def mean_curve(label, samples, with_std=True):
    """Mean (and sample std) over ``samples`` at each step, as an ErrorCurve.

    Parameters
    ----------
    label : str
    samples : list of (numpy.ndarray of int, numpy.ndarray)
        (steps, values) pairs; NaN values and missing steps do not count.
    with_std : bool, optional

    Returns
    -------
    figures.ErrorCurve or None
        Over steps 0 .. the last step of any sample; None without any step.
    """
    samples = [(steps, values) for steps, values in samples if len(steps)]
    if not samples:
        return None
    last_step = max(int(steps.max()) for steps, _ in samples)
    table = np.full((len(samples), last_step + 1), np.nan)
    for row, (steps, values) in enumerate(samples):
        table[row, steps] = values
    finite = np.isfinite(table)
    count = finite.sum(axis=0)
    mean = np.where(finite, table, 0.0).sum(axis=0) / np.maximum(count, 1)
    mean[count == 0] = np.nan
    squares = np.where(finite, (table - mean) ** 2, 0.0).sum(axis=0)
    std = np.sqrt(squares / np.maximum(count - 1, 1))
    std[count < 2] = np.nan
    return figures.ErrorCurve(label, np.arange(last_step + 1), mean, std if with_std else None)


def _first_robot(run):
    return next(iter(run.series.robots.values()))


def _first_robot_name(runs):
    return next(iter(runs[0].series.robots))


def _position_samples(runs):
    return [(_first_robot(run).steps, _first_robot(run).position_error_m) for run in runs]


def _grouped(runs, key):
    groups = {}
    for run in runs:
        groups.setdefault(key(run.summary), []).append(run)
    return groups


def _first_common_marker(runs):
    """[(step, label)] of the median first common landmark of multi-robot runs, or []."""
    steps = [run.summary.get('first_common_landmark_step') for run in runs
             if len(run.series.robots) >= 2]
    steps = [step for step in steps if step is not None]
    if not steps:
        return []
    step = int(np.median(steps))
    spread = '' if min(steps) == max(steps) else f', {min(steps)}-{max(steps)} over runs'
    return [(step, f'first common landmark (step {step}{spread})')]


def particle_count_figures(runs, figures_dir):
    """Figure 4: first robot's position error by particle count, per (scenario, fusion)."""
    written = []
    by_setting = _grouped(runs, lambda s: (s.get('scenario'), s.get('fusion')))
    for (scenario, fusion), members in sorted(
            by_setting.items(), key=lambda item: (str(item[0][0]), *_fusion_key(item[0][1]))):
        by_particles = _grouped(members, lambda s: s.get('particles'))
        if len(by_particles) < 2:
            continue
        curves = [mean_curve(f'{particles} particles ({len(group)} runs)',
                             _position_samples(group))
                  for particles, group in sorted(by_particles.items(),
                                                 key=lambda item: (item[0] is None, item[0]))]
        robot = _first_robot_name(members)
        written.append(figures.plot_error_curves(
            [curve for curve in curves if curve is not None],
            figures_dir / f'pose_error_vs_particles_{scenario}_{fusion}.png',
            f'{scenario}, fusion {fusion}: {robot} position error by particle count '
            '(mean ± std over runs)', markers=_first_common_marker(members)))
    return written


SINGLE_COLOUR = 'black'


def _identical_until(reference, curve):
    """Last step up to which ``curve`` equals ``reference`` exactly from their first step,
    or None if they differ at once."""
    length = min(reference.mean.size, curve.mean.size)
    a, b = reference.mean[:length], curve.mean[:length]
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    if length == 0 or not same[0]:
        return None
    differs = np.flatnonzero(~same)
    return int(reference.steps[differs[0] - 1]) if differs.size else int(reference.steps[
        length - 1])


def single_vs_two_robots_figure(runs, figures_dir):
    """Figure 5: robot1 alone against robot1 of the two-robot run, at the largest particle
    count both scenarios have: one panel per fusion, each with the single robot's curve
    (black) and band (grey); where the curves are identical (same inputs and seeds, nothing
    shared yet) the panel says up to which step. Empty list if not swept."""
    single = [run for run in runs if run.summary.get('scenario') == SINGLE_ROBOT_SCENARIO]
    two = [run for run in runs if run.summary.get('scenario') == TWO_ROBOT_SCENARIO]
    common = ({run.summary.get('particles') for run in single}
              & {run.summary.get('particles') for run in two}) - {None}
    if not common:
        return []
    particles = max(common)
    single = [run for run in single if run.summary.get('particles') == particles]
    reference = mean_curve(f'single robot ({len(single)} runs)', _position_samples(single))
    if reference is None:
        return []
    reference = figures.ErrorCurve(reference.label, reference.steps, reference.mean,
                                   reference.std, colour=SINGLE_COLOUR, linewidth=2.4)
    two_at = [run for run in two if run.summary.get('particles') == particles]
    two_by_fusion = _grouped(two_at, lambda s: s.get('fusion'))
    panels, handles = [], [Line2D([], [], color=SINGLE_COLOUR, linewidth=2.4,
                                  label=reference.label)]
    for index, fusion in enumerate(sorted(two_by_fusion, key=_fusion_key)):
        group = two_by_fusion[fusion]
        curve = mean_curve(f'two robots, fusion {fusion} ({len(group)} runs)',
                           _position_samples(group))
        if curve is None:
            continue
        colour = f'C{index % 10}'
        curve = figures.ErrorCurve(curve.label, curve.steps, curve.mean, curve.std,
                                   colour=colour, linewidth=1.1)
        until = _identical_until(reference, curve)
        if until is None:
            same = 'differs from the single robot from the start'
        elif until >= int(reference.steps[-1]):
            same = 'same as the single robot throughout'
        else:
            same = f'same as the single robot to step {until}'
        panels.append((f'fusion {fusion}: {same}', [reference, curve]))
        handles.append(Line2D([], [], color=colour, linewidth=1.1, label=curve.label))
    robot = _first_robot_name(single)
    return [figures.plot_error_grid(
        panels, figures_dir / 'single_vs_two_robots.png',
        f'{robot} position error: single robot vs two robots ({particles} particles; mean '
        '± std over runs)', ylabel='position error [m]', legend_handles=handles,
        markers=_first_common_marker(two_at),
        note='the two-robot line is drawn over the wider black single-robot line: where only '
             'black shows at the edges, the two coincide')]


ROBOT_LINESTYLES = ('-', '--', ':', '-.')
NO_FUSION_COLOUR = 'black'


def _fusion_colours(fusions):
    """Black for fusion none (the baseline), the colour cycle for the others."""
    colours, index = {}, 0
    for fusion in fusions:
        if fusion == 'none':
            colours[fusion] = NO_FUSION_COLOUR
        else:
            colours[fusion] = f'C{index % 10}'
            index += 1
    return colours


def _landmark_samples(runs, landmark_id, robot_name):
    """(steps, error [m]) of one landmark in one robot's map, from each run that has both."""
    samples = []
    for run in runs:
        ids = run.series.landmark_ids
        column = int(np.searchsorted(ids, landmark_id))
        robot = run.series.robots.get(robot_name)
        if robot is not None and column < ids.size and ids[column] == landmark_id:
            samples.append((robot.map_steps, robot.landmark_errors_m[:, column]))
    return samples


def _landmark_curve(label, samples, colour, linestyle):
    curve = mean_curve(label, samples, with_std=False)
    if curve is None or not np.isfinite(curve.mean).any():
        return None
    return figures.ErrorCurve(curve.label, curve.steps, curve.mean, colour=colour,
                              linestyle=linestyle)


def shared_landmark_figures(runs, figures_dir):
    """Figures 6-10: error of each shared landmark with and without fusion, per
    multi-robot (scenario, particles) swept over two or more fusion settings; one line per
    fusion (colour; none in black) and robot (line style) that mapped the landmark, mean
    over runs. The legend has one entry per fusion and one per robot, so it fits."""
    written = []
    multi_robot = [run for run in runs if len(run.series.robots) >= 2]
    by_setting = _grouped(multi_robot, lambda s: (s.get('scenario'), s.get('particles')))
    for (scenario, particles), members in sorted(by_setting.items(),
                                                 key=lambda item: str(item[0])):
        by_fusion = _grouped(members, lambda s: s.get('fusion'))
        if len(by_fusion) < 2:
            continue
        shared_ids = sorted(set().union(*(run.series.shared_landmark_ids.tolist()
                                          for run in members)))
        fusions = sorted(by_fusion, key=_fusion_key)
        colours = _fusion_colours(fusions)
        robot_names = sorted(set().union(*(run.series.robots for run in members)))
        styles = {robot: ROBOT_LINESTYLES[index % len(ROBOT_LINESTYLES)]
                  for index, robot in enumerate(robot_names)}
        panels = []
        for landmark_id in shared_ids:
            curves = [_landmark_curve(f'{robot}, fusion {fusion}',
                                      _landmark_samples(by_fusion[fusion], landmark_id, robot),
                                      colours[fusion], styles[robot])
                      for fusion in fusions for robot in robot_names]
            panels.append((f'landmark {landmark_id}',
                           [curve for curve in curves if curve is not None]))
        handles = ([Line2D([], [], color=colours[fusion], linewidth=2,
                           label=f'fusion {fusion} ({len(by_fusion[fusion])} runs)')
                    for fusion in fusions]
                   + [Line2D([], [], color='gray', linestyle=styles[robot], linewidth=1.2,
                             label=robot) for robot in robot_names])
        written += figures.plot_error_grid_pages(
            panels, figures_dir / f'shared_landmark_errors_{scenario}_p{particles}.png',
            f'{scenario}, {particles} particles: errors of landmarks observed by two or more '
            'robots, with and without fusion (mean over runs)',
            ylabel='landmark error [m]', legend_handles=handles,
            markers=_first_common_marker(members),
            note='until the robots share a landmark every fusion setting gives the same '
                 'curve, and the last one in the legend hides the others',
            empty_note='no landmark was observed by two or more robots')
    return written


# ------------------------------------------------------------------------- report
def build_report(run_dirs, out_dir, progress=None):
    """Write the sweep's table and figures into ``out_dir``.

    Parameters
    ----------
    run_dirs : iterable of str or pathlib.Path
        Evaluated run folders (summary.json + series.npz).
    out_dir : str or pathlib.Path
        Created if needed; gets report.md, report.json and figures/.
    progress : callable, optional
        ``progress(text)`` before each stage (reading the runs, each kind of figure).

    Returns
    -------
    markdown : str
        Contents of report.md.
    report : dict
        Contents of report.json: ``cells`` (see :func:`summary_table`), ``runs`` (run_dir,
        scenario, seed, particles, fusion of each run read), ``skipped_runs`` (run_dir,
        reason) and ``figures`` (paths relative to ``out_dir``).
    """
    out_dir = Path(out_dir)
    figures_dir = out_dir / 'figures'
    figures_dir.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda text: None)
    run_dirs = list(run_dirs)
    say(f'reading {len(run_dirs)} run folders')
    runs, skipped = load_runs(run_dirs)
    cells = summary_table([run.summary for run in runs])
    say('drawing the pose error by particle count')
    written = particle_count_figures(runs, figures_dir)
    say('drawing single robot vs two robots')
    written += single_vs_two_robots_figure(runs, figures_dir)
    say('drawing the shared landmarks with and without fusion')
    written += shared_landmark_figures(runs, figures_dir)
    say(f'{len(written)} figures in {figures_dir}')
    report = {
        'cells': cells,
        'runs': [{'run_dir': str(run.run_dir),
                  **{key: run.summary.get(key)
                     for key in ('scenario', 'seed', 'particles', 'fusion')}}
                 for run in runs],
        'skipped_runs': skipped,
        'figures': [str(path.relative_to(out_dir)) for path in written],
    }
    markdown = _markdown(report)
    (out_dir / 'report.md').write_text(markdown)
    (out_dir / 'report.json').write_text(json.dumps(report, indent=2, allow_nan=False) + '\n')
    return markdown, report


def _markdown(report):
    lines = ['# Experiment report', '',
             f'{len(report["runs"])} runs in {len(report["cells"])} cells; '
             f'run folders skipped: {len(report["skipped_runs"])}.',
             '', markdown_table(report['cells']),
             'Mean ± sample standard deviation over the runs (seeds) of each cell; RMSEs are '
             'first averaged over the robots of a run. Shared landmarks: observed by two or '
             'more robots. steps/s: steps / wall time of the run.', '']
    if report['figures']:
        lines += ['## Figures', '']
        lines += [f'![{Path(path).stem}]({path})' for path in report['figures']]
        lines.append('')
    if report['skipped_runs']:
        lines += ['## Skipped run folders', '']
        lines += [f'- `{entry["run_dir"]}`: {entry["reason"]}' for entry in report['skipped_runs']]
        lines.append('')
    return '\n'.join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(prog='experiment_report', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('out_dir', type=Path, metavar='OUT_DIR', help='folder to write into')
    parser.add_argument('run_dirs', type=Path, nargs='+', metavar='RUN_DIR',
                        help='evaluated run folders')
    args = parser.parse_args(argv)
    markdown, report = build_report(args.run_dirs, args.out_dir, progress=lambda text: print(
        f'experiment_report: {text}', file=sys.stderr, flush=True))
    print(markdown)
    if not report['runs']:
        print('experiment_report: error: none of the run folders could be read',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
