"""Robots whose start is unknown, as real processes over DDS (``run_scenario --unknown-starts``),
and how the run plan and the launch file pass the option on.

The run: paper_two_robots with its own seed (7), neither robot knowing its start, the first
STEPS steps. robot1's frame is the fleet frame; robot2 first shares enough landmarks with it
to be aligned at step ALIGNED_AT (the offline pipeline says the same: it is the first step
the tests below find in the recorded alignment, and the recorded run equals it).
"""
import math

import numpy as np
import pytest
import yaml
from fastslam_bringup import offline
from fastslam_bringup.evaluation import read_run, summarize
from fastslam_bringup.run_plan import RunError, RunOptions, RunPlan
from fastslam_sim.core.scenario import shipped_scenario_path
from run_helpers import messages, read_topics, run_scenario
from test_offline_pipeline import assert_same_estimates
from test_fusion_estimates import series_arrays
from test_ros_native import OK, WARN, stamp_ns, then, transforms

ROBOTS = ('robot1', 'robot2')
SEED = 7  # paper_two_robots' own
STEPS = 200
ALIGNED_AT = 190  # robot2's first accepted alignment
BROKER_TOPICS = ['/tf', '/diagnostics', '/landmark_broker/alignment', '/robot1/fused_landmarks',
                 '/robot2/fused_landmarks', '/robot1/status', '/robot2/status', '/robot1/pose',
                 '/robot2/pose']


@pytest.fixture(scope='module')
def run(tmp_path_factory, module_ros_env):
    out = run_scenario(module_ros_env, tmp_path_factory.mktemp('unknown_starts') / 'run',
                       '--scenario', 'paper_two_robots', '--unknown-starts', '--steps',
                       str(STEPS), '--no-evaluate')
    read_topics(out, BROKER_TOPICS)  # one pass over the bag for every test
    return out


@pytest.fixture(scope='module')
def computed():
    return offline.scenario_run('paper_two_robots', SEED, unknown_starts=ROBOTS, steps=STEPS)


def test_the_recorded_run_equals_the_offline_pipeline_with_unknown_starts(run, computed):
    recorded = read_run(run)
    assert_same_estimates(recorded, computed, own_frames=ROBOTS)
    alignment = summarize(recorded)['robots']['robot2']['alignment']
    assert alignment == pytest.approx(summarize(computed)['robots']['robot2']['alignment'],
                                      rel=1e-9)
    assert (alignment['first_aligned_step'], alignment['steps_aligned']) == (
        ALIGNED_AT, STEPS - ALIGNED_AT)
    assert alignment['aligned_at_end'] and not alignment['fleet_robot']
    # The transform's error against the true starts is there, in m and deg.
    assert alignment['final_translation_error_m'] > 0 and alignment['final_rotation_error_deg'] > 0
    assert summarize(recorded)['robots']['robot1']['alignment']['fleet_robot']


def test_until_aligned_each_robot_runs_exactly_as_alone(run):
    """Until step ALIGNED_AT robot2 gets empty fused maps (and robot1 too: nothing is fused
    before a second robot is aligned), applies nothing, and its estimates are those of the
    same robot without fusion; from then on it gets its fused map in its own frame."""
    alone = series_arrays(offline.scenario_run('paper_two_robots', SEED, strategy='none',
                                               unknown_starts=ROBOTS, steps=STEPS))
    recorded = series_arrays(read_run(run))
    for robot in ROBOTS:
        steps, poses, covariances, map_steps, errors = recorded[robot][:5]
        alone_steps, alone_poses, alone_covariances, _, alone_errors = alone[robot][:5]
        np.testing.assert_array_equal(steps, alone_steps)
        until = steps <= ALIGNED_AT  # step k's fused map is applied after step k
        np.testing.assert_allclose(poses[until], alone_poses[until], rtol=0, atol=1e-12)
        np.testing.assert_allclose(covariances[until], alone_covariances[until], rtol=1e-12,
                                   atol=1e-15)
        map_until = map_steps <= ALIGNED_AT
        np.testing.assert_allclose(errors[map_until], alone_errors[map_until], rtol=1e-12,
                                   atol=1e-12)
        assert np.abs(poses[~until] - alone_poses[~until]).max() > 1e-6  # fused from then on
        fused = messages(run, f'/{robot}/fused_landmarks')
        assert {m.header.frame_id for m in fused} == {f'{robot}/map'}
        assert all(not m.landmarks for m in fused if m.step < ALIGNED_AT)
        assert all(m.landmarks for m in fused if m.step >= ALIGNED_AT)
        applied = {m.step: m.fused_estimates_applied for m in messages(run, f'/{robot}/status')}
        assert all(applied[step] == 0 for step in range(ALIGNED_AT))
        assert all(applied[step] > 0 for step in range(ALIGNED_AT, STEPS))


def test_the_broker_puts_each_aligned_frame_on_tf(run):
    """fleet -> robot1/map (the fleet frame, identity) at every step, fleet -> robot2/map
    from its alignment on, equal to the alignment published; each robot's own chain
    <robot>/map -> <robot>/odom -> <robot>/base_link composes to its pose (REP 105)."""
    tf = transforms(run)
    alignment = {m.step: {entry.robot_id: entry for entry in m.robots}
                 for m in messages(run, '/landmark_broker/alignment')}
    assert sorted(alignment) == list(range(STEPS))
    poses = {robot: messages(run, f'/{robot}/pose') for robot in ROBOTS}
    for step, pose in enumerate(poses['robot2']):
        stamp = stamp_ns(pose.header)
        assert tf[('fleet', 'robot1/map', stamp)] == (0.0, 0.0, 0.0)
        entry = alignment[step]['robot2']
        if step < ALIGNED_AT:
            assert ('fleet', 'robot2/map', stamp) not in tf and entry.status != 'aligned'
        else:
            assert entry.status == 'aligned' and entry.aligned_since_step == ALIGNED_AT
            assert tf[('fleet', 'robot2/map', stamp)] == pytest.approx(
                (entry.x, entry.y, entry.yaw), abs=1e-12)
    for robot in ROBOTS:
        for pose in poses[robot]:
            stamp = stamp_ns(pose.header)
            assert pose.header.frame_id == f'{robot}/map'
            x, y, _ = then(tf[(f'{robot}/map', f'{robot}/odom', stamp)],
                           tf[(f'{robot}/odom', f'{robot}/base_link', stamp)])
            assert (x, y) == pytest.approx((pose.pose.pose.position.x,
                                            pose.pose.pose.position.y), abs=1e-9)


def test_diagnostics_say_waiting_then_aligned(run):
    statuses = [status for message in messages(run, '/diagnostics') for status in message.status
                if status.name == 'landmark_broker: alignment of robot2']
    told = [s.message.split(':')[0].split(' (')[0] for s in statuses]
    first_aligned = told.index(f'aligned since step {ALIGNED_AT}')
    assert 'waiting' in told[:first_aligned]
    assert set(told[first_aligned:]) == {f'aligned since step {ALIGNED_AT}'}
    waiting = statuses[told.index('waiting')]
    assert waiting.level == WARN and 'landmark(s) shared with the fleet map' in waiting.message
    assert statuses[-1].level == OK and statuses[-1].hardware_id == 'robot2'
    values = {kv.key: kv.value for kv in statuses[-1].values}
    assert (values['status'], values['aligned since step'], values['frame']) == (
        'aligned', str(ALIGNED_AT), 'robot2/map')
    assert math.isfinite(float(values['yaw std [rad]']))
    fleet = [s for message in messages(run, '/diagnostics') for s in message.status
             if s.name == 'landmark_broker: alignment of robot1']
    assert fleet[-1].level == OK and fleet[-1].message == 'the fleet frame (fleet)'


# ------------------------------------------------------------------- the plan, without DDS
def parameters(run_plan):
    nodes = {node.name: node.parameters for node in run_plan.nodes()}
    return nodes['landmark_broker'].get('unknown_start_robots'), [
        nodes[robot].get('start_unknown', False) for robot in run_plan.robots]


def test_the_plan_tells_the_robots_and_the_broker_whose_start_is_unknown(tmp_path):
    assert parameters(RunPlan(RunOptions())) == (None, [False, False])
    assert parameters(RunPlan(RunOptions(unknown_starts='all'))) == (list(ROBOTS), [True, True])
    assert parameters(RunPlan(RunOptions(unknown_starts='robot2'))) == (['robot2'],
                                                                        [False, True])
    # The scenario's key start_unknown is honoured as well.
    scenario = yaml.safe_load(shipped_scenario_path('paper_two_robots').read_text())
    scenario['robots'][0]['start_unknown'] = True
    path = tmp_path / 'marked.yaml'
    path.write_text(yaml.safe_dump(scenario))
    assert parameters(RunPlan(RunOptions(scenario=str(path)))) == (['robot1'], [True, False])
    # Alone, no broker: each robot in its own frame all the same.
    alone = RunPlan(RunOptions(unknown_starts='all', fusion='none'))
    assert [node.parameters.get('start_unknown') for node in alone.nodes()
            if node.name in ROBOTS] == [True, True]


@pytest.mark.parametrize('options,refusal', [
    (dict(unknown_starts='robot9'), 'robot9 not in this run'),
    (dict(unknown_starts='robot2', robots='robot1'), 'robot2 not in this run'),
    (dict(unknown_starts='all', fusion='mean'), 'covariance_intersection')])
def test_the_plan_refuses_unknown_starts_it_cannot_run(options, refusal):
    with pytest.raises(RunError, match=refusal):
        RunPlan(RunOptions(**options))
