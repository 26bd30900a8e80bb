"""Lockstep bookkeeping of the feeders: who a step waits for, and which reports count."""
import pytest
from fastslam_util.lockstep import Lockstep, ReportLags


def test_a_step_waits_for_every_robot_until_the_timeout():
    lockstep = Lockstep(['robot1', 'robot2'], timeout_s=2.0)
    lockstep.published(0, now_s=10.0)
    assert lockstep.awaited() == ['robot1', 'robot2']
    lockstep.reported('robot1', 0)
    assert lockstep.awaited() == ['robot2']
    assert lockstep.overdue(11.0) == []
    assert lockstep.overdue(12.0) == ['robot2']
    lockstep.published(1, now_s=12.0)
    assert lockstep.awaited() == ['robot1']
    assert lockstep.reported('robot2', 1)  # back: waited for again
    assert lockstep.awaited() == ['robot1']


def test_a_report_of_a_step_not_yet_published_is_rejected():
    lockstep = Lockstep(['robot1', 'robot2'], timeout_s=2.0)
    assert lockstep.rejection('robot1', 0) == 'status_step_ahead'  # nothing published yet
    lockstep.published(5, now_s=0.0)
    assert lockstep.rejection('robot1', 6) == 'status_step_ahead'
    assert lockstep.rejection('robot1', 2**64 - 1) == 'status_step_ahead'
    assert lockstep.rejection('robot1', 5) is None
    assert lockstep.rejection('robot1', 3) is None  # late, but not yet contradicted


def test_a_report_below_the_robots_last_one_is_rejected():
    lockstep = Lockstep(['robot1'], timeout_s=2.0)
    lockstep.published(5, now_s=0.0)
    lockstep.reported('robot1', 5)
    assert lockstep.rejection('robot1', 4) == 'status_step_behind'
    assert lockstep.rejection('robot1', 5) is None  # a repeat changes nothing
    assert lockstep.awaited() == []


def test_a_window_of_two_keeps_at_most_two_steps_outstanding():
    lockstep = Lockstep(['robot1', 'robot2'], timeout_s=2.0, window=2)
    lockstep.published(0, now_s=0.0)
    assert lockstep.can_publish()
    lockstep.published(1, now_s=0.1)
    assert not lockstep.can_publish()
    lockstep.reported('robot1', 0)
    assert not lockstep.can_publish()  # robot2 still owes step 0
    lockstep.reported('robot2', 0)
    assert lockstep.can_publish()
    lockstep.published(2, now_s=0.2)
    assert lockstep.awaited() == ['robot1', 'robot2']
    lockstep.reported('robot1', 2)
    assert not lockstep.can_publish()  # robot2 owes steps 1 and 2


def test_the_timeout_runs_from_the_oldest_outstanding_step():
    lockstep = Lockstep(['robot1', 'robot2'], timeout_s=2.0, window=2)
    lockstep.published(0, now_s=0.0)
    lockstep.published(1, now_s=1.5)
    lockstep.reported('robot1', 1)
    assert lockstep.overdue(1.9) == []
    assert lockstep.overdue(2.0) == ['robot2']
    assert lockstep.can_publish() and lockstep.awaited() == []


def test_a_window_below_one_is_refused():
    with pytest.raises(ValueError, match='window must be at least 1'):
        Lockstep(['robot1'], timeout_s=1.0, window=0)


def test_report_lags_time_each_first_report_and_count_the_steps_never_reported():
    lags = ReportLags(['robot1', 'robot2'], warm_up_steps=1)
    for step in range(5):
        lags.published(step, now_s=10.0 + 0.1 * step)
    lags.reported('robot1', 0, now_s=10.3)  # the warm-up: apart
    for step in range(1, 5):
        lags.reported('robot1', step, now_s=10.02 + 0.1 * step)
    lags.reported('robot1', 3, now_s=20.0)  # a repeat is no lag
    lags.reported('robot2', 9, now_s=20.0)  # nor a step never published
    lags.reported('robot2', 1, now_s=10.35)  # 250 ms behind, then skipped steps 0, 2, 3, 4
    summary = lags.summary()
    assert summary['robot1'] == {'reported': 5, 'unreported': 0, 'median_ms': 20.0,
                                 'p99_ms': 20.0, 'max_ms': 20.0, 'warm_up_max_ms': 300.0}
    assert summary['robot2'] == {'reported': 1, 'unreported': 4, 'median_ms': 250.0,
                                 'p99_ms': 250.0, 'max_ms': 250.0, 'warm_up_max_ms': None}
    assert ReportLags(['robot1']).summary()['robot1']['median_ms'] is None
