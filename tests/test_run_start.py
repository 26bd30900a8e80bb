"""What a run checks and says as it starts: an environment the nodes would fail in is
refused before anything starts, one line each; the domain rule and its claims; the live view
announced. Real processes (run_scenario, a discovery server) where DDS is involved.
"""
import os
import signal
import socket
import subprocess
import sys

import pytest
import yaml
from fastslam_bringup.launcher import executable
from fastslam_bringup.run_domain import (claim_run_domain, environment_problems,
                                         localhost_discovery_problem, try_claim)
from fastslam_bringup.run_plan import RunError

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def free_port(kind=socket.SOCK_DGRAM):
    with socket.socket(socket.AF_INET, kind) as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def runner(env, out, *arguments, timeout_s=600):
    return subprocess.run([executable('fastslam_bringup', 'run_scenario'), '--steps', '20',
                           '--no-evaluate', *arguments, '--out', str(out)], env=env,
                          capture_output=True, text=True, timeout=timeout_s)


@pytest.mark.parametrize('variable, value, says', [
    ('ROS_DOMAIN_ID', '233', "ROS_DOMAIN_ID '233': not a ROS domain id: Fast DDS takes 0 to 232"),
    ('ROS_DOMAIN_ID', 'seven', "ROS_DOMAIN_ID 'seven': not a ROS domain id"),
    ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCAL', "ROS_AUTOMATIC_DISCOVERY_RANGE='LOCAL': not one of"),
    ('RMW_IMPLEMENTATION', 'rmw_nowhere_cpp', "RMW_IMPLEMENTATION='rmw_nowhere_cpp': no such"),
    ('FASTRTPS_DEFAULT_PROFILES_FILE', '/nonexistent.xml', "'/nonexistent.xml': no such file"),
    ('ROS_DISCOVERY_SERVER', 'host:port', "'host:port' is not ADDRESS[:PORT]"),
])
def test_a_bad_environment_is_refused_before_anything_starts(ros_env, tmp_path, variable, value,
                                                             says):
    result = runner(dict(ros_env, **{variable: value}), tmp_path / 'run')
    assert result.returncode == 1
    (line,) = result.stderr.splitlines()
    assert line.startswith(f'run_scenario: error: {variable}') and says in line, line
    assert result.stdout == '' and not (tmp_path / 'run').exists()


def test_several_problems_get_a_line_each():
    problems = environment_problems({'ROS_DOMAIN_ID': '300', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF',
                                     'ROS_DISCOVERY_SERVER': ';;'},
                                    installed_package=lambda name: True)
    assert [problem.split(' ')[0] for problem in problems] == [
        "ROS_DOMAIN_ID", 'ROS_AUTOMATIC_DISCOVERY_RANGE=OFF', "ROS_DISCOVERY_SERVER=';;'"]
    assert environment_problems({'ROS_DOMAIN_ID': '232', 'ROS_DISCOVERY_SERVER':
                                 ';127.0.0.1:11811', 'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}) == []


def test_a_discovery_server_that_does_not_answer_is_refused(ros_env, tmp_path):
    server = f'127.0.0.1:{free_port()}'  # nothing listens there
    result = runner(dict(ros_env, ROS_DISCOVERY_SERVER=server), tmp_path / 'run')
    assert result.returncode == 1
    (line,) = result.stderr.splitlines()
    assert line.startswith(f'run_scenario: error: ROS_DISCOVERY_SERVER={server}: no discovery '
                           'server answers'), line
    assert not (tmp_path / 'run').exists()


PROBE = '''
import sys
from fastslam_bringup.run_graph import check_discovery_server
problem = check_discovery_server(int(sys.argv[1]), sys.argv[2])
sys.exit(problem)
'''


def test_a_discovery_server_that_answers_passes(ros_env, nodes):
    port = free_port()
    nodes.start('server', [os.path.join(REPO, 'tools', 'discovery_server.sh'), '-i', '0', '-l',
                           '127.0.0.1', '-p', str(port)])
    result = subprocess.run([sys.executable, '-c', PROBE, ros_env['ROS_DOMAIN_ID'],
                             f'127.0.0.1:{port}'], capture_output=True, text=True, timeout=120,
                            env=dict(ros_env, ROS_DISCOVERY_SERVER=f'127.0.0.1:{port}'))
    assert result.returncode == 0, result.stderr


# ------------------------------------------------------------------------ the domain
def test_the_domain_rule(tmp_path):
    """--domain N, else ROS_DOMAIN_ID, else (or --domain auto) the first free of the pool."""
    pool = {'FASTSLAM_RUN_DOMAINS': '90-92'}
    claims = []

    def claim(requested, env):
        claims.append(claim_run_domain(requested, env, 'test', tmp_path))
        return claims[-1].domain, claims[-1].chosen_by
    assert claim('17', {'ROS_DOMAIN_ID': '5', **pool}) == (17, '--domain')
    assert claim(None, {'ROS_DOMAIN_ID': '5', **pool}) == (5, 'ROS_DOMAIN_ID')
    assert claim('auto', {'ROS_DOMAIN_ID': '5', **pool}) == (90, 'the runner')
    assert claim(None, pool) == (91, 'the runner')
    assert claim(None, {'ROS_DOMAIN_ID': ' ', **pool}) == (92, 'the runner')
    with pytest.raises(RunError, match='every ROS domain of FASTSLAM_RUN_DOMAINS=90-92 is in use'):
        claim(None, pool)
    with pytest.raises(RunError, match=r'ROS domain 5 \(ROS_DOMAIN_ID\) is in use by test: '
                                       'unset ROS_DOMAIN_ID to run on a free domain'):
        claim(None, {'ROS_DOMAIN_ID': '5'})
    claims[1].release()
    assert claim(None, {'ROS_DOMAIN_ID': '5'}) == (5, 'ROS_DOMAIN_ID')


HOLD = '''
import sys, time
from pathlib import Path
from fastslam_bringup.run_domain import try_claim
claim, holder = try_claim(int(sys.argv[1]), 'a run that was killed', 'test', Path(sys.argv[2]))
print('held' if claim else holder, flush=True)
time.sleep(600)
'''


def test_a_claim_ends_with_its_process_however_it_ends(tmp_path):
    holder = subprocess.Popen([sys.executable, '-c', HOLD, '7', str(tmp_path)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        assert try_claim(7, 'test', 'test', tmp_path) == (None, 'a run that was killed')
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    claim, _ = try_claim(7, 'test', 'test', tmp_path)
    assert claim is not None
    claim.release()


def test_a_named_domain_another_run_holds_is_refused(ros_env, tmp_path):
    domain = int(ros_env['ROS_DOMAIN_ID'])
    claim, holder = try_claim(domain, f'run_scenario (pid 1) into {tmp_path / "first"}', 'test')
    assert claim is not None, holder
    try:
        result = runner(ros_env, tmp_path / 'second')
    finally:
        claim.release()
    assert result.returncode == 1
    assert result.stderr == (f'run_scenario: error: ROS domain {domain} (ROS_DOMAIN_ID) is in use '
                             f'by run_scenario (pid 1) into {tmp_path / "first"}: unset '
                             'ROS_DOMAIN_ID to run on a free domain, or name another one\n')
    assert not (tmp_path / 'second').exists()


# ------------------------------------------------------------------------ live view
def test_the_runner_announces_the_live_view_and_names_foxglove_live(ros_env, tmp_path):
    port = free_port(socket.SOCK_STREAM)
    result = runner(ros_env, tmp_path / 'run', '--live', str(port))
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    lines = result.stdout.splitlines()
    assert 'run_scenario: starting recorder, foxglove_live, landmark_broker, robot1, robot2 and ' \
           'the world_simulator' in lines
    assert f'run_scenario: live view: ws://127.0.0.1:{port} (Foxglove)' in lines
    record = yaml.safe_load((tmp_path / 'run' / 'run.yaml').read_text())
    assert record['ros_domain_id'] == int(ros_env['ROS_DOMAIN_ID'])
    assert record['ros_domain_chosen_by'] == 'ROS_DOMAIN_ID'


def test_a_second_ctrl_c_names_the_command_that_evaluates_the_folder(tmp_path, monkeypatch,
                                                                     capsys):
    from fastslam_bringup import run_scenario

    def stopped_at_once(argv):
        raise KeyboardInterrupt  # what the second signal raises wherever the run is
    monkeypatch.setattr(run_scenario, 'run', stopped_at_once)
    out = tmp_path / 'run'
    assert run_scenario.main(['--out', str(out)]) == 130
    assert capsys.readouterr().err == (
        f'run_scenario: stopped at once (second signal): the nodes were stopped; {out} may lack '
        f'run.yaml and the evaluation: evaluate_run {out} evaluates what it holds\n')


def test_more_processes_than_localhost_discovery_finds_are_refused():
    """Found by a 30-robot run: its simulator waited for a robot's subscribers until it gave
    up, both beyond the 32 participants LOCALHOST discovery announces itself to."""
    localhost = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    problem = localhost_discovery_problem(localhost, 33)
    assert problem.startswith('ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: this run has 33 '
                              'processes here') and 'use SUBNET' in problem
    assert localhost_discovery_problem(localhost, 32) is None
    for env in ({}, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'},
                dict(localhost, ROS_DISCOVERY_SERVER='127.0.0.1:11811'),
                dict(localhost, RMW_IMPLEMENTATION='rmw_cyclonedds_cpp')):
        assert localhost_discovery_problem(env, 100) is None, env


def test_a_run_too_large_for_localhost_discovery_is_refused_before_anything_starts(
        ros_env, tmp_path):
    scenario = tmp_path / 'fleet_32.yaml'
    subprocess.run([executable('fastslam_sim', 'generate_scenario'), '--robots', '32',
                    '--out', str(scenario)], check=True, capture_output=True)
    result = runner(ros_env, tmp_path / 'run', '--scenario', str(scenario), timeout_s=60)
    assert result.returncode == 1
    (line,) = result.stderr.splitlines()
    assert line.startswith('run_scenario: error: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: '
                           'this run has 36 processes here'), line
    assert not (tmp_path / 'run').exists()
