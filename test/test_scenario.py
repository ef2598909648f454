"""Scenario files: errors name the file, the line or the bad key; nothing half-loaded."""

import pytest

from robot_control.errors import ConfigError, GainError
from robot_control.runner import build
from robot_control.scenario import load_scenario, parse_scenario

from conftest import CONFIG


def write(tmp_path, text):
    path = tmp_path / 'scenario.yaml'
    path.write_text(text)
    return path


GOOD = '''
sim_bridge:
  ros__parameters:
    robot: {robot}
joint_pd_controller:
  ros__parameters:
    kp: [10.0]
'''


def test_every_shipped_config_loads_and_builds():
    paths = sorted(CONFIG.glob('*.yaml'))
    assert paths
    for path in paths:
        plant, controller = build(load_scenario(path))
        assert controller.robot.n_joints == plant.description.n_joints


def test_unknown_robot_names_the_key_and_the_choices(tmp_path):
    scenario = load_scenario(write(tmp_path, GOOD.format(robot='walker')))
    with pytest.raises(GainError, match=r"robot='walker' is not one of dc_motor, single_link"):
        build(scenario)


def test_unknown_parameter_names_it(tmp_path):
    text = GOOD.format(robot='single_link').replace('robot: single_link',
                                                    'robot: single_link\n    gear_ration: 3')
    with pytest.raises(ConfigError, match=r"sim_bridge: unknown parameter 'gear_ration'"):
        build(load_scenario(write(tmp_path, text)))


def test_unknown_controller_gain_names_it(tmp_path):
    text = GOOD.format(robot='single_link').replace('kp: [10.0]', 'k_p: [10.0]')
    with pytest.raises(ConfigError, match=r"joint_pd_controller: unknown parameter 'k_p'"):
        build(load_scenario(write(tmp_path, text)))


def test_malformed_yaml_names_the_line(tmp_path):
    path = write(tmp_path, 'sim_bridge:\n  ros__parameters:\n    robot: [single_link\n')
    with pytest.raises(ConfigError, match=r'scenario.yaml: line \d+ malformed YAML'):
        load_scenario(path)


@pytest.mark.parametrize('document, message', [
    ({'joint_pd_controller': {'ros__parameters': {}}}, 'missing the "sim_bridge" section'),
    ({'sim_bridge': {'parameters': {}}, 'joint_pd_controller': {'ros__parameters': {}}},
     'sim_bridge: expected a "ros__parameters" mapping'),
    ({'sim_bridge': {'ros__parameters': {}}}, 'expected exactly one controller section'),
    ({'sim_bridge': {'ros__parameters': {}}, 'pid': {'ros__parameters': {}}},
     "unknown node 'pid'"),
    ([1, 2], 'expected a mapping of node names'),
])
def test_structure_errors(document, message):
    with pytest.raises(ConfigError, match=message):
        parse_scenario(document)


def test_bad_values_are_refused_with_the_rule(tmp_path):
    text = GOOD.format(robot='single_link').replace('robot: single_link',
                                                    'robot: single_link\n    physics_step: -1')
    with pytest.raises(GainError, match='physics_step=-1 is below the minimum 1e-06'):
        build(load_scenario(write(tmp_path, text)))
    text = GOOD.format(robot='single_link').replace(
        'robot: single_link', 'robot: single_link\n    physics_step: 0.001\n'
        '    control_period: 0.0025')
    with pytest.raises(ConfigError, match='not an integer multiple of physics_step'):
        build(load_scenario(write(tmp_path, text)))
