#!/usr/bin/env python3
"""The properties of the shipped scenarios that docs/scenarios.md tabulates.

    source setup_env.bash && python tools/scenario_properties.py [--seeds 50]

For each scenario, with its own seed: the first step at which a landmark is observed by a
second robot, the landmarks covered and each robot's count; over seeds 0 .. N-1: the range
of each robot's first common sighting and the landmarks it shares (paper_two_robots), or
how many seeds share any landmark (two_robots_disjoint), and for more robots how many
landmarks each pair shares (fewest-most over the seeds: neighbours, whose loops cross into
each other's cells, share several; diagonal ones at most a corner's).
"""
import argparse
import itertools
import sys

from fastslam_sim.core.scenario import load_scenario, shipped_scenario_names, shipped_scenario_path
from fastslam_sim.core.world import simulate


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seeds', type=int, default=50, help='seeds 0 .. N-1 (default 50)')
    args = parser.parse_args()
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
