"""Shared controller node: one tick's measurement in, one stamped motor_voltage answer out.

The robot model comes from sim_bridge's latched ``/sim_bridge/plant_description`` (the
same MJCF the simulator runs; the URDF on ``/robot_description`` is for ROS's tools). A tick
is complete when ``joint_states``, sim_bridge's ``applied_voltage`` (and ``wrench`` on robots
with the sensor) of one stamp t_k have arrived, in any order; the answer on ``motor_voltage``
carries that stamp and this node's name (the per-tick contract in robot_control.messages), and
so do ``~/desired`` and ``~/state``. A measurement seen again
(sim_bridge re-offers one it is still waiting on) gets the same answer re-sent, never a second
update; an earlier stamp than the last (the simulation was reset) resets the controller.

The node subscribes to its inputs only once it has a robot and valid gains, and once every
subscriber the graph knows of its outputs is matched, so sim_bridge -- which publishes the first
measurement only when a controller listens -- and any recorder see the run from t = 0. Gains
are ROS parameters declared from the controller's ParamTable; an update is validated whole in
the on-set callback and swapped in by the post-set callback, between two ticks.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from robot_control import messages as msgs
from robot_control import wire
from robot_control.controllers.base import Controller
from robot_control.controllers.inputs import ServiceInput, TopicInput
from robot_control.errors import ConfigError, GainError
from robot_control.model import RobotDescription, description_from_json
from robot_control.nodes.common import (COMMANDS, DISCOVERY_SETTLE, LATEST, PUBLISHED,
                                        Diagnostics, QUIET_PUBLISHER, QUIET_SUBSCRIPTION,
                                        STREAM, changes_of, declare_table, message_type,
                                        node_names, spin_node, validating)
from robot_control.reach import ReachMonitor, monitor_for
from robot_control.signals import ReferenceSample
from robot_control.task_space import quaternion_matrix
from robot_control.ticks import TickAssembler
from robot_control.trajectories import Trajectory, check_joint_points

STATES, APPLIED, WRENCH = 'joint_states', 'applied_voltage', 'wrench'
WORLD_FRAMES = ('', 'world')  # the frames a target may be given in (no TF lookup yet)


class ControllerNode(Node):
    """One control law as a node."""

    def __init__(self, controller_class: type[Controller]) -> None:
        super().__init__(controller_class.NODE_NAME)
        self.controller_class = controller_class
        self.table = controller_class.PARAMETERS
        self.values = declare_table(self, self.table)
        self.controller: Controller | None = None
        self.robot: RobotDescription | None = None
        self.last_stamp: int | None = None  # ns of the last measurement answered
        self.last_answer: bytes | None = None  # CDR, re-sent as it is
        self._wire: dict[str, wire.ShapedEncoder] = {}
        self.trajectory: Trajectory | None = None
        self.reach: ReachMonitor | None = None
        self.torque_per_amp = np.zeros(0)
        self.assembler = TickAssembler((STATES, APPLIED))
        self.source = self.get_fully_qualified_name()
        self.add_on_set_parameters_callback(validating(self._check))
        self.add_post_set_parameters_callback(self._apply)
        quiet = {'event_callbacks': QUIET_PUBLISHER}
        self.voltage_pub = self.create_publisher(JointState, 'motor_voltage', COMMANDS, **quiet)
        self.state_pub = self.create_publisher(JointState, '~/state', PUBLISHED, **quiet)
        self.desired_pub = self.create_publisher(JointTrajectory, '~/desired', PUBLISHED,
                                                 **quiet)
        # latched: the newest status, sent at once on every gain change and fault transition
        self.status_pub = self.create_publisher(DiagnosticStatus, '~/status', LATEST)
        self.diagnostics = Diagnostics(self)
        self._fault = ''
        self.create_subscription(String, msgs.TOPIC_PLANT_DESCRIPTION, self._on_description,
                                 LATEST)
        self.create_subscription(JointTrajectory, '~/reference', self._on_reference, STREAM)
        self.create_subscription(PoseStamped, '~/target_pose', self._on_target_pose, STREAM)
        self.tick_subscriptions: list[Any] = []  # spin_node's TickLoop waits on these
        self._warning_said = ''
        self.plant_names: set[str] = set()  # the node(s) that publish the plant description
        self.foreign: dict[str, int] = {}  # measurements not from the plant, per topic
        self.refused_inputs: dict[str, int] = {}  # external inputs refused, per topic
        self.last_refusal = ''
        self._created = time.monotonic()
        self._ready_timer = self.create_timer(0.05, self._subscribe_when_ready)
        self.create_timer(1.0, self._publish_status)
        self.create_service(Trigger, '~/reset', self._reset)
        # called by sim_bridge at a switch (robot_control.switching): true = the drives are
        # this node's from the next new measurement (bumpless), false = standby
        self.create_service(SetBool, '~/activate', self._activate)
        self.drives = ''  # 'active' or 'standby' once sim_bridge said so
        self.not_controlling = ''  # why the parameters were refused for the robot
        for spec in controller_class.INPUTS:  # what the law takes beyond its measurement
            if isinstance(spec, ServiceInput):
                self.create_service(Trigger, spec.name,
                                    lambda request, response, spec=spec:
                                    self._law_service(spec, response))
            else:
                self.create_subscription(message_type(spec.msgtype), spec.name,
                                         lambda message, spec=spec:
                                         self._law_topic(spec, message), STREAM)
        self.get_logger().info('waiting for /sim_bridge/plant_description from sim_bridge')

    # -- parameters ----------------------------------------------------------------------
    def _check(self, changes: dict[str, Any]) -> None:
        """Refuse (raise) unless the whole new set is valid; no side effects. Before the robot
        is known nothing can be checked, so nothing is accepted: `ros2 param get` never shows
        a gain that is not running."""
        if self.controller is not None:
            self.controller.validated(changes)
            return
        candidate = self.table.update(self.values, changes)  # the range and type errors first
        if self.robot is None:
            raise GainError('robot not known yet: gains are checked against the robot '
                            'sim_bridge announces on /sim_bridge/plant_description; set them '
                            'once the controller runs (or give them in the parameter file)')
        self.controller_class(self.robot, candidate)  # the set the file gave was refused

    def _apply(self, parameters: list[Parameter]) -> None:
        changes = changes_of(parameters)
        self.values.update(changes)
        if self.controller is not None:
            self.controller.set_parameters(changes)
            self.get_logger().info(f'gains changed: {changes}')
        elif self.robot is not None:  # a valid set at last: start controlling
            self._start_controller(self.robot)
        self._publish_status()

    def _reset(self, request: Trigger.Request, response: Trigger.Response
               ) -> Trigger.Response:
        """Integrators, filters and estimates back to their start (the next tick uses them,
        and the law joins its reference from where the robot is); the tare is kept."""
        if self.controller is None:
            response.success, response.message = False, 'not controlling yet'
            return response
        self.controller.reset()
        response.success = True
        response.message = (f'{self.get_name()} reset at t={(self.last_stamp or 0) * 1e-9:.6f} '
                            's: integrators, filters and estimates; the law starts again from '
                            'the present state' + self.controller.RESET_KEEPS)
        self.get_logger().info(response.message)
        return response

    def _activate(self, request: SetBool.Request, response: SetBool.Response
                  ) -> SetBool.Response:
        """sim_bridge hands this node the drives (true: its law starts from the present
        state and the applied voltage at the next new measurement -- it has answered the
        last one) or puts it on standby (false: its answers are not applied, what its law
        integrates is held). Refused when not controlling, with the reason."""
        if not request.data:
            self.drives = 'standby'
            response.success, response.message = True, 'on standby'
        elif self.controller is None:
            response.success = False
            response.message = 'not controlling: ' + (
                self.not_controlling or 'no robot yet (/sim_bridge/plant_description)')
        else:
            self.controller.activate()
            self.drives = 'active'
            response.success = True
            response.message = (f'active from the measurement after '
                                f't={(self.last_stamp or 0) * 1e-9:.6f} s (bumpless)')
        self.get_logger().info(f'~/activate {str(request.data).lower()}: {response.message}')
        self._publish_status()
        return response

    def _law_service(self, spec: ServiceInput, response: Trigger.Response
                     ) -> Trigger.Response:
        """A service the law declared (Controller.INPUTS): its method, at the next tick."""
        if self.controller is None:
            response.success, response.message = False, 'not controlling yet'
            return response
        getattr(self.controller, spec.method)()
        response.success = True
        response.message = spec.answer.format(t=(self.last_stamp or 0) * 1e-9)
        self.get_logger().info(response.message)
        return response

    def _law_topic(self, spec: TopicInput, message: Any) -> None:
        """A topic the law declared: its message as parameter changes, validated like any set
        (refused: counted, WARN)."""
        try:
            changes = spec.to_parameters(message)
        except ValueError as error:
            self._refuse_input(spec.name, str(error))
            return
        result = self.set_parameters([Parameter(k, value=v) for k, v in changes.items()])
        refused = [r.reason for r in result if not r.successful]
        if refused:
            self._refuse_input(spec.name, refused[0])

    def _after_law_updates(self, controller: Controller, changes: dict[str, Any]) -> None:
        """Parameters the law changed itself (a tare: ``wrench.offset``, so ``param get``
        shows it and it can be given back), or a new warning (a refused tare: WARN)."""
        if changes:
            result = self.set_parameters([Parameter(k, value=v) for k, v in changes.items()])
            for r in result:
                if not r.successful:
                    self.get_logger().error(f'{", ".join(changes)} could not be kept: '
                                            f'{r.reason}')
        self._warning_said = controller.warning
        if self._warning_said:
            self.get_logger().warn(self._warning_said)
        self._publish_status()

    def _publish_status(self) -> None:
        """~/status: running or not, measurement faults, and the values the law runs with
        (``param.<name>``, JSON) -- what ``ros2 param get`` must agree with."""
        controller = self.controller
        running = controller.values if controller is not None else {}
        fields = {'controlling': str(controller is not None).lower(),
                  'robot': self.robot.name if self.robot is not None else '',
                  'last_stamp': f'{(self.last_stamp or 0) * 1e-9:.6f}',
                  'measurement_faults': str(controller.measurement_faults if controller
                                            else 0),
                  'fault': controller.fault if controller else '',
                  'drives': self.drives,
                  'switches': str(controller.switches if controller else 0)}
        warning = controller.warning if controller else ''
        if not warning and controller is not None and self.reach is not None:
            warning = self.reach.warning
        fields |= {'frozen_ticks': str(controller.frozen_ticks if controller else 0),
                   'resumes': str(controller.resumes if controller else 0),
                   'refused_inputs': ', '.join(f'{k}: {v}' for k, v in
                                               self.refused_inputs.items()),
                   'plant': ', '.join(sorted(self.plant_names)),
                   'foreign_measurements': ', '.join(f'{k}: {v}' for k, v in
                                                     self.foreign.items()),
                   'contested_ticks': str(self.assembler.contested_ticks),
                   'last_refusal': self.last_refusal, 'warning': warning}
        fields |= {f'param.{k}': json.dumps(v.tolist() if isinstance(v, np.ndarray) else v)
                   for k, v in running.items()}
        output = controller._last_output if controller is not None else None
        broken = output is not None and not np.isfinite(output).all()
        if broken or fields['fault'].endswith('zero volts'):
            level = DiagnosticStatus.ERROR
            message = fields['fault'] or 'the law output a non-finite command'
        else:  # the first that holds, in this order, is the WARN's message
            contested = self.assembler.contested_ticks
            message = next((text for text in (
                fields['fault'], warning, self.last_refusal,
                self.foreign and 'measurements not from the plant dropped: '
                + fields['foreign_measurements'],
                contested and f'{contested} contested ticks held',
                controller is None and ('not controlling: ' + self.not_controlling
                                        if self.not_controlling else 'not controlling'))
                if text), '')
            level = DiagnosticStatus.WARN if message else DiagnosticStatus.OK
            message = message or ('on standby (another controller owns the drives)'
                                  if self.drives == 'standby' else 'controlling')
        status = DiagnosticStatus(level=level, name=self.get_name(), message=message,
                                  values=[KeyValue(key=k, value=v) for k, v in fields.items()])
        self.status_pub.publish(status)
        self.diagnostics.hardware_id = fields['robot']
        self.diagnostics.publish(status)

    # -- inputs --------------------------------------------------------------------------
    def _on_description(self, message: String) -> None:
        self.plant_names = set()  # bound again at the next measurement
        robot = description_from_json(message.data)
        if robot == self.robot:
            return
        self.robot = robot
        self.controller = None
        self._start_controller(robot)

    def _start_controller(self, robot: RobotDescription) -> None:
        try:
            self.controller = self.controller_class(robot, self.values)
        except (GainError, ConfigError) as error:
            self.not_controlling = f'parameters refused for robot {robot.name!r}: {error}'
            self.get_logger().error(f'{self.not_controlling}; not controlling until a valid '
                                    'set is given')
            self._publish_status()
            return
        self.not_controlling = ''
        self.torque_per_amp = msgs.torque_per_amp(robot.motors)
        self.reach = monitor_for(self.controller)  # a target not reached: WARN (once)
        self._wire = {name: wire.ShapedEncoder(msgtype) for name, msgtype in (
            ('voltage', msgs.JOINT_STATE), ('desired', msgs.JOINT_TRAJECTORY),
            ('state', msgs.JOINT_STATE))}
        self.assembler = TickAssembler((STATES, APPLIED, WRENCH) if robot.has_ft_sensor
                                       else (STATES, APPLIED))
        self.get_logger().info(f'controlling {robot.name} ({", ".join(robot.joint_names)})')

    def _subscribe_when_ready(self) -> None:
        """Listen once there is a controller and every known recorder hears our outputs."""
        if self.controller is None or self.tick_subscriptions or \
                time.monotonic() - self._created < DISCOVERY_SETTLE:
            return
        for publisher in (self.voltage_pub, self.state_pub, self.desired_pub):
            if publisher.get_subscription_count() < self.count_subscribers(publisher.topic_name):
                return  # a subscriber is known but not matched yet: it would miss t = 0
        self._ready_timer.cancel()
        # The parts of a tick, in any order (DDS keeps none across topics): spin_node's
        # TickLoop waits on these alone and answers when the last part of a stamp comes.
        # They are taken as CDR bytes and read by robot_control.wire (rclpy's conversion costs
        # more than the rest of a tick); the answers go out as bytes too.
        sides = [(JointState, msgs.TOPIC_APPLIED_VOLTAGE, APPLIED, wire.read_joint_state)]
        if WRENCH in self.assembler.parts:
            sides.append((WrenchStamped, 'wrench', WRENCH, wire.read_wrench_stamped))
        self.tick_subscriptions = [self.create_subscription(
            msg_type, topic, lambda raw, part=part, msg_type=msg_type, read=read: self._on_part(
                part, read(raw) or deserialize_message(raw, msg_type), raw=raw),
            STREAM, raw=True, event_callbacks=QUIET_SUBSCRIPTION)
            for msg_type, topic, part, read in sides]
        self.tick_subscriptions.append(self.create_subscription(
            JointState, 'joint_states', lambda raw: self._on_states(
                wire.read_joint_state(raw) or deserialize_message(raw, JointState), raw),
            STREAM, raw=True, event_callbacks=QUIET_SUBSCRIPTION))
        self.get_logger().info('ready: answering joint_states')

    def _on_reference(self, message: JointTrajectory) -> None:
        """Follow a trajectory: cubic segments through its points (velocities if given).
        Refused (counted, WARN): a value that is not finite, a point outside the joint
        limits, joints that are not the robot's."""
        if self.controller is None:
            return
        start = msgs.seconds(message.header.stamp)
        if start == 0.0:  # ROS convention: an unstamped trajectory starts now (sim time)
            start = (self.last_stamp or 0) * 1e-9
        points = [(msgs.seconds(p.time_from_start), list(p.positions), list(p.velocities))
                  for p in message.points]
        try:
            trajectory = msgs.trajectory_from_points(self.controller.robot.joint_names,
                                                     list(message.joint_names), start, points)
            check_joint_points(self.controller, list(message.joint_names),
                               [q for _, q, _ in points], [v for _, _, v in points])
        except (ConfigError, GainError, ValueError) as error:
            self._refuse_input('~/reference', str(error))
            return
        self.trajectory = trajectory
        self.get_logger().info(f'following a trajectory of {len(points)} points from '
                               f't={start:g} s')

    def _refuse_input(self, topic: str, reason: str) -> None:
        """An external input that never reaches the law: counted, said (WARN), in ~/status."""
        self.refused_inputs[topic] = self.refused_inputs.get(topic, 0) + 1
        self.last_refusal = f'{topic} refused: {reason}'
        self.get_logger().warn(self.last_refusal)
        self._publish_status()

    def _on_target_pose(self, message: PoseStamped) -> None:
        """Task space: move the tool to the pose in target.duration (from the present desired
        state: a stream of targets moves smoothly; the goal already moved to is not restarted).
        Refused (counted, WARN): not finite, a frame other than the world, out of reach."""
        task = getattr(self.controller, 'task', None)
        if task is None or task.start is None:
            self._refuse_input('~/target_pose', 'not a task-space controller that is running '
                               '(space: task)')
            return
        p, o = message.pose.position, message.pose.orientation
        frame = message.header.frame_id
        if frame not in WORLD_FRAMES:
            self._refuse_input('~/target_pose', f'frame_id {frame!r}: give the pose in the '
                               f'world frame ({" or ".join(repr(f) for f in WORLD_FRAMES)})')
            return
        try:
            rotation = quaternion_matrix([o.w, o.x, o.y, o.z])
            start = msgs.seconds(message.header.stamp) or (self.last_stamp or 0) * 1e-9
            moved = task.move_to(start, [p.x, p.y, p.z], rotation,
                                 self.controller.values['target.duration'])
        except (GainError, ValueError) as error:
            self._refuse_input('~/target_pose', str(error))
            return
        if moved:
            self.get_logger().info(f'moving the tool to ({p.x:g}, {p.y:g}, {p.z:g}) from '
                                   f't={start:g}')

    def _reference(self, time: float) -> ReferenceSample:
        if self.trajectory is None:
            return self.controller.reference(time)
        return ReferenceSample.of(self.trajectory, time)

    def _on_states(self, message: Any, raw: bytes | None = None) -> None:
        """A measurement: answer it when its tick is complete; a re-offered one (the stamp
        answered last) gets the same answer again."""
        if self.controller is None or not self._from_plant(STATES, message):
            return
        stamp = msgs.stamp_ns(message.header.stamp)
        if stamp == self.last_stamp and self.last_answer is not None:
            self.voltage_pub.publish(self.last_answer)
            return
        self._on_part(STATES, message, stamp, raw)

    def _from_plant(self, part: str, message: Any) -> bool:
        """Whether a measurement comes from the plant this node is bound to -- the node that
        publishes /sim_bridge/plant_description, named in joint_states' and applied_voltage's
        frame_id (the wrench's is the sensor frame) -- else it is counted as foreign and
        dropped."""
        frame = message.header.frame_id
        if part == WRENCH:
            robot = self.robot
            ok = robot is not None and frame == robot.ft_frame
        else:
            if not self.plant_names:
                self.plant_names = node_names(self.get_publishers_info_by_topic(
                    msgs.TOPIC_PLANT_DESCRIPTION))
            ok = frame in self.plant_names
        if not ok:
            topic = {STATES: 'joint_states', APPLIED: msgs.TOPIC_APPLIED_VOLTAGE,
                     WRENCH: 'wrench'}[part]
            self.foreign[topic] = self.foreign.get(topic, 0) + 1
            if sum(self.foreign.values()) == 1:
                self.get_logger().warn(f'a {topic} message not from the plant (frame_id '
                                       f'{frame!r}, bound to {sorted(self.plant_names)}) '
                                       'dropped; counted in ~/status')
        return ok

    def _on_part(self, part: str, message: Any, stamp: int | None = None,
                 raw: bytes | None = None) -> None:
        """File one part of a tick; answer the tick it completes."""
        if self.controller is None or part != STATES and not self._from_plant(part, message):
            return
        if stamp is None:
            stamp = msgs.stamp_ns(message.header.stamp)
        tick = self.assembler.add(part, stamp, message, raw)
        if tick is not None:
            self._answer(stamp, tick)

    def _answer(self, stamp: int, tick: dict[str, Any]) -> None:
        """One complete tick: update the law, publish the command, the reference, the state."""
        controller = self.controller
        assert controller is not None
        robot = controller.robot
        applied = np.asarray(tick[APPLIED].effort, dtype=float)
        measurement = msgs.measurement_from_joint_state(tick[STATES], tick.get(WRENCH),
                                                        self.torque_per_amp, applied)
        period = robot.control_period  # the plant's, as its gains were checked at
        dt = period
        if self.last_stamp is not None and stamp > self.last_stamp:
            gap = (stamp - self.last_stamp) * 1e-9
            dt = period if abs(gap - period) < 1e-9 else gap
        elif self.last_stamp is not None and stamp < self.last_stamp:
            controller.reset()  # the simulation was reset (or restarted)
            self.assembler.clear()
            if self.reach is not None:
                self.reach.reset()
        self.last_stamp = stamp
        reference = self._reference(measurement.time)
        if self.assembler.contested:  # a second publisher's part came for this stamp
            command = controller.hold(f'the measurement at t={measurement.time:.6f} s was '
                                      'contested (a part of it came twice, different)')
        else:
            command = controller.step(measurement, reference, dt)
            stalled = self.reach.update(measurement, reference) if self.reach else ''
            if stalled:  # logged once; WARN on ~/status and /diagnostics while it lasts
                self.get_logger().warn(stalled)
                self._publish_status()
        changes = controller.parameter_updates()
        if changes or controller.warning != self._warning_said:
            self._after_law_updates(controller, changes)
        mode = controller.fault.rsplit(': ', 1)[-1] if controller.fault else ''
        if mode != self._fault:  # held, zero volts, or fine again: said once each
            if mode:
                self.get_logger().error(controller.fault)
            else:
                self.get_logger().info('measurements finite again: controlling')
            self._fault = mode
            self._publish_status()
        time, encoders, state = measurement.time, self._wire, controller.last_state
        self.last_answer = encoders['voltage'].encode(
            None, stamp, (command,),
            lambda: msgs.voltages(time, robot.motor_joint_names, command, self.source))
        self.voltage_pub.publish(self.last_answer)
        desired = controller.desired(time, reference)  # the target the law follows
        target = desired.sample
        self.desired_pub.publish(encoders['desired'].encode(
            (desired.names, len(target.position), len(target.velocity),
             len(target.acceleration), len(desired.effort)),
            stamp, (target.position, target.velocity, target.acceleration, desired.effort),
            lambda: msgs.desired_point(time, desired.names, target, desired.effort,
                                       desired.frame)))
        self.state_pub.publish(encoders['state'].encode(
            tuple((key, len(value)) for key, value in state.items()), stamp,
            tuple(state.values()), lambda: msgs.controller_state(time, state,
                                                                 controller.state_names)))


def run_controller(controller_class: type[Controller], args: list[str] | None = None) -> int:
    """Entry point body for one controller executable."""
    return spin_node(lambda: ControllerNode(controller_class), args)
