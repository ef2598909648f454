"""Metrics of one run, computed from the run itself (its RunLog and a per-tick collector).

A metric is a function of a ``RunRecord`` returning a number, None (not measurable here: a
null in the row), or a mapping ``{suffix: number}`` (columns ``name.suffix``; the suffix ''
is the column ``name`` itself). Register one with the decorator, in a module the study lists
under ``metric_modules``; the engine never needs to know it::

    from robot_control.study.metrics import metric

    @metric('final_speed', 'rad/s')
    def final_speed(run):
        return float(abs(run.velocity[-1]).max())

Everything is measured over the study's window of sim time. Errors are desired - measured
(notes eq 18's e = q_d - q); for the task-space laws (``position_error`` in the law's state)
the tool's position error |x - x_d| instead (m). Step metrics are ``robot_control.metrics``'
(rise 10-90 %, overshoot %, settling 2 %, steady-state error), per joint that has a step.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from robot_control.metrics import find_step, step_metrics

Value = float | None | Mapping[str, float | None]


@dataclass(frozen=True)
class Metric:
    """A registered metric: its column name, unit and function."""

    name: str
    unit: str
    function: Callable[['RunRecord'], Value]
    description: str = ''


METRICS: dict[str, Metric] = {}


def metric(name: str, unit: str = '', description: str = ''
           ) -> Callable[[Callable[['RunRecord'], Value]], Callable[['RunRecord'], Value]]:
    """Register ``function(run) -> value`` as the metric ``name`` (a column of the rows)."""
    def register(function: Callable[['RunRecord'], Value]) -> Callable[['RunRecord'], Value]:
        doc = (function.__doc__ or '').strip().splitlines()
        METRICS[name] = Metric(name, unit, function, description or (doc[0] if doc else ''))
        return function
    return register


_LOADED: set[str] = set()


def load_modules(modules: tuple[str, ...] | list[str]) -> None:
    """Import the user's metric modules (a dotted name, or a path to a .py file) once."""
    for module in modules:
        if module in _LOADED:
            continue
        if module.endswith('.py'):
            name = f'robot_control_study_user_{abs(hash(module)):x}'
            spec = importlib.util.spec_from_file_location(name, module)
            assert spec is not None and spec.loader is not None
            loaded = importlib.util.module_from_spec(spec)
            sys.modules[name] = loaded
            spec.loader.exec_module(loaded)
        else:
            importlib.import_module(module)
        _LOADED.add(module)


# fields of the law's ~/state kept every tick (those present): what the metrics below read
COLLECTED = ('position_error', 'saturated', 'measured_wrench')


class Collector:
    """Passed to ``run(..., on_tick=...)``: keeps a few fields of the law's state per tick.

    ``on_tick`` runs before tick k is measured, so it sees the state tick k - 1 left; the
    last tick's state is the RunLog's ``final_state`` (``finish``)."""

    def __init__(self) -> None:
        self.ticks = 0  # on_tick calls: 0 means nothing was simulated
        self.states: dict[str, list[np.ndarray]] = {}
        self._fields: tuple[str, ...] | None = None

    def __call__(self, plant: Any, controller: Any, k: int) -> None:
        """Keep the state of the tick before this one."""
        self.ticks += 1
        if k == 0:
            return
        self._keep(controller.last_state)

    def _keep(self, state: Mapping[str, np.ndarray]) -> None:
        if self._fields is None:
            self._fields = tuple(f for f in COLLECTED if f in state)
            self.states = {f: [] for f in self._fields}
        for name in self._fields:
            self.states[name].append(np.array(state[name], dtype=float))

    def finish(self, final_state: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The collected fields as arrays, one row per tick, the last tick's included."""
        if final_state:
            self._keep(final_state)
        return {k: np.asarray(v) for k, v in self.states.items()}


@dataclass
class RunRecord:
    """One finished run as the metrics see it: arrays over the window, one row per tick."""

    time: np.ndarray
    position: np.ndarray  # the joints' measured angles (robot.joint_names order)
    velocity: np.ndarray
    desired: np.ndarray
    command: np.ndarray  # V, the law's output per motor
    current: np.ndarray  # A, measured per motor
    wrench: np.ndarray | None  # the F/T sensor's (N, N.m) where the robot has one
    states: Mapping[str, np.ndarray]  # COLLECTED fields of the law's state
    final_state: Mapping[str, np.ndarray]
    joint_names: tuple[str, ...]
    voltage_limits: np.ndarray
    dt: float
    estimate: np.ndarray | None = None  # the adaptive law's theta_hat per tick
    estimate_names: tuple[str, ...] = ()
    estimate_truth: np.ndarray | None = None
    full_time: np.ndarray | None = None  # every tick (step detection looks before the window)
    full_position: np.ndarray | None = None
    full_desired: np.ndarray | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    cache: dict[str, Any] = field(default_factory=dict)

    def option(self, name: str, default: Any = None) -> Any:
        """A study option (``options:`` in the study file)."""
        return self.options.get(name, default)

    @property
    def error(self) -> np.ndarray:
        """q_d - q per joint and tick."""
        return self.desired - self.position


def _rows(values: Any, n: int) -> np.ndarray:
    """A log column (one array per tick) as an n x k float array (numpy's reading: ragged
    rows are refused, never reshaped into something else)."""
    return np.asarray(values, dtype=float).reshape(n, -1)


def record(log: Any, states: Mapping[str, np.ndarray], robot: Any, dt: float,
           window: tuple[float, float | None], options: Mapping[str, Any]) -> RunRecord:
    """A RunRecord of ``log`` (robot_control.runner.RunLog) over ``window``."""
    time = np.asarray(log.time, dtype=float)
    start, end = window
    keep = time >= start - 1e-12
    if end is not None:
        keep &= time <= end + 1e-12
    columns = [log.names.index(n) for n in log.joint_names]
    n = len(time)
    position = _rows(log.position, n)[:, columns]
    velocity = _rows(log.velocity, n)[:, columns]
    desired = _rows(log.desired, n)

    def cut(values: Any) -> np.ndarray:
        return _rows(values, n)[keep] if n else np.asarray(values, dtype=float)

    return RunRecord(
        time=time[keep], position=position[keep], velocity=velocity[keep],
        desired=desired[keep], command=cut(log.command), current=cut(log.current),
        wrench=cut(log.wrench) if len(log.wrench) == n and n else None,
        states={k: v.reshape(n, -1)[keep] for k, v in states.items() if len(v) == n},
        final_state=log.final_state, joint_names=tuple(log.joint_names),
        voltage_limits=np.asarray(robot.voltage_limits, dtype=float), dt=dt,
        estimate=cut(log.estimate) if len(log.estimate) == n and n else None,
        estimate_names=tuple(log.estimate_names), estimate_truth=log.estimate_truth,
        full_time=time, full_position=position, full_desired=desired, options=options)


def per_joint(run: RunRecord, values: np.ndarray, combine: Callable = np.max
              ) -> dict[str, float | None]:
    """{'': the combined value, joint: value ...} (the joints only when there are several)."""
    out: dict[str, float | None] = {'': float(combine(values))}
    if len(values) > 1:
        out.update({name: float(v) for name, v in zip(run.joint_names, values)})
    return out


def _task_error(run: RunRecord) -> np.ndarray | None:
    """|x - x_d| per tick for the task-space laws (their state's position_error), else None."""
    error = run.states.get('position_error')
    return None if error is None else np.linalg.norm(error, axis=1)


@metric('rms_error', 'rad | m', 'RMS tracking error over the window, per joint (largest '
        "of the joints) or the tool's |x - x_d| for task-space laws")
def rms_error(run: RunRecord) -> Value:
    """RMS tracking error over the window."""
    if not len(run.time):
        return None
    task = _task_error(run)
    if task is not None:
        return float(np.sqrt(np.mean(task**2)))
    return per_joint(run, np.sqrt(np.mean(run.error**2, axis=0)))


@metric('max_error', 'rad | m', 'largest |tracking error| over the window (per joint)')
def max_error(run: RunRecord) -> Value:
    """Largest absolute tracking error over the window."""
    if not len(run.time):
        return None
    task = _task_error(run)
    if task is not None:
        return float(np.max(task))
    return per_joint(run, np.max(np.abs(run.error), axis=0))


@metric('final_error', 'rad | m', 'tracking error at the last tick of the window')
def final_error(run: RunRecord) -> Value:
    """|error| at the end of the window."""
    if not len(run.time):
        return None
    task = _task_error(run)
    if task is not None:
        return float(task[-1])
    return per_joint(run, np.abs(run.error[-1]))


def _steps(run: RunRecord) -> dict[str, Any]:
    """Step metrics per joint with one step in its reference (from the step to the window's
    end), cached on the record."""
    if 'steps' in run.cache:
        return run.cache['steps']
    out = {}
    assert run.full_time is not None and run.full_desired is not None
    assert run.full_position is not None
    end = run.time[-1] if len(run.time) else run.full_time[-1]
    for j, name in enumerate(run.joint_names):
        found = find_step(run.full_desired[:, j])
        if found is None:
            continue
        index, target = found
        last = int(np.searchsorted(run.full_time, end + 1e-12))
        if last - index < 2:
            continue
        out[name] = step_metrics(run.full_time[index:last], run.full_position[index:last, j],
                                 target, start_value=float(run.full_desired[index - 1, j])
                                 if index else None)
    run.cache['steps'] = out
    return out


def _step_metric(run: RunRecord, read: Callable[[Any], float | None], combine: Callable
                 ) -> Value:
    steps = _steps(run)
    if not steps:
        return None
    values = {name: read(m) for name, m in steps.items()}
    known = [v for v in values.values() if v is not None]
    out: dict[str, float | None] = {
        '': None if len(known) < len(values) else float(combine(known))}
    if len(run.joint_names) > 1:
        out.update(values)
    return out


@metric('rise_time', 's', 'step: 10-90 % rise time (largest of the stepped joints)')
def rise_time(run: RunRecord) -> Value:
    """10-90 % rise time of the step (robot_control.metrics)."""
    return _step_metric(run, lambda m: m.rise_time, max)


@metric('overshoot', '%', 'step: overshoot in % of the step')
def overshoot(run: RunRecord) -> Value:
    """Overshoot in % of the step."""
    return _step_metric(run, lambda m: m.overshoot, max)


@metric('settling_time', 's', 'step: 2 % settling time (null: not settled by the end)')
def settling_time(run: RunRecord) -> Value:
    """2 % settling time from the step; null when not settled at the window's end."""
    return _step_metric(run, lambda m: m.settling_time, max)


@metric('settled', '', 'step: 1 when every stepped joint ends inside the 2 % band, else 0')
def settled(run: RunRecord) -> Value:
    """1.0 when every stepped joint is inside its 2 % band at the end, else 0.0."""
    return _step_metric(run, lambda m: float(m.settled), min)


@metric('steady_state_error', 'rad', 'step: target - last value (largest |.|)')
def steady_state_error(run: RunRecord) -> Value:
    """Target - last value of the step response."""
    return _step_metric(run, lambda m: m.steady_state_error,
                        lambda v: max(v, key=abs))


def _peak(values: np.ndarray) -> Value:
    """Largest |value| over ticks and motors (None without ticks)."""
    return float(np.max(np.abs(values))) if values.size else None


def _largest_rms(values: np.ndarray) -> Value:
    """The RMS over the ticks of the motor whose RMS is largest (None without ticks)."""
    return float(np.max(np.sqrt(np.mean(values**2, axis=0)))) if values.size else None


@metric('peak_voltage', 'V', 'largest |V| commanded, over the motors')
def peak_voltage(run: RunRecord) -> Value:
    """Largest |commanded voltage|."""
    return _peak(run.command)


@metric('rms_voltage', 'V', 'RMS commanded voltage (largest of the motors)')
def rms_voltage(run: RunRecord) -> Value:
    """RMS commanded voltage, the largest motor's."""
    return _largest_rms(run.command)


@metric('peak_current', 'A', 'largest |measured current|, over the motors')
def peak_current(run: RunRecord) -> Value:
    """Largest |measured motor current|."""
    return _peak(run.current)


@metric('rms_current', 'A', 'RMS measured current (largest of the motors)')
def rms_current(run: RunRecord) -> Value:
    """RMS measured current, the largest motor's."""
    return _largest_rms(run.current)


@metric('saturation', '', 'share of ticks with a motor at its voltage limit')
def saturation(run: RunRecord) -> Value:
    """Share of the window's ticks on which some motor's command saturated."""
    if not len(run.time):
        return None
    flags = run.states.get('saturated')
    if flags is None:
        limits = run.voltage_limits[:run.command.shape[1]]
        flags = np.abs(run.command) >= limits * (1.0 - 1e-9)
    return float(np.mean(np.any(np.asarray(flags) > 0.5, axis=1)))


@metric('energy', 'J', 'electrical energy into the motors, sum of V I dt (regeneration '
        'counts negative)')
def energy(run: RunRecord) -> Value:
    """Electrical energy: the window's sum over ticks and motors of V I dt."""
    if not run.command.size:
        return None
    n = min(run.command.shape[1], run.current.shape[1])
    return float(np.sum(run.command[:, :n] * run.current[:, :n]) * run.dt)


def _force(run: RunRecord) -> np.ndarray | None:
    """|F| of the F/T sensor per tick (N)."""
    return None if run.wrench is None or not len(run.wrench) else \
        np.linalg.norm(run.wrench[:, :3], axis=1)


@metric('mean_force', 'N', 'mean |F| of the F/T sensor over the window')
def mean_force(run: RunRecord) -> Value:
    """Mean contact force magnitude."""
    force = _force(run)
    return None if force is None else float(np.mean(force))


@metric('max_force', 'N', 'largest |F| of the F/T sensor')
def max_force(run: RunRecord) -> Value:
    """Largest contact force magnitude."""
    force = _force(run)
    return None if force is None else float(np.max(force))


@metric('force_error', 'N', 'mean |F| - options.force_target (null without a target)')
def force_error(run: RunRecord) -> Value:
    """Mean contact force minus the study's ``force_target`` option."""
    force, target = _force(run), run.option('force_target')
    return None if force is None or target is None else float(np.mean(force) - target)


def _steady_force(run: RunRecord) -> tuple[np.ndarray, float] | None:
    """|F| over the window and its steady value (``_final_force``); None without contact."""
    force = _force(run)
    if force is None:
        return None
    final = _final_force(run, force)
    return None if final <= 1e-9 else (force, final)


def _final_force(run: RunRecord, force: np.ndarray) -> float:
    """The steady |F|: the mean over the window's last ``options.force_settle`` seconds (default
    its last tenth)."""
    span = run.option('force_settle')
    if span is None:
        span = 0.1 * (run.time[-1] - run.time[0])
    return float(np.mean(force[run.time >= run.time[-1] - float(span) - 1e-12]))


@metric('force_overshoot', '%', 'largest |F| above the steady |F| (the mean over the last '
        'options.force_settle s of the window, default its last tenth), in % of it')
def force_overshoot(run: RunRecord) -> Value:
    """(max |F| - F_ss) / F_ss x 100 over the window; null without a steady force."""
    steady = _steady_force(run)
    if steady is None:
        return None
    force, final = steady
    return float(max(0.0, (np.max(force) - final) / final * 100.0))


@metric('force_settling_time', 's', 'from the window start until |F| stays within '
        'options.force_band (default 5 %) of the steady |F| (null: never settled)')
def force_settling_time(run: RunRecord) -> Value:
    """Sim time from the window's start after which |F| stays in the band around F_ss."""
    steady = _steady_force(run)
    if steady is None:
        return None
    force, final = steady
    outside = np.nonzero(np.abs(force - final) > float(run.option('force_band', 0.05)) * final)[0]
    if not len(outside):
        return 0.0
    if outside[-1] == len(force) - 1:
        return None
    return float(run.time[outside[-1] + 1] - run.time[0])


@metric('force_dropouts', '', 'times the contact is lost after it was made: |F| falls below '
        '5 % of the steady |F| (a bounce off the surface)')
def force_dropouts(run: RunRecord) -> Value:
    """Contact-to-no-contact transitions of |F| (threshold 5 % of F_ss) over the window."""
    steady = _steady_force(run)
    if steady is None:
        return None
    force, final = steady
    touching = force > 0.05 * final
    return float(np.count_nonzero(touching[:-1] & ~touching[1:]))


@metric('itae', 'rad.s^2', 'integral of (t - t_0) |q_d - q| dt (largest of the joints), over '
        'each of options.itae_segments {name: [t_0, t_1]} (columns itae.<name>), else the window')
def itae(run: RunRecord) -> Value:
    """ITAE of the joint error from each segment's start (a step, a load step), or over the
    window from its start."""
    segments = run.option('itae_segments')
    assert run.full_time is not None and run.full_position is not None \
        and run.full_desired is not None
    if not segments:
        if not len(run.time):
            return None
        return float(np.max(np.sum((run.time - run.time[0])[:, None] * np.abs(run.error),
                                   axis=0) * run.dt))
    out: dict[str, float | None] = {}
    time, error = run.full_time, np.abs(run.full_desired - run.full_position)
    for name, (start, end) in segments.items():
        keep = (time >= start - 1e-12) & (time < end - 1e-12)
        out[str(name)] = float(np.max(np.sum((time[keep] - start)[:, None] * error[keep],
                                             axis=0) * run.dt)) if keep.any() else None
    return out


@metric('estimate', '', "the adaptive law's estimates at the end, by name")
def estimate(run: RunRecord) -> Value:
    """theta_hat at the last tick (columns estimate.<name>)."""
    if run.estimate is None or not len(run.estimate):
        return None
    return {name: float(v) for name, v in zip(run.estimate_names, run.estimate[-1])}


@metric('estimate_error', '', 'theta_hat - the true value at the end, by name')
def estimate_error(run: RunRecord) -> Value:
    """theta_hat - theta at the last tick."""
    if run.estimate is None or not len(run.estimate) or run.estimate_truth is None:
        return None
    error = run.estimate[-1] - np.asarray(run.estimate_truth, dtype=float)
    return {name: float(v) for name, v in zip(run.estimate_names, error)}


# signals a study may keep per run, decimated (``traces:`` in the study file): name -> what
TRACE_SIGNALS = {
    'error': "q_d - q per joint (rad), or the tool's |x - x_d| for task-space laws (m)",
    'position': 'measured joint angles (rad)',
    'desired': 'reference joint angles q_d (rad)',
    'velocity': 'measured joint speeds (rad/s)',
    'command': 'commanded voltage per motor (V)',
    'current': 'measured current per motor (A)',
    'force': '|F| of the F/T sensor (N)',
}
TRACE_PREFIX = 'trace.'


def _trace_signal(run: RunRecord, signal: str) -> np.ndarray | None:
    """One signal over the window, one row per tick (None where the run has none)."""
    if signal == 'error':
        task = _task_error(run)
        return run.error if task is None else task[:, None]
    if signal == 'force':
        force = _force(run)
        return None if force is None else force[:, None]
    return getattr(run, signal)


def traces(run: RunRecord, signals: tuple[str, ...] | list[str], points: int
           ) -> dict[str, list[float]]:
    """The signals decimated to ``points`` samples over the window (ticks picked evenly, the
    first and the last kept; every tick when there are fewer): columns ``trace.time`` and
    ``trace.<signal>``, per joint ``trace.<signal>.<joint>`` on a robot of several."""
    n = len(run.time)
    pick = np.unique(np.round(np.linspace(0, n - 1, points)).astype(int)) if n > points \
        else np.arange(n)
    out = {f'{TRACE_PREFIX}time': run.time[pick].tolist()}
    for signal in signals:
        values = _trace_signal(run, signal)
        if values is None or len(values) != n:
            continue
        values = values.reshape(n, -1)[pick]
        if values.shape[1] == 1:
            out[f'{TRACE_PREFIX}{signal}'] = values[:, 0].tolist()
            continue
        names = run.joint_names if values.shape[1] == len(run.joint_names) else \
            tuple(str(i) for i in range(values.shape[1]))
        for j, name in enumerate(names):
            out[f'{TRACE_PREFIX}{signal}.{name}'] = values[:, j].tolist()
    return out


def columns(name: str, value: Value) -> dict[str, float | None]:
    """A metric's value as row columns (``name`` and ``name.suffix``), numbers as float."""
    if value is None or not isinstance(value, Mapping):
        return {name: None if value is None else float(value)}
    return {(f'{name}.{k}' if k else name): (None if v is None else float(v))
            for k, v in value.items()}


def compute(run: RunRecord, names: tuple[str, ...] | list[str]) -> dict[str, float | None]:
    """Every named metric as columns (a metric that raises propagates: the run failed)."""
    out: dict[str, float | None] = {}
    for name in names:
        out.update(columns(name, METRICS[name].function(run)))
    return out
