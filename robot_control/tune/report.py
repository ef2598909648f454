"""What a tune leaves in DIR: the best gains as a ROS parameter file, the evidence, the plots.

- ``best.yaml``: the scenario (its sim_bridge section and its controller's, the tune's ``set``
  applied) with the best feasible trial's gains -- ``robot-control run best.yaml`` and
  ``ros2 run robot_control <controller> --ros-args --params-file best.yaml`` take it as it is;
  with several objectives the Pareto set is ``pareto/trial-NNNN.yaml`` too, ``best.yaml`` the
  Pareto trial best in the first objective.
- ``report.md`` and ``summary.json``: trials per outcome (refused sets: how many, and that
  none was simulated, from the storage), the best gains against the scenario's own and each
  baseline (the notes' design): the objectives, the report's metrics (mean over the plan's
  runs), the largest |z| of the loop as sampled at the plant's period.
- ``history.png`` (Optuna's matplotlib optimisation history), ``pareto.png`` (several
  objectives: Optuna's Pareto front), ``response.png`` (the plan's first run with the tuned
  gains against the scenario's own and the baselines).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from robot_control.errors import ConfigError, GainError
from robot_control.study.spec import Task
from robot_control.tune.spec import POINT_COLUMN, TRIAL_COLUMN, Tune

SCENARIO = 'scenario'
TUNED = 'tuned'


@dataclass
class Evaluation:
    """One gain set over the tune's plan: outcome, objectives, metrics, margin."""

    name: str
    overrides: dict[str, Any]  # controller parameters, declared names
    outcome: str = 'ok'
    reason: str = ''
    values: list[float] | None = None
    metrics: dict[str, float | None] = field(default_factory=dict)  # mean over the runs
    radius: float | None = None  # largest |z| of the sampled loop
    broken: list[str] = field(default_factory=list)  # the constraints some run broke
    rows: list[dict[str, Any]] = field(default_factory=list)


def plan_tasks(tune: Tune, overrides: Mapping[str, Any], label: int = 0) -> list[Task]:
    """The plan's runs with these controller parameters (declared names) set."""
    return [dataclasses.replace(task, controller={**task.controller, **overrides},
                                values={TRIAL_COLUMN: label, POINT_COLUMN: task.index,
                                        **task.values})
            for task in tune.study.tasks()]


def evaluate(tune: Tune, sets: Mapping[str, Mapping[str, Any]], runner: Any
             ) -> list[Evaluation]:
    """Each named set of controller parameters over the plan: checked by the controller first
    (a refused one is not run), then run on ``runner`` (an engine) and measured."""
    evaluations, tasks = [], []
    for i, (name, overrides) in enumerate(sets.items()):
        evaluation = Evaluation(name, dict(overrides))
        evaluations.append(evaluation)
        runs = plan_tasks(tune, overrides, i)
        reason = _refusal(tune, runs)
        if reason:
            evaluation.outcome, evaluation.reason = 'refused', reason
            continue
        evaluation.radius = stability_radius(runs[0])
        tasks += runs
    rows: dict[int, list[dict[str, Any]]] = {}
    runner.run(tasks, lambda row: rows.setdefault(int(row[TRIAL_COLUMN]), []).append(row))
    for i, evaluation in enumerate(evaluations):
        if evaluation.outcome == 'refused':
            continue
        got = sorted(rows.get(i, []), key=lambda r: r[POINT_COLUMN])
        evaluation.rows = got
        bad = [r for r in got if r['outcome'] != 'ok']
        if bad:
            evaluation.outcome, evaluation.reason = bad[0]['outcome'], bad[0].get('reason', '')
            continue
        values = []
        for objective in tune.objectives:
            per_run = [objective.per_run(r) for r in got]
            values.append(math.nan if any(v is None for v in per_run) else
                          objective.combined([v for v in per_run if v is not None]))
        evaluation.values = values
        evaluation.broken = [_constraint_text(c) for c in tune.constraints
                             if max(c.violation(r) for r in got) > 0]
        columns = sorted({k for r in got for k in r if _metric_column(k, tune)})
        for column in columns:
            numbers = [r.get(column) for r in got]
            finite = [float(v) for v in numbers if isinstance(v, (int, float))
                      and math.isfinite(v)]
            evaluation.metrics[column] = float(np.mean(finite)) if len(finite) == len(
                numbers) else None
    return evaluations


def _constraint_text(constraint: Any) -> str:
    bounds = [f'<= {constraint.maximum:g}' if constraint.maximum is not None else '',
              f'>= {constraint.minimum:g}' if constraint.minimum is not None else '']
    return f'{constraint.column} ' + ' and '.join(b for b in bounds if b)


def _refusal(tune: Tune, tasks: Sequence[Task]) -> str:
    """The controller's verdict on a full parameter set (every plant of the plan)."""
    from robot_control.controllers import CONTROLLERS
    from robot_control.replay import robot_description
    from robot_control.runner import run_parameters
    from robot_control.study.engine import _scenario
    seen = set()
    for task in tasks:
        key = json.dumps([task.scenario_path, {k: v for k, v in task.sim.items()
                                               if k != 'seed'}], sort_keys=True, default=repr)
        if key in seen:
            continue
        seen.add(key)
        scenario = run_parameters(_scenario(task.scenario_path), sim=task.sim,
                                  controller=task.controller)
        try:
            CONTROLLERS[scenario.controller_name](robot_description(scenario),
                                                  scenario.controller)
        except (GainError, ConfigError) as error:
            return str(error)
    return ''


def _metric_column(column: str, tune: Tune) -> bool:
    head = column.split('.')[0]
    return head in set(tune.study.metrics)


def stability_radius(task: Task) -> float | None:
    """The largest |z| of the closed loop as sampled at the plant's control period: the
    joint PID's loop on its eq-16 model (JointPID.sampled_loop), the target impedance's error
    dynamics (K_d/M_d, B_d/M_d) per task axis; None for the other laws."""
    from robot_control import analysis
    from robot_control.analysis import multivariable
    from robot_control.controllers import CONTROLLERS, ImpedanceController, JointPID
    from robot_control.replay import robot_description
    from robot_control.runner import run_parameters
    from robot_control.study.engine import _scenario
    scenario = run_parameters(_scenario(task.scenario_path), sim=task.sim,
                              controller={**task.controller, 'allow_unstable': True})
    robot = robot_description(scenario)
    law = CONTROLLERS[scenario.controller_name]
    if law not in (JointPID, ImpedanceController) or (law is JointPID and
                                                      robot.spring_stiffness > 0):
        return None
    controller = law(robot, scenario.controller)
    values, dt = controller.values, robot.control_period
    if isinstance(controller, JointPID):
        k_p, k_d, k_i = controller.gains(values)
        return max(analysis.spectral_radius(JointPID.sampled_loop(
            model, k_p[j], k_d[j], k_i[j], dt, values['derivative_filter_cutoff']))
            for j, model in enumerate(controller.nominal_models(values)))
    radii = []
    for m, b, k in zip(controller.mass, controller.damping_d, controller.stiffness):
        radii.append(multivariable.sampled_double_integrator_radius(k / m, b / m, dt))
    return float(max(radii))


# -- the parameter file -------------------------------------------------------------------
def _nested(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted names back to nested mappings (as the shipped parameter files are written)."""
    out: dict[str, Any] = {}
    for name, value in flat.items():
        node = out
        *heads, last = name.split('.')
        for head in heads:
            node = node.setdefault(head, {})
        node[last] = value
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def parameter_file(tune: Tune, gains: Mapping[str, Any], comment: Sequence[str]) -> str:
    """A ROS 2 parameter file: the tune's (first) scenario with ``gains`` (declared names)."""
    import yaml

    from robot_control.controllers import CONTROLLERS
    from robot_control.scenario import SIM_SECTION, load_scenario
    label, path = tune.study.scenarios[0]
    scenario = load_scenario(path)
    targets = tune.study.targets[label]
    sim, controller = dict(scenario.sim), dict(scenario.controller)
    for column, value in tune.study.fixed.items():
        section, name = targets[column]
        (sim if section == SIM_SECTION else controller)[name] = value
    table = CONTROLLERS[scenario.controller_name].PARAMETERS
    for name, value in gains.items():
        spec = table[name]
        controller[name] = [float(value)] if spec.per_joint and not isinstance(
            value, list) else value
    document = {SIM_SECTION: {'ros__parameters': _nested({k: _plain(v) for k, v in
                                                           sim.items()})},
                scenario.controller_name: {'ros__parameters': _nested(
                    {k: _plain(v) for k, v in controller.items()})}}
    for section, values in scenario.extra.items():
        document[section] = {'ros__parameters': _nested({k: _plain(v) for k, v in
                                                          values.items()})}
    head = ''.join(f'# {line}\n' for line in comment)
    return head + yaml.safe_dump(document, sort_keys=False, default_flow_style=None)


def _write(path: Path, text: str) -> None:
    from robot_control.outputs import written
    with written(path) as target:
        target.write_text(text)


# -- the report ---------------------------------------------------------------------------
def best_trials(search: Any) -> list[Any]:
    """The best feasible trial (one objective) or the feasible Pareto set, best first."""
    state = search.optuna.trial.TrialState
    complete = [t for t in search.study.get_trials(deepcopy=False, states=(state.COMPLETE,))
                if all(v <= 0 for v in t.user_attrs.get('constraint', []))]
    if not complete:
        return []
    if len(search.tune.objectives) == 1:
        sign = 1.0 if search.tune.directions[0] == 'minimize' else -1.0
        return [min(complete, key=lambda t: (sign * t.values[0], t.number))]
    front = [t for t in search.study.best_trials
             if all(v <= 0 for v in t.user_attrs.get('constraint', []))]
    signs = [1.0 if d == 'minimize' else -1.0 for d in search.tune.directions]
    return sorted(front, key=lambda t: (*(s * v for s, v in zip(signs, t.values)), t.number))


def counts(search: Any) -> dict[str, int]:
    """Trials per outcome, from the storage; ``refused_simulated`` must be 0; ``infeasible``:
    complete trials that broke a constraint."""
    out = {'trials': 0, 'ok': 0, 'refused': 0, 'diverged': 0, 'failed': 0,
           'interrupted': 0, 'infeasible': 0, 'refused_simulated': 0}
    for trial in search.study.get_trials(deepcopy=False):
        outcome = trial.user_attrs.get('outcome')
        if outcome is None:
            if trial.state.is_finished():
                out['interrupted'] += 1
            continue
        out['trials'] += outcome != 'interrupted'
        out[outcome] = out.get(outcome, 0) + 1
        if outcome == 'refused' and trial.user_attrs.get('runs'):
            out['refused_simulated'] += 1
        if outcome == 'ok' and any(v > 0 for v in trial.user_attrs.get('constraint', [])):
            out['infeasible'] += 1
    return out


def write_report(tune: Tune, search: Any, directory: Path, runner: Any,
                 command: str = '', plots: bool = True) -> dict[str, Any]:
    """best.yaml (and pareto/), report.md, summary.json and (``plots``) the plots; the
    summary."""
    best = best_trials(search)
    tally = counts(search)
    summary: dict[str, Any] = {'tune_file': str(tune.path), 'counts': tally,
                               'objectives': [o.name for o in tune.objectives],
                               'directions': tune.directions}
    sets: dict[str, dict[str, Any]] = {SCENARIO: {}}
    if best:
        sets[TUNED] = tune.parameters(tune.gains(best[0].params))
    sets.update({name: dict(v) for name, v in tune.baselines.items()})
    evaluations = evaluate(tune, sets, runner)
    summary['sets'] = {e.name: {'overrides': e.overrides, 'outcome': e.outcome,
                                'reason': e.reason, 'values': e.values, 'metrics': e.metrics,
                                'broken': e.broken,
                                'radius': e.radius} for e in evaluations}
    if best:
        summary['best'] = {'trial': best[0].number, 'values': list(best[0].values),
                           'gains': tune.gains(best[0].params)}
        summary['pareto'] = [{'trial': t.number, 'values': list(t.values),
                              'gains': tune.gains(t.params)} for t in best]
        scenario = next(e for e in evaluations if e.name == SCENARIO)
        if scenario.values and len(tune.objectives) == 1 and best[0].values[0] > 0:
            summary['factor'] = scenario.values[0] / best[0].values[0]
        lines = [f'written by robot-control tune {tune.path.name} (trial {best[0].number}: '
                 + ', '.join(f'{o.name}={v:.6g}' for o, v in zip(tune.objectives,
                                                                  best[0].values)) + ')']
        _write(directory / 'best.yaml', parameter_file(tune, tune.parameters(
            tune.gains(best[0].params)), lines))
        if len(tune.objectives) > 1:
            for trial in best:
                _write(directory / 'pareto' / f'trial-{trial.number:04d}.yaml', parameter_file(
                    tune, tune.parameters(tune.gains(trial.params)),
                    [f'Pareto trial {trial.number} of {tune.path.name}: ' + ', '.join(
                        f'{o.name}={v:.6g}' for o, v in zip(tune.objectives, trial.values))]))
    _write(directory / 'summary.json', json.dumps(summary, indent=1, default=_json))
    drawn = _plots(tune, search, directory, evaluations) if plots else []
    _write(directory / 'report.md', _markdown(tune, summary, evaluations, drawn, command))
    return summary


def _json(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def _number(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '--'
    if isinstance(value, list):
        return '[' + ', '.join(_number(v) for v in value) + ']'
    return f'{value:.6g}' if isinstance(value, float) else str(value)


def _markdown(tune: Tune, summary: Mapping[str, Any], evaluations: Sequence[Evaluation],
              plots: Sequence[str], command: str) -> str:
    tally = summary['counts']
    out = [f'# Tune: {tune.path.name}', '']
    if command:
        out += ['```', command, '```', '']
    out += [f'Controller `{tune.controller}`; plan: {tune.study.total} run(s) per trial '
            f'({", ".join(label for label, _ in tune.study.scenarios)}; '
            f'{tune.study.duration:g} s of sim time each); searched: '
            + ', '.join(f'`{d.name}` in [{d.low:g}, {d.high:g}]{" (log)" if d.log else ""}'
                        for d in tune.dimensions) + '.', '',
            f'Trials: {tally["trials"]} -- {tally["ok"]} run ({tally["infeasible"]} broke a '
            f'constraint), {tally["refused"]} refused by the controller\'s check (never '
            f'simulated: {tally["refused_simulated"]} of them have runs in the storage), '
            f'{tally["diverged"]} diverged, {tally["failed"]} failed'
            + (f'; {tally["interrupted"]} interrupted (requeued)' if tally['interrupted']
               else '') + '.', '']
    if 'best' in summary:
        out += [f'Best trial {summary["best"]["trial"]}: ' + ', '.join(
            f'`{k}` = {_number(v)}' for k, v in summary['best']['gains'].items()) + '.', '']
        if 'factor' in summary:
            out += [f'Objective, scenario\'s gains / tuned: **{summary["factor"]:.4g}x**.', '']
    else:
        out += ['No feasible trial: no best.yaml.', '']
    metric_columns = sorted({c for e in evaluations for c in e.metrics})
    header = ['set', 'outcome'] + [f'**{o.name}** ({o.combine})' for o in tune.objectives] + \
        ['largest \\|z\\|'] + [f'{c} (mean)' for c in metric_columns]
    out += ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for e in evaluations:
        values: list[float | None] = list(e.values) if e.values else \
            [None] * len(tune.objectives)
        outcome = e.outcome if not e.reason else f'{e.outcome}: {e.reason}'
        if e.broken:
            outcome += ' (infeasible: ' + ', '.join(e.broken) + ')'
        cells = [e.name, outcome] + [
            _number(v) for v in values] + [_number(e.radius)] + [
            _number(e.metrics.get(c)) for c in metric_columns]
        out.append('| ' + ' | '.join(cells) + ' |')
    out += ['', 'Sets: ' + '; '.join(f'{e.name}: ' + (', '.join(
        f'`{k}` = {_number(v)}' for k, v in e.overrides.items()) or "the scenario's own")
        for e in evaluations) + '.', '']
    out += [f'![{p}]({p})' for p in plots]
    return '\n'.join(out) + '\n'


def _plots(tune: Tune, search: Any, directory: Path, evaluations: Sequence[Evaluation]
           ) -> list[str]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from optuna.visualization import matplotlib as ovm
    written = []
    state = search.optuna.trial.TrialState
    has_complete = bool(search.study.get_trials(deepcopy=False, states=(state.COMPLETE,)))
    if has_complete:
        if len(tune.objectives) == 1:
            axes = ovm.plot_optimization_history(search.study, target_name=tune.objectives[0]
                                                 .name)
        else:
            axes = ovm.plot_pareto_front(search.study, target_names=[o.name for o in
                                                                      tune.objectives],
                                         constraints_func=None)
        figure = axes.figure
        positive = all(t.values[0] > 0 for t in search.study.get_trials(
            deepcopy=False, states=(state.COMPLETE,)))
        if len(tune.objectives) == 1 and positive:
            axes.set_yscale('log')
        name = 'history.png' if len(tune.objectives) == 1 else 'pareto.png'
        _save(figure, directory / name)
        plt.close('all')
        written.append(name)
        if len(tune.objectives) > 1:
            axes = ovm.plot_optimization_history(
                search.study, target=lambda t: t.values[0], target_name=tune.objectives[0].name)
            _save(axes.figure, directory / 'history.png')
            plt.close('all')
            written.append('history.png')
    if _response(tune, directory / 'response.png', evaluations):
        written.append('response.png')
    return written


def _save(figure: Any, path: Path) -> None:
    from robot_control.outputs import written
    with written(path) as target:
        figure.savefig(target, dpi=110, bbox_inches='tight', format='png')


def _response(tune: Tune, path: Path, evaluations: Sequence[Evaluation]) -> bool:
    """The plan's first run under each set that ran: q against q_d, and |F| or V."""
    import matplotlib.pyplot as plt

    from robot_control.runner import run, run_parameters
    from robot_control.study.engine import _scenario
    tasks = list(tune.study.tasks())
    task = tasks[0]
    tuned = next((e for e in evaluations if e.name == TUNED and e.rows), None)
    objective = tune.objectives[0]
    if tuned is not None and objective.combine in ('max', 'worst', 'min'):  # the worst run
        per_run = [objective.per_run(r) for r in tuned.rows]
        if all(v is not None for v in per_run):
            sign = 1.0 if objective.direction == 'minimize' else -1.0
            task = tasks[int(np.argmax([sign * float(v or 0.0) for v in per_run]))]
    logs = []
    for e in evaluations:
        if e.outcome != 'ok':
            continue
        scenario = run_parameters(_scenario(task.scenario_path), sim=task.sim,
                                  controller={**task.controller, **e.overrides})
        logs.append((e.name, run(scenario, task.duration)))
    if not logs:
        return False
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, (name, log) in enumerate(logs):
        time = np.asarray(log.time)
        position = np.asarray(log.position).reshape(len(time), -1)[
            :, log.names.index(log.joint_names[0])]
        if i == 0 and 'position_error' not in log.final_state:  # (a joint-space law's q_d)
            top.plot(time, np.asarray(log.desired).reshape(len(time), -1)[:, 0], 'k--',
                     lw=1, label='q_d')
        top.plot(time, position, lw=1.2, label=name)
        if log.wrench:
            bottom.plot(time, np.linalg.norm(np.asarray(log.wrench)[:, :3], axis=1), lw=1.2,
                        label=name)
            bottom.set_ylabel('|F| [N]')
        else:
            bottom.plot(time, np.asarray(log.command).reshape(len(time), -1)[:, 0], lw=1.2,
                        label=name)
            bottom.set_ylabel('V [V]')
    top.set_ylabel(f'{log.joint_names[0]} [rad]')
    bottom.set_xlabel('sim time [s]')
    top.legend(fontsize=8)
    top.set_title(f'{tune.path.name}: run {task.index} of the plan ({task.scenario}'
                  + (f', {dict(task.values)}' if task.values else '') + ')', fontsize=9)
    _save(figure, path)
    plt.close(figure)
    return True
