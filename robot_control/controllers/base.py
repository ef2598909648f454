"""The controller contract: explicit state, validated gains swapped in between ticks.

A controller is built from the robot description (pure data) and its parameters; ``update``
takes the measurement at t_k, the reference sample and the period and returns motor volts to
hold over [t_k, t_k+1). ``set_parameters`` validates the whole new set (ranges, then the
controller's own stability rules) and swaps it in only when every rule passes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Mapping

import numpy as np

from robot_control.model import RobotDescription
from robot_control.params import ParamTable
from robot_control.references import ReferenceSignal
from robot_control.signals import Measurement, ReferenceSample, basic_index


_MEASURED = ('position', 'velocity', 'effort', 'voltage', 'wrench')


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

    def __init__(self, robot: RobotDescription, parameters: Mapping[str, Any] | None = None
                 ) -> None:
        self.robot = robot
        values = self.PARAMETERS.resolve(dict(parameters or {}), robot.n_joints,
                                         where=self.NODE_NAME)
        self.check(values)
        self.joint_index = basic_index([robot.measured_names.index(n)
                                        for n in robot.joint_names])
        # every measured channel is a joint, in order (no link encoders): q is the position
        self._joints_are_channels = robot.joint_names == robot.measured_names
        self._negative_voltage_limits = robot.negative_voltage_limits  # (read every tick)
        self._voltage_limits = robot.voltage_limits
        self._inside_limits = robot.inside_voltage_limits
        self.last_state: dict[str, np.ndarray] = {}
        self.measurement_faults = 0  # ticks whose measurement was not finite
        self.fault = ''  # why the output is held or zero now ('' while measurements are fine)
        self._held_ticks = 0
        self._last_good_output: np.ndarray | None = None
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

    def reference(self, time: float) -> ReferenceSample:
        """The built-in reference signal at ``time``."""
        return self._signal.sample(time)

    @abstractmethod
    def reset(self) -> None:
        """Clear integrators, filters and estimates."""

    def step(self, measurement: Measurement, reference: ReferenceSample, dt: float
             ) -> np.ndarray:
        """``update`` on a finite measurement. A non-finite one (a failed sensor, a diverged
        simulation) never reaches the law, so its integrators and estimates stay as they
        were: the last output is held for FAULT_HOLD_TICKS ticks, then the output is zero
        volts, until a finite measurement comes; counted in ``measurement_faults``."""
        bad = [] if measurement.known_finite else non_finite_fields(measurement)
        if not bad:
            self.fault, self._held_ticks = '', 0
            output = self.update(measurement, reference, dt)
            self._last_good_output = output  # (copied only when held)
            return output
        self.measurement_faults += 1
        self._held_ticks += 1
        holding = self._last_good_output is not None and \
            self._held_ticks <= self.FAULT_HOLD_TICKS
        self.fault = (f'non-finite {", ".join(bad)} in the measurement at '
                      f't={measurement.time:.6f} s: ' +
                      ('holding the last output' if holding else 'zero volts'))
        if holding:
            assert self._last_good_output is not None
            return np.array(self._last_good_output, dtype=float)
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
