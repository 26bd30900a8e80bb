"""A separate process that publishes malformed inputs into a running run (a test helper).

    python input_fuzzer.py --bag CLEAN_RUN --robot robot1 --per-topic 2000 --by-step 400 \
        --gate /fuzz_gate/robot1/status --ready-file FILE --run-over-file FILE

Publishes ``--per-topic`` garbage messages on each input of the run's nodes: the robot's
odom and landmark_observations, the fused map topic (every robot's), the broker's
estimates topic, and the feeder's status input. It follows the robot's status and spreads
the messages over the steps up to ``--by-step``, each topic from the step its subscribers
are matched (the feeder, last to start, is found last), so they are interleaved with the
valid ones. ``--bag`` is a recorded run of the same inputs: it gives each step's stamp and
the robot's odometry pose.

The run cannot outpace this process: the feeder reads the robot's status from it, on the
topic ``--gate`` names (the feeder's ``/<robot>/status`` remapped there), and this process
passes each of the robot's statuses on only once the garbage due by its step has been sent
and acknowledged by every subscriber (in batches of at most MAX_BATCH per topic). A
synchronous feeder publishes at most ``max_steps_ahead`` steps beyond the robot's last
status it has, so the whole run keeps to this process's pace, fast or slow, and every
message is sent by ``--by-step``. The feeder's garbage statuses go to the gate too: it is
the feeder's status input.

Each message is built against the last step k the robot reported (read again for every
message), and is invalid in one known way, so the fuzzer knows which reason its receiver
must count: malformed values (NaN, infinite, huge, negative or enormous ids, bad
covariances, very large arrays with one bad entry) where a whole message is rejected for
one bad entry (fused maps), a wrong frame or robot, or an order
the real source cannot produce: stamps or steps at or before what every receiver has
already taken (the robot: step k; the other robot: k - 2, which it finished before the
broker could fuse k - 1; the feeder: the robot's k - max_steps_ahead, which it had before
publishing k), or beyond anything the feeder can have published (step k + 1000; stamps
2.5 s, 25 steps, ahead). A message
whose only fault is its content carries such a fresh stamp and step, so that no order
check can reject it first. A well-formed message claiming to be the next step of a real
node is not sent: without authenticated transport (no DDS security in these wheels) no
node can tell it from the real one. Forged statuses carry ``particles = 0`` and forged
fused maps the source ``input_fuzzer``, so that this process and a test can tell them
from the real ones (the feeder and the robots do not read those fields).

``--ready-file`` is created once every input but the feeder's status has its subscribers
and the robot's status is matched: a run that holds its feeder until then gets garbage
from its first steps on (a replay without garbage runs a few hundred steps a second).
``--run-over-file`` is made by whoever runs the run, once it is over: the fuzzer stops
passing statuses on and sending then. Prints, at the end, one JSON object: the robot's
step at each batch sent, the statuses passed on, what this process saw of the run (for a
failed one) and, per topic, the messages sent per kind and the rejections expected per
reason. Exits 1 if it could not send them all, or not every subscriber acknowledged them.

A robot drops a bad entry of an observation set and uses the rest (one bad entry costs one
entry), so bad observation entries cannot come from this process: a set with valid entries
and a fresh step would be a step. They ride on the run's own sets instead:
:func:`write_dirty_inputs` copies a recorded run's inputs with bad entries added to one
robot's observation sets, for the replay to feed.
"""
import argparse
import collections
import json
import math
import re
import shutil
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
import rclpy.executors
from builtin_interfaces.msg import Time
from fastslam_msgs.msg import (LandmarkEstimate, LandmarkEstimateArray, LandmarkObservation,
                               LandmarkObservationArray, RobotStatus)
from fastslam_bag.bag_format import (LATCHED_QOS, VOLATILE_QOS, BagTopic,
                                     typestore_with_workspace_types)
from fastslam_bag.bag_reader import read_messages, read_raw_messages
from fastslam_bag.bag_writer import BagWriter
from fastslam_util.conversions import stamp_to_seconds
from fastslam_util.input_feeder import FEEDER_PARAMETERS
from fastslam_util.qos import reliable_keep_last
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

STREAM_QOS = reliable_keep_last(1000)
# Transient local as the broker's map (robots ask for it), but deep: a reliable writer
# of depth 1 overwrites samples its readers have not acknowledged yet.
FUSED_QOS = reliable_keep_last(1000, DurabilityPolicy.TRANSIENT_LOCAL)
ESTIMATES_TOPIC = '/fleet/landmark_estimates'
FUSED_TOPIC = '/fleet/fused_landmarks'
# Subscribers each garbage topic needs before sending: its node(s) and the recorder (the
# feeder's status input, the gate, has the feeder alone).
REQUIRED_SUBSCRIBERS = {'odom': 2, 'observations': 2, 'fused': 3, 'estimates': 2, 'status': 1}
DEFAULT_STEPS_AHEAD = next(default for name, default, _ in FEEDER_PARAMETERS
                           if name == 'max_steps_ahead')
NAN, INF = math.nan, math.inf
BAD_NUMBERS = (NAN, INF, -INF)
# Observation entry values a robot drops, with a valid rest: fields and the robot's reason.
BAD_OBSERVATIONS = {
    'non_finite': (dict(x=NAN), 'observation_non_finite'),
    'infinite': (dict(y=-INF), 'observation_non_finite'),
    'huge': (dict(x=1e300), 'observation_out_of_range'),
    'beyond_range': (dict(x=50.0), 'observation_out_of_range'),
    'id_negative': (dict(landmark_id=-1), 'landmark_id_negative'),
    'id_most_negative': (dict(landmark_id=-2**63), 'landmark_id_negative'),
    'id_enormous': (dict(landmark_id=2**40), 'landmark_id_out_of_range'),
    'id_largest': (dict(landmark_id=2**63 - 1), 'landmark_id_out_of_range'),
    'covariance_not_symmetric': (dict(has_covariance=True, covariance=[0.01, 0.005, 0.0, 0.01]),
                                 'covariance_not_symmetric'),
    'covariance_negative_definite': (
        dict(has_covariance=True, covariance=[-0.01, 0.0, 0.0, -0.01]),
        'covariance_not_positive_definite'),
    'covariance_indefinite': (dict(has_covariance=True, covariance=[0.01, 0.02, 0.02, 0.01]),
                              'covariance_not_positive_definite'),
    'covariance_non_finite': (dict(has_covariance=True, covariance=[NAN, 0.0, 0.0, 0.01]),
                              'covariance_non_finite'),
    'covariance_huge': (dict(has_covariance=True, covariance=[1e300, 0.0, 0.0, 1e300]),
                        'covariance_out_of_range'),
}
# Fused map entries a robot rejects: fields and its reason (the robot adds 'fused_').
BAD_ENTRIES = {
    'non_finite': (dict(x=NAN), 'estimate_non_finite'),
    'infinite': (dict(y=INF), 'estimate_non_finite'),
    'huge': (dict(x=1e300), 'estimate_out_of_range'),
    'far': (dict(y=-2e9), 'estimate_out_of_range'),
    'id_negative': (dict(landmark_id=-5), 'landmark_id_negative'),
    'id_enormous': (dict(landmark_id=2**40), 'landmark_id_out_of_range'),
    'covariance_not_symmetric': (dict(covariance=[0.01, 0.004, 0.0, 0.01]),
                                 'covariance_not_symmetric'),
    'covariance_negative_definite': (dict(covariance=[-0.01, 0.0, 0.0, -0.02]),
                                     'covariance_not_positive_definite'),
    'covariance_indefinite': (dict(covariance=[0.01, 0.05, 0.05, 0.01]),
                              'covariance_not_positive_definite'),
    'covariance_non_finite': (dict(covariance=[0.01, 0.0, 0.0, NAN]), 'covariance_non_finite'),
    'covariance_huge': (dict(covariance=[1e13, 0.0, 0.0, 1e13]), 'covariance_out_of_range'),
}
LARGE_ARRAY = 1000  # entries of a very large array (one in LARGE_EVERY messages)
LARGE_EVERY = 50
LARGE_DIRTY_EVERY = 10  # of the observation sets given bad entries (write_dirty_inputs)
# Messages per topic in one burst, at most: within the receivers' transport buffers (one
# larger is partly resent up to a heartbeat period later). A step's due messages go out
# in bursts, each acknowledged before the next.
MAX_BATCH = 40
ACK_TIMEOUT_S = 60.0  # for a burst to be acknowledged; the run waits meanwhile
# Past the robot's last step: later than anything a receiver holds (the feeder is at most
# max_steps_ahead steps ahead of the robot), yet within the robots' max_stamp_lead_s (5 s)
# of their clock, so that a stamp that is only fresh trips no order check.
FRESH_LEAD_S = 2.5
STEP_LEAD = 1000  # steps past the robot's last one: beyond anything published
# First robot step to send at: by then the robots' simulated clocks surely run (a robot
# checks no stamp against a clock that has not started, and may miss the first ones).
FIRST_STEP = 5
# Odometry jumps from the robot's pose at step k, beyond the robots' bounds (0.5 m, 0.5 rad
# in the test) from its pose at any step until the stamp is no longer fresh (0.1 m and
# 0.07 rad a step at most): late, such a message is rejected for its stamp instead.
JUMP_M = (5.0, 100.0)
TURN_RAD = (2.8, 3.1)
UINT64_MAX = 2**64 - 1
REPORT_PAUSE_S = 2.0  # a pause of the robot's reports worth logging (the test steps at 10 Hz)


def stamp(seconds):
    """A ``builtin_interfaces/Time`` (seconds may be huge or negative: int32 sec, clamped)."""
    sec = math.floor(seconds)
    return Time(sec=max(-2**31, min(sec, 2**31 - 1)),
                nanosec=min(int((seconds - sec) * 1e9), 999_999_999))


def recorded_steps(bag, robot):
    """``[(stamp [s], odometry pose (x, y, th))]`` of a robot, indexed by step, from a run."""
    def seconds(header):
        return stamp_to_seconds(header.stamp)
    poses, stamps = {}, {}
    for topic, _, _, m in read_messages(bag, [f'/{robot}/odom',
                                              f'/{robot}/landmark_observations']):
        if topic.endswith('/odom'):
            q = m.pose.pose.orientation
            poses[seconds(m.header)] = (m.pose.pose.position.x, m.pose.pose.position.y,
                                        2.0 * math.atan2(q.z, q.w))
        else:
            stamps[m.step] = seconds(m.header)
    return [(stamps[step], poses[stamps[step]]) for step in range(len(stamps))]


class InputFuzzer:
    """Builds and publishes garbage for one robot's run, step by step."""

    def __init__(self, node, robot, steps, steps_ahead, seed, gate):
        self.robot, self.steps, self.steps_ahead = robot, steps, steps_ahead
        self.step_stamps = [t for t, _ in steps]
        self.rng = np.random.default_rng(seed)
        self.reported = None  # last step the robot reported (set while spinning)
        self.statuses_taken = 0  # the robot's statuses received
        self.held = collections.deque()  # the robot's statuses not yet passed on, in order
        self.held_lock = threading.Lock()
        self.passed_on = []  # steps of the statuses passed on to the feeder
        self.new_report = threading.Event()
        self.step = None  # the step k a message is built against: the last reported one
        self.sent = {topic: collections.Counter() for topic in REQUIRED_SUBSCRIBERS}
        self.expected = {topic: collections.Counter() for topic in REQUIRED_SUBSCRIBERS}
        self.publishers = {
            'odom': node.create_publisher(Odometry, f'/{robot}/odom', STREAM_QOS),
            'observations': node.create_publisher(
                LandmarkObservationArray, f'/{robot}/landmark_observations', STREAM_QOS),
            'fused': node.create_publisher(LandmarkEstimateArray, FUSED_TOPIC, FUSED_QOS),
            'estimates': node.create_publisher(LandmarkEstimateArray, ESTIMATES_TOPIC,
                                               STREAM_QOS),
            'status': node.create_publisher(RobotStatus, gate, STREAM_QOS)}
        self.builders = {'odom': self.odometry, 'observations': self.observations,
                         'fused': self.fused, 'estimates': self.estimates,
                         'status': self.status}
        self.large_entries = self.entries(LARGE_ARRAY)
        self.large_sent = 0  # very large fused maps sent: their bad entries take turns
        self.robot_status = node.create_subscription(RobotStatus, f'/{robot}/status',
                                                     self.on_status, STREAM_QOS)

    def on_status(self, msg):
        self.statuses_taken += 1
        with self.held_lock:
            self.held.append(msg)
        if self.reported is None or msg.step > self.reported:
            self.reported = msg.step
            self.new_report.set()

    def robot_matched(self):
        return self.robot_status.get_publisher_count() >= 1

    def pass_on(self, up_to=None):
        """Pass the robot's held statuses of steps up to ``up_to`` (all: None) on to the
        feeder, in order, once it is matched (a status sent before would be lost)."""
        if not self.matched('status'):
            return
        with self.held_lock:
            while self.held and (up_to is None or self.held[0].step <= up_to):
                msg = self.held.popleft()
                self.publishers['status'].publish(msg)
                self.passed_on.append(msg.step)

    def done(self, per_topic):
        return all(sum(counts.values()) >= per_topic for counts in self.sent.values())

    def matched(self, topic):
        return self.publishers[topic].get_subscription_count() >= REQUIRED_SUBSCRIBERS[topic]

    def choice(self, options):
        return options[int(self.rng.integers(len(options)))]

    def large(self):
        return self.rng.integers(LARGE_EVERY) == 0

    def publish(self, topic, count):
        for _ in range(count):
            self.step = self.reported  # the latest: it moves on while the batch is built
            kind, reason, message = self.builders[topic]()
            self.publishers[topic].publish(message)
            self.sent[topic][kind] += 1
            self.expected[topic][reason] += 1

    def all_acknowledged(self, timeout_s, topics=None):
        deadline = time.monotonic() + timeout_s
        return all(self.publishers[topic].wait_for_all_acked(
            Duration(seconds=max(deadline - time.monotonic(), 0.0)))
            for topic in (topics or self.publishers))

    # ---------------------------------------------------------------- builders
    # Each returns (kind, the reason its receiver must count, message).
    def odometry(self):
        t, (x, y, th) = self.steps[self.step]
        fresh = t + FRESH_LEAD_S
        child = f'{self.robot}/base_link'
        quaternion = None
        kind, reason = self.choice([
            ('non_finite', 'odometry_non_finite'), ('huge', 'odometry_jump'),
            ('jump', 'odometry_jump'), ('sideways_jump', 'odometry_jump'),
            ('turn', 'odometry_jump'), ('stamp_back', 'odometry_stamp_not_increasing'),
            ('stamp_future', 'odometry_stamp_in_future'),
            ('wrong_frame', 'odometry_wrong_frame'),
            ('orientation', 'odometry_orientation_invalid')])
        if kind == 'non_finite':
            x, y = self.choice([(self.choice(BAD_NUMBERS), y), (x, self.choice(BAD_NUMBERS))])
        elif kind == 'huge':
            x = self.choice([1e300, -1.7e308, 1e9])
        elif kind in ('jump', 'sideways_jump'):
            distance = float(self.rng.uniform(*JUMP_M))
            angle = th + math.pi / 2 if kind == 'sideways_jump' else self.rng.uniform(-3.14, 3.14)
            x, y = x + distance * math.cos(angle), y + distance * math.sin(angle)
        elif kind == 'turn':
            th += self.choice([-1.0, 1.0]) * float(self.rng.uniform(*TURN_RAD))
        elif kind == 'stamp_back':  # the robot's last sample again, or an older one
            fresh, (x, y, th) = self.steps[self.step - int(min(self.rng.integers(0, 6),
                                                                self.step))]
        elif kind == 'stamp_future':
            fresh = t + self.choice([1e3, 1e6, 1e12])
        elif kind == 'wrong_frame':
            child = self.choice(['', 'base_link', 'robot2/base_link', f'{self.robot}/odom'])
        else:
            quaternion = self.choice([(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 2.0, 0.0),
                                      (0.5, 0.5, 0.5, 0.9), (0.0, 0.0, 1e200, 1e200),
                                      (0.0, 0.0, NAN, 1.0)])
        msg = Odometry(header=Header(stamp=stamp(fresh), frame_id=f'{self.robot}/odom'),
                       child_frame_id=child)
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        q = msg.pose.pose.orientation
        q.x, q.y, q.z, q.w = quaternion or (0.0, 0.0, math.sin(th / 2), math.cos(th / 2))
        return kind, reason, msg

    def plausible_observations(self, count):
        return [LandmarkObservation(landmark_id=int(i), x=float(self.rng.uniform(0.2, 3.5)),
                                    y=float(self.rng.uniform(-2.0, 2.0)))
                for i in self.rng.integers(0, 40, count)]

    def observations(self):
        t = self.step_stamps[self.step]
        header = Header(stamp=stamp(t + FRESH_LEAD_S), frame_id=f'{self.robot}/base_link')
        msg = LandmarkObservationArray(header=header, robot_id=self.robot,
                                       step=self.step + STEP_LEAD)
        kind = self.choice(['wrong_robot', 'wrong_frame', 'stamp_back', 'step_repeated',
                            'stamp_future'])
        msg.observations = self.plausible_observations(int(self.rng.integers(0, 4)))
        if kind == 'wrong_robot':  # (an empty robot_id means "this robot")
            msg.robot_id = self.choice(['robot2', 'intruder', 'landmark_broker'])
            reason = 'observation_wrong_robot'
        elif kind == 'wrong_frame':
            header.frame_id = self.choice(['', 'map', 'base_link', 'robot2/base_link'])
            reason = 'observation_wrong_frame'
        elif kind == 'stamp_back':  # not after the robot's last observations
            header.stamp = stamp(self.step_stamps[self.step - int(min(self.rng.integers(0, 6),
                                                                      self.step))])
            reason = 'observation_out_of_order'
        elif kind == 'step_repeated':
            msg.step = self.step - int(min(self.rng.integers(0, 6), self.step))
            reason = 'observation_step_out_of_order'
        else:
            header.stamp = stamp(t + self.choice([1e3, 1e6, 1e12]))
            reason = 'observation_stamp_in_future'
        return kind, reason, msg

    def entries(self, count):
        return [LandmarkEstimate(landmark_id=int(i), x=float(self.rng.uniform(-10, 10)),
                                 y=float(self.rng.uniform(-10, 10)),
                                 covariance=[0.01, 0.0, 0.0, 0.01], observation_count=5,
                                 contributing_robots=['robot1', 'robot2'])
                for i in self.rng.integers(0, 40, count)]

    def bad_entry(self, bad):
        return LandmarkEstimate(**{'landmark_id': 7, 'x': 1.0, 'y': 2.0,
                                   'covariance': [0.01, 0.0, 0.0, 0.01], 'observation_count': 3,
                                   'contributing_robots': ['robot1', 'robot2'],
                                   **BAD_ENTRIES[bad][0]})

    def fused(self):
        msg = LandmarkEstimateArray(
            header=Header(stamp=stamp(self.step_stamps[self.step]), frame_id='map'),
            source='input_fuzzer')
        kinds = ['content', 'content', 'wrong_frame']
        if self.step >= 3:
            kinds.append('step_back')
        kind = 'large' if self.large() else self.choice(kinds)
        if kind in ('content', 'large'):  # a step past every real map: only an entry is bad
            msg.step = self.choice([self.step + STEP_LEAD, UINT64_MAX])
            if kind == 'large':  # the kinds in turn: one message in LARGE_EVERY is large,
                # too few for chance alone to give every kind one
                bad = list(BAD_ENTRIES)[self.large_sent % len(BAD_ENTRIES)]
                self.large_sent += 1
            else:
                bad = self.choice(list(BAD_ENTRIES))
            entries = (list(self.large_entries) if kind == 'large'
                       else self.entries(int(self.rng.integers(5))))
            entries.insert(int(self.rng.integers(len(entries) + 1)), self.bad_entry(bad))
            msg.landmarks = entries
            return f'{kind}_{bad}', 'fused_' + BAD_ENTRIES[bad][1], msg
        msg.landmarks = self.entries(int(self.rng.integers(0, 4)))
        if kind == 'wrong_frame':
            msg.step = self.step + STEP_LEAD
            msg.header.frame_id = self.choice(['', 'robot1/odom', 'world'])
            return kind, 'fused_wrong_frame', msg
        # Every robot applied the map of step k - 2: an older one is out of order.
        msg.step = self.step - 3 - int(min(self.rng.integers(0, 40), self.step - 3))
        return kind, 'fused_out_of_order', msg

    def estimates(self):
        t = self.step_stamps[self.step]
        msg = LandmarkEstimateArray(header=Header(stamp=stamp(t), frame_id='map'),
                                    source=self.choice([self.robot, 'robot2']),
                                    step=self.step + STEP_LEAD)
        # Some entries are bad too: the whole message is rejected, and counted, once.
        entries = self.entries(int(self.rng.integers(0, 4)))
        if self.rng.random() < 0.5:
            entries.append(self.bad_entry(self.choice(list(BAD_ENTRIES))))
        for entry in entries:
            entry.contributing_robots = [self.choice(['robot1', 'robot2', 'robot9'])]
        msg.landmarks = entries
        kinds = ['unknown_robot', 'no_robot', 'stamp_stale', 'stamp_future', 'stamp_back',
                 'step_huge']
        if self.step >= 1:
            kinds.append('old_step')
        kind = self.choice(kinds)
        if kind == 'unknown_robot':
            msg.source = self.choice(['robot9', 'intruder', 'landmark_broker', 'robot1 '])
            reason = 'robot_not_allowed'
        elif kind == 'no_robot':
            msg.source, reason = '', 'robot_id_empty'
        elif kind == 'stamp_stale':
            msg.header.stamp = stamp(t - self.choice([100.0, 1e6]))
            reason = 'estimate_stale'
        elif kind == 'stamp_future':
            msg.header.stamp = stamp(t + self.choice([100.0, 1e6]))
            reason = 'stamp_in_future'
        elif kind == 'old_step':  # the broker fused step k: it has both robots' reports of it
            msg.step = self.step - 1 - int(min(self.rng.integers(0, 30), self.step - 1))
            reason = 'step_out_of_order'
        else:  # a later step stamped before the robots' reports of step k (any step number)
            msg.header.stamp = stamp(t - 0.5)
            if kind == 'step_huge':
                msg.step = UINT64_MAX
            reason = 'stamp_out_of_order'
        return kind, reason, msg

    def status(self):
        msg = RobotStatus(robot_id=self.robot, particles=0,
                          effective_sample_size=self.choice(BAD_NUMBERS),
                          steps_processed=int(self.rng.integers(0, 2**63)))
        kinds = ['step_ahead', 'step_huge', 'wrong_robot']
        if self.step > self.steps_ahead:
            kinds.append('step_behind')
        kind = self.choice(kinds)
        if kind == 'step_ahead':
            msg.step = self.step + STEP_LEAD + int(self.rng.integers(0, 1000))
        elif kind == 'step_huge':
            msg.step = UINT64_MAX
        elif kind == 'wrong_robot':
            msg.robot_id = self.choice(['robot2', '', 'robot1/status'])
            msg.step = self.step
        else:  # the feeder had the robot's step k - max_steps_ahead before publishing k
            below = self.step - self.steps_ahead - 1
            msg.step = below - int(min(self.rng.integers(0, 20), below))
        reason = {'step_ahead': 'status_step_ahead', 'step_huge': 'status_step_ahead',
                  'wrong_robot': 'status_wrong_robot', 'step_behind': 'status_step_behind'}[kind]
        return kind, reason, msg


def bad_observation(bad):
    """An observation entry invalid in the way ``BAD_OBSERVATIONS[bad]`` says."""
    return LandmarkObservation(**{'landmark_id': 3, 'x': 1.0, 'y': 0.5,
                                  **BAD_OBSERVATIONS[bad][0]})


def write_dirty_inputs(clean, out, robot, seed=0, every=2):
    """Copy the inputs a replay feeds (odom, landmark_observations and ground_truth of every
    robot, the true map) from the run ``clean`` into the bag ``out``, with bad entries added
    at random places to every ``every``-th of ``robot``'s observation sets: one to three of
    random kinds, or (every LARGE_DIRTY_EVERY-th of them) LARGE_ARRAY of one kind, the kinds
    taken in turn. run.yaml and
    scenario.yaml are copied too, so that a replay of ``out`` runs as one of ``clean``.

    Returns
    -------
    dict
        ``kinds``: the sets changed per kind (``content_<bad>``, ``large_<bad>``);
        ``expected_rejections``: the entries added per reason the robot must count.
    """
    rng = np.random.default_rng(seed)
    kinds, expected = collections.Counter(), collections.Counter()
    inputs = re.compile(r'^/[^/]+/(odom|landmark_observations|ground_truth)$')
    records = [(topic, msgtype, raw) for topic, msgtype, raw, _ in read_raw_messages(clean)
               if topic == '/landmarks/ground_truth' or inputs.match(topic)]
    topics = dict.fromkeys((topic, msgtype) for topic, msgtype, _ in records)
    bad_kinds = list(BAD_OBSERVATIONS)
    changed = 0
    with BagWriter(out, [BagTopic(topic, msgtype, (
            LATCHED_QOS if topic == '/landmarks/ground_truth' else VOLATILE_QOS,))
            for topic, msgtype in topics], typestore=typestore_with_workspace_types()) as writer:
        for index, (topic, msgtype, raw) in enumerate(records):
            if topic == f'/{robot}/landmark_observations':
                msg = deserialize_message(raw, LandmarkObservationArray)
                if msg.step % every == 0:
                    large = changed % LARGE_DIRTY_EVERY == LARGE_DIRTY_EVERY - 1
                    changed += 1
                    chosen = ([bad_kinds[(changed // LARGE_DIRTY_EVERY) % len(bad_kinds)]]
                              * LARGE_ARRAY
                              if large else [bad_kinds[int(i)] for i in
                                             rng.integers(len(bad_kinds), size=rng.integers(1, 4))])
                    entries = list(msg.observations)
                    for bad in chosen:
                        entries.insert(int(rng.integers(len(entries) + 1)), bad_observation(bad))
                        expected[BAD_OBSERVATIONS[bad][1]] += 1
                    msg.observations = entries
                    kinds.update(f'{"large" if large else "content"}_{bad}'
                                 for bad in set(chosen))
                    raw = serialize_message(msg)
            writer.write(topic, index + 1, raw)
    for name in ('run.yaml', 'scenario.yaml'):
        if (clean / name).is_file():
            shutil.copyfile(clean / name, out / name)
    return {'kinds': dict(kinds), 'expected_rejections': dict(expected)}


def send_during_run(fuzzer, args):
    """Send each step's due garbage as the robot reports steps, then pass its statuses up to
    that step on to the feeder; until the run is over.

    Logs to stderr, with the robot's step, each change in a topic's matched subscribers and
    each pause of the robot's reports longer than REPORT_PAUSE_S.

    Returns
    -------
    (list of int, int)
        The robot's step at each batch, and the bursts not acknowledged within
        ACK_TIMEOUT_S.
    """
    batch_steps = []
    unacknowledged = 0
    first_step = {}  # topic -> the robot's step when it was first matched
    subscriptions = {}  # topic -> matched subscribers when last looked at
    deadline = time.monotonic() + args.timeout_s
    reported_at = None
    cleared = -1  # the robot's statuses up to this step may be passed on
    while time.monotonic() < deadline:
        if args.ready_file and not args.ready_file.exists() and fuzzer.robot_matched() and all(
                fuzzer.matched(topic) for topic in fuzzer.sent if topic != 'status'):
            args.ready_file.touch()
        if not fuzzer.new_report.wait(timeout=0.05):  # (and look at the matching again)
            if args.run_over_file and args.run_over_file.exists():
                break
            # (held if the feeder was not matched yet; every one once all is sent)
            fuzzer.pass_on(None if fuzzer.done(args.per_topic) else cleared)
            continue
        fuzzer.new_report.clear()
        step, now = fuzzer.reported, time.monotonic()
        if reported_at is not None and now - reported_at > REPORT_PAUSE_S:
            print(f'step {step}: the first report for {now - reported_at:.1f} s',
                  file=sys.stderr, flush=True)
        reported_at = now
        for topic, publisher in fuzzer.publishers.items():
            count = publisher.get_subscription_count()
            if subscriptions.get(topic) != count:
                print(f'step {step}: {topic} has {count} subscribers', file=sys.stderr,
                      flush=True)
                subscriptions[topic] = count
        ready = [topic for topic in fuzzer.sent if fuzzer.matched(topic)]
        if step >= FIRST_STEP and ready and not fuzzer.done(args.per_topic):
            due = {}
            for topic in ready:
                # Due by now: the share of the steps from its first one to --by-step gone by.
                first = first_step.setdefault(topic, step)
                share = min((step - first + 1) / max(args.by_step - first + 1, 1), 1.0)
                due[topic] = math.ceil(args.per_topic * share) - sum(fuzzer.sent[topic].values())
            while any(count > 0 for count in due.values()):
                burst = [topic for topic, count in due.items() if count > 0]
                for topic in burst:
                    fuzzer.publish(topic, min(due[topic], MAX_BATCH))
                    due[topic] -= min(due[topic], MAX_BATCH)
                if not fuzzer.all_acknowledged(ACK_TIMEOUT_S, burst):
                    unacknowledged += 1
                    print(f'step {step}: a burst on {", ".join(burst)} not acknowledged '
                          f'within {ACK_TIMEOUT_S} s', file=sys.stderr, flush=True)
            batch_steps.append(step)
        cleared = step
        fuzzer.pass_on(None if fuzzer.done(args.per_topic) else cleared)  # the feeder goes on
    return batch_steps, unacknowledged


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--bag', required=True, type=Path)
    parser.add_argument('--robot', default='robot1')
    parser.add_argument('--per-topic', type=int, default=2000)
    parser.add_argument('--by-step', type=int, default=400)
    parser.add_argument('--max-steps-ahead', type=int, default=DEFAULT_STEPS_AHEAD,
                        help="the feeder's max_steps_ahead (default: its default, %(default)s)")
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--gate', required=True, metavar='TOPIC',
                        help="the feeder's status input: the robot's statuses are passed on "
                        'there once the garbage due by their step is acknowledged')
    parser.add_argument('--ready-file', type=Path,
                        help="created once every input but the feeder's status is matched")
    parser.add_argument('--run-over-file', type=Path,
                        help='give up once this file exists (the run is over)')
    parser.add_argument('--timeout-s', type=float, default=600.0)
    args = parser.parse_args()
    steps = recorded_steps(args.bag, args.robot)
    rclpy.init()
    node = rclpy.create_node('input_fuzzer')
    fuzzer = InputFuzzer(node, args.robot, steps, args.max_steps_ahead, args.seed, args.gate)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin)  # takes the statuses meanwhile
    spinner.start()
    try:
        batch_steps, unacknowledged = send_during_run(fuzzer, args)
        spinning = spinner.is_alive()
        acknowledged = fuzzer.all_acknowledged(timeout_s=60.0)
    finally:
        executor.shutdown()
        spinner.join()
    print(json.dumps({
        'batch_steps': batch_steps,
        # For a failed run: what this process saw of the robot, and whom it had matched.
        'passed_on': fuzzer.passed_on, 'unacknowledged_bursts': unacknowledged,
        'last_reported_step': fuzzer.reported, 'statuses_taken': fuzzer.statuses_taken,
        'spinning_at_end': spinning, 'acknowledged': acknowledged,
        'subscriptions': {topic: publisher.get_subscription_count()
                          for topic, publisher in fuzzer.publishers.items()},
        'topics': {topic: {'sent': dict(fuzzer.sent[topic]),
                           'expected_rejections': dict(fuzzer.expected[topic])}
                   for topic in fuzzer.sent}}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if fuzzer.done(args.per_topic) and acknowledged and not unacknowledged else 1


if __name__ == '__main__':
    sys.exit(main())
