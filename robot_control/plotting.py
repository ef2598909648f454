"""PNG plots of a run: joint angles vs reference, voltages, currents (and the wrench, and an
adaptive controller's estimates next to the true values).

``plot_run`` draws the embedded runner's RunLog; ``plot_bag`` (``robot-control plot``) draws any
of our bags -- the runner's, the recorder node's, a ``ros2 bag record -s mcap`` directory -- by
header stamp: joints against ``*/desired``, ``/motor_voltage``, ``/wrench``, the ``*/state``
fields, with the step metrics of ``robot_control.metrics`` and, given a PID/PD step scenario,
the closed-loop step response the analysis predicts.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from robot_control import messages as msgs
from robot_control.bag import BagContents, CorruptChunk
from robot_control.errors import BagError, ConfigError
from robot_control.metrics import StepMetrics, closed_loop_step, find_step, step_metrics
from robot_control.outputs import written
from robot_control.runner import RunLog
from robot_control.scenario import Scenario


TRACKING_ERROR = 'tracking error q - q_d [mrad]'
TASK_ERROR = 'tool position error x - x_d [mm]'
FORCE_ERROR = 'force error F_d - F_e [N]'
WRENCH_AXES = ('x', 'y', 'z', 'rx', 'ry', 'rz')
ERROR_FIELDS = {'position_error': (TASK_ERROR, 1e3), 'force_error': (FORCE_ERROR, 1.0)}


def plot_run(log: RunLog, path: str | Path, title: str = '') -> Path:
    """Write a PNG of ``log`` to ``path`` and return the path: the joints (with their
    reference, where the law follows one), the tracking error on its own panel -- q - q_d in
    mrad, or a task-space law's x - x_d in mm: on the angles' axis it hides under the lines
    -- a force law's F_d - F_e in N, the voltages, currents, wrench and estimates."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    data = log.arrays()
    t = data['time']
    task = 'task_error' in data
    rows = 4 + ('force_error' in data) + ('wrench' in data) + ('estimate' in data)
    figure, axes = plt.subplots(rows, 1, figsize=(8, 2.4 * rows), sharex=True)
    positions = {name: data['position'][:, i] for i, name in enumerate(log.names)}
    for j, name in enumerate(log.joint_names):
        line, = axes[0].plot(t, positions[name], label=f'{name}')
        if not task:  # (a task-space law follows its tool target, not a joint reference)
            axes[0].plot(t, data['desired'][:, j], '--', color=line.get_color(),
                         label=f'{name} desired')
            axes[1].plot(t, 1e3 * (positions[name] - data['desired'][:, j]),
                         color=line.get_color(), label=name)
    axes[0].set_ylabel('angle [rad]')
    axes[0].legend(fontsize='small')
    if task:
        for k, axis in enumerate('xyz'):
            axes[1].plot(t, 1e3 * data['task_error'][:, k], label=axis)
    axes[1].axhline(0.0, color='0.6', linewidth=0.6)
    axes[1].set_ylabel(TASK_ERROR if task else TRACKING_ERROR)
    axes[1].legend(fontsize='small')
    row = 2
    if 'force_error' in data:
        for k in range(data['force_error'].shape[1]):
            axes[row].plot(t, data['force_error'][:, k], label=WRENCH_AXES[k])
        axes[row].axhline(0.0, color='0.6', linewidth=0.6)
        axes[row].set_ylabel(FORCE_ERROR)
        axes[row].legend(fontsize='small')
        row += 1
    for j in range(data['command'].shape[1]):
        axes[row].plot(t, data['command'][:, j], label=f'motor {j + 1}')
        axes[row + 1].plot(t, data['current'][:, j], label=f'motor {j + 1}')
    axes[row].set_ylabel('voltage [V]')
    axes[row + 1].set_ylabel('current [A]')
    row += 2
    if 'wrench' in data:
        for k, axis in enumerate('xyz'):
            axes[row].plot(t, data['wrench'][:, k], label=f'F_{axis}')
        axes[row].set_ylabel('F/T force [N]')
        axes[row].legend(fontsize='small')
    if 'estimate' in data:  # theta_hat (solid) next to the plant's true values (dashed)
        axis = axes[-1]
        truth = log.estimate_truth if log.estimate_truth is not None else np.zeros(0)
        for k, name in enumerate(log.estimate_names):
            line, = axis.plot(t, data['estimate'][:, k], label=f'{name} estimate')
            if k < len(truth):
                axis.axhline(truth[k], linestyle='--', color=line.get_color(),
                             label=f'{name} true')
        axis.set_ylabel('parameters')
        axis.legend(fontsize='small')
    axes[-1].set_xlabel('sim time [s]')
    if title:
        axes[0].set_title(title)
    return save_figure(figure, path)


def save_figure(figure: Any, path: str | Path) -> Path:
    """Lay out, write (making the folder) and close a matplotlib figure; its path."""
    figure.tight_layout()
    return write_figure(figure, path)


def write_figure(figure: Any, path: str | Path) -> Path:
    """Write a matplotlib figure to ``path`` -- in the format its suffix names, under a
    temporary name renamed once complete (``outputs.written``: a full disk leaves no partial
    image) -- and close it; its path."""
    import matplotlib.pyplot as plt
    out = Path(path)
    try:
        with written(out) as temporary:
            figure.savefig(temporary, dpi=90, format=out.suffix.lstrip('.').lower() or 'png')
    finally:
        plt.close(figure)
    return out


def final_error(log: RunLog) -> np.ndarray:
    """Reference minus measured joint angle at the last tick."""
    data = log.arrays()
    index = [log.names.index(n) for n in log.joint_names]
    return data['desired'][-1] - data['position'][-1, index]


# -- any bag: robot-control plot ------------------------------------------------------------

HELD_TOLERANCE = 1e-6  # a joint this close to a reference held from the start is not stepped
MAX_STATE_PANELS = 4  # numeric ~/state fields drawn (each its own panel), flags share one more
WRENCH_NAMES = ('force.x', 'force.y', 'force.z', 'torque.x', 'torque.y', 'torque.z')


@dataclass(frozen=True)
class Series:
    """One topic's values by header stamp: ``time`` [s] increasing, ``values[k]`` the row of
    ``names`` at ``time[k]``. A second message with a stamp already seen is dropped
    (``duplicates``: sim_bridge's re-offers, or a reset), ``out_of_order`` counts messages
    stamped before one that came earlier (sorted here), ``skipped`` those whose names or
    sizes differ from the first message's."""

    topic: str
    names: tuple[str, ...]
    time: np.ndarray
    values: np.ndarray
    duplicates: int = 0
    out_of_order: int = 0
    skipped: int = 0

    def column(self, name: str) -> np.ndarray:
        """The values of ``name`` over time."""
        return self.values[:, self.names.index(name)]


class _SeriesBuilder:
    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.names: tuple[str, ...] | None = None
        self.rows: dict[int, np.ndarray] = {}
        self.latest = -1
        self.duplicates = self.out_of_order = self.skipped = 0

    def add(self, stamp_ns: int, names: Sequence[str], values: Sequence[float]) -> None:
        row = np.asarray(values, dtype=float).ravel()
        names = tuple(names)
        if self.names is None:
            self.names = names
        if names != self.names or row.size != len(names):
            self.skipped += 1
            return
        if stamp_ns in self.rows:
            self.duplicates += 1
            return
        if stamp_ns < self.latest:
            self.out_of_order += 1
        self.latest = max(self.latest, stamp_ns)
        self.rows[stamp_ns] = row

    def build(self) -> Series:
        stamps = sorted(self.rows)
        names = self.names or ()
        values = np.array([self.rows[s] for s in stamps]) if stamps else \
            np.zeros((0, len(names)))
        return Series(self.topic, names, np.array(stamps, dtype=float) * 1e-9,
                      values.reshape(len(stamps), len(names)), self.duplicates,
                      self.out_of_order, self.skipped)


@dataclass
class BagSeries:
    """What ``read_series`` took from a bag: joint positions (``/joint_states``), the
    references (``*/desired``, one per controller), the commands (``/motor_voltage``, volts),
    the wrench (``/wrench``) and the controllers' states (``*/state``); ``counts`` holds the
    messages read per topic, ``ignored`` the topics not plotted, ``undecoded`` a line per topic
    whose messages could not be decoded (``BagContents.undecoded_lines``)."""

    path: Path
    counts: dict[str, int]
    positions: Series | None = None
    desired: dict[str, Series] = field(default_factory=dict)
    command: Series | None = None
    wrench: Series | None = None
    states: dict[str, Series] = field(default_factory=dict)
    ignored: tuple[str, ...] = ()
    truncated: bool = False
    problem: str = ''
    corrupt: tuple[CorruptChunk, ...] = ()
    undecoded: tuple[str, ...] = ()

    def all_series(self) -> list[Series]:
        """Every series read."""
        found = [self.positions, self.command, self.wrench, *self.desired.values(),
                 *self.states.values()]
        return [s for s in found if s is not None]


def _wrench_row(message: Any) -> list[float]:
    return [float(v) for v in msgs.wrench_vector(message)]


def read_series(path: str | Path) -> BagSeries:
    """The plotted topics of any of our bags -- the embedded runner's, the recorder node's,
    a ``ros2 bag record -s mcap`` directory -- by header stamp (rosbag2 logs the receive
    time, wall clock unless --use-sim-time; the stamp is the tick's sim time in all three)."""
    from robot_control.bag import iter_bag
    path = Path(path)
    contents = BagContents({}, False)
    builders: dict[str, _SeriesBuilder] = {}
    counts: dict[str, int] = {}
    ignored: set[str] = set()

    def builder(topic: str) -> _SeriesBuilder:
        if topic not in builders:
            builders[topic] = _SeriesBuilder(topic)
        return builders[topic]

    for message in iter_bag(path, contents):
        topic, msgtype, body = message.topic, message.msgtype, message.message
        counts[topic] = counts.get(topic, 0) + 1
        stamp = message.stamp_ns
        if msgtype == msgs.JOINT_STATE and topic == msgs.TOPIC_JOINT_STATES:
            builder(topic).add(stamp, body.name, body.position)
        elif msgtype == msgs.JOINT_STATE and topic == msgs.TOPIC_MOTOR_VOLTAGE:
            builder(topic).add(stamp, body.name, body.effort)
        elif msgtype == msgs.JOINT_STATE and topic.endswith('/state'):
            builder(topic).add(stamp, body.name, body.position)
        elif msgtype == msgs.JOINT_TRAJECTORY and topic.endswith('/desired'):
            if body.points:
                builder(topic).add(stamp, body.joint_names, body.points[0].positions)
            else:
                builder(topic).skipped += 1
        elif msgtype == msgs.WRENCH_STAMPED and topic == msgs.TOPIC_WRENCH:
            builder(topic).add(stamp, WRENCH_NAMES, _wrench_row(body))
        else:
            ignored.add(topic)
    built = {topic: b.build() for topic, b in builders.items()}
    return BagSeries(
        path=path, counts=counts, positions=built.get(msgs.TOPIC_JOINT_STATES),
        desired={t: s for t, s in sorted(built.items()) if t.endswith('/desired')},
        command=built.get(msgs.TOPIC_MOTOR_VOLTAGE), wrench=built.get(msgs.TOPIC_WRENCH),
        states={t: s for t, s in sorted(built.items()) if t.endswith('/state')
                and t != msgs.TOPIC_JOINT_STATES},
        ignored=tuple(sorted(ignored)), truncated=contents.truncated,
        problem=contents.problem, corrupt=tuple(contents.corrupt),
        undecoded=tuple(contents.undecoded_lines()))


@dataclass(frozen=True)
class StepResponse:
    """One joint's step in a bag: the reference stepped from ``reference_before`` to
    ``target`` at ``time`` [s] (the first stamp with the new value) with the joint at
    ``start_value``; ``metrics`` as measured on the joint's positions from then on."""

    joint: str
    time: float
    reference_before: float | None  # None: the reference held the target from the start
    target: float
    start_value: float
    metrics: StepMetrics


def measured_step(times: np.ndarray, position: np.ndarray, reference_times: np.ndarray,
                  reference: np.ndarray, joint: str = '', band: float = 0.02
                  ) -> StepResponse | None:
    """The step metrics of ``position`` when ``reference`` holds one step (None otherwise:
    a ramp, a trajectory, no position sample after the step). A reference held from its
    first message is a step at that stamp unless the joint is already there. The joint's
    value at the step is its sample at the step's stamp (the measurement the step was first
    answered with), else the last one before it; the metrics' time 0 is the step."""
    found = find_step(reference)
    if found is None and reference.size and np.all(reference == reference[0]):
        found = (0, float(reference[0]))  # held from the first message: a step at its stamp
    if found is None:
        return None
    index, target = found
    step_time = float(reference_times[index])
    finite = np.isfinite(position)
    times, position = times[finite], position[finite]
    before = np.nonzero(times <= step_time)[0]
    after = times >= step_time
    if not before.size or np.count_nonzero(after) < 2:
        return None
    start_value = float(position[before[-1]])
    t, v = times[after] - step_time, position[after]
    if t[0] > 0.0:  # no sample at the step's own stamp: the last one before stands for it
        t, v = np.concatenate([[0.0], t]), np.concatenate([[start_value], v])
    if abs(target - start_value) <= HELD_TOLERANCE * max(1.0, abs(target)):
        return None  # nothing to step (a reference held, and the joint there already)
    before_step = float(reference[index - 1]) if index > 0 else None
    return StepResponse(joint, step_time, before_step, target, start_value,
                        step_metrics(t, v, target, start_value, band))


@dataclass(frozen=True)
class StepPrediction:
    """The closed-loop step response the analysis predicts for one joint: theta/theta_d =
    numerator/denominator (motor shaft, highest power first; the joint angle follows the same
    ratio), its poles, the dominant pair's omega_n and zeta (None without a complex pair), the
    response (``times`` from the step, ``values`` in joint radians from the bag's start value
    to its target) and its metrics, the steady-state error from the final value theorem."""

    joint: str
    law: str
    numerator: np.ndarray
    denominator: np.ndarray
    poles: np.ndarray
    omega_n: float | None
    zeta: float | None
    times: np.ndarray
    values: np.ndarray
    metrics: StepMetrics
    notes: list[str] = field(default_factory=list)


PREDICTION_SAMPLES = 20_001  # the predicted response's grid, up to 50 samples per 1/|p| max
MAX_PREDICTION_SAMPLES = 1_000_001


def closed_loop_model(scenario: Scenario, joint: str, step: StepResponse | None = None
                      ) -> tuple[str, np.ndarray, np.ndarray, list[str]]:
    """(law, numerator, denominator, notes) of theta/theta_d for ``joint`` under the
    scenario's controller, from the nominal model and the gains that run (as
    ``robot-control analyze`` takes them): JointPID eq 28 (k_i > 0: (k_p s + k_i) / pid_char)
    or eq 25 (k_p / pd_char), derivative on the measurement (a step reference has zero
    velocity, so the derivative on the error is the same); JointPD in volts moved to the motor
    shaft (k_p = kp K_m / (R r), k_d = kd K_m / (R r)). Raises ConfigError when the theory
    gives no such transfer function here (another controller, a flexible joint, a reference
    that is not a step, an unknown joint). With ``step`` (the bag's), a note says where the
    scenario's step differs from it."""
    from robot_control import analysis
    from robot_control.controllers import CONTROLLERS, JointPD, JointPID
    from robot_control.joint_model import reduced_joint_models
    from robot_control.replay import robot_description
    name = scenario.controller_name
    robot = robot_description(scenario)
    controller = CONTROLLERS[name](robot, scenario.controller)
    where = f'{scenario.path or "the scenario"}'
    if not isinstance(controller, (JointPID, JointPD)):
        raise ConfigError(f'{where}: {name}: no step prediction for this controller (only '
                          'joint_pid_controller and joint_pd_controller; robot-control analyze '
                          'says what the theory gives for it)')
    if robot.spring_stiffness > 0:
        raise ConfigError(f'{where}: a flexible joint: the 4th-order loop is not overlaid '
                          '(robot-control analyze gives its poles)')
    if controller.values['reference.type'] != 'step':
        raise ConfigError(f'{where}: reference.type={controller.values["reference.type"]!r}: '
                          'the prediction is for a step')
    if joint not in robot.joint_names:
        raise ConfigError(f'{where}: no joint {joint!r} on robot {robot.name!r} '
                          f'({", ".join(robot.joint_names)})')
    j = robot.joint_names.index(joint)
    notes = []
    if robot.n_joints > 1:
        notes.append('the independent-joint model: coupling, gravity and contact forces are '
                     'disturbances it leaves out')
    if step is not None:
        values = controller.values
        start, height = values['reference.start_time'], values['reference.amplitude'][j]
        target = values['reference.offset'][j] + height
        if abs(start - step.time) > 1e-9 or abs(target - step.target) > 1e-9:
            notes.append(f'the scenario steps to {target:g} rad at t={start:g} s, the bag to '
                         f'{step.target:.6g} rad at t={step.time:.6g} s: another recording? '
                         "(the prediction is scaled to the bag's step)")
    if isinstance(controller, JointPID):
        values = controller.values
        model = controller.nominal_models(values)[j]
        gains = controller.gains(values)
        k_p, k_d, k_i = (float(g[j]) for g in gains)
        if values['derivative_filter_cutoff'] > 0:
            notes.append(f'the derivative filter ({values["derivative_filter_cutoff"]:g} Hz) '
                         'is not modelled')
        if k_i > 0:
            law = f'PID k_p={k_p:g}, k_d={k_d:g}, k_i={k_i:g} (eq 28)'
            return (law, np.array([k_p, k_i]),
                    analysis.pid_char(model.inertia, model.damping, k_p, k_d, k_i), notes)
        law = f'PD k_p={k_p:g}, k_d={k_d:g} (eq 25)'
    else:
        model = reduced_joint_models(robot)[j]
        scale = model.torque_per_volt / model.gear_ratio
        k_p = float(controller.kp[j]) * scale
        k_d = float(controller.kd[j]) * scale
        law = (f'PD kp={float(controller.kp[j]):g} V/rad, kd={float(controller.kd[j]):g} '
               f'V.s/rad = k_p={k_p:.4g}, k_d={k_d:.4g} at the motor shaft (eq 25)')
    if not k_p > 0:
        raise ConfigError(f'{where}: {joint}: k_p={k_p:g}: no proportional action, no step '
                          'response to predict')
    return law, np.array([k_p]), analysis.pd_char(model.inertia, model.damping, k_p, k_d), notes


def predict_step(scenario: Scenario, step: StepResponse, window: float) -> StepPrediction:
    """The theory's response to ``step`` (the bag's start value and target), sampled from the
    step to far enough for it to settle (at least ``window`` seconds), and its metrics."""
    from robot_control import analysis
    law, numerator, denominator, notes = closed_loop_model(scenario, step.joint, step)
    poles = analysis.closed_loop_poles(denominator)
    if not np.all(poles.real < 0):
        raise ConfigError(f'{scenario.path}: {step.joint}: closed-loop poles '
                          + ', '.join(f'{p:.4g}' for p in poles) + ': not stable')
    slowest, fastest = float(np.min(-poles.real)), float(np.max(np.abs(poles)))
    horizon = max(window, 12.0 / slowest)  # e^-12: settled to any band asked
    samples = int(min(MAX_PREDICTION_SAMPLES, max(PREDICTION_SAMPLES,
                                                  50.0 * fastest * horizon)))
    times = np.linspace(0.0, horizon, samples)
    unit = closed_loop_step(numerator, denominator, times)
    delta = step.target - step.start_value
    values = step.start_value + delta * unit
    metrics = step_metrics(times, values, step.target, step.start_value)
    dc_gain = float(np.polyval(numerator, 0.0) / np.polyval(denominator, 0.0))
    metrics = replace(metrics, steady_state_error=delta * (1.0 - dc_gain) + 0.0)  # no -0
    omega_n = zeta = None
    if np.any(poles.imag != 0):
        pair = poles[np.argmax(np.abs(poles.imag))]
        omega_n, zeta = analysis.second_order_from_poles([pair, pair.conjugate()])
    return StepPrediction(step.joint, law, numerator, denominator, poles, omega_n, zeta,
                          times, values, metrics, notes)


@dataclass
class BagPlot:
    """What ``plot_bag`` drew and measured: per joint plotted, the measured step (None when
    its reference is not a step) and the prediction (when a scenario gives one)."""

    bag: Path
    output: Path
    series: BagSeries
    joints: tuple[str, ...]
    steps: dict[str, StepResponse | None]
    predictions: dict[str, StepPrediction] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    scenario: str = ''  # the parameter file the predictions come from
    # what the user must hear (robot-control plot: stderr): metrics cut short by a corrupt
    # chunk, or none where it hid the step
    warnings: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """The summary printed by ``robot-control plot``."""
        series = self.series
        counts = series.counts
        span = ''
        if series.positions is not None and series.positions.time.size:
            t = series.positions.time
            span = f'; joint states t = {t[0]:.6g} .. {t[-1]:.6g} s'
        out = [f'bag {self.bag}: {sum(counts.values())} messages on {len(counts)} topics'
               f'{span}']
        if series.truncated:
            out.append(f'truncated: the reader stopped with {series.problem.rstrip(": ")}; '
                       'plotted the complete part')
        for chunk in series.corrupt:
            out.append(f'corrupt chunk, its messages dropped: {chunk.describe()}')
        for s in series.all_series():
            dropped = [f'{n} {what}' for n, what in ((s.duplicates, 'duplicate stamps'),
                                                     (s.out_of_order, 'out of order (sorted)'),
                                                     (s.skipped, 'with other names, skipped'))
                       if n]
            if dropped:
                out.append(f'{s.topic}: ' + ', '.join(dropped))
        if series.ignored:
            out.append('not plotted: ' + ', '.join(series.ignored))
        out += series.undecoded
        for joint in self.joints:
            out += self._joint_lines(joint)
        out += self.notes
        out.append(f'plot: {self.output.resolve()}')
        return out

    def _joint_lines(self, joint: str) -> list[str]:
        step = self.steps.get(joint)
        if step is None:
            if _reference(self.series, joint) is None:
                return [f'{joint}: no */desired reference in the bag: no step metrics']
            return [f'{joint}: the reference is not one step (or the joint is already at it): '
                    'no step metrics']
        m = step.metrics
        when = f'at t = {step.time:.6g} s' if step.reference_before is not None else \
            f'from the first message (t = {step.time:.6g} s)'
        before = '' if step.reference_before is None else f'{step.reference_before:.6g} '
        out = [f'{joint}: step {before}-> {step.target:.6g} rad {when}, joint at '
               f'{step.start_value:.6g} rad']
        predicted = self.predictions.get(joint)
        p = predicted.metrics if predicted is not None else None
        rows = [('rise time (10-90 %)', _seconds(m.rise_time, 'not reached 90 %'),
                 _seconds(p.rise_time, 'not reached 90 %') if p else ''),
                ('overshoot', f'{m.overshoot:.4g} %', f'{p.overshoot:.4g} %' if p else ''),
                ('peak', _peak(m), _peak(p) if p else ''),
                (f'settling time ({m.band * 100:g} %)',
                 _seconds(m.settling_time, f'> {m.duration:.4g} s (not settled)'),
                 _seconds(p.settling_time, 'not settled') if p else ''),
                ('steady-state error', f'{m.steady_state_error:+.4g} rad'
                 + ('' if m.settled else ' (at the end)'),
                 f'{p.steady_state_error:+.4g} rad' if p else '')]
        width = max(len(r[1]) for r in rows) + 2
        out.append((f'  {"":22s}{"measured":{width}s}' + ('predicted' if p else '')).rstrip())
        out += [f'  {name:22s}{measured:{width}s}{theory}'.rstrip()
                for name, measured, theory in rows]
        if predicted is not None:
            pair = '' if predicted.omega_n is None else \
                (f'; dominant pair omega_n={predicted.omega_n:.4g} rad/s, '
                 f'zeta={predicted.zeta:.3g}')
            out.append(f'  predicted: {predicted.law}; poles '
                       + ', '.join(f'{z:.4g}' for z in predicted.poles) + pair)
            out += [f'  note: {n}' for n in predicted.notes]
        return out


def _peak(m: StepMetrics) -> str:
    return f'{m.peak_value:.6g} rad at {m.peak_time:.4g} s' if m.overshoot > 0 else 'none'


def _settling(m: StepMetrics) -> str:
    return 'not settled' if m.settling_time is None else f'settling {m.settling_time:.4g} s'


def _seconds(value: float | None, otherwise: str) -> str:
    return otherwise if value is None else f'{value:.4g} s'


def _joint_positions(series: BagSeries, joint: str) -> np.ndarray | None:
    if series.positions is None or joint not in series.positions.names:
        return None
    return series.positions.column(joint)


def _reference(series: BagSeries, joint: str) -> Series | None:
    for desired in series.desired.values():
        if joint in desired.names:
            return desired
    return None


def _saturated_ticks(series: BagSeries, joint: str, controlled: Sequence[str]) -> int:
    """Ticks whose ``saturated`` state flag is set for ``joint`` (0 without such a field)."""
    for state in series.states.values():
        label = f'saturated.{list(controlled).index(joint)}' if joint in controlled else ''
        if label in state.names:
            return int(np.count_nonzero(state.column(label) == 1.0))
    return 0


def _state_fields(state: Series, joint: str | None, joints: Sequence[str]
                  ) -> dict[str, list[int]]:
    """field -> the columns of ``state`` ('field.index' labels) to draw."""
    fields: dict[str, list[int]] = {}
    for k, label in enumerate(state.names):
        name, _, index = label.rpartition('.')
        fields.setdefault(name or label, []).append(k)
    if joint is not None and joint in joints:
        j = list(joints).index(joint)
        fields = {f: ([cols[j]] if len(cols) == len(joints) else cols)
                  for f, cols in fields.items()}
    return fields


def plot_bag(bag: str | Path, output: str | Path | None = None,
             scenario: Scenario | str | Path | None = None, joint: str | None = None,
             band: float = 0.02) -> BagPlot:
    """Plot a bag -- joints (position, the reference from ``*/desired``, the prediction),
    commands (``/motor_voltage``), the wrench, the controller's ``*/state`` fields -- with
    the step metrics annotated, to ``output`` (default: the bag's name with .png); return
    what was measured and predicted. ``scenario`` (a Scenario or a parameter file) overlays
    the step response the analysis predicts; ``joint`` plots that joint only."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from robot_control.scenario import load_scenario

    bag = Path(bag)
    out_path = Path(output) if output is not None else bag.with_suffix('.png')
    series = read_series(bag)
    undecoded = f' ({"; ".join(series.undecoded)})' if series.undecoded else ''
    if not series.counts:
        raise BagError(f'{bag}: no messages to plot{undecoded}')
    if series.positions is None and series.command is None and not series.states:
        raise BagError(f'{bag}: none of {msgs.TOPIC_JOINT_STATES}, {msgs.TOPIC_MOTOR_VOLTAGE}, '
                       f'*/desired, */state; the bag holds {", ".join(sorted(series.counts))}'
                       f'{undecoded}')
    controlled: list[str] = []
    for desired in series.desired.values():
        controlled += [n for n in desired.names if n not in controlled]
    measured = series.positions.names if series.positions is not None else ()
    joints = tuple(n for n in controlled if n in measured) or tuple(measured)
    if joint is not None:
        known = tuple(dict.fromkeys(joints + tuple(measured)))
        if joint not in known:
            raise ConfigError(f'--joint {joint}: not in the bag (joints: '
                              f'{", ".join(known) or "none"})')
        joints = (joint,)
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    if scenario is not None:
        check_scenario_matches(series, scenario)
    result = BagPlot(bag, out_path, series, joints, {})
    if scenario is not None:
        result.scenario = scenario.path.name if scenario.path else scenario.controller_name
    positions = series.positions
    refused: dict[str, list[str]] = {}
    gaps = data_gaps(series)
    for name in joints:
        reference = _reference(series, name)
        q = _joint_positions(series, name)
        step = None
        if reference is not None and q is not None and positions is not None:
            step = measured_step(positions.time, q, reference.time, reference.column(name),
                                 name, band)
            if step is not None and gaps:
                step = _intact_step(result, gaps, positions.time, q, reference, name, step,
                                    band)
        result.steps[name] = step
        if scenario is not None and step is not None:
            try:
                result.predictions[name] = predict_step(
                    scenario, step, max(step.metrics.duration, 1e-6))
            except ConfigError as error:
                refused.setdefault(str(error), []).append(name)
    for reason, names in refused.items():
        result.notes.append(f'no prediction for {", ".join(names)}: {reason}')
    for name, predicted in result.predictions.items():
        saturated = _saturated_ticks(series, name, controlled)
        if saturated:
            predicted.notes.append(f'the command saturated for {saturated} ticks: the linear '
                                   'prediction ignores the voltage limit')
    _draw(result, joint, plt)
    return result


def data_gaps(series: BagSeries) -> list[tuple[float, float]]:
    """Where a bag with corrupt chunks has no data: each corrupt chunk's span of log times
    (the stamps, in our bags) and every gap of more than 1.5 periods in its joint states'
    stamps (a recorder that logged receive time); [] for a bag without corrupt chunks."""
    if not series.corrupt:
        return []
    gaps = [(c.start_ns * 1e-9, c.end_ns * 1e-9) for c in series.corrupt]
    if series.positions is not None and series.positions.time.size > 2:
        t = series.positions.time
        steps = np.diff(t)
        period = float(np.median(steps))
        chunks = list(gaps)
        for k in np.nonzero(steps > 1.5 * period)[0]:
            lo, hi = float(t[k]) + 0.5 * period, float(t[k + 1]) - 0.5 * period
            if not any(start <= hi and end >= lo for start, end in chunks):
                gaps.append((lo, hi))  # (one a chunk's span does not say already)
    return sorted(gaps)


def _intact_step(result: BagPlot, gaps: list[tuple[float, float]], times: np.ndarray,
                 position: np.ndarray, reference: Series, joint: str, step: StepResponse,
                 band: float) -> StepResponse | None:
    """``step`` measured on the intact span only -- from the step to the first gap after it
    (a corrupt chunk's) -- or None where a gap hides the step itself (its time or the joint's
    value then); a warning in ``result`` says which."""
    before = reference.time[reference.time < step.time]
    earlier = times[times < step.time]
    previous = min(before[-1] if before.size else -np.inf,
                   earlier[-1] if earlier.size else -np.inf)
    for start, end in gaps:
        if start < step.time and end > previous:
            result.warnings.append(f'{joint}: no step metrics: a corrupt chunk dropped t = '
                                   f'{start:.6g} .. {end:.6g} s, where the step is (its time '
                                   "and the joint's value there are lost)")
            return None
    if not any(start >= step.time for start, _ in gaps):
        return step
    cut, end = min((start, end) for start, end in gaps if start >= step.time)
    keep = times < cut
    intact = measured_step(times[keep], position[keep], reference.time[reference.time < cut],
                           reference.column(joint)[reference.time < cut], joint, band)
    if intact is None:
        result.warnings.append(f'{joint}: no step metrics: a corrupt chunk dropped t >= '
                               f'{cut:.6g} s, too soon after the step at {step.time:.6g} s')
        return None
    result.warnings.append(f'{joint}: step metrics on the intact span t = {step.time:.6g} .. '
                           f'{float(times[keep][-1]):.6g} s only: a corrupt chunk dropped t = '
                           f'{cut:.6g} .. {end:.6g} s (nothing measured across the gap)')
    return intact


def bag_controllers(series: BagSeries) -> list[str]:
    """The controllers whose ``/<name>/desired`` or ``/<name>/state`` the bag holds."""
    names = [topic[1:].rpartition('/')[0] for topic in (*series.desired, *series.states)]
    return list(dict.fromkeys(n for n in names if n))


def check_scenario_matches(series: BagSeries, scenario: Scenario) -> None:
    """ConfigError unless ``scenario`` runs the bag's robot (its encoders' joint names) and
    controller (its ``*/desired``, ``*/state`` topics): another's prediction says nothing of
    this run."""
    from robot_control.replay import robot_description
    robot = robot_description(scenario)
    where = f'--scenario {scenario.path or scenario.controller_name}'
    controllers = bag_controllers(series)
    if controllers and scenario.controller_name not in controllers:
        raise ConfigError(f'{where}: runs {scenario.controller_name}; the bag was recorded '
                          f'with {", ".join(controllers)}: its prediction is not of this run')
    measured = series.positions.names if series.positions is not None else ()
    if measured and tuple(measured) != robot.measured_names:
        raise ConfigError(f'{where}: runs robot {robot.name!r} (joints '
                          f'{", ".join(robot.measured_names)}); the bag\'s joint states are of '
                          f'{", ".join(measured)}: another robot, its prediction is not of this '
                          'run')


def joint_errors(series: BagSeries, joints: Sequence[str]
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """joint -> (stamps, q - q_d [rad]) at the stamps both the joint states and the joint's
    ``*/desired`` have (joints without a joint-space reference are left out)."""
    out = {}
    positions = series.positions
    for name in joints:
        reference = _reference(series, name)
        if positions is None or reference is None or name not in positions.names:
            continue
        stamps, at_q, at_d = np.intersect1d(positions.time, reference.time,
                                            return_indices=True)
        out[name] = (stamps, positions.column(name)[at_q] - reference.column(name)[at_d])
    return out


def _draw(result: BagPlot, joint: str | None, plt: Any) -> None:
    series = result.series
    panels: list[tuple[str, Any]] = [('joints', None)] if series.positions is not None else []
    errors = joint_errors(series, result.joints)
    if errors:
        panels.append(('joint error', errors))
    for state in series.states.values():  # a task law's x - x_d, a force law's F_d - F_e
        fields = _state_fields(state, joint, ())
        panels += [('error', (state, name, fields[name])) for name in ERROR_FIELDS
                   if name in fields]
    if series.command is not None:
        panels.append(('command', None))
    if series.wrench is not None:
        panels += [('force', None), ('torque', None)]
    controlled = tuple(n for d in series.desired.values() for n in d.names)
    for state in series.states.values():
        fields = _state_fields(state, joint, controlled)
        values = state.values
        constant = {f: c for f, c in fields.items()
                    if not values.size or np.all(values[:, c] == values[:1, c])}
        if constant and values.size:
            result.notes.append(f'{state.topic}: constant: ' + ', '.join(
                f'{state.names[k]}={values[0, k]:.6g}' for c in constant.values() for k in c))
        flags = {f: c for f, c in fields.items() if f not in constant
                 and np.all(np.isin(values[:, c], (0.0, 1.0)))}
        numeric = [f for f in fields if f not in flags and f not in constant
                   and f not in ERROR_FIELDS]  # (those have their panel: above)
        for name in numeric[:MAX_STATE_PANELS]:
            panels.append(('state', (state, name, fields[name])))
        if len(numeric) > MAX_STATE_PANELS:
            result.notes.append(f'{state.topic}: not drawn (at most {MAX_STATE_PANELS} '
                                f'panels): {", ".join(numeric[MAX_STATE_PANELS:])}')
        if flags:
            panels.append(('flags', (state, flags)))
    rows = len(panels)
    height = 2.3 * rows + 0.7
    figure, axes = plt.subplots(rows, 1, figsize=(9, height), sharex=True, squeeze=False)
    # fixed margins (tight_layout measures every tick label: as long as the drawing itself)
    figure.subplots_adjust(left=0.1, right=0.98, top=1.0 - 0.35 / height,
                           bottom=0.45 / height, hspace=0.12 * rows / max(rows - 1, 1))
    axes = axes[:, 0]
    for axis, (kind, data) in zip(axes, panels):
        if kind == 'joints':
            _draw_joints(axis, result)
        elif kind == 'joint error':
            for name, (stamps, error) in data.items():
                axis.plot(stamps, 1e3 * error, label=name)
            axis.axhline(0.0, color='0.6', linewidth=0.6)
            axis.set_ylabel(TRACKING_ERROR)
            axis.legend(fontsize='small', loc='best')
        elif kind == 'error':
            state, name, columns = data
            label, scale = ERROR_FIELDS[name]
            for k in columns:
                axis.plot(state.time, scale * state.values[:, k],
                          label=WRENCH_AXES[columns.index(k)] if len(columns) <= 6
                          else state.names[k])
            axis.axhline(0.0, color='0.6', linewidth=0.6)
            axis.set_ylabel(label)
            axis.legend(fontsize='small', loc='best')
        elif kind == 'command':
            command = series.command
            assert command is not None
            columns = range(len(command.names))
            if joint is not None and joint in command.names:
                columns = range(command.names.index(joint), command.names.index(joint) + 1)
            elif joint is not None and len(command.names) == len(controlled) \
                    and joint in controlled:
                columns = range(controlled.index(joint), controlled.index(joint) + 1)
            for k in columns:
                axis.plot(command.time, command.values[:, k], label=command.names[k])
            axis.set_ylabel('motor_voltage [V]')
            axis.legend(fontsize='small', loc='best')
        elif kind in ('force', 'torque'):
            wrench = series.wrench
            assert wrench is not None
            offset = 0 if kind == 'force' else 3
            for k in range(offset, offset + 3):
                axis.plot(wrench.time, wrench.values[:, k], label=WRENCH_NAMES[k])
            axis.set_ylabel('F/T force [N]' if kind == 'force' else 'F/T torque [N.m]')
            axis.legend(fontsize='small', loc='best')
        elif kind == 'state':
            state, name, columns = data
            for k in columns:
                axis.plot(state.time, state.values[:, k], label=state.names[k])
            axis.set_ylabel(name)
            axis.legend(fontsize='small', loc='best')
        else:
            state, flags = data
            for f, columns in flags.items():
                for k in columns:
                    axis.step(state.time, state.values[:, k], where='post', label=state.names[k])
            axis.set_ylabel('flags')
            axis.set_ylim(-0.1, 1.1)
            axis.legend(fontsize='small', loc='best')
    axes[-1].set_xlabel('sim time (header stamp) [s]')
    axes[0].set_title(result.bag.name + (f' (dotted: predicted from {result.scenario})'
                                         if result.predictions else ''), fontsize='medium')
    write_figure(figure, result.output)


def _draw_joints(axis: Any, result: BagPlot) -> None:
    series = result.series
    positions = series.positions
    assert positions is not None
    text = []
    for name in result.joints:
        q = _joint_positions(series, name)
        if q is None:
            continue
        line, = axis.plot(positions.time, q, label=name)
        color = line.get_color()
        reference = _reference(series, name)
        if reference is not None:
            axis.plot(reference.time, reference.column(name), '--', color=color,
                      label=f'{name} desired')
        step = result.steps.get(name)
        predicted = result.predictions.get(name)
        if predicted is not None and step is not None:
            shown = predicted.times <= positions.time[-1] - step.time
            axis.plot(step.time + predicted.times[shown], predicted.values[shown], ':',
                      color='k', linewidth=1.2, label=f'{name} predicted')
        if step is None:
            continue
        m = step.metrics
        half = m.band * abs(m.step)
        end = positions.time[-1]
        axis.fill_between([step.time, end], m.target - half, m.target + half, color=color,
                          alpha=0.12, linewidth=0)
        if m.overshoot > 0:
            axis.plot(step.time + m.peak_time, m.peak_value, 'v', color=color, markersize=6)
        if m.settling_time is not None:
            axis.axvline(step.time + m.settling_time, color=color, linestyle='-.',
                         linewidth=0.8)
        p = predicted.metrics if predicted is not None else None
        text.append(f'{name}: rise {_seconds(m.rise_time, "-")}, overshoot {m.overshoot:.3g} %,'
                    f' {_settling(m)}, e_ss {m.steady_state_error:+.3g}')
        if p is not None:
            text.append(f'  predicted: rise {_seconds(p.rise_time, "-")}, overshoot '
                        f'{p.overshoot:.3g} %, {_settling(p)}, e_ss {p.steady_state_error:+.3g}')
    if text:
        axis.text(0.99, 0.03, '\n'.join(text), transform=axis.transAxes, ha='right',
                  va='bottom', fontsize='x-small', family='monospace',
                  bbox={'facecolor': 'white', 'alpha': 0.8, 'edgecolor': '0.7'})
    axis.set_ylabel('position [rad]')
    axis.legend(fontsize='small', loc='upper left')
