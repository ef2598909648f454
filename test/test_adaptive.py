"""Adaptive control (notes §5.6, §5.7.2, CHECKLIST): the checklist pendulum on the rigid model,
the Lyapunov functions of eqs 80 and 94, and the two-link arm with a 30 % payload error on
the full motor plant."""

import dataclasses

import numpy as np
import pytest

from robot_control.analysis import multivariable as theory
from robot_control.controllers import CONTROLLERS
from robot_control.controllers.adaptive import AdaptiveController
from robot_control.errors import ConfigError, GainError
from robot_control.replay import robot_description
from robot_control.runner import run, run_parameters
from robot_control.scenario import load_scenario
from robot_control.signals import Measurement
from sim_bridge.robots import build_robot

from conftest import CONFIG

G = 9.81
ML2, B, MGL = 0.5, 0.2, 3.0  # CHECKLIST §5.7.2: (m l^2, b, m g l)
DT = 1e-3


def _pendulum():
    """The checklist pendulum as a robot the controllers load: a point mass m at l below the
    pivot, b at the joint, and a unit 'motor' (1 V = 1 N.m, no back-EMF) so u = V."""
    ml = MGL / G
    mjcf = (f'<mujoco model="pendulum"><compiler angle="radian"/><worldbody><body name="link1">'
            f'<inertial pos="0 0 {-ML2 / ml}" mass="{ml * ml / ML2}" diaginertia="1e-12 1e-12 '
            f'1e-12"/><joint name="joint1" axis="0 1 0"/></body></worldbody></mujoco>')
    _, single = build_robot('single_link', {'gravity': True})
    motor = dataclasses.replace(single.motors[0], resistance=1.0, torque_constant=1.0,
                                back_emf_constant=0.0, viscous_friction=0.0, gear_ratio=1.0,
                                voltage_limit=1e6, rotor_inertia=0.0)
    return dataclasses.replace(single, name='pendulum', mjcf=mjcf, motors=(motor,),
                               reflected_rotor_inertia={}, joint_damping={'joint1': B})


def _rigid_run(controller, seconds):
    """ml^2 q'' + b q' + mgl sin q = u, u held over each 1 ms (RK4); per tick (t, q~, q~',
    theta_hat)."""
    def f(x, u):
        return np.array([x[1], (u - B * x[1] - MGL * np.sin(x[0])) / ML2])
    x, rows, u = np.zeros(2), [], 0.0
    for k in range(int(round(seconds / DT))):
        t = k * DT
        # the drive applied the last output (a measurement says so: else the law holds theta_hat)
        sample = Measurement(t, ('joint1',), x[:1].copy(), x[1:].copy(), np.zeros(1),
                             np.zeros(1), np.array([u]), None)
        reference = controller.reference(t)
        u = float(controller.step(sample, reference, DT)[0])
        rows.append((t, x[0] - reference.position[0], x[1] - reference.velocity[0],
                     controller.theta_hat.copy()))
        k1 = f(x, u)
        k2 = f(x + DT / 2 * k1, u)
        k3 = f(x + DT / 2 * k2, u)
        x = x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + DT * k3, u))
    return rows


def _continuous_eq_95(lam: float, k: float, gamma: float, seconds: float):
    """The checklist pendulum under eq 95 integrated as one ODE (no hold, no Euler step):
    Y = [a, v, sin q] on theta = (ml^2, b, mgl), u = Y theta_hat - K r, theta_hat' =
    -Gamma^-1 Y^T r, q_d = sin t. The largest |q~| over the last 10 s and theta_hat at the end."""
    from scipy.integrate import solve_ivp

    def rhs(t, x):
        q, qd, theta = x[0], x[1], x[2:]
        error, error_dot = q - np.sin(t), qd - np.cos(t)
        v, a = np.cos(t) - lam * error, -np.sin(t) - lam * error_dot
        r = error_dot + lam * error
        Y = np.array([a, v, np.sin(q)])
        u = Y @ theta - k * r
        return np.concatenate([[qd, (u - B * qd - MGL * np.sin(q)) / ML2], -gamma * Y * r])
    times = np.linspace(seconds - 10.0, seconds, 10001)
    solution = solve_ivp(rhs, (0.0, seconds), np.zeros(5), t_eval=times, rtol=1e-8,
                         atol=1e-10)
    return np.abs(solution.y[0] - np.sin(times)).max(), solution.y[2:, -1]


SINE = {'reference.type': 'sine', 'reference.amplitude': [1.0], 'reference.frequency': 1.0,
        'reference.start_time': 0.0}


def test_checklist_pendulum_passivity_adaptive_bound_and_eq_94():
    """§5.7.2: Lambda = 5, K = 10, Gamma^-1 = 5 I on (ml^2, b, mgl), theta_hat(0) = 0, q_d = sin t:
    |q~| < 0.018 over 50-60 s, theta_hat bounded but not convergent; V of eq 94 never grows."""
    # theta here is (I_yy, b, m c_z) with m c_z = -mgl/g: Gamma^-1 = 5/g^2 on it is 5 on mgl
    controller = AdaptiveController(_pendulum(), {
        'law': 'passivity', 'lam': [5.0], 'k': [10.0], 'estimate.start': 'zero',
        'estimate': ['link1.I_yy', 'joint1.friction', 'link1.mc_z'],
        'adaptation_gain': [5.0, 5.0, 5.0 / G**2], **SINE})
    truth = controller.regressor.true_parameters[controller.split.estimated]
    assert truth == pytest.approx([ML2, B, -MGL / G])
    rows = _rigid_run(controller, 60.0)
    late = max(abs(e) for t, e, _, _ in rows if t >= 50.0)
    assert late < 0.018
    # the checklist's bound has 15x slack (0.0012 measured): against an independent
    # continuous-time integration of eq 95 in (ml^2, b, mgl) -- the law written out here --
    # the project's 1 ms run agrees within 2 %, and halving K or Lambda moves it by ~70 %
    oracle_late, oracle_theta = _continuous_eq_95(lam=5.0, k=10.0, gamma=5.0, seconds=60.0)
    assert late == pytest.approx(oracle_late, rel=0.02)
    assert np.array(rows[-1][3]) * [1.0, 1.0, -G] == pytest.approx(oracle_theta, abs=0.02)
    theta = np.array([r[3] for r in rows]) * [1.0, 1.0, -G]  # as (ml^2, b, mgl)
    assert np.abs(theta).max() < 10.0  # bounded
    assert np.abs(theta[-1] - [ML2, B, MGL]).max() > 0.5  # and not the truth: no PE needed
    gamma = np.array([5.0, 5.0, 5.0 / G**2])
    V = np.array([0.5 * ML2 * (ed + 5.0 * e)**2 + 5.0 * 10.0 * e * e
                  + 0.5 * np.sum((th - truth)**2 / gamma) for _, e, ed, th in rows])
    assert np.diff(V).max() <= 1e-6 * V[0]  # theta~ does not vanish, so neither does V


def test_adaptive_inverse_dynamics_eq_80_never_grows_and_the_error_vanishes():
    """§5.6 on the rigid pendulum with a model 30 % light: V = e^T P e + theta~^T Gamma theta~
    does not grow (to the discretisation), e -> 0, theta_hat stays bounded."""
    controller = AdaptiveController(_pendulum(), {
        'law': 'inverse_dynamics', 'kp': [25.0], 'kd': [10.0], 'Q': [25.0, 1.0],
        'estimate': ['link1.I_yy', 'link1.mc_z'], 'adaptation_gain': [20.0, 20.0 / G**2],
        'model.mass_scale': 0.7, **SINE})
    truth = np.array([ML2, -MGL / G])
    assert controller.theta_hat == pytest.approx(0.7 * truth, rel=1e-6)
    rows = _rigid_run(controller, 10.0)
    P = theory.lyapunov_matrix(theory.error_dynamics(np.array([[25.0]]), np.array([[10.0]])),
                               np.diag([25.0, 1.0]))
    gamma = np.array([20.0, 20.0 / G**2])
    V = np.array([np.array([e, ed]) @ P @ np.array([e, ed])
                  + np.sum((th - truth)**2 / gamma) for _, e, ed, th in rows])
    assert np.diff(V).max() <= 1e-3 * V[0]
    window = [max(abs(e) for t, e, _, _ in rows if a <= t < a + 2.0) for a in (0.0, 8.0)]
    assert window[1] < 0.25 * window[0]  # e -> 0 (Barbalat: not exponentially)
    assert np.abs(np.array([r[3] for r in rows])).max() < 5.0 * np.abs(truth).max()


def _steady_rms(scenario, seconds):
    states = []
    log = run(scenario, seconds, on_tick=lambda plant, c, k: states.append(
        c.theta_hat.copy() if hasattr(c, 'theta_hat') else np.zeros(0)))
    error = np.asarray(log.position) - np.asarray(log.desired)
    last_period = int(round(2 * np.pi / 3.0 / DT))  # reference.frequency 3 rad/s
    return np.sqrt((error[-last_period:]**2).mean(axis=0)), states[-1]


@pytest.mark.parametrize('law, gain', [('passivity', 2.0), ('inverse_dynamics', 5.0)])
def test_two_link_payload_error_is_learned_with_noise_on(law, gain):
    """30 % payload error (0.5 kg carried, 0.35 kg believed), encoder quantisation and seeded
    current noise: the steady error is >= 5x below computed torque's with the wrong model, and
    the payload mass is learned within 5 %."""
    noisy = {'current_noise': 0.01, 'seed': 3}
    reference, _ = _steady_rms(run_parameters(load_scenario(
        CONFIG / 'two_link_payload_computed_torque.yaml'), sim=noisy), 5.0)
    scenario = run_parameters(load_scenario(CONFIG / 'two_link_payload_adaptive.yaml'),
                              sim=noisy, controller={'law': law, 'adaptation_gain': [gain]})
    rms, theta = _steady_rms(scenario, 5.0)
    assert np.all(rms * 5.0 < reference), (rms, reference)
    robot = robot_description(scenario)
    controller = CONTROLLERS['adaptive_controller'](robot, scenario.controller)
    assert controller.estimated_names[0] == 'tool.m'
    true_mass = controller.theta_hat[0] + 0.15  # the model believes 0.15 kg less
    assert theta[0] == pytest.approx(true_mass, rel=0.05)


def test_without_excitation_the_estimate_stays_bounded_and_projection_keeps_it_physical():
    hold = {'reference.type': 'constant', 'adaptation_gain': [200.0]}  # 100x the scenario's
    scenario = run_parameters(load_scenario(CONFIG / 'two_link_payload_adaptive.yaml'),
                              controller=hold)
    states = []
    run(scenario, 1.5, on_tick=lambda plant, c, k: states.append(c.theta_hat.copy()))
    theta = np.array(states)
    assert np.isfinite(theta).all()
    assert theta[:, 0].min() >= 0.0 and theta[:, 0].max() <= 20.0  # estimate.max_mass
    assert np.all(np.abs(theta[:, 1:]) <= 0.5 * theta[:, :1] + 1e-12)  # |m c| <= m r


def test_gains_and_estimates_are_checked_and_reset_restores_the_model():
    scenario = load_scenario(CONFIG / 'two_link_payload_adaptive.yaml')
    robot = robot_description(scenario)
    controller = CONTROLLERS['adaptive_controller'](robot, scenario.controller)
    before = dict(controller.values)
    for change, reason in (({'adaptation_gain': [-1.0]}, 'below the minimum'),
                           ({'adaptation_gain': [1.0, 2.0, 3.0]}, '3 values for 2 estimated'),
                           ({'lam': [0.0]}, 'Lambda=diag'), ({'k': [-1.0, 1.0]}, 'below')):
        with pytest.raises(GainError, match=reason):
            controller.set_parameters(change)
        assert controller.values == before
    with pytest.raises(Exception, match="no parameter 'tool.mass'"):
        CONTROLLERS['adaptive_controller'](robot, {**scenario.controller,
                                                   'estimate': ['tool.mass']})
    # issue 26: a name twice would count its column twice in the model; none is an error too
    for estimate, reason in ((['tool.m', 'tool.m'], 'tool.m given more than once'),
                             ([], 'name at least one parameter')):
        with pytest.raises(ConfigError, match=reason):
            CONTROLLERS['adaptive_controller'](robot, {**scenario.controller,
                                                       'estimate': estimate})
    model = controller.theta_hat.copy()
    controller.theta_hat = model + 1.0
    controller.reset()
    assert np.array_equal(controller.theta_hat, model)
    reference = controller.reference(0.0)
    sample = Measurement(0.0, robot.measured_names, np.array([0.3, -0.3]), np.zeros(2),
                         np.zeros(2), np.zeros(2), np.zeros(2), None)
    bad = dataclasses.replace(reference, velocity=np.array([np.nan, 0.0]))
    controller.update(sample, bad, DT)  # a non-finite regressor freezes adaptation
    assert controller.frozen_steps == 1 and np.array_equal(controller.theta_hat, model)


def test_a_reset_mid_run_changes_the_command_by_what_the_law_implies():
    """Resetting theta_hat changes u by Y (theta_model - theta_hat) and nothing else."""
    from robot_control.runner import build
    plant, controller = build(load_scenario(CONFIG / 'two_link_payload_adaptive.yaml'))
    for _ in range(1500):
        sample = plant.measure()
        plant.command(controller.step(sample, controller.reference(sample.time), DT))
        plant.step()
    sample = plant.measure()
    reference = controller.reference(sample.time)
    learned, previous = controller.theta_hat.copy(), controller._previous_qd
    assert np.abs(learned - controller.theta_model).max() > 0.05  # it did learn
    kept = controller.update(sample, reference, DT)
    controller.theta_hat, controller._previous_qd = learned, previous
    controller.reset()
    after = controller.update(sample, reference, DT)
    q, qd = controller.joint_positions(sample)
    error = q - reference.position
    v = reference.velocity - controller.lam * error
    a = reference.acceleration - controller.lam * (qd - reference.velocity)
    _, Y = controller.split(q, qd, v, a)
    predicted = Y @ (controller.theta_model - learned) / controller.input_per_volt
    np.testing.assert_allclose(after - kept, predicted, rtol=1e-9, atol=1e-12)


def test_the_run_log_and_the_plot_show_the_estimate_next_to_the_truth(tmp_path):
    from robot_control.plotting import plot_run
    log = run(load_scenario(CONFIG / 'two_link_payload_adaptive.yaml'), 0.2)
    assert log.estimate_names == ('tool.m', 'tool.mc_x')
    assert log.estimate_truth == pytest.approx([0.501, 0.0])  # the plant's, not the model's
    assert np.asarray(log.estimate).shape == (200, 2)
    assert plot_run(log, tmp_path / 'run.png').stat().st_size > 10_000


def _plant_lyapunov(sim, seconds=2.0):
    """V of eq 94 along a run on the full motor plant, with the plant's true M and theta."""
    from robot_control.dynamics import RigidBodyDynamics
    from robot_control.runner import build
    scenario = run_parameters(load_scenario(CONFIG / 'two_link_payload_adaptive.yaml'), sim=sim)
    rows = []

    def record(plant, c, k):  # the state of tick k - 1, before tick k's update
        if k:
            rows.append((plant.measure().position.copy(), c.last_state['error'].copy(),
                         c.last_state['r'].copy(), c.theta_hat.copy()))
    run(scenario, seconds, on_tick=record)
    plant, controller = build(scenario)
    true_model, truth = RigidBodyDynamics(plant.description), controller.true_values()
    lam_k = controller.lam * controller.k
    return np.array([0.5 * r @ true_model.mass_matrix(q) @ r + e @ (lam_k * e)
                     + 0.5 * np.sum((th - truth)**2 / controller.gamma)
                     for q, e, r, th in rows])


def test_on_the_motor_plant_v_grows_only_through_encoder_quantisation():
    """The law neglects the inductance and the hold: with 2^24-count encoders V of eq 94 still
    never grows on the full plant; with the real 4096 counts the count-difference velocity's
    quantisation makes it wander (about half the ticks, by < 1 % of V(0)) near 1e-5."""
    fine = _plant_lyapunov({'encoder_counts_per_rev': 2**24})
    assert np.diff(fine).max() <= 1e-9 * fine[0]
    real = _plant_lyapunov({})
    growth = np.diff(real)
    assert 0.2 < np.mean(growth > 0) < 0.8 and growth.max() < 0.01 * real[0]
    assert real[1000:].max() < 1e-3 * real[0]


def test_arm7_tracks_with_adaptation_better_than_without():
    """arm7_adaptive: 1 kg carried, 0.7 kg believed; the tool mass moves to the truth and the
    tracking error falls below the same law's with adaptation off."""
    scenario = load_scenario(CONFIG / 'arm7_adaptive.yaml')
    adapted = run(scenario, 1.5)
    frozen = run(run_parameters(scenario, controller={'adaptation_gain': [0.0]}), 1.5)
    assert np.ptp(np.asarray(frozen.estimate), axis=0).max() == 0.0  # 0 = adaptation off

    def late_rms(log):
        error = np.asarray(log.position) - np.asarray(log.desired)
        return np.sqrt((error[-500:]**2).mean())
    assert late_rms(adapted) < 0.5 * late_rms(frozen)
    mass = np.asarray(adapted.estimate)[:, 0]
    assert abs(mass[-1] - adapted.estimate_truth[0]) < 0.5 * abs(mass[0] -
                                                                adapted.estimate_truth[0])
