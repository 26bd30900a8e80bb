"""Every benchmark runs in its quick mode, exits 0 and prints its figure lines (so that none
can rot); no timing is asserted, only what the lines say about behaviour."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[1] / 'tools'
NUMBER = r'-?\d+(\.\d+)?'
CORE_LINES = [
    *(rf'fastslam_core N={n} landmarks=24 ms_per_step={NUMBER} speedup_vs_reference={NUMBER}'
      + (rf' target_ms={NUMBER}' if n in (100, 1000) else '') for n in (10, 100, 1000, 10000)),
    *(rf'fastslam_core_variant {name} N={n} ms_per_step={NUMBER}'
      for name in ('fastslam2', 'particles_covariance') for n in (100, 1000)),
    rf'fastslam_core N=10000 peak_memory_mb={NUMBER} \(tracemalloc, \d+ steps, \d+ landmarks mapped\)',
    *(rf'fastslam_core_growth_with_N N={a}->{b} cost_ratio={NUMBER} exponent={NUMBER}'
      for a, b in ((10, 100), (100, 1000), (1000, 10000))),
    rf'fastslam_core_report_config N=1000 landmarks=24 ms_per_step={NUMBER} resampled_steps=\d+',
    *(rf'fastslam_core_growth_with_map N=1000 landmarks={count} observations_per_step={NUMBER} '
      rf'ms_per_step={NUMBER} mean_ms_per_step={NUMBER} resampled_steps=\d+ '
      rf'ms_per_resample={NUMBER}' for count in (24, 96, 384)),
    *(rf'fastslam_core_growth_with_density N=1000 landmarks={count} '
      rf'observations_per_step={NUMBER} ms_per_step={NUMBER} mean_ms_per_step={NUMBER} '
      rf'resampled_steps=\d+' for count in (24, 96, 384)),
]
FUSION_LOOP_LINES = [
    rf'fusion_loop_floor dds_round_trip_ms_median={NUMBER}',
    rf'fusion_loop scenario=paper_two_robots robots=2 particles=20 steps_per_s={NUMBER} '
    rf'round_trip_ms_median={NUMBER} round_trip_ms_p99={NUMBER} steps_missed=0 '  # synchronous
    rf'load_average={NUMBER} filter_ms_per_step={NUMBER} floor_steps_per_s={NUMBER} '
    rf'ratio_to_floor={NUMBER}',
    rf'peak_memory_mb( \w+={NUMBER}){{5}}',
    # the unprofiled CPU per step of every process, their total and the machine's ceiling
    rf'step_cpu scenario=paper_two_robots( \w+={NUMBER}){{5}} total_ms_per_step={NUMBER} '
    rf'cores=\d+ cpu_bound_steps_per_s={NUMBER}',
    # the protocol's floor: every message of its loop recorded, its CPU per process
    rf'protocol_floor scenario=paper_two_robots robots=2 particles=20 recorder=on steps=100 '
    rf'steps_per_s={NUMBER} messages_per_step=7 recorded_per_step=7',
    rf'step_cpu_protocol scenario=paper_two_robots recorder={NUMBER} broker={NUMBER} '
    rf'robot1={NUMBER} robot2={NUMBER} feeder={NUMBER} total_ms_per_step={NUMBER} cores=\d+ '
    rf'cpu_bound_steps_per_s={NUMBER}',
    rf'protocol_ratio scenario=paper_two_robots protocol_ratio_to_floor={NUMBER} '
    rf'loop_ratio_to_protocol={NUMBER}',
    # every node of the run profiled, each part of its step present
    *(rf'step_breakdown scenario=paper_two_robots node={node} ms_per_step={NUMBER}'
      + ''.join(rf' {part}={NUMBER}' for part in ('core', 'messages', 'publish', 'executor',
                                                   'waiting'))
      for node in ('bag_recorder', 'landmark_broker', r'robot1\.fastslam', r'robot2\.fastslam',
                   'world_simulator')),
]
BIG_MAP_FIGURES = ''.join(
    rf' {name}={NUMBER}' for name in (
        'peak_rss_mb', 'ms_cpu_per_step', 'late_ms_cpu_per_step', 'max_ms_cpu_per_step',
        'pose_nees', 'pose_in95', 'map_nees', 'map_in95', 'pose_rmse_m', 'map_rmse_m'))
BIG_MAP_LINES = [
    *(rf'big_map landmarks={size} mode={mode} window=\d+ steps=\d+ mapped=\d+{BIG_MAP_FIGURES}'
      for size in (24, 1000) for mode in ('error_model', 'dense', 'particles')),
    rf'big_map landmarks=10000 mode=error_model window=1024 steps=\d+ mapped=\d+{BIG_MAP_FIGURES}',
    rf'big_map landmarks=10000 mode=dense skipped: its covariance alone needs {NUMBER} GB',
    rf'big_map landmarks=10000 mode=particles window=1024 steps=\d+ mapped=\d+{BIG_MAP_FIGURES}',
]
RECORDER_LINES = [
    rf'{re.escape(payload)} +published 500 at +{NUMBER}/s: recorded 500 \(0 lost\), '
    rf'wall rate +{NUMBER}/s, CPU rate +({NUMBER}/s|>{NUMBER}/s \(under one clock tick\))'
    for payload in ('Clock (12 B)', 'Odometry (~700 B)', 'PoseArray (100 poses, ~5.6 kB)')]
BAG_LOAD_LINES = [
    rf'bench_bag_load: load average {NUMBER} on \d+ CPUs',
    rf'bench_bag_load: \S+: {NUMBER} MB, 8400 input messages of 2 robot\(s\), 200 steps: '
    rf'{NUMBER} s \({NUMBER} MB/s\)',
    rf'bench_bag_load: read back {NUMBER} MB of messages in {NUMBER} s \({NUMBER} MB/s of the bag\)',
]
FLEET_LINES = [
    # nothing lost in a free-running run (reliable QoS, deep queues): asserted; real time not
    rf'fleet robots=2 particles=20 steps=30 rate_hz=10 hosts=1 discovery=localhost '
    rf'real_time=(yes|no) '
    rf'fails=[a-z_,]+ stepping_s={NUMBER} behind_s={NUMBER} lag_ms_p99={NUMBER} '
    rf'lag_ms_max={NUMBER} warm_up_lag_ms_max={NUMBER} round_trip_ms_median={NUMBER} '
    rf'round_trip_ms_p99={NUMBER} '
    rf'dropped=0 rejected=0 fused_landmarks=\d+ bring_up_s={NUMBER} startup_s={NUMBER} '
    rf'load_average={NUMBER}-{NUMBER}',
    rf'fleet_cpu robots=2 robots_total={NUMBER} per_robot={NUMBER} per_robot_max={NUMBER} '
    rf'landmark_broker={NUMBER} feeder={NUMBER} recorder={NUMBER} total={NUMBER} '
    rf'machine={NUMBER} cores=\d+',
    rf'fleet_memory robots=2 per_robot_max={NUMBER} robots_total={NUMBER} '
    rf'landmark_broker={NUMBER} feeder={NUMBER} recorder={NUMBER}',
    rf'fleet_largest_real_time robots=(0|2) sizes=2 rate_hz=10 particles=20 steps=30 hosts=1 '
    rf'load_average={NUMBER}',
]
START_UP_FIGURES = ''.join(rf' {name}={NUMBER}' for name in (
    'wall_s', 'bring_up_s', 'feeder_wait_s', 'stepping_s', 'rest_s'))
START_UP_LINES = [
    rf'start_up scenario=paper_two_robots steps=10 profile=nodes run=1{START_UP_FIGURES}',
    rf'start_up_median scenario=paper_two_robots steps=10 profile=nodes runs=1 '
    rf'load_average={NUMBER}{START_UP_FIGURES}',
]
# (arguments besides --quick, the figure lines in order, timeout [s])
BENCHMARKS = {
    'bench_bag_load.py': ([], BAG_LOAD_LINES, 300),
    'bench_big_map.py': ([], BIG_MAP_LINES, 300),
    'bench_fastslam_core.py': ([], CORE_LINES, 600),
    'bench_fleet.py': (['--discovery', 'localhost'], FLEET_LINES, 300),
    'bench_fusion_loop.py': ([], FUSION_LOOP_LINES, 300),
    'bench_recorder.py': (['--domain-id', '{ROS_DOMAIN_ID}'], RECORDER_LINES, 300),
    'bench_start_up.py': ([], START_UP_LINES, 300),
}


def test_every_benchmark_is_run_here():
    assert set(BENCHMARKS) == {path.name for path in TOOLS.glob('bench_*.py')}


@pytest.mark.parametrize('script', sorted(BENCHMARKS))
def test_benchmark_runs_in_quick_mode_and_prints_its_figures(script, ros_env):
    arguments, patterns, timeout_s = BENCHMARKS[script]
    arguments = [argument.format(**ros_env) for argument in arguments]
    result = subprocess.run([sys.executable, str(TOOLS / script), '--quick', *arguments],
                            env=ros_env, capture_output=True, text=True, timeout=timeout_s)
    lines = result.stdout.splitlines()
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    figures = iter(lines)
    for pattern in patterns:  # each line, in this order, others allowed in between
        assert any(re.fullmatch(pattern, line) for line in figures), (pattern, result.stdout)
