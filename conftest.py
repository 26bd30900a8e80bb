"""Fixtures shared by every test of the workspace: DDS isolation and node processes.

Every test that starts nodes gets its own ROS_DOMAIN_ID with discovery limited to this
host, so parallel runs and other DDS programs on the machine cannot cross-talk.

The ids are drawn from FASTSLAM_TEST_DOMAINS="LO-HI" (inclusive; default 20-200), so that
two test sessions on one machine can be given disjoint ranges.
"""
import collections
import os
import random
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent
# Real data the MRCLAM tests use when it is there (the repository holds none of it).
MRCLAM_DATASET7 = REPO.parent / 'shared' / 'datasets' / 'mrclam' / 'MRCLAM_Dataset7'

# Fast DDS maps domains 0..232 to ports.
DOMAIN_RANGE_VARIABLE = 'FASTSLAM_TEST_DOMAINS'
DEFAULT_DOMAIN_RANGE = (20, 200)
MAX_DOMAIN_ID = 232


def domain_range(text):
    """``(lo, hi)`` of a ``"LO-HI"`` range of ROS domain ids (inclusive); empty: the default.

    Raises
    ------
    ValueError
        Not two integers ``LO-HI`` with ``0 <= LO <= HI <= 232``.
    """
    if text is None or not text.strip():
        return DEFAULT_DOMAIN_RANGE
    low, separator, high = text.strip().partition('-')
    if not (separator and low.strip().isdigit() and high.strip().isdigit()):
        raise ValueError(f'{DOMAIN_RANGE_VARIABLE}={text!r}: expected "LO-HI", two integers, '
                         'e.g. "121-200"')
    low, high = int(low), int(high)
    if not 0 <= low <= high <= MAX_DOMAIN_ID:
        raise ValueError(f'{DOMAIN_RANGE_VARIABLE}={text!r}: need 0 <= LO <= HI <= '
                         f'{MAX_DOMAIN_ID} (Fast DDS maps domains 0..{MAX_DOMAIN_ID} to ports)')
    return low, high


def pytest_configure(config):
    """Check FASTSLAM_TEST_DOMAINS before any test runs: a bad value stops the session."""
    try:
        domain_range(os.environ.get(DOMAIN_RANGE_VARIABLE))
    except ValueError as error:
        raise pytest.UsageError(str(error)) from None


# Domain ids handed out in this pytest process, oldest first. Once every id of the range
# has been handed out, the oldest is handed out again (its test has long finished).
_used_domains = collections.deque()
_domain_rng = random.Random(os.getpid() ^ time.time_ns())

os.environ.setdefault('ROS_PYTHON_CHECK_FIELDS', '1')


def _fresh_domain_id() -> int:
    low, high = domain_range(os.environ.get(DOMAIN_RANGE_VARIABLE))
    free = sorted(set(range(low, high + 1)) - set(_used_domains))
    if free:
        domain = _domain_rng.choice(free)
    else:
        domain = _used_domains.popleft()
    _used_domains.append(domain)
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
    """A :class:`fastslam_bringup.launcher.Launcher` on the test's own domain; logs in tmp_path.

    ``nodes.start(name, argv)`` starts a process in its own group; all are stopped at teardown.
    """
    from fastslam_bringup.launcher import Launcher  # here: core tests run without the workspace
    launcher = Launcher(tmp_path / 'logs', ros_env)
    yield launcher
    launcher.stop_all()
