"""The impedance controller over ROS 2 (marker ``ros``): a negative stiffness is refused and
changes nothing, a valid one changes the force on the wall as the springs in series predict,
``~/tare`` zeroes the F/T bias and ``~/target_wrench`` sets F_d through the parameter."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CONFIG, HAVE_RCLPY
from ros_harness import Collector, stamp_of

pytestmark = pytest.mark.ros

if HAVE_RCLPY:
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

CONFIG_FILE = str(CONFIG / 'two_link_wall_impedance.yaml')
NODE = 'impedance_controller'
STIFFNESS = [400.0, 400.0, 400.0, 20.0, 20.0, 20.0]


def _field(message, name: str) -> float:
    return message.position[list(message.name).index(name)]


def _mean_force(states, start: float, end: float) -> float:
    values = [_field(m, 'measured_wrench.0') for m in states.messages
              if start <= stamp_of(m) < end]
    assert values, f'no state between {start} and {end} s'
    return float(np.mean(values))


def test_stiffness_over_ros_is_checked_and_a_valid_change_moves_the_force_as_predicted(
        ros_graph):
    from robot_control.analysis.network import contact_force
    keep = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    states = Collector(ros_graph, JointState, f'/{NODE}/state', keep)
    ros_graph.start('sim_bridge.node', '--params-file', CONFIG_FILE)
    ros_graph.start(f'robot_control.nodes.{NODE}', '--params-file', CONFIG_FILE)
    ros_graph.spin_until(lambda: states.last_stamp() > 0.9, 60, '0.9 s of sim time')
    result = ros_graph.set_parameter(NODE, 'impedance.stiffness',
                                     [-1.0] + STIFFNESS[1:])
    assert not result.successful and 'below the minimum 0' in result.reason
    assert ros_graph.get_parameter(NODE, 'impedance.stiffness') == STIFFNESS
    assert _mean_force(states, 0.7, 0.9) == pytest.approx(
        contact_force(400.0, 5000.0, 0.02), rel=0.05)
    # paused while the gain changes, so that the change takes effect at a known sim time (a
    # fast lockstep graph runs 0.1 s of sim while the parameter service answers)
    set_at = ros_graph.pause(seen_by=states)
    assert ros_graph.set_parameter(NODE, 'impedance.stiffness',
                                   [800.0] + STIFFNESS[1:]).successful
    ros_graph.resume()
    ros_graph.spin_until(lambda: states.last_stamp() > set_at + 0.6, 60, '0.6 s after the change')
    assert _mean_force(states, set_at + 0.4, set_at + 0.6) == pytest.approx(
        contact_force(800.0, 5000.0, 0.02), rel=0.05)


def test_tare_zeroes_the_payload_weight_and_target_wrench_sets_the_parameter(ros_graph):
    keep = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    states = Collector(ros_graph, JointState, f'/{NODE}/state', keep)
    # 0.2 kg hangs below the sensor: untared it reads the weight the robot holds up
    ros_graph.start('sim_bridge.node', '--params-file', CONFIG_FILE, '-p', 'payload:=0.2',
                    '-p', 'wall.enabled:=false')
    ros_graph.start(f'robot_control.nodes.{NODE}', '--params-file', CONFIG_FILE, '-p',
                    'wrench.tare_at_start:=false')
    ros_graph.spin_until(lambda: states.last_stamp() > 0.3, 60, '0.3 s of sim time')
    weight = _field(states.last, 'measured_wrench.2')
    assert weight == pytest.approx(0.2 * 9.81, rel=0.05)
    answer = ros_graph.call(Trigger, f'/{NODE}/tare', Trigger.Request())
    assert answer.success, answer.message
    tared_at = states.last_stamp()
    ros_graph.spin_until(lambda: states.last_stamp() > tared_at + 0.05, 60, 'ticks after tare')
    assert abs(_field(states.last, 'measured_wrench.2')) < 0.02 * weight
    publisher = ros_graph.node.create_publisher(WrenchStamped, f'/{NODE}/target_wrench', 10)
    message = WrenchStamped()
    message.wrench.force.x = 3.0
    ros_graph.spin_until(lambda: (publisher.publish(message), ros_graph.get_parameter(
        NODE, 'force.target'))[1] == [3.0, 0.0, 0.0, 0.0, 0.0, 0.0], 20,
        'force.target from ~/target_wrench')
