"""F/T sensor against the wall's contact model (sign: force the robot exerts on the wall)."""

import numpy as np
import pytest

from robot_control.controllers import JointPD
from robot_control.references import sample_reference
from sim_bridge.plant import Plant

WALL_X = 0.47


def press(stiffness: float, kp: float = 40.0, seconds: float = 1.5):
    plant = Plant({'robot': 'two_link_arm', 'gravity': False, 'wall.enabled': True,
                   'wall.position': WALL_X, 'wall.stiffness': stiffness, 'wall.damping': 50.0,
                   'initial_position': [-0.6, 1.2]})
    # aim the tool 5 cm beyond the wall: joint angles of a point at x = 0.52
    controller = JointPD(plant.description, {'kp': [kp], 'kd': [0.5],
                                             'reference.type': 'constant',
                                             'reference.offset': [-0.45, 0.9]})
    dt = plant.parameters['control_period']
    for _ in range(int(seconds / dt)):
        sample = plant.measure()
        plant.command(controller.update(sample, sample_reference(controller.values,
                                                                 sample.time), dt))
        plant.step()
    return plant, plant.measure()


@pytest.mark.parametrize('stiffness', [2000.0, 20000.0])
def test_steady_push_reads_k_e_times_penetration(stiffness):
    plant, sample = press(stiffness)
    site = plant.model.site('ft_site').id
    tool = plant.data.site_xpos[site]
    penetration = tool[0] - WALL_X
    assert penetration > 1e-4
    assert np.abs(plant.data.qvel).max() < 1e-3  # at rest
    rotation = plant.data.site_xmat[site].reshape(3, 3)
    force_world = rotation @ sample.wrench[:3]
    predicted = plant.wall.steady_force(penetration)
    # +x: the robot pushes the wall (F_e of eq 103); 1 g tool mass and no gravity
    assert force_world[0] == pytest.approx(predicted, rel=0.01)
    assert abs(force_world[2]) < 0.01 * predicted
    assert np.abs(sample.wrench[3:]).max() < 1e-6  # force acts at the sensor origin


def test_no_contact_no_force():
    plant = Plant({'robot': 'two_link_arm', 'gravity': False, 'wall.enabled': True,
                   'wall.position': 2.0})
    plant.command([1.0, -1.0])
    for _ in range(100):
        plant.step()
    assert np.abs(plant.measure().wrench).max() < 1e-3


def test_wall_needs_a_tool():
    from robot_control.errors import ConfigError
    with pytest.raises(ConfigError, match='wall.enabled: robot .single_link. has no tool'):
        Plant({'robot': 'single_link', 'wall.enabled': True})
