"""Force control and network models (notes §6-7, CHECKLIST §6-7, errata 21-25): each claim
against an independent computation -- a hand-written formula, quadrature, kinematics or a
simulation."""

import math

import numpy as np
import pytest
import scipy.optimize
import scipy.signal
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from robot_control.analysis import network as nw
from robot_control.analysis.network import Admittance, Impedance
from robot_control.errors import GainError

SAMPLE_S = (1.0 + 2.0j, 0.3, -0.5 + 4.0j, 7.0j)


# ------------------------------------------------------------------ impedance and its classes

@pytest.mark.parametrize('Z, kind, magnitude', [
    (Impedance.mass(2.0), 'inertial', 0.0),
    (Impedance.damper(5.0), 'resistive', 5.0),
    (Impedance.spring(40.0), 'capacitive', math.inf),
    (Impedance.mass_spring_damper(2.0, 5.0, 40.0), 'capacitive', math.inf),
    (Impedance.mass(2.0) + Impedance.damper(5.0), 'resistive', 5.0),
])
def test_checklist_classes(Z, kind, magnitude):
    assert Z.classify() == kind
    assert Z.at_zero() == magnitude
    # independent: the magnitude near s = 0 goes the same way
    near = abs(Z(1e-7))
    if kind == 'inertial':
        assert near < 1e-5
    elif kind == 'resistive':
        assert near == pytest.approx(magnitude, rel=1e-5)
    else:
        assert near > 1e7


def test_impedance_values_match_eq_100():
    M, B, K = 2.0, 3.0, 40.0
    Z = Impedance.mass_spring_damper(M, B, K)
    summed = Impedance.mass(M) + Impedance.damper(B) + Impedance.spring(K)
    for s in SAMPLE_S:
        expected = M * s + B + K / s
        assert Z(s) == pytest.approx(expected, rel=1e-13)
        assert summed(s) == pytest.approx(expected, rel=1e-13)
        assert Z.admittance()(s) == pytest.approx(1.0 / expected, rel=1e-13)
        assert Z.admittance().impedance()(s) == pytest.approx(expected, rel=1e-13)
    assert isinstance(Z.admittance(), Admittance) and not isinstance(Z.admittance(), Impedance)
    assert (Z + 1.5)(2.0) == pytest.approx(Z(2.0) + 1.5)


def test_s0_limits_come_from_multiplicities_not_evaluation():
    # (2 s^2 + 3 s)/s = 2 s + 3: the common s cancels, resistive 3
    assert Impedance([2.0, 3.0, 0.0], [1.0, 0.0]).at_zero() == 3.0
    assert Impedance([2.0, 3.0, 0.0], [1.0, 0.0])(0.0) == 3.0
    # s/s^3 = 1/s^2: capacitive; s^3/s = s^2: inertial
    assert Impedance([1.0, 0.0], [1.0, 0.0, 0.0, 0.0]).classify() == 'capacitive'
    assert Impedance([1.0, 0.0, 0.0, 0.0], [1.0, 0.0]).classify() == 'inertial'
    # M s + K/s - K/s (exact): back to a mass
    assert (Impedance.spring(4.0) + Impedance.mass(1.0) + Impedance([-4.0], [1.0, 0.0])
            ).classify() == 'inertial'
    # a signed resistive value: (s + 4)/(s - 2) -> -2
    assert Impedance([1.0, 4.0], [1.0, -2.0]).value_at_zero() == -2.0
    assert Impedance.spring(0.0).at_zero() == 0.0


def test_mixing_impedance_and_admittance_is_refused():
    with pytest.raises(TypeError):
        _ = Impedance.damper(1.0) + Impedance.damper(1.0).admittance()
    with pytest.raises(GainError, match='passive element'):
        Impedance.mass(-1.0)
    with pytest.raises(GainError, match='zero polynomial'):
        Impedance([1.0], [0.0, 0.0])


def test_steady_force_eq_102():
    assert nw.steady_force(Impedance.damper(5.0), 0.2) == pytest.approx(1.0)
    assert nw.steady_force(Impedance.mass(2.0), 0.2) == 0.0
    assert nw.steady_force(Impedance.spring(40.0), 0.2) == math.inf
    assert nw.steady_force(Impedance.spring(40.0), -0.2) == -math.inf
    assert nw.steady_force(Impedance.spring(40.0), 0.0) == 0.0
    # time domain: a resistive Z = (s + 4)/(s + 2) driven by a step of flow 0.3
    Z = Impedance([1.0, 4.0], [1.0, 2.0])
    t, F = scipy.signal.step(Z.to_lti(), T=np.linspace(0.0, 12.0, 400))
    assert 0.3 * F[-1] == pytest.approx(nw.steady_force(Z, 0.3), rel=1e-8)
    assert nw.steady_force(Z, 0.3) == pytest.approx(0.6)


# --------------------------------------------------------------------------- Thevenin / Norton

@pytest.mark.parametrize('source', [5.0, lambda s: 5.0 / s])
def test_thevenin_and_norton_share_the_port_law(source):
    M, B, K = 2.0, 3.0, 40.0
    Z = Impedance.mass_spring_damper(M, B, K)
    thevenin = nw.Thevenin(source, Z)
    norton = thevenin.to_norton()
    back = norton.to_thevenin()
    for s in SAMPLE_S:
        F_s = source(s) if callable(source) else source
        z = M * s + B + K / s
        assert norton.flow_source(s) == pytest.approx(F_s / z, rel=1e-13)  # V_s = F_s/Z
        for flow in (0.1, -2.0, 1.0 + 1.0j):
            by_hand = F_s - z * flow
            for network in (thevenin, norton, back):
                assert network.port_effort(flow, s) == pytest.approx(by_hand, rel=1e-12)
                assert network.port_flow(by_hand, s) == pytest.approx(flow, rel=1e-12, abs=1e-12)


def test_thevenin_norton_constants():
    thevenin = nw.Thevenin(10.0, 4.0)
    norton = thevenin.to_norton()
    assert norton.flow_source == pytest.approx(2.5)
    for flow in (0.0, 1.0, -3.0):
        assert norton.port_effort(flow) == pytest.approx(10.0 - 4.0 * flow)
        assert thevenin.port_effort(flow) == pytest.approx(10.0 - 4.0 * flow)
    assert norton.to_thevenin().effort_source == pytest.approx(10.0)
    with pytest.raises(GainError, match='no Norton equivalent'):
        nw.Thevenin(1.0, 0.0).to_norton()
    with pytest.raises(GainError, match='pass s'):
        nw.Thevenin(1.0, Impedance.damper(1.0)).port_effort(0.0)


# ---------------------------------------------------------------------------------- work (eq 99)

def test_spring_work_matches_quadrature():
    k = 500.0
    t = np.linspace(0.0, 2.0, 2001)
    x = 0.1 * np.sin(3.0 * t) + 0.05 * t**2 + 0.02
    x_dot = 0.3 * np.cos(3.0 * t) + 0.1 * t
    exact = nw.spring_work(k, x[0], x[-1])
    assert exact == pytest.approx(0.5 * k * (x[-1] ** 2 - x[0] ** 2))
    assert nw.port_work(t, k * x, x_dot) == pytest.approx(exact, abs=1e-8)
    assert nw.port_work(t, k * x, x_dot, method='trapezoid') == pytest.approx(exact, abs=1e-4)
    # the work grows with k (§7 introduction)
    assert nw.spring_work(2 * k, x[0], x[-1]) == pytest.approx(2 * exact)
    with pytest.raises(GainError, match='strictly increasing'):
        nw.port_work(t[::-1], k * x, x_dot)


# ------------------------------------------------------------------------ reciprocal bases (§6.2)

def test_reciprocal_basis_eq_97_and_invariant_power():
    rng = np.random.default_rng(7)
    E = rng.normal(size=(6, 6))
    F_b = nw.reciprocal_basis(E)
    np.testing.assert_allclose(E.T @ F_b, np.eye(6), atol=1e-12)
    # coordinates: xi = E a, F = F_b c -> power a . c; a change of basis T keeps it when the
    # wrenches change by the reciprocal basis of T (T^-T)
    T = rng.normal(size=(6, 6))
    T_star = nw.reciprocal_basis(T)
    for _ in range(5):
        xi, F = rng.normal(size=6), rng.normal(size=6)
        power = xi @ F
        assert (T @ xi) @ (T_star @ F) == pytest.approx(power, rel=1e-10)
        assert abs((T @ xi) @ (T @ F) - power) > 1e-3 * abs(power)  # not for any map
        a, c = np.linalg.solve(E, xi), np.linalg.solve(F_b, F)
        assert a @ c == pytest.approx(power, rel=1e-10)
    E[:, 3] = E[:, 0] + E[:, 1]
    with pytest.raises(GainError, match='singular'):
        nw.reciprocal_basis(E)


def test_twist_and_wrench_transforms_keep_power():
    rng = np.random.default_rng(11)
    for R in Rotation.random(5, random_state=rng).as_matrix():
        p = rng.normal(size=3)
        Ad, Ad_star = nw.twist_transform(R, p), nw.wrench_transform(R, p)
        np.testing.assert_allclose(Ad_star, np.linalg.inv(Ad).T, atol=1e-12)
        v_b, w_b, f_b, n_b = rng.normal(size=(4, 3))
        xi_a = Ad @ np.concatenate([v_b, w_b])
        F_a = Ad_star @ np.concatenate([f_b, n_b])
        # kinematics by hand: the velocity of the body point at a's origin, the moment about it
        w_a = R @ w_b
        np.testing.assert_allclose(xi_a, np.concatenate([R @ v_b + np.cross(w_a, -p), w_a]),
                                   atol=1e-12)
        np.testing.assert_allclose(F_a[3:], R @ n_b + np.cross(p, R @ f_b), atol=1e-12)
        assert xi_a @ F_a == pytest.approx(v_b @ f_b + w_b @ n_b, rel=1e-10)
    with pytest.raises(GainError, match='rotation'):
        nw.twist_transform(2.0 * np.eye(3), np.zeros(3))


# ------------------------------------------------------ natural and artificial constraints (§6.3)

def test_peg_in_hole_checklist():
    peg = nw.peg_in_hole()
    assert peg.natural() == {'v_x': 0.0, 'v_y': 0.0, 'f_z': 0.0, 'w_x': 0.0, 'w_y': 0.0,
                             'n_z': 0.0}
    assert peg.artificial() == {'f_x': 0.0, 'f_y': 0.0, 'v_z': 'v_d', 'n_x': 0.0, 'n_y': 0.0,
                                'w_z': 0.0}
    S = peg.selection()
    assert nw.is_projector(S) and nw.is_projector(peg.force_selection())
    np.testing.assert_array_equal(np.diag(S), [0, 0, 1, 0, 0, 1])
    np.testing.assert_array_equal(S + peg.force_selection(), np.eye(6))
    assert nw.peg_in_hole(0.01).artificial()['v_z'] == 0.01


def test_crank_checklist():
    task = nw.crank(0.2, 3.0)
    assert task.natural() == {'v_x': 0.0, 'f_y': 0.0, 'v_z': 0.0, 'w_x': 0.0, 'w_y': 0.0,
                              'n_z': 0.0}
    assert task.artificial() == {'f_x': 0.0, 'v_y': pytest.approx(0.6), 'f_z': 0.0,
                                 'n_x': 0.0, 'n_y': 0.0, 'w_z': 0.0}
    assert nw.crank().artificial()['v_y'] == 'r*omega_d'
    np.testing.assert_array_equal(np.diag(task.selection()), [0, 1, 0, 0, 0, 1])


def _random_unit(rng):
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


def test_selections_match_the_kinematics():
    """Twists the mechanism allows lie in range(S); wrenches it can resist in range(I - S)."""
    rng = np.random.default_rng(3)
    ez = np.array([0.0, 0.0, 1.0])
    r = 0.25
    for _ in range(5):
        # peg: slide along z and spin about z; the hole resists f_x, f_y, n_x, n_y
        v, w = rng.normal(size=2)
        xi = np.concatenate([v * ez, w * ez])
        F = np.array([*rng.normal(size=2), 0.0, *rng.normal(size=2), 0.0])
        S = nw.peg_in_hole().selection()
        np.testing.assert_allclose(S @ xi, xi, atol=1e-15)
        np.testing.assert_allclose((np.eye(6) - S) @ F, F, atol=1e-15)
        # crank: handle at r x_c from the crank axis (parallel to z_c) turning at alpha',
        # spinning freely at phi'; the crank resists any wrench but f_y and n_z
        alpha_dot, phi_dot = rng.normal(size=2)
        omega = alpha_dot * ez
        xi = np.concatenate([np.cross(omega, [r, 0.0, 0.0]), omega + phi_dot * ez])
        S = nw.crank(r, alpha_dot).selection()
        np.testing.assert_allclose(S @ xi, xi, atol=1e-15)
        assert xi[1] == pytest.approx(nw.crank(r, alpha_dot).artificial()['v_y'])
        F = rng.normal(size=6) * np.array([1, 0, 1, 1, 1, 0])
        np.testing.assert_allclose((np.eye(6) - S) @ F, F, atol=1e-15)


def _peg_motion(rng, r=0.25):
    """A twist the hole allows the peg (z along it): slide along z, spin about z."""
    v, w = rng.normal(size=2)
    return np.array([0.0, 0.0, v, 0.0, 0.0, w])


def _peg_reaction(rng, r=0.25):
    """A wrench the hole can exert on the peg: side forces and tilting moments."""
    f_x, f_y, n_x, n_y = rng.normal(size=4)
    return np.array([f_x, f_y, 0.0, n_x, n_y, 0.0])


def _crank_motion(rng, r=0.25):
    """The handle, r x_c from the crank axis (parallel to z), turning at alpha' and spinning
    freely at phi': its velocity omega x (r x_c), its angular velocity (alpha' + phi') z."""
    alpha_dot, phi_dot = rng.normal(size=2)
    omega = np.array([0.0, 0.0, alpha_dot])
    return np.concatenate([np.cross(omega, [r, 0.0, 0.0]), omega + [0.0, 0.0, phi_dot]])


def _crank_reaction(rng, r=0.25):
    """What the crank's bearing and the handle's pin resist: all but f_y (it turns the crank)
    and n_z (the handle spins)."""
    f_x, f_z, n_x, n_y = rng.normal(size=4)
    return np.array([f_x, 0.0, f_z, n_x, n_y, 0.0])


@pytest.mark.parametrize('task, motion, reaction', [
    (nw.peg_in_hole(), _peg_motion, _peg_reaction),
    (nw.crank(), _crank_motion, _crank_reaction)], ids=['peg_in_hole', 'crank'])
def test_admissible_twists_do_no_work_against_constraint_wrenches(task, motion, reaction):
    """§6.3: the twists the mechanism allows (from its kinematics, not from S) do no work
    against the wrenches the task's force selection I - S admits, and the twists S admits do
    none against the wrenches the mechanism exerts -- in any frame (eq 98, the project's
    transforms). Each direction fails for a wrong S (an axis moved from motion to force:
    checked below) -- what xi = S x, F = (I - S) y alone could not, for any 0/1 S."""
    rng = np.random.default_rng(5)
    R, p = Rotation.random(random_state=rng).as_matrix(), rng.normal(size=3)
    Ad, Ad_star = nw.twist_transform(R, p), nw.wrench_transform(R, p)

    def worst(S):
        work = []
        for _ in range(10):
            pairs = ((motion(rng), (np.eye(6) - S) @ rng.normal(size=6)),
                     (S @ rng.normal(size=6), reaction(rng)))
            for xi, F in pairs:
                work += [abs(xi @ F), abs((Ad @ xi) @ (Ad_star @ F))]
        return max(work)
    assert worst(task.selection()) < 1e-10
    assert task.force_selection() == pytest.approx(np.eye(6) - task.selection(), abs=0.0)
    for axis in range(6):  # every other selection with one axis swapped does work
        wrong = task.selection().copy()
        wrong[axis, axis] = 1.0 - wrong[axis, axis]
        assert worst(wrong) > 1e-3


def test_constraints_are_validated():
    with pytest.raises(GainError, match='v_x and f_x: both'):
        nw.TaskConstraints({'v_x', 'v_y', 'w_x', 'w_y'}, {'f_x', 'f_z', 'n_z'})
    with pytest.raises(GainError, match='v_z and f_z: neither'):
        nw.TaskConstraints({'v_x', 'v_y', 'w_x', 'w_y'}, {'n_z'})
    with pytest.raises(GainError, match='unknown'):
        nw.TaskConstraints({'v_q'}, set())
    with pytest.raises(GainError, match="reference on 'v_x'"):
        nw.TaskConstraints({'v_x', 'v_y', 'w_x', 'w_y'}, {'f_z', 'n_z'}, {'v_x': 1.0})
    peg = nw.peg_in_hole()
    assert nw.TaskConstraints.from_selection(peg.selection(), {'v_z': 'v_d'},
                                             'peg_in_hole') == peg
    assert not nw.is_projector(np.diag([1, 0.5, 0, 0, 0, 0]))
    rotated = Rotation.from_euler('z', 0.3).as_matrix()
    oblique = rotated @ np.diag([1.0, 0.0, 1.0]) @ rotated.T
    assert nw.is_projector(oblique, diagonal=False) and not nw.is_projector(oblique)
    assert not nw.is_projector(np.array([[1.0, 1.0], [0.0, 0.0]]), diagonal=False)
    with pytest.raises(GainError, match='selection matrix'):
        nw.TaskConstraints.from_selection(np.diag([1, 0.5, 0, 0, 0, 0]))


# ------------------------------------------------------------------- impedance control (§7.4)

def test_apparent_mass_example_2_by_simulation():
    """Example 2: M x'' = u - F under the force feedback u = -m F shows m' = M/(1 + m). The
    feedback is the project's impedance law (eqs 104-111 on a point mass: u = M a_X + F with
    a_X of impedance_acceleration, B_d = K_d = 0), which is u = -(M/M_d - 1) F: integrated,
    the mass accelerates as -F/m' with m' = apparent_mass(M, M/M_d - 1) = M_d -- for the
    checklist's M = 2, m = 3: m' = 0.5, x'' = -2."""
    M, F = 2.0, 1.0
    for M_d in (0.5, 4.0):
        def rhs(t, x):
            a_x = nw.impedance_acceleration(0.0, x[0], x[1], M_d, 0.0, 0.0, F)
            u = M * a_x + F  # eq 104 with the force fed back
            return [x[1], (u - F) / M]
        t = np.linspace(0.0, 1.0, 11)
        x = solve_ivp(rhs, (0.0, 1.0), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12).y[0]
        acceleration = np.polyfit(t, x, 2)[0] * 2.0
        m = M / M_d - 1.0  # the feedback gain the law applies
        assert -F / acceleration == pytest.approx(nw.apparent_mass(M, m), rel=1e-8)
        assert nw.apparent_mass(M, m) == pytest.approx(M_d, rel=1e-12)
    assert nw.apparent_mass(2.0, 3.0) == 0.5 and acceleration == pytest.approx(-F / 4.0)
    with pytest.raises(GainError):
        nw.apparent_mass(M, -1.0)


def _simulate_impedance(M_d, B_d, K_d, F, t_end=2.0):
    n = np.size(F)

    def rhs(t, z):
        a = nw.impedance_acceleration(np.zeros(n), z[:n], z[n:], M_d, B_d, K_d, F)
        return np.concatenate([z[n:], np.atleast_1d(a)])
    solution = solve_ivp(rhs, (0.0, t_end), np.r_[0.05 * np.ones(n), np.zeros(n)],
                         rtol=1e-10, atol=1e-12)
    return solution.y[:n, -1]


def test_impedance_steady_state_eq_110_sign():
    x_ss = nw.impedance_steady_state(1.0, 20.0, 100.0, 5.0)
    assert x_ss == pytest.approx(-0.05, abs=1e-15)
    assert _simulate_impedance(1.0, 20.0, 100.0, 5.0)[0] == pytest.approx(x_ss, abs=1e-6)
    assert abs(_simulate_impedance(1.0, 20.0, 100.0, 0.0)[0]) < 1e-6  # F = 0: x -> 0
    assert nw.impedance_steady_state(1.0, 20.0, 100.0, 0.0) == 0.0


def test_impedance_steady_state_matrix():
    K = np.array([[100.0, 30.0], [30.0, 80.0]])
    F = np.array([5.0, -2.0])
    x_ss = nw.impedance_steady_state(np.eye(2), 25.0, K, F)
    np.testing.assert_allclose(K @ x_ss, -F, atol=1e-12)
    np.testing.assert_allclose(_simulate_impedance(np.eye(2), 25.0, K, F, 8.0), x_ss, atol=1e-6)
    with pytest.raises(GainError, match='singular'):
        nw.impedance_steady_state(1.0, 20.0, np.ones((2, 2)), F)
    with pytest.raises(GainError, match='not asymptotically stable'):
        nw.impedance_steady_state(1.0, -1.0, 100.0, 5.0)


def test_contact_springs_in_series():
    K_d, k_e, x_wall, x_d = 400.0, 5000.0, 0.47, 0.52

    def net(x):  # robot spring pulls to x_d, the wall pushes back beyond x_wall
        return K_d * (x_d - x) - k_e * max(x - x_wall, 0.0)
    x = scipy.optimize.brentq(net, 0.0, 1.0, xtol=1e-15)
    assert nw.contact_position(K_d, k_e, x_d, x_wall) == pytest.approx(x, abs=1e-12)
    force = nw.contact_force(K_d, k_e, x_d - x_wall)
    assert force == pytest.approx(k_e * (x - x_wall), rel=1e-9)
    assert force == pytest.approx(K_d * (x_d - x), rel=1e-9)
    assert nw.contact_force(K_d, math.inf, 0.05) == pytest.approx(K_d * 0.05)
    assert nw.contact_position(K_d, math.inf, x_d, x_wall) == x_wall
    assert nw.contact_force(K_d, k_e, -0.01) == 0.0
    assert nw.contact_position(K_d, k_e, 0.4, x_wall) == 0.4
    with pytest.raises(GainError):
        nw.contact_force(-1.0, k_e, 0.05)


# ------------------------------------------------------------ hybrid impedance control (§7.5)

def test_hybrid_rule_errata_25():
    wall = Impedance.spring(1000.0)
    assert nw.hybrid_impedance_rule(wall) == 'force'
    assert nw.hybrid_impedance_rule(wall, Impedance.mass_spring_damper(1.0, 50.0, 0.0)) == 'force'
    assert nw.hybrid_impedance_rule(Impedance.mass(3.0), Impedance.damper(50.0)) == 'position'
    with pytest.raises(GainError, match='does not cover resistive'):
        nw.hybrid_impedance_rule(Impedance.damper(50.0))
    with pytest.raises(GainError, match='Z_r is capacitive'):
        nw.hybrid_impedance_rule(wall, Impedance.mass_spring_damper(1.0, 50.0, 100.0))
    with pytest.raises(GainError, match='Z_r is inertial'):
        nw.hybrid_impedance_rule(Impedance.mass(3.0), Impedance.mass(1.0))


def _network_ode_force(K_e, M_r, B_r, K_r, F_s, t_end=2.0):
    """Thevenin robot F = F_s - (M_r V' + B_r V + K_r x) on a spring wall F = K_e x."""
    def rhs(t, z):
        x, v = z
        return [v, (F_s - B_r * v - K_r * x - K_e * x) / M_r]
    x = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0], rtol=1e-10, atol=1e-12).y[0, -1]
    return K_e * x


def test_steady_port_force_checklist_10_newton():
    Z_e = Impedance.spring(1000.0)
    Z_r = Impedance([1.0, 50.0], [1.0])  # s + 50
    assert nw.steady_port_force(Z_e, Z_r, 10.0) == 10.0
    assert _network_ode_force(1000.0, 1.0, 50.0, 0.0, 10.0) == pytest.approx(10.0, abs=1e-3)
    t, y = scipy.signal.step(nw.port_force_transfer(Z_e, Z_r).to_lti(),
                             T=np.linspace(0.0, 2.0, 2001))
    assert 10.0 * y[-1] == pytest.approx(10.0, abs=1e-3)


@pytest.mark.parametrize('K_r', [100.0, 1000.0])
def test_steady_port_force_wrong_with_a_capacitive_robot(K_r):
    Z_e = Impedance.spring(1000.0)
    Z_r = Impedance([1.0, 50.0], [1.0]) + Impedance.spring(K_r)
    expected = 10.0 * 1000.0 / (1000.0 + K_r)
    assert nw.steady_port_force(Z_e, Z_r, 10.0) == pytest.approx(expected, rel=1e-14)
    assert _network_ode_force(1000.0, 1.0, 50.0, K_r, 10.0) == pytest.approx(expected, abs=1e-3)
    assert 10.0 - expected > 0.5  # the robot spring takes its share: force regulation fails


def test_steady_port_flow_inertial_environment():
    Z_e = Impedance.mass(3.0)
    assert nw.steady_port_flow(Z_e, Impedance.damper(50.0), 0.2) == pytest.approx(0.2)
    assert nw.steady_port_flow(Z_e, Impedance.mass_spring_damper(1.0, 50.0, 100.0),
                               0.2) == pytest.approx(0.2)
    # an inertial robot splits the flow: V/V_s = M_r/(M_e + M_r)
    assert nw.steady_port_flow(Z_e, Impedance.mass(1.0) + 0.0, 0.2) == pytest.approx(0.05)
    # time domain, Norton robot (V_s, B_r) on a mass: M_e V' = B_r (V_s - V)
    t, y = scipy.signal.step(nw.port_flow_transfer(Z_e, Impedance.damper(50.0)).to_lti(),
                             T=np.linspace(0.0, 2.0, 500))
    assert y[-1] == pytest.approx(1.0 - math.exp(-50.0 / 3.0 * 2.0), abs=1e-9)


def test_steady_values_need_a_stable_network():
    # K/s against a lossless mass: F oscillates, no steady value
    with pytest.raises(GainError, match='no steady value'):
        nw.steady_port_force(Impedance.spring(1000.0), Impedance.mass(1.0), 10.0)


def test_describe_environment():
    assert nw.describe_environment(Impedance.spring(1000.0)) == (
        "capacitive (|Z_e(0)| = inf): regulate force; the robot's impedance must be "
        'non-capacitive')
    assert nw.describe_environment(Impedance.mass(3.0)) == (
        "inertial (|Z_e(0)| = 0): regulate position/velocity; the robot's impedance must be "
        'non-inertial')
    assert 'does not cover resistive' in nw.describe_environment(Impedance.damper(50.0))
    assert '= 50)' in nw.describe_environment(Impedance.damper(50.0))
