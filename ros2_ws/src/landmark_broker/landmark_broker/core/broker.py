"""The broker's bookkeeping: which robot holds which landmark estimate, and when to fuse.

Each robot reports, after each step, its estimates of the landmarks it observed in that
step. :meth:`LandmarkBroker.receive` keeps each robot's latest estimate per landmark;
:meth:`LandmarkBroker.fuse` returns the current fused map: every landmark that two or
more live robots have reported, fused with the configured strategy (:mod:`.fusion`). A
landmark seen by a single robot is never fused, so robots without common landmarks
behave exactly as alone. Times are seconds on one clock shared by stamps and ``now_s``
(e.g. simulation time); the core never reads a clock.

Input policy
------------
:meth:`LandmarkBroker.receive` never raises for bad data. It rejects, and counts in
:attr:`LandmarkBroker.rejection_counts`, in this order:

========================== ========================================================
whole message (counted once per message)
-----------------------------------------------------------------------------------
``robot_id_empty``         the robot id is empty
``robot_not_allowed``      the allow-list is non-empty and lacks the robot
``step_invalid``           the step is not an integer >= 0
``stamp_invalid``          the stamp is not a finite number
``estimate_stale``         ``stamp_s < now_s - staleness_timeout_s``
``stamp_in_future``        ``stamp_s > now_s + staleness_timeout_s``
``step_out_of_order``      a live robot's step is not above its last accepted step
                           (a duplicate or a reordered message)
``stamp_out_of_order``     a live robot's stamp is below its last accepted stamp
-----------------------------------------------------------------------------------
one estimate (counted once per estimate; the message's other estimates are kept)
-----------------------------------------------------------------------------------
``landmark_id_duplicate``  the id occurs more than once in the message (all copies)
others                     those of :mod:`.validation` (non-finite or huge values,
                           covariance not symmetric or not positive definite, id
                           negative or above ``max_landmark_id``, observation count < 1)
========================== ========================================================

A rejected message changes nothing, not even the robot's liveness. An accepted message
updates the robot's last step and stamp even if all its estimates were rejected (an
empty message is a valid report of a step in which nothing was seen).

Liveness and restarts
---------------------
A robot is live at ``now_s`` while its last accepted stamp is within
``staleness_timeout_s`` of ``now_s``, stale otherwise; only live robots contribute to
fusion, and a landmark left with one live contributor drops out of the fused map until
a second one is live again. A robot that joins late is simply a new robot.

Restart rules. (1) A message from a robot that is stale is accepted whatever its step
(if it is fresh itself). If its step is not above the last accepted one, the robot has
restarted: its old reports are dropped, and for ``inverse_covariance`` so are its
channels, since a restarted robot holds none of what it was sent. A higher step after
a silence is taken as an outage and keeps both. A robot that restarts while still
live is rejected (``step_out_of_order``) until the timeout has passed since its last
accepted message; rejected messages do not keep it live, so this always ends.
(2) A robot that restarts within a simulation resumes at the simulator's step, so its
step does not go back. Observation counts are each robot's own and only grow while it
keeps its estimate: a report of a landmark with a lower count than the robot's
previous report of it is an estimate started afresh, and for ``inverse_covariance``
that robot's channel for the landmark is dropped so the report counts in full.
A clock that jumps back by more than the timeout (a restarted simulation) leaves every
robot's last stamp in the future, so every robot is stale and rule (1) restarts each
at its next report.

Robots whose start is unknown
-----------------------------
A robot in ``unknown_start_robots`` reports in its own frame (origin at its start pose).
The fleet frame is ``fleet_robot``'s frame; robots with known starts share one frame, which
is the fleet frame when the fleet robot's start is known too (by default the fleet robot is
one of them when one is allowed; ``BrokerConfig.fleet_robot``). Every other robot is aligned
by an :class:`~.alignment.AlignmentTracker`, refitted from the live robots' latest reports
whenever a report or the set of live robots changed. Only aligned robots take part in
fusion, their reports in the fleet frame: the landmarks the transform was fitted on with
:meth:`~.alignment.AlignmentResult.to_fleet_frame` (their correlation with the transform
included), the others with the transform's uncertainty added; their correlation with the
fleet's estimates is left to covariance intersection, the one strategy allowed with
unknown starts (docs/fusion.md, "Alignment"). :meth:`LandmarkBroker.fused_map_for` gives
each robot the fused map in its own frame, and a robot not aligned nothing, so it runs
exactly as alone. A restarted robot's alignment is dropped with its reports.
"""
import collections
import dataclasses
import math
import numbers

import numpy as np
from fastslam_util.rules import symmetrised

from .alignment import AlignmentConfig, AlignmentTracker
from .channel_filter import ChannelFilter
from .consistency import (DisagreementCusum, agreeing_reports, chi_square_2_quantile, disagreement,
                          quarantine_candidates)
from .estimates import FusedLandmark, LandmarkReport, read_only_array
from .fusion import FUSION_STRATEGIES, fuse_covariance_intersection, fuse_mean
from .validation import (
    MAX_CONDITION_NUMBER, SYMMETRY_RTOL, InvalidConfigError, InvalidEstimateError,
    validate_estimate, validate_estimates)


@dataclasses.dataclass(frozen=True)
class BrokerConfig:
    """Parameters of the landmark broker.

    Attributes
    ----------
    strategy : {'mean', 'inverse_covariance', 'covariance_intersection'}
        Fusion rule, see :mod:`.fusion`. Default ``'covariance_intersection'``: it stays
        consistent without assumptions on how robots apply fused estimates or on
        correlations between them.
    staleness_timeout_s : float
        A message older than this [s] is rejected, and a robot silent for longer is
        excluded from fusion. Default 5.0.
    allowed_robots : tuple of str
        Robots whose messages are accepted; empty (default) accepts any robot. When
        non-empty it is also the set of robots a synchronous step waits for.
    max_landmark_id : int
        Largest accepted landmark id; bounds the broker's memory. Default 65535.
    symmetry_rtol : float
        Relative tolerance of the covariance symmetry check. Default 1e-9.
    max_condition_number : float
        Largest accepted eigenvalue ratio of a covariance. Default 1e12.
    consistency_gate_probability : float
        In ``[0, 1)``: robots whose estimates of a landmark disagree with the others' beyond
        this chi-square quantile are held back from its fusion, and a robot that disagrees
        with the robots it meets is quarantined (:mod:`.consistency`); 0 tests nothing.
        Default 0.
    disagreement_cusum_limit : float
        ``>= 0``: a robot whose evidence of disagreeing with the other robots over time (the
        CUSUM of its tests, :class:`~.consistency.DisagreementCusum`) passes this is
        distrusted, none of its estimates fused, until the evidence is gone; 0 tests
        nothing. Default 0 (docs/consistency.md, "A robot whose map is wrong": 10 never
        fired on 240 held-out simulated robot-seeds and keeps a robot whose map is 0.5 m off
        out, but it also keeps out a robot that restarted from a wrong start, which only the
        fleet's map would have brought back). Not with ``strategy='mean'``, the report's
        averaging: its covariances bound no error, which the test needs.
    unknown_start_robots : tuple of str
        Robots that report in their own frame, to be aligned (module docstring). Default
        empty: every robot reports in one common frame and nothing is aligned. Non-empty
        needs ``strategy='covariance_intersection'``.
    fleet_robot : str
        Robot whose frame is the fleet frame when ``unknown_start_robots`` is non-empty;
        empty (default): the first of ``allowed_robots`` whose start is known, else the first
        (``allowed_robots`` then must not be empty). Robots with known starts share one frame,
        which then is the fleet frame: a fleet robot whose start is unknown is refused while
        an allowed robot's start is known (that frame would be aligned once per robot).
    alignment : AlignmentConfig
        When a robot's alignment is accepted (:mod:`.alignment`). Default with
        ``correlation='unknown'``: a robot's landmarks share its path's errors and those a
        chain of aligned robots placed share their transforms', so a transform's covariance
        that takes them as independent is far too small (docs/fusion.md, "Alignment").
    """

    strategy: str = 'covariance_intersection'
    staleness_timeout_s: float = 5.0
    allowed_robots: tuple[str, ...] = ()
    max_landmark_id: int = 65535
    symmetry_rtol: float = SYMMETRY_RTOL
    max_condition_number: float = MAX_CONDITION_NUMBER
    consistency_gate_probability: float = 0.0
    disagreement_cusum_limit: float = 0.0
    unknown_start_robots: tuple[str, ...] = ()
    fleet_robot: str = ''
    alignment: AlignmentConfig = AlignmentConfig(correlation='unknown')

    @property
    def fleet_frame_robot(self):
        """str: the robot whose frame is the fleet frame ('' without unknown starts)."""
        if not self.unknown_start_robots:
            return ''
        known = [robot for robot in self.allowed_robots if robot not in self.unknown_start_robots]
        return self.fleet_robot or (known + list(self.allowed_robots) + [''])[0]

    def validate(self):
        """Check every field.

        Returns
        -------
        BrokerConfig
            ``self``, so that ``BrokerConfig(...).validate()`` can be chained.

        Raises
        ------
        InvalidConfigError
            A ``ValueError`` naming the first invalid field.
        """
        if self.strategy not in FUSION_STRATEGIES:
            raise InvalidConfigError(
                'strategy', f'{self.strategy!r} is not one of {FUSION_STRATEGIES}')
        if not (_is_real(self.staleness_timeout_s) and 0.0 < self.staleness_timeout_s < math.inf):
            raise InvalidConfigError(
                'staleness_timeout_s', f'{self.staleness_timeout_s!r} is not finite and > 0')
        if not isinstance(self.allowed_robots, tuple) or not all(
                isinstance(robot_id, str) and robot_id for robot_id in self.allowed_robots):
            raise InvalidConfigError(
                'allowed_robots', f'{self.allowed_robots!r} is not a tuple of non-empty strings')
        if not (_is_integer(self.max_landmark_id) and self.max_landmark_id >= 0):
            raise InvalidConfigError(
                'max_landmark_id', f'{self.max_landmark_id!r} is not an integer >= 0')
        if not (_is_real(self.symmetry_rtol) and 0.0 <= self.symmetry_rtol < math.inf):
            raise InvalidConfigError('symmetry_rtol', f'{self.symmetry_rtol!r} is not >= 0')
        if not (_is_real(self.max_condition_number)
                and 1.0 <= self.max_condition_number < math.inf):
            raise InvalidConfigError(
                'max_condition_number', f'{self.max_condition_number!r} is not >= 1')
        if not (_is_real(self.consistency_gate_probability)
                and 0.0 <= self.consistency_gate_probability < 1.0):
            raise InvalidConfigError('consistency_gate_probability',
                                     f'{self.consistency_gate_probability!r} is not in [0, 1)')
        if not (_is_real(self.disagreement_cusum_limit)
                and 0.0 <= self.disagreement_cusum_limit < math.inf):
            raise InvalidConfigError('disagreement_cusum_limit',
                                     f'{self.disagreement_cusum_limit!r} is not finite and >= 0')
        if not isinstance(self.unknown_start_robots, tuple) or not all(
                isinstance(robot_id, str) and robot_id for robot_id in self.unknown_start_robots):
            raise InvalidConfigError('unknown_start_robots', f'{self.unknown_start_robots!r} '
                                     'is not a tuple of non-empty strings')
        if not isinstance(self.fleet_robot, str):
            raise InvalidConfigError('fleet_robot', f'{self.fleet_robot!r} is not a string')
        if self.unknown_start_robots:
            if self.strategy != 'covariance_intersection':
                raise InvalidConfigError(
                    'strategy', f'{self.strategy!r} with unknown starts: only '
                    'covariance_intersection is consistent with the correlation between a '
                    'transform and the landmarks it was fitted on')
            if not self.fleet_frame_robot:
                raise InvalidConfigError('fleet_robot', 'empty, and no allowed_robots to take '
                                         'the first of')
            known = [robot for robot in self.allowed_robots
                     if robot not in self.unknown_start_robots]
            if known and self.fleet_frame_robot in self.unknown_start_robots:
                raise InvalidConfigError(
                    'fleet_robot', f'{self.fleet_frame_robot!r} has an unknown start while '
                    f'{", ".join(known)} share the known starts\' frame, which must then be the '
                    'fleet frame: name one of them, or leave it empty')
            self.alignment.validate()
        return self


@dataclasses.dataclass(frozen=True)
class Rejection:
    """One rejected input of a :meth:`LandmarkBroker.receive` call.

    Attributes
    ----------
    reason : str
        Kind of rejection (module docstring).
    landmark_id : int or None
        Landmark of the rejected estimate; None when the whole message was rejected.
    """

    reason: str
    landmark_id: int | None = None


@dataclasses.dataclass(frozen=True)
class ReceiveResult:
    """Outcome of one :meth:`LandmarkBroker.receive` call, for the node to log.

    Attributes
    ----------
    accepted : int
        Estimates accepted from the message.
    rejections : tuple of Rejection
        What was rejected: a single entry with ``landmark_id=None`` when the whole
        message was, otherwise one entry per rejected estimate.
    """

    accepted: int
    rejections: tuple[Rejection, ...] = ()

    @property
    def message_accepted(self):
        """bool: the message as a whole was accepted (its estimates may not all be)."""
        return not any(rejection.landmark_id is None for rejection in self.rejections)

    @property
    def rejected_reasons(self):
        """tuple of str: the reason of each rejection, in order."""
        return tuple(rejection.reason for rejection in self.rejections)


@dataclasses.dataclass(frozen=True)
class _RobotState:
    last_step: int
    last_stamp_s: float


class LandmarkBroker:
    """Latest landmark estimates of each robot, fused on request.

    Parameters
    ----------
    config : BrokerConfig
        Validated on construction.

    Raises
    ------
    InvalidConfigError
        If ``config`` is invalid.
    """

    def __init__(self, config):
        config.validate()
        self.config = config
        self._robots = {}  # robot id -> _RobotState
        self._reports = {}  # landmark id -> {robot id -> LandmarkReport}
        self._channel_filters = {}  # landmark id -> ChannelFilter (inverse_covariance)
        self._fused = {}  # landmark id -> (key of the fused reports, FusedLandmark)
        self._next_version = 0
        self._rejection_counts = collections.Counter()
        self._estimates_accepted = 0
        probability = config.consistency_gate_probability
        self._gate = chi_square_2_quantile(probability) if probability > 0.0 else None
        self._agreements = {}  # landmark id -> (key of the reports, Agreement)
        self._held_back = {}  # robot id -> {landmark id: statistic}, of the last fusion
        self._quarantined = set()
        self._consistency_counts = collections.Counter()  # 'held_back', 'quarantined',
        # 'distrusted' events
        self._cusum = (DisagreementCusum(config.disagreement_cusum_limit)
                       if config.disagreement_cusum_limit > 0.0 and config.strategy != 'mean'
                       else None)
        fleet_robot = config.fleet_frame_robot
        self._alignment = (AlignmentTracker(fleet_robot, config.alignment) if fleet_robot
                           else None)
        self._aligned_input = None  # (last report version, live robots) of the last alignment
        self._fleet_reports = self._reports  # landmark id -> {robot id -> report}, fleet frame

    @property
    def rejection_counts(self):
        """dict of str to int: rejected inputs per reason since start (module docstring)."""
        return dict(sorted(self._rejection_counts.items()))

    @property
    def estimates_accepted(self):
        """int: landmark estimates accepted since start."""
        return self._estimates_accepted

    @property
    def held_back(self):
        """dict of str to dict of int to float: per robot, the landmarks the last
        :meth:`fuse` held back because its estimate disagreed with the others', with the
        statistic (:mod:`.consistency`)."""
        return {robot: dict(landmarks) for robot, landmarks in self._held_back.items()}

    @property
    def quarantined(self):
        """frozenset of str: robots none of whose estimates is fused (:mod:`.consistency`)."""
        return frozenset(self._quarantined)

    @property
    def distrusted(self):
        """dict of str to float: robots none of whose estimates is fused because they disagreed
        with the others over time, each with its evidence (``disagreement_cusum_limit``)."""
        if self._cusum is None:
            return {}
        sums = self._cusum.sums
        return {robot: sums[robot] for robot in sorted(self._cusum.distrusted)}

    @property
    def consistency_counts(self):
        """dict of str to int: ``held_back`` (a robot's estimate of a landmark held back,
        counted when it starts), ``quarantined`` (a robot quarantined) and ``distrusted`` (a
        robot distrusted) since start."""
        return dict(self._consistency_counts)

    @property
    def alignment_states(self):
        """dict of str to RobotAlignment: each robot's alignment after the last :meth:`fuse`
        (:mod:`.alignment`); empty without unknown starts."""
        return {} if self._alignment is None else self._alignment.states

    @property
    def fallback_count(self):
        """int: ``inverse_covariance`` fusions that fell back to covariance intersection.

        See :mod:`.channel_filter`; non-zero means a robot did not adopt a fused estimate
        before reporting again.
        """
        return sum(channel.fallback_count for channel in self._channel_filters.values())

    def receive(self, robot_id, step, stamp_s, now_s, landmark_ids, means, covariances,
                observation_counts):
        """Take one robot's report of the landmarks it observed in one step.

        Parameters
        ----------
        robot_id : str
            Reporting robot.
        step : int
            Step the estimates are valid after.
        stamp_s : float
            Time of the estimates [s].
        now_s : float
            Current time [s], on the clock of ``stamp_s``.
        landmark_ids : array_like of int, shape (K,)
            Landmark labels.
        means : array_like, shape (K, 2)
            World-frame means [m].
        covariances : array_like, shape (K, 2, 2)
            Covariances [m^2].
        observation_counts : array_like, shape (K,)
            Times the robot observed each landmark.

        Returns
        -------
        ReceiveResult
            Accepted count and the rejections of this call (also added to
            :attr:`rejection_counts`).

        Raises
        ------
        ValueError
            If ``now_s`` is not finite or the arrays disagree in shape, or
        TypeError
            if ``landmark_ids`` are not integers: programming errors of the caller.
        """
        if not (_is_real(now_s) and math.isfinite(now_s)):
            raise ValueError(f'now_s {now_s!r} is not a finite number')
        landmark_ids, means, covariances, observation_counts = _as_arrays(
            landmark_ids, means, covariances, observation_counts)
        reason = self._message_rejection(robot_id, step, stamp_s, now_s)
        if reason is not None:
            self._rejection_counts[reason] += 1
            return ReceiveResult(accepted=0, rejections=(Rejection(reason),))

        robot = self._robots.get(robot_id)
        if robot is not None and self._is_stale(robot, now_s) and step <= robot.last_step:
            self._drop_reports(robot_id)  # restart rule (module docstring)
        self._robots[robot_id] = _RobotState(last_step=int(step), last_stamp_s=float(stamp_s))

        ids, id_occurrences = np.unique(landmark_ids, return_counts=True)
        duplicated_ids = set(ids[id_occurrences > 1].tolist())
        limits = (self.config.max_landmark_id, self.config.symmetry_rtol,
                  self.config.max_condition_number)
        # A report valid as a whole is not checked again entry by entry.
        try:
            validate_estimates(landmark_ids, means, covariances, observation_counts, *limits)
            valid = not duplicated_ids
        except InvalidEstimateError:
            valid = False
        rejections = []
        accepted = 0
        for landmark_id, mean, covariance, symmetric, count in zip(
                landmark_ids.tolist(), means, covariances, symmetrised(covariances),
                observation_counts):
            try:
                if landmark_id in duplicated_ids:
                    raise InvalidEstimateError('landmark_id_duplicate',
                                               f'landmark id {landmark_id} repeated in a message')
                if not valid:
                    validate_estimate(landmark_id, mean, covariance, count, *limits)
            except InvalidEstimateError as error:
                self._rejection_counts[error.reason] += 1
                rejections.append(Rejection(error.reason, landmark_id))
                continue
            self._note_fresh_start(landmark_id, robot_id, count)
            self._reports.setdefault(landmark_id, {})[robot_id] = LandmarkReport(
                mean=read_only_array(mean),
                covariance=read_only_array(symmetric),
                observation_count=int(count),
                step=int(step),
                stamp_s=float(stamp_s),
                version=self._next_version)
            self._next_version += 1
            accepted += 1
        self._estimates_accepted += accepted
        return ReceiveResult(accepted=accepted, rejections=tuple(rejections))

    def fuse(self, now_s):
        """The current fused map.

        Every landmark reported by two or more robots live at ``now_s``, fused from their
        latest reports. A landmark whose contributors and their reports are unchanged
        since the last call returns the same :class:`FusedLandmark` object, so calling
        this again, and republishing the whole map, changes nothing.

        Parameters
        ----------
        now_s : float
            Current time [s].

        Returns
        -------
        dict of int to FusedLandmark
            Keyed by landmark id, in increasing id order.
        """
        live = self.live_robots(now_s)
        if self._alignment is not None:
            self._align(live)
        if self._cusum is not None:
            self._consistency_counts['distrusted'] += len(
                self._cusum.update(self._fleet_reports, live))
            live = live - self._cusum.distrusted
        usable = self._consistent(live) if self._gate is not None else None
        fused_map = {}
        for landmark_id in sorted(self._fleet_reports):
            reports = {robot_id: report
                       for robot_id, report in self._fleet_reports[landmark_id].items()
                       if robot_id in live}
            if usable is not None:
                kept = usable.get(landmark_id, ())
                reports = {robot_id: reports[robot_id] for robot_id in kept}
            if len(reports) < 2:
                continue
            key = tuple((robot_id, reports[robot_id].version) for robot_id in sorted(reports))
            cached = self._fused.get(landmark_id)
            if cached is None or cached[0] != key:
                cached = (key, self._fuse_landmark(landmark_id, reports))
                self._fused[landmark_id] = cached
            fused_map[landmark_id] = cached[1]
        return fused_map

    def fused_map_for(self, robot_id, fused_map):
        """A fused map (:meth:`fuse`) in one robot's frame.

        Without unknown starts, and for robots that report in the fleet frame, the map as
        it is; for an aligned robot each entry in its frame (mean and covariance by
        :meth:`~.alignment.AlignmentResult.to_robot_frame`, the transform's uncertainty
        added); for any other robot nothing, so that it runs exactly as alone.

        Parameters
        ----------
        robot_id : str
        fused_map : dict of int to FusedLandmark
            As :meth:`fuse` returned it.

        Returns
        -------
        dict of int to FusedLandmark
        """
        if self._alignment is None or self._in_fleet_frame(robot_id):
            return fused_map
        state = self._alignment.states.get(robot_id)
        if state is None or state.status != 'aligned' or not fused_map:
            return {}
        landmarks = list(fused_map.values())
        means, covariances = state.result.to_robot_frame(
            np.array([fused.mean for fused in landmarks]),
            np.array([fused.covariance for fused in landmarks]))
        return {fused.landmark_id: dataclasses.replace(
                    fused, mean=read_only_array(mean), covariance=read_only_array(covariance))
                for fused, mean, covariance in zip(landmarks, means, covariances)}

    def _in_fleet_frame(self, robot_id):
        """Whether a robot reports in the fleet frame (module docstring)."""
        unknown = self.config.unknown_start_robots
        fleet_robot = self._alignment.fleet_robot
        return robot_id == fleet_robot or (fleet_robot not in unknown and robot_id not in unknown)

    def _align(self, live):
        """Refit the alignments if a report or the live robots changed since the last fit,
        and rebuild the fleet-frame reports (module docstring)."""
        if self._aligned_input == (self._next_version, live):
            return
        robots = sorted(robot_id for robot_id in live
                        if robot_id == self._alignment.fleet_robot
                        or not self._in_fleet_frame(robot_id))
        estimates = {robot_id: self._robot_estimates(robot_id) for robot_id in robots}
        step = max((self._robots[robot_id].last_step for robot_id in live), default=0)
        states = self._alignment.update(step, estimates)
        fleet_reports = {}
        for landmark_id, reports in self._reports.items():
            fleet_reports[landmark_id] = {robot_id: report for robot_id, report in reports.items()
                                          if self._in_fleet_frame(robot_id)}
        for robot_id in robots:
            state = states.get(robot_id)
            if self._in_fleet_frame(robot_id) or state is None or state.status != 'aligned':
                continue
            ids, means, covariances = estimates[robot_id]
            fleet_means, fleet_covariances = state.result.to_fleet_frame(ids, means, covariances)
            for landmark_id, mean, covariance in zip(ids.tolist(), fleet_means,
                                                     fleet_covariances):
                report = self._reports[landmark_id][robot_id]
                fleet_reports[landmark_id][robot_id] = dataclasses.replace(
                    report, mean=read_only_array(mean), covariance=read_only_array(covariance),
                    version=self._next_version)
                self._next_version += 1
        self._fleet_reports = fleet_reports
        self._aligned_input = (self._next_version, live)

    def _robot_estimates(self, robot_id):
        """A robot's latest report of each landmark: ids (K,), means (K, 2), covariances."""
        ids = sorted(landmark_id for landmark_id, reports in self._reports.items()
                     if robot_id in reports)
        reports = [self._reports[landmark_id][robot_id] for landmark_id in ids]
        return (np.array(ids, dtype=np.int64),
                np.array([report.mean for report in reports]).reshape(-1, 2),
                np.array([report.covariance for report in reports]).reshape(-1, 2, 2))

    def _consistent(self, live):
        """Per landmark, the live robots whose estimates agree (:mod:`.consistency`);
        updates the held-back estimates and the quarantine."""
        held = {}  # robot -> {landmark: (statistic, robots tested)}, over every pass
        while True:
            usable = live - self._quarantined
            kept, shared, this_pass = {}, {}, {}
            for landmark_id, all_reports in self._fleet_reports.items():
                reports = {robot: report for robot, report in all_reports.items()
                           if robot in usable}
                if len(reports) < 2:
                    continue
                agreement = self._agreement(landmark_id, reports)
                kept[landmark_id] = agreement.kept
                for robot in reports:
                    shared.setdefault(robot, set()).add(landmark_id)
                for robot, statistic in agreement.held_back.items():
                    entry = (statistic, tuple(sorted(reports)))
                    held.setdefault(robot, {})[landmark_id] = entry
                    this_pass.setdefault(robot, {})[landmark_id] = entry[1]
            chosen = quarantine_candidates(shared, this_pass)
            if not chosen:
                break
            self._quarantined |= chosen
            self._consistency_counts['quarantined'] += len(chosen)
        for robot, landmarks in held.items():
            before = self._held_back.get(robot, {})
            self._consistency_counts['held_back'] += len(set(landmarks) - set(before))
        self._held_back = {robot: {landmark: statistic for landmark, (statistic, _)
                                   in landmarks.items()} for robot, landmarks in held.items()}
        self._release(live, kept)
        return kept

    def _agreement(self, landmark_id, reports):
        """The Agreement of one landmark's reports, cached while they are unchanged."""
        robots = tuple(sorted(reports))
        key = tuple((robot, reports[robot].version) for robot in robots)
        cached = self._agreements.get(landmark_id)
        if cached is None or cached[0] != key:
            agreement = agreeing_reports(robots, np.array([reports[r].mean for r in robots]),
                                         np.array([reports[r].covariance for r in robots]),
                                         self._gate)
            cached = (key, agreement)
            self._agreements[landmark_id] = cached
        return cached[1]

    def _release(self, live, kept):
        """Quarantined robots whose every shared landmark agrees with the others' fused
        estimate again take part from the next fusion on."""
        for robot in sorted(self._quarantined & live):
            statistics = []
            for landmark_id, robots in kept.items():
                report = self._fleet_reports[landmark_id].get(robot)
                if report is None or len(robots) < 1:
                    continue
                others = [self._fleet_reports[landmark_id][other] for other in robots]
                statistics.append(disagreement(
                    report.mean, report.covariance, np.array([o.mean for o in others]),
                    np.array([o.covariance for o in others])))
            if statistics and max(statistics) <= self._gate:
                self._quarantined.discard(robot)

    def live_robots(self, now_s):
        """Robots whose last accepted stamp is within the staleness timeout of ``now_s``.

        Parameters
        ----------
        now_s : float
            Current time [s].

        Returns
        -------
        frozenset of str
            Robot ids (sort them for display).
        """
        return frozenset(robot_id for robot_id, robot in self._robots.items()
                         if not self._is_stale(robot, now_s))

    def stale_robots(self, now_s):
        """Robots heard from that are not :meth:`live_robots` at ``now_s`` (frozenset of str)."""
        return frozenset(self._robots) - self.live_robots(now_s)

    def pending_robots(self, step, now_s):
        """Robots a synchronous run still waits for before fusing ``step``.

        Expected robots are the allow-list if it is non-empty (listed robots never heard
        from included), else every robot heard from; stale robots are not waited for.
        A robot is pending until it has reported ``step`` or a later one.

        Parameters
        ----------
        step : int
            Step to be fused.
        now_s : float
            Current time [s].

        Returns
        -------
        frozenset of str
            Robot ids; empty when ``step`` can be fused.
        """
        expected = self.config.allowed_robots or tuple(self._robots)
        return frozenset(
            robot_id for robot_id in expected
            if robot_id not in self._robots
            or (not self._is_stale(self._robots[robot_id], now_s)
                and self._robots[robot_id].last_step < step))

    def forget_robot(self, robot_id):
        """Drop everything about a robot; its next message makes it a new robot.

        Parameters
        ----------
        robot_id : str
            Robot to forget; unknown ids are ignored.
        """
        self._robots.pop(robot_id, None)
        self._drop_reports(robot_id)
        self._quarantined.discard(robot_id)
        self._held_back.pop(robot_id, None)

    def _is_stale(self, robot, now_s):
        return abs(now_s - robot.last_stamp_s) > self.config.staleness_timeout_s

    def _message_rejection(self, robot_id, step, stamp_s, now_s):
        """Reason to reject a whole message, or None (module docstring, in order)."""
        if not robot_id:
            return 'robot_id_empty'
        if self.config.allowed_robots and robot_id not in self.config.allowed_robots:
            return 'robot_not_allowed'
        if not (_is_integer(step) and step >= 0):
            return 'step_invalid'
        if not (_is_real(stamp_s) and math.isfinite(stamp_s)):
            return 'stamp_invalid'
        if stamp_s < now_s - self.config.staleness_timeout_s:
            return 'estimate_stale'
        if stamp_s > now_s + self.config.staleness_timeout_s:
            return 'stamp_in_future'
        robot = self._robots.get(robot_id)
        if robot is not None and not self._is_stale(robot, now_s):
            if step <= robot.last_step:
                return 'step_out_of_order'
            if stamp_s < robot.last_stamp_s:
                return 'stamp_out_of_order'
        return None

    def _drop_reports(self, robot_id):
        if self._cusum is not None:  # a new robot's reports: no evidence yet
            self._cusum.forget(robot_id)
        if self._alignment is not None:
            self._alignment.forget_robot(robot_id)
            self._aligned_input = None
        for landmark_id in list(self._reports):
            reports = self._reports[landmark_id]
            reports.pop(robot_id, None)
            if not reports:
                del self._reports[landmark_id]
        for channel_filter in self._channel_filters.values():
            channel_filter.forget(robot_id)

    def _note_fresh_start(self, landmark_id, robot_id, observation_count):
        """Restart rule 2: a falling observation count means a new estimate from scratch."""
        previous = self._reports.get(landmark_id, {}).get(robot_id)
        if (previous is not None and observation_count < previous.observation_count
                and landmark_id in self._channel_filters):
            self._channel_filters[landmark_id].forget(robot_id)

    def _fuse_landmark(self, landmark_id, reports):
        """Fuse one landmark's live reports (two or more) with the configured strategy."""
        robot_ids = tuple(sorted(reports))
        strategy = self.config.strategy
        if strategy == 'inverse_covariance':
            channel_filter = self._channel_filters.setdefault(landmark_id, ChannelFilter())
            mean, covariance = channel_filter.fuse(reports)
        else:
            means = np.array([reports[robot_id].mean for robot_id in robot_ids])
            covariances = np.array([reports[robot_id].covariance for robot_id in robot_ids])
            fuser = fuse_mean if strategy == 'mean' else fuse_covariance_intersection
            mean, covariance = fuser(means, covariances)
        fused = FusedLandmark(
            landmark_id=landmark_id,
            mean=read_only_array(mean),
            covariance=read_only_array(covariance),
            observation_count=sum(report.observation_count for report in reports.values()),
            contributors=robot_ids)
        if strategy == 'mean':
            # As in the report, every contributor now holds the fused estimate.
            for robot_id in robot_ids:
                self._reports[landmark_id][robot_id] = dataclasses.replace(
                    reports[robot_id], mean=fused.mean, covariance=fused.covariance)
        return fused


def _is_integer(value):
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_real(value):
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _as_arrays(landmark_ids, means, covariances, observation_counts):
    """The inputs of :meth:`LandmarkBroker.receive` as arrays of checked shapes."""
    landmark_ids = np.asarray(landmark_ids)
    means = np.asarray(means, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    observation_counts = np.asarray(observation_counts, dtype=float)
    if landmark_ids.size == 0 and means.size == covariances.size == observation_counts.size == 0:
        # An empty list becomes a float64 array of shape (0,), whatever K = 0 was meant as.
        return (np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros(0))
    if not np.issubdtype(landmark_ids.dtype, np.integer):
        raise TypeError(f'landmark ids must be integers, got dtype {landmark_ids.dtype}')
    count = landmark_ids.size
    if (landmark_ids.shape != (count,) or means.shape != (count, 2)
            or covariances.shape != (count, 2, 2) or observation_counts.shape != (count,)):
        raise ValueError(
            f'shapes disagree: ids {landmark_ids.shape}, means {means.shape}, covariances '
            f'{covariances.shape}, observation counts {observation_counts.shape}')
    return landmark_ids, means, covariances, observation_counts
