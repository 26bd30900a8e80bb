"""A node's health on ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``), once a second.

As ``diagnostic_updater`` does it: one ``DiagnosticStatus`` per node and task, named
``<node>: <task>``, with its level (OK, WARN, ERROR), a message that gives the reasons of
the level, and key-values of the figures behind them, so that ``rqt_robot_monitor``,
Foxglove's diagnostics panel and ``ros2 topic echo /diagnostics`` show it. The period runs
on a steady clock (a simulated clock may run much faster, or stand still); the header
carries the node clock's time.

:class:`Health` collects one report; the nodes' ``health()`` methods fill it from their
counters (what their docstrings and docs/nodes.md list).
"""
import collections

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Header

from .qos import reliable_keep_last

DIAGNOSTICS_TOPIC = '/diagnostics'
PERIOD_S = 1.0
# Volatile, as diagnostic_updater's; deep enough for a few seconds of every node's reports.
DIAGNOSTICS_QOS = reliable_keep_last(100)
OK, WARN, ERROR = (int.from_bytes(level, 'little') for level in (
    DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR))
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}


class Health:
    """One report: the level is the worst of the reasons given; values keep their order."""

    def __init__(self):
        self.level = OK
        self.reasons = []  # (level, text)
        self.values = collections.OrderedDict()

    def warn(self, text):
        self._add(WARN, text)

    def error(self, text):
        self._add(ERROR, text)

    def _add(self, level, text):
        self.level = max(self.level, level)
        self.reasons.append((level, text))

    def at_least(self, count, warn_at, error_at, text):
        """WARN when ``count`` reaches ``warn_at``, ERROR at ``error_at``: ``text`` after
        the count."""
        if count >= error_at:
            self.error(f'{count} {text}')
        elif count >= warn_at:
            self.warn(f'{count} {text}')

    def value(self, key, value):
        self.values[key] = value

    def message(self, ok_message):
        """The reasons, worst first ('; '-separated), or ``ok_message``."""
        if not self.reasons:
            return ok_message
        return '; '.join(text for _, text in sorted(self.reasons, key=lambda r: -r[0]))

    def status(self, name, hardware_id, ok_message):
        return DiagnosticStatus(
            level=bytes([self.level]), name=name, hardware_id=hardware_id,
            message=self.message(ok_message),
            values=[KeyValue(key=key, value=format_value(value))
                    for key, value in self.values.items()])


def format_value(value):
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, (list, tuple)):
        return ','.join(map(str, value))
    return str(value)


def counts_text(counts):
    """``reason (n), ...`` of a counter, largest first."""
    return ', '.join(f'{reason} ({count})' for reason, count in counts.most_common())


class DiagnosticsPublisher:
    """Publishes ``report()``'s :class:`Health` for ``node`` every ``period_s`` [s].

    Parameters
    ----------
    node : rclpy.node.Node
    task : str
        What the status is of (the part of the name after the node's name).
    hardware_id : str
    report : callable
        ``report() -> (Health, ok_message)``.
    more : callable, optional
        ``more() -> [(task, hardware_id, Health, ok_message)]``: statuses of further tasks
        (e.g. one per robot the node follows), in the same array.
    """

    def __init__(self, node, task, hardware_id, report, period_s=PERIOD_S, more=None):
        self.node = node
        self.node_name = node.get_fully_qualified_name().lstrip('/')
        self.name = f'{self.node_name}: {task}'
        self.hardware_id = hardware_id
        self.report = report
        self.more = more
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                               DIAGNOSTICS_QOS)
        self.timer = node.create_timer(period_s, self.publish,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self):
        health, ok_message = self.report()
        self._publish([health.status(self.name, self.hardware_id, ok_message)]
                      + self._more_statuses())
        return health

    def publish_more(self):
        """Publish the further tasks' statuses now, alone (a change worth telling at once,
        as diagnostic_updater's ``force_update``)."""
        self._publish(self._more_statuses())

    def _more_statuses(self):
        return [health.status(f'{self.node_name}: {task}', hardware_id, ok_message)
                for task, hardware_id, health, ok_message in (self.more() if self.more else ())]

    def _publish(self, statuses):
        header = Header(stamp=self.node.get_clock().now().to_msg())
        self.publisher.publish(DiagnosticArray(header=header, status=statuses))
