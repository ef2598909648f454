"""Controller switching over real ROS 2 (marker ``ros``; issue 24, item 6).

sim_bridge and both controllers of ``two_link_switch.yaml`` (PID owns the drives at t = 0,
computed torque takes them at 0.5 s, PID again at 1.0 s): every command of both nodes -- the
owner's and the one on standby -- equals the embedded runner's to 1e-12, so the switches
happened at the same ticks, bumpless in the same way. Then, the graph paused: a switch to a
node that is not running, and to one whose gains are refused for the robot, is refused with
the reason, and nothing changes.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import HAVE_RCLPY
from ros_harness import Collector, params, stamp_of, status_fields

pytestmark = pytest.mark.ros

if HAVE_RCLPY:
    from diagnostic_msgs.msg import DiagnosticStatus
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    KEEP_ALL = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)

CONFIG = 'two_link_switch.yaml'
PID, CT = '/joint_pid_controller', '/inverse_dynamics_controller'
UNTIL = 1.1  # s of sim time: both switches and 0.1 s after the second


def _switch(ros_graph, to: str):
    request = SetParametersAtomically.Request(parameters=[
        Parameter('activate_controllers', value=[to]).to_parameter_msg()])
    return ros_graph.call(SetParametersAtomically, '/sim_bridge/switch_controller',
                          request).result


def test_scheduled_switches_equal_the_embedded_run_and_bad_switches_change_nothing(
        ros_graph):
    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    from conftest import CONFIG as CONFIG_DIR
    commands = Collector(ros_graph, JointState, '/motor_voltage', KEEP_ALL)
    applied = Collector(ros_graph, JointState, '/sim_bridge/applied_voltage', KEEP_ALL)
    status = Collector(ros_graph, DiagnosticStatus, '/sim_bridge/status')
    for module in ('joint_pid_controller', 'inverse_dynamics_controller'):
        ros_graph.start(f'robot_control.nodes.{module}', *params(CONFIG))
    # refused for the robot: K_P not positive definite
    ros_graph.start('robot_control.nodes.gravity_pd_controller',
                    *params('two_link_gravity_pd.yaml'), '-p', 'kp:=[0.0, 20.0]',
                    label='refused')
    ros_graph.start('sim_bridge.node', *params(CONFIG))
    ros_graph.spin_until(lambda: applied.last_stamp() >= UNTIL, 120, f'{UNTIL} s of sim time')
    held = ros_graph.pause(seen_by=applied)
    last = round(held * 1e9)  # (this process's view lags: every answer to t <= held, here)
    ros_graph.spin_until(lambda: {m.header.frame_id for m in commands.messages
                                  if round(stamp_of(m) * 1e9) == last} >= {PID, CT}, 30,
                         'both answers to the measurement held')

    log = run(load_scenario(CONFIG_DIR / CONFIG), held + 0.001)  # (t = 0 to held)
    expected = {name: np.array(rows) for name, rows in log.commands.items()}
    for name in (PID, CT):
        mine = {round(stamp_of(m) * 1e9): list(m.effort) for m in commands.messages
                if m.header.frame_id == name}
        ticks = sorted(t for t in mine if t <= round(held * 1e9))
        missing = sorted(set(range(0, last + 1, 1_000_000)) - set(ticks))
        assert not missing, f'{name}: no answer seen to t = {[t * 1e-9 for t in missing]}'
        got = np.array([mine[t] for t in ticks])
        assert np.abs(got - expected[name]).max() <= 1e-12, name
    # the voltage the drives applied: the owner's answer of the tick before
    volts = {round(stamp_of(m) * 1e9): list(m.effort) for m in applied.messages}
    steps = [volts[t] for t in sorted(volts) if 0 < t <= round(held * 1e9)]
    assert np.abs(np.array(steps) - log.arrays()['command'][:len(steps)]).max() <= 1e-12
    ros_graph.spin_until(lambda: status_fields(status.last).get('switches') == '2', 10,
                         'the status to count both switches')
    assert status_fields(status.last)['command_source'] == PID

    # refusals: nothing changes
    answer = _switch(ros_graph, '/nobody')
    assert not answer.successful and '/nobody is not running' in answer.reason
    answer = _switch(ros_graph, '/gravity_pd_controller')
    assert not answer.successful and 'not controlling: parameters refused' in answer.reason, \
        answer.reason
    result = ros_graph.set_parameter('sim_bridge', 'active_controller', '/gravity_pd_controller')
    assert not result.successful and 'not controlling' in result.reason
    assert ros_graph.get_parameter('sim_bridge', 'active_controller') == PID
    # and a good one, asked for by the service while paused: done at the next tick
    answer = _switch(ros_graph, CT)
    assert answer.successful and f'to {CT} at t=' in answer.reason, answer.reason
    assert ros_graph.get_parameter('sim_bridge', 'active_controller') == CT
