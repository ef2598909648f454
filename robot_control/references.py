"""Built-in reference signals, selected by the controller's ``reference.*`` parameters."""

from __future__ import annotations

import math

from typing import Any, Mapping

import numpy as np

from robot_control.params import ParamSpec
from robot_control.signals import ReferenceSample
from robot_control.trajectories import polynomial_eval, quintic_coefficients

REFERENCE_PARAMETERS = (
    ParamSpec('reference.type', 'step', '', 'built-in reference signal (quintic: point to '
              'point from offset to offset + amplitude in reference.duration)',
              choices=('constant', 'step', 'ramp', 'sine', 'quintic')),
    ParamSpec('reference.offset', [0.0], 'rad', 'value before the start time (per joint)',
              minimum=-100.0, maximum=100.0, per_joint=True),
    ParamSpec('reference.amplitude', [0.5], 'rad', 'step height / sine amplitude (per joint); '
              'ramp slope in rad/s', minimum=-100.0, maximum=100.0, per_joint=True),
    ParamSpec('reference.start_time', 0.0, 's', 'time at which the signal starts',
              minimum=0.0),
    ParamSpec('reference.frequency', 1.0, 'rad/s', 'sine angular frequency', minimum=0.0),
    ParamSpec('reference.duration', 1.0, 's', 'quintic: time from offset to offset + amplitude '
              '(zero velocity and acceleration at both ends)', minimum=1e-3, maximum=1e4),
)


class ReferenceSignal:
    """The configured signal with its arrays prepared once (sampled every tick)."""

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.kind = values['reference.type']
        self.offset = np.asarray(values['reference.offset'], dtype=float)
        self.amplitude = np.asarray(values['reference.amplitude'], dtype=float)
        self.start_time = float(values['reference.start_time'])
        self.frequency = float(values['reference.frequency'])
        self._zeros = np.zeros_like(self.offset)
        self._rest = ReferenceSample(self.offset, self._zeros, self._zeros)
        self._stepped = ReferenceSample(self.offset + self.amplitude, self._zeros, self._zeros)
        self.duration = float(values['reference.duration'])
        self._quintic = quintic_coefficients(self.offset, self.offset + self.amplitude,
                                             self.duration)
        # the sine's scalars, as 0-d arrays: numpy multiplies an array by one in about half
        # the time it takes for a Python float (the same product, bit for bit)
        self._sine, self._cosine = np.zeros(()), np.zeros(())
        # a zero offset adds nothing to the sine (one ufunc a tick less; 0 + x is x)
        self._sine_offset = self.offset if self.offset.any() else None

    def extremes(self) -> tuple[np.ndarray, np.ndarray]:
        """The least and the largest q_d per joint over all time (a ramp: unbounded)."""
        end = self.offset + self.amplitude
        if self.kind == 'constant':
            return self.offset, self.offset
        if self.kind == 'sine':
            swing = np.abs(self.amplitude)
            return self.offset - swing, self.offset + swing
        if self.kind == 'ramp':
            return (np.where(self.amplitude < 0, -np.inf, self.offset),
                    np.where(self.amplitude > 0, np.inf, self.offset))
        return np.minimum(self.offset, end), np.maximum(self.offset, end)

    def sample(self, time: float) -> ReferenceSample:
        """q_d, qd_d, qdd_d at ``time`` (exact derivatives); do not modify the arrays."""
        tau = time - self.start_time
        if tau < 0.0:
            return self._rest
        if self.kind == 'sine':  # the one that changes every tick: first, and inline
            # sine_reference's law, on scalars first (math is cheaper than numpy for one value)
            w, sine, cosine, amplitude = self.frequency, self._sine, self._cosine, self.amplitude
            value = math.sin(w * tau)
            sine[()], cosine[()] = value, w * math.cos(w * tau)
            offset = self._sine_offset
            position = amplitude * sine if offset is None else offset + amplitude * sine
            sine[()] = -w * w * value
            return ReferenceSample(position, amplitude * cosine, amplitude * sine)
        return self._after_start(tau)

    def _after_start(self, tau: float) -> ReferenceSample:
        kind = self.kind
        if kind == 'constant':
            return self._rest
        if kind == 'step' or (kind == 'quintic' and tau >= self.duration):
            return self._stepped
        if kind == 'quintic':
            qs, qds, qdds = polynomial_eval(self._quintic, tau)
            return ReferenceSample(qs[0], qds[0], qdds[0])
        return ReferenceSample(self.offset + self.amplitude * tau, self.amplitude,  # ramp
                               self._zeros)


def sample_reference(values: Mapping[str, Any], time: float) -> ReferenceSample:
    """One sample of the signal ``values`` configure (builds the signal each call)."""
    return ReferenceSignal(values).sample(time)
