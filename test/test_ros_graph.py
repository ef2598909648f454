"""sim_bridge and the controllers as real processes over real DDS (marker ``ros``)."""

from __future__ import annotations

import math
import signal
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
    from std_srvs.srv import SetBool, Trigger

    KEEP_ALL = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    STREAM = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


LOCKSTEP_CASES = [  # (scenario, controller executable, sim seconds)
    ('pid_disturbance.yaml', 'joint_pid_controller', 2.0),
    ('flexible_state_feedback.yaml', 'state_feedback_controller', 0.5),
    ('two_link_wall.yaml', 'joint_pd_controller', 0.5),
    ('two_link_gravity_pd.yaml', 'gravity_pd_controller', 0.3),
    ('two_link_computed_torque.yaml', 'inverse_dynamics_controller', 0.3),
    ('two_link_payload_robust.yaml', 'robust_controller', 0.3),
    ('arm7_pose_target.yaml', 'inverse_dynamics_controller', 0.2),
    ('two_link_payload_passivity_robust.yaml', 'passivity_controller', 0.3),
    ('two_link_payload_adaptive.yaml', 'adaptive_controller', 0.3),
    ('two_link_wall_impedance.yaml', 'impedance_controller', 0.45),
]


@pytest.mark.parametrize('config, controller, seconds', LOCKSTEP_CASES)
def test_lockstep_over_ros_reproduces_the_embedded_runner(ros_graph, config, controller,
                                                          seconds):
    from geometry_msgs.msg import WrenchStamped

    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    ros_graph.start('sim_bridge.node', *params(config))
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    wrenches = Collector(ros_graph, WrenchStamped, '/wrench', KEEP_ALL)
    ros_graph.start(f'robot_control.nodes.{controller}', *params(config))
    ros_graph.spin_until(lambda: states.last_stamp() >= seconds, 60, f'{seconds} s of sim time')
    embedded = run(load_scenario(CONFIG / config), seconds)
    by_time = {round(t * 1e9): p for t, p in zip(embedded.time, embedded.position)}
    compared = set()
    worst = 0.0
    for message in states.messages:  # a re-offered measurement repeats; compare each once
        key = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        if key in by_time:
            worst = max(worst, float(np.max(np.abs(np.asarray(message.position)
                                                   - by_time[key]))))
            compared.add(key)
    assert len(compared) == len(embedded.time)  # every tick, none missing
    assert worst <= 1e-12
    if embedded.wrench:  # the F/T sensor: its frame, and the embedded numbers too
        assert {w.header.frame_id for w in wrenches.messages} == {'ft_site'}
        final = round(embedded.time[-1] * 1e9)  # by stamp: a re-offer may repeat one
        last = next(w for w in wrenches.messages if w.header.stamp.sec * 1_000_000_000
                    + w.header.stamp.nanosec == final)
        force = [last.wrench.force.x, last.wrench.force.y, last.wrench.force.z]
        assert force == pytest.approx(list(embedded.wrench[-1][:3]), abs=1e-12)


def test_gain_above_the_routh_bound_is_refused_and_nothing_changes(ros_graph):
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    ros_graph.start('robot_control.nodes.joint_pid_controller', '-p', 'model.inertia:=[0.01]',
                    '-p', 'model.damping:=[0.1]', '-p', 'k_p:=2.0', '-p', 'k_d:=0.05', '-p',
                    'k_i:=20.0')
    ros_graph.wait_for_node('joint_pid_controller')
    ros_graph.spin_until(lambda: 'controlling' in ros_graph.log('joint_pid_controller'), 15,
                         'the controller to get the robot description')
    result = ros_graph.set_parameter('joint_pid_controller', 'k_i', 35)
    assert not result.successful
    assert 'k_i=35 exceeds k_p(B+k_d)/J=30' in result.reason
    assert ros_graph.get_parameter('joint_pid_controller', 'k_i') == pytest.approx(20.0)
    result = ros_graph.set_parameter('joint_pid_controller', 'k_i', 25.0)
    assert result.successful, result.reason
    assert ros_graph.get_parameter('joint_pid_controller', 'k_i') == pytest.approx(25.0)


def test_multivariable_gains_are_checked_over_ros_and_a_valid_change_takes_effect(ros_graph):
    config = 'two_link_computed_torque.yaml'
    ros_graph.start('sim_bridge.node', *params(config))
    state = Collector(ros_graph, JointState, '/inverse_dynamics_controller/state', KEEP_ALL)
    ros_graph.start('robot_control.nodes.inverse_dynamics_controller', *params(config))
    ros_graph.spin_until(lambda: state.last_stamp() > 0.05, 20, 'the controller running')
    node = 'inverse_dynamics_controller'
    result = ros_graph.set_parameter(node, 'kp', [0.0, 400.0])
    assert not result.successful
    assert 'K_P=diag(0, 400) is not positive definite (joint1: 0 <= 0)' in result.reason
    result = ros_graph.set_parameter(node, 'kd', [2500.0])
    assert not result.successful and "sampled every 0.001 s (the plant's control period)" in \
        result.reason
    assert ros_graph.get_parameter(node, 'kp') == [400.0] or \
        ros_graph.get_parameter(node, 'kp') == [400.0, 400.0]
    assert ros_graph.get_parameter(node, 'kd') in ([40.0], [40.0, 40.0])
    assert ros_graph.set_parameter(node, 'kp', [900.0]).successful
    assert ros_graph.get_parameter(node, 'kp') == [900.0]


def test_a_controller_refuses_gains_unstable_at_the_plants_period(ros_graph):
    """The 5 ms plant: k_i stable at 1 ms is refused, and the controller says why."""
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), '-p', 'control_period:=0.005')
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'),
                    '-p', 'k_i:=[0.3]')
    ros_graph.spin_until(lambda: 'parameters refused' in ros_graph.log('joint_pid_controller'),
                         20, 'the refusal')
    assert "sampled every 0.005 s (the plant's control period) is unstable" in \
        ros_graph.log('joint_pid_controller')


def test_load_torque_parameter_moves_the_p_controlled_joint_by_d_over_kp(ros_graph):
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'),
                    '-p', 'k_i:=0.0', '-p', 'reference.type:=constant')
    ros_graph.spin_until(lambda: states.last_stamp() >= 0.3, 20, 'sim time 0.3 s')
    seen = len(states.messages)
    before = states.messages[-1].position[0]  # (at rest: no load, the reference constant)
    result = ros_graph.set_parameter('sim_bridge', 'load_torque', [0.3])
    assert result.successful, result.reason
    # the load acts from the tick sim_bridge took it at, which this process's view of the
    # graph (behind it on a loaded machine) may not have reached yet: from its first tick on
    def acting_since() -> float | None:
        return next((stamp_of(m) for m in states.messages[seen:]
                     if m.position[0] != before), None)
    ros_graph.spin_until(lambda: acting_since() is not None, 20, 'the load acting')
    start = acting_since()
    assert start is not None
    ros_graph.spin_until(lambda: states.last_stamp() >= start + 0.6, 20, '0.6 s of it')
    moved = before - states.messages[-1].position[0]
    k_p, gear = 0.003, 100.0
    assert moved == pytest.approx((0.3 / gear) / k_p / gear, rel=0.02)  # D/k_p at the motor
    for name, value, reason in (('watchdog_timeout', 0.0, 'watchdog_timeout=0 must be > 0'),
                                ('watchdog_timeout', -1.0, 'watchdog_timeout out of range'),
                                ('load_torque', [math.nan], 'load_torque=nan is not finite'),
                                ('physics_step', 0.002, 'read-only parameter: physics_step')):
        result = ros_graph.set_parameter('sim_bridge', name, value)
        assert not result.successful and reason in result.reason, result.reason
    assert ros_graph.get_parameter('sim_bridge', 'load_torque') == [0.3]
    assert ros_graph.get_parameter('sim_bridge', 'watchdog_timeout') == pytest.approx(0.1)


def test_realtime_rate_and_watchdog_when_the_controller_dies(ros_graph):
    realtime = ('-p', 'mode:=realtime', '-p', 'control_period:=0.004', '-p',
                'watchdog_timeout:=0.1')
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), *realtime)
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    applied = Collector(ros_graph, JointState, '/sim_bridge/applied_voltage', KEEP_ALL)
    commands = Collector(ros_graph, JointState, '/motor_voltage', KEEP_ALL)
    status = Collector(ros_graph, DiagnosticStatus, '/sim_bridge/status')
    diagnostics = Collector(ros_graph, DiagnosticArray, '/diagnostics')
    controller = ros_graph.start('robot_control.nodes.joint_pid_controller',
                                 *params('pid_step.yaml'), '-p', 'reference.amplitude:=[1.0]',
                                 label='controller')
    ros_graph.spin_until(lambda: applied.messages and abs(applied.messages[-1].effort[0]) > 1,
                         20, 'the controller to drive the motor')
    _paces_in_real_time(ros_graph, states, status, period=0.004)
    ros_graph.stop(controller, signal.SIGKILL)
    ros_graph.spin_until(lambda: applied.messages and applied.messages[-1].effort[0] == 0.0, 5,
                         'zero volts')
    ros_graph.spin_for(0.2)  # every command still in flight has arrived
    # in sim time: the volts are zero from (the last command's stamp + timeout + one period)
    last_command = commands.last_stamp()
    zero_from = next(_stamp(m) for m in applied.messages
                     if _stamp(m) > last_command and m.effort[0] == 0.0) - 0.004
    assert zero_from - last_command <= 0.1 + 0.004 + 1e-9
    ros_graph.spin_until(lambda: status.messages and
                         status_fields(status.messages[-1])['stale'] == 'true', 3, 'stale')
    # /diagnostics: the controller said OK while it controlled; now sim_bridge says WARN
    assert diagnostic(diagnostics, '/joint_pid_controller').level == DiagnosticStatus.OK
    stale = ros_graph.spin_until(lambda: (lambda e: e if e is not None and e.level ==
                                          DiagnosticStatus.WARN else None)(
        diagnostic(diagnostics, '/sim_bridge')), 5, 'WARN on /diagnostics')
    assert stale.message.startswith('stale command')
    assert 'watchdog: no command' in ros_graph.log('sim_bridge')
    _paces_in_real_time(ros_graph, states, status, period=0.004)  # on, at zero volts
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'),
                    '-p', 'reference.amplitude:=[1.0]', label='controller2')
    ros_graph.spin_until(lambda: status_fields(status.messages[-1])['stale'] == 'false', 20,
                         'the restarted controller to take over')


def _stamp(message) -> float:
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9


def _paces_in_real_time(ros_graph, states, status, period: float) -> None:
    """Over 2 s of wall time, judged by the stamps (not by counting messages per wall second,
    which a slow test process gets wrong): each tick advances sim time by exactly one period
    (a gap is a whole number of periods: a message the test missed), sim time never runs
    ahead of the wall clock, and it falls behind only by what sim_bridge counts as overruns
    (at most its worst lateness each); without overruns, it keeps up within 10 %.

    How far sim time falls behind is the growth of (receive time - stamp) from the first half
    of the window to the second, each half's smallest: a message this busy process reads late
    only ever adds to its own offset, so the smallest of each half is the closest to the
    truth."""
    def overruns() -> tuple[int, float]:
        fields = status_fields(status.messages[-1])
        return int(fields['overruns']), float(fields['worst_lateness_ms']) * 1e-3
    before = len(status.messages)
    ros_graph.spin_until(lambda: len(status.messages) > before, 5, 'a status')
    overruns_before, _ = overruns()
    first = len(states.messages)
    ros_graph.spin_for(2.0)
    last = len(states.messages)
    before = len(status.messages)
    ros_graph.spin_until(lambda: len(status.messages) > before, 5, 'a status')
    overruns_after, worst_lateness = overruns()
    stamps = np.array([_stamp(m) for m in states.messages[first:last]])
    steps = np.diff(stamps) / period
    assert len(stamps) > 100 and np.all(np.abs(steps - np.round(steps)) < 1e-6) \
        and np.all(np.round(steps) >= 1), 'sim time advances by whole periods'
    offsets = np.asarray(states.times[first:last]) - stamps
    half = len(offsets) // 2
    behind = offsets[half:].min() - offsets[:half].min()  # what sim time lost on the wall's
    wall = states.times[last - 1] - states.times[first]
    slack = 0.05  # the receive times' own jitter, on a loaded machine
    assert behind >= -slack, f'sim time ran ahead of the wall clock by {-behind:.3f} s'
    overran = overruns_after - overruns_before
    if overran == 0:
        assert behind <= 0.1 * wall + slack, f'{behind:.3f} s behind in {wall:.3f} s of wall ' \
            'time without an overrun'
    else:
        assert behind <= overran * worst_lateness + slack, \
            f'{behind:.3f} s behind, {overran} overruns of at most {worst_lateness} s'


def test_bad_commands_from_a_second_publisher_are_ignored_and_counted(ros_graph):
    """Unstamped, stray and NaN commands never step the simulation: the loop stays exact."""
    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    status = Collector(ros_graph, DiagnosticStatus, '/sim_bridge/status')
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    publisher = ros_graph.node.create_publisher(JointState, 'motor_voltage', STREAM)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: states.last_stamp() > 0.05, 20, 'the loop to run')
    sent = 0
    while states.last_stamp() < 0.6:  # what `ros2 topic pub -r 10 ... {effort: [.nan]}` does
        now = states.messages[-1].header.stamp
        for effort, stamp, source in (([math.nan], None, ''), ([1.0, 2.0], None, ''),
                                      ([math.nan], now, '/stray'), ([3.0], now, '')):
            message = JointState(effort=effort)
            if stamp is not None:
                message.header.stamp = stamp
            message.header.frame_id = source
            publisher.publish(message)
            sent += 1
        ros_graph.spin_for(0.02)
    ros_graph.spin_until(lambda: states.last_stamp() >= 1.0, 30, '1 s of sim time')
    embedded = run(load_scenario(CONFIG / 'pid_step.yaml'), 1.0)
    by_time = {round(t * 1e9): p for t, p in zip(embedded.time, embedded.position)}
    compared = 0
    for message in states.messages:
        key = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        if key in by_time:
            assert np.max(np.abs(np.asarray(message.position) - by_time[key])) <= 1e-12
            compared += 1
    assert compared >= len(embedded.time)  # every tick, each command still one tick late
    ros_graph.spin_until(lambda: status.messages and int(status_fields(
        status.messages[-1])['ignored_commands']) + int(status_fields(
            status.messages[-1])['refused_commands']) >= sent, 5, 'every bad command counted')
    fields = status_fields(status.messages[-1])
    # a stray stamped with the latest measurement's time may hit the pending stamp: both
    # phrasings ('answers the same measurement as' / 'publishes while') are refusals
    assert 'unstamped' in fields['ignored'] and '/stray ' in fields['refused']
    assert fields['command_source'] == '/joint_pid_controller'
    log = ros_graph.log('sim_bridge')
    assert 'refused command: /stray ' in log and '/joint_pid_controller (which owns the ' \
        'drives): two controllers' in log


def test_pause_step_reset_and_estop_services(ros_graph):
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    applied = Collector(ros_graph, JointState, '/sim_bridge/applied_voltage')
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: states.last_stamp() > 0.2, 20, 'running')
    ros_graph.pause(seen_by=states)
    frozen = states.last_stamp()
    ros_graph.spin_for(0.3)
    assert states.last_stamp() == frozen
    assert ros_graph.call(Trigger, '/sim_bridge/step', Trigger.Request()).success
    ros_graph.spin_until(lambda: states.last_stamp() > frozen, 5, 'one step')
    assert states.last_stamp() == pytest.approx(frozen + 0.001, abs=1e-9)
    assert ros_graph.call(Trigger, '/sim_bridge/estop', Trigger.Request()).success
    ros_graph.call(SetBool, '/sim_bridge/pause', SetBool.Request(data=False))
    ros_graph.call(Trigger, '/sim_bridge/step', Trigger.Request())  # refused: not paused
    publisher_kick = states.last_stamp()
    ros_graph.spin_until(lambda: states.last_stamp() > publisher_kick + 0.05, 10, 'running')
    assert all(v == 0.0 for m in applied.messages[-20:] for v in m.effort)
    assert ros_graph.call(Trigger, '/sim_bridge/clear_estop', Trigger.Request()).success
    ros_graph.spin_until(lambda: any(abs(v) > 0 for v in applied.messages[-1].effort) or
                         states.last_stamp() > 5, 10, 'volts again')
    assert ros_graph.call(Trigger, '/sim_bridge/reset', Trigger.Request()).success
    ros_graph.spin_until(lambda: states.last_stamp() < 0.05, 5, 'time back near 0')


def test_player_feeds_the_golden_bag_into_a_live_controller(ros_graph):
    from conftest import DATA
    ros_graph.start('robot_control.nodes.joint_pd_controller', *params('single_link_step.yaml'))
    player = ros_graph.start('robot_control.nodes.player',
                             args=(str(DATA / 'golden_single_link_pd.mcap'), '--params',
                                   str(CONFIG / 'single_link_step.yaml')))
    assert player.wait(120) == 0, ros_graph.log('player')
    assert 'played 500 ticks: /motor_voltage largest difference 0 V' in ros_graph.log('player')


@pytest.mark.parametrize('stop', ['kill -9', 'SIGINT', 'SIGTERM'])
def test_recorder_leaves_a_readable_bag(ros_graph, tmp_path, stop):
    """The bag is written as OUTPUT.partial-PID and renamed once complete: SIGINT and
    SIGTERM leave the complete bag under its name, kill -9 the partial file (never half a
    bag under the name), which bag recover completes."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from robot_control.bag import read_bag, recover_bag
    bag = tmp_path / 'recording.mcap'
    recorder = ros_graph.start('robot_control.nodes.recorder', '-p', f'output:={bag}',
                               '-p', 'chunk_size:=4096', '-p', 'use_sim_time:=true')
    ros_graph.wait_for_node('recorder')
    # lockstep, which runs as fast as the controller answers (2000+ ticks/s here, ahead of a
    # Python recorder): sim_bridge holds its steps for the recorder, recorder_lag behind
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), '-p', 'recorder_lag:=0.05')
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: states.last_stamp() > 1.0, 30, '1 s of sim time')
    ros_graph.stop(recorder, {'kill -9': signal.SIGKILL, 'SIGINT': signal.SIGINT,
                              'SIGTERM': signal.SIGTERM}[stop])
    partial = list(tmp_path.glob('recording.mcap.partial-*'))
    if stop == 'kill -9':
        assert not bag.exists() and len(partial) == 1
        bag = partial[0]
    else:
        assert bag.exists() and not partial
    ours = read_bag(bag)
    assert ours.summary == (stop != 'kill -9') and not ours.corrupt
    recorded = ours.topic('/joint_states')
    stamps = [m.log_time_ns for m in recorded]
    assert stamps == sorted(stamps) and len(stamps) > 500
    assert np.all(np.diff(stamps) == 1_000_000)  # contiguous: nothing lost in the middle
    sent = [s for s in states.messages if s.header.stamp.sec < 1]
    if stop == 'kill -9':
        # at most the chunk being filled (4 KiB: ~20 ticks of 5 topics) and what waited in
        # the recorder's queue: recorder_lag (50 ticks) and one report (10 ticks)
        assert len(recorded) >= len(sent) - (20 + 50 + 10 + 1)
        written, _ = recover_bag(bag, tmp_path / 'recovered.mcap')
        assert written == sum(len(v) for v in ours.messages.values())
        bag = tmp_path / 'recovered.mcap'
    # and the graph does not wait for a recorder that is gone (its 1 s liveliness lease)
    killed_at = states.last_stamp()
    ros_graph.spin_until(lambda: states.last_stamp() > killed_at + 1.0, 20,
                         'the graph to go on without the recorder')
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/joint_states'] == len(recorded)


def test_lockstep_holds_its_steps_for_a_recorder_that_lags(ros_graph):
    """A recorder's progress report holds the graph recorder_lag ahead of it, to the tick;
    a newer report lets it go on; a recorder that leaves is not waited for."""
    from sensor_msgs.msg import TimeReference

    from robot_control.nodes.common import PROGRESS
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), '-p', 'recorder_lag:=0.05')
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    status = Collector(ros_graph, DiagnosticStatus, '/sim_bridge/status')
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: states.last_stamp() > 0.2, 30, 'the loop to run')
    progress = ros_graph.node.create_publisher(TimeReference, '/recorder_progress', PROGRESS)
    recorder = ros_graph.node.get_fully_qualified_name()

    def report(seconds: float) -> None:
        stamp = TimeReference(source=recorder)
        stamp.header.stamp.sec, stamp.header.stamp.nanosec = divmod(round(seconds * 1e9), 10**9)
        progress.publish(stamp)

    def settled() -> float:  # the stamp the graph stopped at (none for 0.5 s of wall time)
        last, deadline = -2.0, time.monotonic() + 20.0
        while states.last_stamp() != last:
            assert time.monotonic() < deadline, f'the graph never stopped (t={last:.3f} s)'
            last = states.last_stamp()
            ros_graph.spin_for(0.5)
        return last
    ros_graph.spin_until(lambda: progress.get_subscription_count() > 0, 10, 'sim_bridge')
    report(0.1)  # far behind: held at once
    held = settled()
    taken = round(held + 0.3, 3)
    report(taken)  # it runs on to the last tick within 0.05 s of what was taken
    assert settled() == pytest.approx(taken + 0.05 + 0.001, abs=1e-9)
    ros_graph.spin_until(lambda: 'the recorder ' + recorder in status_fields(
        status.messages[-1])['waiting_for'] if status.messages else False, 5,
        'the status to name the recorder')
    ros_graph.node.destroy_publisher(progress)  # gone: not waited for
    stopped = states.last_stamp()
    ros_graph.spin_until(lambda: states.last_stamp() > stopped + 0.5, 20, 'the graph to go on')


def test_controller_follows_a_joint_trajectory_on_its_reference_topic(ros_graph):
    from trajectory_msgs.msg import JointTrajectory
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    desired = Collector(ros_graph, JointTrajectory, '/joint_pid_controller/desired', KEEP_ALL)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    publisher = ros_graph.node.create_publisher(JointTrajectory,
                                                '/joint_pid_controller/reference', STREAM)
    ros_graph.spin_until(lambda: publisher.get_subscription_count() > 0 and
                         states.last_stamp() > 0.2, 20, 'the loop to run')
    # paused while the trajectory is handed over, so that its start is still ahead of sim
    # time when the controller takes it (a fast lockstep graph runs 0.3 s of sim in 0.15 s)
    start = ros_graph.pause(seen_by=states) + 0.3
    sec, nanosec = int(start), int(round((start - int(start)) * 1e9))
    publisher.publish(_trajectory(sec, nanosec))
    ros_graph.spin_until(lambda: 'following a trajectory' in
                         ros_graph.log('joint_pid_controller'), 10, 'the trajectory taken')
    ros_graph.resume()
    ros_graph.spin_until(lambda: states.last_stamp() > start + 0.6, 20, 'the trajectory')
    for message in desired.messages:
        t = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
        tau = (t - start) / 0.5
        if 0.0 <= tau <= 1.0:  # cubic with zero end velocities (notes section 4)
            expected = 0.2 + 0.3 * (3 * tau**2 - 2 * tau**3)
            assert message.points[0].positions[0] == pytest.approx(expected, abs=1e-9)
    assert desired.messages[-1].points[0].positions[0] == pytest.approx(0.5)


def _trajectory(sec: int, nanosec: int):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    message = JointTrajectory(joint_names=['joint1'], points=[
        JointTrajectoryPoint(positions=[0.2], time_from_start=Duration(sec=0)),
        JointTrajectoryPoint(positions=[0.5], time_from_start=Duration(nanosec=500_000_000))])
    message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
    return message


def test_pause_is_also_a_parameter(ros_graph):
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: states.last_stamp() > 0.2, 20, 'running')
    assert ros_graph.set_parameter('sim_bridge', 'paused', True).successful
    ros_graph.pause(seen_by=states)  # (already paused: it answers the time it holds at)
    frozen = states.last_stamp()
    ros_graph.spin_for(0.3)
    assert states.last_stamp() == frozen
    assert ros_graph.call(SetBool, '/sim_bridge/pause', SetBool.Request(data=False)).success
    assert ros_graph.get_parameter('sim_bridge', 'paused') is False
    ros_graph.spin_until(lambda: states.last_stamp() > frozen + 0.1, 10, 'running again')


def test_a_pose_target_on_the_task_space_controller(ros_graph):
    from geometry_msgs.msg import PoseStamped
    config = 'two_link_task_circle.yaml'
    overrides = ('-p', 'target.type:=hold')
    ros_graph.start('sim_bridge.node', *params(config))
    state = Collector(ros_graph, JointState, '/inverse_dynamics_controller/state', KEEP_ALL)
    ros_graph.start('robot_control.nodes.inverse_dynamics_controller', *params(config),
                    *overrides)
    publisher = ros_graph.node.create_publisher(PoseStamped,
                                                '/inverse_dynamics_controller/target_pose',
                                                STREAM)
    ros_graph.spin_until(lambda: publisher.get_subscription_count() > 0 and
                         state.last_stamp() > 0.05, 20, 'the controller running')
    target = PoseStamped()
    target.pose.position.x, target.pose.position.z = 0.35, 0.25
    target.pose.orientation.w = 1.0
    publisher.publish(target)  # unstamped: starts now
    ros_graph.spin_until(lambda: 'moving the tool' in ros_graph.log(
        'inverse_dynamics_controller'), 10, 'the move to start')
    start = state.last_stamp()
    ros_graph.spin_until(lambda: state.last_stamp() > start + 2.5, 60, 'the move')
    last = state.messages[-1]
    values = dict(zip(last.name, last.position))
    assert abs(values['tool_position.0'] - 0.35) < 1e-3
    assert abs(values['tool_position.2'] - 0.25) < 1e-3


def test_param_get_equals_what_runs_before_and_after_the_robot_is_known(ros_graph):
    """Nothing is accepted before the robot is known; a refused file set can be mended."""
    node = 'joint_pid_controller'
    ros_graph.start(f'robot_control.nodes.{node}', *params('pid_step.yaml'), '-p', 'k_i:=[50.0]')
    ros_graph.wait_for_node(node)
    result = ros_graph.set_parameter(node, 'k_i', [40.0])
    assert not result.successful and 'robot not known yet' in result.reason
    assert ros_graph.get_parameter(node, 'k_i') == [50.0]
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    ros_graph.spin_until(lambda: 'parameters refused' in ros_graph.log(node), 20,
                         'the file gains to be refused')
    result = ros_graph.set_parameter(node, 'k_i', [40.0])  # still beyond the bound: refused
    assert not result.successful and 'k_i=40 exceeds' in result.reason
    assert ros_graph.get_parameter(node, 'k_i') == [50.0]
    assert ros_graph.set_parameter(node, 'k_i', [0.2]).successful  # valid: it starts
    ros_graph.spin_until(lambda: states.last_stamp() > 0.1, 20, 'the loop to run')
    assert ros_graph.get_parameter(node, 'k_i') == [0.2]
