"""Safe under faults, without ROS (issue 25): one freeze for whatever a law integrates while
the drives override it, and a law that was stopped or starts late joins its reference from
where the robot is.

| case | law | what the drive did | checked |
|---|---|---|---|
| e-stop 1 s | adaptive (eq 95) | 0 V | theta_hat unchanged; no saturation at the clear |
| e-stop 1 s | hybrid force/position | 0 V | force integral unchanged; no saturation |
| e-stop 1 s | admittance | 0 V | admittance offset unchanged; no saturation |
| late start | computed torque | (first tick at t > 0) | no error at the first tick, no jump |
| late start | impedance | (first tick at t > 0) | the approach starts when the law does |
| sensor fault | PID | 0 V after the hold | the law starts again from the present state |
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robot_control.controllers.base import Controller
from robot_control.runner import build
from robot_control.scenario import load_scenario

from conftest import CONFIG


def _run_with_estop(config: str, attribute: str, stop: tuple[int, int], ticks: int):
    """Step plant and law; the drives hold 0 V over ticks [stop[0], stop[1]) (an e-stop, as
    sim_bridge's ~/estop does). The integrated ``attribute`` before and after the ticks that
    see the stop (those one later: a measurement reports the period before it), and per tick
    the law's saturation flags and the joint speeds."""
    plant, controller = build(load_scenario(CONFIG / config))
    dt = plant.parameters['control_period']
    ends, saturated, speed = [], [], []
    for k in range(ticks):
        if k - 1 in stop:
            ends.append(np.array(getattr(controller, attribute), dtype=float))
        measurement = plant.measure()
        plant.command(controller.step(measurement, controller.reference(measurement.time), dt))
        if stop[0] <= k < stop[1]:
            plant.hold_zero()
        saturated.append(bool(np.any(controller.last_state['saturated'])))
        speed.append(float(np.abs(measurement.velocity).max()))
        plant.step()
    return controller, ends, saturated, speed


@pytest.mark.parametrize('config, attribute', [
    ('two_link_payload_adaptive.yaml', 'theta_hat'),
    ('two_link_table_hybrid.yaml', 'force_integral'),
    ('two_link_push_admittance.yaml', 'offset'),
])
def test_a_one_second_estop_changes_nothing_the_law_integrates_and_the_clear_is_smooth(
        config, attribute):
    stop = (1000, 2000)
    controller, (before, after), saturated, speed = _run_with_estop(config, attribute, stop,
                                                                     2300)
    assert np.array_equal(before, after), f'{attribute} moved during the e-stop'
    assert controller.frozen_ticks == stop[1] - stop[0]
    assert not any(saturated[stop[1]:]), 'a drive saturated after the clear'


def test_after_an_estop_the_adaptive_arm_joins_its_reference_without_a_lunge():
    """The arm sagged under gravity during the stop: the law starts from where it is (no
    error at the clear) and joins the sine within RESUME_SECONDS; joint speeds stay about
    what the tracking itself needs."""
    stop = (1000, 2000)
    controller, _, _, speed = _run_with_estop('two_link_payload_adaptive.yaml', 'theta_hat',
                                              stop, 2000 + 1000)
    tracking = max(speed[:stop[0]])
    assert max(speed[stop[1]:]) < 3.0 * tracking
    assert controller.resumed is None  # joined again
    assert abs(controller.last_state['error']).max() < 0.01


def _late_start(config: str, start_ticks: int):
    """The plant runs ``start_ticks`` with 0 V before the law's first tick (a restart)."""
    plant, controller = build(load_scenario(CONFIG / config))
    dt = plant.parameters['control_period']
    for _ in range(start_ticks):
        plant.hold_zero()
        plant.step()
    return plant, controller, dt


def test_a_controller_started_late_begins_where_the_robot_is():
    plant, controller, dt = _late_start('two_link_computed_torque.yaml', 1500)
    measurement = plant.measure()
    reference = controller.reference(measurement.time)
    q, _ = controller.joint_positions(measurement)
    assert np.abs(q - reference.position).max() > 0.05  # the reference went on meanwhile
    first = controller.step(measurement, reference, dt)
    assert controller.resumes == 1
    assert np.abs(controller.last_state['error']).max() < 1e-12
    volts = [first]
    for _ in range(int(controller.RESUME_SECONDS / dt) + 200):
        plant.command(volts[-1])
        plant.step()
        measurement = plant.measure()
        volts.append(controller.step(measurement, controller.reference(measurement.time), dt))
    jumps = np.abs(np.diff(np.array(volts), axis=0)).max()
    assert jumps < 1.0  # V a tick: no kick
    assert np.abs(controller.last_state['error']).max() < 0.01  # on its reference again


def test_an_impedance_law_started_late_makes_its_whole_approach():
    """target.start_time counts from the law's first tick: a restart does not skip the
    approach to the wall (which the notes' scenario makes over target.duration)."""
    plant, controller, dt = _late_start('two_link_wall_impedance.yaml', 3000)
    measurement = plant.measure()
    controller.step(measurement, controller.reference(measurement.time), dt)
    state = controller.last_state
    assert np.abs(state['desired_position'] - state['tool_position']).max() < 1e-12
    assert controller.task.origin == pytest.approx(measurement.time)


def test_a_law_that_output_zero_volts_for_a_sensor_fault_starts_again_from_the_present():
    plant, controller = build(load_scenario(CONFIG / 'pid_step.yaml'))
    dt = plant.parameters['control_period']
    for _ in range(300):
        measurement = plant.measure()
        plant.command(controller.step(measurement, controller.reference(measurement.time), dt))
        plant.step()
    bad = dataclasses.replace(measurement, position=np.full(1, np.nan))
    for _ in range(Controller.FAULT_HOLD_TICKS + 5):
        assert controller.step(bad, controller.reference(bad.time), dt) is not None
    resumes = controller.resumes
    good = plant.measure()
    controller.step(good, controller.reference(good.time), dt)
    assert controller.resumes == resumes + 1
    assert abs(controller.last_state['error'][0]) < 1e-12


# -- inputs checked before they reach a law --------------------------------------------------

def _running(config: str, ticks: int = 50):
    plant, controller = build(load_scenario(CONFIG / config))
    dt = plant.parameters['control_period']
    for _ in range(ticks):
        measurement = plant.measure()
        plant.command(controller.step(measurement, controller.reference(measurement.time), dt))
        plant.step()
    return plant, controller, dt


@pytest.mark.parametrize('position, why', [
    ([float('nan'), 0.0, 0.3], 'not three finite numbers'),
    ([2.0, 0.0, 0.0], 'out of reach'),
])
def test_a_pose_target_that_is_not_finite_or_out_of_reach_is_refused_and_changes_nothing(
        position, why):
    from robot_control.errors import GainError
    _, controller, _ = _running('arm7_pose_target.yaml')
    task = controller.task
    before = task.move
    with pytest.raises(GainError, match=why):
        task.move_to(0.05, position, np.eye(3), 2.0)
    assert task.move is before


def test_the_two_link_reach_is_the_sum_of_its_links():
    _, controller, _ = _running('two_link_wall_impedance.yaml', 1)
    centre, radius = controller.dynamics.reach()
    assert radius == pytest.approx(0.55, abs=0.01)  # two links of the README's 0.55 m arm
    with pytest.raises(Exception, match='out of reach'):
        controller.task.check_goal(centre + [1.5, 0.0, 0.0])


def test_a_stream_of_pose_targets_moves_smoothly_and_the_same_goal_is_not_restarted():
    """A new target while a move runs starts from the desired position, velocity and
    acceleration then (no velocity jump); the goal re-sent at 100 Hz changes nothing, so
    the tool arrives target.duration after the first message, not after the last."""
    _, controller, _ = _running('arm7_pose_target.yaml', 1)
    task = controller.task
    x0, R0 = task.start
    goal = x0 + np.array([0.05, 0.0, -0.05])
    assert task.move_to(0.1, goal, R0, 1.0)
    for k in range(1, 100):  # the same goal, re-sent every 10 ms
        assert not task.move_to(0.1 + 0.01 * k, goal, R0, 1.0)
    assert np.allclose(task.sample(1.1)[0], goal, atol=1e-12)
    mid = task.sample(0.5)
    assert task.move_to(0.5, goal + [0.0, 0.05, 0.0], R0, 1.0)  # retargeted mid-move
    after = task.sample(0.5)
    assert np.allclose(after[0], mid[0], atol=1e-12) and np.allclose(after[1], mid[1],
                                                                     atol=1e-12)
    assert np.allclose(after[2], mid[2], atol=1e-9)
    assert np.allclose(task.sample(1.5)[0], goal + [0.0, 0.05, 0.0], atol=1e-12)


def test_a_joint_reference_outside_the_limits_or_not_finite_is_refused():
    from robot_control.errors import GainError
    from robot_control.trajectories import check_joint_points
    _, controller, _ = _running('arm7_joint_quintic.yaml', 1)
    limits = controller.dynamics.joint_limits()
    name = controller.robot.joint_names[0]
    low, high = limits[name]
    n = controller.robot.n_joints
    check_joint_points(controller, [], [[0.0] * n], [[]])
    with pytest.raises(GainError, match='outside its limits'):
        check_joint_points(controller, [], [[high + 5.0] + [0.0] * (n - 1)], [[]])
    with pytest.raises(GainError, match='not finite'):
        check_joint_points(controller, [], [[float('nan')] * n], [[]])


# -- the tare: state a user sees, never taken in contact by surprise --------------------------

def _pressing(config: str = 'two_link_wall_impedance.yaml', ticks: int = 3000):
    plant, controller, dt = _running(config, ticks)
    force = float(np.linalg.norm(plant.measure().wrench[:3]))
    assert force > 2.0  # pressing the wall
    return plant, controller, dt, force


def test_reset_in_contact_does_not_tare_again():
    plant, controller, dt, force = _pressing()
    bias = controller.sensor.bias.copy()
    controller.reset()
    measurement = plant.measure()
    controller.step(measurement, controller.reference(measurement.time), dt)
    assert np.array_equal(controller.sensor.bias, bias)
    believed = float(np.linalg.norm(controller.last_state['measured_wrench'][:3]))
    assert believed == pytest.approx(force, rel=0.02)


def test_a_controller_started_in_contact_refuses_to_tare_and_believes_the_force_that_acts():
    plant, pressing, dt, force = _pressing()
    restarted = type(pressing)(pressing.robot, pressing.values)  # a restarted node
    measurement = plant.measure()
    restarted.step(measurement, restarted.reference(measurement.time), dt)
    assert 'tare_at_start refused' in restarted.tare_refused and 'in contact' in \
        restarted.tare_refused
    believed = float(np.linalg.norm(restarted.last_state['measured_wrench'][:3]))
    assert believed == pytest.approx(force, rel=0.02)


def test_a_tare_is_reported_as_the_offset_parameter_and_a_given_offset_is_used():
    plant, controller, dt = _running('two_link_wall_impedance.yaml', 1)
    assert controller.tared is not None  # tare_at_start in free space: the bias to keep
    offset = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0]
    given = type(controller)(controller.robot, {**controller.values, 'wrench.offset': offset})
    assert given.sensor.bias.tolist() == offset
    measurement = plant.measure()
    given.step(measurement, given.reference(measurement.time), dt)
    assert given.sensor.bias.tolist() == offset and given.tared is None  # no tare over it


# -- the planner refuses a goal it cannot run --------------------------------------------------

@pytest.mark.parametrize('goal, why', [([0.0, 5.0], 'outside the joint limits'),
                                       (None, 'in collision')])
def test_a_planner_goal_in_collision_or_beyond_the_limits_is_refused(goal, why):
    from robot_control.errors import ConfigError
    from robot_control.planning.collision import CollisionChecker
    from robot_control.planning.request import check_goal
    scenario = load_scenario(CONFIG / 'two_link_planned.yaml')
    values = dict(scenario.extra.get('planner', {}))
    names = ('joint1', 'joint2')
    check_goal('two_link_arm', names, values)  # the shipped goal is fine
    if goal is None:  # a goal inside an obstacle of the scene
        checker = CollisionChecker('two_link_arm', values.get('scene') or 'two_link_obstacles')
        rng = np.random.default_rng(0)
        goal = next(q.tolist() for q in (rng.uniform(checker.lower, checker.upper)
                                         for _ in range(10_000)) if checker.in_collision(q))
    with pytest.raises(ConfigError, match=why):
        check_goal('two_link_arm', names, {**values, 'goal': goal})


# -- what the model can tell is out of reach is refused before the run (issue 26) ----------

@pytest.mark.parametrize('config, sim, controller, why', [
    ('arm7_pose_target.yaml', {}, {'target.position': [5.0, 0.0, 0.0]}, 'out of reach'),
    ('two_link_task_circle.yaml', {}, {'target.radius': 2.0}, 'wider than the arm reaches'),
    ('arm7_joint_quintic.yaml', {}, {'reference.amplitude': [5.0] * 7}, 'outside its limits'),
    ('arm7_joint_quintic.yaml', {'initial_position': [3.5] + [0.0] * 6}, {},
     'initial_position joint1 = 3.5 rad is outside its limits'),
])
def test_a_target_or_start_the_model_can_tell_is_unreachable_is_refused_before_the_run(
        config, sim, controller, why):
    from robot_control.errors import RobotControlError
    from robot_control.runner import run_parameters
    scenario = run_parameters(load_scenario(CONFIG / config), sim=sim, controller=controller)
    with pytest.raises(RobotControlError, match=why):
        build(scenario)


def test_a_reference_shaped_without_its_type_is_refused():
    """Issue 26: only ``reference.offset`` given silently ran the default 0.5 rad step."""
    from robot_control.errors import ConfigError
    from robot_control.scenario import Scenario
    scenario = load_scenario(CONFIG / 'two_link_computed_torque.yaml')
    partial = {k: v for k, v in scenario.controller.items() if not k.startswith('reference')}
    partial['reference.offset'] = [0.1, 0.2]
    with pytest.raises(ConfigError, match='reference.offset given without reference.type'):
        build(Scenario(scenario.path, scenario.sim, scenario.controller_name, partial,
                       scenario.extra))


@pytest.mark.parametrize('text, why', [
    ('sim_bridge:\n  ros__parameters:\n    robot: two_link_arm\n    wall.position: 0.3\n'
     '    wall:\n      position: 0.6\n', 'wall.position given twice'),
    ('sim_bridge:\n  ros__parameters:\n    robot: two_link_arm\n  gravity: false\n',
     "'gravity' beside ros__parameters is not read"),
])
def test_a_parameter_given_twice_or_beside_ros_parameters_is_refused(tmp_path, text, why):
    """Issue 26: the later of a dotted and a nested key won silently; a key beside
    ros__parameters was ignored."""
    from robot_control.errors import ConfigError
    path = tmp_path / 'twice.yaml'
    path.write_text(text + 'gravity_pd_controller:\n  ros__parameters:\n    kp: [1.0]\n')
    with pytest.raises(ConfigError, match=why):
        load_scenario(path)


def _planned_variant(tmp_path, edit) -> str:
    import yaml
    document = yaml.safe_load((CONFIG / 'two_link_planned.yaml').read_text())
    edit(document)
    path = tmp_path / 'variant.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


def test_plan_without_a_planner_section_or_in_another_world_is_refused(tmp_path, capsys):
    """Issue 26: no planner section planned to a default goal of zeros; a planner scene that
    is not sim_bridge's reported "collision-free" in another world."""
    from conftest import cli_error
    bare = _planned_variant(tmp_path, lambda d: d.pop('planner'))
    assert 'no planner section' in cli_error(capsys, ['plan', bare])
    elsewhere = _planned_variant(tmp_path, lambda d: (
        d['sim_bridge']['ros__parameters'].__setitem__('scene', 'two_link_obstacles'),
        d['planner']['ros__parameters'].__setitem__('scene', 'arm7_shelf')))
    assert 'is not the scene sim_bridge runs' in cli_error(capsys, ['plan', elsewhere])


def test_plan_run_on_a_controller_that_does_not_follow_the_path_fails_with_a_line(tmp_path,
                                                                              capsys):
    from conftest import cli_error
    def set_point_pd(document):  # PD + gravity chases a moving reference with a lag
        document.pop('inverse_dynamics_controller')
        document['gravity_pd_controller'] = {'ros__parameters': {
            'kp': [20.0], 'kd': [2.0], 'reference.type': 'constant',
            'reference.offset': [-0.6, 1.2]}}
    weak = _planned_variant(tmp_path, set_point_pd)
    line = cli_error(capsys, ['plan', weak, '--run'], code=1)
    assert 'does not follow the path' in line
