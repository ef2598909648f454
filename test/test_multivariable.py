"""Multivariable control I (notes §5.1-5.5, CHECKLIST §5): the project's controllers on the
rigid model (to solver tolerance) and on the full motor plant (within stated tolerances).

Issue 26 item 6 (checks that could not fail, made to fail when the claim breaks); each test
was run against a perturbed project (a gain, rho, eps or sign changed) and failed:

=====================================  ==========================================================
case                                   test (module)
=====================================  ==========================================================
robust radius (was 0.02 vs 9.49)       test_continuous_robust_error_is_the_boundary_layers_...
discontinuous law reported eps's ball  test_robust_laws_against_a_30_percent_payload_error
delta of §5.5.1 (factor 2)             test_robust_ultimate_bound_is_the_sup_of_what_the_...
V' <= -e^T Q e, robust law             test_robust_lyapunov_derivative_along_a_run_is_at_...
M~ = M_hat - M, E (errata 14)          test_uncertainty_eta_has_the_sign_of_errata_14
M_hat = 2/(M_up + M_low) I (eq 72)     test_constant_inertia_estimate_gives_norm_e_below_...
task error's linear ODE (§5.4)         test_task_space_error_follows_its_linear_ode_where_...
singularity warning (§5.4)             test_task_space_circle_and_the_pass_near_the_elbow_...
robust passivity (was 0.031 vs 39.1)   test_robust_passivity_error_is_the_boundary_layers_...
                                       (test_passivity)
factor 4 of errata 19                  test_robust_passivity_leaves_at_most_eps_rho_over_4_...
                                       (test_passivity)
adaptive pendulum bound                test_checklist_pendulum_passivity_adaptive_bound_and_...
                                       (test_adaptive, commit 4ba62aa)
apparent mass, reciprocal basis,       test_apparent_mass_example_2_by_simulation, test_
admissible twists (§6-7)               reciprocal_basis_eq_97_..., test_admissible_twists_...
                                       (test_network)
separation principle (§4)              test_separation_principle (test_analysis)
B of eq 55 from the MJCF               test_b_of_eq_55_is_the_formula_of_the_mjcfs_motor_...
                                       (test_dynamics)
P-control poles (§3.4), omega_n and    test_p_control_poles_measured_on_the_plant_..., test_pd_
zeta on JointPID's loop (§3.5)         design_omega_n_and_zeta_measured_...
                                       (test_independent_joint)
potential field, PRM, RRT (§4)         test_potential_field_repulsive_term_..., test_potential_
                                       field_walks_..., test_prm_joins_each_sample_to_its_k_
                                       nearest, test_rrt_edges_are_at_most_the_step_eta
                                       (test_planning)
=====================================  ==========================================================
"""

import numpy as np
import pytest
import scipy.signal
from scipy.integrate import solve_ivp

from robot_control.analysis import multivariable as theory
from robot_control.controllers import GravityPD, InverseDynamics, RobustInverseDynamics
from robot_control.dynamics import RigidBodyDynamics
from robot_control.errors import GainError
from robot_control.runner import build, run, run_parameters
from robot_control.scenario import load_scenario
from robot_control.signals import Measurement
from robot_control.tuning import analyze

from conftest import CONFIG


def _measurement(robot, t, q, qd):
    n = robot.n_joints
    return Measurement(t, robot.measured_names, np.asarray(q, float), np.asarray(qd, float),
                       np.zeros(n), np.zeros(n), np.zeros(n), None)


def _rigid_closed_loop(controller, t_end, q0, points=400, plant=None, rtol=1e-11, qd0=None):
    """Eq 55 on the controller's own (exact) model, M q'' + C q' + B q' + g = u, closed by
    ``controller.update`` evaluated continuously; u = V r K_m / R (no saturation reached).
    ``plant``: another RigidBodyDynamics as the arm (the model then is wrong)."""
    dynamics, robot = plant or controller.dynamics, controller.robot
    n = robot.n_joints

    def rhs(t, x):
        q, qd = x[:n], x[n:]
        # (a law evaluated in continuous time holds its output for no time: dt = 0)
        volts = controller.update(_measurement(robot, t, q, qd), controller.reference(t), 0.0)
        assert not controller.last_state['saturated'].any()
        u = volts * controller.input_per_volt
        qdd = np.linalg.solve(dynamics.mass_matrix(q),
                              u - dynamics.inverse_dynamics(q, qd, np.zeros(n))
                              - dynamics.damping @ qd)
        return np.concatenate([qd, qdd])
    times = np.linspace(0.0, t_end, points)
    start = np.concatenate([q0, np.zeros(n) if qd0 is None else qd0])
    solution = solve_ivp(rhs, (0.0, t_end), start, t_eval=times, rtol=rtol, atol=1e-12,
                         method='DOP853')
    return times, solution.y[:n].T, solution.y[n:].T


def _scenario(name, sim=None, controller=None):
    return run_parameters(load_scenario(CONFIG / f'{name}.yaml'), sim=sim, controller=controller)


def test_pd_without_gravity_lyapunov_function_decreases_as_eq_57_says():
    """§5.1: V = 1/2 q'^T M q' + 1/2 q~^T K_P q~ (eq 56) never grows; V' = -q'^T (K_D + B) q'."""
    scenario = _scenario('two_link_gravity_pd', sim={'gravity': False},
                         controller={'gravity_compensation': False,
                                     'reference.type': 'constant'})
    _, controller = build(scenario)
    K_P, K_D = np.diag(controller.kp), np.diag(controller.kd)
    times, q, qd = _rigid_closed_loop(controller, 1.0, np.array([0.2, -0.15]), points=20001)
    M = [controller.dynamics.mass_matrix(x) for x in q]
    V = np.array([0.5 * v @ m @ v + 0.5 * x @ K_P @ x for x, v, m in zip(q, qd, M)])
    assert np.all(np.diff(V) <= 1e-12 * V[0])
    V_dot = np.gradient(V, times, edge_order=2)
    predicted = -np.einsum('ti,ij,tj->t', qd, K_D + controller.damping, qd)
    assert V_dot[2:-2] == pytest.approx(predicted[2:-2], rel=2e-3, abs=1e-4 * abs(predicted).max())
    assert np.abs(q[-1]).max() < 0.05 * 0.2  # LaSalle: q -> q_d = 0 (the slow mode: ~4/s)


def test_pd_without_compensation_settles_where_kp_error_equals_gravity_on_the_plant():
    """§5.2 on the MuJoCo plant: K_P (q_d - q_ss) = g(q_ss) within 2 %; with g(q): q -> q_d."""
    offset = _scenario('two_link_gravity_pd', controller={'gravity_compensation': False})
    plant, controller = build(offset)
    log = run(offset, 4.0)
    q_d = np.array(offset.controller['reference.amplitude'])
    q_ss = theory.gravity_offset_equilibrium(controller.dynamics.gravity, np.diag(controller.kp),
                                             q_d)
    measured = log.position[-1]
    assert np.abs(q_d - q_ss).min() > 0.01  # a real offset, not noise
    assert q_d - measured == pytest.approx(q_d - q_ss, rel=0.02)
    compensated = run(_scenario('two_link_gravity_pd'), 4.0)
    count = 2 * np.pi / (4096 * 100)  # one encoder count at the joint
    assert np.abs(compensated.position[-1] - q_d).max() <= 2 * count


def test_computed_torque_error_follows_the_critically_damped_solution():
    """§5.3, K_P = w^2, K_D = 2w: e(t) = (e0 + (e0' + w e0) t) exp(-w t) on the rigid model to
    solver tolerance; on the full motor plant within 1.5 % of e0 (the 1 ms zero-order hold,
    the encoder's count-difference velocity -- compensated where B is cancelled -- and the
    unmodelled inductance: test below)."""
    omega = 20.0
    hold = {'reference.type': 'constant', 'reference.offset': [0.2, -0.3]}
    scenario = _scenario('two_link_computed_torque', controller=hold)
    _, controller = build(scenario)
    q0 = np.array([0.5, 0.1])
    times, q, _ = _rigid_closed_loop(controller, 0.6, q0)
    e0 = q0 - np.array(hold['reference.offset'])
    expected = np.stack([theory.computed_torque_error(e, 0.0, omega, times) for e in e0], 1)
    assert np.abs(q - hold['reference.offset'] - expected).max() < 1e-8
    plant_run = run(run_parameters(scenario, sim={'initial_position': q0.tolist()}), 0.6)
    t = np.asarray(plant_run.time)
    expected = np.stack([theory.computed_torque_error(e, 0.0, omega, t) for e in e0], 1)
    deviation = np.abs(np.asarray(plant_run.position) - hold['reference.offset'] - expected)
    assert deviation.max() < 0.015 * np.abs(e0).max()


def test_the_neglected_inductance_costs_little_on_the_computed_torque_run():
    """The motor inversion neglects L: measured against the same plant with L/R cut 1000 times
    (MuJoCo's dcmotor keeps the current as a state, so L cannot be exactly 0)."""
    scenario = _scenario('two_link_computed_torque')

    def tiny_inductance(spec):
        for actuator in spec.actuators:
            actuator.dynprm[0] *= 1e-3
    with_l = run(scenario, 1.3)
    without_l = run(scenario, 1.3, edit=tiny_inductance)
    error_l = np.abs(np.asarray(with_l.position) - np.asarray(with_l.desired)).max(axis=0)
    error_0 = np.abs(np.asarray(without_l.position) - np.asarray(without_l.desired)).max(axis=0)
    print('max tracking error with L, without L [rad]:', error_l, error_0)
    assert error_l.max() < 0.005
    assert np.abs(error_l - error_0).max() < 0.25 * error_l.max()  # L costs little


def test_continuous_robust_1dof_example_of_the_checklist():
    """§5.5.1: m = 1, K0 = K1 = 4, Q = I, rho = 2, eps = 0.05, eta = d = 2 sin(7t + 1):
    delta = 0.224, radius 0.637, and the error stays near 0.170 for t > 20."""
    A = theory.error_dynamics(np.array([[4.0]]), np.array([[4.0]]))
    Q = np.eye(2)
    P = theory.lyapunov_matrix(A, Q)
    delta, radius = theory.ultimate_bound(P, Q, 2.0, 0.05)
    assert delta == pytest.approx(0.224, abs=5e-4) and radius == pytest.approx(0.637, abs=1e-3)

    def rhs(t, e):
        w = P[:, 1] @ e  # B^T P e with B = [0; 1]
        delta_a = theory.robust_correction(np.array([w]), 2.0, 0.05)[0]
        return [e[1], -4.0 * e[0] - 4.0 * e[1] + delta_a + 2.0 * np.sin(7.0 * t + 1.0)]
    t = np.linspace(20.0, 30.0, 5001)
    solution = solve_ivp(rhs, (0.0, 30.0), [1.0, 0.0], t_eval=t, rtol=1e-9, atol=1e-11,
                         max_step=0.01)
    observed = np.linalg.norm(solution.y, axis=0).max()
    assert observed == pytest.approx(0.170, abs=0.01) and observed < radius


def _payload_run(name, controller=None, seconds=4.0):
    states = []
    scenario = _scenario(name, controller=controller)
    log = run(scenario, seconds, on_tick=lambda plant, c, k: states.append(dict(c.last_state)))
    error = np.asarray(log.position) - np.asarray(log.desired)
    return np.sqrt((error[-SINE_PERIOD:]**2).mean()), states[2001:]


SINE_PERIOD = int(round(2 * np.pi / 3.0 / 1e-3))  # ticks of reference.frequency 3 rad/s


def test_robust_laws_against_a_30_percent_payload_error():
    """§5.5 on the plant: plain computed torque with the wrong model keeps a tracking error;
    the robust laws shrink it; the continuous law reports the ball of §5.5.1 for its eps and
    rho (which holds, loosely: the test below is the tight one), the discontinuous law (eq 69)
    none -- V' <= -e^T Q e, e -> 0 -- and its error is smaller still; it chatters (delta_a
    changes sign hundreds of times a second) and the boundary layer removes it."""
    ct_rms, _ = _payload_run('two_link_payload_computed_torque')
    continuous_rms, continuous = _payload_run('two_link_payload_robust')
    discontinuous_rms, discontinuous = _payload_run('two_link_payload_robust',
                                                    {'law': 'discontinuous'})
    print(f'RMS error over the last period [rad]: computed torque {ct_rms:.3g}, continuous '
          f'{continuous_rms:.3g}, discontinuous {discontinuous_rms:.3g}')
    assert ct_rms > 0.005  # the wrong model shows
    assert continuous_rms < ct_rms / 4 and discontinuous_rms < continuous_rms / 4
    _, controller = build(_scenario('two_link_payload_robust'))
    rho = controller.values['gamma'][2]
    _, radius = theory.ultimate_bound(controller.P, controller.Q, rho,
                                      controller.values['epsilon'])
    assert continuous[-1]['predicted_radius'][0] == pytest.approx(radius, rel=1e-12)
    assert max(s['error_norm'][0] for s in continuous) < radius
    assert all(s['predicted_radius'][0] == 0.0 for s in discontinuous)  # was eps's 9.49
    lines = '\n'.join(analyze(_scenario('two_link_payload_robust', controller={
        'law': 'discontinuous'})))
    assert "robust (discontinuous, eq 69): rho(0) = 20; V' <= -e^T Q e" in lines
    assert 'no ultimate ball' in lines and 'predicted ultimate radius' not in lines
    assert f'predicted ultimate radius of |e| = {radius:.4g}' in '\n'.join(
        analyze(_scenario('two_link_payload_robust')))

    def reversals_per_second(states):
        """Sign changes of delta_a at full scale (|delta_a| >= rho/2 on both sides)."""
        delta = np.array([s['delta_a'] for s in states])
        rho = np.array([s['rho'][0] for s in states])[:, None]
        big = np.abs(delta) >= 0.5 * rho
        flips = (np.sign(delta[1:]) != np.sign(delta[:-1])) & big[1:] & big[:-1]
        return flips.sum(axis=0).max() / (len(states) * 1e-3)
    assert reversals_per_second(discontinuous) > 100
    assert reversals_per_second(continuous) < 5
    assert all(s['boundary_layer'][0] == 1.0 for s in continuous[-500:])


def _forcing(controller, plant_model, times):
    """(I + E)^-1 eta along the reference (eq 68 with a_q = q_d''): what drives q~ inside the
    boundary layer, from the project's model_error and uncertainty (errata 14)."""
    rows = []
    for t in times:
        ref = controller.reference(t)
        q, qd, zero = ref.position, ref.velocity, np.zeros_like(ref.position)
        M, M_hat = plant_model.mass_matrix(q), controller.dynamics.mass_matrix(q)
        eta = theory.uncertainty(M, controller.dynamics.inverse_dynamics(q, qd, zero),
                                 plant_model.inverse_dynamics(q, qd, zero), M_hat,
                                 ref.acceleration)
        rows.append(np.linalg.solve(np.eye(len(q)) + theory.model_error(M, M_hat)[1], eta))
    return np.array(rows)


def _boundary_layer_response(controller, forcing, times):
    """q~ of q~'' + (K_1 + g P_22) q~' + (K_0 + g P_12) q~ = forcing, g = rho/eps, per joint:
    inside the layer delta_a = -(rho/eps) B^T P e is linear (eq 73), P the controller's."""
    n, gain = controller.robot.n_joints, controller.values['gamma'][2] / \
        controller.values['epsilon']
    response = np.empty_like(forcing)
    for j in range(n):
        k0 = controller.kp[j] + gain * controller.P[j, n + j]
        k1 = controller.kd[j] + gain * controller.P[n + j, n + j]
        response[:, j] = scipy.signal.lsim(([1.0], [1.0, k1, k0]), forcing[:, j], times)[1]
    return response


def test_continuous_robust_error_is_the_boundary_layers_linear_response():
    """§5.5.1, the 30 % payload error: inside the boundary layer (|w| <= eps throughout) the
    law is linear, delta_a = -(rho/eps) B^T P e, and q~ is the response of
    q~'' + (K_1 + g P_22) q~' + (K_0 + g P_12) q~ = (I + E)^-1 eta (g = rho/eps = 4000: the
    layer adds 2000 to K_0 = 400) to the eta the model error makes along the reference. On
    the rigid arm in continuous time, started on the reference, the per-joint RMS of q~ over
    1 s is that response's within 1 % (and q~ within 3 % of max |q~| at every instant); on
    the motor plant the RMS over the last sine period within 10 % (measured +0.9 %, -7.8 %:
    the 1 ms hold). Measured on the rigid arm: RMS -0.1 %, +0.2 %, q~ within 2.1 % and 2.2 %.
    The ball the law reports is 9.49 against |e| <= 0.022; this is the tight check: eps or
    rho off by 2 moves the RMS by 70 % or 45 %, K_0 off by 2 by 8 % (the rigid check)."""
    scenario = _scenario('two_link_payload_robust')
    plant, controller = build(scenario)
    arm = RigidBodyDynamics(plant.description)  # the plant's arm, 0.5 kg at the tool
    ref = controller.reference(0.0)  # started on the reference: e(0) = 0, as predicted
    times, q, _ = _rigid_closed_loop(controller, 1.0, ref.position, points=1001, plant=arm,
                                     rtol=1e-9, qd0=ref.velocity)
    assert controller.last_state['boundary_layer'][0] == 1.0
    error = q - np.array([controller.reference(t).position for t in times])
    predicted = _boundary_layer_response(controller, _forcing(controller, arm, times), times)
    rms, rms_predicted = (np.sqrt((x**2).mean(0)) for x in (error, predicted))
    print('rigid: RMS q~ per joint', rms, 'predicted', rms_predicted, 'max |difference|',
          np.abs(error - predicted).max(0))
    assert rms == pytest.approx(rms_predicted, rel=0.01)
    assert np.all(np.abs(error - predicted).max(0) < 0.03 * np.abs(error).max(0))
    states = []
    log = run(scenario, 3.0, on_tick=lambda plant, c, k: states.append(dict(c.last_state)))
    t = np.asarray(log.time)
    error = (np.asarray(log.position) - np.asarray(log.desired))[-SINE_PERIOD:]
    predicted = _boundary_layer_response(controller, _forcing(controller, arm, t), t)
    rms, rms_predicted = (np.sqrt((x[-SINE_PERIOD:]**2).mean(0)) for x in (error, predicted))
    print('plant: RMS q~ per joint', rms, 'predicted', rms_predicted)
    assert rms == pytest.approx(rms_predicted, rel=0.1)
    assert all(s['w_norm'][0] <= controller.values['epsilon'] for s in states[-SINE_PERIOD:])


def test_robust_ultimate_bound_is_the_sup_of_what_the_layer_leaves():
    """§5.5.1 (errata 16): V' = -e^T Q e + 2 w^T (delta_a + eta); with |eta| <= rho the layer
    leaves at most 2 max_|w| (rho |w| - (rho/eps) |w|^2) = eps rho / 2, at |w| = eps/2 with
    eta along w: lambda_min(Q) delta^2 of ultimate_bound is that sup of robust_correction's
    remainder (a factor 2 in delta^2, eps or rho of either fails), and the discontinuous
    law's remainder 2 w^T (delta_a + eta) <= 0 (delta = 0)."""
    _, controller = build(_scenario('two_link_payload_robust'))
    rho, eps = 20.0, controller.values['epsilon']
    direction = np.array([0.6, -0.8])
    norms = np.linspace(0.0, 3 * eps, 3001)  # eps/2 is one of them
    left = [2 * (w * direction) @ (theory.robust_correction(w * direction, rho, eps)
                                   + rho * direction) for w in norms]
    delta, _ = theory.ultimate_bound(controller.P, controller.Q, rho, eps)
    q_min = np.linalg.eigvalsh(controller.Q)[0]
    assert max(left) == pytest.approx(q_min * delta**2, rel=1e-7)
    assert norms[int(np.argmax(left))] == pytest.approx(eps / 2, rel=1e-3)
    assert max(2 * (w * direction) @ (theory.robust_correction(w * direction, rho, 0.0)
                                      + rho * direction) for w in norms) <= 1e-12
    assert theory.ultimate_bound(controller.P, controller.Q, rho, 0.0) == (0.0, 0.0)


def _plant_derivative(controller, arm, t, q, qd):
    """(e, e') of the arm ``arm`` under ``controller`` evaluated continuously at (t, q, q')."""
    n = controller.robot.n_joints
    volts = controller.update(_measurement(controller.robot, t, q, qd), controller.reference(t),
                              0.0)
    assert not controller.last_state['saturated'].any()
    qdd = np.linalg.solve(arm.mass_matrix(q), volts * controller.input_per_volt
                          - arm.inverse_dynamics(q, qd, np.zeros(n)) - arm.damping @ qd)
    ref = controller.reference(t)
    return np.r_[q - ref.position, qd - ref.velocity], np.r_[qd - ref.velocity,
                                                            qdd - ref.acceleration]


def test_robust_lyapunov_derivative_along_a_run_is_at_most_minus_eTQe_when_rho_bounds_eta():
    """§5.5 (eqs 69-71): the discontinuous law makes V = e^T P e decrease as V' <= -e^T Q e
    wherever |eta| <= rho, eta = E a_q + M^-1 (C~ q' + g~). At every state of a project run
    (the payload plant run's measured q, q'), the arm's true dynamics under the law: with
    rho = gamma_3 / (1 - alpha) of eq 71 for alpha = max |E| (model_error) and
    gamma_3 = max |eta - E delta_a| (uncertainty) over those states (1.05 times each),
    V' + e^T Q e <= 0 at every state (measured max -0.85 e^T Q e); with rho half that, it is
    positive at some states (16 e^T Q e): the claim is tight, a factor 2 in rho fails."""
    scenario = _scenario('two_link_payload_robust', controller={'law': 'discontinuous'})
    plant, controller = build(scenario)
    arm = RigidBodyDynamics(plant.description)
    log = run(scenario, 1.5)  # (the law's chatter visits states on both sides of w = 0)
    ticks = range(200, len(log.time), 5)
    states = [(log.time[k], np.asarray(log.position[k]), np.asarray(log.velocity[k]))
              for k in ticks]
    alpha, gamma_3 = 0.0, 0.0
    for t, q, qd in states:
        ref, zero = controller.reference(t), np.zeros(2)
        M, M_hat = arm.mass_matrix(q), controller.dynamics.mass_matrix(q)
        a_q = ref.acceleration - controller.kp * (q - ref.position) \
            - controller.kd * (qd - ref.velocity)  # without delta_a: |E delta_a| <= alpha rho
        alpha = max(alpha, np.linalg.norm(theory.model_error(M, M_hat)[1], 2))
        gamma_3 = max(gamma_3, np.linalg.norm(theory.uncertainty(
            M, controller.dynamics.inverse_dynamics(q, qd, zero),
            arm.inverse_dynamics(q, qd, zero), M_hat, a_q)))
    print(f'alpha = max |E| = {alpha:.4g}, gamma_3 = max |eta - E delta_a| = {gamma_3:.4g}')
    assert 0.0 < alpha < 0.5

    def worst(rho_scale):
        law = build(run_parameters(scenario, controller={
            'alpha': 1.05 * alpha, 'gamma': [0.0, 0.0, rho_scale * 1.05 * gamma_3]}))[1]
        margins = []
        for t, q, qd in states:
            e, e_dot = _plant_derivative(law, arm, t, q, qd)
            margins.append((2 * e @ law.P @ e_dot + e @ law.Q @ e) / (e @ law.Q @ e))
        return max(margins)
    tight, half = worst(1.0), worst(0.5)
    print(f"max (V' + e^T Q e)/e^T Q e: {tight:.3g} at rho, {half:.3g} at rho/2")
    assert tight <= 1e-9 and half > 0.01


def test_uncertainty_eta_has_the_sign_of_errata_14():
    """Eq 66-68 as errata 14 corrects them: M~ = M_hat - M, E = M^-1 M_hat - I, and under
    the robust law the arm's q'' - a_q is eta = E a_q + M^-1 (C~ q' + g~) of ``uncertainty``
    (to 1e-9), at random states. The model misses 0.15 kg at the tool, so M~ <= 0 and the
    eigenvalues of E lie in (-1, 0]: a flipped sign fails both."""
    plant, controller = build(_scenario('two_link_payload_robust'))
    arm = RigidBodyDynamics(plant.description)
    rng = np.random.default_rng(14)
    for t in rng.uniform(0.0, 3.0, 8):
        ref = controller.reference(t)  # near it: the layer's gain 4000 saturates far off
        q, qd = ref.position + rng.uniform(-2e-3, 2e-3, 2), ref.velocity + rng.normal(size=2)
        e, e_dot = _plant_derivative(controller, arm, t, q, qd)
        s, zero = controller.last_state, np.zeros(2)
        a_q = ref.acceleration - controller.kp * s['error'] - controller.kd * s['error_dot'] \
            + s['delta_a']
        M, M_hat = arm.mass_matrix(q), controller.dynamics.mass_matrix(q)
        eta = theory.uncertainty(M, controller.dynamics.inverse_dynamics(q, qd, zero),
                                 arm.inverse_dynamics(q, qd, zero), M_hat, a_q)
        assert e_dot[2:] + ref.acceleration - a_q == pytest.approx(eta, rel=1e-9, abs=1e-9)
        M_tilde, E = theory.model_error(M, M_hat)
        assert np.linalg.eigvalsh(M_tilde).max() <= 1e-12 < -np.linalg.eigvalsh(M_tilde).min()
        eigenvalues = np.linalg.eigvals(E).real
        assert np.all((eigenvalues > -1.0) & (eigenvalues <= 1e-12)) and eigenvalues.min() < 0


def test_constant_inertia_estimate_gives_norm_e_below_one_and_tracks_with_alpha():
    """Eq 72 (errata 15), ``constant_inertia``: M_hat = 2/(M_up + M_low) I with M_low I <=
    M^-1 <= M_up I gives |E| = |M^-1 M_hat - I| <= (M_up - M_low)/(M_up + M_low) < 1,
    equal at the extremes (on the two-link arm M depends on q2 only: a 721-point grid of
    q2 gives the bounds; the law samples 64 configurations, within 0.1 %). On the plant the
    law with that M_hat tracks once alpha of eq 71 covers |E| (alpha = 0.9 > 0.887: RMS
    error 1.5 and 0.5 mrad) and not without it (alpha = 0: 46 and 16 mrad)."""
    scenario = _scenario('two_link_payload_robust', controller={'constant_inertia': True})
    _, controller = build(scenario)
    grid = np.c_[np.zeros(721), np.linspace(-np.pi, np.pi, 721)]
    lower, upper = theory.inverse_inertia_bounds(controller.dynamics.mass_matrix, grid)
    m_hat = controller.inertia[0, 0]
    assert controller.inertia == pytest.approx(m_hat * np.eye(2), abs=0.0)
    assert m_hat == pytest.approx(2.0 / (upper + lower), rel=1e-3)
    norms = [np.linalg.norm(theory.model_error(controller.dynamics.mass_matrix(q),
                                               controller.inertia)[1], 2) for q in grid]
    bound = (upper - lower) / (upper + lower)
    assert max(norms) == pytest.approx(bound, rel=1e-3) and bound < 1.0
    assert bound == pytest.approx(0.887, abs=1e-3)

    def rms(alpha):
        log = run(run_parameters(scenario, controller={'alpha': alpha}), 3.0)
        error = np.asarray(log.position) - np.asarray(log.desired)
        return np.sqrt((error[-SINE_PERIOD:]**2).mean(0))
    covered, uncovered = rms(0.9), rms(0.0)
    print('RMS error with alpha 0.9, 0 [rad]:', covered, uncovered)
    assert covered.max() < 0.002 and uncovered.min() > 5 * covered.max()


def test_task_space_circle_and_the_pass_near_the_elbow_singularity():
    """§5.4 on the plant: the tool follows the 0.1 m circle; near q2 = 0 (sigma_min of J
    small) the damped least squares inverse stays bounded where J^-1 would not, and the law
    says so (once) at the first tick where sigma_min < 3 lambda; the same circle from a bent
    elbow passes nowhere near and says nothing."""
    states, warnings = [], []

    def record(plant, controller, k):
        states.append(dict(controller.last_state))
        warnings.append(controller.singularity_warning)
    scenario = _scenario('two_link_task_circle')
    log = run(scenario, 2.6, on_tick=record)
    states, warnings = states[1:], warnings[1:]
    error = np.array([np.linalg.norm(s['position_error']) for s in states])
    sigma = np.array([s['sigma_min'][0] for s in states])
    assert error.max() < 0.008 and error[1200:].max() < 0.001  # m
    assert sigma.min() < 0.01  # the pass near the singularity
    lam = scenario.controller['task.damping']
    first = int(np.argmax(sigma < 3 * lam))
    print(f'sigma_min {sigma[0]:.3g} at the start, {sigma.min():.3g} least; the warning from '
          f'tick {first}')
    assert sigma[first] < 3 * lam <= sigma[:first].min(initial=np.inf)
    assert not any(warnings[:first]) and len(set(warnings[first:])) == 1
    share = sigma[first]**2 / (sigma[first]**2 + lam**2)
    assert warnings[first].startswith(f'near a singularity: sigma_min(J) = {sigma[first]:.3g} '
                                      f'< 3 lambda = {3 * lam:.3g} (the tool at [')
    assert f'gives {share:.0%} of the task acceleration' in warnings[first]
    assert 1 / sigma.min() > 4 / (2 * lam)  # the plain inverse's gain there
    assert np.abs(np.asarray(log.velocity)).max() < 5.0  # rad/s: joint speeds stay bounded
    _, bent = build(_scenario('two_link_task_circle', sim={'initial_position': [0.3, 1.2]}))
    run(_scenario('two_link_task_circle', sim={'initial_position': [0.3, 1.2]}), 2.6,
        on_tick=lambda plant, c, k: warnings.append(c.singularity_warning))
    assert warnings[-1] == '' and bent.singularity_warning == ''


def test_task_space_error_follows_its_linear_ode_where_j_is_invertible():
    """§5.4: a_q = J^-1 (a_x - J' q') gives e'' + K_D e' + K_P e = 0 for the tool's error:
    on the rigid arm in continuous time, with the elbow bent (sigma_min 0.13) and the arm
    started moving (e(0) = 0, e'(0) = J q'(0)), e(t) = e'(0) t exp(-20 t) (K_P = 400, K_D =
    40) to solver tolerance (measured 4e-13 m of 2.5e-3) with lambda = 0; the damped inverse
    (lambda = 0.02) leaves 1.7 % of it (4.3e-5 m: J J+ = s^2/(s^2 + lambda^2) < 1)."""
    q0, qd0 = np.array([0.3, 1.2]), np.array([0.5, -0.8])
    deviations = []
    for lam in (0.0, 0.02):
        scenario = _scenario('two_link_task_circle', sim={'initial_position': q0.tolist()},
                             controller={'task.damping': lam})
        _, controller = build(scenario)
        dynamics, n = controller.dynamics, 2

        def rhs(t, x):
            q, qd = x[:n], x[n:]
            volts = controller.update(_measurement(controller.robot, t, q, qd),
                                      controller.reference(t), 0.0)
            assert not controller.last_state['saturated'].any()
            qdd = np.linalg.solve(dynamics.mass_matrix(q), volts * controller.input_per_volt
                                  - dynamics.inverse_dynamics(q, qd, np.zeros(n))
                                  - dynamics.damping @ qd)
            return np.concatenate([qd, qdd])
        times = np.linspace(0.0, 0.6, 301)
        solution = solve_ivp(rhs, (0.0, 0.6), np.r_[q0, qd0], t_eval=times, rtol=1e-11,
                             atol=1e-12, method='DOP853')
        error = np.array([controller.task.errors(t, x[:n], x[n:]).position
                          for t, x in zip(times, solution.y.T)])
        e_dot0 = (dynamics.frame_kinematics(q0, qd0)[2] @ qd0)[:3]
        expected = np.stack([theory.computed_torque_error(0.0, v, 20.0, times)
                             for v in e_dot0], 1)
        assert np.abs(expected).max() > 2e-3  # a real transient (m)
        deviations.append(np.abs(error - expected).max())
        assert controller.singularity_warning == ''
    print('max |e - e_ODE| with lambda 0, 0.02 [m]:', deviations)
    assert deviations[0] < 1e-10 and deviations[1] > 1e-5
    # the damped inverse is J^T (J J^T + lambda^2 I)^-1 (eq 61 with DLS), near q2 = 0 where
    # lambda matters: the law's a_q against it (a factor 2 in lambda moves it by 40 %)
    for q2 in (0.05, 0.25):
        q, qd = np.array([0.3, q2]), np.array([0.2, -0.1])
        _, controller = build(_scenario('two_link_task_circle',
                                        sim={'initial_position': q.tolist()}))
        controller.update(_measurement(controller.robot, 0.0, q, qd), controller.reference(0.0),
                          0.0)
        e = controller.task.errors(0.0, q, qd)
        a_x = e.xdd_d - 400.0 * e.position - 40.0 * e.velocity
        J, lam = e.jacobian[:3], 0.02
        expected = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(3), a_x - e.bias[:3])
        assert controller.last_state['a_q'] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_arm7_reaches_a_pose_target_in_position_and_orientation():
    states = []
    run(_scenario('arm7_pose_target'), 2.6,
        on_tick=lambda plant, c, k: states.append(dict(c.last_state)))
    final = states[-1]
    assert np.linalg.norm(final['position_error']) < 5e-4  # m
    assert np.linalg.norm(final['orientation_error']) < 5e-4  # rad, on SO(3)
    assert max(s['saturated'].max() for s in states[1:]) == 0.0


def test_arm7_joint_quintic_within_its_motors():
    log = run(_scenario('arm7_joint_quintic'), 2.0)
    error = np.abs(np.asarray(log.position) - np.asarray(log.desired))
    assert error.max() < 0.002 and np.abs(np.asarray(log.command)).max() < 12.0


def test_gain_sets_are_checked_as_a_whole_at_the_plants_period():
    _, controller = build(_scenario('two_link_computed_torque'))
    with pytest.raises(GainError, match=r'K_P=diag\(0, 400\) is not positive definite '
                                        r'\(joint1: 0 <= 0\)'):
        controller.set_parameters({'kp': [0.0, 400.0]})
    with pytest.raises(GainError, match=r"sampled every 0.001 s \(the plant's control period\) "
                                        r'they are unstable'):
        controller.set_parameters({'kd': [2500.0]})
    assert controller.values['kp'] == [400.0, 400.0] and controller.values['kd'] == [40.0, 40.0]
    controller.set_parameters({'kp': [900.0], 'kd': [60.0]})
    assert controller.kp.tolist() == [900.0, 900.0]
    # the same gains refused on a plant 50 times slower (|z| = 1.26 at 50 ms, 0.79 at 20 ms)
    with pytest.raises(GainError, match='sampled every 0.05 s'):
        build(_scenario('two_link_computed_torque', sim={'control_period': 0.05}))
    build(_scenario('two_link_computed_torque', sim={'control_period': 0.02}))
    # the robust law's boundary layer adds gain: refused when that gain is too high sampled
    with pytest.raises(GainError, match=r'robust \(boundary layer rho/eps='):
        build(_scenario('two_link_payload_robust', controller={'epsilon': 1e-5}))
    assert isinstance(build(_scenario('two_link_payload_robust'))[1], RobustInverseDynamics)
    assert isinstance(build(_scenario('two_link_gravity_pd'))[1], GravityPD)
    assert isinstance(controller, InverseDynamics)


def test_a_wrong_model_on_purpose_changes_gravity_as_its_parameters_say():
    _, exact = build(_scenario('two_link_gravity_pd', sim={'payload': 1.0}))
    _, wrong = build(_scenario('two_link_gravity_pd', sim={'payload': 1.0},
                               controller={'model.payload_error': -1.0}))
    _, unloaded = build(_scenario('two_link_gravity_pd'))
    stretched = np.zeros(2)
    assert wrong.dynamics.gravity(stretched) == pytest.approx(
        unloaded.dynamics.gravity(stretched), rel=1e-12)
    # the payload at the tool, 0.55 m from joint 1 and 0.25 m from joint 2, at 9.81 m/s^2
    assert exact.dynamics.gravity(stretched) - wrong.dynamics.gravity(stretched) == \
        pytest.approx([9.81 * 0.55, 9.81 * 0.25], rel=1e-9)


def test_a_new_pose_target_mid_run_is_reached_along_a_quintic():
    """What ~/target_pose does: move_to from the pose desired now, in the given time."""
    scenario = _scenario('two_link_task_circle', controller={'target.type': 'hold'})
    states, goal = [], np.array([0.35, 0.0, 0.25])

    def intervene(plant, controller, k):
        if k == 100:
            controller.task.move_to(0.1, goal, np.eye(3), 0.5)
        states.append(dict(controller.last_state))
    run(scenario, 0.9, on_tick=intervene)
    assert np.linalg.norm(states[-1]['tool_position'] - goal) < 5e-4
    assert np.linalg.norm(states[-1]['desired_position'] - goal) < 1e-12
