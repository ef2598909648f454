"""Multivariable control I (notes §5.1-5.5, CHECKLIST §5): the project's controllers on the
rigid model (to solver tolerance) and on the full motor plant (within stated tolerances)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robot_control.analysis import multivariable as theory
from robot_control.controllers import GravityPD, InverseDynamics, RobustInverseDynamics
from robot_control.errors import GainError
from robot_control.runner import build, run, run_parameters
from robot_control.scenario import load_scenario
from robot_control.signals import Measurement

from conftest import CONFIG


def _measurement(robot, t, q, qd):
    n = robot.n_joints
    return Measurement(t, robot.measured_names, np.asarray(q, float), np.asarray(qd, float),
                       np.zeros(n), np.zeros(n), np.zeros(n), None)


def _rigid_closed_loop(controller, t_end, q0, points=400):
    """Eq 55 on the controller's own (exact) model, M q'' + C q' + B q' + g = u, closed by
    ``controller.update`` evaluated continuously; u = V r K_m / R (no saturation reached)."""
    dynamics, robot = controller.dynamics, controller.robot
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
    solution = solve_ivp(rhs, (0.0, t_end), np.concatenate([q0, np.zeros(n)]), t_eval=times,
                         rtol=1e-11, atol=1e-12, method='DOP853')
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


def _payload_run(name, controller=None):
    states = []
    scenario = _scenario(name, controller=controller)
    log = run(scenario, 4.0, on_tick=lambda plant, c, k: states.append(dict(c.last_state)))
    error = np.asarray(log.position) - np.asarray(log.desired)
    last_period = int(round(2 * np.pi / 3.0 / 1e-3))  # reference.frequency 3 rad/s
    return np.sqrt((error[-last_period:]**2).mean()), states[2001:]


def test_robust_laws_against_a_30_percent_payload_error():
    """§5.5 on the plant: plain computed torque with the wrong model keeps a tracking error;
    the robust laws keep |e| inside the radius they predict and shrink the error; the
    discontinuous law chatters (delta_a changes sign hundreds of times a second) and the
    boundary layer removes it."""
    ct_rms, _ = _payload_run('two_link_payload_computed_torque')
    continuous_rms, continuous = _payload_run('two_link_payload_robust')
    discontinuous_rms, discontinuous = _payload_run('two_link_payload_robust',
                                                    {'law': 'discontinuous'})
    assert ct_rms > 0.005  # the wrong model shows
    assert continuous_rms < ct_rms / 4 and discontinuous_rms < ct_rms / 4
    for states in (continuous, discontinuous):
        assert max(s['error_norm'][0] for s in states) < states[-1]['predicted_radius'][0]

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


def test_task_space_circle_and_the_pass_near_the_elbow_singularity():
    """§5.4 on the plant: the tool follows the 0.1 m circle; near q2 = 0 (sigma_min of J small)
    the damped least squares inverse stays bounded where J^-1 would not."""
    states = []
    scenario = _scenario('two_link_task_circle')
    log = run(scenario, 2.6, on_tick=lambda plant, c, k: states.append(dict(c.last_state)))
    states = states[1:]
    error = np.array([np.linalg.norm(s['position_error']) for s in states])
    sigma = np.array([s['sigma_min'][0] for s in states])
    assert error.max() < 0.008 and error[1200:].max() < 0.001  # m
    assert sigma.min() < 0.01  # the pass near the singularity
    lam = scenario.controller['task.damping']
    assert max(s / (s**2 + lam**2) for s in sigma) <= 1 / (2 * lam) + 1e-9  # |J+| of DLS
    assert 1 / sigma.min() > 4 / (2 * lam)  # the plain inverse's gain there
    assert np.abs(np.asarray(log.velocity)).max() < 5.0  # rad/s: joint speeds stay bounded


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
