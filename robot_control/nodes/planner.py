"""``ros2 run robot_control planner``: a collision-free timed path to a controller's
``~/reference`` (notes end of §4; rclpy adapter of robot_control.planning.request).

The robot comes from sim_bridge's latched ``/sim_bridge/plant_description``; the start, unless
given, is sim_bridge's ``initial_position`` parameter (read once), so a scenario can start the
simulation paused and the plan reaches the controller before t = 0: the node plans, publishes the
trajectory (stamped ``start_time``) on ``/<controller>/reference`` once the controller
subscribes, latches it on ``~/path``, and then (``release_simulation``) unpauses sim_bridge.
Setting ``goal`` (or ``planner``, ``seed``, ...) at run time plans again from the last measured
joint positions, starting ``point_period`` after the last measurement.
"""

from __future__ import annotations

import sys
from typing import Any

from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory

from robot_control import messages as msgs
from robot_control.errors import RobotControlError
from robot_control.model import RobotDescription, description_from_json
from robot_control.nodes.common import (LATEST, STREAM, changes_of, declare_table, fill,
                                        spin_node, validating)
from robot_control.planning.request import PLANNER_PARAMETERS, check_goal, plan, resolve


class PlannerNode(Node):
    """Plans once the robot and the start are known; plans again when a parameter changes."""

    def __init__(self) -> None:
        super().__init__('planner')
        self.values = declare_table(self, PLANNER_PARAMETERS)
        self.robot: RobotDescription | None = None
        self.start: list[float] | None = list(self.values['start']) or None
        self.last_state: JointState | None = None
        self.pending: dict[str, Any] | None = None  # a trajectory waiting for its subscriber
        self.release_after = False  # the pending trajectory unpauses sim_bridge once sent
        self.release_pending = False  # sim_bridge to unpause once the trajectory went out
        self.planned = False
        self.asked_start = False
        self.add_on_set_parameters_callback(validating(self._check))
        self.add_post_set_parameters_callback(self._apply)
        self.path_pub = self.create_publisher(JointTrajectory, '~/path', LATEST)
        self.reference_pub = self.create_publisher(
            JointTrajectory, f'/{self.values["controller"]}/reference', STREAM)
        self.create_subscription(String, msgs.TOPIC_PLANT_DESCRIPTION, self._on_description,
                                 LATEST)
        self.create_subscription(JointState, 'joint_states', self._on_states, STREAM)
        self.parameters_client = self.create_client(GetParameters, '/sim_bridge/get_parameters')
        self.pause_client = self.create_client(SetBool, '/sim_bridge/pause')
        self.create_timer(0.05, self._step)
        self.get_logger().info('waiting for /sim_bridge/plant_description from sim_bridge')

    def _check(self, changes: dict[str, Any]) -> None:
        """Refuse what cannot run: ranges, and (once the robot is known) a goal outside the
        joint limits or in collision -- so ``param get`` shows only a goal that is planned."""
        n = self.robot.n_joints if self.robot is not None else None
        candidate = PLANNER_PARAMETERS.update(self.values, changes, n)
        if self.robot is not None and {'goal', 'scene', 'clearance'} & set(changes):
            check_goal(self.robot.name, self.robot.joint_names, candidate)

    def _apply(self, parameters: list[Parameter]) -> None:
        changes = changes_of(parameters)
        self.values.update(changes)
        if self.robot is not None and self.last_state is not None:
            self.start = list(self.last_state.position[:self.robot.n_joints])
            start_time = msgs.seconds(self.last_state.header.stamp) + self.values['point_period']
            self._plan(start_time, release=False)

    def _on_description(self, message: String) -> None:
        self.robot = description_from_json(message.data)

    def _on_states(self, message: JointState) -> None:
        self.last_state = message

    def _step(self) -> None:
        """Ask sim_bridge for the start; plan; deliver what waits for its subscriber."""
        if self.pending is not None:
            self._deliver()
            return
        if self.release_pending and self.pause_client.service_is_ready():
            self.release_pending = False
            self.pause_client.call_async(SetBool.Request(data=False))
            self.get_logger().info('released the simulation (sim_bridge ~/pause false)')
        if self.robot is None or self.planned:
            return
        if self.start is None:
            if not self.asked_start and self.parameters_client.service_is_ready():
                self.asked_start = True
                future = self.parameters_client.call_async(
                    GetParameters.Request(names=['initial_position']))
                future.add_done_callback(self._on_initial_position)
            return
        self.planned = True  # later plans come from parameter changes
        self._plan(self.values['start_time'], release=self.values['release_simulation'])

    def _on_initial_position(self, future: Any) -> None:
        value = future.result().values[0].double_array_value
        self.start = list(value) or [0.0] * (self.robot.n_joints if self.robot else 0)

    def _plan(self, start_time: float, release: bool) -> None:
        robot = self.robot
        assert robot is not None and self.start is not None
        values = dict(self.values, start_time=start_time)
        try:
            outcome = plan(robot.name, robot.joint_names, resolve(values, robot.n_joints),
                           self.start)
        except RobotControlError as error:
            self.get_logger().error(f'planning refused: {error}')
            return
        for line in outcome.lines():
            self.get_logger().info(line)
        if not outcome.result.success or not outcome.followed_free:
            self.get_logger().error('no collision-free plan: nothing sent')
            return
        self.pending = outcome.message
        self.release_after = release
        path = {'header': outcome.message['header'], 'joint_names': list(robot.joint_names),
                'points': [{'positions': q.tolist(), 'velocities': [], 'accelerations': [],
                            'effort': [], 'time_from_start': {'sec': 0, 'nanosec': 0}}
                           for q in outcome.result.path]}
        self.path_pub.publish(fill(JointTrajectory(), path))
        self._deliver()

    def _deliver(self) -> None:
        """Publish the trajectory once the controller subscribes; then release the sim."""
        if self.pending is None or self.reference_pub.get_subscription_count() < 1:
            return
        self.reference_pub.publish(fill(JointTrajectory(), self.pending))
        self.get_logger().info(f'sent {len(self.pending["points"])} points to '
                               f'{self.reference_pub.topic_name}')
        self.pending = None
        self.release_pending = self.release_after


def main(args: list[str] | None = None) -> int:
    """Spin the node until Ctrl-C."""
    return spin_node(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
