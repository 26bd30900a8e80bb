"""The estimation of a synchronous run without DDS: every robot's core and the broker's.

    ros2 run fastslam_bringup offline_run --scenario paper_two_robots --seeds 1,2,3,4,5
    ros2 run fastslam_bringup offline_run --mrclam path/to/MRCLAM_Dataset7 --seeds 0
    ros2 run fastslam_bringup offline_run --algorithm report --fusion mean   # the report's

A synchronous run (``run_scenario``) is deterministic: in each step every robot predicts
through its odometry, updates with its observations and resamples, reports the landmarks
it observed to the broker, the broker fuses the step once every robot reported it, and
each robot applies the fused map before its next step. This module feeds the same inputs
in the same order to what the nodes wrap, each robot's
:class:`~fastslam_robot.core.robot_loop.RobotLoop` and the broker's core, with the nodes'
conversions, in one process: the same estimates, bit for bit, as a recorded run with the
same options (tested), evaluated by
:mod:`fastslam_bringup.evaluation`, in seconds instead of minutes. It serves experiments
over many seeds and configurations (docs/consistency.md) and the consistency tests. It is
not a node: nothing here is published.
"""
import argparse
import ast
import dataclasses
import itertools
import sys
import time

import numpy as np
from fastslam_robot import conversions as robot_conversions
from fastslam_robot.core import FastSlamConfig
from fastslam_robot.core.config import REPORT_ALGORITHM
from fastslam_robot.core.robot_loop import RobotLoop
from fastslam_sim import conversions as sim_conversions
from fastslam_sim.core.scenario import load_scenario, robot_filter_seed, shipped_scenario_path
from fastslam_sim.core.world import World
from landmark_broker.core.broker import BrokerConfig, LandmarkBroker
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from . import evaluation

START_TIME_S = 1.0  # the simulator's start_time_s default
SUMMARY_KEYS = ('pose_rmse_m', 'shared_landmark_rmse_m', 'landmark_rmse_m', 'pose_nees_mean',
                'pose_nees_within_95', 'landmark_nees_mean', 'landmark_nees_within_95')


@dataclasses.dataclass(frozen=True)
class RobotStep:
    """One robot's inputs of one step.

    Attributes
    ----------
    odometry : list of (float, tuple)
        Odometry samples (stamp [s], (x, y, th)) up to the step's end.
    stamp_s : float
        The observations' stamp [s].
    observations : fastslam_robot.core.Observations
    true_pose : tuple of float
        (x, y, th) at ``stamp_s``.
    """

    odometry: list
    stamp_s: float
    observations: object
    true_pose: tuple


def run_pipeline(robots, steps, true_map, strategy=BrokerConfig.strategy,
                 broker_options=None, tamper=None, unknown_starts=None, observe=None):
    """Run the cores over ``steps`` as a synchronous run would; return its RunSeries.

    Parameters
    ----------
    robots : dict of str to (FastSlamConfig, int, (float, tuple))
        Per robot: its filter configuration, filter seed and first odometry sample
        (stamp [s], pose), which sets its start, as in the node.
    steps : iterable of dict of str to RobotStep
        Each step's inputs per robot.
    true_map : (numpy.ndarray, numpy.ndarray)
        Landmark ids (L,) and positions (L, 2) [m].
    strategy : str
        The broker's, or ``'none'``: robots alone.
    broker_options : dict, optional
        Further BrokerConfig fields.
    tamper : dict of str to callable, optional
        For studies of a faulty robot: ``tamper[robot](estimates)`` gives the
        LandmarkEstimates that robot reports to the broker instead of its own.
    unknown_starts : dict of str to tuple, optional
        Robots whose start is unknown, each to its true start pose (x, y, th) in the world:
        such a robot starts at (0, 0, 0) in its own frame and reports in it; the broker
        aligns it (``BrokerConfig.unknown_start_robots``) and sends it the fused map in its
        frame once aligned; the evaluation moves its estimates into the world by its true
        start (``RunRecords.set_frame``); the series holds each alignment
        (``RunSeries.alignments``).
    observe : callable, optional
        ``observe(step, inputs, loops, broker)`` after each step's fused map was applied
        (``broker`` None for ``'none'``): for studies that follow the run.

    Returns
    -------
    evaluation.RunSeries
        With ``message_counts`` holding, per robot, the inputs its loop rejected by reason
        under ``/<robot>/rejected/<reason>`` (e.g. ``fused_estimates_inconsistent``: fused
        maps the robot refused).
    """
    names = list(robots)
    unknown_starts = unknown_starts or {}
    records = evaluation.RunRecords()
    loops = {}
    for name, (config, seed, (stamp, pose)) in robots.items():
        own_start = (0.0, 0.0, 0.0) if name in unknown_starts else None
        loops[name] = RobotLoop(config, np.random.default_rng(seed), name, own_start)
        loops[name].add_odometry(stamp, pose)
        if name in unknown_starts:
            records.set_frame(name, unknown_starts[name])
    alignment = {'unknown_start_robots': tuple(unknown_starts)} if unknown_starts else {}
    broker = (None if strategy == 'none' else LandmarkBroker(BrokerConfig(
        strategy=strategy, allowed_robots=tuple(names), **alignment,
        **(broker_options or {}))))
    for step, inputs in enumerate(steps):
        for name in names:
            loop, robot_step = loops[name], inputs[name]
            for stamp, pose in robot_step.odometry:
                loop.add_odometry(stamp, pose)
            loop.queue_observations(robot_step.stamp_s, step, robot_step.observations)
            outcome = loop.run_step()
            slam = loop.slam
            stamp_ns = round(robot_step.stamp_s * 1e9)
            records.add_truth(name, stamp_ns, robot_step.true_pose)
            records.add_estimate(name, stamp_ns, *slam.pose_estimate())
            estimates = slam.landmark_estimates()
            records.add_map(name, step, stamp_ns, estimates.ids, estimates.means,
                            estimates.covariances)
            records.add_observations(name, step, stamp_ns, robot_step.observations.ids)
            if broker is not None:
                observed = loop.reported_estimates(outcome)
                if tamper and name in tamper:
                    observed = tamper[name](observed)
                broker.receive(name, step, robot_step.stamp_s, robot_step.stamp_s, observed.ids,
                               observed.means, observed.covariances,
                               observed.observation_counts)
        if broker is not None:
            fused_map = broker.fuse(robot_step.stamp_s)
            for name, state in broker.alignment_states.items():  # as the broker publishes it
                records.add_alignment(broker.config.fleet_frame_robot, name, step, stamp_ns,
                                      *((state.transform, state.covariance)
                                        if state.status == 'aligned' else ()))
            for name in names:
                loops[name].apply_fused_map(step, [
                    (e.landmark_id, e.mean, e.covariance, e.observation_count, e.contributors)
                    for e in broker.fused_map_for(name, fused_map).values()])
        if observe is not None:
            observe(step, inputs, loops, broker)
    counts = {f'/{name}/rejected/{reason}': count for name in names
              for reason, count in sorted(loops[name].rejections.items())}
    if broker is not None:  # estimates held back and robots quarantined
        counts.update({f'/landmark_broker/{event}': count
                       for event, count in sorted(broker.consistency_counts.items())})
    return records.series(*true_map, counts)


def scenario_run(scenario, seed, particles=100, strategy=BrokerConfig.strategy,
                 parameters=None, overrides=None, told_noise=(1.0, 1.0), broker_options=None,
                 tamper=None, unknown_starts=(), observe=None, steps=None):
    """A synchronous simulated run of a shipped scenario, a scenario file or a Scenario.

    ``parameters``: FastSLAM node parameters beside those ``run_scenario`` gives (the
    scenario's noise, ``num_particles``, the seed); ``overrides``: FastSlamConfig fields;
    ``told_noise``: factors on the standard deviations of the motion and the observation
    noise the filters are told (1: the world's); ``unknown_starts``: names of the robots
    whose start is unknown besides those the scenario marks ``start_unknown``;
    ``broker_options``, ``tamper``, ``observe``: as :func:`run_pipeline`; ``steps``: the
    first steps only (``run_scenario --steps``), None every step.
    """
    scenario = as_scenario(scenario)
    robots, starts = {}, {}
    for index, spec in enumerate(scenario.robots):
        node_parameters = {**(parameters or {}), **told_noise_parameters(scenario, *told_noise),
                           'num_particles': particles}
        config = dataclasses.replace(FastSlamConfig.from_node_parameters(node_parameters),
                                     **(overrides or {})).validate()
        start = _odometry_sample(np.array(spec.start_pose, dtype=float), (0.0, 0.0),
                                 scenario.step_period_s)
        robots[spec.name] = (config, robot_filter_seed(seed, index), (START_TIME_S, start))
        starts[spec.name] = tuple(spec.start_pose.tolist())
    unknown = set(unknown_starts) | {spec.name for spec in scenario.robots if spec.start_unknown}
    if not unknown <= starts.keys():
        raise ValueError(f'unknown_starts names robots not in the scenario: '
                         f'{sorted(unknown - starts.keys())}')
    inputs = _scenario_steps(scenario, World(scenario, seed=seed))
    return run_pipeline(robots, itertools.islice(inputs, steps),
                        (scenario.landmark_ids, scenario.landmark_positions), strategy,
                        broker_options, tamper,
                        {name: starts[name] for name in starts if name in unknown}, observe)


def as_scenario(scenario):
    """A Scenario from a shipped scenario's name, a scenario file or a Scenario."""
    if isinstance(scenario, str):
        return load_scenario(scenario if scenario.endswith(('.yaml', '.yml'))
                             else shipped_scenario_path(scenario))
    return scenario


def told_noise_parameters(scenario, motion_factor=1.0, observation_factor=1.0):
    """The scenario's noise parameters with the standard deviations scaled: what a filter
    that does not know its noise is told."""
    noise = scenario.filter_noise_parameters()
    return {'motion_noise': [motion_factor ** 2 * v for v in noise['motion_noise']],
            'observation_noise': [observation_factor ** 2 * v
                                  for v in noise['observation_noise']]}


def _odometry_sample(pose, control, period):
    """The pose a robot reads from the simulator's odometry message of ``pose``."""
    message = sim_conversions.odometry_message(pose, control, period, Header(), '')
    return robot_conversions.odometry_sample(serialize_message(message))[2]


def _scenario_steps(scenario, world):
    for k in range(scenario.steps):
        t = START_TIME_S + (k + 1) * scenario.step_period_s
        inputs = {}
        for name, step in world.step().items():
            message = sim_conversions.observations_message(name, k, step.observed_ids,
                                                            step.observed_xy, Header())
            inputs[name] = RobotStep(
                [(t, _odometry_sample(step.odometry_pose, step.control, scenario.step_period_s))],
                t, robot_conversions.observations_from_message(message), tuple(step.true_pose))
        yield inputs


ALL_ROBOTS = 'all'  # mrclam_run's unknown_starts: every robot of the run


def mrclam_run(dataset_dir, seed=0, particles=100, strategy=BrokerConfig.strategy,
               config_path=None, robots=None, overrides=None, broker_options=None,
               unknown_starts=(), duration_s=None, observe=None):
    """A synchronous replay of an MRCLAM dataset as its import and ``--replay`` would run.

    The conversion and every robot's node parameters come from ``config_path`` (default:
    fastslam_mrclam's config/mrclam.yaml), as ``import_mrclam`` writes them;
    ``duration_s`` as its ``--duration-s``. ``unknown_starts``: names of robots not told
    their start (the first ground-truth pose, which the evaluation still uses), as
    :func:`run_pipeline`, or ``ALL_ROBOTS``.
    """
    from fastslam_mrclam import import_mrclam, mrclam_conversion, mrclam_files
    config_path = config_path or import_mrclam.default_config_path()
    config = import_mrclam.load_config(config_path)
    dataset = mrclam_files.load_dataset(dataset_dir, mrclam_files.parse_robot_selection(robots)
                                        if robots else None)
    conversion = mrclam_conversion.convert(dataset, import_mrclam.conversion_options(
        config, config_path, duration_s=duration_s))
    parameters = import_mrclam.robot_parameters(config, list(conversion.robots))
    setups = {}
    for index, (name, robot) in enumerate(conversion.robots.items()):
        node_parameters = {**parameters[name], 'num_particles': particles}
        filter_config = dataclasses.replace(FastSlamConfig.from_node_parameters(node_parameters),
                                            **(overrides or {})).validate()
        setups[name] = (filter_config, robot_filter_seed(seed, index),
                        (robot.odometry_ns[0] * 1e-9, tuple(robot.odometry_poses[0])))
    if unknown_starts == ALL_ROBOTS:
        unknown_starts = tuple(setups)
    if not set(unknown_starts) <= setups.keys():
        raise ValueError(f'unknown_starts names robots not in the run: '
                         f'{sorted(set(unknown_starts) - setups.keys())}')
    return run_pipeline(setups, _mrclam_steps(conversion),
                        (conversion.landmark_ids, conversion.landmark_positions), strategy,
                        broker_options, unknown_starts={
                            name: setups[name][2][1] for name in unknown_starts},
                        observe=observe)


def _mrclam_steps(conversion):
    from fastslam_mrclam import mrclam_geometry
    from fastslam_robot.core import Observations
    truth = {name: mrclam_geometry.interpolate_poses(conversion.step_ends_ns, robot.ground_truth_ns,
                                                     robot.ground_truth)
                      for name, robot in conversion.robots.items()}
    rows = {name: 1 for name in conversion.robots}  # the first sample set the start
    for k, end in enumerate(conversion.step_ends_ns.tolist()):
        inputs = {}
        for name, robot in conversion.robots.items():
            first = rows[name]
            rows[name] = int(np.searchsorted(robot.odometry_ns, end, side='right'))
            odometry = [(stamp * 1e-9, tuple(pose)) for stamp, pose in zip(
                robot.odometry_ns[first:rows[name]].tolist(),
                robot.odometry_poses[first:rows[name]])]
            ids, xy, covariances = robot.landmark_observations.entries(k)
            inputs[name] = RobotStep(odometry, end * 1e-9,
                                     Observations(ids=ids, xy=xy, covariances=covariances),
                                     tuple(truth[name][k]))
        yield inputs


def summary_rows(series):
    """Per robot, the summary values of SUMMARY_KEYS (NaN where undefined)."""
    summary = evaluation.summarize(series)
    return {name: [np.nan if robot[key] is None else robot[key] for key in SUMMARY_KEYS]
            for name, robot in summary['robots'].items()}


def _line(values):
    return ('pose_rmse_m={:.3f} shared_landmark_rmse_m={:.3f} landmark_rmse_m={:.3f} '
            'pose_nees_mean={:.2f} pose_nees_within_95={:.3f} landmark_nees_mean={:.2f} '
            'landmark_nees_within_95={:.3f}'.format(*values))


def _field_value(text):
    name, _, value = text.partition('=')
    if not value:
        raise argparse.ArgumentTypeError(f'expected field=value, got {text!r}')
    try:
        return name, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return name, value  # a bare word: a string


def main(argv=None):
    parser = argparse.ArgumentParser(prog='offline_run', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group()
    source.add_argument('--scenario', default='paper_two_robots',
                        help='shipped scenario name or file (default %(default)s)')
    source.add_argument('--mrclam', metavar='DATASET_DIR', help='replay an MRCLAM dataset')
    parser.add_argument('--seeds', default='1,2,3,4,5', help='run seeds (default %(default)s)')
    parser.add_argument('--particles', type=int, default=100)
    parser.add_argument('--fusion', default=BrokerConfig.strategy,
                        help='broker strategy, or none (default %(default)s)')
    parser.add_argument('--algorithm', choices=('default', 'report'), default='default',
                        help='report: the report\'s FastSLAM 1.0 (FastSlamConfig.as_in_report, '
                        'with the run\'s noise); pair it with --fusion mean')
    parser.add_argument('--set', type=_field_value, action='append', default=[],
                        metavar='FIELD=VALUE', help='override a FastSlamConfig field '
                        '(a Python literal, e.g. proposal=fastslam2 or ess_threshold=0.3)')
    parser.add_argument('--config', help='with --mrclam: the mrclam.yaml to convert and run '
                        'with (default: the package\'s)')
    parser.add_argument('--robots', help='with --mrclam: robots to run, e.g. 1,3 (default all)')
    parser.add_argument('--duration-s', type=float,
                        help='with --mrclam: the first this many seconds (as import_mrclam\'s)')
    parser.add_argument('--unknown-starts', action='store_true',
                        help='no robot knows its start: each maps in its own frame and the '
                        'broker aligns them (the evaluation knows the true starts)')
    parser.add_argument('--split-step', type=int, metavar='K',
                        help='also print the pose figures of steps < K and >= K (part=before, '
                        'part=after; the landmark figures stay those of the final map)')
    options = parser.parse_args(argv)
    if options.duration_s is not None and not options.mrclam:
        parser.error('--duration-s is for --mrclam')
    overrides = dict(REPORT_ALGORITHM if options.algorithm == 'report' else {},
                     **dict(options.set))
    parts = {'whole': (0, None)}
    if options.split_step is not None:
        parts.update(before=(0, options.split_step), after=(options.split_step, None))
    rows = {part: [] for part in parts}
    for seed in map(int, options.seeds.split(',')):
        started = time.perf_counter()
        if options.mrclam:
            series = mrclam_run(options.mrclam, seed, options.particles, options.fusion,
                                options.config, options.robots, overrides=overrides,
                                unknown_starts=ALL_ROBOTS if options.unknown_starts else (),
                                duration_s=options.duration_s)
        else:
            scenario = as_scenario(options.scenario)
            unknown = [robot.name for robot in scenario.robots] if options.unknown_starts else ()
            series = scenario_run(scenario, seed, options.particles, options.fusion,
                                  overrides=overrides, unknown_starts=unknown)
        for part, (first, end) in parts.items():
            label = '' if part == 'whole' else f' part={part}'
            for name, values in summary_rows(series.poses_between(first, end)).items():
                rows[part].append(values)
                print(f'offline seed={seed} robot={name}{label} {_line(values)}', flush=True)
        print(f'# seed {seed}: {time.perf_counter() - started:.1f} s', flush=True)
    for part, values in rows.items():
        label = '' if part == 'whole' else f' part={part}'
        print(f'offline mean{label} {_line(np.nanmean(np.array(values, dtype=float), axis=0))}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
