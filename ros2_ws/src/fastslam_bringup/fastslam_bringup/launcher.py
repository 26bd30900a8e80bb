"""Starting and stopping node processes (the runner's and the tests' launcher).

Each node runs in its own session, hence its own process group, and is stopped by
signalling the whole group: ``ros2 run`` and wrapper scripts do not forward signals.
A command prefix per process name runs a node elsewhere or otherwise, e.g.
``ip netns exec robot1`` (another network namespace) or ``taskset -c 1``: the prefix
must exec the command (as ``ip netns exec``, ``nice``, ``taskset`` and ``env`` do), so
that signalling the group reaches the node.

A node does not outlive the process that started it: each is started through a tiny
guard (:data:`EXIT_WITH_PARENT`, a ``python -S -c`` that execs the command) that asks Linux
for SIGTERM when its parent dies (``prctl(PR_SET_PDEATHSIG)``), so a runner killed by
SIGKILL, the out-of-memory killer or a closed terminal takes its nodes with it, and the
recorder closes its bag as on any SIGTERM. The signal is tied to the thread that started
the process: start nodes from a thread that lives as long as they should (the main one).
The guard survives the command prefix's exec (not a set-user-ID one's).

Peak memory is each process's ``VmHWM`` (peak resident set size since its exec), sampled
from ``/proc/<pid>/status`` by a background thread. ``ru_maxrss`` of ``os.wait4`` would
not do: Linux carries the parent's peak across fork and exec into it, so every child of
a large process (a test session, a runner holding a bag) would report the parent's. The
same thread samples each process's CPU time (user + system, all its threads, from
``/proc/<pid>/stat``) and the whole machine's (``/proc/stat``), so that the CPU a process spent in an interval of the run
(:meth:`Launcher.cpu_seconds_between`, e.g. the stepping, without the start-up's imports) is
known without a profiler.
"""
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
from ament_index_python.packages import PackageNotFoundError, get_package_prefix
from fastslam_util.dds import dds_environment

MEMORY_SAMPLE_PERIOD_S = 0.05
CLOCK_TICKS_PER_S = os.sysconf('SC_CLK_TCK')  # the unit of /proc/<pid>/stat's CPU times
# argv: PARENT_PID COMMAND...: SIGTERM to this process once its parent dies, then exec COMMAND.
EXIT_WITH_PARENT = '''
import ctypes, os, signal, sys
PR_SET_PDEATHSIG = 1
if ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
    sys.exit('exit_with_parent: prctl: ' + os.strerror(ctypes.get_errno()))
if os.getppid() != int(sys.argv[1]):
    sys.exit('exit_with_parent: the parent died before its child started')
os.execvp(sys.argv[2], sys.argv[2:])
'''


def executable(package, name):
    """Path of an installed executable, where ``ros2 run package name`` finds it."""
    try:
        path = Path(get_package_prefix(package), 'lib', package, name)
    except PackageNotFoundError as error:
        raise FileNotFoundError(f'package {package} is not installed (source setup_env.bash)') \
            from error
    if not path.is_file():
        raise FileNotFoundError(f'{path} does not exist: is the workspace built?')
    return str(path)


class Launcher:
    """Node processes of one run, each with its log file in ``log_dir``.

    Parameters
    ----------
    log_dir : path-like
        Where ``<name>.log`` gets each process's stdout and stderr.
    env : dict, optional
        Environment of the processes; default the current one. Either way it loads the
        nodes' Fast DDS profile unless it names its own (fastslam_util.dds).
    prefixes : dict, optional
        Command prefix (a list of arguments) per process name, put before its ``argv``;
        the key ``'*'`` applies to every process without one of its own.
    exit_with_parent : bool
        Start every process through the guard that ends it when this process dies
        (default; Linux only).
    """

    def __init__(self, log_dir, env=None, prefixes=None, exit_with_parent=True):
        self.exit_with_parent = exit_with_parent and sys.platform.startswith('linux')
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dds_environment(env)
        self.prefixes = {name: [str(a) for a in prefix]
                         for name, prefix in (prefixes or {}).items()}
        self.processes = {}
        self.peak_memory_kb = {}  # name -> peak resident set size [KiB] seen so far
        self.cpu_samples = {}  # name -> [(monotonic time [s], CPU time [s])], while it runs
        self.machine_cpu_samples = []  # [(monotonic time [s], the machine's busy CPU [s])]
        self._sampler = None  # the thread sampling peak memory while anything runs
        self._sampler_lock = threading.Lock()

    def command(self, name, argv):
        """The command line that :meth:`start` runs for process ``name``."""
        prefix = self.prefixes.get(name, self.prefixes.get('*', []))
        return [*prefix, *(str(a) for a in argv)]

    def start(self, name, argv, extra_env=None):
        """Start ``argv`` (after the process's prefix) as process ``name`` in a new group."""
        env = dict(self.env, **(extra_env or {}))
        command = self.command(name, argv)
        if self.exit_with_parent:
            command = [sys.executable, '-S', '-c', EXIT_WITH_PARENT, str(os.getpid()), *command]
        with open(self.log_path(name), 'wb') as log:
            process = subprocess.Popen(command, env=env, stdout=log,
                                       stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                       start_new_session=True)
        self.processes[name] = process
        with self._sampler_lock:
            if self._sampler is None:
                self._sampler = threading.Thread(target=self._sample, daemon=True)
                self._sampler.start()
        return process

    def _sample(self):
        """Keep each running process's VmHWM in :attr:`peak_memory_kb` and its CPU time in
        :attr:`cpu_samples` while any runs."""
        while True:
            running = False
            for name, process in list(self.processes.items()):
                peak = peak_resident_kb(process.pid) if process.returncode is None else None
                if peak is not None:
                    running = True
                    self.peak_memory_kb[name] = max(peak, self.peak_memory_kb.get(name, 0))
                    cpu_s = cpu_seconds(process.pid)
                    if cpu_s is not None:
                        self.cpu_samples.setdefault(name, []).append((time.monotonic(), cpu_s))
            self.machine_cpu_samples.append((time.monotonic(), machine_cpu_seconds()))
            with self._sampler_lock:
                if not running:
                    self._sampler = None
                    return
            time.sleep(MEMORY_SAMPLE_PERIOD_S)

    def cpu_seconds_between(self, name, start_s, end_s):
        """CPU time [s] process ``name`` spent between two ``time.monotonic()`` instants,
        from the samples either side of each (every MEMORY_SAMPLE_PERIOD_S); None if the
        samples do not cover the interval."""
        return _between(self.cpu_samples.get(name, []), start_s, end_s)

    def machine_cpu_seconds_between(self, start_s, end_s):
        """As :meth:`cpu_seconds_between`, the CPU time every process of the machine spent
        (this run's and any other work's), while any process of this launcher ran."""
        return _between(self.machine_cpu_samples, start_s, end_s)

    def log_path(self, name):
        return self.log_dir / f'{name}.log'

    def output(self, process):
        """Everything a process (given by name or as returned by :meth:`start`) printed."""
        name = next((n for n, p in self.processes.items() if p is process), process)
        return self.log_path(name).read_text(errors='replace')

    def poll(self, name):
        """Exit code of a process, or None while it runs (see :meth:`wait`)."""
        return self.wait(name, timeout_s=0.0)

    def wait(self, name, timeout_s=None):
        """Wait for a process to exit and reap it.

        Parameters
        ----------
        name : str
            A process started by :meth:`start`.
        timeout_s : float, optional
            Give up after this long [s]; default: wait as long as it takes.

        Returns
        -------
        int or None
            The exit code (negative: the signal that ended it), None on timeout.
        """
        try:
            return self.processes[name].wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    @staticmethod
    def signal_group(process, sig):
        """Send ``sig`` to the process's whole group."""
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            pass

    def stop(self, name, timeout_s=10.0, sig=signal.SIGINT):
        """Signal a process group, wait, SIGKILL it if still alive; returns the exit code."""
        process = self.processes[name]
        if self.poll(name) is None:
            self.signal_group(process, sig)
            if self.wait(name, timeout_s) is None:
                self.signal_group(process, signal.SIGKILL)
                self.wait(name)
        return process.returncode

    def stop_many(self, names, timeout_s=10.0, sig=signal.SIGINT):
        """Signal several process groups at once, wait for all (``timeout_s`` in all),
        SIGKILL those still alive; returns ``{name: exit code}``."""
        names = [name for name in names if name in self.processes]
        for name in names:
            if self.poll(name) is None:
                self.signal_group(self.processes[name], sig)
        deadline = time.monotonic() + timeout_s
        for name in names:
            if self.wait(name, max(deadline - time.monotonic(), 0.0)) is None:
                self.signal_group(self.processes[name], signal.SIGKILL)
                self.wait(name)
        return {name: self.processes[name].returncode for name in names}

    def running(self):
        """Names of the processes still running."""
        return [name for name in self.processes if self.poll(name) is None]

    def stop_all(self, timeout_s=10.0):
        self.stop_many(reversed(list(self.processes)), timeout_s)


def _between(samples, start_s, end_s):
    """The growth of a sampled [(time, value)] series between two instants, interpolated;
    None if the samples do not cover them."""
    if not samples or samples[0][0] > start_s or samples[-1][0] < end_s:
        return None
    times = [t for t, _ in samples]
    values = [v for _, v in samples]
    return float(np.interp(end_s, times, values) - np.interp(start_s, times, values))


def machine_cpu_seconds():
    """CPU time [s] the machine's cores were busy since boot (/proc/stat: all but idle and
    waiting for I/O), summed over the cores."""
    with open('/proc/stat') as stat:
        ticks = [int(v) for v in stat.readline().split()[1:]]
    return (sum(ticks) - ticks[3] - ticks[4]) / CLOCK_TICKS_PER_S


def cpu_seconds(pid):
    """User + system CPU time [s] of a running process, all threads; None once it exited."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            fields = stat.read().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_PER_S


def peak_resident_kb(pid):
    """VmHWM [KiB] of a running process; None once it has exited (or has no memory map)."""
    try:
        with open(f'/proc/{pid}/status') as status:
            for line in status:
                if line.startswith('VmHWM:'):
                    return int(line.split()[1])
    except OSError:
        pass
    return None
