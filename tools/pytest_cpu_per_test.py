"""Where the CPU of a test run goes: a pytest plugin, and the per-module summary of what it wrote.

Each test's CPU (user + system) of the test process and of the processes it waited for (node
processes, runners and their children), set-up of its fixtures included, as one JSON line
per test in ``$FASTSLAM_TEST_CPU_DIR/cpu_<xdist worker>.jsonl``:

    FASTSLAM_TEST_CPU_DIR=/tmp/cpu PYTHONPATH=tools make test ARGS="-p pytest_cpu_per_test"
    python tools/pytest_cpu_per_test.py /tmp/cpu      # CPU per module, largest first

The summary's first line also gives the CPU of ``GAUGE_MODULE``, offline numpy runs that no
DDS or node setting touches: the machine's own speed varies (the same module took 25 s and
43 s of CPU an hour apart, docs/testing.md), so two runs' times compare only beside it.
"""
import argparse
import collections
import json
import os
import resource
import sys
from pathlib import Path

import pytest

_files = {}
GAUGE_MODULE = 'tests/test_fusion_estimates.py'


def _cpu_s():
    own, waited = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                      resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + waited.ru_utime + waited.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    started = _cpu_s()
    yield
    folder = Path(os.environ.get('FASTSLAM_TEST_CPU_DIR', '.'))
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'main')
    if worker not in _files:
        folder.mkdir(parents=True, exist_ok=True)
        _files[worker] = open(folder / f'cpu_{worker}.jsonl', 'a')
    _files[worker].write(json.dumps([item.nodeid, _cpu_s() - started]) + '\n')
    _files[worker].flush()


def main(folder):
    per_module = collections.Counter()
    for path in Path(folder).glob('cpu_*.jsonl'):
        for line in path.read_text().splitlines():
            nodeid, cpu_s = json.loads(line)
            per_module[nodeid.split('::')[0]] += cpu_s
    print(f'total {sum(per_module.values()):.0f} s CPU; machine speed gauge: {GAUGE_MODULE} '
          f'{per_module.get(GAUGE_MODULE, float("nan")):.1f} s')
    for module, cpu_s in per_module.most_common():
        print(f'{cpu_s:7.1f} s  {module}')


if __name__ == '__main__':
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('folder', nargs='?', default='.',
                        help='the FASTSLAM_TEST_CPU_DIR of the run (default: here)')
    sys.exit(main(parser.parse_args().folder))
