"""Figures a reader can trust at a glance, read back from the drawn matplotlib figures of a
synthetic run shaped like an MRCLAM one (five robots, landmarks in tight clusters, one robot
far less certain than the others, a 4 m spike in a landmark's error): every path's start,
end and direction marked, no label over another or over a marker, legends outside the data,
panels in one grid each scaled to its own data, a spike clipped and marked, titles that fit
unwrapped, and each robot's error beside its own 2-sigma bound."""
import dataclasses
import itertools

import numpy as np
import pytest
from matplotlib.text import Text

from fastslam_bringup import figures
from fastslam_bringup.evaluation import AlignmentSeries, RobotSeries, RunSeries

ROBOTS = [f'robot{index}' for index in range(1, 6)]
STEPS = 300
RUN_NAME = 'm7, mrclam_MRCLAM_Dataset7, fusion covariance_intersection, particles 100, seed 0'


def clustered_landmarks():
    """Fifteen landmarks in five tight clusters of three (as MRCLAM's poles stand)."""
    centres = [(-4.0, -4.0), (3.0, -4.0), (3.0, 4.0), (-3.0, 4.0), (1.5, 2.5)]
    offsets = [(0.0, 0.0), (0.25, 0.1), (-0.1, 0.3)]
    return np.array([(x + dx, y + dy) for x, y in centres for dx, dy in offsets])


def robot_series(index, positions, rng):
    angle = np.linspace(0, 2 * np.pi, STEPS) + index
    true = np.column_stack([3 * np.cos(angle), 2 * np.sin(angle), angle + np.pi / 2])
    scale = 5.0 if index == 4 else 1.0  # one robot far less certain than the others
    covariances = np.repeat(np.diag([0.01, 0.02, 0.001])[None] * scale, STEPS, axis=0)
    covariances *= np.linspace(1.0, 3.0, STEPS)[:, None, None]
    errors = np.full((STEPS, len(positions)), 0.1) + rng.uniform(0, 0.05, (STEPS, len(positions)))
    if index == 0:
        errors[150, 2] = 4.0  # the spike
    final_covariances = np.repeat(np.diag([0.02, 0.01])[None] * scale, len(positions), axis=0)
    if index == 0:
        final_covariances[7] = np.diag([4.0, 4.0])  # an ellipse far larger than the others
    return RobotSeries(
        true_path=true, steps=np.arange(STEPS), stamps_s=np.arange(STEPS) * 0.2,
        true_poses=true, estimated_poses=true + rng.normal(0, 0.05, true.shape),
        pose_covariances=covariances, map_steps=np.arange(STEPS),
        landmark_errors_m=errors, landmark_nees=np.ones_like(errors),
        final_landmark_ids=np.arange(1, len(positions) + 1),
        final_landmark_means=positions + rng.normal(0, 0.1 * scale, positions.shape),
        final_landmark_covariances=final_covariances,
        observed_landmark_ids=np.arange(1, len(positions) + 1),
        first_observed_steps=np.full(len(positions), index, dtype=np.int64))


@pytest.fixture(scope='module')
def series():
    rng = np.random.default_rng(3)
    positions = clustered_landmarks()
    return RunSeries(landmark_ids=np.arange(1, len(positions) + 1), landmark_positions=positions,
                     robots={name: robot_series(index, positions, rng)
                             for index, name in enumerate(ROBOTS)},
                     message_counts={}, bag_duration_s=60.0)


@pytest.fixture(scope='module')
def the_map(series):
    figure = figures.map_figure(series, RUN_NAME)
    figure.canvas.draw()
    return figure


def field_and_panels(figure):
    field, *panels = [axes for axes in figure.axes if axes.get_visible()]
    return field, panels


def boxes(artists):
    renderer = artists[0].figure.canvas.get_renderer()
    return [artist.get_window_extent(renderer) for artist in artists]


def text_boxes(labels):
    """The boxes of the labels' text alone (an annotation's own box holds its leader line)."""
    renderer = labels[0].figure.canvas.get_renderer()
    return [Text.get_window_extent(label, renderer) for label in labels]


def overlapping(first, second):
    return (min(first.x1, second.x1) > max(first.x0, second.x0)
            and min(first.y1, second.y1) > max(first.y0, second.y0))


def test_every_path_has_its_start_end_and_direction_marked(series, the_map):
    field, _ = field_and_panels(the_map)
    markers = [(line.get_marker(), tuple(np.ravel(line.get_xydata())[:2]))
               for line in field.get_lines() if line.get_marker() in ('o', 's')]
    for robot in series.robots.values():
        for path in (robot.true_path, robot.estimated_poses):
            assert ('o', tuple(path[0, :2])) in markers
            assert ('s', tuple(path[-1, :2])) in markers
    arrows = [text for text in field.texts if text.arrow_patch is not None
              and text.get_text() == '']
    assert len(arrows) == len(series.robots) * 2 * figures.DIRECTION_ARROWS


def test_no_label_lies_over_another_or_over_a_landmark(series, the_map):
    field, panels = field_and_panels(the_map)
    for axes in (field, *panels):
        labels = [text for text in axes.texts if text.get_text()]
        for first, second in itertools.combinations(text_boxes(labels) if labels else [], 2):
            assert not overlapping(first, second)
    ids = [text for text in field.texts if text.get_text()]
    assert sorted(text.get_text() for text in ids) == sorted(map(str, series.landmark_ids))
    points = field.transData.transform(series.landmark_positions)
    for box in text_boxes(ids):
        assert not any(box.contains(x, y) for x, y in points)


def test_the_legend_is_outside_the_data(the_map):
    (legend,) = the_map.legends
    (box,) = boxes([legend])
    for axes in the_map.axes:
        assert not overlapping(box, axes.get_window_extent()), axes.get_title()


def test_the_panels_are_one_grid_each_scaled_to_its_own_ellipses(the_map):
    """Five robots: three rows of two, the last cell empty; the uncertain robot's panel
    spans more than the others', and robot1's one huge ellipse is clipped and named."""
    _, panels = field_and_panels(the_map)
    assert len(panels) == 5
    corners = [axes.get_position() for axes in panels]
    assert len({round(box.x0, 3) for box in corners}) == 2
    assert len({round(box.y0, 3) for box in corners}) == 3
    spans = [min(np.ptp(axes.get_xlim()), np.ptp(axes.get_ylim())) for axes in panels]
    assert spans[4] > 1.5 * max(spans[1:4])
    assert 'beyond the frame: 8' in panels[0].get_title()
    assert spans[0] < 4.0  # the huge ellipse (2-sigma half-axis 4 m) does not set the scale
    for axes in panels:  # a metre is as long across as up
        width, height = axes.get_window_extent().size
        assert np.ptp(axes.get_xlim()) / width == pytest.approx(np.ptp(axes.get_ylim()) / height,
                                                               rel=1e-3)


def test_titles_fit_their_figure_without_wrapping(series, the_map):
    figure = figures.pose_error_figure(series, RUN_NAME)
    figure.canvas.draw()
    for drawn, subject in ((the_map, 'True and estimated map'),
                           (figure, "Pose error beside each robot's own 2-sigma bound")):
        title = drawn._suptitle
        assert title.get_text().split('\n') == [subject, RUN_NAME]
        (box,) = boxes([title])
        assert box.x0 >= 0 and box.x1 <= drawn.bbox.width


def test_each_robot_error_stands_beside_its_own_two_sigma_bound(series):
    figure = figures.pose_error_figure(series)
    rows = np.array(figure.axes[:2 * len(ROBOTS)]).reshape(len(ROBOTS), 2)
    for name, (position_axes, heading_axes) in zip(ROBOTS, rows):
        robot = series.robots[name]
        dashed = [line.get_ydata() for line in position_axes.get_lines()
                  if line.get_linestyle() == '--']
        covariances = robot.pose_covariances
        np.testing.assert_allclose(dashed, [2 * np.sqrt(covariances[:, 0, 0] +
                                                        covariances[:, 1, 1])])
        bound = np.degrees(2 * np.sqrt(covariances[:, 2, 2]))
        heading = [line.get_ydata() for line in heading_axes.get_lines()
                   if line.get_linestyle() == '--']
        np.testing.assert_allclose(heading, [bound, -bound])
        assert name in position_axes.get_ylabel()
    assert [text.get_text() for text in figure.legends[0].get_texts()][:2] == [
        "error (the robot's colour)", 'its own 2-sigma bound']


def test_a_spike_is_clipped_and_marked_and_the_legend_lists_robots_first(series):
    """Landmark 3's panel: robot1's 4 m spike leaves the frame, marked at the top with its
    peak; a panel without robot1 first does not put robot1 after the markers."""
    panels = [(f'landmark {column + 1}', [
        figures.ErrorCurve(name, robot.map_steps, robot.landmark_errors_m[:, column],
                           colour=f'C{index}')
        for index, (name, robot) in enumerate(series.robots.items())
        if column != 0 or name != 'robot1'])
        for column in range(3)]
    figure = figures.error_grid_figure(panels, f'Errors of landmarks\n{RUN_NAME}',
                                       ylabel='landmark error [m]',
                                       markers=[(40, 'first common landmark (step 40)')])
    figure.canvas.draw()
    spiked = figure.axes[2]
    top = spiked.get_ylim()[1]
    assert top < 1.0
    (marks,) = [line for line in spiked.get_lines() if line.get_marker() == '^']
    np.testing.assert_allclose(marks.get_xydata(), [[150, top]])
    assert [text.get_text() for text in spiked.texts] == ['peak 4 m']
    assert figure.axes[0].get_ylim()[1] == pytest.approx(1.05 * 0.15, rel=0.05)  # its own
    assert [text.get_text() for text in figure.legends[0].get_texts()] == [
        *ROBOTS, 'first common landmark (step 40)']


def alignment_series(true, aligned_from, rng, fleet=False):
    """An AlignmentSeries whose estimates scatter about ``true`` from step ``aligned_from``."""
    steps = np.arange(STEPS)
    aligned = steps >= aligned_from
    transforms = np.full((STEPS, 3), np.nan)
    transforms[aligned] = true + rng.normal(0, [0.01, 0.05, 0.05], (aligned.sum(), 3))
    covariances = np.full((STEPS, 3, 3), np.nan)
    covariances[aligned] = np.diag([1e-4, 4e-3, 4e-3])
    return AlignmentSeries(steps=steps, stamps_s=steps * 0.2, aligned=aligned,
                           transforms=transforms, covariances=covariances,
                           true_transform=np.array(true), fleet=np.array(fleet))


def test_the_alignment_figure_shows_each_frame_against_its_truth_and_its_errors(series):
    rng = np.random.default_rng(5)
    with_alignments = dataclasses.replace(series, alignments={
        'robot1': alignment_series((0.0, 0.0, 0.0), 0, rng, fleet=True),
        'robot2': alignment_series((0.5, 4.0, -2.0), 120, rng),
        'robot3': alignment_series((-1.0, -3.0, 5.0), STEPS, rng)})  # never aligned
    figure = figures.alignment_figure(with_alignments, RUN_NAME)
    frames, rotation, translation = figure.axes
    true, estimated = [line for line in frames.lines if line.get_marker() == 'o']
    assert true.get_markerfacecolor() == 'none'  # hollow: where the frame truly is
    np.testing.assert_allclose(true.get_xydata()[0], (4.0, -2.0))
    assert np.hypot(*(estimated.get_xydata()[0] - (4.0, -2.0))) < 0.5
    labels = [text.get_text() for text in frames.texts]
    assert 'robot2' in labels and 'robot3' not in labels and 'fleet frame (robot1)' in labels
    for axes in (rotation, translation):  # robot2's error, then its 2-sigma bound(s)
        error, *bounds = axes.lines[:-1] if axes is rotation else axes.lines
        times = error.get_xdata()
        assert times[0] == pytest.approx(120 * 0.2) and len(bounds) in (1, 2)
        assert np.nanmax(np.abs(error.get_ydata())) < np.nanmin(np.abs(bounds[0].get_ydata())) * 3
    assert figures.alignment_figure(dataclasses.replace(series, alignments={
        'robot1': alignment_series((0.0, 0.0, 0.0), 0, rng, fleet=True)})) is None
