"""``ros2 run robot_control sim_bridge``: the plant as a ROS 2 node (rclpy adapter only).

Lockstep: after publishing the measurement of step k the node waits for the command that
answers it, then steps -- nothing times out on the happy path, and with no controller the
simulation stays paused (said once). Realtime: a thread paces the steps to the wall clock and
holds the last command; ``~/status`` reports the real-time factor and overruns at 1 Hz.
Both: a watchdog (sim time in lockstep, wall time in realtime) zeroes the volts when commands
stop, NaN / wrong-length commands and commands while two nodes publish on motor_voltage are
rejected and counted, and ``~/estop`` latches zero volts until ``~/clear_estop``.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from robot_control import messages as msgs
from robot_control.errors import CommandError
from robot_control.model import description_to_json
from robot_control.nodes.common import (LATEST, PUBLISHED, STREAM, changes_of, declare_table, fill,
                                        spin_node, validating)
from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
from sim_bridge.plant import Plant
from sim_bridge.supervisor import Supervisor

COMMAND_QOS = STREAM  # volatile: never act on a command left over from before we started
REOFFER_AFTER = 0.5  # s of wall time without an answer before the measurement is re-sent


class SimBridgeNode(Node):
    """The simulated hardware."""

    def __init__(self) -> None:
        super().__init__('sim_bridge')
        values = declare_table(self, SIM_BRIDGE_PARAMETERS)
        self.plant = Plant(values)
        self.period = self.plant.parameters['control_period']
        self.mode = self.plant.parameters['mode']
        self.supervisor = Supervisor(self.plant.parameters['watchdog_timeout'])
        self.lock = threading.RLock()
        self.paused = bool(values['paused'])
        self.waiting = False
        self.answered = False  # a command arrived for the measurement last published
        robot = self.plant.description
        self.joint_pub = self.create_publisher(JointState, 'joint_states', PUBLISHED)
        self.wrench_pub = (self.create_publisher(WrenchStamped, 'wrench', PUBLISHED)
                           if robot.has_ft_sensor else None)
        self.clock_pub = self.create_publisher(Clock, '/clock', PUBLISHED)
        self.status_pub = self.create_publisher(DiagnosticStatus, '~/status', STREAM)
        self.applied_pub = self.create_publisher(Float64MultiArray, msgs.TOPIC_APPLIED_VOLTAGE,
                                                 PUBLISHED)
        self.description_pub = self.create_publisher(String, '/robot_description', LATEST)
        self.description_pub.publish(String(data=description_to_json(robot, self.period)))
        self.create_subscription(Float64MultiArray, 'motor_voltage', self._on_command,
                                 COMMAND_QOS)
        self.create_service(Trigger, '~/reset', self._reset)
        self.create_service(SetBool, '~/pause', self._pause)
        self.create_service(Trigger, '~/step', self._single_step)
        self.create_service(Trigger, '~/estop', self._estop)
        self.create_service(Trigger, '~/clear_estop', self._clear_estop)
        self.add_on_set_parameters_callback(validating(self._check))
        self.add_post_set_parameters_callback(self._apply)
        self.publishers_on_command = 0
        self.create_timer(0.2, self._watch_graph)
        self.create_timer(1.0, self._publish_status)
        self._stop = threading.Event()
        self._thread = None
        self._last_report = (time.monotonic(), 0.0)
        self.get_logger().info(f'{robot.name}: {self.mode} at {1.0 / self.period:g} Hz, '
                               f'motors {", ".join(robot.motor_joint_names)}')
        if self.mode == 'realtime':
            self._thread = threading.Thread(target=self._realtime_loop, daemon=True)
            self._thread.start()
        else:
            self.create_timer(0.05, self._lockstep_watch)
            self._publish_measurement()

    # -- parameters ----------------------------------------------------------------------
    def _check(self, changes: dict[str, Any]) -> None:
        SIM_BRIDGE_PARAMETERS.update(self.plant.parameters, changes, self.plant.description
                                     .n_joints)

    def _apply(self, parameters: list[Parameter]) -> None:
        changes = changes_of(parameters)
        with self.lock:
            self.plant.apply_runtime(changes)
            self.supervisor.timeout = self.plant.parameters['watchdog_timeout']
            if 'paused' in changes:
                self._set_paused(bool(changes['paused']))
        self.get_logger().info(f'parameters changed: {changes}')

    def _set_paused(self, paused: bool) -> None:
        self.paused = paused
        if not paused and self.mode == 'lockstep' and self.waiting and self.answered:
            self._advance()  # the answer came while paused

    # -- commands ------------------------------------------------------------------------
    def _watch_graph(self) -> None:
        self.publishers_on_command = self.count_publishers(
            self.resolve_topic_name('motor_voltage'))

    def _on_command(self, message: Float64MultiArray) -> None:
        with self.lock:
            now = self._watchdog_clock()
            volts = None
            if self.publishers_on_command > 1:
                self.plant.rejected_commands += 1
                self.supervisor.rejected(f'{self.publishers_on_command} nodes publish on '
                                         'motor_voltage: commands refused until one remains',
                                         self.get_logger())
            else:
                try:
                    volts = self.plant.command(list(message.data))
                except CommandError as error:  # counted by the plant
                    self.supervisor.rejected(str(error), self.get_logger())
            if volts is not None:
                self.supervisor.fresh(now, self.get_logger())
            if self.supervisor.estopped:
                self.plant.hold_zero()
            self.answered = True
            if self.mode == 'lockstep' and self.waiting and not self.paused:
                self._advance()

    def _watchdog_clock(self) -> float:
        return self.plant.time if self.mode == 'lockstep' else time.monotonic()

    # -- stepping ------------------------------------------------------------------------
    def _advance(self) -> None:
        """One control period, then publish the new measurement (caller holds the lock)."""
        if self.supervisor.expired(self._watchdog_clock(), self.get_logger()) \
                or self.supervisor.estopped:
            self.plant.hold_zero()
        self.plant.step()
        self._publish_measurement()

    def _publish_measurement(self) -> None:
        sample = self.plant.measure()
        stamp = msgs.stamp(sample.time)
        self.clock_pub.publish(fill(Clock(), {'clock': stamp}))
        if self.wrench_pub is not None and sample.wrench is not None:
            # before joint_states: a force controller answers joint_states with this wrench
            self.wrench_pub.publish(fill(WrenchStamped(), msgs.wrench_stamped(
                sample.time, self.plant.description.ft_frame, sample.wrench)))
        self._last_joint_state = fill(JointState(), msgs.joint_state(sample))
        self.waiting = True
        self.answered = False
        self.supervisor.published(time.monotonic())
        self.joint_pub.publish(self._last_joint_state)
        self.applied_pub.publish(fill(Float64MultiArray(), msgs.float64_array(
            sample.voltage, self.plant.description.motor_joint_names)))

    def _lockstep_watch(self) -> None:
        """Say once when the controller is missing; re-offer the pending measurement."""
        with self.lock:
            waiting = self.waiting and not self.paused and not self.answered
            self.supervisor.check_waiting(time.monotonic(), self.plant.time, waiting,
                                          self.get_logger())
            if waiting and self.supervisor.waited(time.monotonic()) > REOFFER_AFTER:
                # a controller that joined late never saw it; one that did ignores a repeat
                self.joint_pub.publish(self._last_joint_state)
                self.supervisor.published(time.monotonic())

    def _realtime_loop(self) -> None:
        next_tick = time.monotonic()
        while not self._stop.is_set():
            next_tick += self.period
            with self.lock:
                if not self.paused:
                    self._advance()
            lateness = time.monotonic() - next_tick
            self.supervisor.tick(lateness)
            if lateness > self.period:  # overrun: do not try to catch up
                next_tick = time.monotonic()
            else:
                time.sleep(max(0.0, next_tick - time.monotonic()))

    def _publish_status(self) -> None:
        with self.lock:
            now = time.monotonic()
            wall0, sim0 = self._last_report
            factor = (self.plant.time - sim0) / max(now - wall0, 1e-9)
            self._last_report = (now, self.plant.time)
            fields = self.supervisor.status(self.plant) | {
                'mode': self.mode, 'real_time_factor': f'{factor:.3f}',
                'paused': str(self.paused).lower()}
        level = DiagnosticStatus.WARN if fields['stale'] == 'true' else DiagnosticStatus.OK
        self.status_pub.publish(DiagnosticStatus(
            level=level, name='sim_bridge', message=self.plant.description.name,
            values=[KeyValue(key=k, value=str(v)) for k, v in fields.items()]))

    # -- services ------------------------------------------------------------------------
    def _reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            self.plant.reset()
            self.supervisor.reset()
            self._publish_measurement()
        response.success, response.message = True, 'reset to t=0'
        return response

    def _pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        # through the parameter, so `ros2 param get /sim_bridge paused` agrees
        result = self.set_parameters([Parameter('paused', value=bool(request.data))])[0]
        response.success = result.successful
        response.message = 'paused' if self.paused else 'running'
        return response

    def _single_step(self, request: Trigger.Request, response: Trigger.Response
                     ) -> Trigger.Response:
        with self.lock:
            if not self.paused:
                response.success, response.message = False, 'pause first (~/pause true)'
                return response
            self._advance()
            response.success, response.message = True, f't={self.plant.time:.6f}'
        return response

    def _estop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            self.supervisor.estop(self.get_logger())
            self.plant.hold_zero()
        response.success, response.message = True, 'e-stop latched: zero volts until ' \
            '~/clear_estop'
        return response

    def _clear_estop(self, request: Trigger.Request, response: Trigger.Response
                     ) -> Trigger.Response:
        with self.lock:
            self.supervisor.clear_estop(self.get_logger())
        response.success, response.message = True, 'e-stop cleared'
        return response

    def close(self) -> None:
        """Stop the realtime thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)


def main(args: list[str] | None = None) -> int:
    """Spin the node until Ctrl-C."""
    return spin_node(SimBridgeNode, args)


if __name__ == '__main__':
    sys.exit(main())
