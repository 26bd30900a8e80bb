"""The launcher reaps its processes and samples each one's peak memory and CPU time, and the
machine's."""
import os
import signal
import sys
import time

from fastslam_bringup.launcher import Launcher

ALLOCATE_64_MB = 'import time; block = b"x" * (64 * 2**20); time.sleep(1.0)'  # written: resident


def test_exit_codes_and_peak_memory_of_finished_and_stopped_processes(tmp_path):
    parent_block = b'p' * (256 * 2**20)  # the children's parent is large: it must not show
    launcher = Launcher(tmp_path)
    launcher.start('big', [sys.executable, '-c', ALLOCATE_64_MB])
    launcher.start('sleeper', [sys.executable, '-c', 'import time; time.sleep(60)'])
    assert launcher.poll('sleeper') is None
    assert launcher.wait('sleeper', timeout_s=0.1) is None
    assert launcher.wait('big', timeout_s=30) == 0
    assert launcher.stop('sleeper', sig=signal.SIGTERM) == -signal.SIGTERM
    # The big one wrote 64 MB; the interpreter's own footprint depends on the environment
    # (35-48 MB here under the venv's re-executing interpreter), so no upper bound on it.
    assert 64 * 1024 < launcher.peak_memory_kb['big'] < len(parent_block) // 1024
    assert 0 < launcher.peak_memory_kb['sleeper'] < launcher.peak_memory_kb['big']
    assert launcher.stop('big') == 0  # already reaped: its code again


def test_a_process_reaped_elsewhere_still_reports_its_code(tmp_path):
    launcher = Launcher(tmp_path)
    process = launcher.start('quick', [sys.executable, '-c', 'raise SystemExit(3)'])
    assert process.wait(30) == 3
    assert launcher.wait('quick') == 3


def test_a_busy_process_cpu_is_within_the_machine_cpu_over_the_same_time(tmp_path):
    launcher = Launcher(tmp_path)
    launcher.start('busy', [sys.executable, '-c',
                            'import time\nend = time.monotonic() + 1.0\n'
                            'while time.monotonic() < end: pass'])
    time.sleep(0.3)
    start = time.monotonic()
    time.sleep(0.5)
    end = time.monotonic()
    assert launcher.wait('busy', timeout_s=30) == 0
    busy, machine = (launcher.cpu_seconds_between('busy', start, end),
                     launcher.machine_cpu_seconds_between(start, end))
    assert 0.0 < busy <= machine + 0.02  # (one clock tick of slack)
    assert machine <= len(os.sched_getaffinity(0)) * (end - start) + 0.05
