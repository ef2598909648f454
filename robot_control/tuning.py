"""``robot-control analyze``: what the theory says about a scenario's gains, before running.

For the joint PID: the nominal eq-16 model from the MJCF, the closed-loop poles, omega_n and
zeta of the dominant pair, the Routh bound on k_i (eq 30), the largest k_i the 1 kHz sampled
loop tolerates, and the steady-state errors of the final value theorem. With a target
(omega_n, zeta) it also proposes PD and PID gains (design_pd / design_pid).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robot_control import analysis
from robot_control.analysis import multivariable
from robot_control.analysis import network
from robot_control.controllers import (CONTROLLERS, AdaptiveController, GravityPD,
                                       ImpedanceController, InverseDynamics, JointPID,
                                       PassivityController, RobustInverseDynamics,
                                       StateFeedbackController)
from robot_control.controllers.multivariable import ModelBasedController
from robot_control.errors import GainError
from robot_control.replay import robot_description
from robot_control.scenario import Scenario


def largest_sampled_k_i(controller: JointPID, joint: int, values: dict[str, Any]) -> float:
    """The largest k_i (by bisection) whose sampled loop is stable, other gains as set."""
    model = controller.nominal_models(values)[joint]
    gains = controller.gains(values)
    k_p, k_d = gains[0][joint], gains[1][joint]
    high = analysis.pid_stability_bound(model.inertia, model.damping, k_p, k_d)
    low = 0.0
    for _ in range(60):
        middle = 0.5 * (low + high)
        phi = JointPID.sampled_loop(model, k_p, k_d, middle, controller.robot.control_period,
                                    values['derivative_filter_cutoff'])
        low, high = (middle, high) if analysis.spectral_radius(phi) < 1.0 else (low, middle)
    return low


def _pid_report(controller: JointPID, omega_n: float | None, zeta: float | None
                ) -> list[str]:
    values = dict(controller.values)
    lines = []
    gains = controller.gains(values)
    for j, model in enumerate(controller.nominal_models(values)):
        k_p, k_d, k_i = gains[0][j], gains[1][j], gains[2][j]
        J, B = model.inertia, model.damping
        poles = analysis.closed_loop_poles(analysis.pid_char(J, B, k_p, k_d, k_i) if k_i > 0
                                           else analysis.pd_char(J, B, k_p, k_d))
        pair = poles[np.argmax(np.abs(poles.imag))] if np.any(poles.imag) else None
        lines.append(f'{controller.robot.joint_names[j]}: J={J:.6g} kg.m^2, B={B:.6g} N.m.s/rad '
                     f'(motor shaft), K_m/R={model.torque_per_volt:.6g} N.m/V, '
                     f'r={model.gear_ratio:g}')
        r2 = model.gear_ratio**2
        source = (f'designed for omega_n={values["design.omega_n"][j]:g}, '
                  f'zeta={values["design.zeta"][j]:g}' if values['design.omega_n'][j] > 0
                  else f'given at the {values["gains_at"]}')
        lines.append(f'  gains ({source}) at the motor shaft k_p={k_p:.6g}, k_d={k_d:.6g}, '
                     f'k_i={k_i:.6g}; at the joint (x r^2) {r2 * k_p:.6g} N.m/rad, '
                     f'{r2 * k_d:.6g} N.m.s/rad, {r2 * k_i:.6g} N.m/(rad.s); poles '
                     + ', '.join(f'{p:.4g}' for p in poles))
        if pair is not None:
            w, z = analysis.second_order_from_poles([pair, pair.conjugate()])
            lines.append(f'  dominant pair: omega_n={w:.4g} rad/s, zeta={z:.3g}')
        bound = analysis.pid_stability_bound(J, B, k_p, k_d)
        sampled = largest_sampled_k_i(controller, j, values)
        lines.append(f'  k_i bounds: Routh k_p(B+k_d)/J={bound:.6g} (eq 30); sampled every '
                     f'{controller.robot.control_period:g} s: k_i < {sampled:.6g}')
        lines.append(f'  steady state: load D -> e_ss=+D/k_p (k_i=0) = {1 / k_p:.6g} rad per '
                     f'N.m; ramp Omega -> e_ss=(B+k_d)Omega/k_p = {(B + k_d) / k_p:.6g} s x Omega'
                     f' (k_i=0, derivative on measurement); with k_i>0 both vanish')
        if omega_n and zeta:
            pd = analysis.design_pd(J, B, omega_n, zeta)
            pid = analysis.design_pid(J, B, omega_n, zeta)
            lines.append(f'  design for omega_n={omega_n:g}, zeta={zeta:g}: PD k_p={pd[0]:.6g}, '
                         f'k_d={pd[1]:.6g}; PID k_p={pid[0]:.6g}, k_d={pid[1]:.6g}, '
                         f'k_i={pid[2]:.6g}'
                         + (' (k_d < 0: the motor alone is more damped than asked)'
                            if min(pd[1], pid[1]) < 0 else ''))
    return lines


def _equilibria_report(controller: JointPID) -> list[str]:
    """§1-2 on the closed loop of a single rigid joint: J theta'' + B theta' = u - d(theta)
    (eq 16 with the gravity torque d = g(theta/r)/r from Pinocchio) under the PID as it runs,
    state (theta, theta', I); its equilibria (scipy) and their stability by the linearisation
    (dynamical.classify, the semisimple rule of errata 3)."""
    from robot_control.analysis import dynamical
    from robot_control.dynamics import RigidBodyDynamics
    robot = controller.robot
    if robot.n_joints != 1 or robot.spring_stiffness > 0:
        return []
    values = controller.values
    model = controller.nominal_models(values)[0]
    k_p, k_d, k_i = (float(g[0]) for g in controller.gains(values))
    r, J, B = model.gear_ratio, model.inertia, model.damping
    gravity = RigidBodyDynamics(robot)
    theta_d = r * float(controller.reference(1e9).position[0])

    def load(theta: float) -> float:
        return float(gravity.gravity(np.array([theta / r]))[0]) / r

    def field(x: np.ndarray) -> np.ndarray:
        theta, omega, integral = x
        u = k_p * (theta_d - theta) + integral - k_d * omega
        return np.array([omega, (u - B * omega - load(theta)) / J,
                         k_i * (theta_d - theta)])
    if k_i == 0.0:
        def reduced(x: np.ndarray) -> np.ndarray:
            return field(np.array([x[0], x[1], 0.0]))[:2]
        system, seeds = reduced, [np.array([r * q, 0.0]) for q in np.linspace(-np.pi, np.pi, 9)]
    else:
        system = field
        seeds = [np.array([r * q, 0.0, load(r * q)]) for q in np.linspace(-np.pi, np.pi, 9)]
    found = dynamical.find_equilibria(system, seeds)
    lines = [f'  closed-loop equilibria (§1-2; q_d = {theta_d / r:.6g} rad, '
             + ('gravity on' if any(robot.gravity) else 'no gravity') + '):']
    for point in found:
        q = point.x[0] / r
        lines.append(f'    q = {q:.6g} rad, q_d - q = {theta_d / r - q:.4g}'
                     f' rad: {point.stability.verdict} (eigenvalues '
                     + ', '.join(f'{z:.4g}' for z in point.stability.eigenvalues) + ')')
    return lines


def _state_feedback_report(controller: StateFeedbackController, dt: float) -> list[str]:
    controller.design(dt)
    flex = controller.flex
    resonance = analysis.flexible_joint_frequency(flex.load_inertia, flex.motor_inertia,
                                                  flex.stiffness)
    lines = [f'flexible joint (link side): J_l={flex.load_inertia:.6g}, '
             f'B_l={flex.load_damping:.6g}, J_m r^2={flex.motor_inertia:.6g}, '
             f"B_m'={flex.motor_damping:.6g}, k={flex.stiffness:g}; resonance "
             f'{resonance:.5g} rad/s']
    lines.append('  open-loop poles: ' + ', '.join(f'{p:.4g}'
                                                   for p in np.linalg.eigvals(controller.A)))
    lines.append('  k (discrete, ZOH at %g s): ' % dt
                 + ', '.join(f'{k:.6g}' for k in controller.law.K.ravel())
                 + f'; N={float(np.squeeze(controller.law.N)):.6g}')
    if controller.observer is not None:
        lines.append('  observer l_d: ' + ', '.join(f'{v:.6g}'
                                                    for v in controller.observer.L_d.ravel()))
    return lines


def _model_based_report(controller: ModelBasedController) -> list[str]:
    """Chapter 5: the error dynamics' poles (continuous and as sampled), the robust radius."""
    robot = controller.robot
    dt = robot.control_period
    lines = ['  model: Pinocchio from the MJCF; B of eq 55 = diag('
             + ', '.join(f'{b:.4g}' for b in np.diag(controller.damping)) + ') N.m.s/rad']
    if isinstance(controller, PassivityController):
        return lines + controller.analysis()
    if isinstance(controller, AdaptiveController):
        return lines + _adaptive_report(controller)
    if isinstance(controller, GravityPD):
        lines.append("  PD (§5.1-5.2): u = -K_P q~ - K_D q'"
                     + (' + g(q)' if controller.values['gravity_compensation'] else ''))
        if not controller.values['gravity_compensation']:
            q_d = controller.reference(1e9).position
            q_ss = multivariable.gravity_offset_equilibrium(controller.dynamics.gravity,
                                                            np.diag(controller.kp), q_d)
            lines.append('  predicted set point error q_d - q_ss (K_P (q_d - q_ss) = g(q_ss)): '
                         + ', '.join(f'{e:.5g}' for e in q_d - q_ss) + ' rad')
        return lines
    task = getattr(controller, 'task', None)
    axes = [(name, kp, kd) for name, kp, kd in zip(robot.joint_names, controller.kp,
                                                    controller.kd)] if task is None else \
        [('task position', controller.values['task.kp_position'],
          controller.values['task.kd_position'])]
    for name, kp, kd in axes:
        poles = np.roots([1.0, kd, kp])
        radius = multivariable.sampled_double_integrator_radius(kp, kd, dt)
        lines.append(f"  {name}: error dynamics e'' + {kd:g} e' + {kp:g} e = 0, poles "
                     + ', '.join(f'{p:.4g}' for p in poles)
                     + f'; sampled every {dt:g} s: largest |z| = {radius:.4f}')
    if isinstance(controller, RobustInverseDynamics):
        v = controller.values
        rho = multivariable.robust_bound(v['alpha'], v['gamma'], 0.0)
        if v['law'] == 'continuous':
            delta, radius = multivariable.ultimate_bound(controller.P, controller.Q, rho,
                                                         v['epsilon'])
            lines.append(f'  robust (continuous, eq 73): rho(0) = {rho:.4g}, eps = '
                         f'{v["epsilon"]:g}; delta = {delta:.4g}, predicted ultimate radius of '
                         f'|e| = {radius:.4g} (§5.5.1)')
        else:
            lines.append(f"  robust (discontinuous, eq 69): rho(0) = {rho:.4g}; V' <= -e^T Q e "
                         'while |eta| <= rho: e -> 0, no ultimate ball (sampled, delta_a '
                         'chatters at the control period)')
    return lines


def _adaptive_report(controller: AdaptiveController) -> list[str]:
    """§5.6-5.7.2: what is estimated, from where, and the nominal error dynamics."""
    v, dt = controller.values, controller.robot.control_period
    lines = [f'  adaptive ({v["law"]}, eq {"95" if v["law"] == "passivity" else "82"}): '
             'estimates ' + ', '.join(f'{n} (model {t:.4g})' for n, t in zip(
                 controller.estimated_names, controller.theta_model))
             + f'; Gamma^-1 = diag({", ".join(f"{g:g}" for g in controller.gamma)})']
    kp, kd = controller._equivalent_pd(v) if v['law'] == 'passivity' else \
        (controller.kp, controller.kd)
    for name, p, d in zip(controller.robot.joint_names, kp, kd):
        lines.append(f"  {name}: nominal error dynamics e'' + {d:.4g} e' + {p:.4g} e = 0, "
                     'poles ' + ', '.join(f'{z:.4g}' for z in np.roots([1.0, d, p]))
                     + '; sampled every '
                     f'{dt:g} s: largest |z| = '
                     f'{multivariable.sampled_double_integrator_radius(p, d, dt):.4f}')
    lines.append('  ' + controller.regressor.describe_identifiable().replace('\n', '\n  '))
    return lines


def _environments(sim: dict[str, Any]) -> list[tuple[str, int, Any, dict[str, float]]]:
    """(name, world axis, Z_e, data) of each environment the scenario switches on."""
    found = []
    if sim['wall.enabled']:
        found.append(('wall', 0, network.Impedance.spring(sim['wall.stiffness'])
                      + network.Impedance.damper(sim['wall.damping']),
                      {'at': sim['wall.position'], 'k': sim['wall.stiffness']}))
    if sim['table.enabled']:
        found.append(('table', 2, network.Impedance.spring(sim['table.stiffness'])
                      + network.Impedance.damper(sim['table.damping']),
                      {'at': sim['table.height'], 'k': sim['table.stiffness']}))
    if sim['rail.enabled']:
        rail = network.Impedance.mass(sim['rail.mass'])
        if sim['rail.damping'] > 0:
            rail = rail + network.Impedance.damper(sim['rail.damping'])
        found.append(('rail mass', 0, rail, {'at': sim['rail.position']}))
    return found


def _force_report(controller: ImpedanceController, scenario: Scenario) -> list[str]:
    """§6-7: the target impedance per axis, each environment's class and the rule's choice,
    and the steady force or position the theory predicts."""
    from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
    v, dt = controller.values, controller.robot.control_period
    sim = SIM_BRIDGE_PARAMETERS.resolve(dict(scenario.sim))
    mode, rows = v['mode'], controller.rows
    force_modes = ('hybrid_impedance', 'hybrid_force_position')
    lines = [f'  {mode} (§7): M_d, B_d, K_d per axis of the compliance frame; ' + (
        'the wrench drives the reference a stiff task-space loop tracks (no force feedback)'
        if mode == 'admittance' else
        "with the wrench fed back (eq 104) the tool obeys X'' = a_X (eq 109)")]
    for j, label in enumerate(('x', 'y', 'z', 'rx', 'ry', 'rz')[:rows]):
        m, b, k = controller.mass[j], controller.damping_d[j], controller.stiffness[j]
        force_axis = mode in force_modes and controller.free[j] == 0.0
        if force_axis:
            what = (f'force F_d = {controller.force_target[j]:g} behind Z_r = {m:g}s + {b:g}'
                    + (f' + K_I = {controller.integral_gain[j]:g}/s on the error'
                       if mode == 'hybrid_force_position' else ''))
        elif mode == 'hybrid_force_position':
            what = (f"position: e'' + {v['task.kd_position']:g} e' + "
                    f"{v['task.kp_position']:g} e = 0 (the force there is cancelled)")
        else:
            poles = np.roots([m, b, k])
            what = (f'Z_r = {m:g}s + {b:g} + {k:g}/s, poles '
                    + ', '.join(f'{p:.4g}' for p in poles))
        lines.append(f'  {label}: {what}')
    q0 = np.asarray(sim['initial_position'] or np.zeros(controller.robot.n_joints), float)
    start = controller.dynamics.frame_pose(q0)[0]
    target = np.asarray(v['target.position'], float) if v['target.type'] == 'pose' else start
    for name, axis, Z_e, data in _environments(sim):
        lines.append(f'  {name} along {"xyz"[axis]}: {network.describe_environment(Z_e)}')
        j = axis
        force_axis = mode in force_modes and controller.free[j] == 0.0
        kind = Z_e.classify()
        if force_axis and kind == 'capacitive':
            robot = network.Impedance.mass(controller.mass[j]) + network.Impedance.damper(
                controller.damping_d[j])
            force = (controller.force_target[j] if mode == 'hybrid_force_position' else
                     network.steady_port_force(Z_e, robot, controller.force_target[j]))
            lines.append(f'    predicted steady force {force:.4g} N (F_d = '
                         f'{controller.force_target[j]:g})')
        elif not force_axis and mode in ('impedance', 'admittance', 'hybrid_impedance') \
                and kind == 'capacitive':
            sign = 1.0 if name == 'wall' else -1.0  # the wall faces -x, the table +z
            penetration = sign * (target[j] - data['at'])
            force = network.contact_force(controller.stiffness[j], data['k'], penetration)
            lines.append(f'    springs in series: commanded penetration {penetration:.4g} m -> '
                         f'steady force {force:.4g} N')
        elif kind == 'capacitive':
            lines.append('    a capacitive environment under a capacitive (or position) law: '
                         'the force is not regulated (the rule asks for force control here)')
        elif kind == 'inertial' and not force_axis:
            lines.append('    V/V_s = Z_r/(Z_e + Z_r) -> 1: the tool keeps to the commanded '
                         'motion')
    push = np.asarray(sim['push.force'], float)
    if push.any() and mode == 'impedance':
        lasting = sim['push.duration'] >= 10.0 * max(
            controller.damping_d[:3].max() / max(controller.stiffness[:3].min(), 1e-12), dt)
        if lasting and controller.stiffness[:3].min() > 0:
            shift = network.impedance_steady_state(
                np.diag(controller.mass[:3]), np.diag(controller.damping_d[:3]),
                np.diag(controller.stiffness[:3]), -push)
            lines.append('  a lasting push ' + ', '.join(f'{f:g}' for f in push)
                         + ' N on the tool (F_e = -push): x_ss - x_d = '
                         + ', '.join(f'{x + 0.0:.4g}' for x in np.atleast_1d(shift))
                         + ' m (eq 110, errata 24)')
    return lines


def _sampling_delay_report(controller: ModelBasedController, scenario: Scenario
                           ) -> list[str]:
    """The laws that cancel B (eq 55) with q' + h a_q: the extra inertia the measured q' (a
    period behind the hold interval) would have left, at the start pose -- h M^-1 B per
    joint, or h J M^-1 B J+ along the task axes (the tool's M_d x (1 + that)) -- which the
    compensation removes to first order in h; what remains grows with h^2 and the jerk."""
    robot = controller.robot
    h = robot.control_period
    q0 = np.asarray(scenario.sim.get('initial_position') or np.zeros(robot.n_joints), float)
    dynamics = controller.dynamics
    extra = h * np.linalg.solve(dynamics.mass_matrix(q0), controller.damping)
    task = getattr(controller, 'task', None)
    if task is None and not isinstance(controller, ImpedanceController):
        names, shares = robot.joint_names, np.diag(extra)
    else:
        rows = 3
        jacobian = dynamics.frame_jacobian(q0)[:rows]
        shares = np.diag(jacobian @ extra @ np.linalg.pinv(jacobian))
        names = ('x', 'y', 'z')
    listed = ', '.join(f'{n} +{100 * v:.3g} %' for n, v in zip(names, shares) if v > 1e-9)
    return [f"  sampling delay: B cancelled with q' + h a_q (h = {h:g} s); with the measured "
            f"q' the inertia shown would be heavier by {listed or 'nothing'} at the start "
            'pose; the compensation removes this to first order in h (what remains grows with '
            'h^2 and the jerk)']


def analyze(scenario: Scenario, omega_n: float | None = None, zeta: float | None = None
            ) -> list[str]:
    """Lines of text describing the scenario's controller against its nominal model."""
    robot = robot_description(scenario)
    name = scenario.controller_name
    try:
        controller = CONTROLLERS[name](robot, scenario.controller)
    except GainError as error:
        return [f'{name}: the gains are refused: {error}']
    lines = [f'{name} on {robot.name}']
    if isinstance(controller, JointPID):
        lines += _pid_report(controller, omega_n, zeta)
        lines += _equilibria_report(controller)
    elif isinstance(controller, StateFeedbackController):
        from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
        dt = SIM_BRIDGE_PARAMETERS.resolve(dict(scenario.sim))['control_period']
        lines += _state_feedback_report(controller, dt)
    elif isinstance(controller, ImpedanceController):
        lines += _force_report(controller, scenario)
        lines += _sampling_delay_report(controller, scenario)
    elif isinstance(controller, ModelBasedController):
        lines += _model_based_report(controller)
        if isinstance(controller, (InverseDynamics, RobustInverseDynamics)):
            lines += _sampling_delay_report(controller, scenario)
    else:
        lines.append('  (no analysis for this controller: V = k_p (q_d - q) - k_d qd in volts)')
    return lines
