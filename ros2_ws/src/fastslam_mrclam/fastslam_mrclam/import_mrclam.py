"""Import a UTIAS MRCLAM dataset folder as a bag of the system's inputs, ready to replay.

    import_mrclam MRCLAM_Dataset7 bags/mrclam7 [--step-period-s 0.2] [--robots 1,2,3]
                  [--duration-s 120] [--config mrclam.yaml] [--no-step-end-odometry]
                  [--overwrite]
    run_scenario --replay bags/mrclam7 --fusion none --particles 100 --out runs/mrclam7

Writes OUT_BAG, a rosbag2 MCAP bag (zstd chunks), with per robot robotN (RobotN_*.dat):

  /robotN/odom                    nav_msgs/Odometry: one per odometry row, pose integrated from
                                  the commands (report eqs. 1-3) from the true start pose
  /robotN/ground_truth            geometry_msgs/PoseStamped: one per ground-truth row (frame map)
  /robotN/landmark_observations   fastslam_msgs/LandmarkObservationArray: one per step, stamped
                                  at the step's end, measurements moved to the body frame there
  /robotN/robot_observations      the same type: sightings of other robots, one array per
                                  measurement time, landmark_id = the seen robot's subject
  /landmarks/ground_truth         fastslam_msgs/LandmarkEstimateArray: the surveyed map (once)
  /tf                             tf2_msgs/TFMessage: robotN/odom -> robotN/base_link of every
                                  odometry message, as a robot's driver publishes it

and OUT_BAG/run.yaml (scenario, robots, steps, step period, seed and the FastSLAM node
parameters of --config, which `run_scenario --replay` applies). Conventions: see
fastslam_mrclam.mrclam_conversion. By default every step end without an odometry row gets an
odometry sample (pose by the motion model of the row in progress): the bag player hands a
robot a step's inputs only up to the step's end stamp, and the robot processes observations
only once odometry reaches their stamp.

An existing OUT_BAG is refused before the dataset is read, unless --overwrite (it is then
replaced once the new bag is ready to be written). The import says what it does at least
every PROGRESS_PERIOD_S: reading, converting, the messages written.
"""
import argparse
import math
import shutil
import sys
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from fastslam_bag.bag_io import (LATCHED_QOS, VOLATILE_QOS, BagError, BagTopic, BagWriter,
                                 typestore_with_workspace_types)

from . import mrclam_conversion, mrclam_files

PACKAGE = 'fastslam_mrclam'
CONFIG_NAME = 'mrclam.yaml'
MAP_FRAME = 'map'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
TF_TOPIC, TF_TYPE = '/tf', 'tf2_msgs/msg/TFMessage'
TRUTH_TYPE = 'geometry_msgs/msg/PoseStamped'
OBSERVATIONS_TYPE = 'fastslam_msgs/msg/LandmarkObservationArray'
MAP_TYPE = 'fastslam_msgs/msg/LandmarkEstimateArray'
TRUE_MAP_TOPIC = '/landmarks/ground_truth'
NOISE_KEYS = ('range_std_m', 'range_std_per_m', 'bearing_std_rad')
PROGRESS_PERIOD_S = 3.0  # at most this long between two progress lines [s]


class ImportConfigError(Exception):
    """Bad command-line input or configuration; the message says what."""


def default_config_path() -> Path:
    """config/mrclam.yaml of the installed package, else of the source tree."""
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
        try:
            installed = Path(get_package_share_directory(PACKAGE), 'config', CONFIG_NAME)
            if installed.is_file():
                return installed
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parent.parent / 'config' / CONFIG_NAME


def load_config(path):
    """The mapping of an mrclam.yaml: ``measurement_noise``, ``import``, ``fastslam_node``.

    Raises
    ------
    ImportConfigError
        Missing file, not YAML, or a section or noise value missing or invalid.
    """
    path = Path(path)
    try:
        config = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ImportConfigError(f'{path}: no such configuration file') from None
    except (OSError, yaml.YAMLError) as err:
        raise ImportConfigError(f'{path}: cannot read: {err}') from None
    if not isinstance(config, dict):
        raise ImportConfigError(f'{path}: expected a mapping')
    for section in ('measurement_noise', 'fastslam_node'):
        if not isinstance(config.get(section), dict):
            raise ImportConfigError(f'{path}: section {section!r} (a mapping) is missing')
    noise = config['measurement_noise']
    for key in NOISE_KEYS:
        value = noise.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ImportConfigError(f'{path}: measurement_noise.{key} must be a number, got {value!r}')
    config.setdefault('import', {})
    return config


# --------------------------------------------------------------------------- messages
class MessageFactory:
    """Builds and CDR-serialises the bag's messages with a rosbags typestore."""

    def __init__(self, typestore):
        self.typestore = typestore
        types = typestore.types
        self.Time = types['builtin_interfaces/msg/Time']
        self.Header = types['std_msgs/msg/Header']
        self.Point = types['geometry_msgs/msg/Point']
        self.Quaternion = types['geometry_msgs/msg/Quaternion']
        self.Pose = types['geometry_msgs/msg/Pose']
        self.Vector3 = types['geometry_msgs/msg/Vector3']
        self.Twist = types['geometry_msgs/msg/Twist']
        self.PoseWithCovariance = types['geometry_msgs/msg/PoseWithCovariance']
        self.TwistWithCovariance = types['geometry_msgs/msg/TwistWithCovariance']
        self.Odometry = types[ODOMETRY_TYPE]
        self.PoseStamped = types[TRUTH_TYPE]
        self.Observation = types['fastslam_msgs/msg/LandmarkObservation']
        self.ObservationArray = types[OBSERVATIONS_TYPE]
        self.Estimate = types['fastslam_msgs/msg/LandmarkEstimate']
        self.EstimateArray = types[MAP_TYPE]
        self.TransformStamped = types['geometry_msgs/msg/TransformStamped']
        self.Transform = types['geometry_msgs/msg/Transform']
        self.TFMessage = types[TF_TYPE]
        self._zeros36 = np.zeros(36)

    def header(self, stamp_ns, frame_id):
        stamp_ns = int(stamp_ns)
        return self.Header(stamp=self.Time(sec=stamp_ns // mrclam_conversion.NS_PER_S,
                                           nanosec=stamp_ns % mrclam_conversion.NS_PER_S),
                           frame_id=frame_id)

    def pose(self, x, y, yaw):
        return self.Pose(position=self.Point(x=float(x), y=float(y), z=0.0),
                         orientation=self.Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw),
                                                     w=math.cos(0.5 * yaw)))

    def odometry(self, robot, stamp_ns, pose, velocity):
        msg = self.Odometry(
            header=self.header(stamp_ns, f'{robot}/odom'), child_frame_id=f'{robot}/base_link',
            pose=self.PoseWithCovariance(pose=self.pose(*pose), covariance=self._zeros36),
            twist=self.TwistWithCovariance(
                twist=self.Twist(linear=self.Vector3(x=float(velocity[0]), y=0.0, z=0.0),
                                 angular=self.Vector3(x=0.0, y=0.0, z=float(velocity[1]))),
                covariance=self._zeros36))
        return self.typestore.serialize_cdr(msg, ODOMETRY_TYPE)

    def odometry_transform(self, robot, stamp_ns, pose):
        """``robot/odom -> robot/base_link`` of an odometry pose, as a TFMessage."""
        x, y, yaw = pose
        transform = self.TransformStamped(
            header=self.header(stamp_ns, f'{robot}/odom'), child_frame_id=f'{robot}/base_link',
            transform=self.Transform(
                translation=self.Vector3(x=float(x), y=float(y), z=0.0),
                rotation=self.Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw),
                                         w=math.cos(0.5 * yaw))))
        return self.typestore.serialize_cdr(self.TFMessage(transforms=[transform]), TF_TYPE)

    def ground_truth(self, stamp_ns, pose):
        msg = self.PoseStamped(header=self.header(stamp_ns, MAP_FRAME), pose=self.pose(*pose))
        return self.typestore.serialize_cdr(msg, TRUTH_TYPE)

    def observations(self, robot, stamp_ns, step, ids, xy, covariances):
        msg = self.ObservationArray(
            header=self.header(stamp_ns, f'{robot}/base_link'), robot_id=robot, step=int(step),
            observations=[self.Observation(landmark_id=int(i), x=float(p[0]), y=float(p[1]),
                                           has_covariance=True,
                                           covariance=np.asarray(c, dtype=np.float64).ravel())
                          for i, p, c in zip(ids.tolist(), xy, covariances)])
        return self.typestore.serialize_cdr(msg, OBSERVATIONS_TYPE)

    def true_map(self, stamp_ns, ids, positions, covariances):
        msg = self.EstimateArray(
            header=self.header(stamp_ns, MAP_FRAME), source='ground_truth', step=0,
            landmarks=[self.Estimate(landmark_id=int(i), x=float(p[0]), y=float(p[1]),
                                     covariance=np.asarray(c, dtype=np.float64).ravel(),
                                     observation_count=0, contributing_robots=[])
                       for i, p, c in zip(ids.tolist(), positions, covariances)])
        return self.typestore.serialize_cdr(msg, MAP_TYPE)


def bag_topics(robots):
    topics = [BagTopic(TRUE_MAP_TOPIC, MAP_TYPE, (LATCHED_QOS,)),
              BagTopic(TF_TOPIC, TF_TYPE, (VOLATILE_QOS,))]
    for robot in robots:
        topics += [BagTopic(f'/{robot}/odom', ODOMETRY_TYPE, (VOLATILE_QOS,)),
                   BagTopic(f'/{robot}/ground_truth', TRUTH_TYPE, (VOLATILE_QOS,)),
                   BagTopic(f'/{robot}/landmark_observations', OBSERVATIONS_TYPE, (VOLATILE_QOS,)),
                   BagTopic(f'/{robot}/robot_observations', OBSERVATIONS_TYPE, (VOLATILE_QOS,))]
    return topics


def _message_sources(conversion, factory):
    """(topic, stamps (n,), serialise(i) -> bytes) of every topic, in a fixed order."""
    sources = [(TRUE_MAP_TOPIC, np.array([conversion.start_ns], dtype=np.int64),
                lambda i: factory.true_map(conversion.start_ns, conversion.landmark_ids,
                                           conversion.landmark_positions,
                                           conversion.landmark_covariances))]
    for name, robot in conversion.robots.items():
        def odometry(i, name=name, robot=robot):
            return factory.odometry(name, robot.odometry_ns[i], robot.odometry_poses[i],
                                    robot.odometry_velocities[i])

        def odometry_transform(i, name=name, robot=robot):
            return factory.odometry_transform(name, robot.odometry_ns[i], robot.odometry_poses[i])

        def truth(i, robot=robot):
            return factory.ground_truth(robot.ground_truth_ns[i], robot.ground_truth[i])

        def observations(i, name=name, sets=robot.landmark_observations):
            return factory.observations(name, sets.stamps_ns[i], sets.steps[i], *sets.entries(i))

        def sightings(i, name=name, sets=robot.robot_sightings):
            return factory.observations(name, sets.stamps_ns[i], sets.steps[i], *sets.entries(i))

        sources += [(f'/{name}/odom', robot.odometry_ns, odometry),
                    (TF_TOPIC, robot.odometry_ns, odometry_transform),
                    (f'/{name}/ground_truth', robot.ground_truth_ns, truth),
                    (f'/{name}/landmark_observations', robot.landmark_observations.stamps_ns,
                     observations),
                    (f'/{name}/robot_observations', robot.robot_sightings.stamps_ns, sightings)]
    return sources


def write_bag(conversion, out_bag, typestore=None, progress=None):
    """Write the conversion's messages to a new bag, in stamp order (log time = stamp);
    ``progress(written, total)`` every few thousand messages.

    Returns
    -------
    dict of str to int
        Messages per topic.

    Raises
    ------
    BagError
        ``out_bag`` exists or cannot be written, or a message type is unknown.
    """
    typestore = typestore or typestore_with_workspace_types()
    missing = [t for t in (OBSERVATIONS_TYPE, MAP_TYPE) if t not in typestore.fielddefs]
    if missing:
        raise BagError(out_bag, f'message types {", ".join(missing)} unknown: source the '
                                'workspace (fastslam_msgs) first')
    factory = MessageFactory(typestore)
    sources = _message_sources(conversion, factory)
    stamps = np.concatenate([stamps for _, stamps, _ in sources])
    source_of = np.concatenate([np.full(len(s), k, dtype=np.int64)
                                for k, (_, s, _) in enumerate(sources)])
    index = np.concatenate([np.arange(len(s), dtype=np.int64) for _, s, _ in sources])
    order = np.lexsort((index, source_of, stamps))
    with BagWriter(out_bag, bag_topics(conversion.robots), typestore=typestore) as writer:
        for written, (k, i, stamp) in enumerate(zip(source_of[order].tolist(),
                                                    index[order].tolist(),
                                                    stamps[order].tolist())):
            topic, _, serialise = sources[k]
            writer.write(topic, stamp, serialise(i))
            if progress is not None and written % 4096 == 0:
                progress(written, len(order))
        return writer.message_counts


# --------------------------------------------------------------------------- run.yaml
def robot_parameters(config, robots):
    """FastSLAM node parameters per robot: the config's ``fastslam_node`` for each robot."""
    def plain(value):  # a fresh copy per robot, so run.yaml has no YAML aliases
        if isinstance(value, list):
            return [float(x) for x in value]
        return float(value) if isinstance(value, float) else value
    return {robot: {key: plain(value) for key, value in config['fastslam_node'].items()}
            for robot in robots}


def run_record(conversion, config, config_path, dataset_dir):
    """The OUT_BAG/run.yaml mapping."""
    counts = {name: dict(robot.counts) for name, robot in conversion.robots.items()}
    unknown = {name: {str(k): v for k, v in sorted(robot.unknown_barcodes.items(), key=str)}
               for name, robot in conversion.robots.items()}
    options = conversion.options
    return {
        'scenario': f'mrclam_{conversion.dataset_name}',
        'robots': list(conversion.robots),
        'steps': conversion.steps,
        'step_period_s': conversion.step_period_ns / mrclam_conversion.NS_PER_S,
        'seed': 0,
        'robot_parameters': robot_parameters(config, conversion.robots),
        'mrclam_import': {
            'dataset': str(Path(dataset_dir).resolve()),
            'config': str(Path(config_path).resolve()),
            'start_time_s': conversion.start_ns / mrclam_conversion.NS_PER_S,
            'duration_s': conversion.duration_s,
            'range_std_m': options.range_std_m,
            'range_std_per_m': options.range_std_per_m,
            'bearing_std_rad': options.bearing_std_rad,
            'max_range_m': options.max_range_m,
            'step_end_odometry': options.step_end_odometry,
            'odometry_lag_s': options.odometry_lag_s,
            'turn_speed_scale': options.turn_speed_scale,
            'straight_speed_scale': options.straight_speed_scale,
            'turn_rate_scale': options.turn_rate_scale,
            'measurement_delay_s': options.measurement_delay_s,
            'counts': counts,
            'unknown_barcodes': unknown,
        },
    }


# -------------------------------------------------------------------------------- CLI
def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be a number > 0, got {text}')
    return value


def _robots(text):
    try:
        return mrclam_files.parse_robot_selection(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='import_mrclam', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('dataset_dir', help='MRCLAM dataset folder (e.g. MRCLAM_Dataset7)')
    parser.add_argument('out_bag', help='bag folder to create (must not exist)')
    parser.add_argument('--step-period-s', type=_positive_float, default=None,
                        help='step period [s] (default: the config\'s import.step_period_s, '
                             f'else {mrclam_conversion.DEFAULT_STEP_PERIOD_S})')
    parser.add_argument('--robots', type=_robots, default=None,
                        help='comma-separated robots, 1-5 or robot1-robot5 (default: all in '
                             'the folder)')
    parser.add_argument('--duration-s', type=_positive_float, default=None,
                        help='import only the first S seconds of the step grid')
    parser.add_argument('--config', default=None,
                        help=f'noise and node parameters (default: the package\'s {CONFIG_NAME})')
    parser.add_argument('--no-step-end-odometry', dest='step_end_odometry',
                        action='store_false',
                        help='write odometry rows only (no sample at step ends)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing OUT_BAG (make mrclam: OVERWRITE=1)')
    return parser.parse_args(argv)


def conversion_options(config, config_path, step_period_s=None, duration_s=None,
                       step_end_odometry=True):
    """The :class:`~fastslam_mrclam.mrclam_conversion.ConversionOptions` an mrclam.yaml asks for.

    Raises
    ------
    ImportConfigError
        A value of the file is invalid.
    """
    noise, settings = config['measurement_noise'], config['import']
    options = mrclam_conversion.ConversionOptions(
        step_period_s=step_period_s or float(settings.get(
            'step_period_s', mrclam_conversion.DEFAULT_STEP_PERIOD_S)),
        range_std_m=float(noise['range_std_m']),
        range_std_per_m=float(noise['range_std_per_m']),
        bearing_std_rad=float(noise['bearing_std_rad']),
        duration_s=duration_s,
        max_range_m=settings.get('max_range_m'),
        step_end_odometry=step_end_odometry,
        odometry_lag_s=float(settings.get('odometry_lag_s', 0.0)),
        turn_speed_scale=float(settings.get('turn_speed_scale', 1.0)),
        straight_speed_scale=float(settings.get('straight_speed_scale', 1.0)),
        turn_rate_scale=float(settings.get('turn_rate_scale', 1.0)),
        measurement_delay_s=float(settings.get('measurement_delay_s', 0.0)))
    try:
        return options.validate()
    except ValueError as err:
        raise ImportConfigError(f'{config_path}: {err}') from None


class Progress:
    """The import's progress lines: each stage as it starts, then at least every
    ``period_s`` (from a thread of its own) the stage again, with its count if it has one."""

    def __init__(self, say, period_s=PROGRESS_PERIOD_S):
        self.say, self.period_s = say, period_s
        self.started = time.monotonic()
        self.text, self.count = None, None
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True)
        self.thread.start()

    def stage(self, text):
        self.text, self.count = text, None
        self.say(text)

    def counted(self, done, total):
        self.count = f'{done} of {total} messages'

    def _beat(self):
        while not self.done.wait(self.period_s):
            if self.text is not None:
                self.say(f'{self.text}: {self.count + ", " if self.count else ""}'
                         f'{time.monotonic() - self.started:.0f} s')

    def close(self):
        self.done.set()
        self.thread.join()


def import_dataset(options, say=lambda text: None):
    """Run the import described by parsed ``options``; returns (conversion, counts).
    ``say(text)``: its progress (:class:`Progress`)."""
    config_path = Path(options.config) if options.config else default_config_path()
    config = load_config(config_path)
    chosen = conversion_options(config, config_path, options.step_period_s,
                                options.duration_s, options.step_end_odometry)
    out_bag = Path(options.out_bag)
    progress = Progress(say)
    try:
        progress.stage(f'reading {options.dataset_dir}')
        dataset = mrclam_files.load_dataset(options.dataset_dir, options.robots)
        progress.stage(f'converting to steps of {chosen.step_period_s:g} s')
        conversion = mrclam_conversion.convert(dataset, chosen)
        if options.overwrite and out_bag.exists():
            shutil.rmtree(out_bag)
        progress.stage(f'writing {out_bag}')
        counts = write_bag(conversion, out_bag, progress=progress.counted)
    finally:
        progress.close()
    record = run_record(conversion, config, config_path, options.dataset_dir)
    (out_bag / 'run.yaml').write_text(yaml.safe_dump(record, sort_keys=False))
    return conversion, counts


def report(conversion, counts, out_bag):
    """Human-readable summary lines of an import."""
    lines = [f'{out_bag}: {conversion.dataset_name}, {len(conversion.robots)} robot(s), '
             f'{conversion.steps} steps of {conversion.step_period_ns / 1e9:g} s '
             f'({conversion.duration_s:.1f} s from t = {conversion.start_ns / 1e9:.3f})']
    for name, robot in conversion.robots.items():
        c = robot.counts
        line = (f'  {name}: odom {counts[f"/{name}/odom"]} ({c["odometry_rows_written"]} rows '
                f'+ {c["step_end_odometry_samples"]} at step ends), ground truth '
                f'{counts[f"/{name}/ground_truth"]}, landmark measurements '
                f'{c["landmark_measurements"]}, robot sightings {c["robot_sightings"]}, '
                f'outside the steps {c["measurements_outside_steps"]}')
        if c['measurements_beyond_max_range']:
            line += f', beyond max range {c["measurements_beyond_max_range"]}'
        if robot.unknown_barcodes:
            listed = ', '.join(f'{k} x{v}' for k, v in sorted(robot.unknown_barcodes.items(),
                                                              key=str))
            line += f', unknown barcodes: {listed}'
        moved = c['odometry_stamps_moved']
        if moved:
            line += f', repeated odometry times moved 1 us: {moved}'
        unsorted = sum(v for k, v in c.items() if k.startswith('unsorted_'))
        if unsorted:
            line += f', out-of-order rows sorted: {unsorted}'
        lines.append(line)
    return lines


DATASET_MARKER = 'Landmark_Groundtruth.dat'  # every MRCLAM dataset folder holds it


def check_dataset_folder(path):
    """Raise ImportConfigError naming the dataset folders inside ``path`` when ``path`` is
    a folder of dataset folders rather than one (any other folder is left to the loader,
    which names the file it misses)."""
    path = Path(path)
    if not path.is_dir() or (path / DATASET_MARKER).is_file():
        return
    found = sorted(child for child in path.iterdir()
                   if child.is_dir() and (child / DATASET_MARKER).is_file())
    if found:
        raise ImportConfigError(
            f'{path} is not a dataset folder (no {DATASET_MARKER}) but holds '
            f'{len(found)}: {", ".join(child.name for child in found)}; import one, e.g. '
            f'make mrclam DATA={found[0]}')


def main(argv=None):
    options = parse_args(sys.argv[1:] if argv is None else argv)
    if Path(options.out_bag).exists() and not options.overwrite:
        print(f'import_mrclam: error: {options.out_bag} exists: choose another OUT_BAG (make '
              'mrclam OUT=...) or pass --overwrite (make mrclam OVERWRITE=1)', file=sys.stderr)
        return 1
    try:
        check_dataset_folder(options.dataset_dir)
        conversion, counts = import_dataset(
            options, say=lambda text: print(f'import_mrclam: {text}', flush=True))
    except (mrclam_files.MrclamError, BagError, ImportConfigError) as err:
        print(f'import_mrclam: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('import_mrclam: interrupted', file=sys.stderr)
        return 130
    print('\n'.join(report(conversion, counts, options.out_bag)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
