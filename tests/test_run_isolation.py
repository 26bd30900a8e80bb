"""Runs that cannot corrupt each other: each on a ROS domain of its own, and a run that finds
another run's nodes on its domain stops without a bag.

Real runs of run_scenario (every node a process, over DDS). The domains the runner may take
are the test's own (FASTSLAM_RUN_DOMAINS), the claims are the machine's.
"""
import collections
import subprocess

import pytest
import yaml
from fastslam_bag.bag_io import topic_counts
from fastslam_bringup.launcher import executable
from fastslam_bringup.run_graph import foreign_nodes
from run_helpers import map_rows, pose_rows, run_scenario

STEPS = '50'
ROBOTS = ('robot1', 'robot2')


def run_command(out, *arguments):
    return [executable('fastslam_bringup', 'run_scenario'), '--scenario', 'paper_two_robots',
            '--steps', STEPS, '--no-evaluate', *arguments, '--out', str(out)]


def same_run(run, alone):
    """The bags of two runs of one seed hold the same messages: as many on every topic (but
    /diagnostics and the broker's status, each also sent once a second by a timer, whose
    count depends on the run's pace: 54 against 56 statuses seen under load) and the same
    estimates."""
    counts, expected = topic_counts(run), topic_counts(alone)
    for timed in ('/diagnostics', '/landmark_broker/status'):
        counts.pop(timed, None)
        expected.pop(timed, None)
    assert counts == expected
    for robot in ROBOTS:
        assert (pose_rows(run, robot) == pose_rows(alone, robot)).all(), robot
        assert (map_rows(run, robot) == map_rows(alone, robot)).all(), robot


def test_two_runs_started_at_once_each_record_only_their_own(ros_env, module_ros_env, tmp_path):
    """From one shell environment without ROS_DOMAIN_ID, each run takes a free domain of the
    pool; each bag equals the bag of the same run alone."""
    pool = [int(ros_env['ROS_DOMAIN_ID']), int(module_ros_env['ROS_DOMAIN_ID'])]
    alone = {seed: run_scenario(ros_env, tmp_path / f'alone_{seed}', '--scenario',
                                'paper_two_robots', '--steps', STEPS, '--seed', seed,
                                '--no-evaluate')
             for seed in ('7', '3')}
    shell = {key: value for key, value in ros_env.items() if key != 'ROS_DOMAIN_ID'}
    shell['FASTSLAM_RUN_DOMAINS'] = ','.join(map(str, pool))
    runs = {seed: subprocess.Popen(run_command(tmp_path / f'at_once_{seed}', '--seed', seed),
                                   env=shell, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                   text=True)
            for seed in ('7', '3')}
    outputs = {seed: run.communicate(timeout=600)[0] for seed, run in runs.items()}
    for seed, run in runs.items():
        assert run.returncode == 0, outputs[seed][-3000:]
    domains = {yaml.safe_load((tmp_path / f'at_once_{seed}' / 'run.yaml').read_text())
               ['ros_domain_id'] for seed in runs}
    assert domains == set(pool)
    for seed in runs:
        assert '(chosen by the runner)' in outputs[seed]
        same_run(tmp_path / f'at_once_{seed}', alone[seed])


def test_another_runs_nodes_stop_the_run_without_a_bag(ros_env, nodes, tmp_path):
    """A broker of another run on the domain: the run stops with one line naming it, keeps
    its logs and a run.yaml saying it failed, and no bag; the same command replaces it."""
    nodes.start('stray_broker', [executable('landmark_broker', 'landmark_broker')])
    out = tmp_path / 'run'
    result = subprocess.run(run_command(out), env=ros_env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 1, result.stdout[-3000:] + result.stderr[-3000:]
    (line,) = result.stderr.splitlines()
    assert line.startswith(f'run_scenario: error: ROS domain {ros_env["ROS_DOMAIN_ID"]} has '
                           'nodes of another run: /landmark_broker (2, this run has 1)'), line
    assert not (out / 'metadata.yaml').exists() and not list(out.glob('*.mcap'))
    assert (out / 'logs' / 'recorder.log').is_file()
    record = yaml.safe_load((out / 'run.yaml').read_text())
    assert record['status'] == 'failed' and '/landmark_broker' in record['error']
    nodes.stop('stray_broker')
    result = subprocess.run(run_command(out), env=ros_env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert f'replacing {out}: a failed run' in result.stdout
    assert yaml.safe_load((out / 'run.yaml').read_text())['status'] == 'complete'


def test_foreign_nodes_are_another_runs_not_onlookers():
    own = collections.Counter(['/bag_recorder', '/landmark_broker', '/robot1/fastslam',
                               '/robot2/fastslam', '/world_simulator'])
    onlookers = ['/_ros2cli_1234', '/rviz2', '/foxglove_live', '/foxglove_live',
                 '/input_fuzzer', '/robot1/fake_robot']
    assert foreign_nodes([*own, *onlookers, '/run_scenario_7'], own, set(),
                         '/run_scenario_7') == []
    assert foreign_nodes([*own, '/robot1/fastslam', '/bag_player', '/robot9/fastslam',
                          '/run_scenario_8'], own, set(), '/run_scenario_7') == [
        '/bag_player', '/robot1/fastslam (2, this run has 1)', '/robot9/fastslam',
        '/run_scenario_8 (another run_scenario)']
    # A node left to another machine may be in the graph twice (restarted, its
    # predecessor's lease not yet run out).
    assert foreign_nodes([*own, '/robot2/fastslam'], own - collections.Counter(['/robot2/fastslam']),
                         {'/robot2/fastslam'}, '/run_scenario_7') == []


@pytest.mark.parametrize('given, expected', [('201-232', list(range(201, 233))),
                                             ('61, 75-77', [61, 75, 76, 77]), ('5,5', [5])])
def test_a_pool_of_domains(given, expected):
    from fastslam_bringup.run_domain import domain_list
    assert domain_list(given) == expected


@pytest.mark.parametrize('given', ['', '233', '10-5', 'a-b', '-3'])
def test_a_bad_pool_of_domains_is_an_error(given):
    from fastslam_bringup.run_domain import domain_list
    with pytest.raises(ValueError, match='FASTSLAM_RUN_DOMAINS'):
        domain_list(given)


def test_a_sweep_runs_its_runs_side_by_side(ros_env, module_ros_env, tmp_path):
    """run_experiment --jobs 2: two runs at once, each on a domain of its own, each
    evaluated, and the report over both."""
    pool = [int(ros_env['ROS_DOMAIN_ID']), int(module_ros_env['ROS_DOMAIN_ID'])]
    env = dict(ros_env, FASTSLAM_RUN_DOMAINS=','.join(map(str, pool)))
    result = subprocess.run([executable('fastslam_bringup', 'run_experiment'), '--out',
                             str(tmp_path / 'sweep'), '--scenarios', 'paper_two_robots',
                             '--particles', '10', '--fusion', 'none,mean', '--seeds', '1',
                             '--steps', '30', '--jobs', '2'], env=env, capture_output=True,
                            text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    runs = sorted((tmp_path / 'sweep' / 'runs').glob('*/run.yaml'))
    assert len(runs) == 2
    records = [yaml.safe_load(path.read_text()) for path in runs]
    assert {record['ros_domain_id'] for record in records} == set(pool)
    assert all(record['status'] == 'complete' and record['steps'] == 30 for record in records)
    assert all((path.parent / 'summary.json').is_file() for path in runs)
    assert (tmp_path / 'sweep' / 'report.md').is_file()
    assert len(list((tmp_path / 'sweep' / 'logs').glob('*.log'))) == 2  # each run's output
    started = [line for line in result.stdout.splitlines() if line.endswith('elapsed)')]
    done = [line for line in result.stdout.splitlines() if line.endswith(': done')]
    assert len(started) == len(done) == 2
    assert result.stdout.index(started[1]) < result.stdout.index(done[0])  # side by side
