"""What the theory predicts for a study's cells, drawn on its pictures and used as its oracle.

For the independent-joint PID (notes 3.6) on the eq-16 model J theta'' + B theta' = u:

- the Routh bound (eq 30): 0 < k_i < k_p (B + k_d) / J;
- the sampled-loop bound the controller checks (JointPID._check_sampled): the largest k_i with
  the loop as it runs at the plant's control period (ZOH, count-difference velocity,
  forward-Euler integral) still inside the unit circle, found by bisection on the spectral
  radius of ``JointPID.sampled_loop``.

For the robust laws of chapter 5 (``ultimate_bound``): the radius of the ball the error
e = (q~, q~') ends in, as the controller computes it -- robust inverse dynamics with the
boundary layer (eq 73; ``analysis.multivariable.ultimate_bound`` with rho(0) of eq 71, §5.5.1)
and robust passivity (eq 90; ``controllers.passivity.ultimate_bound``, §5.7.1). |q~| <= |e|,
so it bounds every joint's error once the transient is over -- as long as the model's error
stays inside what rho (gamma) assumes.

For impedance control against a wall or a table (``contact_force``): K_d and k_e in series,
F = K_d k_e / (K_d + k_e) p for the commanded penetration p (``analysis.network
.contact_force``), as ``robot-control analyze`` reports it.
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


def _scenario(path: str | Path, sim: Mapping[str, Any] | None,
              controller: Mapping[str, Any] | None) -> Any:
    from robot_control.runner import run_parameters
    from robot_control.scenario import load_scenario
    return run_parameters(load_scenario(path), sim=sim, controller=controller)


def ultimate_bound(scenario_path: str | Path, sim: Mapping[str, Any] | None = None,
                   controller: Mapping[str, Any] | None = None) -> tuple[float, str] | None:
    """(radius of |e|, which law and equation) the robust law of the scenario, with these
    overrides, predicts its error ends within; None for another law, the discontinuous law
    (no layer: radius 0) or gains the controller refuses."""
    from robot_control.analysis import multivariable
    from robot_control.controllers import CONTROLLERS
    from robot_control.controllers.multivariable import RobustInverseDynamics
    from robot_control.controllers.passivity import PassivityController
    from robot_control.errors import ConfigError, GainError
    from robot_control.replay import robot_description
    scenario = _scenario(scenario_path, sim, controller)
    law = CONTROLLERS[scenario.controller_name]
    if law not in (RobustInverseDynamics, PassivityController):
        return None
    try:
        built = law(robot_description(scenario), scenario.controller)
    except (ConfigError, GainError):
        return None
    values = built.values
    if isinstance(built, RobustInverseDynamics):
        if values['law'] != 'continuous':
            return None
        rho = multivariable.robust_bound(values['alpha'], values['gamma'], 0.0)
        radius = multivariable.ultimate_bound(built.P, built.Q, rho, values['epsilon'])[1]
        return radius, 'robust eq 73 (§5.5.1)'
    if not built.robust or built.ultimate_bound is None:
        return None
    return built.ultimate_bound.radius, 'robust passivity eq 90 (§5.7.1)'


def contact_force(scenario_path: str | Path, sim: Mapping[str, Any] | None = None,
                  controller: Mapping[str, Any] | None = None) -> float | None:
    """The steady contact force (N) of an impedance (or admittance) law whose pose target lies
    beyond a wall or a table: the springs in series; None for any other scenario."""
    from robot_control.analysis import network
    from robot_control.controllers.impedance import ImpedanceController
    from robot_control.replay import robot_description
    from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
    scenario = _scenario(scenario_path, sim, controller)
    if scenario.controller_name != ImpedanceController.NODE_NAME:
        return None
    plant = SIM_BRIDGE_PARAMETERS.resolve(dict(scenario.sim))
    values = ImpedanceController.PARAMETERS.resolve(
        dict(scenario.controller), robot_description(scenario).n_joints)
    if values['mode'] not in ('impedance', 'admittance') or values['target.type'] != 'pose':
        return None
    target = [float(v) for v in values['target.position']]
    stiffness = [float(v) for v in values['impedance.stiffness']]
    if plant['wall.enabled']:  # the plane x = position, the environment beyond it (+x)
        return network.contact_force(stiffness[0], plant['wall.stiffness'],
                                     target[0] - plant['wall.position'])
    if plant['table.enabled']:  # the plane z = height, the table below it
        return network.contact_force(stiffness[2], plant['table.stiffness'],
                                     plant['table.height'] - target[2])
    return None
