"""The study file: what to vary, what to measure, checked before any run starts.

A study file (YAML) names a base scenario (or several: a categorical dimension), the
parameters to vary by their declared names (``sim_bridge.<name>``, ``<controller>.<name>``, or
the bare name where only one of the two declares it), and the metrics::

    scenario: ../pid_step.yaml          # relative to this file, else under config/
    duration: 1.0                       # sim seconds per run
    window: [0.1, 1.0]                  # the metrics' sim-time window (default: the run)
    set: {allow_unstable: true}         # the same for every run
    grid:                               # the Cartesian product of these
      k_p: {linspace: [0.005, 0.05, 10]}
      k_i: {values: [0.5, 1.0, 2.0]}    # or a plain list; logspace: [low, high, n]
    random:                             # draws (seeded), one dimension of ``draws`` points
      draws: 100
      seed: 1
      parameters:
        payload: {uniform: [0.0, 1.0]}  # normal: [mean, std]; loguniform: [low, high]
    replicates: 10                      # noise seeds seed, seed + 1, ... (sim_bridge.seed)
    seed: 0
    metrics: [rms_error, settling_time]
    options: {force_target: 7.41}       # read by metrics (RunRecord.option)
    metric_modules: [my_metrics.py]     # user metrics (robot_control.study.metrics.metric)
    traces: {signals: [error], points: 200}   # optional: decimated signals per run (list
                                              # columns trace.time, trace.<signal>[.<joint>])

Every value (grid points, draws, ``set``) is validated against the parameter's declaration
(``ParamSpec.validate``: type, range, one per joint) for every scenario it applies to; a bad
file raises ConfigError with one line. Whether a gain set is *stable* is the controller's own
check at build time: a run it refuses is a ``refused`` row, never simulated.

A run's id is a hash of the scenario file's content, every parameter the run overrides (the
``set`` and the varied values, by section and name), the noise seed and the duration, so the
same study gives the same ids on any machine, engine or worker count, and ``--resume`` can
tell which runs are missing.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from robot_control.errors import ConfigError, GainError
from robot_control.params import ParamSpec, ParamTable, flatten
from robot_control.scenario import SIM_SECTION, Scenario, load_scenario

CONFIG_DIR = Path(__file__).resolve().parents[2] / 'config'
KEYS = ('scenario', 'scenarios', 'duration', 'window', 'set', 'grid', 'random', 'replicates',
        'seed', 'metrics', 'options', 'metric_modules', 'description', 'traces')
GRIDS = ('values', 'linspace', 'logspace')
DRAWS = ('uniform', 'normal', 'loguniform')
SCENARIO_COLUMN = 'scenario'
SEED_COLUMN = 'seed'


@dataclass(frozen=True)
class Task:
    """One run: everything a worker needs (picklable, no open files)."""

    index: int  # its place in the study's plan (rows are sorted by it)
    run_id: str
    scenario_path: str
    scenario: str  # the scenario as the study names it (the ``scenario`` column)
    values: Mapping[str, Any]  # column -> the varied value as the study wrote it
    sim: Mapping[str, Any]  # sim_bridge overrides (set + varied, validated)
    controller: Mapping[str, Any]  # controller overrides
    seed: int
    duration: float
    window: tuple[float, float | None]
    metrics: tuple[str, ...]
    options: Mapping[str, Any]
    modules: tuple[str, ...]
    traces: tuple[str, ...] = ()  # signals kept per run (metrics.TRACE_SIGNALS), decimated to
    trace_points: int = 0  # this many samples over the window


@dataclass(frozen=True)
class Study:
    """A validated study: its dimensions and a lazy plan of Tasks (memory flat however many)."""

    path: Path
    scenarios: tuple[tuple[str, Path], ...]  # (label, file)
    grid: Mapping[str, tuple[Any, ...]]
    draws: Mapping[str, tuple[float, ...]]
    seeds: tuple[int, ...]
    duration: float
    window: tuple[float, float | None]
    metrics: tuple[str, ...]
    options: Mapping[str, Any]
    modules: tuple[str, ...]
    fixed: Mapping[str, Any]
    # per scenario label: column -> (section, declared name) for each set/varied parameter
    targets: Mapping[str, Mapping[str, tuple[str, str]]]
    scenario_hashes: Mapping[str, str]
    n_draws: int = 0
    kinds: Mapping[str, str] = field(default_factory=dict)  # column -> grid|random|categorical
    traces: tuple[str, ...] = ()  # signals kept per run, decimated (``traces:`` in the file)
    trace_points: int = 0

    @property
    def varied(self) -> tuple[str, ...]:
        """The varied columns, in order: the categorical scenario, the grid, the draws."""
        return tuple(self.kinds)

    @property
    def total(self) -> int:
        """How many runs the plan holds."""
        size = len(self.scenarios) * len(self.seeds) * max(1, self.n_draws)
        for values in self.grid.values():
            size *= len(values)
        return size

    def measure(self) -> dict[str, Any]:
        """What the rows measure (stored with the results: a resumed study must match)."""
        measure = {'metrics': list(self.metrics), 'options': dict(self.options),
                   'window': list(self.window), 'modules': list(self.modules)}
        if self.traces:
            measure['traces'] = {'signals': list(self.traces), 'points': self.trace_points}
        return measure

    def tasks(self) -> Iterator[Task]:
        """Every run of the plan, generated lazily in a fixed order."""
        names = list(self.grid)
        index = 0
        draw_range = range(self.n_draws) if self.n_draws else [None]
        for label, path in self.scenarios:
            targets = self.targets[label]
            for point in itertools.product(*(self.grid[n] for n in names)):
                for draw in draw_range:
                    values: dict[str, Any] = {}
                    if len(self.scenarios) > 1:
                        values[SCENARIO_COLUMN] = label
                    values.update(zip(names, point))
                    if draw is not None:
                        values.update({n: d[draw] for n, d in self.draws.items()})
                    for seed in self.seeds:
                        yield self._task(index, label, path, targets, values, seed)
                        index += 1

    def _task(self, index: int, label: str, path: Path,
              targets: Mapping[str, tuple[str, str]], values: Mapping[str, Any],
              seed: int) -> Task:
        sim: dict[str, Any] = {}
        controller: dict[str, Any] = {}
        given = {**self.fixed, **{k: v for k, v in values.items() if k != SCENARIO_COLUMN}}
        for column, value in given.items():
            section, name = targets[column]
            (sim if section == SIM_SECTION else controller)[name] = value
        sim['seed'] = seed
        key = json.dumps({'scenario': self.scenario_hashes[label], 'sim': sim,
                          'controller': controller, 'duration': self.duration},
                         sort_keys=True, default=repr)
        run_id = hashlib.sha256(key.encode()).hexdigest()[:16]
        return Task(index, run_id, str(path), label, dict(values), sim, controller, seed,
                    self.duration, self.window, self.metrics, self.options, self.modules,
                    self.traces, self.trace_points)


def _error(where: str, text: str) -> ConfigError:
    return ConfigError(f'{where}: {text}')


def _number(value: Any, where: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise _error(where, f'{what}: expected a finite number, got {value!r}')
    return float(value)


def _count(value: Any, where: str, what: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _error(where, f'{what}: expected an integer >= {minimum}, got {value!r}')
    return value


def grid_values(name: str, body: Any, where: str) -> tuple[Any, ...]:
    """The points of one grid dimension: ``values``, ``linspace: [a, b, n]`` or
    ``logspace: [a, b, n]`` (n points from a to b, evenly spaced in log; a, b > 0)."""
    if isinstance(body, list):
        body = {'values': body}
    if not isinstance(body, Mapping) or len(body) != 1 or next(iter(body)) not in GRIDS:
        raise _error(where, f'grid.{name}: expected one of {", ".join(GRIDS)} '
                            f'(or a list of values), got {body!r}')
    kind, spec = next(iter(body.items()))
    if kind == 'values':
        if not isinstance(spec, list) or not spec:
            raise _error(where, f'grid.{name}: values is empty: give at least one value')
        return tuple(spec)
    if not isinstance(spec, list) or len(spec) != 3:
        raise _error(where, f'grid.{name}: {kind}: expected [start, stop, count], got {spec!r}')
    start = _number(spec[0], where, f'grid.{name}.{kind} start')
    stop = _number(spec[1], where, f'grid.{name}.{kind} stop')
    if isinstance(spec[2], int) and not isinstance(spec[2], bool) and spec[2] < 1:
        raise _error(where, f'grid.{name}: {kind} count {spec[2]}: the grid is empty')
    count = _count(spec[2], where, f'grid.{name}.{kind} count')
    if kind == 'linspace':
        return tuple(float(v) for v in np.linspace(start, stop, count))
    if start <= 0.0 or stop <= 0.0:
        raise _error(where, f'grid.{name}: logspace needs start and stop > 0, got {spec!r}')
    return tuple(float(v) for v in np.geomspace(start, stop, count))


def draw_values(name: str, body: Any, draws: int, rng: np.random.Generator, where: str
                ) -> tuple[float, ...]:
    """``draws`` values of one random parameter: uniform [low, high], normal [mean, std],
    loguniform [low, high] (low > 0)."""
    if not isinstance(body, Mapping) or len(body) != 1 or next(iter(body)) not in DRAWS:
        raise _error(where, f'random.parameters.{name}: expected one of {", ".join(DRAWS)}, '
                            f'got {body!r}')
    kind, spec = next(iter(body.items()))
    if not isinstance(spec, list) or len(spec) != 2:
        raise _error(where, f'random.parameters.{name}: {kind}: expected two numbers, got '
                            f'{spec!r}')
    a = _number(spec[0], where, f'random.parameters.{name}.{kind}')
    b = _number(spec[1], where, f'random.parameters.{name}.{kind}')
    if kind == 'normal':
        if b < 0.0:
            raise _error(where, f'random.parameters.{name}: normal std {b:g} < 0')
        values = rng.normal(a, b, draws)
    elif kind == 'uniform':
        if b < a:
            raise _error(where, f'random.parameters.{name}: uniform [{a:g}, {b:g}] is empty')
        values = rng.uniform(a, b, draws)
    else:
        if a <= 0.0 or b < a:
            raise _error(where, f'random.parameters.{name}: loguniform needs 0 < low <= high, '
                                f'got {spec!r}')
        values = np.exp(rng.uniform(math.log(a), math.log(b), draws))
    return tuple(float(v) for v in values)


def find_scenario(name: str, study_dir: Path, where: str) -> Path:
    """A scenario file named by the study: relative to the study file, else under config/."""
    for candidate in (study_dir / name, CONFIG_DIR / name):
        if candidate.is_file():
            return candidate.resolve()
    raise _error(where, f'scenario {name!r}: no such file (looked beside the study and in '
                        f'{CONFIG_DIR})')


def resolve_parameter(name: str, scenario: Scenario, where: str) -> tuple[str, str, ParamSpec]:
    """(section, declared name, spec) of a parameter named ``sim_bridge.<name>``,
    ``<controller>.<name>`` or ``<name>`` alone (only one of the two declares it)."""
    from robot_control.controllers import CONTROLLERS
    from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
    law = scenario.controller_name
    tables: dict[str, ParamTable] = {SIM_SECTION: SIM_BRIDGE_PARAMETERS,
                                     law: CONTROLLERS[law].PARAMETERS}
    head, _, rest = name.partition('.')
    if head in tables and rest in tables[head]:
        return head, rest, tables[head][rest]
    if head in CONTROLLERS and head != law and rest in CONTROLLERS[head].PARAMETERS:
        raise _error(where, f'{name}: scenario {scenario.path.name if scenario.path else "?"} '
                            f'runs {law}, not {head}')
    found = [(section, t[name]) for section, t in tables.items() if name in t]
    if len(found) > 1:
        raise _error(where, f'{name}: ambiguous (declared by {" and ".join(s for s, _ in found)}'
                            f'): write {found[0][0]}.{name} or {found[1][0]}.{name}')
    if not found:
        known = [s.name for t in tables.values() for s in t] + \
            [f'{section}.{s.name}' for section, t in tables.items() for s in t]
        close = difflib.get_close_matches(name, known, n=1)
        hint = f' (did you mean {close[0]}?)' if close else ''
        raise _error(where, f'unknown parameter {name!r}: neither {SIM_SECTION} nor {law} '
                            f'declares it{hint}')
    section, spec = found[0]
    return section, name, spec


def _check_value(spec: ParamSpec, value: Any, n_joints: int, where: str, what: str) -> None:
    try:
        spec.validate(value, n_joints)
    except GainError as error:
        raise _error(where, f'{what}: {error}') from None


def read_document(path: str | Path) -> Any:
    """A study or tune file's YAML, read as ROS reads parameter files; ConfigError (one line,
    naming the file) when it cannot be read or parsed."""
    where = str(path)
    try:
        return yaml_load(Path(path).read_text())
    except OSError as error:
        raise _error(where, f'cannot read: {error.strerror}') from None
    except ConfigError as error:
        raise _error(where, str(error)) from None


def load_study(path: str | Path) -> Study:
    """Read and validate a study file; ConfigError (one line) on the first problem."""
    return study_from_document(read_document(path), Path(path))


def study_from_document(document: Any, path: str | Path) -> Study:
    """Validate a study already read (``load_study``'s checks, errors naming ``path``): the
    tune file (robot_control.tune) builds its plan of scenarios this way."""
    from robot_control.replay import robot_description
    from robot_control.study import metrics as study_metrics
    path = Path(path)
    where = str(path)
    if not isinstance(document, Mapping):
        raise _error(where, 'expected a mapping (scenario, grid, metrics, ...)')
    unknown = [k for k in document if k not in KEYS]
    if unknown:
        raise _error(where, f'unknown key {unknown[0]!r} (known: {", ".join(KEYS)})')
    base = path.resolve().parent
    if ('scenario' in document) == ('scenarios' in document):
        raise _error(where, 'give exactly one of scenario (a file) or scenarios (a list)')
    names = document.get('scenarios', [document.get('scenario')])
    if not isinstance(names, list) or not names or \
            not all(isinstance(n, str) and n for n in names):
        raise _error(where, 'scenarios: expected a non-empty list of file names')
    if len(set(names)) != len(names):
        raise _error(where, 'scenarios: a file is named twice')
    files = [(name, find_scenario(name, base, where)) for name in names]
    duration = _number(document.get('duration', 2.0), where, 'duration')
    if duration <= 0.0:
        raise _error(where, f'duration {duration:g}: must be > 0')
    window = _window(document.get('window'), duration, where)
    modules = _modules(document.get('metric_modules', []), base, where)
    study_metrics.load_modules(modules)
    metric_names = document.get('metrics')
    if not isinstance(metric_names, list) or not metric_names or \
            not all(isinstance(m, str) for m in metric_names):
        raise _error(where, 'metrics: expected a non-empty list of metric names')
    for name in metric_names:
        if name not in study_metrics.METRICS:
            close = difflib.get_close_matches(name, list(study_metrics.METRICS), n=1)
            hint = f' (did you mean {close[0]}?)' if close else ''
            raise _error(where, f'unknown metric {name!r}{hint}; known: '
                                f'{", ".join(study_metrics.METRICS)}')
    options = document.get('options', {}) or {}
    if not isinstance(options, Mapping):
        raise _error(where, 'options: expected a mapping')
    fixed = flatten(document.get('set', {}) or {}) if isinstance(
        document.get('set', {}) or {}, Mapping) else None
    if fixed is None:
        raise _error(where, 'set: expected a mapping of parameter: value')
    grid_body = document.get('grid', {}) or {}
    if not isinstance(grid_body, Mapping):
        raise _error(where, 'grid: expected a mapping of parameter: values')
    grid = {str(n): grid_values(str(n), b, where) for n, b in grid_body.items()}
    draws, n_draws = _draws(document.get('random'), where)
    columns = [*grid, *draws]
    for name in columns:
        if name in fixed:
            raise _error(where, f'{name}: both set and varied')
        if columns.count(name) > 1:
            raise _error(where, f'{name}: varied twice (grid and random)')
    replicates = _count(document.get('replicates', 1), where, 'replicates')
    first_seed = document.get('seed')
    targets: dict[str, dict[str, tuple[str, str]]] = {}
    hashes: dict[str, str] = {}
    for label, file in files:
        scenario = load_scenario(file)
        hashes[label] = hashlib.sha256(file.read_bytes()).hexdigest()
        n_joints = robot_description(scenario).n_joints
        resolved: dict[str, tuple[str, str]] = {}
        for column in [*fixed, *columns]:
            section, name, spec = resolve_parameter(column, scenario, where)
            if section == SIM_SECTION and name == SEED_COLUMN:
                raise _error(where, f'{column}: the noise seed is set by seed and replicates')
            if column in fixed:
                points: Sequence[Any] = (fixed[column],)
            else:
                points = grid.get(column) or draws[column]
            for value in points:
                _check_value(spec, value, n_joints, where, f'{column}={value!r} ({label})')
            resolved[column] = (section, name)
        targets[label] = resolved
        if first_seed is None:
            first_seed = int(scenario.sim.get('seed', 0))
    from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
    seed_spec = SIM_BRIDGE_PARAMETERS[SEED_COLUMN]
    seeds = tuple(int(first_seed) + r for r in range(replicates)) if isinstance(
        first_seed, int) and not isinstance(first_seed, bool) else None
    if seeds is None:
        raise _error(where, f'seed: expected an integer, got {first_seed!r}')
    for seed in (seeds[0], seeds[-1]):
        _check_value(seed_spec, seed, 1, where, f'seed {seed}')
    kinds = {SCENARIO_COLUMN: 'categorical'} if len(files) > 1 else {}
    kinds.update({n: 'grid' for n in grid})
    kinds.update({n: 'random' for n in draws})
    traces, trace_points = _traces(document.get('traces'), where)
    study = Study(path.resolve(), tuple(files), grid, draws, seeds, duration, window,
                  tuple(metric_names), dict(options), modules, fixed, targets, hashes,
                  n_draws, kinds, traces, trace_points)
    _check_distinct(study, where)
    return study


def _check_distinct(study: Study, where: str) -> None:
    """Two points of the plan that are the same run (a value listed twice) are refused."""
    if study.total > 100_000:
        return  # (a check of ids would hold them all; values listed twice are rare there)
    seen: dict[str, int] = {}
    for task in study.tasks():
        if task.run_id in seen:
            raise _error(where, f'runs {seen[task.run_id]} and {task.index} are the same run '
                                f'({dict(task.values)}): a value is listed twice')
        seen[task.run_id] = task.index


MAX_TRACE_POINTS = 10_000


def _traces(body: Any, where: str) -> tuple[tuple[str, ...], int]:
    """``traces: {signals: [...], points: N}``: which signals each row keeps, N samples."""
    from robot_control.study.metrics import TRACE_SIGNALS
    if body is None:
        return (), 0
    if not isinstance(body, Mapping) or set(body) - {'signals', 'points'}:
        raise _error(where, 'traces: expected signals (a list) and points (a count)')
    signals = body.get('signals')
    if not isinstance(signals, list) or not signals or \
            not all(isinstance(s, str) for s in signals):
        raise _error(where, 'traces.signals: expected a non-empty list of signal names (known: '
                            f'{", ".join(TRACE_SIGNALS)})')
    for signal in signals:
        if signal not in TRACE_SIGNALS:
            close = difflib.get_close_matches(signal, list(TRACE_SIGNALS), n=1)
            hint = f' (did you mean {close[0]}?)' if close else ''
            raise _error(where, f'traces.signals: unknown signal {signal!r}{hint}; known: '
                                f'{", ".join(TRACE_SIGNALS)}')
    if len(set(signals)) != len(signals):
        raise _error(where, 'traces.signals: a signal is named twice')
    points = _count(body.get('points', 200), where, 'traces.points', minimum=2)
    if points > MAX_TRACE_POINTS:
        raise _error(where, f'traces.points {points}: at most {MAX_TRACE_POINTS} (the traces '
                            'are for envelopes; a run of its own records every tick)')
    return tuple(signals), points


def _window(body: Any, duration: float, where: str) -> tuple[float, float | None]:
    if body is None:
        return 0.0, None
    if not isinstance(body, list) or len(body) != 2:
        raise _error(where, f'window: expected [start, end] in sim seconds, got {body!r}')
    start = _number(body[0], where, 'window start')
    end = None if body[1] is None else _number(body[1], where, 'window end')
    if start < 0.0 or (end is not None and not start < end) or start >= duration:
        raise _error(where, f'window {body!r}: expected 0 <= start < end, start < duration '
                            f'{duration:g}')
    return start, end


def _draws(body: Any, where: str) -> tuple[dict[str, tuple[float, ...]], int]:
    if body is None:
        return {}, 0
    if not isinstance(body, Mapping) or set(body) - {'draws', 'seed', 'parameters'}:
        raise _error(where, 'random: expected draws, seed and parameters')
    draws = _count(body.get('draws'), where, 'random.draws')
    seed = _count(body.get('seed', 0), where, 'random.seed', minimum=0)
    parameters = body.get('parameters')
    if not isinstance(parameters, Mapping) or not parameters:
        raise _error(where, 'random.parameters: expected a mapping of parameter: distribution')
    rng = np.random.default_rng(seed)
    return {str(n): draw_values(str(n), b, draws, rng, where)
            for n, b in parameters.items()}, draws


def _modules(body: Any, base: Path, where: str) -> tuple[str, ...]:
    if not isinstance(body, list) or not all(isinstance(m, str) for m in body):
        raise _error(where, 'metric_modules: expected a list of module names or .py files')
    out = []
    for module in body:
        if module.endswith('.py'):
            file = (base / module).resolve()
            if not file.is_file():
                raise _error(where, f'metric_modules: {module}: no such file')
            out.append(str(file))
        else:
            out.append(module)
    return tuple(out)


def yaml_load(text: str) -> Any:
    """YAML read as the scenario files are (numbers as ROS reads them, no duplicate keys)."""
    import yaml

    from robot_control.scenario import read_parameter_file
    try:
        return read_parameter_file(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        line = f'line {mark.line + 1}: ' if mark is not None else ''
        raise ConfigError(f'{line}malformed YAML: {getattr(error, "problem", error)}'
                          ) from None


__all__ = ['Study', 'Task', 'load_study', 'study_from_document']
