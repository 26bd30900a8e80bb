"""Which robots a synchronous step still waits for (ROS-free; the input feeder's bookkeeping,
shared by the simulator and the bag player).

The publisher keeps at most ``window`` steps outstanding: published, but not yet reported
(their status ``step``) by every robot. A window of 1 is strict lockstep; a larger one
lets the next step's input wait in the robots' queues while they finish the current one,
which takes the publisher's own reaction time out of each step. Either way each robot
processes every step, in order. A robot silent for longer than the timeout is declared
unresponsive and no longer waited for, until it reports again. A report that cannot be
true is rejected: a step not yet published (a forged or stale status would otherwise
make the publisher skip ahead), or a step below one the robot already reported.

:class:`ReportLags` times, in either mode, each robot's report of each step against the
step's publication.
"""
import collections

import numpy as np

WARM_UP_STEPS = 10  # the first steps of a run, whose report lags are summed up apart

class Lockstep:
    """Bookkeeping of the robots' reported steps against the steps published.

    Parameters
    ----------
    robots : sequence of str
        Robots that report.
    timeout_s : float
        How long [s] to wait for a robot before going on without it.
    window : int
        Most steps outstanding at once (at least 1).
    """

    def __init__(self, robots, timeout_s, window=1):
        if window < 1:
            raise ValueError(f'window must be at least 1, got {window}')
        self.timeout_s = timeout_s
        self.window = window
        self.reported_step = {robot: None for robot in robots}
        self.unresponsive = set()
        self.step = None  # the step last published
        self.outstanding = collections.deque()  # (step, published at [s]), oldest first

    def published(self, step, now_s):
        """Step ``step`` went out at time ``now_s`` [s]."""
        self.step = step
        self.outstanding.append((step, now_s))
        self._settle()

    def rejection(self, robot, step):
        """Why a robot's report of ``step`` is not counted, or None if it is.

        Returns
        -------
        str or None
            ``'status_step_ahead'`` (beyond the step last published, or before the
            first), ``'status_step_behind'`` (below the robot's last counted report).
        """
        if self.step is None or step > self.step:
            return 'status_step_ahead'
        last = self.reported_step[robot]
        if last is not None and step < last:
            return 'status_step_behind'
        return None

    def reported(self, robot, step):
        """Record a robot's report; True when it had been unresponsive until now."""
        self.reported_step[robot] = step
        self._settle()
        if robot in self.unresponsive:
            self.unresponsive.discard(robot)
            return True
        return False

    def can_publish(self):
        """True while fewer than ``window`` steps are outstanding."""
        return len(self.outstanding) < self.window

    def awaited(self):
        """Robots that have not yet reported the step last published, in order."""
        return [] if self.step is None else self._awaited_for(self.step)

    def overdue(self, now_s):
        """Robots awaited for the oldest outstanding step for longer than the timeout.

        They are declared unresponsive, which releases the steps only they held.
        """
        if not self.outstanding or now_s - self.outstanding[0][1] < self.timeout_s:
            return []
        late = self._awaited_for(self.outstanding[0][0])
        self.unresponsive.update(late)
        self._settle()
        return late

    def _awaited_for(self, step):
        return [robot for robot, reported in self.reported_step.items()
                if robot not in self.unresponsive and (reported is None or reported < step)]

    def _settle(self):
        """Forget the outstanding steps that no responsive robot still owes."""
        while self.outstanding and not self._awaited_for(self.outstanding[0][0]):
            self.outstanding.popleft()


class ReportLags:
    """How long each robot took to report each step: from the step's publication to the
    first report of it (wall time, as the feeder sees both), and which steps it never
    reported. A free-running robot more than a period behind is not keeping real time.
    The first ``warm_up_steps`` steps published carry the start's one-off costs (first
    calls, first samples on each topic): they are summed up apart.

    Parameters
    ----------
    robots : sequence of str
    warm_up_steps : int
    """

    def __init__(self, robots, warm_up_steps=WARM_UP_STEPS):
        self.warm_up_steps = warm_up_steps
        self.published_at = {}  # step -> (how many were published before, time [s])
        self.lags = {robot: [] for robot in robots}  # [(warm-up step?, lag [s])], per report
        self.last = {robot: None for robot in robots}  # the robot's newest step reported

    def published(self, step, now_s):
        self.published_at.setdefault(step, (len(self.published_at), now_s))

    def reported(self, robot, step, now_s):
        """A report counted by :class:`Lockstep`; a repeat or a step never published is not
        a lag."""
        if step not in self.published_at or (self.last[robot] is not None
                                             and step <= self.last[robot]):
            return
        self.last[robot] = step
        index, published_s = self.published_at[step]
        self.lags[robot].append((index < self.warm_up_steps, now_s - published_s))

    def summary(self):
        """Per robot: ``reported`` (steps), ``unreported`` (steps published, never
        reported), the lag's ``median_ms``, ``p99_ms`` and ``max_ms`` after the warm-up
        (None without such a report), and ``warm_up_max_ms``, the longest in the warm-up."""
        published = len(self.published_at)
        result = {}
        for robot, lags in self.lags.items():
            ms = 1e3 * np.array([lag for warm_up, lag in lags if not warm_up])
            warm_up = [1e3 * lag for warm_up, lag in lags if warm_up]
            figures = np.percentile(ms, [50, 99]).tolist() + [ms.max()] if ms.size else [None] * 3
            figures.append(max(warm_up) if warm_up else None)
            result[robot] = {'reported': len(lags), 'unreported': published - len(lags),
                             **{key: None if value is None else round(float(value), 3)
                                for key, value in zip(('median_ms', 'p99_ms', 'max_ms',
                                                       'warm_up_max_ms'), figures)}}
        return result
