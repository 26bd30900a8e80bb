"""Fixtures shared by every test of the workspace: DDS isolation and node processes.

Every test that starts nodes gets its own ROS_DOMAIN_ID with discovery limited to this
host, so parallel runs and other DDS programs on the machine cannot cross-talk.
"""
import os
import random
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


def _isolated_env():
    """Environment for node processes: a domain of their own, localhost discovery only."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(_fresh_domain_id())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture
def ros_env():
    """A test's own ROS domain (see _isolated_env)."""
    return _isolated_env()


@pytest.fixture(scope='module')
def module_ros_env():
    """A domain shared by the runs of a module-scoped fixture."""
    return _isolated_env()


@pytest.fixture
def nodes(ros_env, tmp_path):
    """A :class:`fastslam_sim.launcher.Launcher` on the test's own domain; logs in tmp_path.

    ``nodes.start(name, argv)`` starts a process in its own group; all are stopped at teardown.
    """
    from fastslam_sim.launcher import Launcher  # here: core tests run without the workspace
    launcher = Launcher(tmp_path / 'logs', ros_env)
    yield launcher
    launcher.stop_all()
