"""Bag replay: a bag's recorded measurements and references through a controller, no simulator.

Each ``/joint_states`` message is one tick. It is paired with the ``/<controller>/desired``,
``/motor_voltage``, ``/sim_bridge/applied_voltage`` (and ``/wrench``) messages of the same
header stamp -- the sim time of the measurement every per-tick message carries -- never by log
time, so a bag of our recorder and one of ``ros2 bag record`` (which logs receive time) replay
alike; a bag directory as ``ros2 bag record`` writes it is accepted. The JointState becomes a
Measurement again (current = effort / (r K_m) per motor, voltage = what the drives applied
over the period before, from applied_voltage), the desired point a ReferenceSample, and the
controller the parameter file configures is called in stamp order. Its commands are compared
with the recorded ``/motor_voltage``. A bag without applied_voltage replays with the previous
recorded command as the applied voltage (exact unless something overrode it) and says so.

Time base: the embedded runner hands the controller exactly ``control_period`` at every tick
(see ``runner.run``), while the bag holds nanosecond stamps. A step between stamps that equals
the period to the nanosecond is therefore given as ``control_period`` itself, so a controller
that integrates sees the very same dt; any other step (a gap, another rate) is given as the
difference of the stamps and counted as irregular.

The bag is read with the non-seeking reader: a truncated bag replays its complete part. Bags
that are malformed in a recoverable way are replayed as far as they allow, and the report says
what was skipped and why: repeats (the same message again, as sim_bridge re-offers an
unanswered measurement: dropped and counted apart), duplicate stamps (a different message with
a stamp already seen: the first one is kept), out-of-order stamps (sorted), ticks missing a
message they need (skipped). A bag that cannot be
replayed at all raises BagError naming the missing topics and listing the topics present.

Pure: no rclpy, no simulator; ``sim_bridge.robots`` (and its parameter table) only build the
RobotDescription of the robot the parameter file names, as the plant would.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from robot_control import messages as msgs
from robot_control.bag import BagContents, BagMessage, CorruptChunk, bag_topics, iter_bag
from robot_control.controllers import Controller
from robot_control.errors import BagError, ConfigError
from robot_control.model import RobotDescription
from robot_control.scenario import Scenario, controller_class, load_scenario
from robot_control.signals import Measurement, ReferenceSample
from robot_control.task_space import TASK_AXES

DEFAULT_TOLERANCE = 1e-9
UNITS = {msgs.TOPIC_MOTOR_VOLTAGE: 'V'}


def _size(value: float, topic: str) -> str:
    """A difference with the topic's unit: '0.5 V'."""
    unit = UNITS.get(topic, '')
    return f'{value:.3g} {unit}' if unit else f'{value:.3g}'


@dataclass(frozen=True)
class TopicDifference:
    """The largest absolute difference between replayed and recorded values on one topic.

    ``index`` counts replayed ticks (0 = the first one replayed), ``time`` is its stamp [s],
    ``channel`` the motor whose value differs most, with both values there.
    """

    topic: str
    largest: float
    index: int
    time: float
    channel: str
    recorded: float
    replayed: float

    def describe(self) -> str:
        """One line: the size of the difference and where it is largest."""
        return (f'{self.topic}: largest difference {_size(self.largest, self.topic)} at tick '
                f'{self.index} (t={self.time:.6f} s, {self.channel}: recorded '
                f'{self.recorded:.9g}, replayed {self.replayed:.9g})')


@dataclass
class ReplayReport:
    """What a replay found; ``ok`` when every compared value is within ``tolerance``.

    Counts are per topic name: ``duplicates`` (messages dropped because an earlier one had the
    same stamp), ``out_of_order`` (messages stamped before one that preceded them in the file),
    ``skipped`` (ticks not replayed, by the topic whose message was absent), ``unpaired``
    (desired/command messages with no joint state of the same stamp). ``unanswered_last``: the
    newest measurement has no command yet -- the recording stopped between the two -- which is
    not counted as a skipped tick.
    """

    bag: Path
    controller: str
    tolerance: float
    ticks: int
    differences: dict[str, TopicDifference]
    missing_topics: tuple[str, ...] = ()
    present_topics: tuple[str, ...] = ()
    skipped: dict[str, int] = field(default_factory=dict)
    repeats: dict[str, int] = field(default_factory=dict)
    duplicates: dict[str, int] = field(default_factory=dict)
    out_of_order: dict[str, int] = field(default_factory=dict)
    unpaired: dict[str, int] = field(default_factory=dict)
    irregular_steps: int = 0
    cut_tail: int = 0
    truncated: bool = False
    corrupt: tuple[CorruptChunk, ...] = ()
    problem: str = ''

    @property
    def largest_difference(self) -> float:
        """The largest difference over every compared topic (0 when nothing was compared)."""
        return max((d.largest for d in self.differences.values()), default=0.0)

    @property
    def worst(self) -> TopicDifference | None:
        """The topic whose difference is largest."""
        return max(self.differences.values(), key=lambda d: d.largest, default=None)

    @property
    def ok(self) -> bool:
        """Every replayed command within ``tolerance`` of the recorded one, no corrupt chunk."""
        return self.ticks > 0 and self.largest_difference <= self.tolerance \
            and not self.corrupt

    @property
    def reader_problem(self) -> str:
        """What the bag reader said at the truncation ('EndOfFile' rather than 'EndOfFile: ')."""
        return self.problem.rstrip(': ') or 'no reason given'

    @property
    def skipped_ticks(self) -> int:
        """Ticks (joint states) not replayed."""
        return sum(self.skipped.values())

    @property
    def duplicate_stamps(self) -> int:
        """Messages dropped as duplicates, all topics."""
        return sum(self.duplicates.values())

    @property
    def out_of_order_stamps(self) -> int:
        """Messages found out of order, all topics."""
        return sum(self.out_of_order.values())

    def lines(self) -> list[str]:
        """The report as text, one fact per line, the verdict last."""
        out = [f'replayed {self.ticks} ticks of {self.bag} through {self.controller}']
        out += [d.describe() for d in self.differences.values()]
        out.append(f'skipped ticks: {self.skipped_ticks}{_breakdown(self.skipped, "no ")}')
        if self.repeats:
            out.append(f'repeated messages (re-offers, dropped): {sum(self.repeats.values())}'
                       f'{_breakdown(self.repeats)}')
        out.append(f'duplicate stamps: {self.duplicate_stamps}{_breakdown(self.duplicates)}')
        out.append(f'out-of-order stamps: {self.out_of_order_stamps}'
                   f'{_breakdown(self.out_of_order)}')
        if self.unpaired:
            out.append(f'unpaired messages: {sum(self.unpaired.values())}'
                       f'{_breakdown(self.unpaired)}')
        if self.cut_tail:
            out.append(f'last {self.cut_tail} tick(s) incomplete: the recording stopped in the '
                       'middle of them (not counted as skipped or unpaired)')
        if self.irregular_steps:
            out.append(f'irregular steps: {self.irregular_steps} (dt from the stamps, not the '
                       'control period)')
        if self.missing_topics:
            out.append(f'missing topics: {", ".join(self.missing_topics)}')
        out.append(f'truncated: yes, the reader stopped with {self.reader_problem}; replayed '
                   'the complete part' if self.truncated else 'truncated: no')
        for chunk in self.corrupt:
            out.append(f'corrupt chunk, its messages dropped: {chunk.describe()}')
        out.append(self.verdict())
        return out

    def verdict(self) -> str:
        """Within tolerance, or which topic differs and by how much."""
        worst = self.worst
        if self.corrupt:
            return (f'the bag is corrupt: {len(self.corrupt)} chunk(s) failed their CRC, first '
                    f'{self.corrupt[0].describe()}')
        if self.ok:
            return f'within tolerance {self.tolerance:g}'
        if worst is None:
            return 'nothing replayed'
        return (f'beyond tolerance {self.tolerance:g}: {worst.topic} differs by '
                f'{_size(worst.largest, worst.topic)} at tick {worst.index} '
                f'(t={worst.time:.6f} s)')


def _breakdown(counts: Mapping[str, int], prefix: str = '') -> str:
    shown = {k: v for k, v in counts.items() if v}
    if not shown:
        return ''
    return ' (' + ', '.join(f'{prefix}{k}: {v}' for k, v in shown.items()) + ')'


CUT_TAIL_TICKS = 2
# Stamps may arrive this many periods out of order (a recorder logs receive order) and a
# repeat this late (sim_bridge re-offers after 0.5 s) is still told from a duplicate; older
# ticks are replayed and forgotten, so memory stays flat however long the bag.
REORDER_WINDOW_TICKS = 2000


class _Counts:
    """What replay found per topic as it streamed the bag."""

    def __init__(self, topics: Sequence[str]) -> None:
        self.repeats = dict.fromkeys(topics, 0)
        self.duplicates = dict.fromkeys(topics, 0)
        self.out_of_order = dict.fromkeys(topics, 0)
        self.late = dict.fromkeys(topics, 0)
        self.skipped = dict.fromkeys(topics[1:], 0)
        self.unpaired = dict.fromkeys(topics[1:], 0)


@dataclass
class _Progress:
    """Where a replay stands: the last command, the worst difference so far, counts."""

    last_command: np.ndarray
    worst: TopicDifference | None = None
    ticks: int = 0
    irregular: int = 0
    joint_states: int = 0
    previous: int | None = None


class _TickStream:
    """Messages grouped by stamp, handed out in stamp order once no message of an older
    stamp can still come (``REORDER_WINDOW_TICKS``); repeats, duplicates and out-of-order
    stamps counted on the way."""

    def __init__(self, topics: Sequence[str], period_ns: int, counts: _Counts) -> None:
        self.topics = topics
        self.window_ns = REORDER_WINDOW_TICKS * max(period_ns, 1)
        self.counts = counts
        self.groups: dict[int, dict[str, BagMessage]] = {}
        self.order: list[int] = []  # heap of the stamps in groups
        self.seen: dict[str, dict[int, bytes]] = {t: {} for t in topics}
        self.latest: dict[str, int] = {}
        self.newest = -1
        self.released = -1  # every stamp up to here has been handed out

    def add(self, message: BagMessage) -> list[tuple[int, dict[str, BagMessage]]]:
        """Take one message; return the groups that are now complete, oldest first."""
        topic, stamp = message.topic, message.stamp_ns
        if stamp < self.latest.get(topic, -1):
            self.counts.out_of_order[topic] += 1
        else:
            self.latest[topic] = stamp
        first = self.seen[topic].get(stamp)
        if first is not None:
            if first and first == message.data:
                self.counts.repeats[topic] += 1
            else:
                self.counts.duplicates[topic] += 1
            return []
        if stamp <= self.released:  # older than the window: its tick is gone
            self.counts.late[topic] += 1
            return []
        self.seen[topic][stamp] = message.data
        group = self.groups.get(stamp)
        if group is None:
            group = self.groups[stamp] = {}
            heapq.heappush(self.order, stamp)
        group[topic] = message
        self.newest = max(self.newest, stamp)
        return self._release(self.newest - self.window_ns)

    def _release(self, before: int) -> list[tuple[int, dict[str, BagMessage]]]:
        out = []
        while self.order and self.order[0] < before:
            stamp = heapq.heappop(self.order)
            out.append((stamp, self.groups.pop(stamp)))
            self.released = stamp
        horizon = self.released - self.window_ns
        for topic, seen in self.seen.items():  # forget what is a window behind, in bulk
            if len(seen) > 4 * REORDER_WINDOW_TICKS:
                self.seen[topic] = {s: d for s, d in seen.items() if s >= horizon}
        return out

    def rest(self) -> list[tuple[int, dict[str, BagMessage]]]:
        """Every group still held, oldest first (the end of the bag)."""
        return self._release(self.newest + 1)


def _cut_tail(groups: Sequence[tuple[int, dict[str, BagMessage]]], topics: Sequence[str],
              last_complete: int | None, period_ns: int) -> set[int]:
    """Stamps after the newest complete tick, when they are the last ticks only (the
    recording stopped in the middle of them)."""
    complete = [s for s, g in groups if len(g) == len(topics)]
    last = max(complete + ([last_complete] if last_complete is not None else []), default=None)
    if last is None:
        return set()
    after = {s for s, _ in groups if s > last}
    if after and max(after) - last <= CUT_TAIL_TICKS * period_ns:
        return after
    return set()


def sim_parameters(scenario: Scenario) -> dict[str, Any]:
    """The scenario's sim_bridge parameters with their defaults, validated as the plant does."""
    from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
    return SIM_BRIDGE_PARAMETERS.resolve(dict(scenario.sim), where='sim_bridge')


def robot_description(scenario: Scenario) -> RobotDescription:
    """The RobotDescription the plant would build for ``scenario`` (no simulator is started)."""
    from sim_bridge.robots import build_robot
    resolved = sim_parameters(scenario)
    _, description = build_robot(resolved['robot'], resolved)
    return description


def _missing_topics_error(path: Path, present: Sequence[str], truncated: str,
                          missing: Sequence[str], controller: str) -> BagError:
    text = (f'{path}: cannot replay through {controller}: no messages on '
            f'{", ".join(missing)} (replay needs {msgs.TOPIC_JOINT_STATES}, '
            f'{msgs.TOPIC_MOTOR_VOLTAGE} and {msgs.desired_topic(controller)}); the bag holds '
            f'{", ".join(present) if present else "no messages"}')
    others = [t[1:-len('/desired')] for t in present if t.endswith('/desired')]
    if others and msgs.desired_topic(controller) in missing:
        text += f' (recorded with {", ".join(others)}? use its parameter file)'
    if truncated:
        text += f'; the bag is truncated ({truncated})'
    return BagError(text)


def _vector(message: Any, name: str, size: int, where: str) -> np.ndarray:
    values = np.asarray(getattr(message, name), dtype=float)
    if values.shape != (size,):
        raise BagError(f'{where}: {name} has {values.size} values, expected {size}')
    return values


class _TickDecoder:
    """Turns one tick's messages back into what the controller saw, checking their shape."""

    def __init__(self, path: Path, robot: RobotDescription) -> None:
        self.path = path
        self.robot = robot
        self.n = robot.n_joints
        self.torque_per_amp = msgs.torque_per_amp(robot.motors)

    def measurement(self, state: BagMessage, wrench: BagMessage | None, voltage: np.ndarray
                    ) -> Measurement:
        """The Measurement of a JointState (and WrenchStamped); ``voltage`` last commanded."""
        message, robot = state.message, self.robot
        where = f'{self.path}: {state.topic} at t={state.stamp_ns * 1e-9:.6f} s'
        names = tuple(message.name)
        if names != robot.measured_names:
            raise BagError(f'{where}: joint names {list(names)} do not match the encoders of '
                           f'robot {robot.name!r} {list(robot.measured_names)} (was the bag '
                           'recorded with another robot?)')
        for name in ('position', 'velocity', 'effort'):
            _vector(message, name, len(names), where)
        return msgs.measurement_from_joint_state(
            message, None if wrench is None else wrench.message, self.torque_per_amp, voltage)

    def reference(self, desired: BagMessage, controller: Controller) -> ReferenceSample:
        """The ReferenceSample of a one-point JointTrajectory. A task-space law's tool target
        (task axes x, y, z..., Controller.desired) is what the law computes itself from its
        parameters: it is handed its own joint reference, which it does not use, as when the
        bag was recorded."""
        message, robot = desired.message, self.robot
        where = f'{self.path}: {desired.topic} at t={desired.stamp_ns * 1e-9:.6f} s'
        names = tuple(message.joint_names)
        if names and names == TASK_AXES[:len(names)] and names != robot.joint_names:
            if getattr(controller, 'task', None) is None:
                raise BagError(f'{where}: a task-space target ({", ".join(names)}); '
                               f'{controller.NODE_NAME} here follows joints (space: task '
                               'recorded it?)')
            return controller.reference(desired.stamp_ns * 1e-9)
        if tuple(message.joint_names) != robot.joint_names:
            raise BagError(f'{where}: joint names {list(message.joint_names)} do not match '
                           f'robot {robot.name!r} {list(robot.joint_names)}')
        if len(message.points) != 1:
            raise BagError(f'{where}: expected one trajectory point, got {len(message.points)}')
        sample = msgs.reference_from_point(message.points[0])
        for name in ('position', 'velocity', 'acceleration'):
            if getattr(sample, name).shape != (len(robot.joint_names),):
                raise BagError(f'{where}: {name} has {getattr(sample, name).size} values, '
                               f'expected {len(robot.joint_names)}')
        return sample

    def command(self, voltage: BagMessage) -> np.ndarray:
        """The recorded motor voltages (a JointState's ``effort``, in motor order)."""
        where = f'{self.path}: {voltage.topic} at t={voltage.stamp_ns * 1e-9:.6f} s'
        names = tuple(voltage.message.name)
        if names and names != self.robot.motor_joint_names:
            raise BagError(f'{where}: names {list(names)} are not the motors '
                           f'{list(self.robot.motor_joint_names)}')
        return _vector(voltage.message, 'effort', self.n, where)

    applied = command


def _abs_difference(replayed: np.ndarray, recorded: np.ndarray) -> np.ndarray:
    """|a - b|, 0 where both are NaN, inf where only one is not finite."""
    difference = np.abs(replayed - recorded)
    both = np.isnan(replayed) & np.isnan(recorded)
    difference[np.isnan(difference)] = math.inf
    difference[both] = 0.0
    return difference


@dataclass(frozen=True)
class ReplayedTick:
    """One replayed tick, as ``replay``'s ``on_tick`` observer sees it: ``index`` counts
    replayed ticks, ``time`` is its stamp [s], ``recorded`` and ``replayed`` the motor
    voltages, ``messages`` the bag's messages of the tick by topic (every topic replay
    streamed, ``also`` included) and ``controller`` the law right after its update."""

    index: int
    time: float
    recorded: np.ndarray
    replayed: np.ndarray
    messages: Mapping[str, BagMessage]
    controller: Controller


def build_controller(scenario: Scenario, controller: type[Controller] | None = None
                     ) -> Controller:
    """The controller ``scenario`` configures, of ``controller`` (a subclass of the class its
    section names: a user's own law) when given, for the robot the plant would build."""
    return controller_class(scenario, controller)(robot_description(scenario),
                                                  scenario.controller)


def replay(bag_path: str | Path, scenario: Scenario | str | Path | None,
           tolerance: float = DEFAULT_TOLERANCE, *,
           controller: Controller | type[Controller] | None = None,
           on_tick: Callable[[ReplayedTick], None] | None = None,
           also: Sequence[str] = ()) -> ReplayReport:
    """Replay ``bag_path`` through the controller ``scenario`` configures; compare its commands.

    ``scenario`` is a Scenario or the path of a parameter file. Raises BagError when the bag
    cannot be read or lacks a topic replay needs, ConfigError/GainError for a bad parameter file.

    ``controller``: a Controller subclass (built from the scenario's controller section
    instead of the registered class) or a controller already built -- then ``scenario`` may be
    None: its robot description says the robot and the control period; it is ``reset()``
    first. ``on_tick`` is called with every replayed tick (``ReplayedTick``); ``also`` names
    more topics to stream with each tick (e.g. the controller's ``~/state``), which then,
    like the others, must be in every tick.
    """
    if scenario is not None and not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if not (isinstance(tolerance, (int, float)) and tolerance >= 0.0):
        raise ConfigError(f'tolerance={tolerance!r} must be a number >= 0')
    path = Path(bag_path)
    if isinstance(controller, Controller):
        law: Controller = controller
        if scenario is not None and scenario.controller_name != law.NODE_NAME:
            raise ConfigError(f'{scenario.path or "the parameter file"} configures '
                              f'{scenario.controller_name}, the controller given runs as '
                              f'{law.NODE_NAME}')
        law.reset()
        robot, period, name = law.robot, float(law.robot.control_period), law.NODE_NAME
    elif scenario is None:
        raise ConfigError('replay needs a parameter file (or Scenario), or a controller '
                          'already built')
    else:
        law = build_controller(scenario, controller)
        robot, name = law.robot, scenario.controller_name
        period = float(sim_parameters(scenario)['control_period'])
    counts_by_topic = bag_topics(path)
    present = sorted(t for t, n in counts_by_topic.items() if n)

    desired_topic = msgs.desired_topic(name)
    required = (msgs.TOPIC_JOINT_STATES, desired_topic, msgs.TOPIC_MOTOR_VOLTAGE)
    missing = [t for t in required if t not in present]
    if missing:
        probe = BagContents({}, False)
        for _ in iter_bag(path, probe) if not present else ():
            pass
        raise _missing_topics_error(path, present, probe.problem if probe.truncated else '',
                                    missing, name)
    absent = [t for t in also if t not in present]
    if absent:
        raise BagError(f'{path}: no messages on {", ".join(absent)} to compare; the bag '
                       f'holds {", ".join(present)}')
    optional = (msgs.TOPIC_APPLIED_VOLTAGE,) + ((msgs.TOPIC_WRENCH,) if robot.has_ft_sensor
                                                else ())
    topics = required + tuple(t for t in optional if t in present) + \
        tuple(t for t in also if t not in required + optional)
    return _replay_stream(path, name, robot, period, law, topics, present, tolerance,
                          on_tick)


def _replay_stream(path: Path, name: str, robot: RobotDescription, period: float,
                   controller: Controller, topics: Sequence[str], present: Sequence[str],
                   tolerance: float, on_tick: Callable[[ReplayedTick], None] | None
                   ) -> ReplayReport:
    """The replay proper: the bag streamed once, each tick replayed as soon as it is
    complete and in order, and forgotten."""
    desired_topic = topics[1]
    decoder = _TickDecoder(path, robot)
    motor_names = robot.motor_joint_names
    period_ns = msgs.nanoseconds(period)
    counts = _Counts(topics)
    stream = _TickStream(topics, period_ns, counts)
    contents = BagContents({}, False)
    state = _Progress(np.zeros(robot.n_joints))

    def replay_tick(stamp_ns: int, group: dict[str, BagMessage]) -> None:
        if msgs.TOPIC_JOINT_STATES not in group:
            for topic in group:
                counts.unpaired[topic] += 1
            return
        state.joint_states += 1
        absent = [t for t in topics[1:] if t not in group]
        if absent:
            counts.skipped[absent[0]] += 1
            return
        wrench = group.get(msgs.TOPIC_WRENCH)
        voltage = decoder.applied(group[msgs.TOPIC_APPLIED_VOLTAGE]) \
            if msgs.TOPIC_APPLIED_VOLTAGE in topics else state.last_command
        measurement = decoder.measurement(group[msgs.TOPIC_JOINT_STATES], wrench, voltage)
        reference = decoder.reference(group[desired_topic], controller)
        recorded = decoder.command(group[msgs.TOPIC_MOTOR_VOLTAGE])
        previous_ns = state.previous
        if previous_ns is None or abs(stamp_ns - previous_ns - period_ns) <= 1:
            dt = period  # exactly what the runner gave (to the stamps' nanosecond rounding)
        else:
            dt = (stamp_ns - previous_ns) * 1e-9
            state.irregular += 1
        command = np.asarray(controller.step(measurement, reference, dt), dtype=float)
        if command.shape != recorded.shape:
            raise BagError(f'{path}: {name} commands {command.size} motors, '
                           f'the bag records {recorded.size}')
        difference = _abs_difference(command, recorded)
        channel = int(np.argmax(difference))
        worst = state.worst
        if worst is None or difference[channel] > worst.largest:
            state.worst = TopicDifference(
                msgs.TOPIC_MOTOR_VOLTAGE, float(difference[channel]), state.ticks,
                measurement.time, motor_names[channel], float(recorded[channel]),
                float(command[channel]))
        if on_tick is not None:
            on_tick(ReplayedTick(state.ticks, measurement.time, recorded, command, group,
                                 controller))
        state.last_command = recorded
        state.previous = stamp_ns
        state.ticks += 1

    for message in iter_bag(path, contents):
        if message.topic in stream.seen:
            for stamp_ns, group in stream.add(message):
                replay_tick(stamp_ns, group)
    rest = stream.rest()
    tail = _cut_tail(rest, topics, state.previous, period_ns)
    for stamp_ns, group in rest:
        if stamp_ns not in tail:
            replay_tick(stamp_ns, group)

    ticks, worst = state.ticks, state.worst
    if ticks == 0:
        reasons = ', '.join(f'{n} without {t}' for t, n in counts.skipped.items() if n)
        raise BagError(f'{path}: no tick to replay: none of the {state.joint_states} joint '
                       f'states has all of {", ".join(topics[1:])} at its stamp ({reasons})')
    for topic, late in counts.late.items():  # too late to replay: counted as duplicates were
        counts.duplicates[topic] += late
    optional = [t for t in (msgs.TOPIC_APPLIED_VOLTAGE, msgs.TOPIC_WRENCH)
                if t != msgs.TOPIC_WRENCH or robot.has_ft_sensor]

    def nonzero(values: Mapping[str, int]) -> dict[str, int]:
        return {t: n for t, n in values.items() if n}
    return ReplayReport(
        bag=path, controller=name, tolerance=float(tolerance), ticks=ticks,
        differences={worst.topic: worst} if worst is not None else {},
        missing_topics=tuple(t for t in optional if t not in topics),
        present_topics=tuple(present), skipped=nonzero(counts.skipped),
        repeats=nonzero(counts.repeats), duplicates=nonzero(counts.duplicates),
        out_of_order=nonzero(counts.out_of_order), unpaired=nonzero(counts.unpaired),
        irregular_steps=state.irregular, truncated=contents.truncated,
        problem=contents.problem, corrupt=tuple(contents.corrupt), cut_tail=len(tail))
