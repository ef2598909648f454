"""Shared rclpy glue: parameters from ParamTables, dict -> message, QoS, the main idiom."""

from __future__ import annotations

import signal
import sys
import threading
import time
from contextlib import ExitStack
from typing import Any, Callable, Mapping

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.executors import (ConditionReachedException, ExternalShutdownException,
                             ShutdownException, SingleThreadedExecutor, TimeoutException)
from rclpy.signals import SignalHandlerOptions
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from robot_control.errors import RobotControlError
from robot_control.params import ParamSpec, ParamTable

# Latched: the robot description, kept for late joiners.
LATEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Measurements and commands: reliable and volatile (nothing stale is ever acted on; a late
# controller gets the measurement the simulator waits on from its periodic re-publication).
# A reliable writer only redelivers what its history still holds, so publishers keep five
# seconds of samples at a lockstep graph's 2000 ticks a second for a reader that missed some
# (a recorder starved of CPU for a moment: 1000 lost 255 commands in a row under load);
# controllers read shallow, to act on fresh data, and the recorder reads everything
# (RECORDING).
PUBLISHED_DEPTH = 10_000
STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
PUBLISHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=PUBLISHED_DEPTH,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# The recorder reads everything it is sent: a reader's KEEP_LAST queue drops the oldest
# message once the node falls that far behind, which a lockstep graph running at a few
# thousand ticks a second on two cores does to a recorder in Python. KEEP_ALL keeps them all;
# while it lags, its queue grows, and it drains before closing (RecorderNode.drain).
RECORDING = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# A controller's commands: as PUBLISHED, and the writer asserts its liveliness every
# COMMAND_LEASE, so sim_bridge notices a dead controller (kill -9) within that lease instead of
# DDS's participant lease (10 s with Cyclone's default). The subscriber asks for no lease, so
# any publisher (``ros2 topic pub`` included) still matches.
COMMAND_LEASE = 0.25
# A recorder that subscribes when discovery shows it a topic (``ros2 bag record`` polls every
# 0.1 s) needs a moment after a publisher appears: nodes publish their first per-tick message
# no sooner than this many wall seconds after creating their publishers, so a recorder started
# before the graph sees the run from t = 0. Timing only; the numbers never depend on it.
DISCOVERY_SETTLE = 1.0
COMMANDS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=PUBLISHED_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE,
                      liveliness=LivelinessPolicy.AUTOMATIC,
                      liveliness_lease_duration=Duration(seconds=COMMAND_LEASE))
# A recorder's progress (robot_control.messages.TOPIC_RECORDER_PROGRESS): the newest report is
# what counts; the lease lets sim_bridge stop waiting for a killed recorder within it (longer
# than a command's: a recorder starved of CPU for a moment is slow, not gone).
RECORDER_LEASE = 1.0
PROGRESS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE,
                      liveliness=LivelinessPolicy.AUTOMATIC,
                      liveliness_lease_duration=Duration(seconds=RECORDER_LEASE))


# No default QoS-event handlers on the per-tick topics: each is one more waitable the executor
# rebuilds its wait set with on every wake-up (they only log incompatible-QoS warnings).
QUIET_PUBLISHER = PublisherEventCallbacks(use_default_callbacks=False)
QUIET_SUBSCRIPTION = SubscriptionEventCallbacks(use_default_callbacks=False)


class Diagnostics:
    """``/diagnostics`` (diagnostic_msgs/DiagnosticArray), the convention diagnostic_updater
    follows and rqt_robot_monitor and Foxglove read: a node's status, published beside its
    own ``~/status`` whenever that is."""

    TOPIC = '/diagnostics'

    def __init__(self, node: Node, hardware_id: str = '') -> None:
        self.node, self.hardware_id = node, hardware_id
        self.publisher = node.create_publisher(DiagnosticArray, self.TOPIC, 10)

    def publish(self, status: DiagnosticStatus, message: str | None = None) -> None:
        """``status`` as the node's entry, named by the node's fully qualified name;
        ``message``: the line a person reads, where ~/status says less."""
        entry = DiagnosticStatus(level=status.level, name=self.node.get_fully_qualified_name(),
                                 message=status.message if message is None else message,
                                 hardware_id=self.hardware_id, values=status.values)
        array = DiagnosticArray(status=[entry])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)


def node_names(infos: list[Any]) -> set[str]:
    """Fully qualified node names of a topic's endpoints (get_publishers_info_by_topic)."""
    return {(i.node_namespace.rstrip('/') + '/' + i.node_name) for i in infos}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """A ParameterDescriptor from a declared spec (description with unit, range, read-only)."""
    desc = ParameterDescriptor(name=spec.name, description=spec.describe(),
                               read_only=not spec.runtime)
    if spec.per_joint or spec.length is not None:
        # one number for every joint, or a list: both are accepted (validated by the spec)
        desc.dynamic_typing = True
    elif isinstance(spec.default, bool) or isinstance(spec.default, str):
        pass
    elif isinstance(spec.default, int) and spec.minimum is not None and spec.maximum is not None:
        desc.integer_range = [IntegerRange(from_value=int(spec.minimum),
                                           to_value=int(spec.maximum), step=0)]
    elif isinstance(spec.default, float) and spec.minimum is not None \
            and spec.maximum is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.minimum),
                                                        to_value=float(spec.maximum),
                                                        step=0.0)]
    if spec.choices:
        desc.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return desc


def ros_default(spec: ParamSpec) -> Any:
    """The default as a value rclpy can type (an empty list is typed as a double array)."""
    if spec.per_joint or spec.length is not None:  # dynamically typed: None = not set
        return [float(v) for v in spec.default] if spec.default else None
    if spec.numbers:
        return [float(v) for v in spec.default] or Parameter.Type.DOUBLE_ARRAY
    if isinstance(spec.default, list):
        return list(spec.default) or Parameter.Type.STRING_ARRAY
    return spec.default


def declare_table(node: Node, table: ParamTable) -> dict[str, Any]:
    """Declare every spec; return the values the node was started with (flat names)."""
    values = {}
    for spec in table:
        param = node.declare_parameter(spec.name, ros_default(spec), descriptor(spec))
        values[spec.name] = plain(param.value)
    return values


def plain(value: Any) -> Any:
    """rclpy parameter value to plain Python (arrays to lists, unset to [])."""
    if value is None:
        return []
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        return [v for v in value]
    return value


def changes_of(parameters: list[Parameter]) -> dict[str, Any]:
    """{name: plain value} of a set-parameters request."""
    return {p.name: plain(p.value) for p in parameters}


def refuse(reason: str) -> SetParametersResult:
    """A refused update, with the rule that failed."""
    return SetParametersResult(successful=False, reason=reason)


def accept() -> SetParametersResult:
    """An accepted update."""
    return SetParametersResult(successful=True)


def validating(check: Callable[[dict[str, Any]], None]) -> Callable:
    """An on-set callback: ``check(changes)`` raises to refuse; no side effects here."""
    def callback(parameters: list[Parameter]) -> SetParametersResult:
        try:
            check(changes_of(parameters))
        except (RobotControlError, ValueError) as error:
            return refuse(str(error))
        return accept()
    return callback


def fill(message: Any, values: Mapping[str, Any]) -> Any:
    """Copy a dict built by robot_control.messages into an rclpy message, recursively.

    The dicts are typed already (floats from tolist(), str names), so the generated setters'
    per-element assertions are switched off for these messages (``check_fields``): they cost
    more than the rest of a tick."""
    message._check_fields = False
    for name, value in values.items():
        if type(value) is dict:
            fill(getattr(message, name), value)
        elif type(value) is list and value and type(value[0]) is dict:
            element_type = type(message).get_fields_and_field_types()[name]
            cls = _message_class(element_type)
            setattr(message, name, [fill(cls(check_fields=False), v) for v in value])
        else:
            setattr(message, name, value)
    return message


def message_type(name: str) -> type:
    """'geometry_msgs/msg/WrenchStamped' -> the rclpy message class."""
    package, kind, type_name = name.split('/')
    module = __import__(f'{package}.{kind}', fromlist=[type_name])
    return getattr(module, type_name)


def _message_class(field_type: str) -> type:
    """'sequence<trajectory_msgs/JointTrajectoryPoint>' -> the class."""
    inner = field_type[field_type.index('<') + 1:field_type.rindex('>')].split(',')[0]
    package, name = inner.split('/')
    module = __import__(f'{package}.msg', fromlist=[name])
    return getattr(module, name)


def take(subscription: Any) -> Any:
    """The next message a subscription holds, or None: rclpy's own take, outside the executor
    (as its wait_for_message does)."""
    with subscription.handle:
        taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
    return None if taken is None else taken[0]


class TickLoop:
    """The spin loop: wait on the subscriptions a tick is made of (``node.
    tick_subscriptions``, once the node names them) and the services that must act at the next
    tick (``node.tick_services``: an e-stop) in a wait set of their own -- as rclpy's
    wait_for_message does -- and take each message or request and answer it at once; the
    executor, whose every wake-up rebuilds a wait set of every timer, service and event of
    the node (about a millisecond of Python, as long as a whole tick), runs everything else
    every HOUSEKEEPING seconds, and whenever no tick came for that long: every callback ready
    then, up to HOUSEKEEPING_CALLBACKS (a storm of parameter sets is answered within a few
    housekeeping rounds, not one callback a round)."""

    HOUSEKEEPING = 0.05
    HOUSEKEEPING_CALLBACKS = 100

    def __init__(self, node: Node, executor: SingleThreadedExecutor) -> None:
        self.node, self.executor = node, executor
        self.wait_set: Any = None
        self.wait_set_size = 0
        self.last_housekeeping = 0.0

    def _wait_set(self, size: tuple[int, int]) -> Any:
        from rclpy.impl.implementation_singleton import rclpy_implementation
        if self.wait_set is None or self.wait_set_size != size:
            self.wait_set = rclpy_implementation.WaitSet(size[0], 0, 0, 0, size[1], 0,
                                                         self.node.context.handle)
            self.wait_set_size = size
        return self.wait_set

    def spin_once(self) -> None:
        """The tick messages and safety requests that came (or a wait of up to HOUSEKEEPING
        s), then the executor if it is due."""
        subscriptions = getattr(self.node, 'tick_subscriptions', ())
        if not subscriptions:
            self.executor.spin_once(timeout_sec=0.1)
            return
        services = getattr(self.node, 'tick_services', ())
        wait_set = self._wait_set((len(subscriptions), len(services)))
        wait_set.clear_entities()
        with ExitStack() as handles:
            for subscription in subscriptions:
                handles.enter_context(subscription.handle)
                wait_set.add_subscription(subscription.handle)
            for service in services:
                handles.enter_context(service.handle)
                wait_set.add_service(service.handle)
            wait_set.wait(int(self.HOUSEKEEPING * 1e9))
            ready = wait_set.get_ready_entities('subscription')
            requests = wait_set.get_ready_entities('service') if services else ()
        for service in services:
            if service.handle.pointer in requests:
                answer(service)
        took = False
        for subscription in subscriptions:
            if subscription.handle.pointer in ready:
                taken = take(subscription)
                if taken is not None:
                    took = True
                    subscription.callback(taken)
        now = time.monotonic()
        if now - self.last_housekeeping >= self.HOUSEKEEPING or not took:
            self.last_housekeeping = now
            self.housekeeping()

    def housekeeping(self) -> None:
        """Every executor callback ready now (timers, services, parameters), at most
        HOUSEKEEPING_CALLBACKS of them. One wait of the executor yields each ready entity
        once -- one request of a service -- and then times out, so waits are repeated
        while they find work."""
        done = 0
        while done < self.HOUSEKEEPING_CALLBACKS:
            before = done
            try:
                while done < self.HOUSEKEEPING_CALLBACKS:
                    handler, _, _ = self.executor.wait_for_ready_callbacks(0.0)
                    handler()
                    done += 1
                    if handler.exception() is not None:
                        raise handler.exception()
            except TimeoutException:  # the wait's pass is over
                if done == before:
                    return
            except (ShutdownException, ConditionReachedException):
                return


def answer(service: Any) -> None:
    """Take one request of a service and send its callback's response, outside the executor
    (as the executor does; a request the executor took first is gone: nothing to do)."""
    with service.handle:
        taken = service.handle.service_take_request(service.srv_type.Request)
    if taken is None:
        return
    request, header = taken
    if header is None:
        return
    service.send_response(service.callback(request, service.srv_type.Response()), header)


def spin_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """The Jazzy main idiom, with signals turned into a flag.

    SIGINT and SIGTERM (``ros2 launch`` and the terminal may each send one) only ask the spin
    loop to stop, so no exception ever lands inside a callback (the recorder may be writing
    its bag); then the node closes, is destroyed and rclpy is shut down. One executor for the
    node's whole life: ``rclpy.spin_once(node)`` would add and remove the node on every call.
    """
    stop = threading.Event()

    def ask_to_stop(signum, frame) -> None:
        stop.set()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, ask_to_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = factory()
        executor.add_node(node)
        ticks = TickLoop(node, executor)
        while not stop.is_set() and rclpy.ok():
            ticks.spin_once()
        drain = getattr(node, 'drain', None)
        if drain is not None and rclpy.ok():
            drain(executor)  # take what DDS already delivered (a recorder's last messages)
    except ExternalShutdownException:
        pass
    except RobotControlError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
