"""``ros2 run robot_control player BAG --params FILE``: a bag into a live controller, in lockstep.

Deterministic replay over ROS: it publishes the plant description (on
/sim_bridge/plant_description, and the URDF on /robot_description, from FILE's sim_bridge
section) and waits, paused, until the controller is subscribed and publishing; then, tick by
tick, publishes the recorded tick -- /wrench, /sim_bridge/applied_voltage, /joint_states, all
stamped t_k -- and waits for the controller's motor_voltage answer stamped t_k before the next
one. The answers are compared with the recorded commands of the same stamp; the largest
difference is printed and the exit status is 1 beyond --tolerance.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from robot_control import messages as msgs
from robot_control.bag import read_bag
from robot_control.model import description_to_json
from robot_control.nodes.common import LATEST, PUBLISHED, STREAM, fill
from robot_control.replay import robot_description, sim_parameters
from robot_control.scenario import load_scenario
from sim_bridge.urdf import robot_urdf


class PlayerNode(Node):
    """Publishes recorded measurements one at a time and collects the answers."""

    def __init__(self, scenario_path: str) -> None:
        super().__init__('player')
        scenario = load_scenario(scenario_path)
        self.robot = robot_description(scenario)
        self.description_pub = self.create_publisher(String, msgs.TOPIC_PLANT_DESCRIPTION,
                                                     LATEST)
        self.description_pub.publish(String(data=description_to_json(self.robot)))
        resolved = sim_parameters(scenario)
        self.urdf_pub = self.create_publisher(String, msgs.TOPIC_ROBOT_DESCRIPTION, LATEST)
        self.urdf_pub.publish(String(data=robot_urdf(resolved['robot'], resolved)))
        self.state_pub = self.create_publisher(JointState, 'joint_states', PUBLISHED)
        self.applied_pub = self.create_publisher(JointState, msgs.TOPIC_APPLIED_VOLTAGE,
                                                 PUBLISHED)
        self.wrench_pub = self.create_publisher(WrenchStamped, 'wrench', PUBLISHED)
        self.answers: dict[int, np.ndarray] = {}
        self.create_subscription(JointState, 'motor_voltage', self._on_answer, STREAM)

    def _on_answer(self, message: JointState) -> None:
        self.answers[msgs.stamp_ns(message.header.stamp)] = np.asarray(message.effort)

    def spin_until(self, predicate, timeout: float) -> bool:
        """Spin until ``predicate()`` or the timeout."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            rclpy.spin_once(self, timeout_sec=0.01)
            if predicate():
                return True
        return False


def play(node: PlayerNode, bag_path: str, timeout: float) -> tuple[int, float]:
    """(ticks answered, largest |answer - recorded|)."""
    contents = read_bag(bag_path)
    states = contents.topic(msgs.TOPIC_JOINT_STATES)
    recorded = {m.stamp_ns: np.asarray(m.message.effort)
                for m in contents.topic(msgs.TOPIC_MOTOR_VOLTAGE)}
    wrenches = {m.stamp_ns: m.message for m in contents.topic(msgs.TOPIC_WRENCH)}
    applied = {m.stamp_ns: m.message for m in contents.topic(msgs.TOPIC_APPLIED_VOLTAGE)}
    publishers = [node.state_pub, node.applied_pub] + ([node.wrench_pub] if wrenches else [])
    ready = node.spin_until(lambda: all(p.get_subscription_count() > 0 for p in publishers)
                            and node.count_publishers('motor_voltage') > 0, timeout)
    if not ready:
        raise RuntimeError('no controller subscribed to joint_states and publishing '
                           'motor_voltage')
    worst, answered = 0.0, 0
    previous = np.zeros(node.robot.n_joints)
    for state in states:
        stamp = state.stamp_ns
        if stamp in wrenches:
            node.wrench_pub.publish(_copy(wrenches[stamp], WrenchStamped()))
        volts = applied.get(stamp)
        # the player is the plant here: its measurements carry its name (controllers take
        # measurements from the node that publishes the plant description only)
        source = node.get_fully_qualified_name()
        applied_now = _copy(volts, JointState()) if volts is not None else fill(
            JointState(), msgs.voltages(stamp * 1e-9, node.robot.motor_joint_names, previous))
        applied_now.header.frame_id = source
        node.applied_pub.publish(applied_now)
        measurement = _copy(state.message, JointState())
        measurement.header.frame_id = source
        node.state_pub.publish(measurement)
        if not node.spin_until(lambda: stamp in node.answers, timeout):
            raise RuntimeError(f'no answer to the joint_states of t={stamp * 1e-9}')
        if stamp in recorded:
            worst = max(worst, float(np.max(np.abs(node.answers[stamp] - recorded[stamp]))))
            previous = recorded[stamp]
            answered += 1
    return answered, worst


def _copy(source, target):
    """A decoded bag message into an rclpy message (same field names)."""
    for name in target.get_fields_and_field_types():
        value = getattr(source, name)
        current = getattr(target, name)
        if hasattr(current, 'get_fields_and_field_types'):
            _copy(value, current)
        else:
            setattr(target, name, list(value) if isinstance(value, (list, tuple, np.ndarray))
                    else value)
    return target


def main(argv: list[str] | None = None) -> int:
    """Play, compare, exit 0 within tolerance."""
    argv = rclpy.utilities.remove_ros_args(sys.argv if argv is None else argv)[1:]
    parser = argparse.ArgumentParser(prog='player')
    parser.add_argument('bag')
    parser.add_argument('--params', required=True, help='scenario parameter file')
    parser.add_argument('--tolerance', type=float, default=1e-9)
    parser.add_argument('--timeout', type=float, default=15.0)
    args = parser.parse_args(argv)
    rclpy.init()
    node = PlayerNode(args.params)
    try:
        answered, worst = play(node, args.bag, args.timeout)
    except RuntimeError as error:
        print(f'player: {error}', file=sys.stderr)
        return 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    verdict = 'within' if worst <= args.tolerance else 'BEYOND'
    print(f'played {answered} ticks: /motor_voltage largest difference {worst:.3g} V '
          f'({verdict} tolerance {args.tolerance:g})')
    return 0 if worst <= args.tolerance else 1


if __name__ == '__main__':
    sys.exit(main())
