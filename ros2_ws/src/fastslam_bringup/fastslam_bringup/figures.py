"""PNG figures of a run and of a sweep (matplotlib, Agg; about 1000 x 700 pixels).

Figures are built on :class:`matplotlib.figure.Figure` objects, never through pyplot, so
nothing depends on a display or on global figure state. Errors that are NaN (a landmark
not yet in a map) are left out of the lines: a curve starts where the estimate does.

What a reader can trust at a glance, in every figure:

- a title of at most two lines, the figure's subject and the run's name, set small enough
  to fit the width rather than wrapped (:func:`_set_title`);
- legends outside the data (a figure legend beside or under the axes), robots in name
  order before the markers;
- small multiples in one grid, each panel's axes scaled to its own data; a spike that would
  flatten a panel (its peak beyond :data:`SPIKE_RATIO` times the 98th percentile) is
  clipped at the top and marked where it leaves the frame, with its peak written there
  (:func:`_axis_top`, :func:`_mark_clipped`);
- labels placed where they overlap no other label and no marker (:func:`_place_labels`),
  with a leader line when they had to move away from their point;
- every path's start (o) and end (square) marked and its direction shown by arrowheads.

Each ``*_figure`` function returns the :class:`~matplotlib.figure.Figure` (the tests read
it back); the ``plot_*`` functions write it to a PNG.
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse
from matplotlib.transforms import Bbox

FIGURE_SIZE_IN = (10.0, 7.0)
MAP_FIGURE_SIZE_IN = (13.0, 7.5)  # the field, and a panel of landmark errors per robot
DPI = 100
TITLE_FONT_PT = 12.0  # largest title size; a longer title is set smaller to fit its width
CHARACTER_WIDTH_EM = 0.6  # generous average width of a title character, in ems
FIRST_COMMON_COLOUR = 'dimgray'

PAGE_GRID = (3, 4)  # rows and columns of a page of panels, the last page's too
PANELS_PER_PAGE = PAGE_GRID[0] * PAGE_GRID[1]
ELLIPSE_SIGMAS = 2.0  # half-axes of a covariance ellipse, in standard deviations
ELLIPSE_TYPICAL_QUANTILE = 0.75  # of a panel's ellipse sizes: the scale a few huge ones spoil
POSE_BOUND_SIGMAS = 2.0  # the pose error plot's bound, in standard deviations
POSE_ROW_HEIGHT_IN = 1.5  # a robot's row of the pose error figure, at least [in]
SPIKE_RATIO = 3.0  # a peak beyond this many 98th percentiles is a spike: clipped and marked
SPIKE_HEADROOM = 1.3  # a clipped axis ends this many 98th percentiles up
DIRECTION_ARROWS = 3  # arrowheads along each path, at equal shares of its length
LABEL_FONT_PT = 7
# Where a label may go around its point [points], nearest first; beyond the first ring a
# leader line joins it to its point.
LABEL_RINGS_PT = (5.0, 14.0, 24.0, 36.0)
LABEL_ANGLES = np.radians([45, 135, 315, 225, 0, 180, 90, 270])
MARKER_BOX_PX = 5.0  # half-size of the box a marker keeps free of labels [pixels]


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


def _set_title(figure, subject, run=None, note=None):
    """The figure's title: ``subject``, then the run's name and a note on lines of their own,
    in one size that fits the figure's width (no line is wrapped)."""
    lines = [line for line in (subject, run, note) if line]
    width_pt = figure.get_figwidth() * 72.0 * 0.96
    longest = max(len(line) for line in lines)
    size = min(TITLE_FONT_PT, width_pt / (CHARACTER_WIDTH_EM * longest))
    return figure.suptitle('\n'.join(lines), fontsize=size)


def _new_figure(size_in):
    """A figure with constrained layout on an Agg canvas of its own (it measures text)."""
    figure = Figure(figsize=size_in, layout='constrained')
    FigureCanvasAgg(figure)
    return figure


def _save(figure, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=DPI)
    return path


def _freeze_layout(figure):
    """Lay the figure out once and keep it so: what is placed afterwards in pixels (labels)
    stays where it was checked."""
    figure.draw_without_rendering()
    figure.set_layout_engine('none')


# --------------------------------------------------------------------- axes and spikes
def _axis_top(values, typical_quantile=0.98):
    """``(top, clipped)`` of an axis from 0 for non-negative ``values``: the largest with a
    margin, or, when a spike dwarfs the rest (its peak beyond SPIKE_RATIO times the
    ``typical_quantile``: the 98th percentile of a series, a lower one of a few values, whose
    98th is their largest), SPIKE_HEADROOM times that quantile, ``clipped`` then True. None
    for no finite value."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if not values.size or values.max() <= 0:
        return None, False
    typical = float(np.quantile(values, typical_quantile))
    if typical > 0 and values.max() > SPIKE_RATIO * typical:
        return SPIKE_HEADROOM * typical, True
    return 1.05 * float(values.max()), False


def _mark_clipped(axes, curves, top, unit, bottom=None):
    """Mark where each of ``curves`` ((x, y, colour)) leaves the frame beyond ``top`` (or
    below ``bottom``): a triangle on the edge at each such value, and the largest of them
    written once, beside its triangle, in its curve's colour."""
    peak = None
    for x, y, colour in curves:
        x, y = np.asarray(x), np.asarray(y, dtype=np.float64)
        for edge, marker, beyond in ((top, '^', y > top),
                                     (bottom, 'v', y < bottom if bottom is not None else None)):
            if beyond is None or not beyond.any():
                continue
            axes.plot(x[beyond], np.full(beyond.sum(), edge), linestyle='', marker=marker,
                      markersize=5, color=colour, clip_on=False, zorder=5)
            index = np.flatnonzero(beyond)[np.argmax(np.abs(y[beyond]))]
            if peak is None or abs(y[index]) > abs(peak[1]):
                peak = (x[index], y[index], edge, colour)
    if peak is not None:
        x, value, edge, colour = peak
        axes.annotate(f'peak {value:.3g} {unit}'.rstrip(), (x, edge),
                      xytext=(4, -3 if edge == top else 3), textcoords='offset points',
                      va='top' if edge == top else 'bottom', fontsize=7, color=colour)


def _scaled_to_data(axes, curves, unit):
    """Scale ``axes`` from 0 to the curves' own data, clipping and marking a spike.
    ``curves``: (x, y, colour) of what the axes shows."""
    top, clipped = _axis_top(np.concatenate([np.asarray(y, dtype=np.float64)
                                             for _, y, _ in curves] or [np.zeros(0)]))
    if top is None:
        axes.set_ylim(bottom=0.0)
        return
    axes.set_ylim(0.0, top)
    if clipped:
        _mark_clipped(axes, curves, top, unit)


# ---------------------------------------------------------------------------- labels
def _marker_boxes(axes, points):
    """Display-space boxes that keep ``points`` (data coordinates, shape (n, 2)) free."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    pixels = axes.transData.transform(points[np.isfinite(points).all(axis=1)])
    return [Bbox.from_extents(x - MARKER_BOX_PX, y - MARKER_BOX_PX, x + MARKER_BOX_PX,
                              y + MARKER_BOX_PX) for x, y in pixels]


def _overlap(box, boxes):
    """Total area [px^2] that ``box`` shares with ``boxes``."""
    area = 0.0
    for other in boxes:
        width = min(box.x1, other.x1) - max(box.x0, other.x0)
        height = min(box.y1, other.y1) - max(box.y0, other.y0)
        if width > 0 and height > 0:
            area += width * height
    return area


def _label_box(anchor_px, offset_pt, size_px, dpi):
    """The display box of a label ``size_px`` (width, height) set ``offset_pt`` away from
    its point at ``anchor_px``, aligned away from the point (as :func:`_place_labels` sets
    it)."""
    x = anchor_px[0] + offset_pt[0] * dpi / 72.0
    y = anchor_px[1] + offset_pt[1] * dpi / 72.0
    width, height = size_px
    x0 = x if offset_pt[0] > 0.5 else x - width if offset_pt[0] < -0.5 else x - width / 2
    y0 = y if offset_pt[1] > 0.5 else y - height if offset_pt[1] < -0.5 else y - height / 2
    return Bbox.from_bounds(x0, y0, width, height)


def _place_labels(axes, points, texts, keep_free=(), colour='dimgray'):
    """Label each of ``points`` (data coordinates) with its text, each where it overlaps no
    label placed before it, no point and no box of ``keep_free`` and stays in the axes,
    nearest first; a label that must go beyond the first ring gets a leader line. Call
    once the layout is frozen.

    Returns
    -------
    list of matplotlib.text.Annotation
    """
    figure = axes.figure
    renderer = figure.canvas.get_renderer()
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    taken = _marker_boxes(axes, points) + list(keep_free)
    frame = axes.get_window_extent(renderer)
    placed = []
    for point, anchor, text in zip(points, axes.transData.transform(points), texts):
        probe = axes.text(0, 0, text, fontsize=LABEL_FONT_PT)
        size = probe.get_window_extent(renderer).size
        probe.remove()
        best = None
        for ring, radius in enumerate(LABEL_RINGS_PT):
            for angle in LABEL_ANGLES:
                offset = (radius * np.cos(angle), radius * np.sin(angle))
                box = _label_box(anchor, offset, size, figure.dpi)
                inside = (frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0
                          and box.y1 <= frame.y1)
                cost = _overlap(box, taken) + (0.0 if inside else 1e9)
                if best is None or cost < best[0]:
                    best = (cost, ring, offset, box)
                if cost == 0.0:
                    break
            if best[0] == 0.0:
                break
        _, ring, offset, box = best
        taken.append(box)
        placed.append(axes.annotate(
            text, point, xytext=offset, textcoords='offset points', fontsize=LABEL_FONT_PT,
            color=colour, zorder=6,
            ha='left' if offset[0] > 0.5 else 'right' if offset[0] < -0.5 else 'center',
            va='bottom' if offset[1] > 0.5 else 'top' if offset[1] < -0.5 else 'center',
            arrowprops=None if ring == 0 else dict(arrowstyle='-', color=colour, linewidth=0.5,
                                                   shrinkA=0, shrinkB=2)))
    return placed


# ------------------------------------------------------------------------------- map
def _covariance_ellipse(mean, covariance, colour):
    """The ``ELLIPSE_SIGMAS`` ellipse of a 2x2 covariance [m^2] around ``mean`` [m]."""
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    width, height = 2.0 * ELLIPSE_SIGMAS * np.sqrt(np.clip(eigenvalues[::-1], 0.0, None))
    angle_deg = np.degrees(np.arctan2(eigenvectors[1, 1], eigenvectors[0, 1]))
    return Ellipse(mean, width, height, angle=angle_deg, fill=False, edgecolor=colour,
                   linewidth=0.8, alpha=0.8)


def panel_grid(count):
    """(rows, columns) of ``count`` panels in one grid beside the field: one column for up
    to two, two for up to six, three beyond."""
    columns = 1 if count <= 2 else 2 if count <= 6 else 3
    return -(-max(count, 1) // columns), columns


def _draw_path(axes, xy, colour, **style):
    """A path with its start (o), its end (square) and arrowheads along it."""
    xy = np.asarray(xy, dtype=np.float64)[:, :2]
    if not xy.size:
        return
    filled = style.pop('filled', True)
    axes.plot(*xy.T, color=colour, **style)
    face = colour if filled else 'white'
    axes.plot(*xy[0], marker='o', markersize=7, color=colour, markerfacecolor=face, zorder=5,
              linestyle='')
    axes.plot(*xy[-1], marker='s', markersize=6, color=colour, markerfacecolor=face, zorder=5,
              linestyle='')
    lengths = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    if lengths[-1] <= 0:
        return
    for share in np.arange(1, DIRECTION_ARROWS + 1) / (DIRECTION_ARROWS + 1):
        index = min(int(np.searchsorted(lengths, share * lengths[-1])), len(xy) - 2)
        axes.annotate('', xy=xy[index + 1], xytext=xy[index],
                      arrowprops=dict(arrowstyle='-|>', color=colour, linewidth=0,
                                      mutation_scale=11), zorder=4)


def map_figure(series, title=None):
    """The field and, per robot, its final landmark errors with their 2-sigma ellipses.

    Left: true landmarks (black x, numbered), each robot's final landmark estimates (+ in
    its colour), its true path (wide, pale; filled start and end markers) and estimated path
    (thin, dark; hollow markers), arrowheads in the direction of travel: the report's
    figures 1 and 3. At field scale the ellipses are a few pixels, so each robot also gets
    a panel of ``estimate - truth`` for every landmark it mapped, with the estimate's
    2-sigma ellipse around it: a landmark whose ellipse holds the origin (+, the truth) is
    consistent there. The panels are one grid, each scaled to its own ellipses.

    Parameters
    ----------
    series : fastslam_bringup.evaluation.RunSeries
    title : str, optional
        The run's name, the title's second line.

    Returns
    -------
    matplotlib.figure.Figure
    """
    figure = _new_figure(MAP_FIGURE_SIZE_IN)
    names = list(series.robots)
    rows, columns = panel_grid(len(names))
    grid = figure.add_gridspec(rows, 1 + columns, width_ratios=[2.4] + [1.0] * columns)
    axes = figure.add_subplot(grid[:, 0])
    colours = robot_colours(series.robots)
    axes.scatter(*series.landmark_positions.T, marker='x', s=50, color='black', zorder=3)
    estimated = []
    for name, robot in series.robots.items():
        colour = colours[name]
        _draw_path(axes, robot.true_path, colour, linewidth=4.0, alpha=0.3,
                   solid_capstyle='round')
        _draw_path(axes, robot.estimated_poses, colour, linewidth=1.0, filled=False)
        axes.scatter(*robot.final_landmark_means.T, marker='+', s=60, color=colour, zorder=4,
                     linewidths=1.2)
        estimated.append(robot.final_landmark_means)
    axes.set_aspect('equal', adjustable='datalim')
    axes.set_xlabel('x [m]')
    axes.set_ylabel('y [m]')
    axes.set_title('field (ellipses: panels on the right)', fontsize=9)
    axes.grid(alpha=0.3)
    handles = [Line2D([], [], color='black', marker='x', linestyle='', label='true landmark'),
               Line2D([], [], color='gray', marker='+', linestyle='', markersize=9,
                      label='estimated landmark'),
               Line2D([], [], color='gray', linewidth=4.0, alpha=0.3, label='true path'),
               Line2D([], [], color='gray', linewidth=1.0, label='estimated path'),
               Line2D([], [], color='gray', marker='o', linestyle='',
                      label='start (hollow: estimate)'),
               Line2D([], [], color='gray', marker='s', linestyle='', label='end'),
               Line2D([], [], color='gray', marker='>', linestyle='', markersize=5,
                      label='direction of travel')]
    handles += [Line2D([], [], color=colours[name], linewidth=3, label=name) for name in names]
    figure.legend(handles=handles, loc='outside lower center', fontsize=8,
                  ncols=min(len(handles), 6), frameon=False)
    panels = [figure.add_subplot(grid[index // columns, 1 + index % columns])
              for index in range(len(names))]
    panel_labels = _landmark_error_panels(series, panels, colours)
    _set_title(figure, 'True and estimated map', title)
    _freeze_layout(figure)
    path_ends = [robot.true_path[[0, -1], :2] for robot in series.robots.values()
                 if robot.true_path.size]
    _place_labels(axes, series.landmark_positions,
                  [str(i) for i in series.landmark_ids.tolist()],
                  keep_free=_marker_boxes(axes, np.concatenate(
                      [np.zeros((0, 2))] + estimated + path_ends)))
    for panel, (points, texts) in zip(panels, panel_labels):
        _equal_scale(panel)
        _place_labels(panel, points, texts, colour='black')
    return figure


def _equal_scale(axes):
    """Widen the shorter side's limits (both about 0) so that a metre is as long across as
    up in the laid-out ``axes``: ellipses keep their shape, the panel fills its cell."""
    width, height = axes.get_window_extent().size
    limit = axes.get_ylim()[1]
    if width >= height:
        axes.set_xlim(-limit * width / height, limit * width / height)
    else:
        axes.set_ylim(-limit * height / width, limit * height / width)


def plot_map(series, path, title=None):
    """:func:`map_figure` written to ``path``; returns the path."""
    return _save(map_figure(series, title), path)


def _landmark_error_panels(series, panels, colours):
    """Per robot: estimate - truth [m] of each mapped landmark with its 2-sigma ellipse,
    each panel scaled to its own ellipses (a few much larger ones clipped and named).

    Returns
    -------
    list of (numpy.ndarray, list of str)
        Per panel, the points and ids to label (the ellipses that miss the truth), for
        :func:`_place_labels` once the layout is frozen.
    """
    column = {landmark_id: index for index, landmark_id in
              enumerate(series.landmark_ids.tolist())}
    to_label = []
    for (name, robot), axes in zip(series.robots.items(), panels):
        colour = colours[name]
        extents, missing, ids = [], [], []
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
                missing.append((offset, str(landmark_id)))
            half_axis = ELLIPSE_SIGMAS * np.sqrt(np.clip(np.linalg.eigvalsh(covariance), 0,
                                                         None)).max()
            extents.append(np.abs(offset).max() + half_axis)
            ids.append(landmark_id)
            total += 1
            inside += holds
        limit, clipped = _axis_top(extents, typical_quantile=ELLIPSE_TYPICAL_QUANTILE)
        limit = limit or 0.1
        beyond = [str(i) for i, extent in zip(ids, extents) if extent > limit] if clipped else []
        axes.set_xlim(-limit, limit)
        axes.set_ylim(-limit, limit)
        axes.axhline(0.0, color='black', linewidth=0.5)
        axes.axvline(0.0, color='black', linewidth=0.5)
        axes.set_title(f'{name}: estimate - truth [m]\n{inside} of {total} '
                       f'{ELLIPSE_SIGMAS:g}-sigma ellipses hold (0, 0)'
                       + ('' if inside == total else ',\nthe others numbered')
                       + (f'; beyond the frame: {", ".join(beyond)}' if beyond else ''),
                       fontsize=7.5)
        axes.tick_params(labelsize=7)
        axes.grid(alpha=0.3)
        to_label.append((np.array([offset for offset, _ in missing]).reshape(-1, 2),
                         [text for _, text in missing]))
    return to_label


# -------------------------------------------------------------------------- pose error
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


def position_bound_m(robot):
    """The robot's own POSE_BOUND_SIGMAS bound on its position error [m] at each step:
    that many times sqrt(var x + var y), its claimed root-mean-square position error."""
    covariances = robot.pose_covariances
    return POSE_BOUND_SIGMAS * np.sqrt(np.clip(covariances[:, 0, 0] + covariances[:, 1, 1],
                                               0.0, None))


def heading_bound_deg(robot):
    """The robot's own POSE_BOUND_SIGMAS bound on its heading error [deg] at each step."""
    return np.degrees(POSE_BOUND_SIGMAS * np.sqrt(np.clip(robot.pose_covariances[:, 2, 2],
                                                          0.0, None)))


def _with_gaps(x, *ys, gap):
    """``x`` and ``ys`` with a NaN between samples more than ``gap`` apart in ``x``, so that
    a line does not bridge steps without a value."""
    x = np.asarray(x, dtype=np.float64)
    breaks = np.flatnonzero(np.diff(x) > gap) + 1
    return [np.insert(np.asarray(values, dtype=np.float64), breaks, np.nan)
            for values in (x, *ys)]


def pose_error_figure(series, title=None):
    """Per robot (a row each), its position error [m] and heading error [deg] against time
    [s] since the first step (step numbers on the top axis), each beside the robot's own
    2-sigma bound (dashed: 2 sqrt(var x + var y) for the position, +-2 sigma of the
    heading), each panel scaled to its own data, and a marker at the first common
    landmark. Steps without an evaluated pose leave a gap.

    Parameters
    ----------
    series : fastslam_bringup.evaluation.RunSeries
    title : str, optional
        The run's name, the title's second line.

    Returns
    -------
    matplotlib.figure.Figure
    """
    names = sorted(series.robots)
    height = max(FIGURE_SIZE_IN[1], POSE_ROW_HEIGHT_IN * len(names) + 1.6)
    figure = _new_figure((FIGURE_SIZE_IN[0], height))
    rows = figure.subplots(max(len(names), 1), 2, sharex=True, squeeze=False)
    colours = robot_colours(series.robots)
    t0, period, first = _time_axis(series)
    common = series.first_common_landmark_step
    for name, (position_axes, heading_axes) in zip(names, rows):
        robot, colour = series.robots[name], colours[name]
        seconds, errors, bound, degrees, heading_bound = _with_gaps(
            robot.stamps_s - t0, robot.position_error_m, position_bound_m(robot),
            np.degrees(robot.heading_error_rad), heading_bound_deg(robot), gap=3.0 * period)
        position_axes.plot(seconds, errors, color=colour, linewidth=1.0)
        position_axes.plot(seconds, bound, color=colour, linewidth=0.9, linestyle='--')
        _scaled_to_data(position_axes, [(seconds, errors, colour), (seconds, bound, colour)],
                        'm')
        heading_axes.plot(seconds, degrees, color=colour, linewidth=1.0)
        for sign in (1, -1):
            heading_axes.plot(seconds, sign * heading_bound, color=colour, linewidth=0.9,
                              linestyle='--')
        curves = [(seconds, degrees, colour), (seconds, heading_bound, colour)]
        top, clipped = _axis_top(np.abs(np.concatenate([y for _, y, _ in curves])))
        if top is not None:
            heading_axes.set_ylim(-top, top)
            if clipped:
                _mark_clipped(heading_axes, curves, top, 'deg', bottom=-top)
        heading_axes.axhline(0.0, color='black', linewidth=0.5)
        position_axes.set_ylabel(f'{name}\nposition error [m]', fontsize=8)
        heading_axes.set_ylabel('heading error [deg]', fontsize=8)
        for axes in (position_axes, heading_axes):
            if common is not None:
                axes.axvline((common - first) * period, color=FIRST_COMMON_COLOUR,
                             linestyle=':', linewidth=1.2)
            axes.tick_params(labelsize=7)
            axes.grid(alpha=0.3)
    for axes in rows[0]:
        steps_axis = axes.secondary_xaxis(
            'top', functions=(lambda t: first + t / period, lambda k: (k - first) * period))
        steps_axis.set_xlabel('step', fontsize=8)
        steps_axis.tick_params(labelsize=7)
    for axes in rows[-1]:
        axes.set_xlabel('time since the first step [s]', fontsize=8)
    handles = [Line2D([], [], color='gray', linewidth=1.0, label='error (the robot\'s colour)'),
               Line2D([], [], color='gray', linewidth=0.9, linestyle='--',
                      label=f'its own {POSE_BOUND_SIGMAS:g}-sigma bound')]
    if common is not None:
        handles.append(Line2D([], [], color=FIRST_COMMON_COLOUR, linestyle=':', linewidth=1.2,
                              label=f'first common landmark (step {common})'))
    figure.legend(handles=handles, loc='outside lower center', ncols=len(handles), fontsize=8,
                  frameon=False)
    _set_title(figure, 'Pose error beside each robot\'s own 2-sigma bound', title)
    return figure


def plot_pose_errors(series, path, title=None):
    """:func:`pose_error_figure` written to ``path``; returns the path."""
    return _save(pose_error_figure(series, title), path)


def alignment_figure(series, title=None):
    """Robots of unknown start: where the broker put each robot's frame and where it truly is
    (left, in the fleet frame: origin and x axis at the last aligned step, filled, with the
    2-sigma ellipse of its translation; the truth hollow), and against time the transform's
    rotation and translation errors beside their 2-sigma bounds (right). None when no robot
    but the fleet robot was ever aligned.

    Parameters
    ----------
    series : fastslam_bringup.evaluation.RunSeries
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure or None
    """
    aligned = {name: alignment for name, alignment in sorted(series.alignments.items())
               if not alignment.fleet and alignment.aligned.any()}
    if not aligned:
        return None
    figure = _new_figure(FIGURE_SIZE_IN)
    grid = figure.add_gridspec(2, 2, width_ratios=(1.0, 1.2))
    frames = figure.add_subplot(grid[:, 0])
    rotation_axes = figure.add_subplot(grid[0, 1])
    translation_axes = figure.add_subplot(grid[1, 1], sharex=rotation_axes)
    colours = robot_colours(series.robots)
    t0, period, _ = _time_axis(series)
    arrow_m = 0.1 * max(1.0, max(np.hypot(*alignment.true_transform[1:])
                                 for alignment in aligned.values()))  # the x axes drawn
    for name, alignment in aligned.items():
        colour = colours.get(name, 'black')
        true, mask = alignment.true_transform, alignment.aligned
        last = np.flatnonzero(mask)[-1]
        estimate, covariance = alignment.transforms[last], alignment.covariances[last]
        for transform, face in ((true, 'none'), (estimate, colour)):
            frames.plot(*transform[1:], marker='o', markersize=6, markerfacecolor=face,
                        markeredgecolor=colour, linestyle='none')
            frames.annotate('', xy=transform[1:] + arrow_m * np.array(
                [np.cos(transform[0]), np.sin(transform[0])]), xytext=transform[1:],
                arrowprops=dict(arrowstyle='->', color=colour, linewidth=1.0,
                                linestyle='-' if face != 'none' else '--'))
        frames.add_patch(_covariance_ellipse(estimate[1:], covariance[1:, 1:], colour))
        frames.annotate(name, estimate[1:], textcoords='offset points', xytext=(6, 6),
                        fontsize=LABEL_FONT_PT, color=colour)
        seconds = alignment.stamps_s[mask] - t0
        error = alignment.transforms[mask] - true
        rotation = np.degrees(np.arctan2(np.sin(error[:, 0]), np.cos(error[:, 0])))  # wrapped
        translation = np.hypot(error[:, 1], error[:, 2])
        variances = alignment.covariances[mask]
        rotation_bound = np.degrees(POSE_BOUND_SIGMAS * np.sqrt(np.clip(
            variances[:, 0, 0], 0.0, None)))
        translation_bound = POSE_BOUND_SIGMAS * np.sqrt(np.clip(
            variances[:, 1, 1] + variances[:, 2, 2], 0.0, None))
        seconds, rotation, rotation_bound, translation, translation_bound = _with_gaps(
            seconds, rotation, rotation_bound, translation, translation_bound,
            gap=3.0 * period)
        rotation_axes.plot(seconds, rotation, color=colour, linewidth=1.0)
        for sign in (1, -1):
            rotation_axes.plot(seconds, sign * rotation_bound, color=colour, linewidth=0.9,
                               linestyle='--')
        translation_axes.plot(seconds, translation, color=colour, linewidth=1.0)
        translation_axes.plot(seconds, translation_bound, color=colour, linewidth=0.9,
                              linestyle='--')
    fleet = [name for name, alignment in series.alignments.items() if alignment.fleet]
    frames.plot(0.0, 0.0, marker='+', markersize=10, color='black', linestyle='none')
    frames.annotate(f'fleet frame ({fleet[0]})' if fleet else 'fleet frame', (0.0, 0.0),
                    textcoords='offset points', xytext=(6, -10), fontsize=LABEL_FONT_PT)
    rotation_axes.axhline(0.0, color='black', linewidth=0.5)
    frames.set_aspect('equal', adjustable='datalim')
    frames.set_xlabel('x in the fleet frame [m]', fontsize=8)
    frames.set_ylabel('y in the fleet frame [m]', fontsize=8)
    rotation_axes.set_ylabel('rotation error [deg]', fontsize=8)
    translation_axes.set_ylabel('translation error [m]', fontsize=8)
    translation_axes.set_xlabel('time since the first step [s]', fontsize=8)
    for axes in (frames, rotation_axes, translation_axes):
        axes.tick_params(labelsize=7)
        axes.grid(alpha=0.3)
    handles = [Line2D([], [], color='gray', marker='o', linestyle='none',
                      label='frame as aligned (last step)'),
               Line2D([], [], color='gray', marker='o', markerfacecolor='none',
                      linestyle='none', label='frame as it truly is'),
               Line2D([], [], color='gray', linewidth=1.0, label='error'),
               Line2D([], [], color='gray', linewidth=0.9, linestyle='--',
                      label=f'its {POSE_BOUND_SIGMAS:g}-sigma bound')]
    figure.legend(handles=handles, loc='outside lower center', ncols=len(handles), fontsize=8,
                  frameon=False)
    _set_title(figure, 'Robot frames aligned by the broker, against the truth', title)
    return figure


def plot_alignment(series, path, title=None):
    """:func:`alignment_figure` written to ``path``; returns the path, or None (no figure)."""
    figure = alignment_figure(series, title)
    return None if figure is None else _save(figure, path)


# ------------------------------------------------------------------- curves and grids
def _draw_curves(axes, curves, bands=True):
    for index, curve in enumerate(curves):
        colour = curve.colour or f'C{index % 10}'
        axes.plot(curve.steps, curve.mean, color=colour, linestyle=curve.linestyle,
                  linewidth=curve.linewidth, label=curve.label)
        if bands and curve.std is not None:
            axes.fill_between(curve.steps, curve.mean - curve.std, curve.mean + curve.std,
                              color=colour, alpha=0.15, linewidth=0)


def _curve_data(curves, bands=True):
    """(steps, values, colour) of what a panel of ``curves`` shows (a band's top too)."""
    data = []
    for index, curve in enumerate(curves):
        colour = curve.colour or f'C{index % 10}'
        data.append((curve.steps, curve.mean, colour))
        if bands and curve.std is not None:
            data.append((curve.steps, curve.mean + curve.std, colour))
    return data


def _mark_steps(axes, markers):
    """Vertical dotted lines at ``markers``: (step, label) pairs."""
    for step, label in markers or ():
        axes.axvline(step, color=FIRST_COMMON_COLOUR, linestyle=':', linewidth=1.2, label=label)


def _marker_handles(markers):
    return [Line2D([], [], color=FIRST_COMMON_COLOUR, linestyle=':', linewidth=1.2, label=label)
            for _, label in markers or ()]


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
    figure = _new_figure(FIGURE_SIZE_IN)
    axes = figure.add_subplot()
    _draw_curves(axes, curves)
    _mark_steps(axes, markers)
    _scaled_to_data(axes, _curve_data(curves), ylabel.split('[')[-1].rstrip(']') or '')
    axes.set_xlabel('step')
    axes.set_ylabel(ylabel)
    axes.grid(alpha=0.3)
    figure.legend(handles=[*axes.get_lines()[:len(curves)], *_marker_handles(markers)],
                  loc='outside right upper', fontsize=8, frameon=False)
    _set_title(figure, title, note=note)
    return _save(figure, path)


def error_grid_figure(panels, title, ylabel='error [m]', empty_note='nothing to show',
                      legend_handles=None, markers=None, bands=True, note=None, grid=None):
    """Small multiples: one panel per entry of ``panels``, up to :data:`PANELS_PER_PAGE`,
    each scaled to its own curves (a spike clipped and marked).

    Parameters
    ----------
    panels : list of (str, list of ErrorCurve)
        Panel title and its curves.
    title, ylabel : str
        ``title``: the figure's subject and, after a newline, the run's name.
    empty_note : str, optional
        Shown instead when ``panels`` is empty.
    legend_handles : list of matplotlib artists, optional
        The figure's legend; default one entry per curve label, in label order.
    markers : list of (step, label), optional
        Steps marked by a vertical line in every panel.
    bands : bool
        Draw the curves' std bands.
    note : str, optional
        Under the title: what a reader must know to read the panels.
    grid : (int, int), optional
        (rows, columns); default as few rows of up to four as the panels need (two by two
        for four).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if len(panels) > PANELS_PER_PAGE:
        raise ValueError(f'{len(panels)} panels: at most {PANELS_PER_PAGE} fit a page')
    figure = _new_figure(FIGURE_SIZE_IN)
    subject, _, run = title.partition('\n')
    _set_title(figure, subject, run, note)
    if not panels:
        figure.text(0.5, 0.5, empty_note, ha='center', va='center')
        return figure
    if grid is None:
        columns = min(4, len(panels)) if len(panels) != 4 else 2
        grid = (-(-len(panels) // columns), columns)
    rows, columns = grid
    grid = figure.subplots(rows, columns, sharex=True, squeeze=False).ravel()
    unit = ylabel.split('[')[-1].rstrip(']') if '[' in ylabel else ''
    for axes, (panel_title, curves) in zip(grid, panels):
        _draw_curves(axes, curves, bands)
        _mark_steps(axes, markers)
        _scaled_to_data(axes, _curve_data(curves, bands), unit)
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
        for _, curves in panels:
            for index, curve in enumerate(curves):
                handle_by_label.setdefault(curve.label, Line2D(
                    [], [], color=curve.colour or f'C{index % 10}', linestyle=curve.linestyle,
                    linewidth=curve.linewidth, label=curve.label))
        legend_handles = [handle_by_label[label] for label in sorted(handle_by_label)]
    legend_handles = list(legend_handles) + _marker_handles(markers)
    if legend_handles:
        longest = max(len(handle.get_label()) for handle in legend_handles)
        per_row = max(1, min(len(legend_handles), 160 // (longest + 6), 6))
        figure.legend(handles=legend_handles, loc='outside lower center', ncols=per_row,
                      fontsize=8, frameon=False)
    return figure


def plot_error_grid(panels, path, title, **kwargs):
    """:func:`error_grid_figure` written to ``path``; returns the path."""
    return _save(error_grid_figure(panels, title, **kwargs), path)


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
    subject, newline, run = title.partition('\n')
    written = []
    for number, (page, page_path) in enumerate(zip(pages, paged_paths(path, len(pages))), 1):
        page_subject = subject if len(pages) == 1 else f'{subject} ({number}/{len(pages)})'
        written.append(plot_error_grid(page, page_path, page_subject + newline + run,
                                       grid=PAGE_GRID if len(pages) > 1 else None, **kwargs))
    return written


def plot_shared_landmark_errors(series, path, title=None):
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
        panels, path, 'Errors of landmarks observed by two or more robots'
        + (f'\n{title}' if title else ''),
        markers=[] if common is None else [(common, f'first common landmark (step {common})')],
        ylabel='landmark error [m]', empty_note='no landmark was observed by two or more robots')


def write_run_figures(series, figures_dir, title=None, progress=None):
    """Write map.png, pose_error.png, shared_landmark_errors*.png and, when robots of unknown
    start were aligned, alignment.png into ``figures_dir``.

    Parameters
    ----------
    series : fastslam_bringup.evaluation.RunSeries
    figures_dir : path-like
    title : str, optional
        The run's name, the second line of every figure's title.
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
    say('drawing map.png')
    written = [plot_map(series, figures_dir / 'map.png', title)]
    say('drawing pose_error.png')
    written.append(plot_pose_errors(series, figures_dir / 'pose_error.png', title))
    say('drawing shared_landmark_errors.png')
    written += plot_shared_landmark_errors(series, figures_dir / 'shared_landmark_errors.png',
                                           title)
    if any(not alignment.fleet for alignment in series.alignments.values()):
        say('drawing alignment.png')
        alignment = plot_alignment(series, figures_dir / 'alignment.png', title)
        written += [alignment] if alignment is not None else []
    return written
