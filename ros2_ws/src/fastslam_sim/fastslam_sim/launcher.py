"""Starting and stopping node processes (the runner's and the tests' launcher).

Each node runs in its own session, hence its own process group, and is stopped by
signalling the whole group: ``ros2 run`` and wrapper scripts do not forward signals.
A command prefix per process name runs a node elsewhere or otherwise, e.g.
``ip netns exec robot1`` (another network namespace) or ``taskset -c 1``: the prefix
must exec the command (as ``ip netns exec``, ``nice``, ``taskset`` and ``env`` do), so
that signalling the group reaches the node. Processes are reaped with ``os.wait4``,
which also gives each one's peak memory.
"""
import os
import signal
import subprocess
import time
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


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
        Environment of the processes; default the current one.
    prefixes : dict, optional
        Command prefix (a list of arguments) per process name, put before its ``argv``;
        the key ``'*'`` applies to every process without one of its own.
    """

    def __init__(self, log_dir, env=None, prefixes=None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.prefixes = {name: [str(a) for a in prefix]
                         for name, prefix in (prefixes or {}).items()}
        self.processes = {}
        self.peak_memory_kb = {}  # name -> peak resident set size [KiB] of an exited process

    def command(self, name, argv):
        """The command line that :meth:`start` runs for process ``name``."""
        prefix = self.prefixes.get(name, self.prefixes.get('*', []))
        return [*prefix, *(str(a) for a in argv)]

    def start(self, name, argv, extra_env=None):
        """Start ``argv`` (after the process's prefix) as process ``name`` in a new group."""
        env = dict(self.env, **(extra_env or {}))
        with open(self.log_path(name), 'wb') as log:
            process = subprocess.Popen(self.command(name, argv), env=env, stdout=log,
                                       stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                       start_new_session=True)
        self.processes[name] = process
        return process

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
        """Wait for a process to exit and reap it, keeping its peak memory.

        Parameters
        ----------
        name : str
            A process started by :meth:`start`.
        timeout_s : float, optional
            Give up after this long [s]; default: wait as long as it takes.

        Returns
        -------
        int or None
            The exit code (negative: the signal that ended it), None on timeout. Its peak
            resident set size (``ru_maxrss`` of ``os.wait4``) goes to
            :attr:`peak_memory_kb`, unless something else reaped it first.
        """
        process = self.processes[name]
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while process.returncode is None:
            try:
                pid, status, usage = os.wait4(process.pid, os.WNOHANG)
            except ChildProcessError:  # reaped by a direct Popen.wait() or poll()
                return process.wait()
            if pid:
                process.returncode = os.waitstatus_to_exitcode(status)
                self.peak_memory_kb[name] = usage.ru_maxrss
            elif deadline is not None and time.monotonic() >= deadline:
                return None
            else:
                time.sleep(0.02)
        return process.returncode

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

    def stop_all(self, timeout_s=10.0):
        for name in reversed(list(self.processes)):
            self.stop(name, timeout_s)
