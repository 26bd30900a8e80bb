"""The output folder of a run and its run.yaml: what was run, and what it cost."""
import shlex
import shutil
from pathlib import Path

import yaml

from .run_console import say
from .run_plan import RunError


def prepare_output(out, overwrite):
    """The run's output folder, not there yet: an existing one is replaced with
    ``overwrite`` or when it holds a failed run (its run.yaml says so), else refused."""
    out = Path(out)
    if out.exists():
        if failed_run(out):
            say(f'replacing {out}: a failed run (its logs and run.yaml)')
        elif not overwrite:
            raise RunError(f'{out} exists: choose another --out or pass --overwrite')
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return out


def failed_run(out):
    """Whether folder ``out`` holds a run that failed (run.yaml's ``status: failed``)."""
    try:
        record = yaml.safe_load((Path(out) / 'run.yaml').read_text())
    except (OSError, yaml.YAMLError):
        return False
    return isinstance(record, dict) and record.get('status') == 'failed'


def plan_record(plan, parameters):
    """What a run was asked to run, as run.yaml says it (a replay reads it back).

    ``parameters``: node name to the parameters it was given (the run's
    :meth:`~fastslam_bringup.run_plan.RunPlan.nodes`).
    """
    options = plan.options
    return {
        'scenario': plan.scenario_name, 'seed': plan.seed, 'particles': plan.particles,
        'fusion': plan.fusion, 'fusion_mode': plan.fusion_mode, 'mode': options.mode,
        'robots': plan.robots, 'max_steps': options.steps, 'start_step': plan.start_step,
        'replay_of': str(Path(options.replay).resolve()) if options.replay else None,
        'assumed': plan.assumed or None,
        'robot_parameters': {robot: parameters[robot] for robot in plan.robots},
        'broker_parameters': parameters.get('landmark_broker'),
        'feeder_parameters': parameters['feeder'],
        'node_prefixes': {node: shlex.join(prefix) for node, prefix in plan.node_prefixes.items()},
        'external': plan.external}


def write_record(plan, record, out):
    """Write ``record`` as ``out/run.yaml`` and the scenario file beside it
    (``scenario.yaml``; of the replayed run for a replay)."""
    (out / 'run.yaml').write_text(yaml.safe_dump(record, sort_keys=False))
    if plan.scenario is not None:
        shutil.copyfile(plan.scenario_path, out / 'scenario.yaml')
    elif (Path(plan.options.replay) / 'scenario.yaml').is_file():
        shutil.copyfile(Path(plan.options.replay) / 'scenario.yaml', out / 'scenario.yaml')


def domain_record(claim):
    return {'ros_domain_id': claim.domain, 'ros_domain_chosen_by': claim.chosen_by}


def write_failed_record(plan, out, error, claim, bag_kept=True):
    """Write ``out/run.yaml`` of a run that failed (``status: failed``, the ``error``), so
    that the same command replaces the folder; without ``bag_kept`` the bag goes."""
    if not bag_kept:
        for path in [out / 'metadata.yaml', *out.glob('*.mcap')]:
            path.unlink(missing_ok=True)
    record = plan_record(plan, {node.name: node.parameters for node in plan.nodes(bag=out)})
    record.update(domain_record(claim), status='failed', error=str(error))
    (out / 'run.yaml').write_text(yaml.safe_dump(record, sort_keys=False))


def write_run_record(plan, info, out, claim):
    """Write ``out/run.yaml`` of a run that ran: the plan, its domain, the status and what
    it cost (``info``: :func:`~fastslam_bringup.run_processes.execute`'s)."""
    interrupted = info['interrupted']
    record = plan_record(plan, info['parameters'])
    record.update(domain_record(claim))
    record.update({
        'steps': info['steps'], 'status': 'interrupted' if interrupted else 'complete',
        'interrupted_by': interrupted, 'last_step': info.get('last_step'),
        'wall_s': round(info['wall_s'], 3),
        'bring_up_s': info['bring_up_s'],
        'startup_s': round(info['startup_s'], 3), 'stepping_s': round(info['stepping_s'], 3),
        'rejected_statuses': info['rejected_statuses'], 'report_lag': info.get('report_lag', {}),
        'peak_memory_mb': info['peak_memory_mb'], 'stepping_cpu_s': info['stepping_cpu_s'],
        'machine_stepping_cpu_s': info['machine_stepping_cpu_s']})
    write_record(plan, record, out)
