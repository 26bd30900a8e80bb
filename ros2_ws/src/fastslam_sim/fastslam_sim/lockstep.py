"""Which robots a synchronous step still waits for (ROS-free, shared by simulator and replay).

The publisher of a step waits until every robot has reported it (its status ``step``).
A robot silent for longer than the timeout is declared unresponsive and no longer waited
for, until it reports again.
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
