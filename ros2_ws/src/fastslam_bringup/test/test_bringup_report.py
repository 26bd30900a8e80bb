"""Sweep report: the table from synthetic summaries, mean curves, and the files it writes."""
import json
from pathlib import Path
import math

import numpy as np
import pytest

import synthetic_bag_helper as synthetic
from fastslam_bringup import evaluation, experiment_report, figures


def run_summary(scenario, particles, fusion, seed, pose_rmse, landmark_rmse, shared_rmse,
                steps_per_s):
    """A summary with one robot per entry of the three RMSE lists."""
    robots = {f'robot{index + 1}': {'pose_rmse_m': pose, 'landmark_rmse_m': landmark,
                                    'shared_landmark_rmse_m': shared}
              for index, (pose, landmark, shared)
              in enumerate(zip(pose_rmse, landmark_rmse, shared_rmse))}
    return {'scenario': scenario, 'particles': particles, 'fusion': fusion, 'seed': seed,
            'steps_per_s': steps_per_s, 'robots': robots}


SUMMARIES = [
    run_summary('paper_two_robots', 100, 'mean', 1, [0.1, 0.3], [0.2, 0.2], [0.1, None], 10.0),
    run_summary('paper_two_robots', 100, 'mean', 2, [0.2, 0.4], [0.4, 0.4], [None, None], 20.0),
    run_summary('paper_two_robots', 100, 'none', 1, [0.5, 0.7], [0.3, 0.5], [0.2, 0.4], None),
    run_summary('paper_single_robot', 100, 'none', 1, [0.6], [0.3], [None], 30.0),
]


def test_table_has_a_cell_per_setting_in_order():
    cells = experiment_report.summary_table(SUMMARIES)
    assert [(c['scenario'], c['particles'], c['fusion']) for c in cells] == [
        ('paper_single_robot', 100, 'none'), ('paper_two_robots', 100, 'none'),
        ('paper_two_robots', 100, 'mean')]
    assert [(c['runs'], c['seeds']) for c in cells] == [(1, [1]), (1, [1]), (2, [1, 2])]


def test_table_statistics_are_over_runs_of_robot_means():
    mean_cell = experiment_report.summary_table(SUMMARIES)[2]
    # per run: pose 0.2 and 0.3, landmark 0.2 and 0.4, shared 0.1 and (none), steps/s 10, 20
    assert mean_cell['pose_rmse_m']['mean'] == pytest.approx(0.25)
    assert mean_cell['pose_rmse_m']['std'] == pytest.approx(math.sqrt(2 * 0.05 ** 2))
    assert mean_cell['landmark_rmse_m'] == pytest.approx(
        {'mean': 0.3, 'std': math.sqrt(2 * 0.1 ** 2), 'n': 2})
    assert mean_cell['shared_landmark_rmse_m'] == {'mean': pytest.approx(0.1), 'std': None,
                                                   'n': 1}
    assert mean_cell['steps_per_s'] == pytest.approx(
        {'mean': 15.0, 'std': math.sqrt(50.0), 'n': 2})


def test_single_runs_and_missing_values_have_no_std():
    single, none_cell = experiment_report.summary_table(SUMMARIES)[:2]
    assert single['shared_landmark_rmse_m'] == {'mean': None, 'std': None, 'n': 0}
    assert none_cell['pose_rmse_m'] == {'mean': pytest.approx(0.6), 'std': None, 'n': 1}
    assert none_cell['steps_per_s'] == {'mean': None, 'std': None, 'n': 0}


def test_markdown_table():
    lines = experiment_report.markdown_table(
        experiment_report.summary_table(SUMMARIES)).splitlines()
    assert lines[0] == ('| scenario | particles | fusion | runs | pose RMSE [m] | '
                        'landmark RMSE [m] | shared landmark RMSE [m] | steps/s |')
    assert len(lines) == 2 + 3
    assert lines[2] == '| paper_single_robot | 100 | none | 1 | 0.600 | 0.300 | – | 30.0 |'
    assert lines[4] == ('| paper_two_robots | 100 | mean | 2 | 0.250 ± 0.071 | 0.300 ± 0.141 '
                        '| 0.100 (n=1) | 15.0 ± 7.1 |')


def test_mean_curve_aligns_runs_by_step_and_skips_nan():
    curve = experiment_report.mean_curve('x', [(np.array([0, 1, 2]), np.array([1.0, 2.0, 3.0])),
                                               (np.array([1, 2]), np.array([3.0, np.nan]))])
    np.testing.assert_array_equal(curve.steps, [0, 1, 2])
    np.testing.assert_allclose(curve.mean, [1.0, 2.5, 3.0])
    np.testing.assert_allclose(curve.std, [np.nan, math.sqrt(0.5), np.nan])
    assert experiment_report.mean_curve('empty', [(np.zeros(0, int), np.zeros(0))]) is None


@pytest.fixture(scope='module')
def sweep(tmp_path_factory):
    """Five evaluated runs (summary.json + series.npz) of the reference bag, one unevaluated
    folder, and the report built from them."""
    root = tmp_path_factory.mktemp('sweep')
    series = evaluation.read_run(synthetic.reference_bag(root / 'bag'))
    settings = [('paper_single_robot', 100, 'none', 1), ('paper_two_robots', 100, 'none', 1),
                ('paper_two_robots', 100, 'none', 2), ('paper_two_robots', 100, 'mean', 1),
                ('paper_two_robots', 10, 'none', 1)]
    run_dirs = []
    for scenario, particles, fusion, seed in settings:
        run_dir = root / f'{scenario}_{particles}_{fusion}_{seed}'
        run_dir.mkdir()
        metadata = {'scenario': scenario, 'particles': particles, 'fusion': fusion,
                    'seed': seed, 'steps': 6, 'wall_s': 2.0 * seed}
        evaluation.write_summary(evaluation.summarize(series, metadata), run_dir / 'summary.json')
        evaluation.save_series(series, run_dir / 'series.npz')
        run_dirs.append(run_dir)
    (root / 'not_evaluated').mkdir()
    out_dir = root / 'report'
    markdown, report = experiment_report.build_report(run_dirs + [root / 'not_evaluated'],
                                                      out_dir)
    return out_dir, markdown, report


def test_report_table_and_skipped_folders(sweep):
    out_dir, markdown, report = sweep
    assert (out_dir / 'report.md').read_text() == markdown
    assert json.loads((out_dir / 'report.json').read_text()) == report
    assert len(report['runs']) == 5
    assert [entry['run_dir'].endswith('not_evaluated') for entry in report['skipped_runs']] == [
        True]
    none_cell = next(cell for cell in report['cells']
                     if cell['scenario'] == 'paper_two_robots' and cell['particles'] == 100
                     and cell['fusion'] == 'none')
    # the same series twice: robot mean (0.3 + 0.354) / 2 in both runs, so no spread
    assert none_cell['pose_rmse_m']['mean'] == pytest.approx((0.3 + math.sqrt(0.125)) / 2)
    assert none_cell['pose_rmse_m']['std'] == pytest.approx(0.0)
    assert none_cell['steps_per_s']['mean'] == pytest.approx((3.0 + 1.5) / 2)
    assert '| paper_two_robots | 100 | none | 2 |' in markdown


def test_report_figures(sweep):
    out_dir, markdown, report = sweep
    assert report['figures'] == [
        'figures/pose_error_vs_particles_paper_two_robots_none.png',
        'figures/single_vs_two_robots.png',
        'figures/shared_landmark_errors_paper_two_robots_p100.png']
    for figure in report['figures']:
        assert (out_dir / figure).stat().st_size > 10_000
        assert f']({figure})' in markdown


def test_shared_landmark_legend_names_every_fusion_and_robot(sweep, monkeypatch, tmp_path):
    """The legend of the with/without-fusion figure has an entry per fusion (none too)
    and per robot, not one per line, so that it fits the figure."""
    out_dir, _, report = sweep
    runs, _ = experiment_report.load_runs([Path(entry['run_dir']) for entry in report['runs']])
    seen = {}

    def capture(panels, path, title, **kwargs):
        seen['labels'] = [handle.get_label() for handle in kwargs['legend_handles']]
        return []
    monkeypatch.setattr(experiment_report.figures, 'plot_error_grid_pages', capture)
    experiment_report.shared_landmark_figures(runs, tmp_path)
    assert seen['labels'] == ['fusion none (2 runs)', 'fusion mean (1 runs)', 'robot1', 'robot2']


def test_coinciding_curves_are_found():
    steps = np.arange(5)
    reference = figures.ErrorCurve('a', steps, np.array([1.0, 2.0, np.nan, 4.0, 5.0]))
    same_to_3 = figures.ErrorCurve('b', steps, np.array([1.0, 2.0, np.nan, 4.0, 6.0]))
    assert experiment_report._identical_until(reference, same_to_3) == 3
    assert experiment_report._identical_until(reference, reference) == 4
    assert experiment_report._identical_until(
        reference, figures.ErrorCurve('c', steps, reference.mean + 1)) is None
