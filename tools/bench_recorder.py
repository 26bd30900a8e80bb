"""Benchmark of the run recorder (fastslam_bag.recorder_node): messages per second it records.

    source setup_env.bash
    PYTHONPATH=ros2_ws/src/fastslam_bag:$PYTHONPATH python tools/bench_recorder.py \
        [--messages 20000] [--topics 10] [--rate-hz 0] [--domain-id N] [--quick]

Starts the recorder on its own ROS domain (localhost discovery) and publishes messages
from this process (reliable, keep last 1000, as a run's publishers), as fast as rclpy can
or at --rate-hz in total, waits until all are acknowledged and the recorder is idle, stops
it with SIGINT and reads the bag back. Prints per payload:

- recorded / lost: messages the publishers overwrote before the recorder took them;
- wall rate: recorded / (last - first log time), the pace while a backlog waited;
- CPU rate: recorded / the recorder's CPU time from all matched to idle, the pace if it
  had a core to itself (on a loaded machine the wall rate is lower; far lower, and the
  recorder waited for DDS).

--quick records 500 messages per payload (the same lines; CI runs it so that the benchmark
cannot rot, and asserts no timing). The ROS domain is --domain-id, by default a random one
in 100-200.
"""
import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from geometry_msgs.msg import Pose, PoseArray
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from fastslam_bag.bag_reader import read_messages
from fastslam_util.dds import use_profile

MESSAGES = 20000  # per payload
QUICK_MESSAGES = 500
# payload name: (type name, message)
PAYLOADS = {
    'Clock (12 B)': ('rosgraph_msgs/msg/Clock', Clock()),
    'Odometry (~700 B)': ('nav_msgs/msg/Odometry', Odometry()),
    'PoseArray (100 poses, ~5.6 kB)': ('geometry_msgs/msg/PoseArray',
                                       PoseArray(poses=[Pose() for _ in range(100)])),
}


def cpu_seconds(pid):
    """User + system CPU time of a process so far (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def bench(payload, msgtype, message, args, workdir, env):
    """Record args.messages copies of `message` over args.topics topics; print figures."""
    bag = workdir / f'bag_{msgtype.replace("/", "_")}'
    topics = [f'/bench/topic{k}' for k in range(args.topics)]
    params = workdir / f'{bag.name}.yaml'
    entries = ', '.join(f"'{topic}={msgtype}'" for topic in topics)
    params.write_text(f'bag_recorder:\n  ros__parameters:\n    output: {bag}\n'
                      f'    topics: [{entries}]\n')
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'fastslam_bag.recorder_node', '--ros-args',
         '--params-file', str(params)], env=env, stdout=subprocess.DEVNULL,
        stderr=subprocess.STDOUT, start_new_session=True)
    node = rclpy.create_node('bench_publisher')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    publishers = [node.create_publisher(type(message), topic, qos) for topic in topics]
    while any(p.get_subscription_count() == 0 for p in publishers):
        rclpy.spin_once(node, timeout_sec=0.05)
    data = serialize_message(message)
    cpu_start = cpu_seconds(recorder.pid)
    start = time.perf_counter()
    for i in range(args.messages):
        if args.rate_hz:
            time.sleep(max(0.0, start + i / args.rate_hz - time.perf_counter()))
        publishers[i % args.topics].publish(data)
    publish_s = time.perf_counter() - start
    for publisher in publishers:
        publisher.wait_for_all_acked(Duration(seconds=60))
    cpu_end = cpu_seconds(recorder.pid)
    while True:  # until the recorder is idle
        time.sleep(0.3)
        cpu_end, cpu_before = cpu_seconds(recorder.pid), cpu_end
        if cpu_end - cpu_before < 0.02:
            break
    os.killpg(recorder.pid, signal.SIGINT)
    recorder.wait(30)
    node.destroy_node()
    log_times = [log_time for _, _, log_time, _ in read_messages(bag)]
    span_s = (log_times[-1] - log_times[0]) * 1e-9
    # /proc counts CPU time in clock ticks: a few small messages may take less than one.
    tick_s = 1.0 / os.sysconf('SC_CLK_TCK')
    cpu_s = cpu_end - cpu_start
    cpu_rate = (f'{len(log_times) / cpu_s:6.0f}/s' if cpu_s > 0
                else f'>{len(log_times) / tick_s:.0f}/s (under one clock tick)')
    print(f'{payload:32s} published {args.messages} at {args.messages / publish_s:6.0f}/s: '
          f'recorded {len(log_times)} ({args.messages - len(log_times)} lost), '
          f'wall rate {len(log_times) / span_s:6.0f}/s, CPU rate {cpu_rate}', flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--messages', type=int, default=None,
                        help='per payload (default 20000; --quick: 500)')
    parser.add_argument('--topics', type=int, default=10, help='topics to spread them on')
    parser.add_argument('--rate-hz', type=float, default=0.0,
                        help='messages per second in total; 0: as fast as possible')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain of the recorder and this process (default: random '
                             'in 100-200)')
    parser.add_argument('--quick', action='store_true',
                        help='500 messages per payload: a check that it runs, not a measurement')
    args = parser.parse_args()
    if args.messages is None:
        args.messages = QUICK_MESSAGES if args.quick else MESSAGES
    domain_id = random.randint(100, 200) if args.domain_id is None else args.domain_id
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)  # this process publishes on the same domain
    use_profile()  # with the nodes' Fast DDS timings, as the recorder has them
    rclpy.init()
    rate = f'{args.rate_hz:.0f}/s' if args.rate_hz else 'as fast as possible'
    print(f'{args.messages} messages per payload on {args.topics} topics, {rate}, '
          f'ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}, {os.cpu_count()} CPUs, load '
          f'{os.getloadavg()[0]:.1f}')
    with tempfile.TemporaryDirectory() as workdir:
        for payload, (msgtype, message) in PAYLOADS.items():
            bench(payload, msgtype, message, args, Path(workdir), env)
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
