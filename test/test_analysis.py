"""Checklist §1-4 claims for robot_control.analysis, each reproduced numerically."""

import math
import re

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

from robot_control import analysis as an
from robot_control.errors import GainError

# The motor/load numbers used throughout §3.4-3.6 and §3.8/§4 of the checklist.
J, B, KP, KD = 0.01, 0.1, 2.0, 0.05
JL, JM, K = 0.02, 0.005, 50.0
BL, BM = 0.01, 0.002


def _all_lhp(coeffs, tol=1e-9):
    """Oracle from numpy.roots; |Re| <= tol counts as on the imaginary axis.

    Roots at ±j come back with Re ≈ ±1e-17.
    """
    return bool(np.all(np.roots(coeffs).real < -tol))


def _assert_poly_close(actual, desired, rtol=1e-10):
    """Assert coefficients equal up to rtol times the largest coefficient.

    np.poly goes through the eigenvalues, so small coefficients carry absolute errors.
    """
    desired = np.asarray(desired, dtype=float)
    np.testing.assert_allclose(actual, desired, rtol=rtol,
                               atol=rtol * np.max(np.abs(desired)))


# --------------------------------------------------------------------------------------------
# §3.3 Routh-Hurwitz
# --------------------------------------------------------------------------------------------

def _random_polynomials(rng, count):
    """Mixed families so that both Hurwitz and non-Hurwitz cases are frequent."""
    polys = []
    for i in range(count):
        degree = int(rng.integers(1, 9))
        family = i % 3
        if family == 0:                       # arbitrary signs
            c = rng.normal(size=degree + 1)
        elif family == 1:                     # positive coefficients: only Routh decides
            c = np.exp(rng.uniform(-2.0, 2.0, size=degree + 1))
        else:                                 # from roots, mostly left half plane
            roots = []
            while len(roots) < degree:
                re_part = rng.normal(-1.0, 1.0)
                if degree - len(roots) >= 2 and rng.random() < 0.6:
                    im_part = rng.uniform(0.1, 3.0)
                    roots += [complex(re_part, im_part), complex(re_part, -im_part)]
                else:
                    roots.append(re_part)
            c = np.real(np.poly(roots)) * rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 10.0)
        polys.append(c)
    return polys


def test_routh_agrees_with_numpy_roots_on_random_polynomials():
    rng = np.random.default_rng(20240611)
    n_hurwitz = n_checked = n_counted = 0
    for c in _random_polynomials(rng, 3000):
        roots = np.roots(c)
        margin = np.max(np.abs(roots.real)) * 1e-7
        if np.min(np.abs(roots.real)) < margin:      # numerically on the boundary: skip
            continue
        n_checked += 1
        result = an.routh_hurwitz(c)
        expected = bool(np.all(roots.real < 0))
        assert result.is_hurwitz == expected, c
        assert an.is_hurwitz(c) == expected
        n_hurwitz += expected
        if result.regular:
            n_counted += 1
            assert result.sign_changes == np.count_nonzero(roots.real > 0), c
            assert result.n_rhp + result.n_lhp == c.size - 1
    assert n_checked >= 2990
    assert n_hurwitz >= 700 and n_checked - n_hurwitz >= 700
    assert n_counted >= 2900


def test_routh_on_integer_polynomials_with_special_rows():
    """Small-integer coefficients hit zero first entries and zero rows often."""
    rng = np.random.default_rng(7)
    seen = {'epsilon': 0, 'auxiliary': 0}
    for _ in range(3000):
        degree = int(rng.integers(1, 9))
        c = rng.integers(-2, 3, size=degree + 1).astype(float)
        c[0] = c[0] or 1.0
        roots = np.roots(c)
        result = an.routh_hurwitz(c)
        # Repeated or imaginary-axis roots come back from numpy.roots with |Re| up to ~1e-8.
        n_imag = np.count_nonzero(np.abs(roots.real) <= 1e-5)
        n_rhp = np.count_nonzero(roots.real > 1e-5)
        assert result.is_hurwitz == (n_imag == 0 and n_rhp == 0), c
        if result.epsilon_rows:
            seen['epsilon'] += 1
        elif result.auxiliary_rows:
            seen['auxiliary'] += 1
        if result.counts_exact:
            assert (result.n_rhp, result.n_imag) == (n_rhp, n_imag), c
    assert seen['epsilon'] > 100 and seen['auxiliary'] > 50


@pytest.mark.parametrize('coeffs, rhp, imag, lhp, special', [
    # By hand: rows 1 2 1 | 1 2 | 0→ε 1 | 2−1/ε | 1 → two sign changes.
    ([1, 1, 2, 2, 1], 2, 0, 2, 'epsilon'),
    # s³+s²+s+1 = (s+1)(s²+1): row s¹ all zero, auxiliary s²+1 → marginal, not Hurwitz.
    ([1, 1, 1, 1], 0, 2, 1, 'auxiliary'),
    # (s²+4)(s+1)(s+2) = s⁴+3s³+6s²+12s+8: zero row s¹, aux 2s²+8... roots ±2j.
    ([1, 3, 6, 12, 8], 0, 2, 2, 'auxiliary'),
    # Nise ex. 6.5: s⁵+7s⁴+6s³+42s²+8s+56, zero row at s³, four imaginary-axis roots.
    ([1, 7, 6, 42, 8, 56], 0, 4, 1, 'auxiliary'),
    # (s²+1)²(s+1): repeated imaginary pair, two zero rows.
    (np.polymul(np.polymul([1, 0, 1], [1, 0, 1]), [1, 1]), 0, 4, 1, 'auxiliary'),
    # Nise ex. 6.2: s⁵+2s⁴+3s³+6s²+5s+3: zero first entry at s³, two RHP roots.
    ([1, 2, 3, 6, 5, 3], 2, 0, 3, 'epsilon'),
    # root at the origin: s(s+1)(s+2)
    ([1, 3, 2, 0], 0, 1, 2, None),
    # negative leading coefficient is normalised: −(s+1)(s+2)
    ([-1, -3, -2], 0, 0, 2, None),
])
def test_routh_special_cases(coeffs, rhp, imag, lhp, special):
    result = an.routh_hurwitz(coeffs)
    assert (result.n_rhp, result.n_imag, result.n_lhp) == (rhp, imag, lhp)
    assert result.is_hurwitz == (rhp == 0 and imag == 0)
    assert result.is_hurwitz == _all_lhp(coeffs)
    assert bool(result.epsilon_rows) == (special == 'epsilon')
    assert bool(result.auxiliary_rows) == (special == 'auxiliary')


def test_routh_epsilon_row_by_hand():
    rows = an.routh_array([1, 1, 2, 2, 1])
    eps = rows[2, 0]
    assert 0 < eps < 1e-6
    np.testing.assert_allclose(rows[3, 0], 2 - 1 / eps, rtol=1e-9)
    assert rows[4, 0] == pytest.approx(1.0)


def test_routh_reasons_name_the_failing_condition():
    assert an.routh_hurwitz([1, 1, 1, 2]).reason == (
        'first-column entry of row s^1 is -1 < 0 (a_2 a_1=1 does not exceed a_0=2)')
    assert an.routh_hurwitz([1, -1, 2]).reason.startswith('coefficient of s^1 is -1 <= 0')
    assert an.routh_hurwitz([1, 3, 2, 0]).reason.startswith('a_0=0')
    assert 'epsilon' in an.routh_hurwitz([1, 1, 2, 2, 1]).reason
    assert 'all zero' in an.routh_hurwitz([1, 1, 1, 1]).reason
    assert an.routh_hurwitz([1, 3, 3, 1]).reason.endswith('Hurwitz')


def test_explicit_degree_2_and_3_conditions_agree():
    rng = np.random.default_rng(3)
    for _ in range(500):
        for degree in (2, 3):
            c = rng.normal(size=degree + 1)
            c[1:] = np.abs(c[1:]) if rng.random() < 0.7 else c[1:]
            assert an.explicit_hurwitz(c) == an.is_hurwitz(c) == _all_lhp(c)
    with pytest.raises(ValueError):
        an.explicit_hurwitz([1, 2, 3, 4, 5])


def test_degree_one_and_marginal_cases():
    assert an.is_hurwitz([2, 1]) and an.is_hurwitz([-2, -1])
    assert not an.is_hurwitz([1, -1]) and not an.is_hurwitz([1, 0])
    assert not an.is_hurwitz([1, 0, 1])


# --------------------------------------------------------------------------------------------
# §1-2 linear stability, state feedback, transfer functions
# --------------------------------------------------------------------------------------------

def test_linear_stability_checklist_matrices():
    double_integrator = np.array([[0.0, 1.0], [0.0, 0.0]])
    oscillator = np.array([[0.0, 1.0], [-1.0, 0.0]])
    assert not an.is_lyapunov_stable(double_integrator)
    assert not an.is_asymptotically_stable(double_integrator)
    assert an.is_lyapunov_stable(oscillator)
    assert not an.is_asymptotically_stable(oscillator)
    assert an.is_asymptotically_stable([[-1.0, 5.0], [0.0, -2.0]])


def test_lyapunov_stability_compares_algebraic_and_geometric_multiplicity():
    rot = np.array([[0.0, 1.0], [-1.0, 0.0]])
    assert an.is_lyapunov_stable(np.zeros((2, 2)))                    # semisimple double 0
    assert an.is_lyapunov_stable(scipy.linalg.block_diag(rot, rot))    # semisimple ±j twice
    jordan = np.block([[rot, np.eye(2)], [np.zeros((2, 2)), rot]])     # Jordan block at ±j
    assert not an.is_lyapunov_stable(jordan)
    assert not an.is_lyapunov_stable([[0.1, 0.0], [0.0, -1.0]])


def test_double_integrator_state_feedback():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    Bv = np.array([[0.0], [1.0]])
    K = np.array([[2.0, 3.0]])
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - Bv @ K).real), [-2.0, -1.0])
    np.testing.assert_allclose(an.place_poles(A, Bv, [-1.0, -2.0]), K, rtol=1e-9)


@pytest.mark.parametrize('b_l, b_m', [(BL, BM), (0.0, 0.0)])
def test_flexible_joint_transfer_functions_match_eqs_43_44(b_l, b_m):
    A, Bv = an.flexible_joint_ss(JL, b_l, JM, b_m, K)
    p_l, p_m = np.array([JL, b_l, K]), np.array([JM, b_m, K])
    den = np.polysub(np.polymul(p_l, p_m), [K * K])
    for C, num in (([1.0, 0, 0, 0], [K]), ([0, 0, 1.0, 0], p_l)):
        got_num, got_den = an.normalize_tf(*an.transfer_function(A, Bv, C))
        exp_num, exp_den = an.normalize_tf(num, den)
        _assert_poly_close(got_den, exp_den)
        _assert_poly_close(got_num, exp_num)


# --------------------------------------------------------------------------------------------
# §3.4-3.6 P, PD, PID
# --------------------------------------------------------------------------------------------

def test_characteristic_polynomials():
    np.testing.assert_array_equal(an.p_char(J, B, KP), [J, B, KP])
    np.testing.assert_array_equal(an.pd_char(J, B, KP, KD), [J, B + KD, KP])
    np.testing.assert_array_equal(an.pid_char(J, B, KP, KD, 7.0), [J, B + KD, KP, 7.0])
    omega_n, zeta = an.natural_frequency_damping(J, B, KP)
    assert omega_n == pytest.approx(math.sqrt(200.0))
    assert zeta == pytest.approx(0.1 / (2 * math.sqrt(0.02)))
    assert an.second_order_from_poles(an.closed_loop_poles(an.p_char(J, B, KP))) == (
        pytest.approx(omega_n), pytest.approx(zeta))


def test_p_control_step_disturbance_error_is_plus_d_over_kp():
    e_ss = an.steady_state_error(J, B, KP, disturbance='step', disturbance_amplitude=0.5)
    assert e_ss == pytest.approx(0.25, rel=1e-12)        # +D/k_p, errata 5


def test_p_control_disturbance_sign_by_simulation():
    """Eq 16 with d = +D and u = k_p(θ_d − θ): θ settles at θ_d − D/k_p, so e = +D/k_p."""
    theta_d, D = 1.0, 0.5

    def rhs(t, x):
        u = KP * (theta_d - x[0])
        return [x[1], (u - D - B * x[1]) / J]

    sol = scipy.integrate.solve_ivp(rhs, (0.0, 5.0), [0.0, 0.0], rtol=1e-10, atol=1e-12)
    assert theta_d - sol.y[0, -1] == pytest.approx(0.25, abs=1e-6)


def test_ramp_reference_errors():
    omega = 0.5
    assert an.steady_state_error(J, B, KP, reference='ramp', reference_amplitude=omega) == (
        pytest.approx(B * omega / KP))
    assert an.steady_state_error(J, B, KP, KD, reference='ramp',
                                 reference_amplitude=omega) == pytest.approx((B + KD) * omega / KP)
    assert an.steady_state_error(J, B, KP, KD, reference='ramp', reference_amplitude=omega,
                                 derivative_on='error') == pytest.approx(B * omega / KP)
    assert an.steady_state_error(J, B, KP, KD, reference='step') == 0.0
    assert an.steady_state_error(J, B, KP, KD, disturbance='ramp') == math.inf


def test_pd_design_recovers_omega_zeta_from_poles_and_step():
    omega_n, zeta = 20.0, 0.7
    k_p, k_d = an.design_pd(J, B, omega_n, zeta)
    assert (k_p, k_d) == (pytest.approx(4.0), pytest.approx(0.18))
    assert an.second_order_from_poles(an.closed_loop_poles(an.pd_char(J, B, k_p, k_d))) == (
        pytest.approx(omega_n, rel=1e-9), pytest.approx(zeta, rel=1e-9))
    # From a simulated step: overshoot gives ζ, peak time gives ω_d.
    t = np.linspace(0.0, 0.5, 20001)
    _, y = scipy.signal.step(([k_p], an.pd_char(J, B, k_p, k_d)), T=t)
    i_peak = int(np.argmax(y))
    overshoot = y[i_peak] - 1.0
    log_os = math.log(overshoot)
    zeta_sim = -log_os / math.sqrt(math.pi ** 2 + log_os ** 2)
    omega_sim = math.pi / (t[i_peak] * math.sqrt(1 - zeta_sim ** 2))
    assert zeta_sim == pytest.approx(zeta, rel=1e-3)
    assert omega_sim == pytest.approx(omega_n, rel=1e-3)
    assert an.steady_state_error(J, B, k_p, k_d, disturbance='step',
                                 disturbance_amplitude=0.5) == pytest.approx(0.5 / k_p)


def test_pid_critical_integral_gain_and_margins():
    crit = an.pid_stability_bound(J, B, KP, KD)
    assert crit == pytest.approx(30.0)
    below = np.max(an.closed_loop_poles(an.pid_char(J, B, KP, KD, 0.9 * crit)).real)
    above = np.max(an.closed_loop_poles(an.pid_char(J, B, KP, KD, 1.1 * crit)).real)
    assert round(below, 2) == -0.37
    assert round(above, 2) == 0.34
    assert an.is_hurwitz(an.pid_char(J, B, KP, KD, 0.9 * crit))
    assert not an.is_hurwitz(an.pid_char(J, B, KP, KD, 1.1 * crit))


def test_check_pid_stable_messages():
    with pytest.raises(GainError) as info:
        an.check_pid_stable(J, B, KP, KD, 35.0)
    assert str(info.value) == 'k_i=35 exceeds k_p(B+k_d)/J=30'
    with pytest.raises(GainError, match=re.escape('k_p=0 is not positive')):
        an.check_pid_stable(J, B, 0.0, KD, 1.0)
    with pytest.raises(GainError, match=re.escape('B+k_d=-0.05 is not positive (B=0.1, '
                                                  'k_d=-0.15)')):
        an.check_pid_stable(J, B, KP, -0.15, 1.0)
    with pytest.raises(GainError, match=re.escape('k_i=-1 is negative')):
        an.check_pid_stable(J, B, KP, KD, -1.0)
    an.check_pid_stable(J, B, KP, KD, 29.9)
    an.check_pid_stable(J, B, KP)            # P control: k_i = k_d = 0
    an.check_pid_stable(J, B, KP, KD)        # PD control


def test_check_pid_stable_agrees_with_routh_on_a_gain_grid():
    rng = np.random.default_rng(11)
    for _ in range(400):
        k_p, k_d, k_i = rng.uniform(-1, 5), rng.uniform(-0.3, 0.3), rng.uniform(-5, 80)
        try:
            an.check_pid_stable(J, B, k_p, k_d, k_i)
            ok = True
        except GainError:
            ok = False
        assert ok == an.is_hurwitz(an.pid_char(J, B, k_p, k_d, k_i))


def test_pid_steady_state_errors():
    k_i = 20.0
    assert an.steady_state_error(J, B, KP, KD, k_i, reference='step', disturbance='step',
                                 disturbance_amplitude=0.5) == 0.0
    assert an.steady_state_error(J, B, KP, KD, k_i, reference='ramp',
                                 reference_amplitude=0.5) == 0.0
    assert an.steady_state_error(J, B, KP, KD, k_i, reference='none', disturbance='ramp',
                                 disturbance_amplitude=0.3) == pytest.approx(0.3 / k_i)
    with pytest.raises(GainError, match='exceeds'):
        an.steady_state_error(J, B, KP, KD, 35.0, disturbance='step')


def test_pid_ramp_disturbance_by_simulation():
    k_i, D0 = 20.0, 0.3

    def rhs(t, x):
        theta, omega, integral = x
        e = -theta                                   # θ_d = 0
        u = KP * e + k_i * integral - KD * omega
        return [omega, (u - D0 * t - B * omega) / J, e]

    sol = scipy.integrate.solve_ivp(rhs, (0.0, 20.0), [0.0, 0.0, 0.0], rtol=1e-10, atol=1e-12)
    assert -sol.y[0, -1] == pytest.approx(D0 / k_i, rel=1e-5)


def test_design_pid_places_the_poles():
    omega_n, zeta = 10.0, 0.6
    k_p, k_d, k_i = an.design_pid(J, B, omega_n, zeta)
    expected = np.sort_complex(np.roots(np.polymul([1, 2 * zeta * omega_n, omega_n ** 2],
                                                   [1, omega_n])))
    got = np.sort_complex(an.closed_loop_poles(an.pid_char(J, B, k_p, k_d, k_i)))
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    an.check_pid_stable(J, B, k_p, k_d, k_i)


# --------------------------------------------------------------------------------------------
# §3.7 feedforward
# --------------------------------------------------------------------------------------------

def test_feedforward_with_pd_on_error_cancels_the_reference_exactly():
    tf = an.error_transfer_functions(J, B, KP, KD, derivative_on='error', feedforward=True)
    assert not np.any(tf.num_reference)
    np.testing.assert_allclose(tf.den, an.pd_char(J, B, KP, KD))
    for reference in ('step', 'ramp'):
        assert an.steady_state_error(J, B, KP, KD, reference=reference, derivative_on='error',
                                     feedforward=True) == 0.0


def test_feedforward_with_derivative_on_measurement_leaves_kd_theta_dot():
    tf = an.error_transfer_functions(J, B, KP, KD, derivative_on='measurement', feedforward=True)
    np.testing.assert_allclose(tf.num_reference, [KD, 0.0])          # k_d s Θ_d
    omega = 0.5
    assert an.steady_state_error(J, B, KP, KD, reference='ramp', reference_amplitude=omega,
                                 feedforward=True) == pytest.approx(KD * omega / KP)


@pytest.mark.parametrize('derivative_on', ['error', 'measurement'])
def test_feedforward_tracks_a_sine_by_simulation(derivative_on):
    """θ_d = sin t, u = Jθ̈_d + Bθ̇_d + PD: error → 0 on the error, k_d θ̇_d residual otherwise."""
    def rhs(t, x):
        qd, qd_dot, qd_ddot = math.sin(t), math.cos(t), -math.sin(t)
        e, e_dot = qd - x[0], qd_dot - x[1]
        pd = KP * e + (KD * e_dot if derivative_on == 'error' else -KD * x[1])
        u = J * qd_ddot + B * qd_dot + pd
        return [x[1], (u - B * x[1]) / J]

    t_eval = np.linspace(5.0, 5.0 + 4 * math.pi, 2001)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, t_eval[-1]), [0.1, 0.0], t_eval=t_eval,
                                    rtol=1e-11, atol=1e-13)
    err = np.abs(np.sin(sol.t) - sol.y[0])
    if derivative_on == 'error':
        assert err.max() < 1e-6
    else:
        jw = 1j
        amplitude = abs(KD * jw / np.polyval(an.pd_char(J, B, KP, KD), jw))
        assert err.max() == pytest.approx(amplitude, rel=1e-3)


# --------------------------------------------------------------------------------------------
# §3.8 / §4 flexible joint
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('b_l, b_m', [(BL, BM), (0.0, 0.0), (0.3, 0.7)])
def test_flexible_joint_char_poly_is_eq_46(b_l, b_m):
    A, _ = an.flexible_joint_ss(JL, b_l, JM, b_m, K)
    _assert_poly_close(np.poly(A) * JL * JM, an.flexible_joint_char_poly(JL, b_l, JM, b_m, K))


def test_flexible_joint_frictionless_poles_and_jordan_block():
    w = an.flexible_joint_frequency(JL, JM, K)
    assert round(w, 1) == 111.8
    poles = np.roots(an.flexible_joint_char_poly(JL, 0.0, JM, 0.0, K))
    np.testing.assert_allclose(np.sort_complex(poles), [-1j * w, 0, 0, 1j * w], atol=1e-9)
    A, _ = an.flexible_joint_ss(JL, 0.0, JM, 0.0, K)
    np.testing.assert_allclose(np.sort(np.abs(np.linalg.eigvals(A).imag)), [0, 0, w, w],
                               atol=1e-4)
    assert np.linalg.matrix_rank(A) == 3          # one eigenvector for the double 0
    assert not an.is_lyapunov_stable(A)           # rigid-body drift, errata 11
    A_damped, _ = an.flexible_joint_ss(JL, BL, JM, BM, K)
    assert an.is_lyapunov_stable(A_damped)        # a single (semisimple) zero eigenvalue
    assert not an.is_asymptotically_stable(A_damped)


@pytest.mark.parametrize('b_l, b_m', [(BL, BM), (0.0, 0.0)])
def test_pd_on_motor_angle_stable_on_a_gain_grid(b_l, b_m):
    A, Bv = an.flexible_joint_ss(JL, b_l, JM, b_m, K)
    for k_p in np.logspace(-2, 3, 9):
        for k_d in np.logspace(-3, 1, 9):
            c = an.pd_on_motor_char(JL, b_l, JM, b_m, K, k_p, k_d)
            assert an.is_hurwitz(c), (k_p, k_d)
            assert _all_lhp(c)
    gain = np.array([[0.0, 0.0, 3.0, 0.02]])                   # u = −k_p θ_m − k_d θ̇_m
    _assert_poly_close(np.poly(A - Bv @ gain) * JL * JM,
                       an.pd_on_motor_char(JL, b_l, JM, b_m, K, 3.0, 0.02))


def test_pd_on_load_angle_never_stable_without_friction():
    A, Bv = an.flexible_joint_ss(JL, 0.0, JM, 0.0, K)
    for k_p in np.logspace(-2, 3, 9):
        for k_d in np.logspace(-3, 1, 9):
            result = an.routh_hurwitz(an.pd_on_load_char(JL, 0.0, JM, 0.0, K, k_p, k_d))
            assert not result.is_hurwitz
            assert result.reason.startswith('coefficient of s^3 is 0')
    gain = np.array([[3.0, 0.02, 0.0, 0.0]])                   # u = −k_p θ_l − k_d θ̇_l
    _assert_poly_close(np.poly(A - Bv @ gain) * JL * JM,
                       an.pd_on_load_char(JL, 0.0, JM, 0.0, K, 3.0, 0.02))


def test_pd_on_load_angle_with_friction_only_small_gains():
    for k_p, stable in ((0.01, True), (0.1, True), (0.5, True), (1.0, True), (10.0, False)):
        c = an.pd_on_load_char(JL, BL, JM, BM, K, k_p, 0.01)
        assert an.is_hurwitz(c) == stable == _all_lhp(c), k_p


# --------------------------------------------------------------------------------------------
# §4 controllability, observability, pole placement, observer
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('k', [1e-2, 1.0, K, 5e3])
def test_controllability_rank_four_for_nonzero_stiffness(k):
    A, Bv = an.flexible_joint_ss(JL, BL, JM, BM, k)
    assert an.controllability_rank(A, Bv) == 4
    assert an.controllability_matrix(A, Bv).shape == (4, 4)


def test_controllability_drops_at_zero_stiffness():
    A, Bv = an.flexible_joint_ss(JL, BL, JM, BM, 0.0)
    assert an.controllability_rank(A, Bv) == 2


@pytest.mark.parametrize('b_l, b_m', [(BL, BM), (0.0, 0.0)])
def test_observability_ranks(b_l, b_m):
    A, _ = an.flexible_joint_ss(JL, b_l, JM, b_m, K)
    ranks = [an.observability_rank(A, row) for row in np.eye(4)]
    assert ranks == [4, 3, 4, 3]       # θ_l, θ̇_l, θ_m, θ̇_m


def _placed_system():
    A, Bv = an.flexible_joint_ss(JL, BL, JM, BM, K)
    Kf = an.place_poles(A, Bv, [-10.0, -20.0, -30.0, -40.0])
    return A, Bv, Kf


def test_pole_placement_and_reference_gain():
    A, Bv, Kf = _placed_system()
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - Bv @ Kf).real),
                               [-40.0, -30.0, -20.0, -10.0], rtol=1e-8)
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    N = an.reference_gain(A, Bv, C, Kf)
    theta_d = 0.3
    x_ss = -np.linalg.solve(A - Bv @ Kf, Bv * N * theta_d).ravel()
    assert x_ss[0] == pytest.approx(theta_d, rel=1e-10)        # θ_l,ss = θ_d
    assert x_ss[2] == pytest.approx(theta_d, rel=1e-10)        # spring unloaded
    feedback = an.StateFeedback(Kf, N)
    assert feedback.command(x_ss, theta_d) == pytest.approx(0.0, abs=1e-9)


def _zoh(A, Bv, dt):
    n, m = Bv.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, Bv
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def test_observer_error_decays_at_the_slowest_observer_pole():
    A, Bv = an.flexible_joint_ss(JL, BL, JM, BM, K)
    C = np.array([[0.0, 0.0, 1.0, 0.0]])                     # motor encoder
    poles = [-20.0, -60.0, -80.0, -100.0]
    L = an.observer_gain(A, C, poles)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - L @ C).real), sorted(poles),
                               rtol=1e-8)
    dt = 1e-4
    Ad, Bd = _zoh(A, Bv, dt)
    observer = an.LuenbergerObserver(A, Bv, C, L)
    observer.reset([0.05, 0.5, -0.05, -0.5])                 # wrong initial estimate
    x = np.zeros(4)
    t, err = [], []
    for i in range(3500):
        u = np.array([0.05 * math.sin(5.0 * i * dt)])
        x_hat = observer.update(u, C @ x, dt)
        x = Ad @ x + Bd @ u
        t.append((i + 1) * dt)
        err.append(np.linalg.norm(x_hat - x))
    t, err = np.array(t), np.array(err)
    window = (t >= 0.15) & (t <= 0.35)
    rate = -np.polyfit(t[window], np.log(err[window]), 1)[0]
    assert rate == pytest.approx(20.0, rel=0.03)
    observer.reset()
    np.testing.assert_array_equal(observer.x_hat, np.zeros(4))


def test_observer_update_is_exact_for_a_resting_plant():
    """x ≡ 0, u ≡ 0: the estimate must follow exp((A − LC)t) exactly, whatever dt."""
    A, Bv = an.flexible_joint_ss(JL, BL, JM, BM, K)
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    L = an.observer_gain(A, C, [-5.0, -6.0, -7.0, -8.0])
    x0 = np.array([0.1, 0.0, -0.2, 1.0])
    observer = an.LuenbergerObserver(A, Bv, C, L)
    observer.reset(x0)
    for _ in range(10):
        observer.update(0.0, 0.0, 0.01)
    np.testing.assert_allclose(observer.x_hat, scipy.linalg.expm((A - L @ C) * 0.1) @ x0,
                               rtol=1e-9, atol=1e-12)


def test_separation_principle():
    """§4: the loop plant + observer + state feedback has the spectrum eig(A - B k) U
    eig(A - l C). Identified from the project's objects -- DiscreteObserver on theta_m and
    StateFeedback with k of place_poles_discrete, sampled every 1 ms, against the exact ZOH
    plant (zoh_discretize) -- by least squares on one step from 16 random (x, x_hat), not
    from a block matrix of the test's: eig = exp(p dt) of both sets to 1e-9 (the sampled
    design makes it exact). An observer correcting with + C x_hat, or k halved, moves them."""
    A, Bv = an.flexible_joint_ss(JL, BL, JM, BM, K)
    C = np.array([[0.0, 0.0, 1.0, 0.0]])
    poles, observer_poles = [-10.0, -20.0, -30.0, -40.0], [-50.0, -60.0, -70.0, -80.0]
    dt = 1e-3
    Ad, Bd = an.zoh_discretize(A, Bv, dt)
    feedback = an.StateFeedback(an.place_poles_discrete(A, Bv, poles, dt), 0.0)
    observer = an.DiscreteObserver(A, Bv, C, np.array(observer_poles), dt)
    rng = np.random.default_rng(4)
    before, after = [], []
    for _ in range(16):  # one step from each of 16 random (x, x_hat)
        x = rng.normal(size=4) * [1.0, 10.0, 1.0, 10.0]
        observer.reset(rng.normal(size=4) * [1.0, 10.0, 1.0, 10.0])
        before.append(np.concatenate([x, observer.x_hat]))
        u = feedback.command(observer.x_hat, 0.0)
        observer.update(u, C @ x)
        after.append(np.concatenate([Ad @ x + Bd @ u, observer.x_hat]))
    phi = np.linalg.lstsq(np.array(before), np.array(after), rcond=None)[0].T
    assert np.abs(np.array(after) - np.array(before) @ phi.T).max() < 1e-10  # linear
    z = np.linalg.eigvals(phi)
    assert np.abs(z.imag).max() < 1e-9
    expected = np.exp(np.array(poles + observer_poles) * dt)
    assert np.sort(z.real) == pytest.approx(np.sort(expected), abs=1e-9)


def test_observer_based_feedback_tracks_the_reference():
    A, Bv, Kf = _placed_system()
    C = np.array([[0.0, 0.0, 1.0, 0.0]])
    L = an.observer_gain(A, C, [-50.0, -60.0, -70.0, -80.0])
    N = an.reference_gain(A, Bv, np.array([[1.0, 0, 0, 0]]), Kf)
    dt = 1e-3
    Ad, Bd = _zoh(A, Bv, dt)
    observer, feedback = an.LuenbergerObserver(A, Bv, C, L), an.StateFeedback(Kf, N)
    observer.reset([0.2, 0.0, 0.0, 0.0])
    x = np.zeros(4)
    for _ in range(2000):
        u = feedback.command(observer.x_hat, 0.3)
        observer.update(u, C @ x, dt)
        x = Ad @ x + Bd @ u
    assert x[0] == pytest.approx(0.3, abs=1e-3)


# --------------------------------------------------------------------------------------------
# Lyapunov equation
# --------------------------------------------------------------------------------------------

def test_lyapunov_convention_and_positive_definiteness():
    assert an.lyapunov([[-1.0]], [[2.0]])[0, 0] == pytest.approx(1.0)     # −2P = −2
    A, Bv, Kf = _placed_system()
    Acl = A - Bv @ Kf
    Q = np.diag([1.0, 2.0, 3.0, 4.0])
    P = an.lyapunov(Acl, Q)
    scale = np.linalg.norm(Acl.T @ P)
    np.testing.assert_allclose(Acl.T @ P + P @ Acl, -Q, atol=1e-9 * scale)
    assert np.all(np.linalg.eigvalsh(P) > 0)
    np.testing.assert_allclose(P, P.T)
    # The transposed convention AP + PAᵀ = −Q does not hold for this non-normal A.
    assert np.linalg.norm(Acl @ P + P @ Acl.T + Q) > 1e-3 * scale


def test_every_public_name_of_every_analysis_module_is_reached_from_the_package():
    """Issue 26: the package docstring's promise -- ``from robot_control.analysis import
    apparent_mass`` -- for every module it lists, the network and dynamical ones included."""
    import importlib
    import inspect

    import robot_control.analysis as package
    for part in ('routh', 'pid', 'steady_state', 'flexible', 'linear', 'sampled',
                 'multivariable', 'network', 'dynamical'):
        module = importlib.import_module(f'robot_control.analysis.{part}')
        public = [n for n, v in vars(module).items() if not n.startswith('_') and
                  (inspect.isfunction(v) or inspect.isclass(v)) and
                  v.__module__ == module.__name__]
        assert public
        for name in public:
            assert getattr(package, name) is getattr(module, name), f'{part}.{name}'
    from robot_control.analysis import apparent_mass  # noqa: F401
    assert 'apparent_mass' in dir(package)
