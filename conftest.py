"""Fixtures shared by every test of the workspace: DDS isolation, node processes, the tiers.

Every test that starts nodes gets its own ROS_DOMAIN_ID with discovery limited to this
host, so parallel runs and other DDS programs on the machine cannot cross-talk.

The ids are drawn from FASTSLAM_TEST_DOMAINS="LO-HI" (inclusive; default 20-200), so that
two test sessions on one machine can be given disjoint ranges; under pytest-xdist each
worker draws from a part of the range of its own.

Tiers (docs/testing.md): a test that starts node processes or talks over DDS is marked
``system`` (those using the ros_env, module_ros_env or nodes fixtures are marked here; the
others say so themselves); a long test without DDS is marked ``slow``. ``--fast`` runs the
rest, with DDS made unusable so that an unmarked system test fails instead of running.
Under xdist the tests of a module stay on one worker (their module-scoped runs are made
once), and the tests that share a session-scoped run with another module go with it.
"""
import collections
import os
import random
import subprocess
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


def worker_domain_range(text, worker=None, workers=None):
    """The part of the ``"LO-HI"`` range of ROS domain ids that xdist worker ``worker``
    (``'gw0'``, ``'gw1'``, ...) of ``workers`` draws from: the range cut into ``workers``
    contiguous parts, the first ones one id longer where it does not divide. The whole
    range without xdist.

    Raises
    ------
    ValueError
        A malformed range (as :func:`domain_range`), or fewer ids than workers.
    """
    low, high = domain_range(text)
    if not worker:
        return low, high
    index, count = int(worker.removeprefix('gw')), int(workers)
    size = high - low + 1
    if size < count:
        raise ValueError(f'{DOMAIN_RANGE_VARIABLE}={text!r}: {size} domain ids for {count} '
                         'xdist workers, need at least one each')
    start = low + index * (size // count) + min(index, size % count)
    return start, start + size // count - (index >= size % count)


def _worker_domain_range():
    return worker_domain_range(os.environ.get(DOMAIN_RANGE_VARIABLE),
                               os.environ.get('PYTEST_XDIST_WORKER'),
                               os.environ.get('PYTEST_XDIST_WORKER_COUNT'))


def pytest_addoption(parser):
    parser.addoption('--fast', action='store_true',
                     help='the fast tier: leave out the tests marked system or slow, and make '
                          'DDS unusable (docs/testing.md)')


def pytest_configure(config):
    """Check FASTSLAM_TEST_DOMAINS before any test runs: a bad value stops the session.
    For --fast, make DDS unusable (see fast_tier_without_dds)."""
    try:
        _worker_domain_range()
    except ValueError as error:
        raise pytest.UsageError(str(error)) from None
    if config.getoption('fast'):
        fast_tier_without_dds()


# Domain ids handed out in this pytest process, oldest first. Once every id of the range
# has been handed out, the oldest is handed out again (its test has long finished).
_used_domains = collections.deque()
_domain_rng = random.Random(os.getpid() ^ time.time_ns())

os.environ.setdefault('ROS_PYTHON_CHECK_FIELDS', '1')
try:
    from fastslam_util.dds import use_profile
except ImportError:  # the cores' tests run without the workspace
    pass
else:  # the nodes' DDS timings for this process's own nodes and every process it starts
    use_profile()


def _fresh_domain_id() -> int:
    low, high = _worker_domain_range()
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


# ------------------------------------------------------------------------------- the tiers
SYSTEM_FIXTURES = {'ros_env', 'module_ros_env', 'nodes', 'synchronous_paper_runs'}
# Modules with tests of these run first (xdist hands out work in collection order): the long
# ones, so that no worker is left with one at the end while the others idle.
FIRST = ('system', 'slow')
# Modules marked slow here rather than in themselves (tests/test_consistency.py: offline runs
# of three scenarios over several seeds; its owner may move the mark into it).
SLOW_MODULES = ('tests/test_consistency.py',)
# Tests marked slow here by a fixture they use, in modules being changed elsewhere (their
# owners may move the mark into them): the alignment's Monte Carlo consistency checks, on
# the draws of test_broker_alignment.py's noisy_fits (about 13 s of CPU).
SLOW_FIXTURES = {'ros2_ws/src/landmark_broker/test/test_broker_alignment.py': {'noisy_fits'}}
# Fast DDS maps no port to a domain above MAX_DOMAIN_ID: a participant cannot be created.
NO_DDS_DOMAIN_ID = str(MAX_DOMAIN_ID + 1)


def fast_tier_without_dds():
    """No DDS in the fast tier: a node created in the test process raises, and a node
    process started from it exits at once (Fast DDS: "Calculated port number is too high")."""
    os.environ['ROS_DOMAIN_ID'] = NO_DDS_DOMAIN_ID
    try:
        import rclpy.node
    except ImportError:  # nothing can talk over DDS then
        return

    def refuse(self, *args, **kwargs):
        raise RuntimeError('a ROS node in the fast tier (--fast): the test talks over DDS, '
                           'mark it @pytest.mark.system')
    rclpy.node.Node.__init__ = refuse


def pytest_collection_modifyitems(config, items):
    """Mark system tests by their fixtures; group the tests of a module (and those sharing a
    session-scoped run) for xdist; the system and slow ones first; --fast leaves them out."""
    def long(item):
        return any(item.get_closest_marker(mark) for mark in FIRST)

    xdist = config.pluginmanager.hasplugin('xdist')
    for item in items:
        if SYSTEM_FIXTURES & set(item.fixturenames):
            item.add_marker(pytest.mark.system)
        module = item.nodeid.split('::')[0]
        if module in SLOW_MODULES or SLOW_FIXTURES.get(module, set()) & set(item.fixturenames):
            item.add_marker(pytest.mark.slow)
        if xdist:
            shared = [name for name in SHARED_RUNS if name in item.fixturenames]
            item.add_marker(pytest.mark.xdist_group(shared[0] if shared else item.nodeid.split('::')[0]))
    # A module stays in one piece (its module-scoped fixtures are made once).
    long_modules = {item.nodeid.split('::')[0] for item in items if long(item)}
    items.sort(key=lambda item: item.nodeid.split('::')[0] not in long_modules)
    if config.getoption('fast'):
        kept = [item for item in items if not long(item)]
        config.hook.pytest_deselected(items=[item for item in items if long(item)])
        items[:] = kept


# ----------------------------------------------------------------- runs shared by modules
SYNCHRONOUS_PAPER_SEED = 3
SHARED_RUNS = ('synchronous_paper_runs',)


@pytest.fixture(scope='session')
def synchronous_paper_runs(tmp_path_factory):
    """Two synchronous runs of paper_two_robots (seed SYNCHRONOUS_PAPER_SEED, the default
    fusion), every node a process over DDS on a domain of their own, recorded: the bag
    folders. Shared by tests/test_fusion_system.py (determinism, nothing dropped) and
    tests/test_offline_pipeline.py (the offline pipeline gives the first's estimates)."""
    from fastslam_bringup.launcher import executable
    env, root = _isolated_env(), tmp_path_factory.mktemp('synchronous_paper')
    runs = []
    for index in range(2):
        out = root / f'run{index}'
        result = subprocess.run([executable('fastslam_bringup', 'run_scenario'), '--scenario',
                                 'paper_two_robots', '--seed', str(SYNCHRONOUS_PAPER_SEED),
                                 '--no-evaluate', '--out', str(out)],
                                env=env, capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
        runs.append(out)
    return runs
