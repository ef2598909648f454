"""JointPD with Coulomb friction feed-forward: V = k_p e - k_d qd + V_f sign(e) near rest.

A lab's own law as a subclass of one of robot_control's: it keeps the base's node name
(``joint_pd_controller``), so its parameter file section, topics and recorder are the base's,
and adds one gain, ``friction_voltage``.
"""

from __future__ import annotations

import numpy as np

from robot_control.controllers import JointPD
from robot_control.params import ParamSpec, table


class FrictionCompensatedPD(JointPD):
    """PD plus V_f tanh(e / e_0): the voltage that breaks the motor's dry friction."""

    PARAMETERS = table([
        *JointPD.PARAMETERS,
        ParamSpec('friction_voltage', [0.0], 'V', 'Coulomb friction feed-forward per joint',
                  minimum=0.0, maximum=12.0, per_joint=True),
        ParamSpec('friction_band', 0.01, 'rad', 'error over which the feed-forward turns on',
                  minimum=1e-6, maximum=1.0),
    ])

    def configure(self, values) -> None:
        """Gains as arrays."""
        super().configure(values)
        self.friction_voltage = np.asarray(values['friction_voltage'])
        self.friction_band = float(values['friction_band'])

    def update(self, measurement, reference, dt):
        """The PD of the base, plus the feed-forward, saturated again."""
        voltage = super().update(measurement, reference, dt)
        error = self.last_state['error']
        voltage = self.saturate(voltage + self.friction_voltage
                                * np.tanh(error / self.friction_band))
        self.last_state = {'error': error, 'voltage': voltage}
        return voltage
