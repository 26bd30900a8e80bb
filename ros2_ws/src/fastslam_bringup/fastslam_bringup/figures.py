"""PNG figures of a run and of a sweep (matplotlib, Agg; about 1000 x 700 pixels).

Figures are built on :class:`matplotlib.figure.Figure` objects, never through pyplot, so
nothing depends on a display or on global figure state. Errors that are NaN (a landmark
not yet in a map) are left out of the lines: a curve starts where the estimate does.
"""
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse

FIGURE_SIZE_IN = (10.0, 7.0)
MAP_FIGURE_SIZE_IN = (13.0, 7.5)  # the field, and a panel of landmark errors per robot
DPI = 100
TITLE_WIDTH_CHARS = 90  # longer titles are wrapped onto more lines
FIRST_COMMON_COLOUR = 'dimgray'

PANELS_PER_PAGE = 12  # landmark panels per figure (a 3 x 4 grid)
ELLIPSE_SIGMAS = 2.0  # half-axes of a covariance ellipse, in standard deviations


@dataclass(frozen=True)
class ErrorCurve:
    """One line of an error plot: ``mean`` over ``steps``, optionally a +-``std`` band.

    Attributes
    ----------
    label : str
    steps : numpy.ndarray, shape (K,)
    mean : numpy.ndarray, shape (K,)
        NaN where there is no value.
    std : numpy.ndarray, shape (K,), optional
        Half-width of the shaded band; NaN where there is none.
    colour : str, optional
        Matplotlib colour; default: the colour cycle in curve order.
    linestyle : str, optional
    linewidth : float, optional
    """

    label: str
    steps: np.ndarray
    mean: np.ndarray
    std: np.ndarray = None
    colour: str = None
    linestyle: str = '-'
    linewidth: float = 1.2


def robot_colours(names):
    """A colour per robot name, stable for a given set of names."""
    palette = [f'C{index % 10}' for index in range(len(names))]
    return dict(zip(sorted(names), palette))


def wrapped(text, width=TITLE_WIDTH_CHARS):
    """``text`` broken into lines of at most ``width`` characters (titles that fit)."""
    return '\n'.join(textwrap.wrap(text, width)) if text else text


def _save(figure, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)
    return path


def _covariance_ellipse(mean, covariance, colour):
    """The ``ELLIPSE_SIGMAS`` ellipse of a 2x2 covariance [m^2] around ``mean`` [m]."""
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    width, height = 2.0 * ELLIPSE_SIGMAS * np.sqrt(np.clip(eigenvalues[::-1], 0.0, None))
    angle_deg = np.degrees(np.arctan2(eigenvectors[1, 1], eigenvectors[0, 1]))
    return Ellipse(mean, width, height, angle=angle_deg, fill=False, edgecolor=colour,
                   linewidth=0.8, alpha=0.8)


def plot_map(series, path, title='True and estimated map'):
    """The field and, per robot, its final landmark errors with their 2-sigma ellipses.

    Left: true landmarks (black x, numbered), each robot's final landmark estimates (+ in
    its colour), its true path (wide, pale) and estimated path (thin, dark), its start (o):
    the report's figures 1 and 3. At field scale the ellipses are a few pixels, so each
    robot also gets a panel of ``estimate - truth`` for every landmark it mapped, with the
    estimate's 2-sigma ellipse around it: a landmark whose ellipse holds the origin (+,
    the truth) is consistent there.

    Parameters
    ----------
    series : fastslam_bringup.evaluation.RunSeries
    path : str or pathlib.Path
        PNG to write.
    title : str, optional

    Returns
    -------
    pathlib.Path
    """
    figure = Figure(figsize=MAP_FIGURE_SIZE_IN, layout='constrained')
    names = list(series.robots)
    rows = min(max(len(names), 1), 4)
    columns = -(-max(len(names), 1) // rows)
    grid = figure.add_gridspec(rows, 2 + columns, width_ratios=[2.2, 0.01] + [1.0] * columns)
    axes = figure.add_subplot(grid[:, 0])
    colours = robot_colours(series.robots)
    axes.scatter(*series.landmark_positions.T, marker='x', s=50, color='black', zorder=3)
    for landmark_id, (x, y) in zip(series.landmark_ids.tolist(), series.landmark_positions):
        axes.annotate(str(landmark_id), (x, y), xytext=(4, 4), textcoords='offset points',
                      fontsize=7, color='dimgray')
    for name, robot in series.robots.items():
        colour = colours[name]
        axes.plot(*robot.true_path[:, :2].T, color=colour, linewidth=4.0, alpha=0.3,
                  solid_capstyle='round')
        axes.plot(*robot.estimated_poses[:, :2].T, color=colour, linewidth=1.0)
        if robot.true_path.size:
            axes.plot(*robot.true_path[0, :2], marker='o', color=colour)
        axes.scatter(*robot.final_landmark_means.T, marker='+', s=60, color=colour, zorder=4,
                     linewidths=1.2)
    handles = [Line2D([], [], color='black', marker='x', linestyle='', label='true landmark'),
               Line2D([], [], color='gray', linewidth=4.0, alpha=0.3, label='true path'),
               Line2D([], [], color='gray', linewidth=1.0, label='estimated path'),
               Line2D([], [], color='gray', marker='+', linestyle='', markersize=9,
                      label='estimated landmark'),
               Line2D([], [], color='gray', marker='o', linestyle='', label='start')]
    handles += [Line2D([], [], color=colours[name], linewidth=3, label=name) for name in names]
    axes.legend(handles=handles, loc='upper left', fontsize=8, framealpha=0.9,
                ncols=2 if len(handles) > 8 else 1)
    axes.set_aspect('equal', adjustable='datalim')
    axes.set_xlabel('x [m]')
    axes.set_ylabel('y [m]')
    axes.set_title('field (ellipses: panels on the right)', fontsize=9)
    axes.grid(alpha=0.3)
    panels = [figure.add_subplot(grid[index % rows, 2 + index // rows])
              for index in range(len(names))]
    _landmark_error_panels(series, panels, colours)
    figure.suptitle(wrapped(title, 120))
    return _save(figure, path)


def _landmark_error_panels(series, panels, colours):
    """Per robot: estimate - truth [m] of each mapped landmark with its 2-sigma ellipse."""
    limits = []
    for (name, robot), axes in zip(series.robots.items(), panels):
        colour = colours[name]
        column = {landmark_id: index for index, landmark_id in
                  enumerate(series.landmark_ids.tolist())}
        inside = total = 0
        for landmark_id, mean, covariance in zip(robot.final_landmark_ids.tolist(),
                                                 robot.final_landmark_means,
                                                 robot.final_landmark_covariances):
            if landmark_id not in column:
                continue
            offset = mean - series.landmark_positions[column[landmark_id]]
            try:
                holds = float(offset @ np.linalg.solve(covariance, offset)) <= ELLIPSE_SIGMAS ** 2
            except np.linalg.LinAlgError:
                holds = False
            axes.add_patch(_covariance_ellipse(offset, covariance, colour))
            axes.plot(*offset, marker='.', color=colour, markersize=4)
            if not holds:  # name the landmarks whose ellipse misses the truth
                axes.annotate(str(landmark_id), offset, xytext=(3, 3),
                              textcoords='offset points', fontsize=7, color='black')
            half_axes = ELLIPSE_SIGMAS * np.sqrt(np.clip(np.linalg.eigvalsh(covariance), 0,
                                                         None)).max()
            limits.append(np.abs(offset).max() + half_axes)
            total += 1
            inside += holds
        axes.axhline(0.0, color='black', linewidth=0.5)
        axes.axvline(0.0, color='black', linewidth=0.5)
        axes.set_title(f'{name}: landmark estimate - truth [m], {ELLIPSE_SIGMAS:g}-sigma\n'
                       f'{inside} of {total} ellipses hold the truth (0, 0)'
                       + ('' if inside == total else '; the others numbered'), fontsize=8)
        axes.tick_params(labelsize=7)
        axes.set_aspect('equal', adjustable='box')
        axes.grid(alpha=0.3)
    limit = max(limits, default=0.1) * 1.05
    for axes in panels:
        axes.set_xlim(-limit, limit)
        axes.set_ylim(-limit, limit)


def _time_axis(series):
    """(t0 [s], step period [s], first step) of the run: for time = (step - first) P."""
    stamps = [(robot.steps, robot.stamps_s) for robot in series.robots.values()
              if robot.steps.size]
    if not stamps:
        return 0.0, 1.0, 0
    steps = np.concatenate([step for step, _ in stamps])
    times = np.concatenate([time for _, time in stamps])
    first = int(steps.min())
    t0 = float(times[steps == first].min())
    spread = steps != first
    period = float(np.median((times[spread] - t0) / (steps[spread] - first))) \
        if spread.any() else 1.0
    return t0, period or 1.0, first


def plot_pose_errors(series, path, title='Pose error'):
    """Each robot's position error [m] and heading error [deg] against time [s] since the
    first step (step numbers on the top axis), and a marker at the first common landmark.

    Parameters
    ----------
    series : fastslam_bringup.evaluation.RunSeries
    path : str or pathlib.Path
    title : str, optional

    Returns
    -------
    pathlib.Path
    """
    figure = Figure(figsize=FIGURE_SIZE_IN, layout='constrained')
    position_axes, heading_axes = figure.subplots(2, 1, sharex=True)
    colours = robot_colours(series.robots)
    t0, period, first = _time_axis(series)
    for name, robot in series.robots.items():
        seconds = robot.stamps_s - t0
        position_axes.plot(seconds, robot.position_error_m, color=colours[name], label=name,
                           linewidth=1.1)
        heading_axes.plot(seconds, np.degrees(robot.heading_error_rad), color=colours[name],
                          label=name, linewidth=1.1)
    common = series.first_common_landmark_step
    if common is not None:
        for axes in (position_axes, heading_axes):
            axes.axvline((common - first) * period, color=FIRST_COMMON_COLOUR, linestyle=':',
                         linewidth=1.2, label=f'first common landmark (step {common})')
    position_axes.set_ylim(bottom=0.0)
    heading_axes.axhline(0.0, color='black', linewidth=0.5)
    position_axes.set_ylabel('position error [m]')
    heading_axes.set_ylabel('heading error [deg]')
    heading_axes.set_xlabel('time since the first step [s]')
    steps_axis = position_axes.secondary_xaxis(
        'top', functions=(lambda t: first + t / period, lambda k: (k - first) * period))
    steps_axis.set_xlabel('step', fontsize=9)
    position_axes.legend(fontsize=8, loc='upper left')
    for axes in (position_axes, heading_axes):
        axes.grid(alpha=0.3)
    figure.suptitle(wrapped(title))
    return _save(figure, path)


def _draw_curves(axes, curves, bands=True):
    for index, curve in enumerate(curves):
        colour = curve.colour or f'C{index % 10}'
        axes.plot(curve.steps, curve.mean, color=colour, linestyle=curve.linestyle,
                  linewidth=curve.linewidth, label=curve.label)
        if bands and curve.std is not None:
            axes.fill_between(curve.steps, curve.mean - curve.std, curve.mean + curve.std,
                              color=colour, alpha=0.15, linewidth=0)


def _mark_steps(axes, markers):
    """Vertical dotted lines at ``markers``: (step, label) pairs."""
    for step, label in markers or ():
        axes.axvline(step, color=FIRST_COMMON_COLOUR, linestyle=':', linewidth=1.2, label=label)


def plot_error_curves(curves, path, title, ylabel='position error [m]', markers=None,
                      note=None):
    """Error curves against the step on one axes (e.g. one per particle count).

    Parameters
    ----------
    curves : list of ErrorCurve
    path : str or pathlib.Path
    title, ylabel : str
    markers : list of (step, label), optional
        Steps marked by a vertical line (e.g. the first common landmark).
    note : str, optional
        A line of text under the title.

    Returns
    -------
    pathlib.Path
    """
    figure = Figure(figsize=FIGURE_SIZE_IN, layout='constrained')
    axes = figure.add_subplot()
    _draw_curves(axes, curves)
    _mark_steps(axes, markers)
    axes.set_ylim(bottom=0.0)
    axes.set_xlabel('step')
    axes.set_ylabel(ylabel)
    axes.set_title(wrapped(title + (f'\n{note}' if note else '')), fontsize=11)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    return _save(figure, path)


def plot_error_grid(panels, path, title, ylabel='error [m]', empty_note='nothing to show',
                    legend_handles=None, markers=None, bands=True, note=None):
    """Small multiples: one panel per entry of ``panels``, up to :data:`PANELS_PER_PAGE`.

    Parameters
    ----------
    panels : list of (str, list of ErrorCurve)
        Panel title and its curves.
    path : str or pathlib.Path
    title, ylabel : str
    empty_note : str, optional
        Shown instead when ``panels`` is empty.
    legend_handles : list of matplotlib artists, optional
        The figure's legend; default one entry per curve label.
    markers : list of (step, label), optional
        Steps marked by a vertical line in every panel.
    bands : bool
        Draw the curves' std bands.
    note : str, optional
        Under the title: what a reader must know to read the panels.

    Returns
    -------
    pathlib.Path
    """
    if len(panels) > PANELS_PER_PAGE:
        raise ValueError(f'{len(panels)} panels: at most {PANELS_PER_PAGE} fit a page')
    figure = Figure(figsize=FIGURE_SIZE_IN, layout='constrained')
    figure.suptitle(wrapped(title) + (f'\n{note}' if note else ''),
                    fontsize=11 if note else None)
    if not panels:
        figure.text(0.5, 0.5, empty_note, ha='center', va='center')
        return _save(figure, path)
    columns = min(4, len(panels)) if len(panels) != 4 else 2
    rows = -(-len(panels) // columns)
    grid = figure.subplots(rows, columns, sharex=True, squeeze=False).ravel()
    for axes, (panel_title, curves) in zip(grid, panels):
        _draw_curves(axes, curves, bands)
        _mark_steps(axes, markers)
        axes.set_ylim(bottom=0.0)
        axes.set_title(panel_title, fontsize=9)
        axes.tick_params(labelsize=7)
        axes.grid(alpha=0.3)
    for axes in grid[len(panels):]:
        axes.set_visible(False)
    for axes in grid[max(len(panels) - columns, 0):len(panels)]:  # lowest of each column
        axes.xaxis.set_tick_params(labelbottom=True)
        axes.set_xlabel('step', fontsize=8)
    for axes in grid[::columns]:
        axes.set_ylabel(ylabel, fontsize=8)
    if legend_handles is None:
        handle_by_label = {}
        for axes in grid[:len(panels)]:
            for handle, label in zip(*axes.get_legend_handles_labels()):
                handle_by_label.setdefault(label, handle)
        legend_handles = list(handle_by_label.values())
    else:
        legend_handles = list(legend_handles) + [
            Line2D([], [], color=FIRST_COMMON_COLOUR, linestyle=':', linewidth=1.2, label=label)
            for _, label in markers or ()]
    if legend_handles:
        longest = max(len(handle.get_label()) for handle in legend_handles)
        per_row = max(1, min(len(legend_handles), 160 // (longest + 6), 6))
        figure.legend(handles=legend_handles, loc='outside lower center', ncols=per_row,
                      fontsize=8)
    return _save(figure, path)


def paged_paths(path, pages):
    """``path`` for the first page, then ``<stem>_2<suffix>``, ``<stem>_3<suffix>``, ..."""
    path = Path(path)
    return [path] + [path.with_name(f'{path.stem}_{page}{path.suffix}')
                     for page in range(2, pages + 1)]


def plot_error_grid_pages(panels, path, title, **kwargs):
    """:func:`plot_error_grid` over as many pages as ``panels`` need (one if empty).

    Returns
    -------
    list of pathlib.Path
        Written pages; see :func:`paged_paths`.
    """
    pages = [panels[start:start + PANELS_PER_PAGE]
             for start in range(0, len(panels), PANELS_PER_PAGE)] or [[]]
    written = []
    for number, (page, page_path) in enumerate(zip(pages, paged_paths(path, len(pages))), 1):
        page_title = title if len(pages) == 1 else f'{title} ({number}/{len(pages)})'
        written.append(plot_error_grid(page, page_path, page_title, **kwargs))
    return written


def plot_shared_landmark_errors(series, path, title_suffix=''):
    """Error [m] against the step of every landmark two or more robots observed, one panel
    per landmark and one line per robot that mapped it: the report's figures 6-10.

    Returns
    -------
    list of pathlib.Path
        Written pages (12 landmarks a page).
    """
    colours = robot_colours(series.robots)
    panels = []
    for landmark_id in series.shared_landmark_ids.tolist():
        column = int(np.searchsorted(series.landmark_ids, landmark_id))
        if column >= series.landmark_ids.size or series.landmark_ids[column] != landmark_id:
            continue  # observed but not in the true map: nothing to score
        curves = [ErrorCurve(name, robot.map_steps, robot.landmark_errors_m[:, column],
                             colour=colours[name])
                  for name, robot in series.robots.items()
                  if np.isfinite(robot.landmark_errors_m[:, column]).any()]
        panels.append((f'landmark {landmark_id}', curves))
    common = series.first_common_landmark_step
    return plot_error_grid_pages(
        panels, path, f'Errors of landmarks observed by two or more robots{title_suffix}',
        markers=[] if common is None else [(common, f'first common landmark (step {common})')],
        ylabel='landmark error [m]', empty_note='no landmark was observed by two or more robots')


def write_run_figures(series, figures_dir, title=None, progress=None):
    """Write map.png, pose_error.png and shared_landmark_errors*.png into ``figures_dir``.

    Parameters
    ----------
    series : fastslam_bringup.evaluation.RunSeries
    figures_dir : path-like
    title : str, optional
        The run's name, put in every figure's title.
    progress : callable, optional
        ``progress(text)`` before each figure.

    Returns
    -------
    list of pathlib.Path
    """
    figures_dir = Path(figures_dir)
    say = progress or (lambda text: None)
    for stale_page in figures_dir.glob('shared_landmark_errors_*.png'):
        stale_page.unlink()  # a previous evaluation may have needed more pages
    suffix = f' ({title})' if title else ''
    say('drawing map.png')
    written = [plot_map(series, figures_dir / 'map.png', title=f'True and estimated map{suffix}')]
    say('drawing pose_error.png')
    written.append(plot_pose_errors(series, figures_dir / 'pose_error.png',
                                    title=f'Pose error{suffix}'))
    say('drawing shared_landmark_errors.png')
    written += plot_shared_landmark_errors(series, figures_dir / 'shared_landmark_errors.png',
                                           title_suffix=suffix)
    return written
