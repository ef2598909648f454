"""CHECKLIST 3.4-3.8 on the full MuJoCo plant (motor L, quantised encoder, real gear).

Every number is predicted from the nominal eq-16 model the controller derives from the MJCF
(J = J_m + J_l / r^2, B = B_m + K_b K_m / R + B_l / r^2) and compared with a simulation.
Tolerances: the motor's L (0.1 ms) and the encoder quantum (2 pi / 4096 = 1.5 mrad at the
motor shaft) move steady states by well under 1 %, so steady-state claims are checked to 1 %
(or to two encoder counts where the prediction is zero); rates of growth/decay to 15 %.
"""

import numpy as np
import pytest

from robot_control import analysis
from robot_control.controllers import JointPID
from robot_control.errors import GainError
from robot_control.joint_model import ReducedJointModel
from robot_control.runner import run, run_parameters
from robot_control.scenario import load_scenario, parse_scenario

from conftest import CONFIG

COUNT = 2 * np.pi / 4096  # one encoder count at the motor shaft [rad]
R_GEAR = 100.0


def pid_scenario(duration_params=None, sim=None, **gains):
    return parse_scenario({
        'sim_bridge': {'ros__parameters': {'robot': 'single_link', 'gravity': False,
                                           **(sim or {})}},
        'joint_pid_controller': {'ros__parameters': gains}})


def motor_error(log):
    """theta_d - theta at the motor shaft per tick (notes' e)."""
    data = log.arrays()
    return R_GEAR * (data['desired'][:, 0] - data['position'][:, 0])


@pytest.fixture(scope='module')
def nominal():
    from sim_bridge.robots import build_robot
    _, robot = build_robot('single_link', {'gravity': False})
    controller = JointPID(robot)
    model = controller.nominal_models(controller.values)[0]
    return model.inertia, model.damping


def test_nominal_model_is_eq_16_from_the_mjcf(nominal):
    J, B = nominal
    # RE 25 + 0.5 kg, 0.2 m link through 100:1
    assert J == pytest.approx(1.03e-6 + (0.5 * 0.2**2 / 3) / R_GEAR**2, rel=1e-3)
    assert B == pytest.approx(0.02343**2 / 2.18 + 0.001 / R_GEAR**2, rel=1e-3)


def test_p_control_step_disturbance_error_is_plus_d_over_kp(nominal):
    """J theta'' + B theta' = u - d, d = +tau_l / r: e_ss = +D / k_p (the notes say -)."""
    tau_l, k_p = 0.3, 0.003
    scenario = pid_scenario(sim={'load_torque': [tau_l]}, k_p=[k_p], k_i=[0.0],
                            **{'reference.type': 'constant'})
    log = run(scenario, 0.6)
    e_ss = motor_error(log)[-1]
    assert e_ss == pytest.approx(+(tau_l / R_GEAR) / k_p, rel=0.01)  # +1 rad at the motor
    assert e_ss > 0


@pytest.mark.parametrize('k_d', [0.0, 1e-4])
def test_pd_ramp_error_is_b_plus_kd_omega_over_kp(nominal, k_d):
    J, B = nominal
    k_p, slope = 0.003, 0.5  # joint rad/s -> Omega = 50 rad/s at the motor
    scenario = pid_scenario(k_p=[k_p], k_d=[k_d], **{'reference.type': 'ramp',
                                                    'reference.amplitude': [slope]})
    e_ss = motor_error(run(scenario, 1.0))[-1]
    predicted = analysis.steady_state_error(J, B, k_p, k_d, reference='ramp',
                                            reference_amplitude=slope * R_GEAR)
    assert predicted == pytest.approx((B + k_d) * slope * R_GEAR / k_p)
    assert e_ss == pytest.approx(predicted, rel=0.01)


def test_pid_removes_step_reference_and_step_disturbance_error():
    scenario = pid_scenario(sim={'load_torque': [0.3], 'load_torque_step_time': 0.5},
                            k_p=[0.003], k_i=[0.2],
                            **{'reference.amplitude': [0.1], 'reference.start_time': 0.05})
    error = motor_error(run(scenario, 3.0))
    assert abs(error[500]) > 0.5  # just after the load step the P part alone would leave 1 rad
    # zero up to the encoder: the integrator dithers by a count or two around the target
    assert np.abs(error[-200:]).max() <= 3 * COUNT
    assert abs(error[-200:].mean()) <= 1.5 * COUNT


def sampled_rate(model, k_p, k_i, dt=1e-3):
    """Largest Re of log(z)/dt of the digital loop: the rate a 1 kHz PID really has."""
    phi = JointPID.sampled_loop(model, k_p, 0.0, k_i, dt, 0.0)
    z = np.linalg.eigvals(phi)
    return float(np.max(np.log(z[np.abs(z) > 1e-12].astype(complex)).real) / dt)


def oscillation_rate(error):
    t = np.arange(error.size) * 1e-3
    peaks = [k for k in range(1, error.size - 1)
             if t[k] > 0.3 and abs(error[k]) >= abs(error[k - 1]) and
             abs(error[k]) > abs(error[k + 1]) and abs(error[k]) > 5 * COUNT]
    return np.polyfit(t[peaks], np.log(np.abs(error[peaks])), 1)[0]


@pytest.mark.parametrize('fraction', [0.8, 1.1])
def test_ki_bound_on_the_plant_matches_the_sampled_loop(nominal, fraction):
    """Near k_I,crit the oscillation decays / grows at the rate of the 1 kHz sampled loop.

    The continuous bound (eq 30) is k_I,crit = k_p B / J; sampling at 1 kHz (ZOH plus the
    forward-Euler integral) moves the largest real part by about +0.8 1/s, so the digital
    loop already grows at 0.9 k_I,crit -- which is why the controller checks both.
    """
    J, B = nominal
    k_p = 0.003
    k_i = fraction * analysis.pid_stability_bound(J, B, k_p, 0.0)
    model = ReducedJointModel(J, B, R_GEAR, 0.02343 / 2.18)
    predicted = sampled_rate(model, k_p, k_i)
    continuous = analysis.closed_loop_poles(analysis.pid_char(J, B, k_p, 0.0, k_i)).real.max()
    assert predicted > continuous  # sampling destabilises
    scenario = pid_scenario(k_p=[k_p], k_i=[k_i], allow_unstable=True,
                            **{'reference.amplitude': [0.003]})
    rate = oscillation_rate(motor_error(run(scenario, 2.5)))
    assert np.sign(rate) == np.sign(predicted)
    # within 0.35 1/s, i.e. 1 % of the 40 rad/s oscillation (L, quantisation)
    assert rate == pytest.approx(predicted, abs=0.35)


def test_sampled_loop_check_refuses_what_routh_accepts(nominal):
    from sim_bridge.robots import build_robot
    _, robot = build_robot('single_link', {'gravity': False})
    J, B = nominal
    k_i = 0.95 * analysis.pid_stability_bound(J, B, 0.003, 0.0)
    with pytest.raises(GainError, match=r'pass Routh-Hurwitz .* but the loop sampled every '
                                        r"0.001 s \(the plant's control period\) is unstable"):
        JointPID(robot, {'k_p': [0.003], 'k_i': [k_i]})
    # the check is at the plant's period: a 10 kHz plant accepts the same gains
    _, fast = build_robot('single_link', {'gravity': False, 'control_period': 1e-4})
    JointPID(fast, {'k_p': [0.003], 'k_i': [k_i]})


def test_a_gain_stable_at_1_ms_is_refused_on_a_5_ms_plant():
    """The sample time comes from the plant, not from a parameter of the controller."""
    from robot_control.runner import build
    from robot_control.scenario import load_scenario
    scenario = run_parameters(load_scenario(CONFIG / 'pid_step.yaml'),
                              controller={'k_i': [0.3]})
    _, controller = build(scenario)  # fine at 1 ms
    assert controller.robot.control_period == 0.001
    slow = run_parameters(scenario, sim={'control_period': 0.005})
    with pytest.raises(GainError, match=r"sampled every 0.005 s \(the plant's control period\) "
                                        r'is unstable'):
        build(slow)


def test_gain_above_the_bound_is_refused_with_the_bound_and_nothing_changes():
    from sim_bridge.robots import build_robot
    _, robot = build_robot('single_link', {'gravity': False})
    checklist = {'model.inertia': [0.01], 'model.damping': [0.1], 'k_p': [2.0],
                 'k_d': [0.05], 'k_i': [20.0]}
    controller = JointPID(robot, checklist)
    before = dict(controller.values)
    with pytest.raises(GainError, match=r'^k_i=35 exceeds k_p\(B\+k_d\)/J=30 '):
        controller.set_parameters({'k_i': 35})
    assert controller.values == before
    with pytest.raises(GainError, match=r'k_p=-1 is below the minimum 0'):
        controller.set_parameters({'k_p': -1.0, 'k_i': 10.0})
    assert controller.values == before
    controller.set_parameters({'k_i': 35, 'allow_unstable': True})
    assert controller.values['k_i'] == [35.0]


def test_feedforward_with_derivative_on_error_tracks_a_sine():
    """F = 1/G (u_ff = J theta_d'' + B theta_d', PD on e): e -> 0; on measurement k_d theta_d'
    is left over. On the plant the residual comes from L and the encoder."""
    common = {'k_p': [0.003], 'k_d': [1e-4], 'reference.type': 'sine',
              'reference.amplitude': [0.2], 'reference.frequency': 1.0}
    errors = {}
    for label, extra in {'ff_error': {'feedforward': True, 'derivative_on': 'error'},
                         'ff_measurement': {'feedforward': True},
                         'none': {}}.items():
        errors[label] = np.abs(motor_error(run(pid_scenario(**common, **extra), 2.0))[1000:])
    assert errors['ff_error'].max() < 5 * COUNT
    assert errors['ff_error'].max() < 0.05 * errors['none'].max()
    # derivative on measurement: residual amplitude |k_d j w Theta_d / Delta(j w)| (analysis)
    assert errors['ff_measurement'].max() > 10 * errors['ff_error'].max()


def test_windup_adds_overshoot_and_anti_windup_removes_it():
    base = load_scenario(CONFIG / 'pid_windup.yaml')
    overshoot = {}
    for strategy in ('none', 'clamping', 'conditional', 'back_calculation'):
        scenario = parse_scenario({'sim_bridge': {'ros__parameters': dict(base.sim)},
                                   'joint_pid_controller': {'ros__parameters': {
                                       **base.controller, 'anti_windup': strategy}}})
        log = run(scenario, 1.5)
        data = log.arrays()
        assert np.abs(data['command']).max() == pytest.approx(12.0)  # it does saturate
        overshoot[strategy] = data['position'][:, 0].max() - 1.0
    assert overshoot['none'] > 0.5
    for strategy in ('clamping', 'conditional', 'back_calculation'):
        assert overshoot[strategy] < 0.5 * overshoot['none'], overshoot


def test_saturation_increases_rise_time():
    def rise_time(limit):
        scenario = pid_scenario(sim={'voltage_limit': limit}, k_p=[0.003],
                                **{'reference.amplitude': [0.5], 'reference.start_time': 0.0})
        position = run(scenario, 0.6).arrays()['position'][:, 0]
        return np.argmax(position > 0.9 * 0.5) * 1e-3
    assert rise_time(3.0) > 1.5 * rise_time(48.0)


def test_ramp_faster_than_top_speed_diverges_linearly():
    top_speed = 12.0 / 0.02343 / R_GEAR  # V_max / K_b at the motor, ~5.12 rad/s at the joint
    slope = 8.0
    scenario = pid_scenario(k_p=[0.003], **{'reference.type': 'ramp',
                                            'reference.amplitude': [slope]})
    data = run(scenario, 0.6).arrays()
    error = data['desired'][:, 0] - data['position'][:, 0]
    growth = np.polyfit(np.arange(300, 600) * 1e-3, error[300:600], 1)[0]
    assert growth == pytest.approx(slope - top_speed, rel=0.02)


def test_gain_changes_are_bumpless():
    from sim_bridge.plant import Plant
    plant = Plant({'robot': 'single_link', 'gravity': False})
    controller = JointPID(plant.description, {'k_p': [0.003], 'k_i': [0.2],
                                              'reference.amplitude': [0.02]})
    for _ in range(200):
        sample = plant.measure()
        plant.command(controller.update(sample, controller.reference(sample.time), 1e-3))
        plant.step()
    sample = plant.measure()
    reference = controller.reference(sample.time)
    snapshot = (controller.integral.copy(), controller.derivative.copy())

    def output_with(changes):
        controller.integral, controller.derivative = (a.copy() for a in snapshot)
        saved = dict(controller.values)
        if changes:
            controller.set_parameters(changes)
        volts = controller.update(sample, reference, 1e-3)[0]
        controller.values = saved
        controller.configure(saved)
        return volts
    base = output_with({})
    assert output_with({'k_i': [0.35]}) == pytest.approx(base, abs=1e-12)  # I holds k_i e
    error = controller.last_state['error'][0]
    jump = output_with({'k_p': [0.004]}) - base
    assert jump == pytest.approx(0.001 * error / controller.torque_per_volt[0], rel=1e-9)


def test_sampled_loop_tends_to_the_continuous_poles_as_dt_shrinks(nominal):
    J, B = nominal
    k_p, k_d, k_i = 0.003, 1e-4, 0.3
    model = ReducedJointModel(J, B, R_GEAR, 0.02343 / 2.18)
    continuous = analysis.closed_loop_poles(analysis.pid_char(J, B, k_p, k_d, k_i)).real.max()
    gaps = []
    for dt in (1e-3, 1e-4, 1e-5):
        z = np.linalg.eigvals(JointPID.sampled_loop(model, k_p, k_d, k_i, dt, 0.0))
        z = z[np.abs(z) > 1e-9]
        dominant = np.max(np.log(z.astype(complex)).real / dt)
        gaps.append(abs(dominant - continuous))
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 0.01 * abs(continuous) + 1e-3


def _step(seconds, **values):
    """A 0.01 rad step at the joint (1 rad at the motor: no saturation) on the single link."""
    scenario = pid_scenario(**values, **{'reference.type': 'step', 'reference.amplitude': [0.01],
                                         'reference.start_time': 0.0})
    log = run(scenario, seconds)
    return np.asarray(log.time), np.asarray(log.position)[:, 0], scenario


def _sampled_poles(scenario):
    """The dominant poles of the digital loop as JointPID runs it (its sampled_loop: ZOH,
    count-difference velocity), as s = log(z)/dt; and the law's gains and nominal model."""
    from robot_control.runner import build
    _, controller = build(scenario)
    k_p, k_d, k_i = (g[0] for g in controller.gains(controller.values))
    model = controller.nominal_models(controller.values)[0]
    z = np.linalg.eigvals(JointPID.sampled_loop(model, k_p, k_d, k_i, 1e-3, 0.0))
    z = z[np.argsort(-np.abs(z))][:2].astype(complex)
    return np.log(z) / 1e-3, (k_p, k_d), model


def test_p_control_poles_measured_on_the_plant_are_those_of_js2_bs_kp(nominal):
    """§3.4: u = k_p (theta_d - theta) closes J s^2 + B s + k_p: k_p = 0.003 on the single
    link gives the real poles -13.06 and -135.4 1/s (omega_n^2 = k_p/J their product, -B/J
    their sum). Fitted to the step response of JointPID on the MuJoCo plant: the slow pole
    within 2 % of them and of the digital loop's (JointPID.sampled_loop; measured +0.8 %),
    the fast one, a 30 ms transient the fit sees less well, within 10 % (measured -6.9 %).
    k_p halved or doubled moves the slow pole by 50 % or more."""
    from scipy.optimize import curve_fit
    J, B = nominal
    k_p = 0.003
    t, y, scenario = _step(0.5, k_p=[k_p], k_d=[0.0], k_i=[0.0])
    poles = np.sort(np.roots([J, B, k_p]).real)
    assert poles == pytest.approx([-135.4, -13.06], abs=0.05)
    assert np.prod(poles) == pytest.approx(k_p / J) and np.sum(poles) == pytest.approx(-B / J)

    def free(t, a, p1, b, p2):
        return a * np.exp(p1 * t) + b * np.exp(p2 * t)
    late = t > 0.002
    fit = curve_fit(free, t[late], 0.01 - y[late], p0=[0.01, -10.0, -0.002, -100.0])[0]
    measured = np.sort([fit[1], fit[3]])
    sampled = np.sort(_sampled_poles(scenario)[0].real)
    print('P control poles [1/s]: continuous', poles, 'digital loop', sampled, 'measured',
          measured)
    assert measured[1] == pytest.approx(poles[1], rel=0.02)
    assert measured[1] == pytest.approx(sampled[1], rel=0.02)
    assert measured[0] == pytest.approx(poles[0], rel=0.1)


def test_pd_design_omega_n_and_zeta_measured_on_the_plants_step_response():
    """§3.5: design.omega_n = 40, design.zeta = 0.5 (k_p = J omega_n^2, k_d = 2 zeta omega_n J
    - B, derivative on the measurement so theta/theta_d = k_p / (J s^2 + (B + k_d) s + k_p))
    on the MuJoCo plant: zeta from the overshoot, omega_n from the peak time of JointPID's
    step response -- within 5 % and 10 % of the design (measured -3.9 %, -6.4 %: the 1 ms
    hold and the count-difference velocity), within 3 % of the digital loop's (JointPID's
    sampled_loop: 37.95, 0.466; measured +1.3 %, +0.4 %). k_p off by 2 moves omega_n by 41 %."""
    t, y, scenario = _step(0.4, **{'design.omega_n': [40.0], 'design.zeta': [0.5],
                                   'derivative_on': 'measurement'})
    peak = int(np.argmax(y))
    i = slice(peak - 1, peak + 2)  # the peak time between samples: a parabola through three
    a, b, _ = np.polyfit(t[i] - t[peak], y[i], 2)
    peak_time, peak_value = t[peak] - b / (2 * a), np.polyval([a, b, _], -b / (2 * a))
    log_overshoot = np.log(peak_value / y[-1] - 1.0)
    zeta = -log_overshoot / np.sqrt(np.pi**2 + log_overshoot**2)
    omega_n = np.pi / (peak_time * np.sqrt(1 - zeta**2))
    sampled, _, _ = _sampled_poles(scenario)
    print(f'omega_n, zeta: designed 40, 0.5; digital loop {abs(sampled[0]):.4g}, '
          f'{-sampled[0].real / abs(sampled[0]):.3g}; measured {omega_n:.4g}, {zeta:.3g}')
    assert y[-1] == pytest.approx(0.01, rel=0.01)
    assert omega_n == pytest.approx(40.0, rel=0.05) and zeta == pytest.approx(0.5, rel=0.1)
    assert omega_n == pytest.approx(abs(sampled[0]), rel=0.03)
    assert zeta == pytest.approx(-sampled[0].real / abs(sampled[0]), rel=0.03)
