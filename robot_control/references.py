"""Built-in reference signals, selected by the controller's ``reference.*`` parameters."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from robot_control.params import ParamSpec
from robot_control.signals import ReferenceSample

REFERENCE_PARAMETERS = (
    ParamSpec('reference.type', 'step', '', 'built-in reference signal',
              choices=('constant', 'step', 'ramp', 'sine')),
    ParamSpec('reference.offset', [0.0], 'rad', 'value before the start time (per joint)',
              minimum=-100.0, maximum=100.0, per_joint=True),
    ParamSpec('reference.amplitude', [0.5], 'rad', 'step height / sine amplitude (per joint); '
              'ramp slope in rad/s', minimum=-100.0, maximum=100.0, per_joint=True),
    ParamSpec('reference.start_time', 0.0, 's', 'time at which the signal starts',
              minimum=0.0),
    ParamSpec('reference.frequency', 1.0, 'rad/s', 'sine angular frequency', minimum=0.0),
)


def sample_reference(values: Mapping[str, Any], time: float) -> ReferenceSample:
    """q_d, qd_d, qdd_d of the configured signal at ``time`` (exact derivatives)."""
    offset = np.asarray(values['reference.offset'], dtype=float)
    amplitude = np.asarray(values['reference.amplitude'], dtype=float)
    kind = values['reference.type']
    tau = time - values['reference.start_time']
    zeros = np.zeros_like(offset)
    if kind == 'constant' or tau < 0.0:
        return ReferenceSample(offset.copy(), zeros, zeros.copy())
    if kind == 'step':
        return ReferenceSample(offset + amplitude, zeros, zeros.copy())
    if kind == 'ramp':
        return ReferenceSample(offset + amplitude * tau, amplitude.copy(), zeros)
    omega = values['reference.frequency']
    return ReferenceSample(offset + amplitude * np.sin(omega * tau),
                           amplitude * omega * np.cos(omega * tau),
                           -amplitude * omega**2 * np.sin(omega * tau))
