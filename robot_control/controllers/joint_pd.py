"""Minimal per-joint PD on voltage: V = k_p (q_d - q) - k_d qd (derivative on measurement)."""

from __future__ import annotations

import numpy as np

from robot_control.controllers.base import Controller
from robot_control.params import ParamSpec, table
from robot_control.references import REFERENCE_PARAMETERS
from robot_control.signals import Measurement, ReferenceSample


class JointPD(Controller):
    """Independent-joint PD in volts per joint radian; output saturated at +-V_max."""

    NODE_NAME = 'joint_pd_controller'
    PARAMETERS = table([
        ParamSpec('kp', [20.0], 'V/rad', 'proportional gain per joint', minimum=0.0,
                  maximum=1e5, per_joint=True),
        ParamSpec('kd', [0.0], 'V.s/rad', 'derivative gain per joint (on measured velocity)',
                  minimum=0.0, maximum=1e4, per_joint=True),
        *REFERENCE_PARAMETERS,
    ])

    def configure(self, values) -> None:
        """Gains as arrays."""
        self.kp = np.asarray(values['kp'])
        self.kd = np.asarray(values['kd'])

    def reset_state(self) -> None:
        """Stateless."""

    def update(self, measurement: Measurement, reference: ReferenceSample, dt: float
               ) -> np.ndarray:
        """One tick of the law."""
        position, velocity = self.joint_positions(measurement)
        error = reference.position - position
        voltage = self.saturate(self.kp * error - self.kd * velocity)
        self.last_state = {'error': error, 'voltage': voltage}
        return voltage
