"""Force and impedance control on the plant (notes §6-7, CHECKLIST §7, errata 23-25): the
impedance_controller's modes on the two-link arm against a wall, the table, a push and the
rail mass, its gain checks, the F/T tare and filter."""

import numpy as np
import pytest

from robot_control.analysis import network
from robot_control.controllers import CONTROLLERS, ImpedanceController
from robot_control.errors import ConfigError, GainError
from robot_control.force_sensing import WrenchFilter
from robot_control.replay import robot_description
from robot_control.runner import run, run_parameters
from robot_control.scenario import load_scenario

from conftest import CONFIG

WALL = 'two_link_wall_impedance'
WALL_AT, TARGET = 0.47, 0.49  # config/two_link_wall_impedance.yaml: wall and target x [m]


def _scenario(name, sim=None, controller=None):
    return run_parameters(load_scenario(CONFIG / f'{name}.yaml'), sim=sim, controller=controller)


class StateLog:
    """The controller's last_state of every tick (world or compliance-frame axes)."""

    def __init__(self, changes=None):
        self.rows: list[tuple[float, dict]] = []
        self.changes = changes or {}  # tick -> parameter changes applied before it

    def __call__(self, plant, controller, k):
        if k in self.changes:
            controller.set_parameters(self.changes[k])
        if controller.last_state:
            self.rows.append((plant.time - plant.parameters['control_period'],
                              dict(controller.last_state)))

    def mean(self, key, start, end, axis=None):
        values = [s[key] for t, s in self.rows if start <= t < end]
        values = np.array(values)
        return values.mean(axis=0) if axis is None else values[:, axis].mean()

    def series(self, key, axis):
        return (np.array([t for t, _ in self.rows]),
                np.array([s[key][axis] for _, s in self.rows]))


@pytest.mark.parametrize('stiffness', [5000.0, 500.0])
def test_pressing_a_wall_gives_the_series_spring_force_and_a_stiffness_change_its_new_one(
        stiffness):
    """K_d and k_e in series for the commanded penetration, within 5 % (measured by the F/T
    sensor, tared), for a stiff and a soft wall; then K_d doubled at run time."""
    penetration = TARGET - WALL_AT
    log = StateLog({900: {'impedance.stiffness': [800.0, 400.0, 400.0, 20.0, 20.0, 20.0]}})
    run(_scenario(WALL, sim={'wall.stiffness': stiffness}), 1.5, on_tick=log)
    before = log.mean('measured_wrench', 0.7, 0.9, axis=0)
    after = log.mean('measured_wrench', 1.3, 1.5, axis=0)
    assert before == pytest.approx(network.contact_force(400.0, stiffness, penetration),
                                   rel=0.05)
    assert after == pytest.approx(network.contact_force(800.0, stiffness, penetration),
                                  rel=0.05)
    # where it rests: the springs' balance point
    x = log.mean('tool_position', 1.3, 1.5, axis=0)
    assert x == pytest.approx(network.contact_position(800.0, stiffness, TARGET, WALL_AT),
                              abs=2e-4)


def test_gain_checks_refuse_what_breaks_a_rule_and_change_nothing():
    scenario = _scenario(WALL)
    controller = ImpedanceController(robot_description(scenario), scenario.controller)
    before = dict(controller.values)
    refusals = {
        'impedance.stiffness': ([-1.0, 400.0, 400.0, 20.0, 20.0, 20.0], 'minimum'),
        'impedance.mass': ([0.0, 1.0, 1.0, 0.05, 0.05, 0.05], 'not positive definite'),
        'impedance.damping': ([40.0, 40.0, 4000.0, 2.0, 2.0, 2.0], 'unstable'),
        'selection': ([1.0, 0.5, 1.0, 1.0, 1.0, 1.0], 'projector'),
        'compliance_frame': ([1.0, 1.0, 0.0, 0.0], 'unit quaternion'),
    }
    for name, (value, reason) in refusals.items():
        with pytest.raises(GainError, match=reason):
            controller.set_parameters({name: value})
    assert controller.values == before
    assert controller.stiffness.tolist() == [400.0, 400.0, 400.0]


def test_a_robot_without_a_force_sensor_is_refused():
    scenario = _scenario('single_link_step')
    with pytest.raises(ConfigError, match='no F/T sensor'):
        ImpedanceController(robot_description(scenario), {})


def test_the_wrench_filter_tares_low_passes_and_turns_to_world_axes():
    sensor = WrenchFilter(cutoff=50.0, dt=1e-3)
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # z by 90 deg
    bias = np.array([0.3, -0.2, 1.0, 0.01, 0.02, 0.03])
    sensor.tare()
    assert np.allclose(sensor.update(bias, quarter), 0.0)
    step = bias + np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    outputs = [sensor.update(step, quarter) for _ in range(200)]
    # first order: 1 - exp(-2 pi f t) of the step after t, in world axes (x -> y)
    alpha = 1.0 - np.exp(-2 * np.pi * 50.0 * 1e-3)
    assert outputs[0][1] == pytest.approx(2.0 * alpha)
    assert outputs[-1] == pytest.approx([0.0, 2.0, 0.0, 0.0, 0.0, 0.5], abs=1e-9)
    sensor.tare()
    assert np.allclose(sensor.update(step, quarter), 0.0, atol=1e-9)


def test_impedance_controller_is_registered_for_the_node_and_scenarios():
    assert CONTROLLERS['impedance_controller'] is ImpedanceController


def _designed_response(mass, damping, stiffness, force, times):
    """e(t) of M e'' + B e' + K e = -F from rest (the target impedance, eq 110 / errata 24)."""
    from scipy.integrate import solve_ivp
    solution = solve_ivp(lambda t, x: [x[1], (-force - damping * x[1] - stiffness * x[0])
                                       / mass], (0.0, times[-1]), [0.0, 0.0], t_eval=times,
                         rtol=1e-10, atol=1e-12)
    return solution.y[0]


@pytest.mark.parametrize('mass', [1.0, 0.25])
def test_a_constant_push_moves_the_tool_as_the_target_impedance_and_rests_at_minus_f_over_k(
        mass):
    """CHECKLIST §7: M_d = 1, B_d = 20, K_d = 100, F = 5 -> x_ss = -0.05 (errata 24's sign: the
    robot exerts F_e = +5 N on what pushes it along -x). On the plant the whole response
    follows the designed one; M_d is the inertia the tool shows (Example 2), not the arm's."""
    log = StateLog()
    seconds = 1.0 if mass == 1.0 else 0.4
    run(_scenario('two_link_push_impedance', controller={
        'impedance.mass': [mass, 1.0, 1.0, 0.05, 0.05, 0.05]}), 0.1 + seconds, on_tick=log)
    times, x = log.series('tool_position', 0)
    start = x[0]
    pushed = times >= 0.1 + 1e-9
    elapsed = times[pushed] - times[pushed][0]
    expected = _designed_response(mass, 20.0, 100.0, 5.0, elapsed)
    error = np.abs((x[pushed] - start) - expected)
    assert error.max() < 0.04 * np.abs(expected).max()
    # without force feedback the tool would show the arm's own inertia along x (1.45 kg,
    # rotors included): the feedback shapes it to M_d, lighter here
    assert log.mean('natural_inertia', 0.0, 0.1, axis=0) > 1.4
    if mass == 1.0:
        assert x[-1] - start == pytest.approx(
            network.impedance_steady_state(1.0, 20.0, 100.0, 5.0), rel=0.02)
        assert x[-1] - start == pytest.approx(-0.05, rel=0.02)


def _fitted_inertia(times: np.ndarray, x: np.ndarray, damping: float, stiffness: float,
                    force: float) -> float:
    """The M that makes M x'' + B x' + K x = -F (x(0) = x'(0) = 0) fit the response best."""
    from scipy.optimize import minimize_scalar

    def squared_error(mass: float) -> float:
        return float(np.sum((_designed_response(mass, damping, stiffness, force, times)
                             - x) ** 2))
    return float(minimize_scalar(squared_error, bounds=(0.3, 3.0), method='bounded').x)


@pytest.mark.parametrize('compensated', [True, False])
def test_the_tool_shows_the_designed_inertia_when_the_sampling_delay_is_compensated(
        compensated, monkeypatch):
    """Issue 26: M_d = 1, B_d = 20, K_d = 100 at 1 ms. B (eq 55, 2.5-11 N.m.s/rad here) is
    cancelled with a velocity a period old unless q' + h a_q is used: the tool then shows
    M_d + ~h J^-T B J^-1, 13 % heavier (fitted from the response); compensated, within 3 %."""
    from robot_control.controllers.multivariable import ModelBasedController
    if not compensated:  # what the law did before: B times the measured velocity
        monkeypatch.setattr(ModelBasedController, 'inverse_dynamics',
                            lambda self, q, qd, a_q, hold: self.dynamics.inverse_dynamics(
                                q, qd, a_q) + self.damping @ qd)
    log = StateLog()
    run(_scenario('two_link_push_impedance'), 1.1, on_tick=log)
    times, x = log.series('tool_position', 0)
    pushed = times >= 0.1 + 1e-9
    fitted = _fitted_inertia(times[pushed] - times[pushed][0], x[pushed] - x[0], 20.0, 100.0,
                             5.0)
    if compensated:
        assert fitted == pytest.approx(1.0, rel=0.03)
    else:
        assert fitted > 1.08  # the uncompensated delay: the independent check's +13 %


def test_hybrid_force_position_holds_the_normal_force_while_sliding_on_the_table():
    """z force controlled (F_d: 5 N down) and x position controlled (a 5 cm quintic slide)
    on a table with Coulomb friction: within 5 % of F_d all along the slide, the path within
    1 mm, and the friction the tool meets is mu F_n."""
    log = StateLog()
    run(_scenario('two_link_table_hybrid'), 2.0, on_tick=log)
    sliding = [(t, s) for t, s in log.rows if 0.8 <= t < 1.7]
    normal = np.array([s['measured_wrench'][2] for _, s in sliding])
    assert np.abs(normal + 5.0).max() < 0.05 * 5.0
    path = np.array([s['position_error'][0] for _, s in sliding])
    assert np.abs(path).max() < 1e-3
    tangential = np.array([s['measured_wrench'][0] for _, s in sliding])
    assert np.median(np.abs(tangential)) == pytest.approx(0.3 * 5.0, rel=0.05)
    assert log.rows[-1][1]['position_error'][0] == pytest.approx(0.0, abs=2e-4)


def test_admittance_yields_to_a_push_and_returns_at_the_designed_rate():
    """M_d = 1, B_d = 25, K_d = 100 along x: poles -5 and -20 1/s; after the pulse the tool
    returns to its target at 5 1/s (log-linear fit, within 10 %), following the reference
    offset the wrench drives."""
    log = StateLog()
    run(_scenario('two_link_push_admittance'), 1.3, on_tick=log)
    times, error = log.series('position_error', 0)
    _, offset = log.series('admittance_offset', 0)
    assert error.max() > 3e-3  # it yields
    late = (times >= 0.6) & (times < 1.3)
    rate = -np.polyfit(times[late], np.log(error[late]), 1)[0]
    poles = np.roots([1.0, 25.0, 100.0])
    assert rate == pytest.approx(-poles.max(), rel=0.10)
    assert rate == pytest.approx(5.0, rel=0.10)
    assert np.abs(error[late] - offset[late]).max() < 0.1 * error[late].max()


def test_hybrid_impedance_regulates_force_on_a_capacitive_wall_and_motion_on_an_inertial_mass():
    """§7.5: on the wall (Z_e(0) = inf) a force source behind Z_r = s + 50 gives F_e -> 10 N
    (the rule's choice, and the steady force of Z_e/(Z_e + Z_r)); pushing a free mass on a
    rail (Z_e = m s, inertial) a flow source keeps to the commanded motion."""
    wall = network.Impedance.spring(5000.0) + network.Impedance.damper(50.0)
    assert network.hybrid_impedance_rule(wall) == 'force'
    robot = network.Impedance.mass(1.0) + network.Impedance.damper(50.0)
    predicted = network.steady_port_force(wall, robot, 10.0)
    log = StateLog()
    run(_scenario('two_link_wall_hybrid_impedance'), 0.8, on_tick=log)
    assert log.mean('measured_wrench', 0.6, 0.8, axis=0) == pytest.approx(predicted, rel=0.05)
    assert predicted == pytest.approx(10.0)
    assert network.hybrid_impedance_rule(network.Impedance.mass(0.5)) == 'position'
    log = StateLog()
    run(_scenario('two_link_rail_hybrid_impedance'), 1.3, on_tick=log)
    times, x = log.series('tool_position', 0)
    _, x_d = log.series('desired_position', 0)
    # in contact, pushing, while the move accelerates the mass; then the free mass coasts
    # away from the decelerating tool (inertial: nothing slows it)
    force = np.array([s['measured_wrench'][0] for _, s in log.rows])
    assert force[(times >= 0.45) & (times < 0.6)].min() > 0.05
    assert np.abs(force[times >= 0.8]).max() < 5e-3
    moving = (times >= 0.45) & (times < 0.85)
    velocity, commanded = np.gradient(x, times), np.gradient(x_d, times)
    assert np.abs(velocity[moving] - commanded[moving]).max() < 0.05 * commanded.max()
    assert x[-1] == pytest.approx(x_d[-1], abs=3e-4)


@pytest.mark.parametrize('name, expected', [
    ('two_link_wall_impedance', 'springs in series: commanded penetration 0.02 m -> steady '
     'force 7.407 N'),
    ('two_link_wall_hybrid_impedance', 'predicted steady force 10 N (F_d = 10)'),
    ('two_link_table_hybrid', 'table along z: capacitive'),
    ('two_link_rail_hybrid_impedance', 'rail mass along x: inertial'),
    ('two_link_push_impedance', 'x_ss - x_d = -0.05, 0, 0 m'),
])
def test_analyze_names_the_environment_class_the_rule_and_the_predicted_steady_state(
        name, expected):
    from robot_control.tuning import analyze
    assert expected in '\n'.join(analyze(load_scenario(CONFIG / f'{name}.yaml')))


def test_the_peg_in_hole_selection_on_arm7_complies_sideways_and_inserts_along_its_path():
    """CHECKLIST §6: the scenario's S is network.peg_in_hole()'s (force on x, y, rx, ry; motion
    on z, rz). A 0.2 N.s sideways push is complied with: the peg gives way by impulse / B_d
    and stops, the lateral force back at zero, while z keeps to its quintic and the
    orientation holds."""
    scenario = _scenario('arm7_peg_in_hole')
    assert np.array_equal(np.diag(scenario.controller['selection']),
                          network.peg_in_hole().selection())
    log = StateLog()
    run(scenario, 1.3, on_tick=log)
    times, lateral = log.series('position_error', 0)
    settled = times >= 0.9
    assert np.ptp(lateral[settled]) < 2e-4  # stopped
    assert lateral[settled].mean() == pytest.approx(2.0 * 0.1 / 40.0, rel=0.05)
    assert np.abs(log.mean('measured_wrench', 0.9, 1.3)[:2]).max() < 0.01
    _, insertion = log.series('position_error', 2)
    assert np.abs(insertion).max() < 5e-4
    assert log.rows[-1][1]['tool_position'][2] == pytest.approx(0.37, abs=3e-4)
    orientation = np.array([s['orientation_error'] for _, s in log.rows])
    assert np.abs(orientation).max() < 2e-3


def test_a_stiffness_change_changes_the_command_only_by_what_the_change_implies():
    """In contact, the same tick (deterministic runs) under K_d, K_d + dK and K_d + 2 dK: a_X
    moves by -dK e / M_d (eq 111), so the joint accelerations and volts move by equal steps,
    no jump beyond the term the new gain multiplies."""
    accelerations, volts = [], []
    for stiffness in (400.0, 500.0, 600.0):
        seen = {}

        def tick(plant, controller, k, stiffness=stiffness):
            if k == 500:  # pressing the wall, not yet at rest
                controller.set_parameters({'impedance.stiffness': [
                    stiffness, 400.0, 400.0, 20.0, 20.0, 20.0]})
            if k == 501:  # the state of tick 500's update
                seen.update(controller.last_state)
        run(_scenario(WALL), 0.502, on_tick=tick)
        accelerations.append(seen['a_q'])
        volts.append(seen['voltage'])
    a, v = np.array(accelerations), np.array(volts)
    assert np.abs(a[1] - a[0]).max() > 1e-3  # the tool is off its target: the change acts
    assert np.allclose(a[2] - a[1], a[1] - a[0], rtol=1e-9, atol=1e-12)
    assert np.allclose(v[2] - v[1], v[1] - v[0], rtol=1e-9, atol=1e-12)


def test_a_gain_change_keeps_the_hold_target_where_it_was():
    """Deflected by the push, the tool's hold target stays the start pose across a run-time
    damping change (configure keeps the target's anchor): it returns to where it started."""
    log = StateLog({400: {'impedance.damping': [30.0, 40.0, 40.0, 2.0, 2.0, 2.0]}})
    run(_scenario('two_link_push_impedance', sim={'push.duration': 0.2}), 1.6, on_tick=log)
    times, x = log.series('tool_position', 0)
    _, x_d = log.series('desired_position', 0)
    assert np.ptp(x_d) == 0.0  # one anchor all along
    assert x[-1] == pytest.approx(x[0], abs=5e-4)


def test_run_reports_the_tool_error_and_the_wrench_of_a_force_scenario(capsys):
    from robot_control.cli import main
    assert main(['run', str(CONFIG / 'two_link_wall_hybrid_impedance.yaml'),
                 '--duration', '0.6']) == 0
    out = capsys.readouterr().out
    assert 'final tool position error x - x_d [m]' in out
    wrench = [float(v) for v in out.split('compliance frame) [N, N.m]: ')[1].split()]
    assert wrench[0] == pytest.approx(10.0, rel=0.05)


def test_analyze_predicts_the_inertia_the_uncompensated_delay_would_add():
    """The prediction (h J M^-1 B J+ at the start pose: +15.9 % along x) against the fit of
    the uncompensated response (+13 %; the fit also sees the motors' and the arm's coupling)
    -- the same size, so what analyze says the compensation removes is what it removes."""
    from robot_control.tuning import analyze
    line = next(line for line in analyze(load_scenario(CONFIG / 'two_link_push_impedance.yaml'))
                if 'sampling delay' in line)
    predicted = float(line.split('x +')[1].split(' %')[0]) / 100
    assert predicted == pytest.approx(0.13, rel=0.25)
