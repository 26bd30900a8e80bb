"""Scenarios made from a seed: fields of any size, fleets of any count.

:func:`generate_scenario` lays ``robots`` robots out on a grid of square cells, one per
cell, each driving a closed loop (a circle, a stadium or a figure eight, either way round,
at its own speed) about its cell's centre, large enough to reach within sight of its
neighbours' loops, so neighbouring robots share landmarks and the field grows with the
fleet. Landmarks are scattered over the field with a minimum spacing, uniformly or in
clusters with empty ground between them. Everything comes from one seed, so a field is
reproducible from its arguments; :func:`scenario_yaml` writes it as a scenario file that
:func:`fastslam_sim.core.scenario.load_scenario` reads back exactly.
"""
import dataclasses
import math

import numpy as np
import yaml
from fastslam_util.rules import wrap_angle

from .scenario import DEFAULT_FOV_DEG, DEFAULT_MAX_RANGE_M, Field, RobotSpec, Scenario

PATH_SHAPES = ('circle', 'stadium', 'figure_eight')
LAYOUTS = ('uniform', 'clusters')
# The shipped scenarios' noise: std 1 cm and 0.18 deg per step, 10 cm per axis.
DEFAULT_MOTION_R = ((1.0e-4, 0.0), (0.0, 1.0e-5))
DEFAULT_OBSERVATION_Q = ((0.01, 0.0), (0.0, 0.01))


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """What :func:`generate_scenario` makes.

    Attributes
    ----------
    name : str
    robots : int
        Robots, one per cell of a ``ceil(sqrt(robots))``-wide grid.
    seed : int
        Of the layout, the paths and the default run seed.
    steps : int
    cell_m : float
        [m] side of a robot's square cell.
    landmark_density : float
        Landmarks per m^2 of field.
    min_spacing_m : float
        [m] least distance between two landmarks.
    layout : {'uniform', 'clusters'}
        Landmarks scattered evenly, or in clusters of about 2 m radius.
    shapes : tuple of str
        Path shapes the robots draw from (:data:`PATH_SHAPES`).
    speed_range_m : (float, float)
        [m] per step, each robot's speed drawn uniformly from it.
    motion_noise, observation_noise : 2x2 nested tuples
        R per step, Q [m^2] (the world's; the filters are told the same by default).
    """

    name: str
    robots: int
    seed: int
    steps: int = 500
    cell_m: float = 10.0
    landmark_density: float = 0.12
    min_spacing_m: float = 1.0
    layout: str = 'uniform'
    shapes: tuple = PATH_SHAPES
    speed_range_m: tuple = (0.07, 0.13)
    motion_noise: tuple = DEFAULT_MOTION_R
    observation_noise: tuple = DEFAULT_OBSERVATION_Q

    def validate(self):
        if not (isinstance(self.robots, int) and self.robots >= 1):
            raise ValueError(f'robots must be an integer >= 1, got {self.robots!r}')
        if self.layout not in LAYOUTS:
            raise ValueError(f'layout must be one of {LAYOUTS}, got {self.layout!r}')
        unknown = set(self.shapes) - set(PATH_SHAPES)
        if not self.shapes or unknown:
            raise ValueError(f'shapes must be some of {PATH_SHAPES}, got {self.shapes!r}')
        low, high = self.speed_range_m
        if not 0.0 < low <= high:
            raise ValueError(f'speed_range_m must be 0 < low <= high, got {self.speed_range_m}')
        if self.cell_m < 6.0:
            raise ValueError(f'cell_m must be >= 6 m (a loop of radius 2 m and margins), '
                             f'got {self.cell_m}')
        return self


def generate_scenario(spec):
    """The scenario of a :class:`FieldSpec` (module docstring); deterministic in it."""
    spec.validate()
    rng = np.random.default_rng(spec.seed)
    columns = math.ceil(math.sqrt(spec.robots))
    rows = math.ceil(spec.robots / columns)
    half_width, half_height = 0.5 * columns * spec.cell_m, 0.5 * rows * spec.cell_m
    field = Field(-half_width, half_width, -half_height, half_height)
    ids, positions = _landmarks(rng, field, spec)
    robots = []
    for index in range(spec.robots):
        row, column = divmod(index, columns)
        centre = (field.x_min + (column + 0.5) * spec.cell_m + rng.uniform(-0.5, 0.5),
                  field.y_min + (row + 0.5) * spec.cell_m + rng.uniform(-0.5, 0.5))
        shape = spec.shapes[int(rng.integers(len(spec.shapes)))]
        speed = float(rng.uniform(*spec.speed_range_m))
        start, controls = _loop(rng, shape, centre, spec.cell_m, speed, spec.steps)
        robots.append(RobotSpec(name=f'robot{index + 1}', start_pose=start, controls=controls))
    description = (
        f'Generated (fastslam_sim.core.generator, seed {spec.seed}): {spec.robots} robot(s) on '
        f'a {columns * spec.cell_m:g} m x {rows * spec.cell_m:g} m field, one per '
        f'{spec.cell_m:g} m cell, each on a loop ({", ".join(spec.shapes)}) about its '
        f'cell\'s centre at {spec.speed_range_m[0]:g}-{spec.speed_range_m[1]:g} m per step; '
        f'{len(ids)} landmarks, {spec.layout}, at least {spec.min_spacing_m:g} m apart.')
    return Scenario(
        name=spec.name, description=description, field=field, landmark_ids=ids,
        landmark_positions=positions, robots=tuple(robots),
        motion_noise=np.array(spec.motion_noise), observation_noise=np.array(spec.observation_noise),
        max_range_m=DEFAULT_MAX_RANGE_M, fov_rad=math.radians(DEFAULT_FOV_DEG),
        steps=spec.steps, step_period_s=0.1, seed=spec.seed)


def grid_neighbours(robots):
    """Pairs of robot names whose cells touch along a side in :func:`generate_scenario`'s
    grid of ``robots`` cells (robot ``i + 1`` in row ``i // columns``): the robots whose
    loops reach into each other's sight."""
    columns = math.ceil(math.sqrt(robots))
    pairs = []
    for index in range(robots):
        row, column = divmod(index, columns)
        if column + 1 < columns and index + 1 < robots:
            pairs.append((f'robot{index + 1}', f'robot{index + 2}'))
        if index + columns < robots:
            pairs.append((f'robot{index + 1}', f'robot{index + columns + 1}'))
    return pairs


def _landmarks(rng, field, spec):
    """Landmark ids (from 1) and positions: rejection sampling with the minimum spacing."""
    area = (field.x_max - field.x_min) * (field.y_max - field.y_min)
    wanted = max(1, round(spec.landmark_density * area))
    margin = 0.5
    low = np.array([field.x_min + margin, field.y_min + margin])
    high = np.array([field.x_max - margin, field.y_max - margin])
    if spec.layout == 'clusters':
        clusters = max(1, round(wanted / 8))
        centres = rng.uniform(low, high, size=(clusters, 2))

        def candidate():
            point = centres[rng.integers(clusters)] + rng.normal(0.0, 1.5, 2)
            return np.clip(point, low, high)
    else:
        def candidate():
            return rng.uniform(low, high)
    # A grid of buckets of the spacing's size finds the near neighbours of a candidate.
    buckets, points = {}, []
    spacing = spec.min_spacing_m
    for _ in range(200 * wanted):
        if len(points) == wanted:
            break
        point = candidate()
        key = tuple(np.floor(point / spacing).astype(int))
        near = [points[i] for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                for i in buckets.get((key[0] + dx, key[1] + dy), ())]
        if all(math.dist(point, other) >= spacing for other in near):
            buckets.setdefault(key, []).append(len(points))
            points.append(point)
    positions = np.round(np.array(points), 3)
    return np.arange(1, len(points) + 1), positions


def _loop(rng, shape, centre, cell_m, speed, steps):
    """Start pose and ``steps`` controls of a closed loop of ``shape`` about ``centre``."""
    reach = 0.5 * cell_m - 1.0  # the loop's half extent: within sight of the neighbours'
    clockwise = bool(rng.integers(2))
    sign = -1.0 if clockwise else 1.0
    if shape == 'circle':
        radius = rng.uniform(0.7, 1.0) * reach
        pattern = [(2.0 * math.pi * radius, sign / radius)]
        offset = (0.0, -sign * radius)  # heading along x, the centre to its turning side
    elif shape == 'stadium':
        radius = rng.uniform(0.35, 0.5) * reach
        straight = 2.0 * (reach - radius)
        pattern = [(straight, 0.0), (math.pi * radius, sign / radius),
                   (straight, 0.0), (math.pi * radius, sign / radius)]
        offset = (-0.5 * straight, -sign * radius)
    else:  # figure_eight: two circles touching at the centre, turning opposite ways
        radius = rng.uniform(0.45, 0.5) * reach
        pattern = [(2.0 * math.pi * radius, sign / radius),
                   (2.0 * math.pi * radius, -sign / radius)]
        offset = (0.0, 0.0)
    heading = float(rng.uniform(-math.pi, math.pi))  # the whole loop turned about its centre
    c, s = math.cos(heading), math.sin(heading)
    start = (centre[0] + c * offset[0] - s * offset[1],
             centre[1] + s * offset[0] + c * offset[1], wrap_angle(heading))
    controls = []
    while len(controls) < steps:
        for length, curvature in pattern:
            count = max(1, round(length / speed))
            controls.extend([(length / count, curvature * length / count)] * count)
    # Start somewhere along the loop: the same path, entered at another point.
    phase = int(rng.integers(len(controls) - steps + 1))
    x, y, th = start
    for d, dth in controls[:phase]:
        x, y, th = x + d * math.cos(th), y + d * math.sin(th), wrap_angle(th + dth)
    # As a scenario file states a start (heading in degrees), so that it reads back exactly.
    heading = wrap_angle(math.radians(round(math.degrees(th), 6)))
    return (round(x, 6), round(y, 6), heading), np.array(controls[phase:phase + steps])


def scenario_yaml(scenario, header=''):
    """A scenario as the text of a scenario file, ``header`` as its first comment lines.

    Controls are written as segments of constant control (``dth`` in radians per step),
    positions as given, headings in degrees to 1e-6 (exact for generated scenarios, whose
    headings are whole micro-degrees).
    """
    def segments(controls):
        runs = []
        for d, dth in controls.tolist():
            if runs and runs[-1]['d'] == d and runs[-1]['dth'] == dth:
                runs[-1]['steps'] += 1
            else:
                runs.append({'steps': 1, 'd': d, 'dth': dth})
        return runs

    data = {
        'name': scenario.name,
        'description': scenario.description,
        'seed': scenario.seed,
        'steps': scenario.steps,
        'step_period_s': scenario.step_period_s,
        'field': dict(zip(('x_min', 'x_max', 'y_min', 'y_max'), map(float, scenario.field))),
        'sensor': {'max_range_m': scenario.max_range_m,
                   'fov_deg': math.degrees(scenario.fov_rad)},
        'noise': {'motion_R': scenario.motion_noise.tolist(),
                  'observation_Q': scenario.observation_noise.tolist()},
        'landmarks': [{'id': int(i), 'x': float(x), 'y': float(y)}
                      for i, (x, y) in zip(scenario.landmark_ids, scenario.landmark_positions)],
        'robots': [{'name': robot.name,
                    'start_pose': {'x': float(robot.start_pose[0]), 'y': float(robot.start_pose[1]),
                                   'theta_deg': round(math.degrees(robot.start_pose[2]), 6)},
                    'controls': {'segments': segments(robot.controls)}}
                   for robot in scenario.robots],
    }
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    comments = ''.join(f'# {line}\n' if line else '#\n' for line in header.splitlines())
    return comments + text
