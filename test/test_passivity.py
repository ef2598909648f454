"""Passivity-based control (notes §5.7-5.7.1, CHECKLIST §5.7, errata 18-19): Slotine-Li on the
rigid model (to solver tolerance) and on the full motor plant, its robust variant against a
30 % payload error, and the gain checks at the plant's period."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robot_control.analysis import multivariable as theory
from robot_control.controllers import CONTROLLERS
from robot_control.controllers.passivity import PassivityController, decay_rate, \
    error_weight, lyapunov_weight, ultimate_bound
from robot_control.dynamics import RigidBodyDynamics
from robot_control.errors import GainError
from robot_control.regressor import Regressor
from robot_control.runner import build, run, run_parameters
from robot_control.scenario import load_scenario
from robot_control.signals import Measurement

from conftest import CONFIG

PERIOD = 1e-3
SINE_PERIOD = int(round(2 * np.pi / 3.0 / PERIOD))  # ticks of reference.frequency 3 rad/s


@pytest.fixture(autouse=True)
def registered(monkeypatch):
    """The scenarios name passivity_controller: registered for these tests (a no-op once the
    controllers package registers it)."""
    monkeypatch.setitem(CONTROLLERS, PassivityController.NODE_NAME, PassivityController)


def _scenario(name, sim=None, controller=None):
    return run_parameters(load_scenario(CONFIG / f'{name}.yaml'), sim=sim, controller=controller)


def _measurement(robot, t, q, qd):
    n = robot.n_joints
    return Measurement(t, robot.measured_names, np.asarray(q, float), np.asarray(qd, float),
                       np.zeros(n), np.zeros(n), np.zeros(n), None)


def _rigid_closed_loop(controller, damping, t_end, q0, points):
    """M q'' + C q' + B q' + g = u on the controller's own (exact) model, closed by
    ``controller.update`` evaluated continuously; u = V r K_m / R (no saturation reached)."""
    dynamics, robot = controller.dynamics, controller.robot
    n = robot.n_joints

    def rhs(t, x):
        q, qd = x[:n], x[n:]
        volts = controller.update(_measurement(robot, t, q, qd), controller.reference(t), PERIOD)
        assert not controller.last_state['saturated'].any()
        u = volts * controller.input_per_volt
        qdd = np.linalg.solve(dynamics.mass_matrix(q),
                              u - dynamics.inverse_dynamics(q, qd, np.zeros(n)) - damping @ qd)
        return np.concatenate([qd, qdd])
    times = np.linspace(0.0, t_end, points)
    solution = solve_ivp(rhs, (0.0, t_end), np.concatenate([q0, np.zeros(n)]), t_eval=times,
                         rtol=1e-11, atol=1e-12, method='DOP853')
    return times, solution.y[:n].T, solution.y[n:].T


@pytest.mark.parametrize('with_b', [False, True], ids=['B=0 (notes)', 'B of eq 55'])
def test_slotine_li_lyapunov_function_decays_exponentially_as_eq_89_says(with_b):
    """CHECKLIST §5.7: V = 1/2 r^T M r + q~^T Lambda K q~ (eq 88) along a tracked sine has
    V' = -e^T Q e (eq 89), Q = diag(Lambda K Lambda, K) -- minus r^T B r with the motors' B --
    so V(t) <= V(0) exp(-sigma t), sigma the least generalized eigenvalue of (Q, P(q))."""
    sine = {'reference.type': 'sine', 'reference.offset': [0.2, -0.3],
            'reference.amplitude': [0.3, 0.3], 'reference.frequency': 3.0,
            'reference.start_time': 0.0}
    _, controller = build(_scenario('two_link_passivity', controller=sine))
    B = controller.damping if with_b else np.zeros((2, 2))
    controller.damping = B  # the law's B_hat v: the model and the plant agree
    lam, k = controller.lam, controller.k
    times, q, qd = _rigid_closed_loop(controller, B, 0.4, np.array([0.25, -0.35]), 8001)
    ref = [controller.reference(t) for t in times]
    error = q - np.array([s.position for s in ref])
    error_dot = qd - np.array([s.velocity for s in ref])
    r = error_dot + lam * error
    masses = [controller.dynamics.mass_matrix(x) for x in q]
    V = np.array([0.5 * s @ m @ s + e @ (lam * k * e) for s, m, e in zip(r, masses, error)])
    e = np.hstack([error, error_dot])
    P = [lyapunov_weight(m, lam, k) for m in masses[::8]]  # every 0.4 ms
    assert V[::8] == pytest.approx([x @ p @ x for x, p in zip(e[::8], P)], rel=1e-12)  # e^T P e
    assert np.all(np.diff(V) <= 1e-12 * V[0])
    V_dot = np.gradient(V, times, edge_order=2)
    predicted = -np.einsum('ti,ij,tj->t', e, error_weight(lam, k), e) \
        - np.einsum('ti,ij,tj->t', r, B, r)
    deviation = np.abs(V_dot - predicted)[2:-2]
    assert np.all(deviation <= 1e-3 * np.abs(predicted[2:-2]) + 1e-5 * np.abs(predicted).max())
    sigma = decay_rate(lam, k, masses[::8])  # over the configurations the arm passed through
    q_min = np.min(np.diag(error_weight(lam, k)))
    assert sigma >= q_min / max(np.linalg.eigvalsh(p)[-1] for p in P)  # the cruder bound
    assert sigma == pytest.approx(controller.decay_rate, rel=0.05)  # the sampled configurations
    assert np.all(V <= V[0] * np.exp(-sigma * times) * (1 + 1e-9))
    measured = np.log(V[0] / V[-1]) / times[-1]
    print(f'B={"eq 55" if with_b else 0}: V(0)={V[0]:.4g}, V(0.4 s)={V[-1]:.4g}, mean decay '
          f'{measured:.4g}/s, predicted at least sigma={sigma:.4g}/s')
    assert measured >= sigma


def test_slotine_li_tracks_the_quintic_on_the_motor_plant():
    """Eq 83 on the MuJoCo plant (1 ms ZOH, encoder count-difference velocity, the motors'
    inductance): the two_link_computed_torque move tracked within 5e-5 rad (3 encoder counts),
    where computed torque with the same exact model keeps ~0.3 mrad (it cancels B q' with a
    predicted velocity -- a measured one, a period old, left it millirad errors); B q' is left
    to damp r here (only B v is compensated)."""
    states = []
    log = run(_scenario('two_link_passivity'), 1.3,
              on_tick=lambda plant, c, k: states.append(dict(c.last_state)))
    error = np.abs(np.asarray(log.position) - np.asarray(log.desired)).max(axis=0)
    computed_torque = run(_scenario('two_link_computed_torque'), 1.3)
    ct_error = np.abs(np.asarray(computed_torque.position)
                      - np.asarray(computed_torque.desired)).max(axis=0)
    print('max tracking error, Slotine-Li vs computed torque [rad]:', error, ct_error)
    assert error.max() < 5e-5
    assert error.max() < ct_error.max() / 5
    states = states[1:]  # the state after the first tick
    assert max(s['saturated'].max() for s in states) == 0.0
    shapes = {name: value.shape for name, value in states[0].items()}
    assert all(value.ndim == 1 for value in states[0].values())
    assert all({n: x.shape for n, x in s.items()} == shapes for s in states)
    assert set(shapes) >= {'error', 'error_dot', 'r', 'voltage', 'saturated', 'w_norm',
                           'delta_norm'}


def test_robust_law_at_rho_zero_is_slotine_li_and_y_theta_is_the_model():
    """u = Y(q, q', v, a) theta_0 - K r (eq 90, delta_theta = 0) is eq 83 term by term."""
    scenario = _scenario('two_link_payload_passivity_robust')
    _, robust = build(run_parameters(scenario, controller={'rho': 0.0}))
    _, plain = build(run_parameters(scenario, controller={'law': 'slotine_li'}))
    rng = np.random.default_rng(3)
    for t in (0.0, 0.4, 1.3):
        q, qd = rng.uniform(-1.0, 1.0, (2, 2))
        m = _measurement(robust.robot, t, q, qd)
        assert robust.update(m, robust.reference(t), PERIOD) == pytest.approx(
            plain.update(m, plain.reference(t), PERIOD), rel=1e-12, abs=1e-12)
    assert robust.last_state['delta_norm'][0] == 0.0 and robust.last_state['w_norm'][0] > 0.0


def _payload_run(name, controller=None, seconds=3.0):
    states = []
    scenario = _scenario(name, controller=controller)
    log = run(scenario, seconds, on_tick=lambda plant, c, k: states.append(dict(c.last_state)))
    error = np.asarray(log.position) - np.asarray(log.desired)
    return np.sqrt((error[-SINE_PERIOD:]**2).mean()), states[-SINE_PERIOD:], log


def test_robust_passivity_against_a_30_percent_payload_error():
    """§5.7.1 on the plant, 0.5 kg at the tool, the model believing 0.35 kg: computed torque
    (eq 64) keeps a tracking error, plain Slotine-Li a smaller one, the robust law (eq 90,
    rho >= |theta_0 - theta|) a much smaller one; over the last sine period e stays inside
    the ultimate ball of errata 19 (delta = sqrt(eps rho / (4 lambda_min(Q)))) and V below
    the largest V on e^T Q e <= eps rho / 4 -- loose bounds (|e| 0.031 against 39.1): the
    tight checks are the two tests below."""
    ct_rms, _, _ = _payload_run('two_link_payload_computed_torque')
    plain_rms, _, _ = _payload_run('two_link_payload_passivity_robust', {'law': 'slotine_li'})
    robust_rms, states, log = _payload_run('two_link_payload_passivity_robust')
    print(f'RMS tracking error over the last period [rad]: computed torque {ct_rms:.3g}, '
          f'Slotine-Li {plain_rms:.3g}, robust Slotine-Li {robust_rms:.3g}')
    assert ct_rms > 0.005  # the wrong model shows
    assert robust_rms < ct_rms / 10 and robust_rms < plain_rms / 4
    scenario = _scenario('two_link_payload_passivity_robust')
    plant, controller = build(scenario)
    true_model = RigidBodyDynamics(plant.description)  # the plant's own arm, 0.5 kg at the tool
    theta = Regressor(true_model, friction=True).true_parameters
    assert np.linalg.norm(controller.theta_0 - theta) == pytest.approx(0.15)  # kg, tool mass
    assert np.linalg.norm(controller.theta_0 - theta) <= controller.rho
    lam, k = controller.lam, controller.k
    q = np.asarray(log.position)[-SINE_PERIOD:]
    masses = [true_model.mass_matrix(x) for x in q]
    bound = ultimate_bound(lam, k, masses, controller.rho, controller.epsilon)
    e = np.array([np.concatenate([s['error'], s['error_dot']]) for s in states])
    V = np.array([0.5 * s['r'] @ m @ s['r'] + s['error'] @ (lam * k * s['error'])
                  for s, m in zip(states, masses)])
    print(f'max |e| {np.linalg.norm(e, axis=1).max():.3g} (delta {bound.delta:.3g}, radius '
          f'{bound.radius:.3g}); max V {V.max():.3g} (level {bound.level:.3g}); max |w| '
          f'{max(s["w_norm"][0] for s in states):.3g} (eps {controller.epsilon:g})')
    assert np.linalg.norm(e, axis=1).max() < bound.radius
    assert V.max() < bound.level
    assert all(s['w_norm'][0] <= controller.epsilon for s in states)  # in the boundary layer
    assert max(s['saturated'].max() for s in states) == 0.0


def _boundary_layer_response(controller, arm, theta_tilde, times):
    """q~ of M r' + C r + (K + B + (rho/eps) Y Y^T) r = Y theta~, q~' = r - Lambda q~ along
    the reference from e = 0 (trapezoidal rule on ``times``): inside the boundary layer
    delta_theta = -(rho/eps) Y^T r is linear (eq 92), so this is the robust closed loop
    (M, C of the plant's arm ``arm``, Y of the law's regressor at q_d, v = q_d', a = q_d'')."""
    n, gain = controller.robot.n_joints, controller.rho / controller.epsilon
    K = np.diag(controller.k) + arm.damping  # the law compensates B v only: B r stays

    def linear(t):
        ref = controller.reference(t)
        Y = controller.regressor.matrix(ref.position, ref.velocity, ref.velocity,
                                        ref.acceleration)
        M = arm.mass_matrix(ref.position)
        D = arm.coriolis_matrix(ref.position, ref.velocity) + K + gain * Y @ Y.T
        A = np.block([[-np.linalg.solve(M, D), np.zeros((n, n))],
                      [np.eye(n), -np.diag(controller.lam)]])
        return A, np.r_[np.linalg.solve(M, Y @ theta_tilde), np.zeros(n)]
    x, (A0, b0) = np.zeros(2 * n), linear(times[0])
    out = [x[n:]]
    for t0, t1 in zip(times[:-1], times[1:]):
        h, (A1, b1) = t1 - t0, linear(t1)
        x = np.linalg.solve(np.eye(2 * n) - 0.5 * h * A1, x + 0.5 * h * (A0 @ x + b0 + b1))
        out.append(x[n:])
        A0, b0 = A1, b1
    return np.array(out)


def test_robust_passivity_error_is_the_boundary_layers_linear_response():
    """§5.7.1 (eqs 90-92): inside the boundary layer the robust law is linear in r and the
    tracking error is the response of M r' + C r + (K + B + (rho/eps) Y Y^T) r = Y theta~,
    theta~ = theta_0 - theta (errata 19: 0.15 kg of tool mass), q~' + Lambda q~ = r, computed
    along the reference. The project's law on the rigid arm in continuous time, started on
    the reference, follows it within 1 % of max |q~| over 0.8 s (measured 0.3 %); on the motor
    plant the RMS over the last sine period is joint 1's within 3 % (measured -1.1 %) and
    joint 2's within 40 % (measured +32 %: the 1 ms hold on joint 2's layer gain; at 0.25 ms
    with a 64 times finer encoder +6 %). eps, rho, K or Lambda off by 2 moves joint 1's RMS
    by 33 % or more; the ball of errata 19 was 39.1 against a measured |e| of 0.031."""
    scenario = _scenario('two_link_payload_passivity_robust')
    plant, controller = build(scenario)
    arm = RigidBodyDynamics(plant.description)
    theta_tilde = controller.theta_0 - Regressor(arm, friction=True).true_parameters
    times = np.arange(1501) * 2e-3
    predicted = _boundary_layer_response(controller, arm, theta_tilde, times)
    n, start = 2, controller.reference(0.0)

    def rhs(t, x):
        q, qd = x[:n], x[n:]
        volts = controller.update(_measurement(controller.robot, t, q, qd),
                                  controller.reference(t), PERIOD)
        assert not controller.last_state['saturated'].any()
        assert controller.last_state['w_norm'][0] <= controller.epsilon
        qdd = np.linalg.solve(arm.mass_matrix(q), volts * controller.input_per_volt
                              - arm.inverse_dynamics(q, qd, np.zeros(n)) - arm.damping @ qd)
        return np.concatenate([qd, qdd])
    early = times <= 0.8
    solution = solve_ivp(rhs, (0.0, 0.8), np.r_[start.position, start.velocity],
                         t_eval=times[early], rtol=1e-8, atol=1e-11)
    error = solution.y[:n].T - np.array([controller.reference(t).position
                                         for t in times[early]])
    deviation = np.abs(error - predicted[early]).max()
    print(f'rigid: max |q~| {np.abs(error).max():.3g}, off the prediction by {deviation:.3g}')
    assert deviation < 0.01 * np.abs(error).max()
    _, _, log = _payload_run('two_link_payload_passivity_robust')
    error = (np.asarray(log.position) - np.asarray(log.desired))[-SINE_PERIOD:]
    rms = np.sqrt((error**2).mean(0))
    last = times >= times[-1] - SINE_PERIOD * PERIOD
    rms_predicted = np.sqrt((predicted[last]**2).mean(0))
    print('plant: RMS q~ per joint', rms, 'predicted', rms_predicted)
    assert rms[0] == pytest.approx(rms_predicted[0], rel=0.03)
    assert rms[1] == pytest.approx(rms_predicted[1], rel=0.4)


def test_robust_passivity_leaves_at_most_eps_rho_over_4_the_factor_of_errata_19():
    """Errata 19: V' = -e^T Q e + w^T (theta~ + delta_theta), w = Y^T r, no factor 2: with
    |theta~| <= rho the layer leaves at most max_|w| (rho |w| - (rho/eps) |w|^2) = eps rho/4
    (the notes' factor 2 would make it eps rho / 2), at |w| = eps/2 with theta~ along w --
    lambda_min(Q) delta^2 of ultimate_bound is that sup of robust_correction's remainder.
    Along the plant run (its measured states, the arm's true dynamics, the law in continuous
    time) V' + e^T Q e + r^T B r is w^T (theta~ + delta_theta) with theta~ = theta_0 - theta
    (to 1e-5; the other sign fails), at most eps rho / 4 at every state (measured 0.005 of
    0.1) and positive at some."""
    scenario = _scenario('two_link_payload_passivity_robust')
    plant, controller = build(scenario)
    rho, eps = controller.rho, controller.epsilon
    direction = np.zeros(len(controller.theta_0))
    direction[[0, 3]] = 0.6, -0.8
    norms = np.linspace(0.0, 3 * eps, 3001)  # eps/2 is one of them
    left = [(w * direction) @ (rho * direction
                               + theory.robust_correction(w * direction, rho, eps))
            for w in norms]
    bound = controller.ultimate_bound
    q_min = np.min(np.diag(error_weight(controller.lam, controller.k)))
    assert max(left) == pytest.approx(eps * rho / 4, rel=1e-7)
    assert max(left) == pytest.approx(q_min * bound.delta**2, rel=1e-7)
    assert norms[int(np.argmax(left))] == pytest.approx(eps / 2, rel=1e-3)
    arm = RigidBodyDynamics(plant.description)
    log = run(scenario, 1.0)
    lam, k, n = controller.lam, controller.k, 2
    Q = error_weight(lam, k)
    theta_tilde = controller.theta_0 - Regressor(arm, friction=True).true_parameters
    remainders, expected = [], []
    for i in range(300, len(log.time), 4):
        t, q, qd = log.time[i], np.asarray(log.position[i]), np.asarray(log.velocity[i])
        volts = controller.update(_measurement(controller.robot, t, q, qd),
                                  controller.reference(t), PERIOD)
        qdd = np.linalg.solve(arm.mass_matrix(q), volts * controller.input_per_volt
                              - arm.inverse_dynamics(q, qd, np.zeros(n)) - arm.damping @ qd)
        ref = controller.reference(t)
        e = np.r_[q - ref.position, qd - ref.velocity]
        r = e[n:] + lam * e[:n]
        r_dot = qdd - ref.acceleration + lam * e[n:]
        M = arm.mass_matrix(q)
        M_dot = (arm.mass_matrix(q + 1e-6 * qd) - arm.mass_matrix(q - 1e-6 * qd)) / 2e-6
        V_dot = r @ M @ r_dot + 0.5 * r @ M_dot @ r + 2 * e[:n] @ (lam * k * e[n:])
        # the motors' B r is dissipated too (eq 89 with B): add it back to isolate w^T(...)
        remainders.append(V_dot + e @ Q @ e + r @ arm.damping @ r)
        w = controller.regressor.matrix(q, qd, ref.velocity - lam * e[:n],
                                        ref.acceleration - lam * e[n:]).T @ r
        expected.append(w @ (theta_tilde + theory.robust_correction(w, rho, eps)))
    print(f"max V' + e^T Q e + r^T B r along the run {max(remainders):.4g} "
          f'(eps rho / 4 = {eps * rho / 4:.4g})')
    assert remainders == pytest.approx(expected, rel=1e-5, abs=1e-6 * np.abs(expected).max())
    assert max(remainders) <= eps * rho / 4 and max(remainders) > 0.0


def test_gains_are_checked_as_a_whole_at_the_plants_period():
    """Lambda, K positive definite; the closed loop sampled every 1 ms stable (refused gains
    really limit-cycle on the plant); the robust boundary layer's gain counted too."""
    _, controller = build(_scenario('two_link_passivity'))
    with pytest.raises(GainError, match=r'Lambda=diag\(0, 20\) is not positive definite '
                                        r'\(joint1: 0 <= 0\)'):
        controller.set_parameters({'lam': [0.0, 20.0]})
    with pytest.raises(GainError, match=r'K=diag\(10, 0\) is not positive definite '
                                        r'\(joint2: 0 <= 0\)'):
        controller.set_parameters({'k': [10.0, 0.0]})
    with pytest.raises(GainError, match='k=-1 is below the minimum 0'):
        controller.set_parameters({'k': [-1.0]})
    with pytest.raises(GainError, match=r"passivity joint2: lam=20, k=35 .* sampled every "
                                        r"0.001 s \(the plant's control period\) it is unstable"):
        controller.set_parameters({'k': [10.0, 35.0]})
    with pytest.raises(GainError, match=r'robust passivity \(boundary layer rho/eps=0.2\) '
                                        'joint2'):
        controller.set_parameters({'law': 'robust', 'rho': 0.2, 'epsilon': 1.0})
    assert controller.values['lam'] == [20.0, 20.0] and controller.values['k'] == [10.0, 2.0]
    assert controller.values['law'] == 'slotine_li' and not controller.robust
    controller.set_parameters({'law': 'robust'})  # rho/eps = 0.04: joint2's gain 2 + 7.9
    assert controller.robust
    assert "joint2: poles -20 (Lambda) and -(k' + b)/m" in '\n'.join(controller.analysis())
    with pytest.raises(GainError, match=r'robust passivity \(boundary layer rho/eps=0.04\)'):
        controller.set_parameters({'k': [10.0, 30.0]})
    controller.set_parameters({'law': 'slotine_li', 'k': [10.0, 30.0]})
    assert controller.k.tolist() == [10.0, 30.0] and not controller.robust

    def hold(k2, allow=False):
        """Hold q = 0 (joint 2 at its least inertia) from q2 = 0.01 for 0.6 s."""
        return run(_scenario('two_link_passivity', sim={'initial_position': [0.0, 0.01]},
                             controller={'k': [10.0, k2], 'allow_unstable': allow,
                                         'reference.type': 'constant'}), 0.6)
    accepted, refused = hold(30.0), hold(35.0, allow=True)
    count = 2 * np.pi / (4096 * 100)
    assert np.abs(np.asarray(accepted.position)[-100:]).max() <= 2 * count
    assert np.abs(np.asarray(refused.command)[-100:, 1]).max() == 12.0  # chatters at V_max
    assert np.abs(np.asarray(refused.position)[-100:, 1]).max() > 20 * count
