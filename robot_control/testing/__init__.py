"""Bag replay tests for a lab's own package: its recorded runs as regression tests.

``assert_bag_replays(bag, params)`` replays a bag (robot_control.replay: measurements and
references of each tick, paired by header stamp) through a controller -- built from a parameter
file, of a user's own subclass, or one already built -- and raises ``BagReplayError`` (an
AssertionError, so pytest shows it as a failed assertion) when a replayed value differs from the
recorded one by more than the tolerance of its topic, or when the bag has gaps (skipped,
unpaired, repeated, duplicate or out-of-order ticks, irregular steps, a truncated file, a
missing optional topic) that were not allowed. The message names the first differing tick,
its sim time, the topic, the joint and both values, and where a plot of the two was written.

``record_bag(params, bag, duration)`` writes a bag with the embedded runner (a golden).

Pure: no rclpy; the pytest plugin (``robot_control.testing.plugin``) is built on these.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from robot_control import messages as msgs
from robot_control.controllers import Controller
from robot_control.errors import ConfigError
from robot_control.replay import ReplayedTick, ReplayReport, replay
from robot_control.scenario import Scenario, load_scenario

__all__ = ['ALLOWANCES', 'BagReplayError', 'DEFAULT_TOLERANCE', 'Mismatch', 'Replayed',
           'assert_bag_replays', 'bag_duration', 'record_bag']

DEFAULT_TOLERANCE = 1e-9  # V: what the embedded runner and the lockstep graph agree to
# what a bag may hold, counted by the replay, and how much of each passes by default
ALLOWANCES: dict[str, int] = {
    'skipped': 0,  # joint states not replayed (a message of their tick is missing)
    'unpaired': 0,  # desired/command messages with no joint state of their stamp
    'repeated': 0,  # the same message again (sim_bridge's re-offer), dropped
    'duplicates': 0,  # a different message with a stamp already seen, dropped
    'out_of_order': 0,  # messages stamped before one that preceded them in the file
    'irregular_steps': 0,  # steps between ticks that are not the control period
    'missing_topics': 0,  # optional topics absent (applied voltage, wrench): approximated
    'truncated': 0,  # 1: a bag cut short (a crash) replays its complete part
}


@dataclass(frozen=True)
class Mismatch:
    """The first tick at which one topic's replayed value is beyond its tolerance."""

    topic: str
    index: int  # replayed ticks before it (0 = the first one replayed)
    time: float  # its sim time [s] (the header stamp)
    channel: str  # the motor, or the state field, that differs most at that tick
    recorded: float
    replayed: float
    difference: float
    tolerance: float

    def describe(self) -> str:
        """One line: where, which joint, both values."""
        unit = ' V' if self.topic == msgs.TOPIC_MOTOR_VOLTAGE else ''
        return (f'first difference on {self.topic} at tick {self.index} '
                f'(t={self.time:.6f} s), {self.channel}: recorded {self.recorded:.9g}, '
                f'replayed {self.replayed:.9g} (|difference| {self.difference:.3g}{unit} > '
                f'tolerance {self.tolerance:g})')


@dataclass
class Replayed:
    """What ``assert_bag_replays`` found: the replay's report, the first mismatch per topic,
    the plot it wrote (None when nothing failed)."""

    report: ReplayReport
    mismatches: dict[str, Mismatch] = field(default_factory=dict)
    plot: Path | None = None


class BagReplayError(AssertionError):
    """A bag did not replay: the message says the first differing tick, or the gaps."""

    def __init__(self, message: str, replayed: Replayed) -> None:
        super().__init__(message)
        self.replayed = replayed


class _Series:
    """Every replayed tick's values of the compared topics (for the plot) and the first
    tick beyond tolerance on each."""

    def __init__(self, tolerances: Mapping[str, float], state_topic: str) -> None:
        self.tolerances = dict(tolerances)
        self.state_topic = state_topic
        self.times: list[float] = []
        self.values: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {
            t: ([], []) for t in tolerances}
        self.channels: dict[str, list[str]] = {}
        self.first: dict[str, Mismatch] = {}

    def __call__(self, tick: ReplayedTick) -> None:
        self.times.append(tick.time)
        for topic, tolerance in self.tolerances.items():
            if topic == msgs.TOPIC_MOTOR_VOLTAGE:
                names = list(tick.controller.robot.motor_joint_names)
                recorded, replayed = tick.recorded, tick.replayed
            else:
                names, recorded, replayed = self._state(tick)
            self.channels.setdefault(topic, names)
            stored = self.values[topic]
            stored[0].append(np.array(recorded, dtype=float))
            stored[1].append(np.array(replayed, dtype=float))
            if topic in self.first:
                continue
            if recorded.shape != replayed.shape:
                self.first[topic] = Mismatch(topic, tick.index, tick.time,
                                             f'{recorded.size} values recorded, '
                                             f'{replayed.size} replayed', math.nan, math.nan,
                                             math.inf, tolerance)
                continue
            difference = _difference(replayed, recorded)
            worst = int(np.argmax(difference)) if difference.size else 0
            if difference.size and difference[worst] > tolerance:
                self.first[topic] = Mismatch(topic, tick.index, tick.time, names[worst],
                                             float(recorded[worst]), float(replayed[worst]),
                                             float(difference[worst]), tolerance)

    def _state(self, tick: ReplayedTick) -> tuple[list[str], np.ndarray, np.ndarray]:
        message = tick.messages[self.state_topic].message
        controller = tick.controller
        state = controller.last_state
        labels = msgs.state_labels(state, controller.state_names)
        replayed = np.concatenate([np.asarray(v, float).ravel() for v in state.values()]) \
            if state else np.zeros(0)
        recorded = np.asarray(message.position, dtype=float)
        names = list(message.name)
        if names != labels:  # another law's fields: compare none, say which
            return ([f'fields {names} recorded, {labels} replayed'], np.full(1, math.nan),
                    np.zeros(1))
        return names, recorded, replayed


def _difference(replayed: np.ndarray, recorded: np.ndarray) -> np.ndarray:
    """|a - b|, 0 where both are NaN, inf where only one is finite."""
    with np.errstate(invalid='ignore'):
        difference = np.abs(replayed - recorded)
    both = np.isnan(replayed) & np.isnan(recorded)
    difference[np.isnan(difference)] = math.inf
    difference[both] = 0.0
    return difference


def _tolerances(tolerance: float | Mapping[str, float] | None, state_topic: str
                ) -> dict[str, float]:
    known = (msgs.TOPIC_MOTOR_VOLTAGE, state_topic)
    given: Mapping[str, Any] = {msgs.TOPIC_MOTOR_VOLTAGE: DEFAULT_TOLERANCE} \
        if tolerance is None else tolerance if isinstance(tolerance, Mapping) \
        else {msgs.TOPIC_MOTOR_VOLTAGE: tolerance}
    out = {}
    for topic, value in given.items():
        if topic not in known:
            raise ConfigError(f'tolerance: cannot compare {topic!r}; replay compares '
                              f'{" and ".join(known)}')
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not value >= 0.0:
            raise ConfigError(f'tolerance of {topic}: {value!r} must be a number >= 0')
        out[topic] = float(value)
    if msgs.TOPIC_MOTOR_VOLTAGE not in out:
        raise ConfigError(f'tolerance: give one for {msgs.TOPIC_MOTOR_VOLTAGE} too (the '
                          'commands are always compared)')
    return out


def _allowances(allow: Mapping[str, int] | None) -> dict[str, int]:
    out = dict(ALLOWANCES)
    for key, value in (allow or {}).items():
        if key not in ALLOWANCES:
            raise ConfigError(f'allow: unknown count {key!r} (known: {", ".join(ALLOWANCES)})')
        if isinstance(value, bool):
            value = int(value)
        if not isinstance(value, int) or value < 0:
            raise ConfigError(f'allow[{key!r}]: {value!r} must be a whole number >= 0')
        out[key] = value
    return out


def _found(report: ReplayReport) -> dict[str, int]:
    """The replay's counts, by ALLOWANCES' names."""
    return {'skipped': report.skipped_ticks, 'unpaired': sum(report.unpaired.values()),
            'repeated': sum(report.repeats.values()), 'duplicates': report.duplicate_stamps,
            'out_of_order': report.out_of_order_stamps,
            'irregular_steps': report.irregular_steps,
            'missing_topics': len(report.missing_topics), 'truncated': int(report.truncated)}


def _controller_label(report: ReplayReport, controller: Any) -> str:
    """'FrictionPD as joint_pd_controller', or the registered node name alone."""
    cls = type(controller) if isinstance(controller, Controller) else controller
    if isinstance(cls, type) and cls.__name__ != report.controller:
        from robot_control.controllers import CONTROLLERS
        if CONTROLLERS.get(report.controller) is not cls:
            return f'{cls.__name__} (as {report.controller})'
    return report.controller


def assert_bag_replays(bag: str | Path, params: str | Path | Scenario | Controller | None,
                       tolerance: float | Mapping[str, float] | None = None, *,
                       controller: type[Controller] | None = None,
                       allow: Mapping[str, int] | None = None,
                       output_dir: str | Path | None = None) -> Replayed:
    """Replay ``bag`` and assert that the controller's commands equal the recorded ones.

    ``params``: the parameter file (or Scenario) the bag was recorded with, or a controller
    already built (it is reset; its robot description gives the robot and the period).
    ``controller``: a subclass of the class the file's section names -- a lab's own law -- to
    build from the file instead. ``tolerance``: for ``/motor_voltage`` [V] (default 1e-9), or
    a mapping of topic to tolerance: ``/motor_voltage`` and, to compare the controller's
    internal state too, ``/<controller>/state``. ``allow``: how many of each count in
    ALLOWANCES may pass (all 0 by default: a bag with gaps fails). ``output_dir``: where the
    plot of a failure goes (default: a new temporary folder, named in the message).

    Returns what was found (``Replayed``); raises BagReplayError naming the first differing
    tick, topic, joint, both values and the sim time; BagError for a bag that cannot be
    replayed at all; ConfigError for a bad argument.
    """
    __tracebackhide__ = True  # pytest shows the message, not this function's lines
    bag = Path(bag)
    law: Controller | type[Controller] | None
    if isinstance(params, Controller):
        if controller is not None:
            raise ConfigError('give a controller already built as params, or a subclass as '
                              'controller (built from the parameter file), not both')
        name, scenario, law = params.NODE_NAME, None, params
    else:
        scenario = params if isinstance(params, Scenario) or params is None \
            else load_scenario(params)
        if scenario is None:
            raise ConfigError('params: a parameter file, a Scenario or a controller')
        name, law = scenario.controller_name, controller
    state_topic = msgs.state_topic(name)
    tolerances = _tolerances(tolerance, state_topic)
    allowed = _allowances(allow)
    series = _Series(tolerances, state_topic)
    also = (state_topic,) if state_topic in tolerances else ()
    report = replay(bag, scenario, max(tolerances.values()), controller=law, on_tick=series,
                    also=also)
    result = Replayed(report, dict(series.first))
    found = _found(report)
    gaps = [f'{key.replace("_", " ")}: {found[key]} (allowed {allowed[key]})'
            for key in ALLOWANCES if found[key] > allowed[key]]
    if not series.first and not gaps and not report.corrupt:
        return result
    source = '' if isinstance(params, Controller) else \
        f' with {scenario.path}' if scenario is not None and scenario.path else ''
    lines = [f'{bag} does not replay through {_controller_label(report, law)}{source} '
             f'({report.ticks} ticks replayed):']
    lines += [f'  {m.describe()}' for m in sorted(series.first.values(),
                                                     key=lambda m: m.index)]
    if gaps:
        lines.append('  the bag has gaps: ' + '; '.join(gaps) + ' -- pass allow={...} if '
                     'they are expected')
    lines += [f'  {line}' for line in report.lines()[1:-1] if 'corrupt' in line
              or series.first and 'largest difference' in line]
    if series.times:
        folder = Path(output_dir) if output_dir is not None else \
            Path(tempfile.mkdtemp(prefix='replay-'))
        result.plot = plot_replay(series, folder / f'{bag.stem}.replay.png', bag)
        lines.append(f'  plot of the recorded and replayed values: {result.plot}')
    raise BagReplayError('\n'.join(lines), result)


def plot_replay(series: _Series, path: Path, bag: Path) -> Path:
    """Recorded (solid) and replayed (dashed) values of every compared topic, the first
    differing tick marked; per topic that differs, the difference below."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from robot_control.plotting import save_figure
    topics = list(series.tolerances)
    times = np.asarray(series.times)
    figure, axes = plt.subplots(2 * len(topics), 1, figsize=(9, 3.2 * 2 * len(topics)),
                                sharex=True, squeeze=False)
    for k, topic in enumerate(topics):
        recorded_rows, replayed_rows = series.values[topic]
        top, bottom = axes[2 * k][0], axes[2 * k + 1][0]
        names = series.channels.get(topic, [])
        width = min(len(r) for r in recorded_rows + replayed_rows) if recorded_rows else 0
        recorded = np.array([r[:width] for r in recorded_rows])
        replayed = np.array([r[:width] for r in replayed_rows])
        for j in range(width):
            label = names[j] if j < len(names) else str(j)
            line, = top.plot(times, recorded[:, j], label=f'{label} recorded')
            top.plot(times, replayed[:, j], '--', color=line.get_color(),
                     label=f'{label} replayed')
            bottom.plot(times, _difference(replayed[:, j], recorded[:, j]), label=label,
                        color=line.get_color())
        bottom.axhline(series.tolerances[topic], color='k', linestyle=':', label='tolerance')
        first = series.first.get(topic)
        for axis in (top, bottom):
            if first is not None:
                axis.axvline(first.time, color='r', linewidth=0.8)
        top.set_ylabel(topic)
        bottom.set_ylabel('|replayed - recorded|')
        if width <= 8:
            top.legend(fontsize='small')
        if first is not None:
            top.set_title(f'{topic}: first difference at tick {first.index} '
                          f'(t={first.time:.6f} s, {first.channel})', fontsize='small')
    axes[0][0].figure.suptitle(str(bag), fontsize='small')
    axes[-1][0].set_xlabel('sim time [s]')
    return save_figure(figure, path)


def bag_duration(bag: str | Path, params: str | Path | Scenario) -> float:
    """The sim time a bag covers, as ``record_bag``'s ``duration``: its joint states times
    the control period of ``params``."""
    from robot_control.bag import bag_topics
    from robot_control.replay import sim_parameters
    scenario = params if isinstance(params, Scenario) else load_scenario(params)
    states = bag_topics(Path(bag)).get(msgs.TOPIC_JOINT_STATES, 0)
    return states * float(sim_parameters(scenario)['control_period'])


def record_bag(params: str | Path | Scenario, bag: str | Path, duration: float, *,
               controller: type[Controller] | None = None) -> Path:
    """Run ``params`` for ``duration`` s of sim time with the embedded runner (``controller``:
    a subclass to run instead of the registered class) and write the bag to ``bag`` -- only
    complete: written under a temporary name and renamed. The runner is deterministic: the
    same arguments write the same bytes."""
    from robot_control.runner import run
    scenario = params if isinstance(params, Scenario) else load_scenario(params)
    if not (isinstance(duration, (int, float)) and duration > 0.0):
        raise ConfigError(f'duration={duration!r} must be a number of seconds > 0')
    log = run(scenario, float(duration), record=bag, controller_class=controller)
    if log.recording_error or log.fault:
        raise ConfigError(f'{bag}: {log.recording_error or log.fault}')
    return Path(bag)
