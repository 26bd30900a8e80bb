#!/usr/bin/env python3
"""Draw the shipped simulator scenarios into docs/scenarios/<name>.png.

Each picture shows the field, the labelled landmarks, every robot's true path for the
scenario's own seed, the start poses as arrows, and each robot's first observation of a
landmark another robot had already observed (a dashed line from the robot's true pose at
that step to the landmark). Needs numpy, pyyaml and matplotlib; no ROS.

Usage: python3 tools/plot_scenarios.py [--out DIR] [NAME ...]   (default: all scenarios)
"""

import argparse
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

REPO = Path(__file__).resolve().parents[1]
PACKAGE_ROOT = REPO / 'ros2_ws' / 'src' / 'fastslam_sim'
SCENARIO_DIR = PACKAGE_ROOT / 'scenarios'
sys.path.insert(0, str(PACKAGE_ROOT))

from fastslam_sim.core.scenario import load_scenario  # noqa: E402
from fastslam_sim.core.world import simulate  # noqa: E402

FIGURE_SIZE_IN = (9.0, 6.0)
DPI = 100  # 900 x 600 px


def plot_scenario(scenario, path):
    """Draw one scenario (simulated with its own seed) into the PNG file ``path``."""
    run = simulate(scenario)
    field = scenario.field
    span = max(field.x_max - field.x_min, field.y_max - field.y_min)
    many_landmarks = len(scenario.landmark_ids) > 40

    fig, ax = plt.subplots(figsize=FIGURE_SIZE_IN, dpi=DPI, layout='constrained')
    ax.add_patch(plt.Rectangle((field.x_min, field.y_min), field.x_max - field.x_min,
                               field.y_max - field.y_min, fill=False, color='0.4', lw=1.0))
    ax.scatter(*scenario.landmark_positions.T, marker='x', color='black', s=14 if
               many_landmarks else 24, lw=1.0, zorder=3, label='landmark (id)')
    for landmark_id, (x, y) in zip(scenario.landmark_ids, scenario.landmark_positions):
        ax.annotate(str(landmark_id), (x, y), xytext=(2, 2), textcoords='offset points',
                    fontsize=5 if many_landmarks else 7, color='0.25', zorder=3)

    colours = plt.get_cmap('tab10').colors
    arrow_m = 0.06 * span
    sightings = run.first_common_sightings()
    position_of = dict(zip(scenario.landmark_ids.tolist(), scenario.landmark_positions))
    for index, name in enumerate(run.robot_names):
        colour = colours[index % len(colours)]
        poses = run.true_poses[name]
        ax.plot(poses[:, 0], poses[:, 1], color=colour, lw=1.1, label=name, zorder=2)
        x, y, theta = poses[0]
        ax.annotate('', xy=(x + arrow_m * math.cos(theta), y + arrow_m * math.sin(theta)),
                    xytext=(x, y),
                    arrowprops=dict(arrowstyle='-|>', color=colour, lw=1.5), zorder=4)
        ax.plot(x, y, 'o', color=colour, ms=4, zorder=4)
        sighting = sightings[name]
        if sighting is not None:
            robot_xy = poses[sighting.step_index + 1, :2]
            landmark_xy = position_of[sighting.landmark_id]
            ax.plot(*zip(robot_xy, landmark_xy), '--', color=colour, lw=1.0, zorder=5)
            ax.plot(*robot_xy, 'D', color=colour, mec='black', ms=5, zorder=5)
            ax.plot(*landmark_xy, 'o', mfc='none', mec=colour, ms=10, mew=1.5, zorder=5)

    first = run.first_common_landmark_step()
    if first is None:
        common = 'robots never observe a common landmark'
    else:
        earliest = min((s for s in sightings.values() if s is not None),
                       key=lambda s: (s.step_index, run.robot_names.index(s.robot)))
        ax.plot([], [], 'kD', ms=5, mfc='white', label="robot's first common sighting")
        common = (f'first common landmark: step {first}, {earliest.robot} sees '
                  f'{earliest.landmark_id} (seen by {earliest.seen_by} at step '
                  f'{earliest.seen_at_step})')
    ax.set_title(f'{scenario.name}: {len(scenario.landmark_ids)} landmarks, '
                 f'{len(run.robot_names)} robot(s), {scenario.steps} steps, seed {run.seed}\n'
                 f'{common}', fontsize=9)
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal')
    margin = 0.03 * span
    ax.set_xlim(field.x_min - margin, field.x_max + margin)
    ax.set_ylim(field.y_min - margin, field.y_max + margin)
    ax.tick_params(labelsize=8)
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.savefig(path, dpi=DPI, pil_kwargs={'optimize': True})
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('names', nargs='*', help='scenario names (default: all)')
    parser.add_argument('--out', type=Path, default=REPO / 'docs' / 'scenarios',
                        help='output directory (default: docs/scenarios)')
    args = parser.parse_args(argv)
    names = args.names or sorted(path.stem for path in SCENARIO_DIR.glob('*.yaml'))
    args.out.mkdir(parents=True, exist_ok=True)
    for name in names:
        path = args.out / f'{name}.png'
        plot_scenario(load_scenario(SCENARIO_DIR / f'{name}.yaml'), path)
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
