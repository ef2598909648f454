"""The fault campaign over real ROS 2 (marker ``ros``): no measurement, no command; a NaN
measurement holds a safe output and is reported; a diverging simulation is latched with zero
volts on ~/status and never silently reset; a parameter storm never leaves ``get`` different
from what the controller runs."""

from __future__ import annotations

import json
import random
import time

import numpy as np
import pytest

from conftest import CONFIG, HAVE_RCLPY
from ros_harness import Collector, diagnostic, params, stamp_of, status_fields

pytestmark = pytest.mark.ros

if HAVE_RCLPY:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from std_srvs.srv import SetBool, Trigger

    LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def test_a_controller_without_measurements_sends_no_command(ros_graph):
    commands = Collector(ros_graph, JointState, '/motor_voltage', RELIABLE)
    status = Collector(ros_graph, DiagnosticStatus, '/joint_pid_controller/status', LATCHED)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: status.last is not None, 20, 'the controller status')
    # nothing to wait for but time: there is no sim_bridge, so there is no sim time at all
    ros_graph.spin_for(3.0)
    assert commands.messages == []
    assert status_fields(status.last)['controlling'] == 'false'
    assert status.last.level == DiagnosticStatus.WARN


def test_a_nan_measurement_holds_the_output_and_is_reported(ros_graph):
    """The test plays sim_bridge: the robot description, then ticks by hand."""
    from robot_control import messages as msgs
    from robot_control.model import description_to_json
    from robot_control.nodes.common import fill
    from robot_control.replay import robot_description
    from robot_control.scenario import load_scenario
    robot = robot_description(load_scenario(CONFIG / 'pid_step.yaml'))
    node = ros_graph.node
    node.create_publisher(String, msgs.TOPIC_PLANT_DESCRIPTION, LATCHED).publish(
        String(data=description_to_json(robot)))
    states_pub = node.create_publisher(JointState, '/joint_states', RELIABLE)
    applied_pub = node.create_publisher(JointState, '/sim_bridge/applied_voltage', RELIABLE)
    commands = Collector(ros_graph, JointState, '/motor_voltage', RELIABLE)
    status = Collector(ros_graph, DiagnosticStatus, '/joint_pid_controller/status', LATCHED)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: status_fields(status.last).get('controlling') == 'true', 20,
                         'the controller to control')

    def tick(k: int, position: float) -> np.ndarray:
        """Publish tick k (applied voltage = the last command) until it is answered; a
        controller that has not subscribed yet misses it, as sim_bridge's re-offers allow."""
        t = k * robot.control_period
        applied = list(commands.last.effort) if commands.last is not None else [0.0]
        source = node.get_fully_qualified_name()  # the plant here (the plant description's)
        messages = [(applied_pub, msgs.voltages(t, robot.motor_joint_names, applied, source)),
                    (states_pub, {'header': {'stamp': msgs.stamp(t), 'frame_id': source},
                                  'name': list(robot.measured_names), 'position': [position],
                                  'velocity': [0.0], 'effort': [0.0]})]
        before, sent = len(commands.messages), [0.0]

        def answered() -> bool:
            if len(commands.messages) > before:
                return True
            if time.monotonic() - sent[0] > 0.25:
                for publisher, message in messages:
                    publisher.publish(fill(JointState(), message))
                sent[0] = time.monotonic()
            return False
        ros_graph.spin_until(answered, 20, f'the answer to t={t:.3f}')
        assert stamp_of(commands.last) == pytest.approx(t, abs=1e-12)
        return np.asarray(commands.last.effort)

    good = [tick(k, -0.05) for k in range(200)]  # below the 0.2 rad step: pushing
    held = [tick(200 + k, float('nan')) for k in range(12)]
    assert all(np.array_equal(h, good[-1]) for h in held[:10])  # the last output, held
    assert all(np.array_equal(h, np.zeros(1)) for h in held[10:])  # then zero volts
    ros_graph.spin_until(lambda: status_fields(status.last).get('measurement_faults') == '12', 10,
                         'the twelve faults on ~/status (1 Hz)')
    assert status_fields(status.last)['fault'].endswith('zero volts')
    assert 'non-finite position' in status_fields(status.last)['fault']
    assert 'non-finite position' in ros_graph.log('joint_pid_controller')
    after = tick(212, -0.05)
    assert np.isfinite(after).all() and np.abs(after).max() > 0  # controlling again
    ros_graph.spin_until(lambda: status_fields(status.last).get('fault') == '', 10,
                         'fault cleared')


def test_a_diverging_simulation_is_latched_on_status_with_zero_volts(ros_graph):
    status = Collector(ros_graph, DiagnosticStatus, '/sim_bridge/status', RELIABLE)
    diagnostics = Collector(ros_graph, DiagnosticArray, '/diagnostics', RELIABLE)
    states = Collector(ros_graph, JointState, '/joint_states', RELIABLE)
    diverging = ('-p', 'physics_step:=0.001', '-p', 'flexible.stiffness:=100000.0')
    ros_graph.start('sim_bridge.node', *params('flexible_motor_pd.yaml'), *diverging)
    ros_graph.start('robot_control.nodes.joint_pid_controller',
                    *params('flexible_motor_pd.yaml'))
    ros_graph.spin_until(lambda: status_fields(status.last).get('fault'), 60, 'the fault')
    assert status.last.level == DiagnosticStatus.ERROR
    assert 'diverged at t=0.05' in status_fields(status.last)['fault']
    # the same on /diagnostics, where rqt_robot_monitor and Foxglove look (issue 24)
    entry = ros_graph.spin_until(lambda: (lambda e: e if e is not None and e.level ==
                                          DiagnosticStatus.ERROR else None)(
        diagnostic(diagnostics, '/sim_bridge')), 10, 'the fault on /diagnostics')
    assert entry.message.startswith('fault: the simulation diverged') and \
        entry.hardware_id == 'flexible_joint'
    stamps = [stamp_of(m) for m in states.messages]
    assert stamps == sorted(stamps) and stamps[-1] > 0.04  # no silent reset to t = 0
    count = len(states.messages)
    ros_graph.spin_for(1.0)  # latched: no more steps (re-offers of the last tick aside)
    assert {stamp_of(m) for m in states.messages[count:]} <= {stamps[-1]}
    assert 'the simulation diverged' in ros_graph.log('sim_bridge')
    assert 'zero volts' in status_fields(status.last)['fault']
    # only an explicit reset clears it (paused first: these settings would diverge again)
    assert ros_graph.call(SetBool, '/sim_bridge/pause', SetBool.Request(data=True)).success
    assert ros_graph.call(Trigger, '/sim_bridge/reset', Trigger.Request()).success
    ros_graph.spin_until(lambda: status_fields(status.last).get('fault') == '', 10,
                         'fault cleared')
    ros_graph.spin_until(lambda: stamp_of(states.last) == 0.0, 10, 'the run from t=0')


def test_a_parameter_storm_never_leaves_get_different_from_what_runs(ros_graph):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    status = Collector(ros_graph, DiagnosticStatus, '/joint_pid_controller/status', LATCHED)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: status_fields(status.last).get('controlling') == 'true', 30,
                         'the controller to control')
    clients = [ros_graph.node.create_client(SetParameters,
                                            '/joint_pid_controller/set_parameters')
               for _ in range(2)]
    for client in clients:
        ros_graph.spin_until(client.service_is_ready, 10, 'the parameter service')
    rng = random.Random(7)
    futures = []
    # k_i beyond k_p(B + k_d)/J = 0.445 is refused, and so is a negative gain
    for i in range(200):  # two clients, sending without waiting for the answers
        value = {'k_p': [rng.choice([0.003, 0.004, -0.001, 0.002])],
                 'k_i': [rng.choice([0.1, 0.2, 0.3, 0.9, 5.0])],
                 'k_d': [rng.choice([0.0, 1e-5, -1e-5])]}
        names = rng.sample(sorted(value), rng.randint(1, 3))
        request = SetParameters.Request(parameters=[
            Parameter(n, value=value[n]).to_parameter_msg() for n in names])
        futures.append(clients[i % 2].call_async(request))
        ros_graph.spin_for(0.005)
    ros_graph.spin_until(lambda: all(f.done() for f in futures), 60, 'every answer')
    results = [r for f in futures for r in f.result().results]
    assert any(r.successful for r in results) and any(not r.successful for r in results)
    ros_graph.spin_for(0.5)  # the status of the last accepted set is latched
    running = status_fields(status.last)
    for name in ('k_p', 'k_i', 'k_d'):
        assert ros_graph.get_parameter('joint_pid_controller', name) == \
            pytest.approx(json.loads(running[f'param.{name}'])), name
