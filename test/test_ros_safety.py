"""Safe under faults over real ROS 2 (marker ``ros``; issue 25): each case a lab meets in its
first week with the newer nodes, measured from what the graph carries.

| item | case | checked |
|---|---|---|
| 1 | kill -9 of the impedance owner beside a refused gravity_pd | held: no step, no force |
| 2 | a 1 s e-stop: adaptive, admittance, hybrid | nothing integrated moves; no saturation |
| 3 | kill -9 and restart, ~/reset, in contact with the wall | believed force = acting force |
| 4 | NaN / foreign-frame / unreachable / streamed pose targets | refused, counted; smooth |
| 5 | stray finite and NaN /wrench, NaN /joint_states | the law's numbers unchanged |
| 6 | unstamped /joint_states strays during a recorded run | the graph keeps running |
| 7 | e-stop while running; a burst of parameter sets | the next tick; all answered |
| 8 | realtime with no controller yet | the plant does not step |
| 9 | a planner goal in collision | refused in on-set; get unchanged |
"""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest

from conftest import CONFIG, HAVE_RCLPY
from ros_harness import Collector, params, stamp_of, status_fields

pytestmark = pytest.mark.ros

if HAVE_RCLPY:
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    KEEP_ALL = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

WALL = 'two_link_wall_impedance.yaml'


def _field(message, name: str) -> float:
    return message.position[list(message.name).index(name)]


def _force(message) -> float:
    f = message.wrench.force
    return math.sqrt(f.x * f.x + f.y * f.y + f.z * f.z)


def _believed(state) -> float:
    """|F| the law believes (its measured_wrench: tared, in world axes)."""
    return math.sqrt(sum(_field(state, f'measured_wrench.{i}') ** 2 for i in range(3)))


def _pressing(ros_graph, label: str = 'impedance_controller'):
    """sim_bridge and the impedance law on the wall, run until the contact settled; the
    /wrench collector, the controller's process and the contact force then."""
    wrench = Collector(ros_graph, WrenchStamped, '/wrench', KEEP_ALL)
    ros_graph.start('sim_bridge.node', *params(WALL))
    owner = ros_graph.start('robot_control.nodes.impedance_controller', *params(WALL),
                            label=label)
    ros_graph.spin_until(lambda: wrench.last_stamp() > 1.2, 90, '1.2 s of sim time')
    contact = max(_force(m) for m in wrench.messages if 1.0 <= stamp_of(m) <= 1.2)
    assert contact > 5.0
    return wrench, owner, contact


def test_kill_of_the_owner_beside_a_refused_node_holds_the_robot(ros_graph):
    wrench, owner, contact = _pressing(ros_graph)
    ros_graph.start('robot_control.nodes.gravity_pd_controller',
                    *params('two_link_gravity_pd.yaml'), label='gravity')
    ros_graph.spin_until(lambda: 'two controllers' in ros_graph.log('sim_bridge'), 30,
                         'gravity_pd to be refused')
    ros_graph.stop(owner, signal.SIGKILL)
    ros_graph.spin_until(lambda: 'on standby' in ros_graph.log('sim_bridge'), 15,
                         'the refused node to stay on standby')
    held = ros_graph.pause(seen_by=wrench)  # the time the graph holds at, seen here too
    ros_graph.resume()
    ros_graph.spin_for(1.0)  # nothing to wait for: the point is that nothing happens
    # no step from the refused node's reference (in nanoseconds: the stamp reads back from
    # sec + nanosec as e.g. 3.9290000000000003 where the pause's answer says 3.929)
    assert round(wrench.last_stamp() * 1e9) == round(held * 1e9)
    assert max(_force(m) for m in wrench.messages if stamp_of(m) > 1.2) <= contact * 1.02


@pytest.mark.parametrize('config, node, held', [
    ('two_link_payload_adaptive.yaml', 'adaptive_controller', 'theta_hat.'),
    ('two_link_push_admittance.yaml', 'impedance_controller', 'admittance_offset.'),
    ('two_link_table_hybrid.yaml', 'impedance_controller', None),
])
def test_a_one_second_estop_winds_nothing_up(ros_graph, config, node, held):
    """The adaptive estimate and the admittance offset do not move during a 1 s e-stop, no
    drive saturates at the clear, and the hybrid law's normal force on the table comes back
    to F_d (a wound-up force integral left 0.47 N of 6.2, near lift-off)."""
    state = Collector(ros_graph, JointState, f'/{node}/state', KEEP_ALL)
    ros_graph.start('sim_bridge.node', *params(config))
    ros_graph.start(f'robot_control.nodes.{node}', *params(config))
    ros_graph.spin_until(lambda: state.last_stamp() > 1.0, 60, '1 s of sim time')
    stopped = ros_graph.call_paused(Trigger, '/sim_bridge/estop', seen_by=state)
    ros_graph.spin_until(lambda: state.last_stamp() > stopped + 1.0, 60, '1 s of e-stop')
    cleared = ros_graph.call_paused(Trigger, '/sim_bridge/clear_estop', seen_by=state)
    ros_graph.spin_until(lambda: state.last_stamp() > cleared + 0.6, 60, '0.6 s after it')
    if held is not None:
        names = [n for n in state.messages[-1].name if n.startswith(held)]
        during = [tuple(_field(m, n) for n in names) for m in state.messages
                  if stopped <= stamp_of(m) <= cleared]
        assert len(during) > 900 and len(set(during)) == 1, f'{held}* moved during the e-stop'
    after = [m for m in state.messages if cleared < stamp_of(m) <= cleared + 0.3]
    saturated = [n for n in after[0].name if n.startswith('saturated.')]
    assert not any(_field(m, n) for m in after for n in saturated), 'saturated at the clear'
    if held is None:  # F_d = 5 N down on the table, held again after the clear
        late = [-_field(m, 'measured_wrench.2') for m in state.messages
                if cleared + 0.4 < stamp_of(m) <= cleared + 0.6]
        assert late and min(late) > 0.8 * 5.0 and max(late) < 1.2 * 5.0


def test_restart_and_reset_in_contact_believe_the_force_that_acts(ros_graph):
    wrench, owner, contact = _pressing(ros_graph, label='first')
    state = Collector(ros_graph, JointState, '/impedance_controller/state', KEEP_ALL)
    ros_graph.stop(owner, signal.SIGKILL)
    killed = wrench.last_stamp()
    ros_graph.start('robot_control.nodes.impedance_controller', *params(WALL), label='again')
    ros_graph.spin_until(lambda: state.last_stamp() > killed + 0.8, 90, 'the restart to run')
    assert 'tare_at_start refused' in ros_graph.log('again')
    acting = {stamp_of(m): _force(m) for m in wrench.messages}  # (sensor frame: |F|)
    believed = [(_believed(m), acting[stamp_of(m)])
                for m in state.messages if stamp_of(m) in acting]
    assert believed and all(b == pytest.approx(a, rel=0.02, abs=0.05) for b, a in believed)
    assert max(_force(m) for m in wrench.messages if stamp_of(m) > killed) <= contact * 1.05
    # ~/reset in contact: no second tare
    reset_at = ros_graph.pause(seen_by=state)
    answer = ros_graph.call(Trigger, '/impedance_controller/reset', Trigger.Request())
    assert answer.success and 'tare (wrench.offset) is kept' in answer.message
    ros_graph.resume()
    ros_graph.spin_until(lambda: state.last_stamp() > reset_at + 0.3, 60, 'after the reset')
    acting = {stamp_of(m): _force(m) for m in wrench.messages}
    later = [(_believed(m), acting[stamp_of(m)])
             for m in state.messages if stamp_of(m) > reset_at and stamp_of(m) in acting]
    assert later and all(b == pytest.approx(a, rel=0.02, abs=0.05) for b, a in later)


def _pose(x: float, y: float, z: float, frame: str = '', stamp=None) -> PoseStamped:
    message = PoseStamped()
    message.header.frame_id = frame
    if stamp is not None:
        message.header.stamp = stamp
    message.pose.position.x, message.pose.position.y, message.pose.position.z = x, y, z
    message.pose.orientation.x, message.pose.orientation.w = 0.0, 0.0
    message.pose.orientation.y = 1.0  # the scenario's tool-down orientation
    return message


def test_bad_pose_targets_are_refused_and_a_stream_of_one_target_moves_once(ros_graph):
    config = 'arm7_pose_target.yaml'
    node = 'inverse_dynamics_controller'
    state = Collector(ros_graph, JointState, f'/{node}/state', KEEP_ALL)
    commands = Collector(ros_graph, JointState, '/motor_voltage', KEEP_ALL)
    status = Collector(ros_graph, DiagnosticStatus, f'/{node}/status', LATCHED)
    ros_graph.start('sim_bridge.node', *params(config))
    ros_graph.start(f'robot_control.nodes.{node}', *params(config))
    ros_graph.spin_until(lambda: state.last_stamp() > 2.5, 90, 'the approach done')
    targets = ros_graph.node.create_publisher(PoseStamped, f'/{node}/target_pose', 10)
    ros_graph.spin_until(lambda: targets.get_subscription_count() > 0, 10, 'a subscriber')
    for message in (_pose(math.nan, 0.1, 0.4), _pose(-0.40, 0.15, 0.40, frame='tool0'),
                    _pose(2.0, 0.0, 0.4)):
        targets.publish(message)
    ros_graph.spin_until(lambda: '~/target_pose: 3' in status_fields(status.last).get(
        'refused_inputs', ''), 20, 'three refusals')
    assert status.last.level == DiagnosticStatus.WARN
    log = ros_graph.log(node)
    assert 'not three finite numbers' in log and "frame_id 'tool0'" in log and \
        'out of reach' in log
    assert all(np.isfinite(list(m.effort)).all() for m in commands.messages)
    # one valid target, re-sent while the arm moves: it arrives target.duration after the
    # first message (a restart at every message arrived after 6.9 s for 2)
    sent_at = ros_graph.pause(seen_by=state)
    from robot_control import messages as msgs
    stamp = msgs.stamp(sent_at)
    goal = (-0.40, 0.20, 0.35)
    first = _pose(*goal, stamp=None)
    first.header.stamp.sec, first.header.stamp.nanosec = stamp['sec'], stamp['nanosec']
    targets.publish(first)
    ros_graph.spin_until(lambda: 'moving the tool to' in ros_graph.log(node), 10, 'the move')
    ros_graph.resume()
    while state.last_stamp() < sent_at + 2.3:
        targets.publish(_pose(*goal))  # unstamped: now; the same goal
        ros_graph.spin_for(0.01)
    arrived = [m for m in state.messages if sent_at + 2.05 <= stamp_of(m) <= sent_at + 2.3]
    assert arrived
    for m in arrived:
        desired = [_field(m, f'desired_position.{i}') for i in range(3)]
        assert desired == pytest.approx(goal, abs=1e-9)


def test_stray_measurements_change_nothing_the_law_computes_and_are_counted(ros_graph):
    """Strays as `ros2 topic pub` sends them (frame_id '': finite and NaN /wrench, NaN
    /joint_states, stamped with the tick the test last saw) never reach the law: every
    command equals the embedded run's. A forged one (the sensor's frame, the next tick's
    stamp) contests that tick: held at the last output and counted, never used."""
    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    wrench = Collector(ros_graph, WrenchStamped, '/wrench', KEEP_ALL)
    commands = Collector(ros_graph, JointState, '/motor_voltage', KEEP_ALL)
    status = Collector(ros_graph, DiagnosticStatus, '/impedance_controller/status', LATCHED)
    ros_graph.start('sim_bridge.node', *params(WALL))
    ros_graph.start('robot_control.nodes.impedance_controller', *params(WALL))
    ros_graph.spin_until(lambda: wrench.last_stamp() > 0.2, 60, 'running')
    stray_wrench = ros_graph.node.create_publisher(WrenchStamped, '/wrench', 10)
    stray_states = ros_graph.node.create_publisher(JointState, '/joint_states', 10)
    sent = 0
    while wrench.last_stamp() < 0.8:
        now = wrench.messages[-1].header.stamp
        finite, nan_wrench = WrenchStamped(), WrenchStamped()
        finite.header.stamp, nan_wrench.header.stamp = now, now
        finite.wrench.force.x, nan_wrench.wrench.force.x = 3.0, math.nan
        nan_states = JointState(name=['joint1', 'joint2'], position=[math.nan] * 2,
                                velocity=[0.0] * 2, effort=[0.0] * 2)
        nan_states.header.stamp = now
        for publisher, message in ((stray_wrench, finite), (stray_wrench, nan_wrench),
                                   (stray_states, nan_states)):
            publisher.publish(message)
            sent += 1
        ros_graph.spin_for(0.01)
    ros_graph.spin_until(lambda: commands.last_stamp() > 1.0, 60, '1 s of sim time')
    ros_graph.spin_until(lambda: status_fields(status.last).get('foreign_measurements'), 10,
                         'the strays counted')
    fields = status_fields(status.last)
    assert 'wrench' in fields['foreign_measurements'] and \
        'joint_states' in fields['foreign_measurements'] and sent > 30
    assert fields['contested_ticks'] == '0'
    embedded = run(load_scenario(CONFIG / WALL), 1.0)
    by_stamp = {round(t * 1e9): c for t, c in zip(embedded.time, embedded.command)}
    compared = [np.abs(np.array(m.effort) - by_stamp[round(stamp_of(m) * 1e9)]).max()
                for m in commands.messages if round(stamp_of(m) * 1e9) in by_stamp]
    assert len(compared) > 900 and max(compared) == 0.0
    # a forged wrench for the next tick, sent while the graph is paused: that tick is held
    held_at = ros_graph.pause(seen_by=wrench)
    from robot_control import messages as msgs
    forged = WrenchStamped()
    stamp = msgs.stamp(held_at + 0.001)
    forged.header.stamp.sec, forged.header.stamp.nanosec = stamp['sec'], stamp['nanosec']
    forged.header.frame_id, forged.wrench.force.x = 'ft_site', 3.0
    stray_wrench.publish(forged)
    ros_graph.spin_for(0.3)  # (its delivery has no event to wait for)
    ros_graph.resume()
    ros_graph.spin_until(lambda: status_fields(status.last).get('contested_ticks') == '1', 20,
                         'the contested tick counted')
    ros_graph.spin_until(lambda: commands.last_stamp() > held_at + 0.01, 20, 'ticks after it')
    answers = {round(stamp_of(m) * 1e6): list(m.effort) for m in commands.messages}
    tick = round(held_at * 1e6)
    assert answers[tick + 1000] == answers[tick]  # held, not computed from the forgery


def test_unstamped_joint_states_strays_do_not_stall_a_recorded_run(ros_graph, tmp_path):
    bag = tmp_path / 'run.mcap'
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    ros_graph.start('robot_control.nodes.recorder', '-p', f'output:={bag}')
    ros_graph.wait_for_node('recorder')
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), '-p', 'recorder_lag:=0.05')
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: states.last_stamp() > 0.3, 60, 'running')
    stray = ros_graph.node.create_publisher(JointState, '/joint_states', 10)
    for _ in range(20):  # what `ros2 topic pub -r 10 /joint_states ...` does
        stray.publish(JointState(name=['joint1'], position=[0.0], velocity=[0.0],
                                 effort=[0.0]))
        ros_graph.spin_for(0.1)
    last = states.last_stamp()
    ros_graph.spin_until(lambda: states.last_stamp() > last + 0.5, 60,
                         'the graph to keep running')


def test_an_estop_takes_effect_at_the_next_tick_and_a_burst_of_sets_is_answered(ros_graph):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    applied = Collector(ros_graph, JointState, '/sim_bridge/applied_voltage', KEEP_ALL)
    ros_graph.start('sim_bridge.node', *params('pid_disturbance.yaml'))
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_disturbance.yaml'))
    ros_graph.spin_until(lambda: applied.last_stamp() > 0.3, 60, 'running')
    answer = ros_graph.call(Trigger, '/sim_bridge/estop', Trigger.Request())
    at = float(answer.message.split('t=')[1].split()[0])
    ros_graph.spin_until(lambda: applied.last_stamp() > at + 0.01, 30, 'ticks after it')
    after = [m for m in applied.messages if stamp_of(m) > at + 1e-9]
    assert round((stamp_of(after[0]) - at) * 1e3) == 1  # the very next tick
    assert all(list(m.effort) == [0.0] for m in after)
    assert ros_graph.call(Trigger, '/sim_bridge/clear_estop', Trigger.Request()).success
    # a burst of parameter sets while the graph runs at full rate: every one answered and
    # applied in order, and the graph ran on meanwhile (latency: bench/bench_services.py)
    client = ros_graph.node.create_client(SetParameters, '/joint_pid_controller/set_parameters')
    ros_graph.spin_until(client.service_is_ready, 10, 'the parameter service')
    start = applied.last_stamp()
    futures: list = []
    for batch in range(20):  # ten outstanding at a time: a service's request queue (rclpy's
        # default QoS, depth 10) drops what is beyond, on any node
        futures += [client.call_async(SetParameters.Request(parameters=[
            Parameter('k_p', value=[0.0030 + 1e-6 * k]).to_parameter_msg()]))
            for k in range(10 * batch, 10 * batch + 10)]
        ros_graph.spin_until(lambda: all(f.done() for f in futures), 60, 'the answers')
    assert len(futures) == 200 and all(f.result().results[0].successful for f in futures)
    assert applied.last_stamp() > start  # ticks flowed while the sets were answered
    assert ros_graph.get_parameter('joint_pid_controller', 'k_p') == \
        pytest.approx([0.0030 + 1e-6 * 199])


def test_realtime_does_not_step_before_a_controller_answers(ros_graph):
    status = Collector(ros_graph, DiagnosticStatus, '/sim_bridge/status', KEEP_ALL)
    ros_graph.start('sim_bridge.node', *params('two_link_gravity_pd.yaml'),
                    '-p', 'mode:=realtime', '-p', 'control_period:=0.004')
    ros_graph.spin_until(lambda: len(status.messages) >= 3, 30, 'three status reports')
    assert {status_fields(m)['sim_time'] for m in status.messages} == {'0.000000'}


def test_a_planner_goal_in_collision_is_refused_and_get_shows_the_goal_that_runs(ros_graph):
    config = 'two_link_planned.yaml'
    ros_graph.start('sim_bridge.node', *params(config))
    ros_graph.start('robot_control.nodes.inverse_dynamics_controller', *params(config))
    ros_graph.start('robot_control.nodes.planner', *params(config))
    ros_graph.spin_until(lambda: 'sent' in ros_graph.log('planner'), 60, 'the first plan')
    goal = ros_graph.get_parameter('planner', 'goal')
    from robot_control.planning.collision import CollisionChecker
    checker = CollisionChecker('two_link_arm', 'two_link_obstacles')
    rng = np.random.default_rng(0)
    inside = next(q.tolist() for q in (rng.uniform(checker.lower, checker.upper)
                                       for _ in range(10_000)) if checker.in_collision(q))
    result = ros_graph.set_parameter('planner', 'goal', inside)
    assert not result.successful and 'in collision' in result.reason
    beyond = ros_graph.set_parameter('planner', 'goal', [0.0, 5.0])
    assert not beyond.successful and 'outside the joint limits' in beyond.reason
    assert ros_graph.get_parameter('planner', 'goal') == pytest.approx(goal)


def test_realtime_start_and_restart_against_the_wall_hit_no_harder_than_the_contact(
        ros_graph):
    """Item 8 in realtime (250 Hz): the plant waits for the first answer (no fall before it),
    and after kill -9 and a restart the law starts from where the tool is, its approach
    counted from its own first tick: no force above the contact force (it slammed the wall
    at 36.7 N, 5x, when its move was anchored to absolute sim time)."""
    realtime = ('-p', 'mode:=realtime', '-p', 'control_period:=0.004')
    wrench = Collector(ros_graph, WrenchStamped, '/wrench', KEEP_ALL)
    applied = Collector(ros_graph, JointState, '/sim_bridge/applied_voltage', KEEP_ALL)
    ros_graph.start('sim_bridge.node', *params(WALL), *realtime)
    first = ros_graph.start('robot_control.nodes.impedance_controller', *params(WALL),
                            label='first')
    ros_graph.spin_until(lambda: wrench.last_stamp() > 1.5, 60, '1.5 s of sim time')
    # the plant did not step before the first answer: the first applied volts that are not
    # zero come at the first ticks, not after a fall of a second under gravity
    moving = next(m for m in applied.messages if any(m.effort))
    assert stamp_of(moving) <= 0.1
    contact = max(_force(m) for m in wrench.messages if 1.2 <= stamp_of(m) <= 1.5)
    assert contact > 5.0
    ros_graph.stop(first, signal.SIGKILL)
    killed = wrench.last_stamp()
    ros_graph.start('robot_control.nodes.impedance_controller', *params(WALL), label='again')
    ros_graph.spin_until(lambda: wrench.last_stamp() > killed + 2.0, 60, 'the restart to run')
    after = [_force(m) for m in wrench.messages if stamp_of(m) > killed]
    assert max(after) <= contact * 1.1
