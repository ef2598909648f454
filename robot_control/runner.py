"""The embedded runner: plant and controller in one process, in lockstep, optionally recorded.

Per tick k: measure at t_k, sample the reference, compute the command, record, then hold the
command over [t_k, t_k+1) -- the same contract the ROS graph follows in lockstep mode, so both
produce the same numbers.
"""

from __future__ import annotations

import gc
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from robot_control import messages as msgs
from robot_control.bag_blocks import TickBagProcess, start_writer_process
from robot_control.controllers import CONTROLLERS, Controller
from robot_control.controllers.base import Desired
from robot_control.errors import CommandError, ConfigError
from robot_control.scenario import Scenario
from robot_control.scenario import controller_class as law_class
from robot_control.signals import Measurement, ReferenceSample
from sim_bridge.markers import WRENCH_SCALE


@dataclass
class RunLog:
    """Arrays of one run, one row per tick."""

    names: tuple[str, ...]
    joint_names: tuple[str, ...]
    time: list[float] = field(default_factory=list)
    position: list[np.ndarray] = field(default_factory=list)
    velocity: list[np.ndarray] = field(default_factory=list)
    current: list[np.ndarray] = field(default_factory=list)
    command: list[np.ndarray] = field(default_factory=list)
    desired: list[np.ndarray] = field(default_factory=list)
    wrench: list[np.ndarray] = field(default_factory=list)
    # an adaptive controller's theta_hat per row, its names and the plant's true values
    estimate: list[np.ndarray] = field(default_factory=list)
    estimate_names: tuple[str, ...] = ()
    estimate_truth: np.ndarray | None = None
    # a task-space law's tool position error x - x_d [m] and a force law's F_d - F_e per row
    # (its ~/state position_error, force_error): what the plot's error panels draw
    task_error: list[np.ndarray] = field(default_factory=list)
    force_error: list[np.ndarray] = field(default_factory=list)
    rejected_commands: int = 0
    ticks: int = 0  # ticks run (every one, also those the log leaves out)
    measurement_faults: int = 0  # ticks the controller got a non-finite measurement
    fault: str = ''  # why the run stopped early (the simulation diverged), '' otherwise
    recording_error: str = ''  # why the recording failed (then no bag is left)
    warnings: list[str] = field(default_factory=list)  # said during the run (robot_control.reach)
    final_state: dict[str, np.ndarray] = field(default_factory=dict)  # the last ~/state
    # several controllers (robot_control.switching): each one's command per row (what it
    # answered; only the owner's is applied) and the switches made, (time, from, to)
    commands: dict[str, list[np.ndarray]] = field(default_factory=dict)
    switches: list[tuple[float, str, str]] = field(default_factory=list)
    # fields of the law's ~/state asked for by ``run(keep_state=...)``, one copy per row
    states: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def add_row(self, measurement: Measurement, command: np.ndarray,
                reference: ReferenceSample) -> None:
        """One logged tick: what every run's log holds (the plant's part and the command)."""
        self.time.append(measurement.time)
        self.position.append(measurement.position)
        self.velocity.append(measurement.velocity)
        self.current.append(measurement.current)
        self.command.append(np.asarray(command, dtype=float))
        self.desired.append(reference.position)
        if measurement.wrench is not None:
            self.wrench.append(measurement.wrench)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every column as a numpy array."""
        out = {k: np.asarray(getattr(self, k)) for k in
               ('time', 'position', 'velocity', 'current', 'command', 'desired')}
        if self.wrench:
            out['wrench'] = np.asarray(self.wrench)
        if self.estimate:
            out['estimate'] = np.asarray(self.estimate)
        for name in ('task_error', 'force_error'):
            if getattr(self, name):
                out[name] = np.asarray(getattr(self, name))
        return out


class BagRecorder:
    """Writes the topics the ROS graph carries, stamped with sim time, a chunk of ticks at a
    time (``bag_blocks``). A tick costs one copy of its numbers (the bytes of its arrays,
    joined into one row; a chunk's rows are joined once); the chunk is built, compressed and
    written by the bag's writer process. A crash loses at most the ticks of the chunk being
    filled."""

    def __init__(self, path: str | Path, controller: str, period: float,
                 joint_names: tuple[str, ...], motor_names: tuple[str, ...],
                 wrench_frame: str | None = None,
                 state_names: Mapping[str, Sequence[str]] | None = None,
                 frames: Sequence[tuple[str, str]] | None = None,
                 latched: Mapping[str, tuple[str, dict[str, Any]]] | None = None) -> None:
        """``wrench_frame``: the F/T sensor's frame, None on a robot without one;
        ``state_names``: the controller's (Controller.state_names); ``frames``: the
        (parent, child) of /tf's moving links (None: no /tf); ``latched``: what the plant
        says once, by topic (Plant.announcements), written at the bag's start."""
        self.path = path
        self.frames = tuple(frames) if frames is not None else None
        self.latched = [(topic, msgtype, message)
                        for topic, (msgtype, message) in (latched or {}).items()]
        self.period = period
        self.desired = msgs.desired_topic(controller)
        self.state = msgs.state_topic(controller)
        self.source = f'/{controller}'
        self.joint_names, self.motor_names = joint_names, motor_names
        self.wrench_frame = wrench_frame
        self.state_names = dict(state_names or {})
        self.bag: TickBagProcess | None = None
        self._times: list[float] = []
        self._rows: list[bytes] = []  # the chunk being filled: one row of bytes per tick
        self._last: tuple[Any, ...] = ()  # the last tick's arrays
        self._row_bytes = 0
        self._chunk_ticks = 0
        # (no file under ``path`` until the bag is complete: the writer process writes it as
        # NAME.partial-PID and renames it at the end; a failed recording leaves neither)

    def _messages(self, measurement: Measurement, reference: Desired, command: np.ndarray,
                  state: Mapping[str, np.ndarray], transforms: np.ndarray | None
                  ) -> list[tuple[str, str, dict[str, Any]]]:
        """One tick as the ROS graph carries it, every message stamped t_k: wrench, applied
        volts, measurement, links' frames, the wrench's arrow (sim_bridge's order), then the
        controller's target (``desired``: Controller.desired), state and command."""
        from sim_bridge.markers import wrench_marker
        time, motor_names = measurement.time, self.motor_names
        out = []
        if self.wrench_frame is not None:
            assert measurement.wrench is not None
            out.append((msgs.TOPIC_WRENCH, msgs.WRENCH_STAMPED,
                        msgs.wrench_stamped(time, self.wrench_frame, measurement.wrench)))
        out += [(msgs.TOPIC_APPLIED_VOLTAGE, msgs.JOINT_STATE,
                 msgs.voltages(time, motor_names, measurement.voltage, msgs.SIM_BRIDGE)),
                (msgs.TOPIC_JOINT_STATES, msgs.JOINT_STATE,
                 msgs.joint_state(measurement, msgs.SIM_BRIDGE))]
        if self.frames is not None:
            assert transforms is not None
            out.append((msgs.TOPIC_TF, msgs.TF_MESSAGE,
                        msgs.tf_message(time, self.frames, transforms)))
        if self.wrench_frame is not None:
            assert measurement.wrench is not None
            out.append((msgs.TOPIC_WRENCH_MARKER, msgs.MARKER,
                        wrench_marker(time, self.wrench_frame, measurement.wrench)))
        return out + [
            (self.desired, msgs.JOINT_TRAJECTORY,
             msgs.desired_point(time, reference.names, reference.sample, reference.effort,
                                reference.frame)),
            (self.state, msgs.JOINT_STATE, msgs.controller_state(time, state,
                                                                 self.state_names)),
            (msgs.TOPIC_MOTOR_VOLTAGE, msgs.JOINT_STATE,
             msgs.voltages(time, motor_names, command, self.source))]

    def tick(self, measurement: Measurement, reference: Desired | ReferenceSample,
             command: np.ndarray, state: Mapping[str, np.ndarray],
             transforms: np.ndarray | None = None) -> None:
        """Record one tick (the first one fixes every topic's message shape); ``reference``:
        the law's target at this tick (Controller.desired), or a joint reference sample;
        ``transforms``: the links' (Plant.link_transforms), where ``frames`` were given."""
        m = measurement
        if isinstance(reference, ReferenceSample):
            reference = Desired(self.joint_names, reference, _NO_EFFORT)
        sample = reference.sample
        sim_bridge: tuple[Any, ...] = (m.voltage, m.position, m.velocity, m.effort)
        if self.frames is not None:
            sim_bridge += (transforms,)
        if self.wrench_frame is not None:
            assert m.wrench is not None
            sim_bridge = (m.wrench, *sim_bridge, WRENCH_SCALE * m.wrench[:3])
        parts: tuple[Any, ...] = (*sim_bridge, sample.position, sample.velocity,
                                  sample.acceleration, reference.effort, *state.values(),
                                  command)
        if self.bag is None:
            self._start(self._messages(m, reference, command, state, transforms), parts)
        try:  # the arrays' own bytes: contiguous float64, as a rule
            row = b''.join(parts)
        except (BufferError, TypeError):  # not contiguous
            row = self._converted(parts, m.time)
        if len(row) != self._row_bytes or not _all_float64(state.values(), command):
            # another length, or another type: a law's int64 array has float64's length
            # and would be recorded as its raw bytes -- wrong numbers -- unconverted
            row = self._converted(parts, m.time)
        rows = self._rows
        rows.append(row)
        self._times.append(m.time)
        self._last = parts
        if len(rows) == self._chunk_ticks:
            self.flush()

    def _start(self, messages: list[tuple[str, str, dict[str, Any]]],
               parts: tuple[Any, ...]) -> None:
        self.bag = TickBagProcess(self.path, messages, self.period, self.latched)
        self._row_bytes = 8 * sum(np.size(part) for part in parts)
        self._chunk_ticks = self.bag.chunk_ticks

    def _converted(self, parts: tuple[Any, ...], time: float) -> bytes:
        """A tick's values as float64 bytes when an array is not contiguous float64; a tick
        of another length is an error, never a shifted row."""
        row = np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts])
        if row.size * 8 != self._row_bytes:
            raise RuntimeError(f'recording: the messages changed shape at t={time:.6f} s '
                               f'({row.size} values, the first tick had '
                               f'{self._row_bytes // 8})')
        return row.tobytes()

    def flush(self) -> None:
        """Write the ticks held so far as one chunk."""
        if self.bag is None or not self._rows:
            return
        times, rows = self._times, self._rows
        self._times, self._rows = [], []
        if any(getattr(part, 'dtype', np.float64) != np.float64 for part in self._last):
            # an int64 array has float64's size: its bytes would pass as wrong numbers
            # (the plant and the controllers give float64; checked once a chunk)
            rows[-1] = self._converted(self._last, times[-1])
        self.bag.write_rows(times, b''.join(rows))

    def close(self) -> None:
        """Finish the bag."""
        if self.bag is not None:
            try:
                self.flush()
            finally:
                self.bag.close()


_FLOAT64 = np.dtype(float)
_NO_EFFORT = np.zeros(0)


def _all_float64(state: Any, command: Any) -> bool:
    """Whether a law's per-tick arrays (its state's values, its command) are float64 -- the
    only values of a tick the plant and the runner do not make themselves."""
    for value in state:
        if getattr(value, 'dtype', None) is not _FLOAT64:
            return False
    return getattr(command, 'dtype', None) is _FLOAT64


def build(scenario: Scenario, edit: Callable | None = None,
          controller: type[Controller] | None = None) -> tuple[Any, Controller]:
    """Plant and controller of a scenario; ``controller``: a subclass of the class the
    scenario's section names (a user's own law) to build instead of it."""
    from sim_bridge.plant import Plant
    cls = law_class(scenario, controller)
    plant = Plant(scenario.sim, edit)
    return plant, cls(plant.description, scenario.controller)


def run(scenario: Scenario, duration: float, record: str | Path | None = None,
        edit: Callable | None = None,
        on_tick: Callable[[Any, Controller, int], None] | None = None,
        max_log_rows: int | None = None, trajectory: Any = None,
        controller_class: type[Controller] | None = None,
        warn: Callable[[str], None] | None = None,
        keep_state: Sequence[str] = ()) -> RunLog:
    """Run ``duration`` seconds of sim time; ``on_tick(plant, controller, k)`` may intervene
    (a state it writes into the plant's MjData by hand: ``plant.reset_sensors()`` after it, so
    that the next measurement is checked -- the plant vouches only for states MuJoCo stepped).

    ``trajectory`` (a robot_control.trajectories.Trajectory, e.g. a plan) replaces the
    controller's built-in reference, as a JointTrajectory on its ``~/reference`` does over ROS.

    The log keeps every tick, or with ``max_log_rows`` every k-th so that memory stays flat on
    a long run (the bag, when recorded, keeps every tick).

    ``controller_class``: a subclass of the registered class of the scenario's controller (a
    user's own law) to run instead of it (``build``). Several controllers (a switching
    scenario): ``run_switching``.

    A target the law does not reach (``robot_control.reach``: the error stays large and stops
    shrinking) is said once in ``log.warnings`` and, as it happens, to ``warn``.

    ``keep_state``: fields of the law's ``last_state`` (those it has) the log keeps too, a copy
    per row in ``log.states`` -- what a study's metrics read, for the cost of a copy rather
    than a call per tick (one law: a switching scenario keeps none)."""
    if scenario.controllers or scenario.sim.get('switch.at'):
        if controller_class is not None:
            raise ConfigError('controller_class: one law replaced in a scenario of several '
                              'controllers is not supported yet')
        return run_switching(scenario, duration, edit, on_tick, max_log_rows, trajectory,
                             record)
    if record:
        start_writer_process()  # (its start overlaps building the plant)
    plant, controller = build(scenario, edit, controller_class)
    robot = plant.description
    dt = plant.parameters['control_period']
    ticks = int(round(duration / dt))
    every = max(1, -(-ticks // max_log_rows)) if max_log_rows else 1
    log = RunLog(robot.measured_names, robot.joint_names)
    estimating = hasattr(controller, 'theta_hat')
    if estimating:
        log.estimate_names = tuple(getattr(controller, 'estimated_names'))
        log.estimate_truth = getattr(controller, 'true_values')()
    frames = plant.frames.moving if plant.parameters['publish_tf'] else None
    from robot_control.reach import monitor_for
    monitor = monitor_for(controller)
    recorder = BagRecorder(record, scenario.controller_name, dt, robot.joint_names,
                           robot.motor_joint_names,
                           robot.ft_frame if robot.has_ft_sensor else None,
                           controller.state_names, frames,
                           plant.announcements()) if record else None
    transforms = None
    # The loop makes no reference cycles (arrays and tuples, freed by reference counting),
    # while the cyclic collector's full scans walk every row the log holds: a cost per tick
    # that grew with the run (x2.7 recorded at 60 s). Off for the loop, back on after it.
    collecting = gc.isenabled()
    kept: list[tuple[str, list[np.ndarray]]] | None = None if keep_state else []
    gc.disable()
    try:
        for k in range(ticks):
            if on_tick is not None:
                on_tick(plant, controller, k)
            measurement = plant.measure()
            reference = controller.reference(measurement.time) if trajectory is None \
                else ReferenceSample.of(trajectory, measurement.time)
            command = controller.step(measurement, reference, dt)
            if monitor is not None:
                stalled = monitor.update(measurement, reference)
                if stalled:
                    log.warnings.append(stalled)
                    if warn is not None:
                        warn(stalled)
            try:
                plant.command(command)
            except CommandError:
                log.rejected_commands += 1
            if recorder is not None and not log.recording_error:
                if frames is not None:  # (the links where they are: after the measurement)
                    transforms = plant.link_transforms()
                try:
                    recorder.tick(measurement, controller.desired(measurement.time, reference),
                                  command, controller.last_state, transforms)
                except OSError as error:  # disk full: control goes on, the bag so far stays
                    log.recording_error = (f'recording stopped at t={measurement.time:.3f} s: '
                                           f'{error.strerror or error}')
            if k % every == 0:
                log.add_row(measurement, command, reference)
                if estimating:
                    log.estimate.append(np.array(getattr(controller, 'theta_hat')))
                state = controller.last_state
                if 'position_error' in state:
                    log.task_error.append(np.array(state['position_error'], dtype=float))
                if 'force_error' in state:
                    log.force_error.append(np.array(state['force_error'], dtype=float))
                if kept is None:  # (the fields the law's state has: known after its first step)
                    kept = [(name, log.states.setdefault(name, [])) for name in keep_state
                            if name in controller.last_state]
                for name, rows in kept:
                    # (a float64 copy: a law may update its arrays in place)
                    rows.append(np.array(state[name], dtype=float))
            plant.step()
            log.ticks += 1
            if plant.fault:  # latched: the plant takes no more steps, the run ends here
                log.fault = plant.fault
                break
    finally:
        if collecting:
            gc.enable()
        log.measurement_faults = controller.measurement_faults
        log.final_state = dict(controller.last_state)
        if recorder is not None:
            try:
                recorder.close()
            except OSError as error:
                log.recording_error = log.recording_error or \
                    f'the bag summary could not be written: {error.strerror or error}'
    return log


def run_switching(scenario: Scenario, duration: float, edit: Callable | None = None,
                  on_tick: Callable[[Any, Controller, int], None] | None = None,
                  max_log_rows: int | None = None, trajectory: Any = None,
                  record: str | Path | None = None) -> RunLog:
    """``run`` with several controllers side by side, as the ROS graph runs them: each
    answers every tick (the same measurement), the owner's command is applied, the others
    are on standby (overridden: what they integrate is held); the schedule of sim_bridge's
    ``switch.at`` / ``switch.to`` hands the drives over at the first tick at or after each
    time, the incoming law activated (bumpless) before it answers that tick. ``on_tick``
    gets the owner. The log's rows are the owner's; ``commands`` has every controller's."""
    from sim_bridge.plant import Plant
    from robot_control.switching import node_name, schedule
    if record:
        raise ConfigError('recording a run with controller switches is not supported yet '
                          '(the bag writer records one controller): run it without --record, '
                          'or record the ROS graph')
    where = str(scenario.path or 'scenario')
    switches = schedule(scenario.sim, f'{where}: sim_bridge')
    sections = dict(scenario.controllers) or {scenario.controller_name: scenario.controller}
    for switch in switches:
        if switch.to.lstrip('/') not in sections:
            raise ConfigError(f'{where}: sim_bridge: switch.to names {switch.to}, which has no '
                              f'section here (controllers: {", ".join(sections)})')
    plant = Plant(scenario.sim, edit)
    robot = plant.description
    controllers = {node_name(name): CONTROLLERS[name](robot, values)
                   for name, values in sections.items()}
    owner = node_name(scenario.controller_name)
    dt = plant.parameters['control_period']
    ticks = int(round(duration / dt))
    every = max(1, -(-ticks // max_log_rows)) if max_log_rows else 1
    log = RunLog(robot.measured_names, robot.joint_names)
    log.commands = {name: [] for name in controllers}
    pending = list(switches)
    for k in range(ticks):
        if on_tick is not None:
            on_tick(plant, controllers[owner], k)
        measurement = plant.measure()
        while pending and pending[0].due(measurement.time):
            switch = pending.pop(0)
            if switch.to != owner:
                controllers[switch.to].activate()
                log.switches.append((measurement.time, owner, switch.to))
                owner = switch.to
        answers = {}
        for name, law in controllers.items():
            reference = law.reference(measurement.time) if trajectory is None \
                else ReferenceSample.of(trajectory, measurement.time)
            answers[name] = (law.step(measurement, reference, dt), reference)
        command, reference = answers[owner]
        try:
            plant.command(command)
        except CommandError:
            log.rejected_commands += 1
        if k % every == 0:
            log.add_row(measurement, command, reference)
            for name, (answer, _) in answers.items():
                log.commands[name].append(np.asarray(answer, dtype=float))
        plant.step()
        log.ticks += 1
        if plant.fault:
            log.fault = plant.fault
            break
    log.measurement_faults = controllers[owner].measurement_faults
    log.final_state = dict(controllers[owner].last_state)
    return log


def run_parameters(scenario: Scenario, sim: Mapping[str, Any] | None = None,
                   controller: Mapping[str, Any] | None = None) -> Scenario:
    """A copy of ``scenario`` with some parameters replaced (for tests and sweeps)."""
    primary = {**scenario.controller, **(controller or {})}
    controllers = {**scenario.controllers, scenario.controller_name: primary} \
        if scenario.controllers else {}
    return Scenario(scenario.path, {**scenario.sim, **(sim or {})}, scenario.controller_name,
                    primary, scenario.extra, controllers)
