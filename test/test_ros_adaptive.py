"""The adaptive controller over ROS 2 (marker ``ros``): an indefinite Gamma is refused with the
reason and changes nothing; ``~/reset`` returns theta_hat to the model's values mid-run."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CONFIG, HAVE_RCLPY
from ros_harness import stamp_of

pytestmark = pytest.mark.ros

if HAVE_RCLPY:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

CONFIG_FILE = str(CONFIG / 'two_link_payload_adaptive.yaml')


def test_adaptive_controller_refuses_a_bad_gamma_and_resets_its_estimate(ros_graph):
    states: list = []
    ros_graph.node.create_subscription(JointState, '/adaptive_controller/state', states.append,
                                       QoSProfile(depth=1000,
                                                  reliability=ReliabilityPolicy.RELIABLE))
    ros_graph.start('sim_bridge.node', '--params-file', CONFIG_FILE)
    ros_graph.start('robot_control.nodes.adaptive_controller', '--params-file', CONFIG_FILE)

    def theta(message) -> np.ndarray:
        return np.array([v for n, v in zip(message.name, message.position)
                         if n.startswith('theta_hat.')])
    ros_graph.spin_until(lambda: len(states) > 50, 60, 'the controller running')
    from robot_control.controllers import AdaptiveController
    from robot_control.replay import robot_description
    from robot_control.scenario import load_scenario
    scenario = load_scenario(CONFIG_FILE)
    model = AdaptiveController(robot_description(scenario), scenario.controller).theta_model
    for gain in ([-1.0], [1.0, 2.0, 3.0]):
        result = ros_graph.set_parameter('adaptive_controller', 'adaptation_gain', gain)
        assert not result.successful and result.reason
    assert '3 values for 2 estimated' in ros_graph.set_parameter(
        'adaptive_controller', 'adaptation_gain', [1.0, 2.0, 3.0]).reason
    assert ros_graph.get_parameter('adaptive_controller', 'adaptation_gain') == [2.0]
    ros_graph.spin_until(lambda: stamp_of(states[-1]) > 0.5, 60,
                         'the start transient to pass (0.5 s)')
    assert np.abs(theta(states[-1]) - model).max() > 0.05  # it learned
    answer = ros_graph.call(Trigger, '/adaptive_controller/reset', Trigger.Request())
    assert answer.success and 'reset at t=' in answer.message
    reset_at = float(answer.message.split('t=')[1].split()[0])
    ros_graph.spin_until(lambda: stamp_of(states[-1]) > reset_at + 0.02, 60,
                         'ticks after the reset')
    first = next(m for m in states if stamp_of(m) > reset_at + 1e-6)
    # the tick after the reset starts from the model's values again (plus one Euler step)
    assert np.abs(theta(first) - model).max() < 1e-3, (model, theta(first))
