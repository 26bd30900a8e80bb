"""Process supervision of a run: start every node, follow the run, stop everything.

:func:`execute` starts the recorder, the broker and the robots through a
:class:`~fastslam_bringup.launcher.Launcher`, configures and then activates the managed
ones (the broker and the robots, started with ``autostart: false``) as a lifecycle manager
does (:func:`bring_up`), starts the feeder (simulator or bag player) once they are active,
echoes its progress until it exits (:func:`follow_run`), and stops the rest;
:class:`StopRequest` turns SIGINT, SIGTERM and SIGHUP into a request to stop and keep what
ran.
"""
import json
import os
import shlex
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path

from fastslam_bag.bag_io import BagError, topic_counts

from .launcher import Launcher, executable
from .run_console import say
from .run_graph import DomainWatch
from .run_plan import RunError, parameter_arguments, write_parameters

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
LIVE_SERVER_LINE = 'Foxglove WebSocket server on '  # foxglove_live's line with its address
HEARTBEAT_S = 4.0  # the runner prints a line at least this often [s]


class StopRequest:
    """SIGINT, SIGTERM and SIGHUP while a run is in progress: the first asks the run to stop
    and keep what it has (the nodes are stopped, the bag closed, the steps so far evaluated);
    a second stops at once (KeyboardInterrupt). Only the main thread can take signals;
    elsewhere this is inert."""

    def __init__(self):
        self.signal_name = None
        self.count = 0
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            for signum in STOP_SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)

    def _handle(self, signum, frame):
        self.count += 1
        if self.count == 1:
            self.signal_name = signal.Signals(signum).name
            return
        raise KeyboardInterrupt

    @property
    def requested(self):
        return self.count > 0

    @property
    def exit_status(self):
        return 128 + getattr(signal, self.signal_name or 'SIGINT')

    def restore(self):
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}


class ForeignNodes(RunError):
    """Nodes of another run on the run's domain: the run stopped, its bag is not kept."""


def execute(plan, out, stop, timeout_s, domain):
    """Start every process on ROS domain ``domain``, follow the run, stop everything;
    returns run info.

    A stop request or ``timeout_s`` (the whole run's) stops the feeder early: the rest is
    stopped as after the last step, and the info says ``interrupted``. Nodes of another run
    on the domain (fastslam_bringup.run_graph), seen before the first step, during the run
    or once the bag is closed, stop it: ForeignNodes. The working folder (parameter files,
    logs before the bag folder exists) is in the system's temporary folder and is removed
    whatever happens; the logs end up in ``out/logs``.
    """
    work = Path(tempfile.mkdtemp(prefix='fastslam_run_'))
    launcher = Launcher(work / 'logs', env=dict(os.environ, ROS_DOMAIN_ID=str(domain)),
                        prefixes=plan.node_prefixes)
    nodes = plan.nodes(bag=out, timing_file=work / 'timing.json')
    try:
        watch = DomainWatch(domain, nodes, plan.external)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    parameters = {node.name: node.parameters for node in nodes}
    feeder = nodes[-1].executable
    started = time.monotonic()
    feeder_code = recorder_code = bring_up_s = None
    interrupted = None
    logs = work / 'logs'
    try:
        started_nodes = [node.name for node in nodes[:-1] if node.name not in plan.external]
        say(f'starting {", ".join(started_nodes)} and the {feeder}'
            + (f'; {", ".join(plan.external)} elsewhere' if plan.external else ''))

        def start(node):
            argv = [executable(node.package, node.executable), '--ros-args',
                    *(['-r', f'__ns:=/{node.namespace}'] if node.namespace else [])]
            if node.name in plan.external:
                say(f'start {node.name} on its machine with ROS_DOMAIN_ID={domain}, within '
                    f'{plan.options.startup_timeout_s:g} s:\n  '
                    f'{shlex.join([*argv, *parameter_arguments(node.parameters)])}')
            else:
                launcher.start(node.name, [*argv, '--params-file', write_parameters(
                    work / f'{node.name}.yaml', node.parameters)])
        for node in nodes[:-1]:
            start(node)
        # The feeder starts once the managed nodes are active: its first step waits for their
        # subscriptions, which configure makes, and inputs that reach an inactive node are lost.
        interrupted = bring_up(launcher, watch, [node for node in nodes if node.managed], stop,
                               out, plan.options.startup_timeout_s, started, timeout_s)
        bring_up_s = time.monotonic() - started
        if interrupted:
            say(f'{interrupted}: stopping before the {feeder} starts')
        else:
            say(f'starting the {feeder}')
            start(nodes[-1])
            interrupted = follow_run(launcher, feeder, timeout_s, started, stop, out, watch)
            if interrupted:
                say(f'{interrupted}: stopping the {feeder}, keeping the steps so far')
                launcher.stop('feeder', timeout_s=15.0)
            feeder_code = launcher.wait('feeder')
        others = [name for name in launcher.processes if name not in ('feeder', 'recorder')]
        if others:
            say(f'stopping {", ".join(others)}')
            launcher.stop_many(others)
        say('stopping the recorder (it closes the bag)')
        recorder_code = launcher.stop('recorder', timeout_s=60.0)
        check_domain(watch, out)
        if plan.external:
            say(f'the run is over: stop {", ".join(plan.external)} on '
                f'{"its machine" if len(plan.external) == 1 else "their machines"}')
        timing_path = work / 'timing.json'
        timing = json.loads(timing_path.read_text()) if timing_path.is_file() else None
    finally:
        launcher.stop_all()
        watch.close()
        if launcher.processes:  # keep the logs, even of a run that failed before its bag
            out.mkdir(parents=True, exist_ok=True)
            logs = Path(shutil.move(str(work / 'logs'), out / 'logs'))
        shutil.rmtree(work, ignore_errors=True)
    if not interrupted and feeder_code != 0:
        raise RunError(f'the {feeder} failed (exit {feeder_code}): '
                       f'{telling_line(logs / "feeder.log")} (see {logs}/feeder.log)')
    if recorder_code != 0:
        raise RunError(f'the recorder failed (exit {recorder_code}): see {logs}/recorder.log')
    if timing is None and not interrupted:
        raise RunError(f'the {feeder} wrote no timing (exit {feeder_code}): see '
                       f'{logs}/feeder.log')
    if timing is None:  # stopped before it could take the signal (still starting)
        timing = {'steps': recorded_steps(out, plan.robots), 'last_step': None,
                  'startup_s': time.monotonic() - started, 'stepping_s': 0.0,
                  'rejected_statuses': {}}
    window = timing.pop('stepping_window_monotonic_s', None)
    stepping_cpu = {name: launcher.cpu_seconds_between(name, *window) for name in
                    launcher.processes} if window else {}
    return {'wall_s': time.monotonic() - started, 'bring_up_s': _rounded(bring_up_s),
            'parameters': parameters,
            'peak_memory_mb': {name: round(kb / 1024, 1)
                               for name, kb in launcher.peak_memory_kb.items()},
            'stepping_cpu_s': {name: round(cpu_s, 3) for name, cpu_s in stepping_cpu.items()
                               if cpu_s is not None},
            'machine_stepping_cpu_s': _rounded(launcher.machine_cpu_seconds_between(*window)
                                               if window else None),
            **timing, 'interrupted': interrupted}


def _rounded(value, digits=3):
    return None if value is None else round(value, digits)


class _BringUpStopped(Exception):
    """A stop request (or the run's timeout) during :func:`bring_up`: why."""


def bring_up(launcher, watch, managed, stop, out, startup_timeout_s, started, timeout_s):
    """Configure every managed node, then activate every one, as a lifecycle manager does
    (nav2's, slam_toolbox's): over their lifecycle services, from the runner's watch node.

    Each transition waits for its node's service and answer within what is left of
    ``startup_timeout_s``, while the runner keeps watching: a stop request or the run's
    ``timeout_s`` ends the bring-up (returns why, as :func:`follow_run`); a process that
    dies, or another run's nodes on the domain, fail it. Returns None once every managed
    node is active.

    Raises
    ------
    RunError
        A node that failed a transition (its last error line says why, e.g. a bad
        parameter at configure), did not come up within ``startup_timeout_s``, or died.
    """
    if not managed:
        return None
    # (Here, not at the top: rclpy loads the rmw, which a bad environment makes exit.)
    from fastslam_util.lifecycle import TransitionFailed
    names = ', '.join(node.name for node in managed)
    deadline = time.monotonic() + startup_timeout_s
    waiting = {'node': None, 'transition': None, 'said': time.monotonic(), 'checked': 0.0}

    def check(_full_name, now_or_never=False):
        now = time.monotonic()
        if stop.requested:
            raise _BringUpStopped(f'{stop.signal_name} received')
        if now - started > timeout_s:
            raise _BringUpStopped(f'the run took longer than --timeout-s {timeout_s:g} s')
        if now - waiting['checked'] < 0.25 and not now_or_never:
            return
        waiting['checked'] = now
        check_domain(watch, out)
        dead = [name for name in launcher.processes if launcher.poll(name) is not None]
        if dead:
            name = dead[0]
            raise RunError(f'{name} exited during the start-up (exit {launcher.poll(name)}): '
                           f'{telling_line(launcher.log_path(name))} '
                           f'(see {out / "logs" / (name + ".log")})')
        if now - waiting['said'] >= HEARTBEAT_S:
            say(f'{now - started:.0f} s: waiting for {waiting["node"]} to '
                f'{waiting["transition"]} ({", ".join(launcher.running())} running)')
            waiting['said'] = now

    for transition in ('configure', 'activate'):
        say(f'{transition[:-1]}ing {names} (lifecycle)')
        for node in managed:
            waiting.update(node=node.name, transition=transition)
            try:
                watch.change_states([node.node_name], [transition],
                                    max(deadline - time.monotonic(), 1.0), check)
            except _BringUpStopped as stopped:
                return str(stopped)
            except TransitionFailed as failed:
                log = out / 'logs' / f'{node.name}.log'
                if failed.kind == 'unexpected_state':
                    # Not the node the run started (which starts unconfigured, and is not
                    # asked twice): another of its name, which the graph shows once this
                    # run's own joins it (ForeignNodes), or a node of that name left running.
                    try:
                        while time.monotonic() < deadline:
                            check(node.node_name, now_or_never=True)
                            time.sleep(0.1)
                    except _BringUpStopped as stopped:
                        return str(stopped)
                    raise RunError(f'{node.name} is not the node this run started: '
                                   f'{node.node_name} answered {failed.reason} (another '
                                   f'node of that name on ROS domain {watch.domain}?)') from None
                if failed.kind == 'no_service':
                    raise RunError(f'{node.name} did not come up within --startup-timeout-s '
                                   f'{startup_timeout_s:g} s (no lifecycle service '
                                   f'{node.node_name}/change_state; see {log})') from None
                raise RunError(f'{node.name} failed to {transition}: '
                               f'{_failure_reason(failed, launcher.log_path(node.name))} '
                               f'(see {log})') from None
    say(f'{names} active')
    return None


def _failure_reason(failed, log_path):
    """Why a node failed a transition: for one it refused, the node's last error line
    (without its level, time and name), else what the lifecycle client saw."""
    if failed.kind == 'refused':
        line = telling_line(log_path)
        if line.startswith('[ERROR]'):
            _, _, text = line.partition(']: ')
            text = text.strip()
            if failed.transition and text.startswith(f'{failed.transition}: '):
                text = text[len(failed.transition) + 2:]
            return f'{text} ({failed.reason})'
    return failed.reason


def _feeder_line(line):
    """The text of a feeder log line worth showing, or None."""
    _, separator, text = line.partition(']: ')  # after '[LEVEL] [time] [node]: '
    text = text.strip() if separator else line.strip()
    if text.startswith('progress: '):
        return text[len('progress: '):]
    if (text.startswith(('done:', 'replaying', 'scenario ')) or 'going on without' in text
            or line.startswith(('[ERROR]', '[WARN]'))):
        return text
    return None


def check_domain(watch, out):
    """Raise ForeignNodes if another run's nodes are on the watched domain."""
    found = watch.foreign()
    if found:
        raise ForeignNodes(f'ROS domain {watch.domain} has nodes of another run: '
                           f'{", ".join(found)}; stopped, no bag kept (logs in {out / "logs"})')


def live_view(launcher):
    """``ws://HOST:PORT`` once the run's foxglove_live serves it, else None."""
    if 'foxglove_live' not in launcher.processes:
        return None
    _, found, rest = launcher.output('foxglove_live').partition(LIVE_SERVER_LINE)
    return rest.split()[0] if found and rest.strip() else None


def follow_run(launcher, feeder_name, timeout_s, started, stop, out, watch):
    """Echo the feeder's progress until it exits; a line at least every HEARTBEAT_S, and
    the live view's address once it is up.

    Returns None once the feeder exited by itself, else why the run is to stop early: the
    signal received, or the timeout. A node that dies during the run fails it (RunError),
    another run's nodes on the domain stop it (ForeignNodes).
    """
    shown = 0
    last_said = time.monotonic()
    last_text = None
    live = None
    while launcher.wait('feeder', 0.2) is None:
        now = time.monotonic()
        check_domain(watch, out)
        if live is None:
            live = live_view(launcher)
            if live is not None:
                say(f'live view: {live} (Foxglove)')
        if stop.requested:
            return f'{stop.signal_name} received'
        if now - started > timeout_s:
            return f'the run took longer than --timeout-s {timeout_s:g} s'
        dead = [name for name in launcher.processes
                if name != 'feeder' and launcher.poll(name) is not None]
        if dead:
            name = dead[0]
            raise RunError(f'{name} exited during the run (exit {launcher.poll(name)}): '
                           f'{telling_line(launcher.log_path(name))} '
                           f'(see {out / "logs" / (name + ".log")})')
        lines = launcher.output('feeder').splitlines()
        for line in lines[shown:]:
            text = _feeder_line(line)
            if text is not None:
                say(f'{feeder_name}: {text}')
                last_said, last_text = now, text
        shown = len(lines)
        if now - last_said >= HEARTBEAT_S:
            if last_text is None:
                state = (f'waiting for the nodes to start ({", ".join(launcher.running())} '
                         'running)')
            elif last_text.startswith('done:'):
                state = (f'the {feeder_name} is finishing (its subscribers acknowledge the '
                         'last messages)')
            else:
                state = f'waiting for the {feeder_name} (last: {last_text})'
            say(f'{now - started:.0f} s: {state}')
            last_said = now
    if live is None and live_view(launcher) is not None:  # (a run shorter than its start)
        say(f'live view: {live_view(launcher)} (Foxglove)')
    return None


def telling_line(log_path):
    """The line of a node's log that says why it failed: its last error, else its last line."""
    try:
        lines = log_path.read_text(errors='replace').strip().splitlines()
    except OSError:
        return '(no log)'
    errors = [line for line in lines if line.startswith('[ERROR]')]
    return (errors or lines or [''])[-1]


def recorded_steps(out, robots):
    """Steps whose observations the bag in ``out`` holds (the most of any robot)."""
    try:
        counts = topic_counts(out)
    except BagError:
        return 0
    return max((counts.get(f'/{robot}/landmark_observations', 0) for robot in robots), default=0)
