"""``ros2 run robot_control sim_bridge``: the plant as a ROS 2 node (rclpy adapter only).

Every message of tick k -- ``wrench``, ``~/applied_voltage``, ``joint_states``, ``/clock`` -- is
stamped t_k, and a command answers the measurement whose stamp it carries (the per-tick
contract in robot_control.messages; which command is taken is sim_bridge.command_gate's rule).
Lockstep: the first measurement goes out once a controller listens; after the measurement of
step k the node steps only on the answer stamped t_k, from the source that owns the drives.
Anything else is ignored or refused and counted, and never steps the simulation. A
measurement left unanswered is re-offered every REOFFER_AFTER s, and at once when the owner
leaves the graph (its liveliness lease runs out). Realtime: a thread paces the steps to the
wall clock and holds the newest command. Both: the watchdog zeroes the volts once the command
held is older than ``watchdog_timeout`` in sim time (its stamp against the time it is applied
at); NaN / wrong-length answers are rejected and counted (the last safe command is held);
``~/estop`` latches zero volts until ``~/clear_estop``; ``~/status`` (1 Hz) says what the
simulation waits for and for how long.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from robot_control import messages as msgs
from robot_control import wire
from robot_control.bag_blocks import cdr
from robot_control.errors import CommandError
from robot_control.switching import node_name
from robot_control.nodes.common import (DISCOVERY_SETTLE, LATEST, PUBLISHED, QUIET_PUBLISHER,
                                        STREAM, Diagnostics, changes_of, declare_table,
                                        node_names, spin_node, validating)
from sim_bridge.command_gate import ANSWER, REFUSE, CommandGate
from sim_bridge.markers import WRENCH_SCALE, wrench_marker
from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
from sim_bridge.plant import Plant
from sim_bridge.recorder_pace import RecorderPace
from sim_bridge.supervisor import Supervisor, request_realtime_scheduling
from sim_bridge.node_switching import ControllerSwitching

ENVIRONMENT_PARAMETERS = ('wall.', 'table.', 'rail.', 'push.')  # drawn on the markers
REOFFER_AFTER = 0.5  # s of wall time without an answer before the measurement is re-sent
OVERRUN_WARN_PERCENT = 1.0  # realtime: ~/status is WARN past this share of late ticks
REALTIME_SWITCH_INTERVAL = 2e-4  # s: the longest the pacing thread waits for the GIL
# Commands: reliable, volatile, deep enough that a flood of stray messages does not push the
# answer awaited out of the reader's queue.
INBOX = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def _diagnostic_message(fields: dict[str, str], waiting_long: bool, overrunning: bool) -> str:
    """What a person reads on /diagnostics: the first of fault, e-stop, stale command, a long
    wait, refused commands, overruns; else running or paused."""
    if fields['fault']:
        return f'fault: {fields["fault"]} (call ~/reset)'
    if fields['estop'] == 'true':
        return 'e-stop latched: zero volts until ~/clear_estop'
    if fields['stale'] == 'true':
        return 'stale command: the watchdog holds zero volts'
    if waiting_long:
        return f'waiting {fields["waiting_s"]} s for {fields["waiting_for"]}'
    if fields['refused']:
        return f'refused commands ({fields["refused"]})'
    if overrunning:
        return f'{fields["overrun_percent"]} % of realtime ticks late'
    return 'paused' if fields['paused'] == 'true' else f'running ({fields["mode"]})'


class SimBridgeNode(ControllerSwitching, Node):
    """The simulated hardware."""

    def __init__(self) -> None:
        super().__init__('sim_bridge')
        values = declare_table(self, SIM_BRIDGE_PARAMETERS)
        self.plant = Plant(values)
        self.period = self.plant.parameters['control_period']
        self.mode = self.plant.parameters['mode']
        self.supervisor = Supervisor(self.plant.parameters['watchdog_timeout'])
        self.gate = CommandGate(lockstep=self.mode == 'lockstep')
        self.lock = threading.RLock()
        self.paused = bool(values['paused'])
        self.started = False  # the first measurement went out
        self.answer_ready = False  # the pending measurement was answered while paused
        self.tick_messages: list[tuple[Any, Any]] = []  # the last tick, as published
        robot = self.plant.description
        self.source = self.get_fully_qualified_name()
        quiet = {'event_callbacks': QUIET_PUBLISHER}
        self.joint_pub = self.create_publisher(JointState, 'joint_states', PUBLISHED, **quiet)
        self.wrench_pub = (self.create_publisher(WrenchStamped, 'wrench', PUBLISHED, **quiet)
                           if robot.has_ft_sensor else None)
        self.clock_pub = self.create_publisher(Clock, '/clock', PUBLISHED, **quiet)
        self.status_pub = self.create_publisher(DiagnosticStatus, '~/status', STREAM)
        self.diagnostics = Diagnostics(self, hardware_id=self.plant.description.name)
        self.applied_pub = self.create_publisher(JointState, msgs.TOPIC_APPLIED_VOLTAGE,
                                                 PUBLISHED, **quiet)
        # what the plant says once (latched): the URDF for ROS's tools, our own description
        # for our nodes (its publisher is the plant they bind to), the fixed frames, the
        # environment's markers (again when its parameters change)
        kinds = {msgs.STRING: String, msgs.TF_MESSAGE: TFMessage,
                 msgs.MARKER_ARRAY: MarkerArray}
        self.publish_tf = bool(values['publish_tf'])
        self.latched_pubs = {topic: self.create_publisher(kinds[msgtype], topic, LATEST)
                             for topic, msgtype in msgs.LATCHED_TOPICS.items()
                             if self.publish_tf or topic != msgs.TOPIC_TF_STATIC}
        self._announce(self.plant.announcements())
        # per tick, after joint_states: the links' frames, the wrench as an arrow
        self.tf_pub = (self.create_publisher(TFMessage, msgs.TOPIC_TF, PUBLISHED, **quiet)
                       if self.publish_tf else None)
        self.wrench_marker_pub = (self.create_publisher(
            Marker, msgs.TOPIC_WRENCH_MARKER, PUBLISHED, **quiet) if robot.has_ft_sensor
            else None)
        self._init_switching(values)  # active_controller, switch.*, ~/switch_controller
        # spin_node's TickLoop waits on the commands alone (the executor does the rest)
        # (taken as CDR bytes and read by robot_control.wire: rclpy's message conversion
        # costs more than the rest of a tick; the per-tick messages go out as bytes too)
        self.tick_subscriptions = [self.create_subscription(
            JointState, 'motor_voltage', self._on_command_bytes, INBOX, raw=True,
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness,
                                                       use_default_callbacks=False))]
        # lockstep holds a step for a recorder that lags (recorder_lag): its reports wake the
        # tick loop too, so a held graph goes on as soon as the recorder caught up
        self.recorders = RecorderPace(msgs.nanoseconds(values['recorder_lag']))
        if self.mode == 'lockstep':
            self.tick_subscriptions.append(self.create_subscription(
                TimeReference, msgs.TOPIC_RECORDER_PROGRESS, self._on_recorder_progress,
                STREAM, event_callbacks=SubscriptionEventCallbacks(
                    liveliness=self._on_recorder_liveliness, use_default_callbacks=False)))
        self._wire = {topic: wire.ShapedEncoder(msgtype) for topic, msgtype in (
            ('wrench', msgs.WRENCH_STAMPED), ('applied', msgs.JOINT_STATE),
            ('joint_states', msgs.JOINT_STATE), ('tf', msgs.TF_MESSAGE),
            ('wrench_marker', msgs.MARKER))}
        self.create_service(Trigger, '~/reset', self._reset)
        self.create_service(Trigger, '~/step', self._single_step)
        # the safety services act at the next tick: spin_node's TickLoop answers them between
        # two ticks, not at its housekeeping rounds
        self.tick_services = [self.create_service(Trigger, '~/estop', self._estop),
                              self.create_service(Trigger, '~/clear_estop', self._clear_estop),
                              self.create_service(SetBool, '~/pause', self._pause)]
        self.add_on_set_parameters_callback(validating(self._check))
        self.add_post_set_parameters_callback(self._apply)
        self.create_timer(0.1, self._watch_graph)
        self.create_timer(1.0, self._publish_status)
        self._stop = threading.Event()
        self._thread = None
        self._last_report = (time.monotonic(), 0.0)
        self._created = time.monotonic()
        self.get_logger().info(f'{robot.name}: {self.mode} at {1.0 / self.period:g} Hz, '
                               f'motors {", ".join(robot.motor_joint_names)}')
        if self.mode == 'realtime':
            # The pacing thread, woken at its deadline, waits for the GIL until the spinning
            # thread lets go of it: at the latest after Python's switch interval (5 ms by
            # default, longer than a period at 250 Hz)
            sys.setswitchinterval(min(sys.getswitchinterval(), REALTIME_SWITCH_INTERVAL))
            self._thread = threading.Thread(target=self._realtime_loop, daemon=True)
            self._thread.start()
        else:
            self.create_timer(0.02, self._lockstep_watch)

    # -- parameters ----------------------------------------------------------------------
    def _check(self, changes: dict[str, Any]) -> None:
        SIM_BRIDGE_PARAMETERS.update(self.plant.parameters, changes, self.plant.description
                                     .n_joints)
        if 'active_controller' in changes:
            self._check_active_controller(changes['active_controller'])

    def _apply(self, parameters: list[Parameter]) -> None:
        changes = changes_of(parameters)
        with self.lock:
            self.plant.apply_runtime(changes)
            self.supervisor.timeout = self.plant.parameters['watchdog_timeout']
            self.recorders.lag_ns = msgs.nanoseconds(self.plant.parameters['recorder_lag'])
            if 'paused' in changes:
                self.paused = bool(changes['paused'])
            if 'active_controller' in changes:
                self._switch_parameter(changes['active_controller'])
            if any(name.startswith(ENVIRONMENT_PARAMETERS) for name in changes):
                self._announce({msgs.TOPIC_ENVIRONMENT: (
                    msgs.MARKER_ARRAY, self.plant.environment_markers())})
            self._go_on()  # an answer that came while paused, or a longer lag
        self.get_logger().info(f'parameters changed: {changes}')

    def _announce(self, messages: dict[str, tuple[str, dict[str, Any]]]) -> None:
        """Publish latched messages (Plant.announcements) as CDR bytes."""
        for topic, (msgtype, message) in messages.items():
            if topic in self.latched_pubs:
                self.latched_pubs[topic].publish(cdr(msgtype, message))

    def _go_on(self) -> None:
        """Lockstep: step if the answer is in, and neither a pause nor a recorder holds the
        step (caller holds the lock)."""
        if self.answer_ready and not self.paused and self.recorders.holding(
                msgs.nanoseconds(self.plant.time)) is None and not self.standby_lags():
            self._advance()

    # -- commands ------------------------------------------------------------------------
    def _on_command_bytes(self, raw: bytes) -> None:
        self._on_command(wire.read_joint_state(raw) or deserialize_message(raw, JointState))

    def _on_command(self, message: Any) -> None:
        with self.lock:
            stamp = msgs.stamp_ns(message.header.stamp)
            source = message.header.frame_id
            verdict = self.gate.decide(stamp, source, msgs.nanoseconds(self.plant.time))
            if verdict.action == REFUSE:
                self.supervisor.say_once(verdict.reason, f'refused command: {verdict.reason}',
                                         self.get_logger())
            if verdict.action != ANSWER:
                if self.switching is not None:  # (the incoming's answer, on standby)
                    self.progress_switch()
                if verdict.reason == 'standby' and self.mode == 'lockstep':
                    self._go_on()  # (the step may have waited for this answer)
                return
            try:
                self.plant.command(self._in_motor_order(message))
                self.supervisor.fresh(stamp * 1e-9, self.get_logger())
            except CommandError as error:  # counted by the plant; the last safe one is held
                self.supervisor.rejected(str(error), self.get_logger())
            if self.supervisor.estopped:
                self.plant.hold_zero()
            if self.mode == 'lockstep':
                self.answer_ready = True
                self._go_on()

    def _on_recorder_progress(self, message: Any) -> None:
        with self.lock:
            self.recorders.report(message.source, msgs.stamp_ns(message.header.stamp))
            self._go_on()

    def _on_recorder_liveliness(self, info: Any) -> None:
        """A recorder stopped asserting its liveliness (killed, hung, or gone): the live
        ones report again at their next measurement."""
        if info.alive_count_change < 0 or info.not_alive_count_change > 0:
            with self.lock:
                self.recorders.forget()
                self._go_on()

    def _in_motor_order(self, message: Any) -> Any:
        """The volts (``effort``) in motor order; ``name`` may reorder them."""
        motors = list(self.plant.joint_names)
        names = list(message.name)
        if not names or names == motors:
            return message.effort
        if sorted(names) != sorted(motors) or len(message.effort) != len(names):
            self.plant.rejected_commands += 1
            raise CommandError(f'motor_voltage names [{", ".join(names)}] are not the motors '
                               f'[{", ".join(motors)}]')
        return [message.effort[names.index(m)] for m in motors]

    def _on_liveliness(self, info: Any) -> None:
        """A command publisher stopped asserting its liveliness (killed, hung, or gone)."""
        if info.alive_count_change < 0 or info.not_alive_count_change > 0:
            with self.lock:
                self._release(f'a motor_voltage publisher lost its liveliness '
                              f'({info.alive_count} alive)')

    def _watch_graph(self) -> None:
        """The owner of the drives left the graph: release them. A recorder that no longer
        reports its progress is not waited for."""
        if self.recorders.progress:
            with self.lock:
                self.recorders.keep_only(node_names(self.get_publishers_info_by_topic(
                    msgs.TOPIC_RECORDER_PROGRESS)))
                self._go_on()
        owner = self.gate.owner
        if owner is None:
            return
        publishers = node_names(self.get_publishers_info_by_topic(
            self.resolve_topic_name('motor_voltage')))
        if owner not in publishers:
            with self.lock:
                self._release(f'{owner} no longer publishes motor_voltage')

    def _switch_parameter(self, value: str) -> None:
        """active_controller set: a switch to that node ('' = to the first controller that
        answers, no hand-over) (caller holds the lock)."""
        if not value:
            self.gate.assigned = ''
            return
        self._start_switch(node_name(value), None, 'active_controller')

    def _release(self, why: str) -> None:
        left = self.gate.release()
        if left is None:
            return
        standby = ', '.join(sorted(self.gate.standby))
        self.get_logger().warn(
            f'{why}: {left} released the drives; the robot is held until a controller takes '
            'them' + (f' ({standby} on standby: set active_controller to hand one the drives)'
                      if standby else ''))
        if self.gate.waiting and self.started:
            self._reoffer()

    # -- stepping ------------------------------------------------------------------------
    def _advance(self) -> None:
        """One control period, then publish the new measurement (caller holds the lock)."""
        self.answer_ready = False
        if self.supervisor.expired(self.plant.time, self.get_logger()) \
                or self.supervisor.estopped:
            self.plant.hold_zero()
        self.plant.step()
        if self.plant.fault:  # latched: no more steps nor measurements until ~/reset
            self.supervisor.say_once('fault', f'fault: {self.plant.fault} (call ~/reset to '
                                     'start again)', self.get_logger(), error=True)
            return
        if not self.switch_holds():  # (a due switch holds the measurement until it is done)
            self._publish_measurement()

    def _publish_measurement(self) -> None:
        sample = self.plant.measure()
        robot = self.plant.description
        stamp, encoders = msgs.nanoseconds(sample.time), self._wire
        messages: list[tuple[Any, bytes]] = []
        if self.wrench_pub is not None and sample.wrench is not None:
            messages.append((self.wrench_pub, encoders['wrench'].encode(
                None, stamp, (sample.wrench,),
                lambda: msgs.wrench_stamped(sample.time, robot.ft_frame, sample.wrench))))
        messages.append((self.applied_pub, encoders['applied'].encode(
            None, stamp, (sample.voltage,), lambda: msgs.voltages(
                sample.time, robot.motor_joint_names, sample.voltage, self.source))))
        messages.append((self.joint_pub, encoders['joint_states'].encode(
            None, stamp, (sample.position, sample.velocity, sample.effort),
            lambda: msgs.joint_state(sample, self.source))))
        self.tick_messages = messages
        self.last_offered_ns = stamp
        if self.mode == 'lockstep':
            self.gate.offered(stamp)
        self.started = True
        self.supervisor.published(time.monotonic())
        for publisher, message in messages:  # joint_states last: it completes the tick
            publisher.publish(message)
        # what a viewer draws, once the controller has its tick (not re-offered)
        if self.tf_pub is not None:
            frames = self.plant.frames.moving
            transforms = self.plant.link_transforms()
            self.tf_pub.publish(encoders['tf'].encode(
                None, stamp, (transforms,),
                lambda: msgs.tf_message(sample.time, frames, transforms)))
        if self.wrench_marker_pub is not None and sample.wrench is not None:
            self.wrench_marker_pub.publish(encoders['wrench_marker'].encode(
                None, stamp, (WRENCH_SCALE * sample.wrench[:3],),
                lambda: wrench_marker(sample.time, robot.ft_frame, sample.wrench)))
        # /clock after the tick: off the critical path (the controller is already at work)
        self.clock_pub.publish(wire.clock_bytes(stamp))

    def _reoffer(self) -> None:
        """Publish the pending tick again (a controller that already answered re-sends)."""
        for publisher, message in self.tick_messages:
            publisher.publish(message)
        self.supervisor.published(time.monotonic())

    def _controller_listens(self) -> bool:
        """A node that publishes motor_voltage subscribes joint_states, and every known
        subscriber of this node's per-tick topics is matched (so none misses t = 0)."""
        if time.monotonic() - self._created < DISCOVERY_SETTLE:
            return False
        subscribers = self.get_subscriptions_info_by_topic(self.joint_pub.topic_name)
        commanders = node_names(self.get_publishers_info_by_topic(
            self.resolve_topic_name('motor_voltage')))
        if not (node_names(subscribers) & commanders):
            return False
        if self.gate.expected - (node_names(subscribers) & commanders):
            return False  # a switching scenario starts with all its controllers
        publishers = [self.joint_pub, self.applied_pub] + \
            ([self.wrench_pub] if self.wrench_pub is not None else [])
        return all(p.get_subscription_count() >= self.count_subscribers(p.topic_name)
                   for p in publishers)

    def _lockstep_watch(self) -> None:
        """Start once a controller listens; say when it is missing; re-offer when unanswered."""
        with self.lock:
            if not self.started:
                if not self.paused and self._controller_listens():
                    self._publish_measurement()
                else:
                    # sim time exists before the first step: recorders with use_sim_time
                    # (ros2 bag record --use-sim-time) wait for /clock before they subscribe
                    self.clock_pub.publish(wire.clock_bytes(msgs.nanoseconds(self.plant.time)))
                    self.supervisor.waiting_for_controller(time.monotonic(), self.get_logger())
                return
            waiting = (self.gate.waiting or self.answer_ready and self.standby_lags()) \
                and not self.paused
            now = time.monotonic()
            self.supervisor.check_waiting(now, self.plant.time, waiting, self.get_logger())
            if waiting and self.supervisor.waited(now) > REOFFER_AFTER:
                self._reoffer()  # a controller that joined late never saw it

    def _realtime_loop(self) -> None:
        refused = request_realtime_scheduling(self.plant.parameters['realtime_priority'])
        if refused:
            self.get_logger().warn(refused)
        next_tick = time.monotonic()
        while not self._stop.is_set():
            next_tick += self.period
            with self.lock:
                if not self.paused and self.gate.answered_ns is not None:
                    self._advance()
                elif not self.paused:  # no controller has answered yet (start, reset): the
                    # plant holds still and offers the measurement, as lockstep does
                    if not self.started:
                        self._publish_measurement()
                    elif self.supervisor.waited(time.monotonic()) > REOFFER_AFTER:
                        self._reoffer()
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
            fields = self.supervisor.status(self.plant) | self._waiting_fields(now) | {
                'mode': self.mode, 'real_time_factor': f'{factor:.3f}',
                'paused': str(self.paused).lower(),
                'command_source': self.gate.owner or '',
                'switches': str(self.switches_done),
                'switching_to': self.switching.to if self.switching is not None else '',
                'ignored_commands': str(self.gate.ignored_count),
                'ignored': ', '.join(f'{k}: {v}' for k, v in self.gate.ignored.items()),
                'refused_commands': str(self.gate.refused_count),
                'refused': ', '.join(f'{k}: {v}' for k, v in self.gate.refused.items()),
                'fault': self.plant.fault,
                'obstacle_contacts': str(self.plant.contact_ticks)}
        waiting_long = fields['waiting_for'] != 'nothing' and \
            float(fields['waiting_s']) > self.supervisor.timeout
        overrunning = float(fields['overrun_percent']) > OVERRUN_WARN_PERCENT
        level = DiagnosticStatus.WARN if (fields['stale'] == 'true' or waiting_long or
                                          overrunning or self.gate.refused_count) \
            else DiagnosticStatus.OK
        if self.plant.fault:
            level = DiagnosticStatus.ERROR
        status = DiagnosticStatus(
            level=level, name='sim_bridge', message=self.plant.description.name,
            values=[KeyValue(key=k, value=str(v)) for k, v in fields.items()])
        self.status_pub.publish(status)
        self.diagnostics.publish(status, _diagnostic_message(fields, waiting_long, overrunning))

    def _waiting_fields(self, now: float) -> dict[str, str]:
        """What lockstep waits for ('a controller', 'the answer to t=...', a recorder that
        lags, 'nothing') and for how many wall seconds."""
        if self.mode != 'lockstep' or self.paused:
            return {'waiting_for': 'nothing', 'waiting_s': '0.000'}
        held_by = self.recorders.holding(msgs.nanoseconds(self.plant.time))
        if not self.started:
            what = 'a controller (a node publishing motor_voltage and subscribing joint_states)'
        elif self.gate.waiting:
            what = f'the answer to t={self.plant.time:.6f} s'
        elif self.answer_ready and held_by is not None:
            taken = self.recorders.progress[held_by] * 1e-9
            what = (f'the recorder {held_by} (it has taken t={taken:.6f} s, recorder_lag '
                    f'{self.recorders.lag_ns * 1e-9:g} s behind t={self.plant.time:.6f} s)')
        else:
            return {'waiting_for': 'nothing', 'waiting_s': '0.000'}
        return {'waiting_for': what, 'waiting_s': f'{self.supervisor.waited(now):.3f}'}

    # -- services ------------------------------------------------------------------------
    def _reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            self.plant.reset()
            self.supervisor.reset()
            self.gate.reset()  # no owner, and no answer from before the reset counts
            self.reset_switching()  # (a switching scenario: its first owner, its schedule)
            self.answer_ready = False
            if self.started or self.mode == 'realtime':
                self._publish_measurement()
        response.success, response.message = True, 'reset to t=0'
        return response

    def _pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        # through the parameter, so `ros2 param get /sim_bridge paused` agrees
        result = self.set_parameters([Parameter('paused', value=bool(request.data))])[0]
        response.success = result.successful
        with self.lock:  # (the time the graph holds at: its last measurement's)
            response.message = f'paused at t={self.plant.time:.9f} s' if self.paused \
                else 'running'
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
            at = self.plant.time
        response.success = True
        response.message = f'e-stop latched at t={at:.9f} s: zero volts from there until ' \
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
