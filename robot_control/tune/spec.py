"""The tune file: what to search, what to minimise, over which runs -- checked before any run.

A tune file is a study file (robot_control.study.spec: ``scenario`` or ``scenarios``,
``duration``, ``window``, ``set``, ``grid``, ``random``, ``replicates``, ``seed``, ``options``,
``metric_modules``) -- its plan of runs is what every trial is measured over (one run, or a
Monte Carlo over payload or wall stiffness) -- plus what the search needs::

    scenario: ../pid_disturbance.yaml
    duration: 2.0
    options: {itae_segments: {step: [0.1, 1.0], load: [1.0, 2.0]}}
    search:                             # the controller's gains, by their declared names
      k_p: {low: 0.0005, high: 0.05, log: true}
      impedance.damping: {low: 5.0, high: 4000.0, log: true,
                          vector: [x, x, x, 2.0, 2.0, 2.0]}   # x: the searched number
    objectives:                         # one: the best trial; several: a Pareto front
      - name: itae                      # (default: the metric's name)
        metrics: {itae.step: 1.0, itae.load: 1.0}   # a weighted sum of columns; or metric: NAME
        combine: mean                   # over the plan's runs: mean, max, min, median, worst,
        direction: minimize             #   or {quantile: 0.9}
    constraints:                        # per run, after it: feasible only if every run keeps it
      - {metric: saturation, max: 0.0}
    trials: 200
    sampler: {name: tpe, seed: 1}       # tpe (default), random, nsga2 (several objectives)
    baselines:                          # compared in the report with the scenario's own gains
      design: {design.omega_n: [70.0], design.zeta: [1.0], design.integral: true}
    report_metrics: [rise_time, overshoot, settling_time, peak_voltage]

Every searched bound is validated against the gain's declaration for every scenario (the
study's own checks: the bounds are handed to it as a grid dimension of two points); a name the
controller does not declare, a bound outside the declared range, an empty range, a log range
that reaches 0, an unknown metric or objective column is one line (ConfigError) and nothing
runs. Whether a proposal is *stable* is the controller's own check at each trial
(robot_control.tune.search), never a range here.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from robot_control.params import ParamSpec, table
from robot_control.study.spec import KEYS as STUDY_KEYS
from robot_control.study.spec import Study, Task, read_document, resolve_parameter, \
    study_from_document
from robot_control.study.spec import _error, _number
from robot_control.study.spec import _modules as study_modules

TUNE_KEYS = ('search', 'objectives', 'constraints', 'trials', 'sampler', 'baselines',
             'report_metrics')
COMBINE = ('mean', 'max', 'min', 'median', 'worst')
DIRECTIONS = ('minimize', 'maximize')
SAMPLERS = ('tpe', 'random', 'nsga2')
PLACEHOLDER = 'x'  # in a ``vector``: where the searched number goes
DEFAULT_REPORT = ('rise_time', 'overshoot', 'settling_time', 'steady_state_error',
                  'peak_voltage', 'saturation')
TRIAL_COLUMN, POINT_COLUMN = 'trial', 'point'

# The tuner node's parameters (robot_control.nodes.tuner), declared once
TUNER_PARAMETERS = table([
    ParamSpec('tune_file', '', '', 'the tune file (as robot-control tune takes it; a bare name '
              'is looked for under config/tuning/)', runtime=False),
    ParamSpec('out', '', '', 'the directory of the storage (tune.db) and best.yaml',
              runtime=False),
    ParamSpec('resume', False, '', 'go on with the tune in out', runtime=False),
    ParamSpec('proposals_from', '', '', "a tune directory: its trials' proposals are asked "
              "first, in order ('' = none)", runtime=False),
    ParamSpec('trials', 0, '', "trials to finish (0 = the tune's)", minimum=0,
              maximum=1_000_000, runtime=False),
    ParamSpec('controller', '', '', "the controller node ('' = /<the tune's controller>)",
              runtime=False),
    ParamSpec('episode_timeout', 120.0, 's', 'wall seconds one run may take', minimum=0.0,
              strict_minimum=True, maximum=1e6, runtime=False),
])


@dataclass(frozen=True)
class Dimension:
    """One searched gain: its bounds, its scale and how the number becomes the value."""

    name: str  # as the tune file names it (a study column)
    section: str  # the controller's node name
    declared: str  # the declared parameter name
    low: float
    high: float
    log: bool = False
    vector: tuple[Any, ...] | None = None  # a list with PLACEHOLDER where the number goes

    def value(self, number: float) -> Any:
        """The parameter value for a searched number (the vector filled in, or the number)."""
        if self.vector is None:
            return float(number)
        return [float(number) if v == PLACEHOLDER else float(v) for v in self.vector]


@dataclass(frozen=True)
class Objective:
    """A weighted sum of metric columns per run, combined over the plan's runs."""

    name: str
    weights: Mapping[str, float]  # column -> weight
    combine: str  # mean, max, min, median, worst, quantile
    quantile: float | None
    direction: str

    def per_run(self, row: Mapping[str, Any]) -> float | None:
        """This run's value (None when a column is null or not finite)."""
        total = 0.0
        for column, weight in self.weights.items():
            value = row.get(column)
            if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
                return None
            total += weight * float(value)
        return total

    def combined(self, values: Sequence[float]) -> float:
        """The trial's value from its runs' values."""
        import numpy as np
        array = np.asarray(values, dtype=float)
        kind = self.combine
        if kind == 'worst':
            kind = 'max' if self.direction == 'minimize' else 'min'
        if kind == 'quantile':
            assert self.quantile is not None
            return float(np.quantile(array, self.quantile))
        return float(getattr(np, kind)(array))


@dataclass(frozen=True)
class Constraint:
    """A bound a metric column keeps on every run: violation = value - max or min - value."""

    column: str
    maximum: float | None
    minimum: float | None

    def violation(self, row: Mapping[str, Any]) -> float:
        """> 0: broken by that much; <= 0: kept (a null column breaks it: inf)."""
        value = row.get(self.column)
        if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
            return math.inf
        parts = []
        if self.maximum is not None:
            parts.append(float(value) - self.maximum)
        if self.minimum is not None:
            parts.append(self.minimum - float(value))
        return max(parts)


@dataclass(frozen=True)
class Tune:
    """A validated tune: the study plan each trial runs, the search, the objectives."""

    path: Path
    study: Study  # the plan of runs (the searched gains not in it: set per trial)
    dimensions: tuple[Dimension, ...]
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    trials: int
    sampler: str
    seed: int
    baselines: Mapping[str, Mapping[str, Any]]
    report_metrics: tuple[str, ...]
    controller: str  # the node name the searched gains belong to
    fingerprint: str  # what the trials measure: a resumed tune must match it

    @property
    def directions(self) -> list[str]:
        """Optuna's directions, one per objective."""
        return [o.direction for o in self.objectives]

    def gains(self, numbers: Mapping[str, float]) -> dict[str, Any]:
        """Searched numbers (Optuna's params) -> the gain values, by the tune's names."""
        return {d.name: d.value(numbers[d.name]) for d in self.dimensions}

    def parameters(self, gains: Mapping[str, Any]) -> dict[str, Any]:
        """Gain values by the tune's names -> by the controller's declared names."""
        by_name = {d.name: d.declared for d in self.dimensions}
        return {by_name.get(k, k): v for k, v in gains.items()}

    def tasks(self, trial: int, gains: Mapping[str, Any]) -> list[Task]:
        """The plan's runs with these gains set; ``values`` carry the trial and the run's
        place in the plan (the row's ``trial`` and ``point`` columns)."""
        plan = dataclasses.replace(self.study, fixed={**self.study.fixed, **gains})
        return [dataclasses.replace(task, index=trial * plan.total + task.index,
                                    values={TRIAL_COLUMN: trial, POINT_COLUMN: task.index,
                                            **task.values})
                for task in plan.tasks()]


def _dimension_body(name: str, body: Any, where: str) -> tuple[float, float, bool, Any]:
    if not isinstance(body, Mapping) or not {'low', 'high'} <= set(body) or \
            set(body) - {'low', 'high', 'log', 'vector'}:
        raise _error(where, f'search.{name}: expected {{low, high}} (and log, vector), got '
                            f'{body!r}')
    low = _number(body['low'], where, f'search.{name}.low')
    high = _number(body['high'], where, f'search.{name}.high')
    log = body.get('log', False)
    if not isinstance(log, bool):
        raise _error(where, f'search.{name}.log: expected true or false, got {log!r}')
    if not low < high:
        raise _error(where, f'search.{name}: the range [{low:g}, {high:g}] is empty (give '
                            'low < high; a value that is not searched goes under set)')
    if log and low <= 0.0:
        raise _error(where, f'search.{name}: log needs low > 0, got {low:g}')
    vector = body.get('vector')
    if vector is not None:
        if not isinstance(vector, list) or PLACEHOLDER not in vector or not all(
                v == PLACEHOLDER or (isinstance(v, (int, float)) and not isinstance(v, bool))
                for v in vector):
            raise _error(where, f'search.{name}.vector: expected a list of numbers and '
                                f'{PLACEHOLDER!r} (where the searched number goes), got '
                                f'{vector!r}')
        vector = tuple(vector)
    return low, high, log, vector


def _objective(index: int, body: Any, where: str, metric_names: set[str]) -> Objective:
    what = f'objectives[{index}]'
    if isinstance(body, str):
        body = {'metric': body}
    if not isinstance(body, Mapping) or ('metric' in body) == ('metrics' in body) or \
            set(body) - {'name', 'metric', 'metrics', 'combine', 'direction'}:
        raise _error(where, f'{what}: expected metric: COLUMN or metrics: {{COLUMN: weight}} '
                            '(and name, combine, direction)')
    if 'metric' in body:
        weights = {body['metric']: 1.0}
    else:
        weights = body['metrics']
        if not isinstance(weights, Mapping) or not weights:
            raise _error(where, f'{what}.metrics: expected a mapping of column: weight')
    weights = {str(k): _number(v, where, f'{what}.metrics.{k}') for k, v in weights.items()}
    for column in weights:
        _column(column, where, what, metric_names)
    combine, quantile = body.get('combine', 'mean'), None
    if isinstance(combine, Mapping) and set(combine) == {'quantile'}:
        quantile = _number(combine['quantile'], where, f'{what}.combine.quantile')
        if not 0.0 <= quantile <= 1.0:
            raise _error(where, f'{what}.combine.quantile {quantile:g}: expected 0..1')
        combine = 'quantile'
    elif combine not in COMBINE:
        raise _error(where, f'{what}.combine {combine!r}: expected one of '
                            f'{", ".join(COMBINE)} or {{quantile: q}}')
    direction = body.get('direction', 'minimize')
    if direction not in DIRECTIONS:
        raise _error(where, f'{what}.direction {direction!r}: expected minimize or maximize')
    name = body.get('name') or '+'.join(weights)
    return Objective(str(name), weights, combine, quantile, direction)


def _column(column: Any, where: str, what: str, metric_names: set[str]) -> str:
    """A metric column (``name`` or ``name.suffix``) of a registered metric: its metric."""
    from robot_control.study import metrics as study_metrics
    if not isinstance(column, str):
        raise _error(where, f'{what}: expected a metric column name, got {column!r}')
    parts = column.split('.')
    for cut in range(len(parts), 0, -1):
        name = '.'.join(parts[:cut])
        if name in study_metrics.METRICS:
            metric_names.add(name)
            return name
    close = difflib.get_close_matches(column, list(study_metrics.METRICS), n=1)
    hint = f' (did you mean {close[0]}?)' if close else ''
    raise _error(where, f'{what}: unknown objective metric {column!r}{hint}; known: '
                        f'{", ".join(study_metrics.METRICS)}')


def load_tune(path: str | Path) -> Tune:
    """Read and validate a tune file; ConfigError (one line) on the first problem."""
    path = Path(path)
    where = str(path)
    document = read_document(path)
    if not isinstance(document, Mapping):
        raise _error(where, 'expected a mapping (scenario, search, objectives, ...)')
    known = tuple(k for k in STUDY_KEYS if k != 'metrics') + TUNE_KEYS
    unknown = [k for k in document if k not in known]
    if unknown:
        raise _error(where, f'unknown key {unknown[0]!r} (known: {", ".join(known)})')
    from robot_control.study import metrics as study_metrics
    study_doc = {k: v for k, v in document.items() if k in STUDY_KEYS}
    base = path.resolve().parent
    # the user's metrics first: the objectives may name them
    study_metrics.load_modules(study_modules(study_doc.get('metric_modules', []), base, where))
    # -- the search: names and bounds, checked by the study as a grid of the two bounds
    search = document.get('search')
    if not isinstance(search, Mapping) or not search:
        raise _error(where, 'search: expected a mapping of gain: {low, high}')
    bodies = {str(n): _dimension_body(str(n), b, where) for n, b in search.items()}
    grid = dict(study_doc.get('grid') or {})
    for name in bodies:
        if name in grid or name in (study_doc.get('set') or {}):
            raise _error(where, f'search.{name}: also under grid or set; search it or fix it')
        low, high, _, vector = bodies[name]
        points = [low, high] if vector is None else [
            [v if v != PLACEHOLDER else b for v in vector] for b in (low, high)]
        grid[name] = {'values': points}
    # -- the objectives, constraints and report's metrics (the rows measure all of them)
    metric_names: set[str] = set()
    objectives_body = document.get('objectives')
    if not isinstance(objectives_body, list) or not objectives_body:
        raise _error(where, 'objectives: expected a list (metric: COLUMN, or metrics: '
                            '{COLUMN: weight}; combine; direction)')
    objectives = tuple(_objective(i, b, where, metric_names)
                       for i, b in enumerate(objectives_body))
    names = [o.name for o in objectives]
    if len(set(names)) != len(names):
        raise _error(where, 'objectives: two have the same name (give each a name)')
    constraints = []
    for i, body in enumerate(document.get('constraints') or []):
        what = f'constraints[{i}]'
        if not isinstance(body, Mapping) or 'metric' not in body or \
                not ({'max', 'min'} & set(body)) or set(body) - {'metric', 'max', 'min'}:
            raise _error(where, f'{what}: expected {{metric: COLUMN, max: value}} (or min)')
        _column(body['metric'], where, what, metric_names)
        constraints.append(Constraint(
            body['metric'],
            None if 'max' not in body else _number(body['max'], where, f'{what}.max'),
            None if 'min' not in body else _number(body['min'], where, f'{what}.min')))
    report = document.get('report_metrics', list(DEFAULT_REPORT))
    if not isinstance(report, list) or not all(isinstance(m, str) for m in report):
        raise _error(where, 'report_metrics: expected a list of metric names')
    metric_names.update(report)
    study_doc['grid'] = grid
    study_doc['metrics'] = sorted(metric_names)
    study = study_from_document(study_doc, path)  # (every bound, every scenario, metrics)
    # -- the searched names must be the controller's own, settable at run time
    from robot_control.scenario import load_scenario
    controller, dimensions = '', []
    for name, (low, high, log, vector) in bodies.items():
        for label, file in study.scenarios:
            section, declared = study.targets[label][name]
            scenario = load_scenario(file)
            _, _, spec = resolve_parameter(name, scenario, where)
            if section != scenario.controller_name:
                raise _error(where, f'search.{name}: a parameter of {section}, not a gain of '
                                    f'{scenario.controller_name} (vary the plant under grid or '
                                    'random)')
            if not spec.runtime:
                raise _error(where, f'search.{name}: {declared} cannot change at run time '
                                    '(a tune sets gains on the running controller)')
            numeric = spec.per_joint or isinstance(spec.default, float) or (
                isinstance(spec.default, list) and spec.default
                and all(isinstance(v, float) for v in spec.default))
            if not numeric or isinstance(spec.default, bool):
                raise _error(where, f'search.{name}: {declared} is not a number')
            if spec.length is not None and vector is None:
                raise _error(where, f'search.{name}: {declared} is a list of {spec.length}: '
                                    f'give vector: [...] with {PLACEHOLDER!r} where the number '
                                    'goes')
            if controller and section != controller:
                raise _error(where, f'search: gains of {controller} and {section}: a tune '
                                    'searches one controller')
            controller = section
        dimensions.append(Dimension(name, controller, declared, low, high, log, vector))
    plan = dataclasses.replace(study, grid={k: v for k, v in study.grid.items()
                                            if k not in bodies},
                               kinds={k: v for k, v in study.kinds.items() if k not in bodies})
    trials = document.get('trials', 100)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise _error(where, f'trials: expected an integer >= 1, got {trials!r}')
    sampler_body = document.get('sampler', {}) or {}
    if not isinstance(sampler_body, Mapping) or set(sampler_body) - {'name', 'seed'}:
        raise _error(where, 'sampler: expected {name: tpe|random|nsga2, seed: N}')
    sampler = sampler_body.get('name', 'tpe')
    if sampler not in SAMPLERS:
        raise _error(where, f'sampler.name {sampler!r}: expected one of {", ".join(SAMPLERS)}')
    seed = sampler_body.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _error(where, f'sampler.seed: expected an integer >= 0, got {seed!r}')
    baselines = _baselines(document.get('baselines') or {}, study, where)
    fingerprint = hashlib.sha256(json.dumps({
        'scenarios': study.scenario_hashes, 'measure': study.measure(),
        'fixed': study.fixed, 'grid': study.grid, 'draws': study.draws,
        'seeds': study.seeds, 'duration': study.duration,
        'search': {d.name: [d.low, d.high, d.log, d.vector] for d in dimensions},
        'objectives': [dataclasses.asdict(o) for o in objectives],
        'constraints': [dataclasses.asdict(c) for c in constraints],
        'sampler': [sampler, seed]}, sort_keys=True, default=repr).encode()).hexdigest()[:16]
    return Tune(path.resolve(), plan, tuple(dimensions), objectives, tuple(constraints),
                trials, sampler, seed, baselines, tuple(report), controller, fingerprint)


def _baselines(body: Any, study: Study, where: str) -> dict[str, dict[str, Any]]:
    """Named sets of controller overrides the report compares (their ranges checked now; their
    stability is the controller's check, reported)."""
    from robot_control.controllers import CONTROLLERS
    from robot_control.params import flatten
    from robot_control.scenario import load_scenario
    if not isinstance(body, Mapping):
        raise _error(where, 'baselines: expected a mapping of name: {gain: value}')
    out = {}
    for name, values in body.items():
        if not isinstance(values, Mapping):
            raise _error(where, f'baselines.{name}: expected a mapping of gain: value')
        flat = flatten(values)
        for _, file in study.scenarios:
            scenario = load_scenario(file)
            table = CONTROLLERS[scenario.controller_name].PARAMETERS
            for key, value in flat.items():
                if key not in table:
                    close = difflib.get_close_matches(key, [s.name for s in table], n=1)
                    hint = f' (did you mean {close[0]}?)' if close else ''
                    raise _error(where, f'baselines.{name}: unknown gain {key!r} of '
                                        f'{scenario.controller_name}{hint}')
                try:
                    table[key].validate(value)
                except Exception as error:  # noqa: BLE001 - GainError: the range
                    raise _error(where, f'baselines.{name}: {error}') from None
        out[str(name)] = flat
    return out


__all__ = ['Constraint', 'Dimension', 'Objective', 'TUNER_PARAMETERS', 'Tune', 'load_tune']
