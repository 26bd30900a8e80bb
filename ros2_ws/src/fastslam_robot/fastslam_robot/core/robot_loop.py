"""One robot's loop around its filter: inputs matched, steps run, fused maps applied.

:class:`RobotLoop` is what a robot does with its inputs, without ROS: the odometry becomes
controls (:class:`~fastslam_robot.core.odometry.OdometryTrack`), observation sets wait in
stamp order until the odometry reaches them, each set becomes one filter step (predict,
update, resample) whose invalid entries are counted, and a broker's fused map is checked
and the entries this robot contributed to are applied. The FastSLAM node wraps it
(conversions, topics, the wait for the broker, diagnostics); the offline pipeline
(``fastslam_bringup.offline``) calls it with the same inputs in the same order, so both
give the same estimates by construction.

Every rejected input is counted in :attr:`RobotLoop.rejections` by a reason of
:mod:`fastslam_robot.core.errors` or of ``fastslam_util.observation_rules``, and passed to
the ``on_reject`` callback (the node logs it).
"""
import bisect
import collections
import dataclasses
import math

import numpy as np

from .errors import InvalidInputError
from .fastslam import FastSlam
from .noise_learning import NoiseLearner
from .odometry import OdometryTrack

MAX_PENDING_OBSERVATIONS = 1000


@dataclasses.dataclass(frozen=True)
class PendingObservations:
    """An observation set waiting for the odometry to reach it.

    Attributes
    ----------
    stamp : float
        Its stamp [s].
    step : int
        Its step.
    observations : fastslam_robot.core.Observations
    header_stamp : object
        Carried over untouched to the step's outputs (the node: the message's stamp).
    """

    stamp: float
    step: int
    observations: object
    header_stamp: object


@dataclasses.dataclass(frozen=True)
class StepOutcome:
    """What one step of :meth:`RobotLoop.run_step` did.

    Attributes
    ----------
    step : int
    stamp : float
        [s], the filter's time after the step.
    header_stamp : object
        The set's (:class:`PendingObservations`).
    result : fastslam_robot.core.StepResult
        The filter's outcome (dropped, gated and ungated entries, resampling).
    observed_ids : numpy.ndarray of int64
        The distinct landmarks of the entries the filter used: what the robot reports to
        the broker for this step.
    """

    step: int
    stamp: float
    header_stamp: object
    result: object
    observed_ids: np.ndarray


class RobotLoop:
    """One robot's inputs matched and run through its :class:`FastSlam` filter.

    Parameters
    ----------
    config : FastSlamConfig
        Validated.
    rng : numpy.random.Generator
        The filter's random generator.
    robot_id : str
        This robot's name: fused entries count as its own when it is among their
        contributors.
    initial_pose : sequence of float, shape (3,), optional
        Known start ``(x, y, th)``; None: the first odometry pose (odometry starts in the
        map frame).
    max_prediction_interval_s : float
        :meth:`predict_ahead` predicts on odometry alone once it is this far [s] ahead of
        the filter's time with no observation set waiting; 0 never.
    on_reject : callable, optional
        ``on_reject(reason, detail)`` after each rejection is counted.
    """

    def __init__(self, config, rng, robot_id, initial_pose=None, max_prediction_interval_s=0.0,
                 on_reject=None):
        self.config = config
        self.robot_id = robot_id
        self._rng = rng
        self._initial_pose = None if initial_pose is None else tuple(initial_pose)
        self.max_prediction_interval_s = max_prediction_interval_s
        self._on_reject = on_reject
        self.slam = None  # built at the first odometry sample, which fixes the start
        self.odometry = OdometryTrack(config.max_step_distance_m, config.max_step_rotation_rad)
        self.pending = []  # PendingObservations sorted by stamp
        self.rejections = collections.Counter()
        self.last_observation_stamp = -math.inf  # [s] of the last set run
        self.last_step = None  # of the last set run
        self.fused_step = None  # step of the last fused map taken
        self.fused_applied = 0  # fused estimates applied
        self.noise = None  # NoiseLearner (config.learn_noise), built with the filter
        self.refused_fused = {}  # landmark id -> statistic, of the last map taken

    # ----------------------------------------------------------------- inputs
    def reject(self, reason, detail):
        """Count a rejected input (and tell ``on_reject``)."""
        self.rejections[reason] += 1
        if self._on_reject is not None:
            self._on_reject(reason, detail)

    def add_odometry(self, stamp, pose):
        """Take an odometry sample; the first one builds the filter. False if rejected."""
        try:
            self.odometry.add(stamp, pose)
        except InvalidInputError as error:
            self.reject(error.reason, error)
            return False
        if self.slam is None:
            self.slam = FastSlam(self.config, rng=self._rng,
                                 initial_pose=self._initial_pose or pose)
            if self.config.learn_noise:
                config = self.config
                self.noise = NoiseLearner(pose, config.motion_noise, config.motion_noise_per_m,
                                          config.motion_noise_per_rad)
        return True

    def pending_steps(self):
        """set of int: the steps of the observation sets waiting."""
        return {pending.step for pending in self.pending}

    def queue_observations(self, stamp, step, observations, header_stamp=None):
        """Queue an observation set (checked whole by the caller) in stamp order; when the
        queue is full its oldest set is dropped (``observation_queue_overflow``)."""
        if len(self.pending) >= MAX_PENDING_OBSERVATIONS:
            self.reject('observation_queue_overflow', 'no odometry reaches the oldest')
            self.pending.pop(0)
        bisect.insort(self.pending, PendingObservations(stamp, step, observations, header_stamp),
                      key=lambda pending: pending.stamp)

    # ------------------------------------------------------------- processing
    def next_ready(self):
        """The oldest waiting set the odometry reaches, or None; a set stamped before the
        filter's time is dropped on the way (``observation_out_of_order``)."""
        while self.slam is not None and self.pending and self.odometry.covers(
                self.pending[0].stamp):
            if self.pending[0].stamp >= self.odometry.cursor_time:
                return self.pending[0]
            late = self.pending.pop(0)
            self.reject('observation_out_of_order', f'step {late.step} at {late.stamp}, '
                        f'before the filter\'s time {self.odometry.cursor_time}')
        return None

    def run_step(self, pending=None):
        """Run the oldest ready set (:meth:`next_ready`, or ``pending`` taken from it) as one
        step: predict to its stamp, update, resample. One invalid entry costs that entry.

        Returns
        -------
        StepOutcome
        """
        pending = pending or self.next_ready()
        self.pending.remove(pending)
        self.predict_to(pending.stamp)
        self.last_observation_stamp = pending.stamp
        observations = pending.observations
        update = self.slam.update(observations)
        for dropped in update.dropped:
            self.reject(dropped.reason, f'step {pending.step}, entry {dropped.index} (landmark '
                        f'{dropped.landmark_id})')
        for landmark_id in update.gated_landmarks:
            self.reject('observation_outlier', f'landmark {landmark_id} beyond the gate')
        observed = np.unique(np.delete(observations.ids, [d.index for d in update.dropped]))
        result = self.slam.resample_if_needed()
        if self.noise is not None:
            self._learn_noise(observations)
        self.last_step = pending.step
        return StepOutcome(pending.step, pending.stamp, pending.header_stamp, result, observed)

    def predict_to(self, stamp):
        """Predict through the odometry's controls up to ``stamp`` [s]."""
        controls = self.odometry.controls_until(stamp)
        for control in controls:
            try:
                self.slam.predict(control)
            except InvalidInputError as error:
                self.reject(error.reason, error)
        if self.noise is not None:
            self.noise.add_controls(controls)

    def _learn_noise(self, observations):
        """Learn from a step's valid observations (the learner has a gate of its own); the
        filter uses what it learned from the next step on."""
        kept, _ = self.slam.screen_observations(observations)
        covariances = np.empty((len(kept), 2, 2))
        covariances[:] = self.config.observation_noise
        if kept.has_covariance is not None:
            covariances[kept.has_covariance] = kept.covariances[kept.has_covariance]
        estimate = self.noise.observe(kept.ids, kept.xy, covariances)
        self.slam.set_noise_scales(estimate.observation_scale, estimate.motion_scale,
                                   estimate.error_motion_scale)

    def predict_ahead(self):
        """With no set waiting, predict on odometry alone once it runs
        ``max_prediction_interval_s`` ahead of the filter; True if it did."""
        if (self.slam is None or self.pending or self.max_prediction_interval_s <= 0
                or self.odometry.latest_stamp - self.odometry.cursor_time
                <= self.max_prediction_interval_s):
            return False
        self.predict_to(self.odometry.latest_stamp)
        return True

    def reported_estimates(self, outcome):
        """The estimates a step reports to the broker: the landmarks it observed."""
        return self.slam.own_landmark_estimates(outcome.observed_ids)

    # -------------------------------------------------------------- fused maps
    def apply_fused_map(self, step, entries):
        """Take a broker's fused map; apply the entries of the landmarks this robot holds.

        Those it contributed to, and those the broker fused without it (it left the robot
        out: a robot it distrusts still takes the others' map); a landmark the robot never
        saw is not taken.

        A map of an older step than the last one taken, or with any invalid entry, is
        dropped whole (``fused_out_of_order``, ``fused_<reason>``); one the filter refuses
        to apply (``fused_estimates_inconsistent``, ``fused_map_full``) is counted too.
        Before the first odometry there is no filter and a map is ignored (the broker's
        transient-local map reaches a restarted robot again with new data).

        Parameters
        ----------
        step : int
            The map's step.
        entries : sequence of tuple
            ``(landmark_id, mean (2,), covariance (2, 2), observation_count,
            contributors)`` per fused landmark.

        Returns
        -------
        bool
            True when the map was taken (valid, in order), even if none of it was this
            robot's or the filter refused it.
        """
        if self.fused_step is not None and step < self.fused_step:
            self.reject('fused_out_of_order', f'step {step} after {self.fused_step}')
            return False
        if self.slam is None:
            return False
        try:
            if entries:
                ids, means, covariances, _, _ = zip(*entries)
                self.slam.check_external_estimates(np.array(ids), np.array(means),
                                                   np.array(covariances))
        except InvalidInputError as error:
            self.reject('fused_' + error.reason, error)
            return False
        self.fused_step = step
        held = set(self.slam.landmark_ids.tolist())
        mine = [entry for entry in entries if entry[0] in held or self.robot_id in entry[4]]
        if mine:
            ids, means, covariances, counts, _ = zip(*mine)
            try:
                result = self.slam.apply_fused_map(ids, means, covariances, counts)
            except InvalidInputError as error:
                self.reject('fused_' + error.reason, error)
                return True
            self.fused_applied += result.applied
            self.refused_fused = dict(result.refused)
            for landmark_id, statistic in result.refused:
                self.reject('fused_landmark_inconsistent', f'step {step}: landmark {landmark_id} '
                            f'disagrees with the other fused landmarks (statistic '
                            f'{statistic:.1f})')
        return True
