"""Shared controller node: joint_states (+ wrench, + ~/reference) in, motor_voltage out.

The robot model comes from sim_bridge's latched ``/robot_description`` (the same MJCF the
simulator runs). Every joint_states message gets exactly one motor_voltage answer, so the
node works in lockstep and in real time alike. Gains are ROS parameters declared from the
controller's ParamTable; an update is validated whole (ranges, then the stability rules) in the
on-set callback and swapped in by the post-set callback, between two ticks.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

from robot_control import messages as msgs
from robot_control.controllers.base import Controller
from robot_control.errors import GainError
from robot_control.model import description_from_json
from robot_control.nodes.common import (LATEST, PUBLISHED, STREAM, changes_of, declare_table, fill,
                                        spin_node, validating)
from robot_control.signals import ReferenceSample
from robot_control.trajectories import Trajectory


class ControllerNode(Node):
    """One control law as a node."""

    def __init__(self, controller_class: type[Controller]) -> None:
        super().__init__(controller_class.NODE_NAME)
        self.controller_class = controller_class
        self.table = controller_class.PARAMETERS
        self.values = declare_table(self, self.table)
        self.controller: Controller | None = None
        self.period = 0.001
        self.last_stamp: float | None = None
        self.wrench: WrenchStamped | None = None
        self.trajectory: Trajectory | None = None
        self.torque_per_amp = np.zeros(0)
        self.add_on_set_parameters_callback(validating(self._check))
        self.add_post_set_parameters_callback(self._apply)
        self.voltage_pub = self.create_publisher(Float64MultiArray, 'motor_voltage', PUBLISHED)
        self.state_pub = self.create_publisher(Float64MultiArray, '~/state', PUBLISHED)
        self.desired_pub = self.create_publisher(JointTrajectory, '~/desired', PUBLISHED)
        self.create_subscription(String, '/robot_description', self._on_description, LATEST)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, STREAM)
        self.create_subscription(WrenchStamped, 'wrench', self._on_wrench, STREAM)
        self.create_subscription(JointTrajectory, '~/reference', self._on_reference, STREAM)
        self.get_logger().info('waiting for /robot_description from sim_bridge')

    # -- parameters ----------------------------------------------------------------------
    def _check(self, changes: dict[str, Any]) -> None:
        """Refuse (raise) unless the whole new set is valid; no side effects."""
        if self.controller is None:
            self.table.update(self.values, changes)
        else:
            self.controller.validated(changes)

    def _apply(self, parameters: list[Parameter]) -> None:
        changes = changes_of(parameters)
        self.values.update(changes)
        if self.controller is not None:
            self.controller.set_parameters(changes)
            self.get_logger().info(f'gains changed: {changes}')

    # -- inputs --------------------------------------------------------------------------
    def _on_description(self, message: String) -> None:
        robot, period = description_from_json(message.data)
        if self.controller is not None and self.controller.robot == robot:
            return
        try:
            self.controller = self.controller_class(robot, self.values)
        except GainError as error:
            self.get_logger().error(f'parameters refused for robot {robot.name!r}: {error}')
            return
        self.period = period
        self.torque_per_amp = msgs.torque_per_amp(robot.motors)
        self.get_logger().info(f'controlling {robot.name} ({", ".join(robot.joint_names)})')

    def _on_wrench(self, message: WrenchStamped) -> None:
        self.wrench = message

    def _on_reference(self, message: JointTrajectory) -> None:
        """Follow a trajectory: cubic segments through its points (velocities if given)."""
        if self.controller is None:
            return
        robot = self.controller.robot
        order = [list(message.joint_names).index(n) for n in robot.joint_names]
        start = msgs.seconds(message.header.stamp)
        if start == 0.0:  # ROS convention: an unstamped trajectory starts now (sim time)
            start = self.last_stamp or 0.0
        times = [start + msgs.seconds(p.time_from_start) for p in message.points]
        positions = [[p.positions[i] for i in order] for p in message.points]
        velocities = [[p.velocities[i] for i in order] if p.velocities else
                      [0.0] * len(order) for p in message.points]
        self.trajectory = Trajectory.polynomial(times, positions, velocities, order=3)
        self.get_logger().info(f'following a trajectory of {len(times)} points')

    def _reference(self, time: float) -> ReferenceSample:
        if self.trajectory is None:
            return self.controller.reference(time)
        q, qd, qdd = self.trajectory.sample(time)
        return ReferenceSample(np.atleast_1d(q), np.atleast_1d(qd), np.atleast_1d(qdd))

    def _on_joint_states(self, message: JointState) -> None:
        if self.controller is None:
            return
        measurement = msgs.measurement_from_joint_state(
            message, self.wrench, self.torque_per_amp, np.zeros(len(self.torque_per_amp)))
        if measurement.time == self.last_stamp:
            return  # sim_bridge re-offered a measurement already answered
        dt = self.period
        if self.last_stamp is not None and measurement.time > self.last_stamp:
            gap = measurement.time - self.last_stamp
            dt = self.period if abs(gap - self.period) < 1e-9 else gap
        elif self.last_stamp is not None and measurement.time < self.last_stamp:
            self.controller.reset()  # the simulator was reset
        self.last_stamp = measurement.time
        reference = self._reference(measurement.time)
        command = self.controller.update(measurement, reference, dt)
        robot = self.controller.robot
        self.voltage_pub.publish(fill(Float64MultiArray(),
                                      msgs.float64_array(command, robot.motor_joint_names)))
        self.desired_pub.publish(fill(JointTrajectory(), msgs.desired_point(
            measurement.time, robot.joint_names, reference)))
        self.state_pub.publish(fill(Float64MultiArray(),
                                    msgs.controller_state(self.controller.last_state)))


def run_controller(controller_class: type[Controller], args: list[str] | None = None) -> int:
    """Entry point body for one controller executable."""
    return spin_node(lambda: ControllerNode(controller_class), args)
