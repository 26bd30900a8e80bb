"""Run one multi-robot FastSLAM experiment end to end, recorded to MCAP, and evaluate it.

    run_scenario --scenario paper_two_robots --seed 7 --particles 100 \\
                 --fusion covariance_intersection --out bags/demo
    run_scenario --scenario four_robots --steps 50 --out bags/four_short
    run_scenario --scenario paper_two_robots --unknown-starts --out bags/unknown
    run_scenario --replay bags/demo --particles 1000 --out bags/demo_1000
    run_scenario --replay bags/mrclam7 --robots robot1,robot2 --start-s 120 --steps 300 \\
                 --out bags/mrclam_minute
    run_scenario --netns robot1=host1 --netns robot2=host2 --netns '*=world' --out bags/netns
    run_scenario --external robot1 --external robot2 --startup-timeout-s 300 --out bags/fleet

Starts the recorder, the landmark broker (unless --fusion none), one FastSLAM node per
robot and the world simulator (or, with --replay, the bag player) as separate processes
on a ROS domain of the run's own, waits for the run to end, stops everything cleanly and
writes into the output folder:

  metadata.yaml, <name>_0.mcap   the rosbag2 bag of every topic of the run
  run.yaml                       what was run: options, the ROS domain, every node's
                                 parameters, statuses the feeder rejected, each process's
                                 peak memory (MiB), status (complete, interrupted or
                                 failed) and the last step
  scenario.yaml                  copy of the scenario file (simulated runs)
  logs/<node>.log                each process's output
  summary.json, figures/*.png    the evaluation (see evaluate_run)

The broker and the robots are managed (lifecycle) nodes started with autostart:=false: the
runner configures them, then activates them, and starts the simulator (player) once every
one is active; a node that fails to configure fails the run, the line naming it and why.

It says what it is doing at least every few seconds: the nodes started and awaited, the
step reached with steps per second and the time left, the shutdown, the evaluation.
SIGINT (Ctrl-C), SIGTERM or SIGHUP stops the run and keeps it: the nodes are stopped, the
bag closed, run.yaml marked interrupted with the last step, the steps that ran evaluated,
and the last line says where (exit status 128 + the signal; a second signal stops at
once). --timeout-s does the same (exit status 124). Every node is started so that it
exits when the runner dies, even by SIGKILL (fastslam_bringup.launcher).

The ROS domain: --domain N, else an exported ROS_DOMAIN_ID, else (or with --domain auto)
the lowest domain of FASTSLAM_RUN_DOMAINS (default 201-232) that no live run holds; a run
holds its domain while it lives (fastslam_bringup.run_domain), a named domain another run
holds is refused, and nodes of another run seen on the domain stop the run without a bag
(fastslam_bringup.run_graph). An environment the nodes would fail in (a domain above 232, a
discovery server that does not answer, ...) is refused before anything starts.

A failed run's folder holds its logs and a run.yaml saying `status: failed`; the same
command replaces it.

--steps N runs the first N steps; a replay can start later (--start-step, --start-s),
each robot from its true pose there. A replayed bag without the run.yaml of a recorded
run (a plain rosbag2 bag of the input topics) is replayed with the defaults, which the
runner names.

--unknown-starts: the robots (all, or those named) do not know where they start: each
maps in its own frame <robot>/map and the broker aligns it from shared landmarks.

--node-prefix (or its short form --netns) runs chosen nodes under a command prefix: in
another network namespace, as on several hosts (docs/multi_host.md), or pinned to a core.
The nodes are named recorder, landmark_broker, feeder (the simulator or bag player) and
each robot's name; '*' stands for every node without a prefix of its own. --external
leaves a robot (or the broker) to be started on another machine: the runner prints the
command line that starts it with its parameters, and the run waits for it.
"""
import argparse
import os
import sys
from pathlib import Path

from .evaluation import EvaluationError
from .run_console import bag_size_text, say, summary_lines
from .run_domain import (DEFAULT_RUN_DOMAINS, RUN_DOMAINS_VARIABLE, EnvironmentRefused,
                         claim_run_domain, domain_id, environment_problems,
                         localhost_discovery_problem)
from .run_plan import (DEFAULTS, EVERY_ROBOT, FUSION_CHOICES, FUSION_MODES, MODES, RunError,
                       RunOptions, RunPlan)
from .run_processes import ForeignNodes, StopRequest, execute
from .run_record import prepare_output, write_failed_record, write_run_record


def _integer_at_least(minimum):
    def parse(text):
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f'must be >= {minimum}, got {value}')
        return value
    return parse


def _domain(text):
    if text == 'auto':
        return text
    try:
        return str(domain_id(text, '--domain'))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='run_scenario', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = RunOptions()
    parser.add_argument('--scenario', default=defaults.scenario,
                        help='shipped scenario name or YAML path (default %(default)s)')
    parser.add_argument('--seed', type=_integer_at_least(0), default=None,
                        help='run seed: the world\'s noise and each robot\'s filter '
                             '(default: the scenario\'s, or the replayed run\'s)')
    parser.add_argument('--particles', type=_integer_at_least(1), default=None,
                        help=f'particles per robot (default {DEFAULTS["particles"]}, or the '
                             'replayed run\'s)')
    parser.add_argument('--fusion', choices=FUSION_CHOICES, default=None,
                        help=f'broker strategy, none: robots alone (default '
                             f'{DEFAULTS["fusion"]}, or the replayed run\'s)')
    parser.add_argument('--fusion-mode', choices=FUSION_MODES, default=None,
                        help=f'how robots apply fused estimates (default '
                             f'{DEFAULTS["fusion_mode"]}, or the replayed run\'s)')
    parser.add_argument('--mode', choices=MODES, default=defaults.mode,
                        help='stepping (default %(default)s)')
    parser.add_argument('--rate-hz', type=float, default=defaults.rate_hz,
                        help='free-running: steps per second (default: the data\'s own); '
                             'synchronous: at most this many (default: no cap)')
    parser.add_argument('--replay', metavar='BAG',
                        help='feed a recorded run\'s inputs instead of simulating (any rosbag2 '
                             'MCAP bag of the input topics)')
    parser.add_argument('--steps', type=_integer_at_least(1), default=None, metavar='N',
                        help='run the first N steps only (of the scenario, or of the replay '
                             'from its start) and evaluate them')
    parser.add_argument('--start-step', type=_integer_at_least(0), default=None, metavar='K',
                        help='replay from the bag\'s step K (each robot starts at its true '
                             'pose there)')
    parser.add_argument('--start-s', type=float, default=None, metavar='T',
                        help='replay from T seconds into the bag (the first step ending at '
                             'least T s after its first step ends)')
    parser.add_argument('--robots', help='comma-separated subset of the robots to run')
    parser.add_argument('--robot-params', metavar='YAML',
                        help='extra FastSLAM node parameters (a flat mapping) for every robot')
    parser.add_argument('--unknown-starts', nargs='?', const=EVERY_ROBOT, metavar='ROBOTS',
                        help='robots whose start is unknown (comma-separated; without a value: '
                             'every robot): each maps in its own frame <robot>/map and the broker '
                             'aligns it from shared landmarks (docs/fusion.md); besides those the '
                             'scenario (or the replayed run) marks so')
    parser.add_argument('--out', required=True, help='output folder (the bag folder)')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing --out')
    parser.add_argument('--sync-timeout-s', type=float, default=defaults.sync_timeout_s,
                        help='synchronous mode: wall time before giving up on a silent node: the '
                             'broker waits a third of it for robots, a robot two thirds for the '
                             'broker, the simulator all of it for a robot (default %(default)s)')
    parser.add_argument('--timeout-s', type=float, default=900.0,
                        help='give up when the run takes longer (default %(default)s)')
    parser.add_argument('--no-evaluate', action='store_true', help='skip the evaluation')
    parser.add_argument('--live', type=int, metavar='PORT', default=None,
                        help='serve the run live on a Foxglove WebSocket server at '
                             'ws://localhost:PORT (the foxglove_live node); with --rate-hz '
                             'to watch it at a human pace')
    parser.add_argument('--startup-timeout-s', type=float, default=defaults.startup_timeout_s,
                        help='wall time the start-up waits: for the broker and the robots to '
                             'come up, configure and activate, then the simulator (or player) '
                             'for every node before the first step (default %(default)s)')
    parser.add_argument('--domain', type=_domain, default=None, metavar='ID|auto',
                        help='the run\'s ROS domain (0-232); auto: a free one of '
                             f'{RUN_DOMAINS_VARIABLE} (default {DEFAULT_RUN_DOMAINS}); default: '
                             'ROS_DOMAIN_ID if exported, else auto')
    parser.add_argument('--external', action='append', default=[], metavar='NODE',
                        help='do not start NODE (a robot\'s name or landmark_broker): print the '
                             'command that starts it, to run on another machine on the run\'s '
                             'ROS domain, and wait for it (repeatable)')
    parser.add_argument('--node-prefix', action='append', default=[], metavar='NODE=COMMAND',
                        help='run NODE as COMMAND followed by its usual command line, e.g. '
                             '"robot1=taskset -c 1"; NODE: recorder, landmark_broker, feeder, a '
                             'robot\'s name, or * for every node without a prefix of its own; '
                             'COMMAND must exec its arguments (repeatable)')
    parser.add_argument('--netns', action='append', default=[], metavar='NODE=NAMESPACE',
                        help='run NODE in the network namespace NAMESPACE (made with ip netns '
                             'add; needs root): short for --node-prefix '
                             '"NODE=ip netns exec NAMESPACE" (repeatable)')
    return parser.parse_args(argv)


class RunInterrupted(RunError):
    """A run stopped before its last step (a signal, or --timeout-s) whose folder holds the
    steps that ran: bag, run.yaml marked interrupted and, if any step ran, the evaluation."""

    def __init__(self, message, out, summary, exit_status):
        super().__init__(message)
        self.out, self.summary, self.exit_status = out, summary, exit_status


def run(argv=None):
    """Run and evaluate; returns the summary (or None with --no-evaluate).

    Raises
    ------
    RunError
        The run could not be started or failed.
    RunInterrupted
        A signal or the timeout stopped it early: its folder holds what ran.
    """
    options = parse_args(argv)
    problems = environment_problems(os.environ)
    if problems:
        raise EnvironmentRefused(problems)
    plan = RunPlan(RunOptions.of(options))
    here = [node for node in plan.nodes(bag=options.out) if not plan.elsewhere(node.name)]
    problem = localhost_discovery_problem(os.environ, len(here) + 1)
    if problem:
        raise EnvironmentRefused([problem])
    for line in plan.notes:
        say(line)
    claim = claim_run_domain(options.domain, os.environ,
                             f'run_scenario (pid {os.getpid()}) into {Path(options.out).resolve()}')
    try:
        server = os.environ.get('ROS_DISCOVERY_SERVER', '').strip()
        if server:
            from .run_graph import check_discovery_server
            problem = check_discovery_server(claim.domain, server)
            if problem:
                raise EnvironmentRefused([problem])
        out = prepare_output(options.out, options.overwrite)
        say(f'{plan.describe()} into {out}, on ROS domain {claim.domain} '
            f'(chosen by {claim.chosen_by})')
        stop = StopRequest()
        try:
            return _run_and_evaluate(plan, options, out, stop, claim)
        finally:
            stop.restore()
    finally:
        claim.release()


def _run_and_evaluate(plan, options, out, stop, claim):
    try:
        info = execute(plan, out, stop, options.timeout_s, claim.domain)
    except RunError as error:
        if not out.is_dir():  # no node ran
            raise
        write_failed_record(plan, out, error, claim,
                            bag_kept=not isinstance(error, ForeignNodes))
        raise type(error)(f'{error}; the same command replaces this failed run') from error
    interrupted = info['interrupted']
    write_run_record(plan, info, out, claim)
    say(f'bag closed: {bag_size_text(out)}; run.yaml written')
    summary = None
    if not options.no_evaluate and info['steps'] > 0:
        from .evaluate_run import evaluate
        noted = []

        def progress(text):
            if stop.requested and not interrupted and not noted:
                noted.append(say(f'{stop.signal_name} received after the last step: finishing '
                                 'the evaluation (again to stop at once)'))
            say(f'evaluation: {text}')
        try:
            summary = evaluate(out, progress=progress)
        except EvaluationError as error:
            raise RunError(f'evaluation of {out} failed: {error}') from error
    if interrupted:
        last = info.get('last_step')
        kept = ('bag and run.yaml' if summary is None
                else 'bag, run.yaml, summary.json and figures/')
        where = (f'{interrupted} before the first step: ' if info['steps'] == 0 else
                 f'{interrupted} after {info["steps"]} step(s) (last step {last}): ')
        raise RunInterrupted(f'{where}{kept} of the steps run in {out}', out, summary,
                             stop.exit_status if stop.requested else 124)
    return summary


def main(argv=None):
    try:
        summary = run(sys.argv[1:] if argv is None else argv)
    except RunInterrupted as stopped:
        if stopped.summary is not None:
            print('\n'.join(summary_lines(stopped.summary)))
        print(f'run_scenario: interrupted: {stopped}', file=sys.stderr)
        return stopped.exit_status
    except EnvironmentRefused as refused:
        for problem in refused.problems:
            print(f'run_scenario: error: {problem}', file=sys.stderr)
        return 1
    except (RunError, FileNotFoundError) as error:
        print(f'run_scenario: error: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        out = parse_args(sys.argv[1:] if argv is None else argv).out
        print(f'run_scenario: stopped at once (second signal): the nodes were stopped; {out} '
              f'may lack run.yaml and the evaluation: evaluate_run {out} evaluates what it '
              'holds', file=sys.stderr)
        return 130
    if summary is not None:
        print('\n'.join(summary_lines(summary)))
        print(f'run_scenario: bag, summary.json and figures/ in {summary["bag"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
