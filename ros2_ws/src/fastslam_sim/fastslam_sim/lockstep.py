"""Which robots a synchronous step still waits for (ROS-free, shared by simulator and replay).

The publisher of a step waits until every robot has reported it (its status ``step``).
A robot silent for longer than the timeout is declared unresponsive and no longer waited
for, until it reports again. A report that cannot be true is rejected: a step not yet
published (a forged or stale status would otherwise make the publisher skip ahead), or
a step below one the robot already reported.
"""


class Lockstep:
    """Bookkeeping of the robots' reported steps against the step last published.

    Parameters
    ----------
    robots : sequence of str
        Robots that report.
    timeout_s : float
        How long [s] to wait for a robot before going on without it.
    """

    def __init__(self, robots, timeout_s):
        self.timeout_s = timeout_s
        self.reported_step = {robot: None for robot in robots}
        self.unresponsive = set()
        self.step = None
        self.published_at = None

    def published(self, step, now_s):
        """Step ``step`` went out at time ``now_s`` [s]."""
        self.step, self.published_at = step, now_s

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
        if robot in self.unresponsive:
            self.unresponsive.discard(robot)
            return True
        return False

    def awaited(self):
        """Robots that have not yet reported the step last published, in order."""
        return [robot for robot, step in self.reported_step.items()
                if robot not in self.unresponsive and self.step is not None
                and (step is None or step < self.step)]

    def overdue(self, now_s):
        """Robots awaited for longer than the timeout, now declared unresponsive."""
        if self.published_at is None or now_s - self.published_at < self.timeout_s:
            return []
        late = self.awaited()
        self.unresponsive.update(late)
        return late
