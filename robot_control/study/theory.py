"""What the theory predicts for a study's cells, drawn on its pictures and used as its oracle.

For the independent-joint PID (notes 3.6) on the eq-16 model J theta'' + B theta' = u:

- the Routh bound (eq 30): 0 < k_i < k_p (B + k_d) / J;
- the sampled-loop bound the controller checks (JointPID._check_sampled): the largest k_i with
  the loop as it runs at the plant's control period (ZOH, count-difference velocity,
  forward-Euler integral) still inside the unit circle, found by bisection on the spectral
  radius of ``JointPID.sampled_loop``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class PidTheory:
    """The nominal joint model of a PID scenario and its control period."""

    model: Any  # robot_control.joint_model.ReducedJointModel
    period: float
    k_d: float = 0.0
    cutoff: float = 0.0

    def routh_bound(self, k_p: float) -> float:
        """k_p (B + k_d) / J (eq 30)."""
        from robot_control.analysis import pid_stability_bound
        return float(pid_stability_bound(self.model.inertia, self.model.damping, k_p,
                                         self.k_d))

    def radius(self, k_p: float, k_i: float) -> float:
        """Largest |z| of the sampled loop (the controller's own check)."""
        from robot_control.analysis import spectral_radius
        from robot_control.controllers.joint_pid import JointPID
        phi = JointPID.sampled_loop(self.model, k_p, self.k_d, k_i, self.period, self.cutoff)
        return float(spectral_radius(phi))

    def stable(self, k_p: float, k_i: float) -> bool:
        """The sampled loop is stable (what the controller accepts, allow_unstable off)."""
        return self.radius(k_p, k_i) < 1.0

    def sampled_bound(self, k_p: float, iterations: int = 50) -> float:
        """The k_i where the sampled loop's |z| reaches 1 (nan: unstable even at k_i = 0)."""
        if not self.stable(k_p, 0.0):
            return float('nan')
        low, high = 0.0, max(1e-12, 2.0 * self.routh_bound(k_p))
        while self.stable(k_p, high):
            high *= 2.0
        for _ in range(iterations):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if self.stable(k_p, middle) else (low, middle)
        return low


def pid_theory(scenario_path: str | Path, fixed: Mapping[str, Any] | None = None
               ) -> PidTheory | None:
    """The PID theory of a single-joint joint_pid_controller scenario (None otherwise);
    ``fixed``: controller overrides the study sets (k_d, the derivative filter)."""
    from robot_control.controllers.joint_pid import JointPID
    from robot_control.replay import robot_description
    from robot_control.scenario import load_scenario
    scenario = load_scenario(scenario_path)
    if scenario.controller_name != JointPID.NODE_NAME:
        return None
    robot = robot_description(scenario)
    if robot.n_joints != 1 or robot.spring_stiffness > 0:
        return None
    values = JointPID.PARAMETERS.resolve({**scenario.controller, **(fixed or {}),
                                          'allow_unstable': True}, 1)
    if values['gains_at'] != 'motor' or any(w > 0 for w in values['design.omega_n']):
        return None
    pid = JointPID(robot, values)
    model = pid.nominal_models(values)[0]
    return PidTheory(model, robot.control_period, float(np.ravel(values['k_d'])[0]),
                     float(values['derivative_filter_cutoff']))
