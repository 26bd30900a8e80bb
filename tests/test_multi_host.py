"""Several hosts on one machine: paper_two_robots with each robot in a network namespace of
its own and the simulator, broker and recorder in a third, joined by veths on a bridge.

The runs must give exactly the estimates of the same run on one host (synchronous runs are
deterministic), with DDS discovering across the namespaces by multicast or through a Fast
DDS discovery server. Shared memory is switched off (tests/fastdds_udp_only.xml), and the
byte counters of each robot's veth prove that its messages crossed the link. Needs root
and iproute2's ``ip``; skipped otherwise. docs/multi_host.md explains the set-up.
"""
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from fastslam_bag.bag_reader import read_raw_messages
from fastslam_bringup import run_plan
from fastslam_bringup.run_scenario import parse_args
from fastslam_bringup.launcher import Launcher, executable
from run_helpers import map_rows, pose_rows, run_scenario

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / 'tools'))
from netns_hosts import Network, netns_unavailable  # noqa: E402 (tools/)

UDP_ONLY_PROFILE = Path(__file__).with_name('fastdds_udp_only.xml')
DISCOVERY_SERVER = REPO / 'tools' / 'discovery_server.sh'
STEPS = 250  # past the robots' meeting (about step 170): fused maps cross the hosts too
SCENARIO = ('--scenario', 'paper_two_robots', '--fusion', 'covariance_intersection',
            '--seed', '3', '--steps', str(STEPS), '--no-evaluate')
ROBOTS = ('robot1', 'robot2')
HOSTS = ('world', *ROBOTS)  # world: simulator, broker and recorder
DISCOVERY_PORT = 11811
ROBOT_OUTPUTS = ('pose', 'path', 'particles', 'landmarks', 'landmark_markers', 'status')
ROBOT_INPUTS = ('odom', 'landmark_observations')  # and /clock, /fleet/fused_landmarks


@pytest.fixture(scope='module')
def netns_support():
    reason = netns_unavailable()
    if reason:
        pytest.skip(reason)


@pytest.fixture
def network(netns_support):
    net = Network(f'fsmh{uuid.uuid4().hex[:8]}', HOSTS)
    try:
        net.create()
        yield net
    finally:
        net.destroy()


class Background:
    """run_scenario started now, waited for when its result is needed (the first
    multi-host run goes on meanwhile: the two cores are otherwise half idle)."""

    def __init__(self, env, out, *arguments):
        self.out = out
        self.process = subprocess.Popen(
            [executable('fastslam_bringup', 'run_scenario'), *arguments, '--out', str(out)],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    def folder(self, timeout_s=600):
        if self.process.returncode is None:
            self.output, _ = self.process.communicate(timeout=timeout_s)
        assert self.process.returncode == 0, self.output[-3000:]
        return self.out

    def stop(self):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)  # the runner stops its nodes
            self.process.communicate(timeout=60)


@pytest.fixture(scope='module')
def one_host(netns_support, tmp_path_factory, module_ros_env):
    """The reference: the same run with every node on this host (loopback)."""
    run = Background(module_ros_env, tmp_path_factory.mktemp('one_host') / 'run', *SCENARIO)
    yield run
    run.stop()


class ProcessWatch:
    """Samples, while a run goes on, which node processes live in which host's namespace."""
    NODES = ('fastslam_node', 'landmark_broker', 'world_simulator', 'bag_recorder')

    def __init__(self, net):
        self.net, self.seen = net, {host: set() for host in HOSTS}
        self.done = threading.Event()
        self.thread = threading.Thread(target=self.watch, daemon=True)

    def watch(self):
        while not self.done.wait(0.3):
            for host in HOSTS:
                for pid in self.net.pids(host):
                    self.seen[host].update(self.label(pid))

    def label(self, pid):
        try:
            argv = Path(f'/proc/{pid}/cmdline').read_bytes().decode().split('\0')
        except OSError:
            return []
        names = [Path(a).name for a in argv if Path(a).name in self.NODES]
        return [f'{name} {" ".join(a for a in argv if a.startswith("__ns:="))}'.strip()
                for name in names[:1]]

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc_info):
        self.done.set()
        self.thread.join()


def payload_bytes(run, topics):
    return sum(len(data) for _, _, data, _ in read_raw_messages(run, topics))


def start_discovery_server(net, env, log_dir):
    """fast-discovery-server in the world namespace; returns its launcher once it listens."""
    server = Launcher(log_dir, env, prefixes={'*': net.prefix('world')})
    process = server.start('discovery_server', [DISCOVERY_SERVER, '-i', '0', '-l',
                                                net.addresses['world'], '-p', DISCOVERY_PORT])
    deadline = time.monotonic() + 20
    while 'Server is running' not in server.output(process):
        assert process.poll() is None and time.monotonic() < deadline, server.output(process)
        time.sleep(0.05)
    return server


def multi_host_env(ros_env):
    """Discovery beyond loopback (SUBNET), UDPv4 only: nothing can bypass the veths."""
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
               FASTRTPS_DEFAULT_PROFILES_FILE=str(UDP_ONLY_PROFILE))
    for variable in ('ROS_DISCOVERY_SERVER', 'ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY'):
        env.pop(variable, None)
    return env


def check_multi_host_run(run, network, before, processes, one_host):
    """Nodes where they belong, messages over the veths, estimates as on one host."""
    assert processes.seen == {
        'world': {'bag_recorder', 'landmark_broker', 'world_simulator'},
        'robot1': {'fastslam_node __ns:=/robot1'}, 'robot2': {'fastslam_node __ns:=/robot2'}}
    reference = one_host.folder()
    for robot in ROBOTS:
        np.testing.assert_array_equal(pose_rows(run, robot), pose_rows(reference, robot))
        np.testing.assert_array_equal(map_rows(run, robot), map_rows(reference, robot))
        assert len(pose_rows(run, robot)) == STEPS
        # The recorder, in the world namespace, has every message the robot published and
        # the robot every input: their bytes must have crossed the robot's veth.
        sent, received = (after - first for after, first in
                          zip(network.byte_counts(robot), before[robot]))
        assert sent >= payload_bytes(run, [f'/{robot}/{t}' for t in ROBOT_OUTPUTS])
        assert received >= payload_bytes(run, [f'/{robot}/{t}' for t in ROBOT_INPUTS]
                                         + ['/clock', '/fleet/fused_landmarks'])


def test_runner_puts_each_robot_in_its_namespace_discovering_by_multicast(
        network, one_host, ros_env, tmp_path):
    env = multi_host_env(ros_env)
    placement = [f'--netns={robot}={network.namespaces[robot]}' for robot in ROBOTS]
    placement.append(f'--netns=*={network.namespaces["world"]}')
    before = {robot: network.byte_counts(robot) for robot in ROBOTS}
    with ProcessWatch(network) as processes:
        run = run_scenario(env, tmp_path / 'run', *SCENARIO, *placement)
    check_multi_host_run(run, network, before, processes, one_host)


def test_robots_started_on_their_hosts_find_the_world_through_a_discovery_server(
        network, one_host, ros_env, tmp_path):
    """As docs/multi_host.md does it on real machines: the runner on the world host with
    --external robots, each robot started on its host with the command the runner printed;
    multicast is blocked, so only the discovery server can introduce them."""
    network.block_multicast()
    env = multi_host_env(ros_env)
    env['ROS_DISCOVERY_SERVER'] = f'{network.addresses["world"]}:{DISCOVERY_PORT}'
    server = start_discovery_server(network, env, tmp_path / 'server')
    robots = Launcher(tmp_path / 'robots', env,
                      prefixes={robot: network.prefix(robot) for robot in ROBOTS})
    before = {robot: network.byte_counts(robot) for robot in ROBOTS}
    world = None
    try:
        with ProcessWatch(network) as processes:
            world = subprocess.Popen(
                [*network.prefix('world'), executable('fastslam_bringup', 'run_scenario'), *SCENARIO,
                 *[f'--external={robot}' for robot in ROBOTS], '--out', str(tmp_path / 'run')],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            printed, robot = [], None
            for line in world.stdout:  # each robot's command comes on the line after its name
                printed.append(line)
                if robot:
                    robots.start(robot, shlex.split(line))
                robot = next((r for r in ROBOTS if line.startswith(f'run_scenario: start {r} ')),
                             None)
                if len(robots.processes) == len(ROBOTS):
                    break
            rest, _ = world.communicate(timeout=600)
            output = ''.join(printed) + rest
            assert world.returncode == 0, output[-3000:]
        assert 'stop robot1, robot2 on their machines' in output
        assert server.processes['discovery_server'].poll() is None, 'the server died'
        assert all(p.poll() is None for p in robots.processes.values()), 'a robot stopped'
    finally:
        if world and world.poll() is None:  # the test failed while the run went on
            world.send_signal(signal.SIGINT)
            world.communicate(timeout=60)
        robots.stop_all()
        server.stop_all()
    check_multi_host_run(tmp_path / 'run', network, before, processes, one_host)


# ---------------------------------------------------------------- the options, no root needed
def plan_of(*arguments):
    return run_plan.RunPlan(parse_args(['--out', 'unused', *arguments]))


def test_node_prefixes_and_netns_become_the_launch_commands(tmp_path, monkeypatch):
    monkeypatch.setattr(run_plan, 'NETNS_DIR', tmp_path)
    (tmp_path / 'host1').touch()  # as `ip netns add host1` leaves it
    plan = plan_of('--netns', 'robot1=host1', '--node-prefix', "*=taskset -c '1'")
    assert plan.node_prefixes == {'robot1': ['ip', 'netns', 'exec', 'host1'],
                                  '*': ['taskset', '-c', '1']}
    launcher = Launcher(tmp_path / 'logs', prefixes=plan.node_prefixes)
    assert launcher.command('robot1', ['node', 1]) == ['ip', 'netns', 'exec', 'host1', 'node', '1']
    assert launcher.command('feeder', ['sim']) == ['taskset', '-c', '1', 'sim']
    assert Launcher(tmp_path / 'logs').command('feeder', ['sim']) == ['sim']
    assert plan_of().node_prefixes == {}


@pytest.mark.parametrize('arguments, message', [
    (('--netns', 'robot1'), "--netns 'robot1': expected NODE=NAMESPACE"),
    (('--node-prefix', 'robot1='), "--node-prefix 'robot1=': expected NODE=COMMAND"),
    (('--node-prefix', 'robot9=nice'), "no node 'robot9' in this run (nodes: recorder, "
                                       'landmark_broker, robot1, robot2, feeder, or *)'),
    (('--fusion', 'none', '--node-prefix', 'landmark_broker=nice'), "no node 'landmark_broker'"),
    (('--node-prefix', 'feeder=nice', '--netns', 'feeder=host1'), 'feeder already has a prefix'),
    (('--netns', 'feeder=nowhere'), "no network namespace 'nowhere' (ip netns add nowhere)"),
    (('--node-prefix', "feeder=nice '-n"), 'No closing quotation'),
    (('--external', 'recorder'), '--external recorder: only a robot or the broker can run '
                                 'elsewhere (in this run: robot1, robot2, landmark_broker)'),
    (('--fusion', 'none', '--external', 'landmark_broker'), 'in this run: robot1, robot2)'),
    (('--external', 'robot1', '--netns', 'robot1=host1'), 'also has a --node-prefix or --netns'),
])
def test_bad_node_prefixes_are_clear_errors(tmp_path, monkeypatch, arguments, message):
    monkeypatch.setattr(run_plan, 'NETNS_DIR', tmp_path)
    (tmp_path / 'host1').touch()
    with pytest.raises(run_plan.RunError, match=re.escape(message)):
        plan_of(*arguments)


def test_external_nodes_get_their_parameters_on_the_printed_command_line():
    plan = plan_of('--external', 'robot2', '--external', 'robot2', '--external', 'landmark_broker')
    assert plan.external == ['robot2', 'landmark_broker']
    parameters = {**plan.robot_parameters(1, 'robot2'), 'names': 'robot1,robot2', 'empty': '',
                  'digits': '7', 'third': 1 / 3, 'tiny': 1e-05}
    arguments = run_plan.parameter_arguments(parameters)
    assert arguments[::2] == ['-p'] * len(parameters)
    # ROS reads each value as YAML: it must come back as it was, type included.
    given = dict(argument.split(':=', 1) for argument in arguments[1::2])
    assert {name: yaml.safe_load(text) for name, text in given.items()} == parameters
    assert given['motion_noise'] == '[0.0001, 0.0, 0.0, 1.0e-05]'
