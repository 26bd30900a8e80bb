"""Fixtures shared by every test of the workspace: DDS isolation and node processes.

Every test that starts nodes gets its own ROS_DOMAIN_ID with discovery limited to this
host, so parallel runs and other DDS programs on the machine cannot cross-talk.
"""
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent

# Domain ids handed out in this pytest process; Fast DDS maps domains 0..232 to ports.
_used_domains = set()
_domain_rng = random.Random(os.getpid() ^ time.time_ns())

os.environ.setdefault('ROS_PYTHON_CHECK_FIELDS', '1')


def _fresh_domain_id() -> int:
    while True:
        domain = _domain_rng.randint(20, 200)
        if domain not in _used_domains:
            _used_domains.add(domain)
            return domain


@pytest.fixture
def ros_env():
    """Environment for node processes: a domain of their own, localhost discovery only."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(_fresh_domain_id())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


class NodeProcesses:
    """Starts commands in their own process groups and stops whole groups at teardown."""

    def __init__(self, env, log_dir: Path):
        self.env = env
        self.log_dir = log_dir
        self.processes = []

    def start(self, name, argv, extra_env=None):
        env = dict(self.env, **(extra_env or {}))
        log = open(self.log_dir / f'{name}.log', 'wb')
        proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        proc.log_path = log.name
        log.close()
        self.processes.append(proc)
        return proc

    def start_python(self, name, code_or_module_args, extra_env=None):
        return self.start(name, [sys.executable, *code_or_module_args], extra_env)

    @staticmethod
    def signal_group(proc, sig):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass

    def stop(self, proc, timeout_s=10.0):
        """SIGINT the process group, then SIGKILL it if it has not exited in time."""
        if proc.poll() is None:
            self.signal_group(proc, signal.SIGINT)
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.signal_group(proc, signal.SIGKILL)
                proc.wait()
        return proc.returncode

    @staticmethod
    def output(proc) -> str:
        return Path(proc.log_path).read_text(errors='replace')

    def stop_all(self):
        for proc in reversed(self.processes):
            self.stop(proc)


@pytest.fixture
def nodes(ros_env, tmp_path):
    """Start node processes with ``nodes.start(name, argv)``; all are stopped at teardown."""
    launcher = NodeProcesses(ros_env, tmp_path)
    yield launcher
    launcher.stop_all()
