#!/usr/bin/env python3
"""The properties of the shipped scenarios that docs/scenarios.md tabulates, and of
generated fleets.

    source setup_env.bash && python tools/scenario_properties.py [--seeds 50]
    python tools/scenario_properties.py --fleets 16,32,64 [--field-seeds 1-3] [--steps 150]

For each scenario, with its own seed: the first step at which a landmark is observed by a
second robot, the landmarks covered and each robot's count; over seeds 0 .. N-1: the range
of each robot's first common sighting and the landmarks it shares (paper_two_robots), or
how many seeds share any landmark (two_robots_disjoint), and for more robots how many
landmarks each pair shares (fewest-most over the seeds: neighbours, whose loops cross into
each other's cells, share several; diagonal ones at most a corner's).

``--fleets``: instead, fields of fastslam_sim.core.generator (``gen:robots=N,seed=S``, as
tools/consistency_study.py names them) for each field seed, simulated with it, over their
first ``--steps`` steps (default all): per fleet the landmarks covered, the neighbours'
pairs (cells side by side) that share a landmark and how many they share (fewest, median,
most), the first step a landmark is seen by two robots, and whether the robots are joined
into one fleet by such sharing (fusion then reaches every robot, neighbour by neighbour).
"""
import argparse
import itertools
import sys

import numpy as np
from fastslam_sim.core.generator import grid_neighbours
from fastslam_sim.core.scenario import load_scenario, shipped_scenario_names, shipped_scenario_path
from fastslam_sim.core.world import simulate

from consistency_study import parse_seeds, scenario_of  # noqa: E402 (tools/, beside this script)


def seen_within(run, name, steps):
    """The landmarks robot ``name`` observed in the run's first ``steps`` steps."""
    return {i for i, step in run.first_seen_steps(name).items() if steps is None or step < steps}


def fleet_line(robots, field_seed, steps):
    """One line of a generated fleet's sharing (module docstring)."""
    scenario = scenario_of(f'gen:robots={robots},seed={field_seed}')
    run = simulate(scenario)
    seen = {name: seen_within(run, name, steps) for name in run.robot_names}
    pairs = grid_neighbours(robots)
    shared = [len(seen[a] & seen[b]) for a, b in pairs]
    first = {}  # landmark -> [step first seen by each robot], for the first common sighting
    for name in run.robot_names:
        for landmark, step in run.first_seen_steps(name).items():
            if steps is None or step < steps:
                first.setdefault(landmark, []).append(step)
    common = [sorted(s)[1] for s in first.values() if len(s) > 1]
    # One fleet: every robot reached from robot1 through robots that share a landmark.
    links = {name: set() for name in run.robot_names}
    for a, b in itertools.combinations(run.robot_names, 2):
        if seen[a] & seen[b]:
            links[a].add(b)
            links[b].add(a)
    reached, frontier = {'robot1'}, ['robot1']
    while frontier:
        for other in links[frontier.pop()] - reached:
            reached.add(other)
            frontier.append(other)
    covered = len(set().union(*seen.values()))
    counts = (f'{min(shared)}-{int(np.median(shared))}-{max(shared)}' if shared else 'none')
    return (f'fleet robots={robots} field_seed={field_seed} steps={steps or scenario.steps} '
            f'landmarks={len(scenario.landmark_ids)} covered={covered} '
            f'neighbour_pairs={len(pairs)} '
            f'sharing={sum(n > 0 for n in shared)}/{len(pairs)} '
            f'shared_per_neighbour_pair={counts} '
            f'first_common_landmark_step={min(common) if common else None} '
            f'one_fleet={len(reached) == robots}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seeds', type=int, default=50, help='seeds 0 .. N-1 (default 50)')
    parser.add_argument('--fleets', help='generated fleets of these sizes instead, e.g. 16,32,64')
    parser.add_argument('--field-seeds', default='1', help='with --fleets: e.g. 1-3 (default 1)')
    parser.add_argument('--steps', type=int, help='with --fleets: the first N steps (default all)')
    args = parser.parse_args()
    if args.fleets:
        for robots in map(int, args.fleets.split(',')):
            for field_seed in parse_seeds(args.field_seeds):
                print(fleet_line(robots, field_seed, args.steps), flush=True)
        return 0
    for name in shipped_scenario_names():
        scenario = load_scenario(shipped_scenario_path(name))
        run = simulate(scenario)
        counts = ' '.join(f'{robot}={len(run.observed_landmark_ids(robot))}'
                          for robot in run.robot_names)
        print(f'{name} seed={scenario.seed} first_common_landmark_step='
              f'{run.first_common_landmark_step()} covered={len(run.covered_landmark_ids())}/'
              f'{len(scenario.landmark_ids)} landmarks_seen {counts}', flush=True)
        runs = [simulate(scenario, seed=seed) for seed in range(args.seeds)]
        if len(scenario.robots) < 2:
            continue
        steps = [sighting.step_index for r in runs for sighting in r.first_common_sightings().values()
                 if sighting is not None]
        shared = [set(r.observed_landmark_ids(a).tolist()) & set(r.observed_landmark_ids(b).tolist())
                  for r in runs for a, b in itertools.combinations(r.robot_names, 2)]
        sharing = sum(r.first_common_landmark_step() is not None for r in runs)
        line = f'{name} over {args.seeds} seeds: seeds with a common landmark={sharing}'
        if steps:
            line += f' first common sighting per robot: steps {min(steps)}-{max(steps)}'
        if len(scenario.robots) == 2:
            ever = sorted(set().union(*shared))
            line += f' shared ids: {ever[0]}-{ever[-1]}' if ever else ''
        else:
            pairs = list(itertools.combinations(scenario.robot_names, 2))
            per_pair = {pair: [len(s) for s in shared[index::len(pairs)]]
                        for index, pair in enumerate(pairs)}
            line += ' shared per pair: ' + ' '.join(
                f'{a}&{b}={min(n)}-{max(n)}' for (a, b), n in per_pair.items() if max(n) > 0)
        line += ' all covered in every seed: ' + str(all(
            len(r.covered_landmark_ids()) == len(scenario.landmark_ids) for r in runs))
        print(line, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
