"""The controller contract: explicit state, validated gains swapped in between ticks.

A controller is built from the robot description (pure data) and its parameters; ``update``
takes the measurement at t_k, the reference sample and the period and returns motor volts to
hold over [t_k, t_k+1). ``set_parameters`` validates the whole new set (ranges, then the
controller's own stability rules) and swaps it in only when every rule passes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Mapping, NamedTuple

import numpy as np

from robot_control.controllers.inputs import LawInput
from robot_control.errors import ConfigError
from robot_control.model import RobotDescription
from robot_control.params import ParamTable
from robot_control.references import ReferenceSignal
from robot_control.signals import Measurement, ReferenceSample, basic_index
from robot_control.trajectories import quintic_velocity_shape, smoothstep


_MEASURED = ('position', 'velocity', 'effort', 'voltage', 'wrench')
_NO_EFFORT = np.zeros(0)


class Desired(NamedTuple):
    """What ``~/desired`` carries at a tick: the target the law follows. ``names``: the
    joints, or the task axes (x, y, z[, rx, ry, rz]) of a task-space law; ``sample``: its
    value, rate and acceleration; ``effort``: a force law's desired wrench (else empty);
    ``frame``: '' for joints, 'world' for task axes."""

    names: tuple[str, ...]
    sample: ReferenceSample
    effort: np.ndarray
    frame: str = ''


def non_finite_fields(measurement: Measurement) -> list[str]:
    """The fields of a measurement holding NaN or inf (empty when it is usable).

    A sum is NaN or inf when a term is (or, harmlessly, beyond 1e308): one Python sum per
    field is several times cheaper than numpy's isfinite on these short arrays."""
    m = measurement
    total = sum(m.position.tolist()) + sum(m.velocity.tolist()) + sum(m.effort.tolist()) \
        + sum(m.voltage.tolist()) + (0.0 if m.wrench is None else sum(m.wrench.tolist()))
    if math.isfinite(total):
        return []
    return [name for name in _MEASURED if getattr(m, name) is not None
            and not np.isfinite(getattr(m, name)).all()]


class Controller(ABC):
    """Base of every control law; subclasses declare NODE_NAME and PARAMETERS."""

    NODE_NAME: ClassVar[str]
    PARAMETERS: ClassVar[ParamTable]
    # ticks a non-finite measurement holds the last output before the output drops to 0 V
    FAULT_HOLD_TICKS: ClassVar[int] = 10
    # What the law integrates (attribute names: integrals, estimates, admittance state). One
    # freeze for every law: while the drive did not apply the law's last output (e-stop,
    # watchdog, a rejected or refused command, the current limit) these keep their values.
    INTEGRATED: ClassVar[tuple[str, ...]] = ()
    # a decoupled law (one loop per joint) holds only the joints whose drive was overridden
    FREEZE_PER_JOINT: ClassVar[bool] = False
    OVERRIDE_TOLERANCE: ClassVar[float] = 1e-9  # V: applied differs from what the law asked
    # s over which a law that resumes (after a stop, or started late) joins its reference
    # from the present state (``resume``)
    RESUME_SECONDS: ClassVar[float] = 0.5
    # the topics and services the law takes beyond its measurement and reference, wired by
    # the generic node (robot_control.controllers.inputs); what ~/reset says it keeps
    INPUTS: ClassVar[tuple[LawInput, ...]] = ()
    RESET_KEEPS: ClassVar[str] = ''
    # s over which the voltage difference at a switch fades out (``bumpless_start``): short,
    # since the difference acts on the robot as a disturbance while it lasts (measured, PID
    # to computed torque mid-move on the two-link arm: 2.6 mrad of error with 0.5 s, 0.4 mrad
    # with 0.02 s, 0.2 mrad without a switch)
    TRANSFER_SECONDS: ClassVar[float] = 0.02

    def __init__(self, robot: RobotDescription, parameters: Mapping[str, Any] | None = None
                 ) -> None:
        self.robot = robot
        given = dict(parameters or {})
        if 'reference.type' not in given and 'reference.type' in self.PARAMETERS:
            # what only another signal has, or an offset with no step height: the default
            # 0.5 rad step would run instead of what the file describes
            meant: list[str] = [k for k in ('reference.frequency', 'reference.duration')
                                if k in given]
            if 'reference.offset' in given and 'reference.amplitude' not in given:
                meant.insert(0, 'reference.offset')
            if meant:
                raise ConfigError(f'{self.NODE_NAME}: {", ".join(meant)} given without '
                                  'reference.type: say which signal (constant, step, ramp, '
                                  'sine, quintic); the default is a 0.5 rad step')
        values = self.PARAMETERS.resolve(given, robot.n_joints, where=self.NODE_NAME)
        self.check(values)
        self.joint_index = basic_index([robot.measured_names.index(n)
                                        for n in robot.joint_names])
        # every measured channel is a joint, in order (no link encoders): q is the position
        self._joints_are_channels = robot.joint_names == robot.measured_names
        self._negative_voltage_limits = robot.negative_voltage_limits  # (read every tick)
        self._voltage_limits = robot.voltage_limits
        self._inside_limits = robot.inside_voltage_limits
        self.last_state: dict[str, np.ndarray] = {}
        # names of a last_state field's values, where an index would not say what they are
        self.state_names: dict[str, list[str]] = {}
        self.measurement_faults = 0  # ticks whose measurement was not finite
        self.fault = ''  # why the output is held or zero now ('' while measurements are fine)
        self._held_ticks = 0
        self._last_good_output: np.ndarray | None = None
        self._not_overridden = np.zeros(robot.n_joints, dtype=bool)
        self.frozen_ticks = 0  # ticks whose integrated state was held (overridden drives)
        self._activating = False  # handed the drives: the next step starts bumpless
        self.switches = 0  # times the law was handed the drives (``activate``)
        self._adopt(values)
        self.reset()

    def _adopt(self, values: dict[str, Any]) -> None:
        self.values = values
        self._signal = ReferenceSignal(values)
        self.configure(values)

    def configure(self, values: Mapping[str, Any]) -> None:
        """Prepare per-tick arrays from ``values`` (called at start and after each change)."""

    def check(self, values: Mapping[str, Any]) -> None:
        """Raise GainError when ``values`` break a rule beyond the declared ranges."""

    def validated(self, changes: Mapping[str, Any]) -> dict[str, Any]:
        """The whole set with ``changes`` applied, checked (ranges, then ``check``); the
        running gains are not touched. Raises GainError naming the rule that failed."""
        candidate = self.PARAMETERS.update(self.values, changes, self.robot.n_joints)
        self.check(candidate)
        return candidate

    def set_parameters(self, changes: Mapping[str, Any]) -> None:
        """Validate ``changes`` with the rest of the set; apply all of them or none."""
        candidate = self.validated(changes)
        self.on_gains_changed(self.values, candidate)
        self._adopt(candidate)

    def on_gains_changed(self, old: Mapping[str, Any], new: Mapping[str, Any]) -> None:
        """Hook to keep the output continuous across a gain change (bumpless transfer)."""

    def parameter_updates(self) -> dict[str, Any]:
        """Parameters the law changed itself (a tare's bias), taken once: the node sets
        them, so ``ros2 param get`` shows them and a restart can be given them back."""
        return {}

    @property
    def warning(self) -> str:
        """What the law wants a person to know (a refused tare: WARN in its status)."""
        return ''

    def reference(self, time: float) -> ReferenceSample:
        """The built-in reference signal at ``time``."""
        return self._signal.sample(time)

    def desired(self, time: float, reference: ReferenceSample) -> Desired:
        """The target this law follows at ``time`` (``~/desired``, after the tick's step):
        the joint reference it was given; a task-space law overrides it with its tool
        target (the joint reference is not what it uses)."""
        return Desired(self.robot.joint_names, reference, _NO_EFFORT)

    def reset(self) -> None:
        """Clear integrators, filters and estimates (``reset_state``); nothing was output."""
        self._last_output: np.ndarray | None = None
        self.override = self._not_overridden
        self.resumed: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, e0, e0')
        self.resumes = 0  # times the law joined its reference again from the present state
        # a switch's voltage difference, fading out (``bumpless_start``): (t, difference)
        self.transfer: tuple[float, np.ndarray] | None = None
        self.reset_state()

    @abstractmethod
    def reset_state(self) -> None:
        """Clear the law's own integrators, filters and estimates."""

    def overridden(self, measurement: Measurement) -> np.ndarray:
        """Per joint: the drive did not apply the law's last output (``measurement.voltage``
        is what it applied over the last period): an e-stop, the watchdog, a refused or
        rejected command, the current limit."""
        last = self._last_output
        if last is None:
            return self._not_overridden
        applied = measurement.voltage
        if applied.tolist() == last.tolist():  # (the rule: the drive applied it exactly)
            return self._not_overridden
        return np.abs(applied - last) > self.OVERRIDE_TOLERANCE

    def stopped(self, measurement: Measurement) -> bool:
        """The drives held zero volts over the last period while the law asked for more:
        an e-stop, the watchdog, a fault (the current limit never gives exactly 0 V on every
        motor, another controller's command hardly ever)."""
        last = self._last_output
        return last is not None and not any(measurement.voltage.tolist()) and any(
            last.tolist())

    def resume(self, measurement: Measurement, reference: ReferenceSample,
               velocity: bool = True) -> None:
        """Join ``reference`` from the present state over RESUME_SECONDS: the intent of a
        law that was stopped, or that starts late (a restart), is stale; the robot moves on
        from where it is, not from where the reference went meanwhile. ``velocity=False``:
        from the present position only (a switch: ``activate``)."""
        q, qd = self.joint_positions(measurement)
        self.resumed = (measurement.time, q - reference.position,
                        qd - reference.velocity if velocity else np.zeros_like(qd))
        self.resumes += 1

    def joined(self, reference: ReferenceSample, time: float) -> ReferenceSample:
        """``reference`` plus the resume offset: a quintic from (e0, e0', 0) at the resume
        to (0, 0, 0) RESUME_SECONDS later, so the law starts with no error and no jump."""
        assert self.resumed is not None
        start, e0, e0_dot = self.resumed
        length = self.RESUME_SECONDS
        s = (time - start) / length
        if s >= 1.0:
            self.resumed = None
            return reference
        rise, rise_d, rise_dd = smoothstep(s)  # e0 (1 - rise) + e0' length h1
        h1, h1_d, h1_dd = quintic_velocity_shape(s)
        return ReferenceSample(
            reference.position + (1.0 - rise) * e0 + length * h1 * e0_dot,
            reference.velocity - rise_d / length * e0 + h1_d * e0_dot,
            reference.acceleration - rise_dd / length**2 * e0 + h1_dd / length * e0_dot)

    def activate(self) -> None:
        """The drives are handed to this law from its next step (a controller switch, as
        ros2_control's controller manager activates a controller between two cycles): that
        step starts from the present state (``resume``) and the applied voltage
        (``bumpless_start``)."""
        self._activating = True

    def bumpless_start(self, measurement: Measurement, output: np.ndarray) -> np.ndarray:
        """The first output after a switch: ``measurement.voltage``, what the drives applied
        over the last period, so the voltage does not jump. ``output`` is what the law
        computed at this tick (from the present state: its error is zero). A law with an
        integrator initialises it so (JointPID); by default the difference is a transfer
        offset added to the law's output and faded out over TRANSFER_SECONDS (a smoothstep:
        at most 1.875 dt / TRANSFER_SECONDS of it a tick) -- state the law's ``~/state`` does
        not show, hence ``transfer`` and the node's status."""
        applied = np.array(measurement.voltage, dtype=float)
        difference = applied - output
        self.transfer = (measurement.time, difference) if difference.any() else None
        return applied

    def _transferred(self, output: np.ndarray, time: float) -> np.ndarray:
        """``output`` plus what is left of the transfer offset at ``time``."""
        assert self.transfer is not None
        start, difference = self.transfer
        s = (time - start) / self.TRANSFER_SECONDS
        if s >= 1.0:
            self.transfer = None
            return output
        return self.saturate(output + (1.0 - smoothstep(s)[0]) * difference)

    def _start_bumpless(self, measurement: Measurement, reference: ReferenceSample,
                        dt: float) -> np.ndarray:
        """The step at which the law is handed the drives: its reference joined from the
        present position, nothing held (the law was on standby: what the drives applied was
        not its output), the output the applied voltage. Not from the present velocity: the
        drives were under control until this tick, so the velocity error is the outgoing
        law's tracking plus the encoder's velocity noise (measured mid-move on the two-link
        arm: 0.008 rad/s against 0.011 rad/s of noise), which the joined reference would
        carry for RESUME_SECONDS (0.8 mrad of error, 0.16 mrad without)."""
        self._activating = False
        self.switches += 1
        self.transfer = None
        self.override = self._not_overridden
        self.resume(measurement, reference, velocity=False)
        output = self.update(measurement, self.joined(reference, measurement.time), dt)
        output = self.bumpless_start(measurement, output)
        self._last_good_output = self._last_output = output
        return output

    def held_state(self) -> dict[str, np.ndarray]:
        """``last_state`` fields that show INTEGRATED state under another name, as held."""
        return {}

    def _hold(self, before: dict[str, np.ndarray], override: np.ndarray) -> None:
        """Put back what ``update`` integrated while the drive overrode the law."""
        for name, value in before.items():
            if self.FREEZE_PER_JOINT:
                value = np.where(override, value, getattr(self, name))
            setattr(self, name, value)
            if name in self.last_state:
                self.last_state[name] = value.copy()
        self.last_state.update(self.held_state())
        self.frozen_ticks += 1

    def step(self, measurement: Measurement, reference: ReferenceSample, dt: float
             ) -> np.ndarray:
        """``update`` on a finite measurement, with INTEGRATED held where the drive
        overrode the last output (``overridden``; counted in ``frozen_ticks``). A non-finite
        measurement (a failed sensor, a diverged simulation) never reaches the law, so its
        integrators and estimates stay as they were: the last output is held for
        FAULT_HOLD_TICKS ticks, then the output is zero volts, until a finite measurement
        comes; counted in ``measurement_faults``."""
        bad = [] if measurement.known_finite else non_finite_fields(measurement)
        if not bad:
            self.fault, self._held_ticks = '', 0
            if self._activating:
                return self._start_bumpless(measurement, reference, dt)
            override = self.override = self.overridden(measurement)
            if override is not self._not_overridden and self.stopped(measurement) or \
                    self._last_output is None and measurement.time > 0.0:
                self.resume(measurement, reference)  # (re-anchored every tick of a stop)
            if self.resumed is not None:
                reference = self.joined(reference, measurement.time)
            if override is not self._not_overridden and self.INTEGRATED and override.any():
                before = {name: np.array(getattr(self, name), dtype=float)
                          for name in self.INTEGRATED}
                output = self.update(measurement, reference, dt)
                self._hold(before, override)
            else:
                output = self.update(measurement, reference, dt)
            if self.transfer is not None:
                output = self._transferred(output, measurement.time)
            self._last_good_output = self._last_output = output  # (copied only when held)
            return output
        return self.hold(f'non-finite {", ".join(bad)} in the measurement at '
                         f't={measurement.time:.6f} s')

    def hold(self, why: str) -> np.ndarray:
        """The output for a tick whose measurement cannot be used (``why``): the law never
        sees it, so its integrators and estimates stay as they were; the last output is held
        for FAULT_HOLD_TICKS ticks, then zero volts; counted in ``measurement_faults``."""
        self.measurement_faults += 1
        self._held_ticks += 1
        holding = self._last_good_output is not None and \
            self._held_ticks <= self.FAULT_HOLD_TICKS
        self.fault = f'{why}: ' + ('holding the last output' if holding else 'zero volts')
        if holding:
            assert self._last_good_output is not None
            self._last_output = np.array(self._last_good_output, dtype=float)
            return self._last_output
        # zero volts: the law's intent is void; at the next finite measurement it starts
        # again from the present state, as a law started late does (``resume``)
        self._last_output = None
        return np.zeros(self.robot.n_joints)

    @abstractmethod
    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """Motor voltages for the next period."""

    def joint_positions(self, measurement: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """q and qd of the robot's joints (link side) from a measurement."""
        if self._joints_are_channels:
            return measurement.position, measurement.velocity
        return measurement.position[self.joint_index], measurement.velocity[self.joint_index]

    def saturate(self, voltage: np.ndarray) -> np.ndarray:
        """Clip to the drives' +-V_max: ``voltage`` itself when it is inside every limit (as
        a rule: two comparisons of Python floats instead of two ufuncs), else a new array
        (NaN stays NaN)."""
        values = voltage.tolist()
        lowest, highest = self._inside_limits
        if lowest <= min(values) and max(values) <= highest:
            return voltage
        return np.minimum(np.maximum(voltage, self._negative_voltage_limits),
                          self._voltage_limits)
