"""Planned paths followed on the plant (notes end of §4): the shipped scenarios plan among the
scene's obstacles, which the simulation holds too, and computed torque follows the plan to the
goal with no MuJoCo contact; the straight move between the same configurations does touch."""

import numpy as np
import pytest

from robot_control.planning.request import plan
from robot_control.replay import robot_description
from robot_control.runner import run, run_parameters
from robot_control.scenario import load_scenario
from robot_control.trajectories import Trajectory

from conftest import CONFIG


class Contacts:
    """The plant's count of ticks ending with a link on an obstacle, read after the run."""

    def __call__(self, plant, controller, k):
        self.plant = plant

    @property
    def ticks(self) -> int:
        return self.plant.contact_ticks


@pytest.mark.parametrize('name, tracking', [('two_link_planned', 2e-3),
                                            ('arm7_planned', 5e-3)])
def test_a_planned_path_is_followed_to_the_goal_without_an_obstacle_contact(name, tracking):
    scenario = load_scenario(CONFIG / f'{name}.yaml')
    robot = robot_description(scenario)
    values = scenario.extra['planner']
    outcome = plan(robot.name, robot.joint_names, values, scenario.sim['initial_position'])
    assert outcome.result.success and outcome.followed_free
    contacts = Contacts()
    log = run(scenario, outcome.followed.t_end + 0.3, trajectory=outcome.followed,
              on_tick=contacts)
    assert contacts.ticks == 0
    position, desired = np.asarray(log.position), np.asarray(log.desired)
    assert np.abs(position - desired).max() < tracking
    assert position[-1] == pytest.approx(values['goal'], abs=2e-3)


def test_the_straight_move_between_the_same_configurations_touches_an_obstacle():
    """The contact count is real: the direct quintic from start to goal, which the planner
    had to avoid, drives a link into the scene's obstacles."""
    scenario = load_scenario(CONFIG / 'two_link_planned.yaml')
    start, goal = scenario.sim['initial_position'], scenario.extra['planner']['goal']
    straight = Trajectory.polynomial([0.2, 3.2], [start, goal])
    contacts = Contacts()
    run(run_parameters(scenario), 3.2, trajectory=straight, on_tick=contacts)
    assert contacts.ticks > 10


def test_contacts_are_counted_wherever_two_geoms_can_touch_not_only_in_a_scene():
    """The plant reads MuJoCo's contact count only on a model whose geoms can collide: a
    spec edit that lets them (no scene) is counted too; a robot whose geoms collide with
    nothing counts none."""
    import mujoco

    from sim_bridge.plant import Plant

    def overlapping_block(spec: mujoco.MjSpec) -> None:
        for geom in spec.geoms:
            geom.contype = geom.conaffinity = 1
        block = spec.worldbody.add_geom()
        block.type, block.size = mujoco.mjtGeom.mjGEOM_SPHERE, [0.5, 0, 0]
        block.contype = block.conaffinity = 1

    plain = Plant({'robot': 'single_link'})
    touching = Plant({'robot': 'single_link'}, edit=overlapping_block)
    for plant in (plain, touching):
        plant.command(np.zeros(1))
        plant.step()
    assert (plain.contact_ticks, touching.contact_ticks) == (0, 1)
    assert touching.data.ncon > 0
