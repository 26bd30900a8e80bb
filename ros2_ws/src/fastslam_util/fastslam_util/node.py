"""The ``main()`` of every node: help, signal-and-acknowledge shutdown, exit status.

SIGINT and SIGTERM are handled here, not by rclpy, whose handler shuts the context down
at once: what a lagging subscriber (a recorder) has not acknowledged yet would die with
the process. So a node stops spinning at the first signal, waits up to ``ACK_TIMEOUT_S``
for its subscribers to acknowledge what it sent, and exits 0. A node that ends itself
(a feeder after its last step) sets its ``exit_status`` in a callback: the loop ends there
(a ``SystemExit`` from a callback would be logged as a fatal error by the executor).

With ``FASTSLAM_PROFILE_DIR`` set, the spin loop runs under cProfile, timed by the main
thread's CPU time, and its statistics go to ``<dir>/<node's full name>.prof`` at exit, with
the loop's wall time, the process's and the main thread's CPU time beside them (``.times``):
what tools/bench_fusion_loop.py breaks a step's time down from.
"""
import argparse
import cProfile
import json
import math
import os
import signal
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from .dds import use_profile

PROFILE_DIR_VARIABLE = 'FASTSLAM_PROFILE_DIR'

SPIN_TIMEOUT_S = 0.1  # also how soon a stop signal is acted on
ACK_TIMEOUT_S = 5.0  # at most this long [s] for subscribers to acknowledge, at exit
LOG_THROTTLE_S = 5.0  # at most one rejection line per period


class StopSignals:
    """Counts the SIGINT and SIGTERM received since it was made."""

    def __init__(self):
        self.count = 0
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._handle)

    def _handle(self, signum, frame):
        self.count += 1


class Throttle:
    """Says yes at most once per period of steady time (for logging a flood of bad input:
    rclpy's own ``throttle_duration_sec`` costs ~2 ms a call in caller inspection)."""

    def __init__(self, period_s=LOG_THROTTLE_S):
        self.period_s = period_s
        self.last = -math.inf

    def ready(self):
        """True if a period has passed since the last True."""
        now = time.monotonic()
        if now - self.last < self.period_s:
            return False
        self.last = now
        return True


def wait_for_acknowledgements(node, timeout_s=ACK_TIMEOUT_S):
    """Wait until every subscriber acknowledged what ``node`` published, ``timeout_s`` at most."""
    deadline = time.monotonic() + timeout_s
    for publisher in node.publishers:
        publisher.wait_for_all_acked(Duration(seconds=max(deadline - time.monotonic(), 0.0)))


def rcl_reason(error):
    """An rcl error message without the C source locations it ends with."""
    return str(error).split(', at ')[0]


def run_node(node_class, args=None, *, prog, description, epilog=None, expected_errors=(),
             error_status=1, executor_class=EventsExecutor, ack_timeout_s=ACK_TIMEOUT_S,
             after_stop=None, before_destroy=None):
    """Build a node, spin it until a stop signal (or until it exits), shut down cleanly.

    Parameters
    ----------
    node_class : callable
        Builds the node (after ``rclpy.init``).
    args : list of str, optional
        The command line, ``sys.argv`` by default; ``--help`` prints ``description``.
    prog, description, epilog : str
        For the help text.
    expected_errors : tuple of exception types
        Raised by ``node_class`` for bad parameters or input files: logged as one error
        line, the exit status is then ``error_status``.
    executor_class : type
        ``EventsExecutor`` (far less per callback than the default executor; only
        ``spin_once`` with a timeout is used, as its ``spin_until_future_complete`` can hang
        in this rclpy) or ``SingleThreadedExecutor``.
    ack_timeout_s : float
        Wait for acknowledgements after a stop signal; 0: do not wait.
    after_stop : callable, optional
        ``after_stop(node, executor, interrupted)`` after a stop signal, before the wait
        for acknowledgements; ``interrupted()`` is True once a second signal came.
    before_destroy : callable, optional
        ``before_destroy(node)``, always, before the node is destroyed.

    Returns
    -------
    int
        The exit status: 0, ``error_status``, 1 for an unusable ROS command line, or the
        status a node exited with.
    """
    argv = sys.argv if args is None else args
    try:
        argparse.ArgumentParser(prog=prog, description=description, epilog=epilog,
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                ).parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
        use_profile()
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as error:  # rclpy's RCLError, e.g. an unreadable --params-file
        print(f'{prog}: error: {rcl_reason(error)}', file=sys.stderr)
        return 1
    stop = StopSignals()
    try:
        node = node_class()
    except expected_errors as error:
        rclpy.logging.get_logger(prog).error(str(error))
        rclpy.try_shutdown()
        return error_status
    executor = executor_class()
    executor.add_node(node)
    status = 0
    profile = SpinProfile.from_environment(node)
    try:
        with profile:
            while not stop.count and getattr(node, 'exit_status', None) is None:
                executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        if getattr(node, 'exit_status', None) is not None:
            status = node.exit_status
        else:
            if after_stop is not None:
                after_stop(node, executor, lambda: stop.count > 1)
            if ack_timeout_s > 0:
                wait_for_acknowledgements(node, ack_timeout_s)
    except ExternalShutdownException:
        pass
    finally:
        profile.save()
        if before_destroy is not None:
            before_destroy(node)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return status


class SpinProfile:
    """cProfile of a node's spin loop, with its wall and CPU times (module docstring)."""

    CLOCKS = {'wall_s': time.perf_counter, 'cpu_s': time.process_time,
              'thread_cpu_s': time.thread_time}

    def __init__(self, path=None):
        self.path = path
        self.profiler = cProfile.Profile(time.thread_time) if path else None
        self.times = dict.fromkeys(self.CLOCKS, 0.0)

    @classmethod
    def from_environment(cls, node):
        folder = os.environ.get(PROFILE_DIR_VARIABLE)
        if not folder:
            return cls()
        name = node.get_fully_qualified_name().strip('/').replace('/', '.')
        return cls(os.path.join(folder, name))

    def __enter__(self):
        if self.profiler:
            self.started = {name: clock() for name, clock in self.CLOCKS.items()}
            self.profiler.enable()
        return self

    def __exit__(self, *exc):
        if self.profiler:
            self.profiler.disable()
            for name, clock in self.CLOCKS.items():
                self.times[name] += clock() - self.started[name]
        return False

    def save(self):
        """Write ``<path>.prof`` and ``<path>.times`` (JSON: wall_s, cpu_s, thread_cpu_s)."""
        if self.profiler:
            self.profiler.dump_stats(self.path + '.prof')
            with open(self.path + '.times', 'w') as file:
                json.dump(self.times, file)
