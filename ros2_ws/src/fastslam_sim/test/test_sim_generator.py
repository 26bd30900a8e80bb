"""Generated fields (core/generator.py): reproducible, valid, and shared by neighbours."""
import math

import numpy as np
import pytest
from fastslam_sim.core.generator import (FieldSpec, generate_scenario, grid_neighbours,
                                         scenario_yaml)
from fastslam_sim.core.scenario import load_scenario
from fastslam_sim.core.world import simulate


@pytest.mark.parametrize('robots,layout', [(1, 'uniform'), (3, 'clusters'), (6, 'uniform'),
                                           (16, 'clusters')])
def test_a_field_is_valid_and_reads_back_exactly_from_its_file(tmp_path, robots, layout):
    scenario = generate_scenario(FieldSpec('gen', robots, seed=robots, layout=layout))
    path = tmp_path / 'gen.yaml'
    path.write_text(scenario_yaml(scenario, 'a generated field\n\nof the test'))
    back = load_scenario(path)
    assert back.name == 'gen' and back.steps == scenario.steps
    assert path.read_text().startswith('# a generated field\n#\n# of the test\n')
    np.testing.assert_array_equal(back.landmark_ids, scenario.landmark_ids)
    np.testing.assert_array_equal(back.landmark_positions, scenario.landmark_positions)
    assert len(back.robots) == robots
    for mine, read in zip(scenario.robots, back.robots, strict=True):
        assert mine.name == read.name
        np.testing.assert_array_equal(mine.start_pose, read.start_pose)
        np.testing.assert_array_equal(mine.controls, read.controls)


def test_the_same_spec_gives_the_same_field_and_another_seed_another():
    first, again = (generate_scenario(FieldSpec('a', 4, seed=9)) for _ in range(2))
    other = generate_scenario(FieldSpec('a', 4, seed=10))
    np.testing.assert_array_equal(first.landmark_positions, again.landmark_positions)
    for a, b in zip(first.robots, again.robots):
        np.testing.assert_array_equal(a.controls, b.controls)
    assert first.landmark_positions.shape != other.landmark_positions.shape or not np.array_equal(
        first.landmark_positions, other.landmark_positions)


def test_landmarks_keep_their_spacing_and_density_and_the_field_grows_with_the_fleet():
    for robots in (4, 16, 64):
        spec = FieldSpec('f', robots, seed=2)
        scenario = generate_scenario(spec)
        field = scenario.field
        columns = math.ceil(math.sqrt(robots))
        assert field.x_max - field.x_min == columns * spec.cell_m
        area = (field.x_max - field.x_min) * (field.y_max - field.y_min)
        assert len(scenario.landmark_ids) == round(spec.landmark_density * area)
        positions = scenario.landmark_positions
        gaps = np.hypot(*(positions[:, None] - positions[None]).transpose(2, 0, 1))
        np.fill_diagonal(gaps, np.inf)
        assert gaps.min() >= spec.min_spacing_m - 1e-3  # (positions rounded to 1 mm)


@pytest.mark.parametrize('shape', ['circle', 'stadium', 'figure_eight'])
def test_every_loop_closes_stays_in_its_field_and_neighbours_share_landmarks(shape):
    scenario = generate_scenario(FieldSpec('loops', 4, seed=3, shapes=(shape,), steps=800))
    run = simulate(scenario, seed=0)
    field = scenario.field
    for robot in scenario.robots:
        poses = run.true_poses[robot.name]
        assert ((poses[:, 0] >= field.x_min) & (poses[:, 0] <= field.x_max)
                & (poses[:, 1] >= field.y_min) & (poses[:, 1] <= field.y_max)).all()
        # One lap of the commanded path returns to its start (noise-free odometry).
        turned = np.cumsum(robot.controls[:, 1])
        assert abs(turned[-1]) >= 2 * math.pi - 1e-6 or shape == 'figure_eight'
        assert len(run.observed_landmark_ids(robot.name)) >= 5
    shared = [len(set(run.observed_landmark_ids(a.name)) & set(run.observed_landmark_ids(b.name)))
              for a, b in ((scenario.robots[0], scenario.robots[1]),
                           (scenario.robots[0], scenario.robots[2]))]
    assert min(shared) >= 1


@pytest.mark.parametrize('field,value', [('robots', 0), ('layout', 'rings'), ('shapes', ()),
                                         ('shapes', ('spiral',)), ('speed_range_m', (0.2, 0.1)),
                                         ('cell_m', 4.0)])
def test_a_bad_spec_is_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        generate_scenario(FieldSpec(**{'name': 'bad', 'robots': 2, 'seed': 0, field: value}))


def test_grid_neighbours_are_the_cells_side_by_side():
    # 5 robots on a 3-wide grid: robot1 robot2 robot3 / robot4 robot5
    assert sorted(grid_neighbours(5)) == [('robot1', 'robot2'), ('robot1', 'robot4'),
                                          ('robot2', 'robot3'), ('robot2', 'robot5'),
                                          ('robot4', 'robot5')]
    assert grid_neighbours(1) == [] and len(grid_neighbours(64)) == 2 * 8 * 7
