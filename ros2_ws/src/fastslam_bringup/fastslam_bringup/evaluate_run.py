"""Evaluate a recorded run from its bag: summary.json, series.npz and figures.

Writes into RUN_DIR:
  summary.json            metrics and run metadata (schema: fastslam_bringup.evaluation)
  series.npz              per-step series the sweep report plots (evaluation.load_series)
  figures/map.png         true and estimated landmarks (2-sigma ellipses) and paths
  figures/pose_error.png  each robot's position and heading error against the step
  figures/shared_landmark_errors.png  error of each landmark seen by two or more robots
                          (12 a page; further pages shared_landmark_errors_2.png, ...)
and prints the summary. The bag defaults to RUN_DIR itself (metadata.yaml + .mcap);
RUN_DIR/run.yaml, if present, supplies the run's metadata (scenario, seed, wall_s, ...).
"""
import argparse
import json
import sys
from pathlib import Path

from fastslam_bringup import evaluation, figures

SUMMARY_FILE = 'summary.json'
SERIES_FILE = 'series.npz'
FIGURES_DIR = 'figures'


def evaluate(run_dir, bag_path=None, progress=None):
    """Evaluate the run in ``run_dir`` and write its files.

    Parameters
    ----------
    run_dir : str or pathlib.Path
    bag_path : str or pathlib.Path, optional
        The bag (directory or .mcap file); default ``run_dir``.
    progress : callable, optional
        ``progress(text)``: what it is doing, at least every few seconds.

    Returns
    -------
    dict
        The summary written to ``run_dir/summary.json``.

    Raises
    ------
    fastslam_bringup.evaluation.EvaluationError
        Unreadable or incomplete bag, or unreadable run.yaml.
    """
    run_dir = Path(run_dir)
    bag_path = run_dir if bag_path is None else Path(bag_path)
    say = progress or (lambda text: None)
    metadata = evaluation.load_run_metadata(run_dir)
    say(f'reading {bag_path}')
    series = evaluation.read_run(bag_path, progress=say)
    summary = evaluation.summarize(series, metadata, bag_path)
    evaluation.write_summary(summary, run_dir / SUMMARY_FILE)
    evaluation.save_series(series, run_dir / SERIES_FILE)
    say(f'{SUMMARY_FILE} and {SERIES_FILE} written; drawing the figures')
    written = figures.write_run_figures(series, run_dir / FIGURES_DIR,
                                        title=run_title(metadata, run_dir), progress=say)
    say(f'{len(written)} figures in {run_dir / FIGURES_DIR}')
    return summary


def run_title(metadata, run_dir):
    """The run's name for figure titles: folder, scenario, fusion, particles, seed."""
    parts = [Path(run_dir).resolve().name]
    if metadata.get('scenario') and metadata['scenario'] != parts[0]:
        parts.append(str(metadata['scenario']))
    for key, label in (('fusion', 'fusion'), ('particles', 'particles'), ('seed', 'seed')):
        if metadata.get(key) is not None:
            parts.append(f'{label} {metadata[key]}')
    if metadata.get('status') == 'interrupted':
        parts.append(f'interrupted after {metadata.get("steps")} steps')
    return ', '.join(parts)


def main(argv=None):
    parser = argparse.ArgumentParser(prog='evaluate_run', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('run_dir', type=Path, metavar='RUN_DIR',
                        help='run folder to write into (and the bag, unless --bag)')
    parser.add_argument('--bag', type=Path, metavar='BAG',
                        help='rosbag2 directory or .mcap file (default: RUN_DIR)')
    args = parser.parse_args(argv)
    if not args.run_dir.is_dir():
        parser.error(f'{args.run_dir}: not a directory')
    try:
        summary = evaluate(args.run_dir, args.bag)
    except evaluation.EvaluationError as err:
        print(f'evaluate_run: error: {err}', file=sys.stderr)
        return 1
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
