"""The lockstep and bag contract over real DDS (marker ``ros``): bags recorded from the graph
replay exactly, and faults -- reset, kill -9 of either side, e-stop -- start clean."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from conftest import CONFIG, HAVE_RCLPY
import test_ros_graph as graph
from ros_harness import stamp_of
from test_ros_graph import Collector, params, status_fields

pytestmark = pytest.mark.ros

if HAVE_RCLPY:
    from diagnostic_msgs.msg import DiagnosticStatus
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool, Trigger

def _ns(message) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def _embedded_positions(config: str, seconds: float) -> dict[int, np.ndarray]:
    from robot_control.runner import run
    from robot_control.scenario import load_scenario
    log = run(load_scenario(CONFIG / config), seconds)
    return {round(t * 1e9): p for t, p in zip(log.time, log.position)}


def _assert_fresh_run(messages, config: str, seconds: float) -> None:
    """``messages`` (joint states from a t = 0) are the embedded run's, every tick, to 1e-12."""
    expected = _embedded_positions(config, seconds)
    seen = {}
    for message in messages:
        key = _ns(message)
        if key in expected:
            seen[key] = float(np.max(np.abs(np.asarray(message.position) - expected[key])))
    assert len(seen) == len(expected), f'{len(expected) - len(seen)} ticks missing'
    assert max(seen.values()) <= 1e-12


K_I_DISTURBANCE = 0.1  # config/pid_disturbance.yaml

RECORDED = [('pid_step.yaml', 'joint_pid_controller', 1.0),
            ('two_link_wall.yaml', 'joint_pd_controller', 0.5)]


# what a viewer draws (the README's recipe records them too)
SCENE_TOPICS = ['/tf', '/tf_static', '/robot_description', '/sim_bridge/plant_description',
                '/sim_bridge/environment', '/sim_bridge/wrench_marker']
RECORDERS = ['recorder', pytest.param('ros2 bag record', marks=pytest.mark.rosbag2)]


@pytest.mark.parametrize('recorder', RECORDERS)
@pytest.mark.parametrize('config, controller, seconds', RECORDED)
def test_bags_recorded_from_the_graph_replay_exactly(ros_graph, tmp_path, recorder, config,
                                                     controller, seconds):
    """Our recorder or ``ros2 bag record -s mcap``, started before the graph: the bag replays
    within 1e-9 from t = 0, every tick, nothing duplicated or unpaired; and it opens as a
    scene (the URDF, the frames of every tick, the markers: scene_checks)."""
    from robot_control.replay import replay
    from scene_checks import check_scene_bag
    topics = ['/joint_states', '/motor_voltage', '/wrench', '/sim_bridge/applied_voltage',
              f'/{controller}/desired', f'/{controller}/state', *SCENE_TOPICS]
    if recorder == 'recorder':
        bag = tmp_path / 'recorder.mcap'
        process = ros_graph.start('robot_control.nodes.recorder', '-p', f'output:={bag}',
                                  '-p', 'use_sim_time:=true', '-p',
                                  f'topics:=[{",".join(repr(t) for t in topics)}]')
        ros_graph.wait_for_node('recorder')
    else:  # docs/ros_interface.md's recipe: deep queues, and the graph paused until it listens
        bag = tmp_path / 'rb'  # the directory, as ros2 bag record writes it
        process = ros_graph.record_bag(topics, bag)
    states = Collector(ros_graph, JointState, '/joint_states', graph.KEEP_ALL)
    paused = ('-p', 'paused:=true') if recorder != 'recorder' else ()
    ros_graph.start('sim_bridge.node', *params(config), *paused)
    ros_graph.start(f'robot_control.nodes.{controller}', *params(config))
    if paused:  # it subscribes as discovery finds the topics; sim_bridge waits, paused
        present = [t for t in topics if t not in ('/wrench', '/sim_bridge/wrench_marker')
                   or 'wall' in config]
        ros_graph.spin_until(lambda: ros_graph.log('rosbag').count('Subscribed to topic')
                             >= len(present), 30, 'ros2 bag record to subscribe')
        assert ros_graph.call(SetBool, '/sim_bridge/pause', SetBool.Request(data=False)).success
    ros_graph.spin_until(lambda: states.last_stamp() >= seconds + 0.05, 60,
                         f'{seconds} s of sim time')
    assert ros_graph.stop(process) in (0, -2), ros_graph.log(recorder.split()[0])
    report = replay(bag, CONFIG / config)
    assert report.ok, report.lines()
    assert report.ticks >= round(seconds / 0.001) + 1, report.lines()  # from t = 0, each tick
    assert (report.skipped, report.duplicates, report.unpaired, report.repeats,
            report.missing_topics, report.irregular_steps) == ({}, {}, {}, {}, (), 0), \
        report.lines()
    check_scene_bag(bag, CONFIG / config)


def test_reset_mid_run_equals_a_fresh_run(ros_graph):
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'))
    states = Collector(ros_graph, JointState, '/joint_states', graph.KEEP_ALL)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: states.last_stamp() > 0.25, 20, 'running')
    assert ros_graph.call(Trigger, '/sim_bridge/reset', Trigger.Request()).success
    ros_graph.spin_until(lambda: _second_run_reaches(states, 0.5), 30,
                         '0.5 s after the reset')
    _assert_fresh_run(_runs(states)[-1], 'pid_step.yaml', 0.5)


def _runs(states) -> list[list]:
    """The joint states split into runs: a run ends where the stamp goes back (a reset or a
    restart of sim_bridge). Counting t = 0 messages instead is fragile: a measurement left
    unanswered for REOFFER_AFTER (a slow first answer on a loaded machine) is re-sent."""
    runs: list[list] = []
    previous = None
    for message in states.messages:
        if previous is None or _ns(message) < previous:
            runs.append([])
        runs[-1].append(message)
        previous = _ns(message)
    return runs


def _second_run_reaches(states, seconds: float) -> bool:
    runs = _runs(states)
    return len(runs) >= 2 and _ns(runs[-1][-1]) >= round(seconds * 1e9)


def test_sim_bridge_kill_and_restart_starts_a_clean_run(ros_graph):
    sim = ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), label='sim1')
    states = Collector(ros_graph, JointState, '/joint_states', graph.KEEP_ALL)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: states.last_stamp() > 0.25, 20, 'running')
    ros_graph.stop(sim, signal.SIGKILL)
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), label='sim2')
    ros_graph.spin_until(lambda: _second_run_reaches(states, 0.5), 30,
                         '0.5 s of the restarted simulation')
    _assert_fresh_run(_runs(states)[-1], 'pid_step.yaml', 0.5)


def test_a_killed_owner_is_noticed_within_a_second_and_a_refused_standby_never_takes_over(
        ros_graph):
    """Issue 25, item 1: the standby (refused while the first owned the drives) does not
    take the drives when the owner dies -- lockstep holds the robot -- until it is handed them
    with sim_bridge's active_controller; it then starts from the present state and the
    applied voltage (bumpless: no error and no kick) and the stamps never skip a tick."""
    ros_graph.start('sim_bridge.node', *params('pid_disturbance.yaml'))
    states = Collector(ros_graph, JointState, '/joint_states', graph.KEEP_ALL)
    first = ros_graph.start('robot_control.nodes.joint_pid_controller',
                            *params('pid_disturbance.yaml'), label='first')
    ros_graph.spin_until(lambda: states.last_stamp() > 0.2, 20, 'running')
    # a second controller, another node: refused while the first owns the drives
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_disturbance.yaml'),
                    '-r', '__node:=standby', label='standby')
    ros_graph.spin_until(lambda: 'two controllers' in ros_graph.log('sim_bridge'), 20,
                         'the standby controller to be refused')
    ros_graph.stop(first, signal.SIGKILL)
    killed = time.monotonic()
    # (not "the stamps advance": answers the first sent before it died may still be in flight)
    ros_graph.spin_until(lambda: '/joint_pid_controller released the drives' in
                         ros_graph.log('sim_bridge'), 10, 'the drives to be released')
    assert time.monotonic() - killed < 1.0
    ros_graph.spin_until(lambda: 'on standby' in ros_graph.log('sim_bridge'), 10,
                         'the standby to be refused again')
    held = ros_graph.pause(seen_by=states)  # the time the graph holds at, seen here too
    ros_graph.resume()
    ros_graph.spin_for(1.0)  # nothing to wait for: the point is that nothing happens
    # lockstep holds the robot: no step from a stale intent (compared in ns: 1.511 from the
    # message reads back 1.5110000000000001 from sec + nanosec)
    assert round(states.last_stamp() * 1e9) == round(held * 1e9)
    commands = Collector(ros_graph, JointState, '/motor_voltage', graph.KEEP_ALL)
    applied = Collector(ros_graph, JointState, '/sim_bridge/applied_voltage', graph.KEEP_ALL)
    control = Collector(ros_graph, JointState, '/standby/state', graph.KEEP_ALL)
    assert ros_graph.set_parameter('sim_bridge', 'active_controller', '/standby').successful
    ros_graph.spin_until(lambda: sum(stamp_of(m) > held + 1e-9 for m in commands.messages)
                         >= 200, 20, '200 ticks of the standby commanding')
    taken = [m for m in commands.messages if stamp_of(m) > held + 1e-9]
    assert taken and {m.header.frame_id for m in taken} == {'/standby'}
    # bumpless: the plant holds what it applied for the period of the hand-over (nobody owns
    # the drives to answer it), and the standby's first answer is that voltage, from where
    # the joint is: no error at the first tick it controls, no kick in its volts
    before = [m for m in applied.messages if stamp_of(m) <= held + 1e-9]
    first_applied = next(m for m in applied.messages if stamp_of(m) > held + 1e-9)
    if before:
        assert list(first_applied.effort) == list(before[-1].effort)
    after = [m for m in control.messages if stamp_of(m) > held + 1e-9]
    error = [m.position[list(m.name).index('error.0')] for m in after]
    assert abs(error[0]) < 1e-3
    # from the applied voltage the volts change by millivolts a tick, where a stale intent
    # would have stepped them at once
    volts = [list(m.effort)[0] for m in taken[:200]]
    assert len(volts) == 200 and abs(volts[0] - list(first_applied.effort)[0]) < 1e-12
    assert max(abs(b - a) for a, b in zip(volts, volts[1:])) < 0.05
    # one tick per answer, never a skipped one
    stamps = sorted({_ns(m) for m in states.messages if _ns(m) >= round(held * 1e9)})
    assert np.all(np.diff(stamps) == 1_000_000)


def test_estop_freezes_the_integral_and_clear_gives_no_windup_kick(ros_graph):
    ros_graph.start('sim_bridge.node', *params('pid_disturbance.yaml'))
    state = Collector(ros_graph, JointState, '/joint_pid_controller/state', graph.KEEP_ALL)
    ros_graph.start('robot_control.nodes.joint_pid_controller', *params('pid_disturbance.yaml'))
    # e-stop just after the reference step, while the error is large: windup would be fast
    ros_graph.spin_until(lambda: state.last_stamp() > 0.12, 30, 'the step under way')

    start = ros_graph.call_paused(Trigger, '/sim_bridge/estop', seen_by=state)
    ros_graph.spin_until(lambda: state.last_stamp() > start + 0.3, 20, '0.3 s of e-stop')
    cleared = ros_graph.call_paused(Trigger, '/sim_bridge/clear_estop', seen_by=state)
    ros_graph.spin_until(lambda: state.last_stamp() > cleared + 0.1, 20, 'running again')

    def field(message, name):
        return message.position[list(message.name).index(name)]

    def stamp(message):
        return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
    # the first tick the drive no longer overrides: one of the next two after the clear (an
    # answer to the paused measurement that came before the clear was held at zero volts,
    # and is applied as such; the next answer is the first one applied again)
    ticks = sorted((m for m in state.messages if stamp(m) > start + 0.002), key=stamp)
    resumed = next(m for m in ticks if field(m, 'overridden.0') == 0.0)
    assert cleared < stamp(resumed) <= cleared + 0.0025  # (2 ticks, and float rounding)
    during = [m for m in ticks if stamp(m) < stamp(resumed)]
    assert len(during) >= 250 and all(field(m, 'overridden.0') == 1.0 for m in during)
    integrals = {field(m, 'integral.0') for m in during}
    assert len(integrals) == 1  # frozen: nothing wound up while the drive was held at 0 V
    frozen = integrals.pop()
    # integration resumes with one ordinary increment k_i e dt, not a wound-up jump
    increment = K_I_DISTURBANCE * field(resumed, 'error.0') * 0.001
    assert field(resumed, 'integral.0') - frozen == pytest.approx(increment, rel=1e-9, abs=1e-15)


def test_status_says_what_lockstep_waits_for(ros_graph):
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), '-p', 'watchdog_timeout:=0.2')
    status = Collector(ros_graph, DiagnosticStatus, '/sim_bridge/status')
    ros_graph.spin_until(lambda: status.messages and float(status_fields(
        status.messages[-1])['waiting_s']) > 0.2, 10, 'a status that waits')
    fields = status_fields(status.messages[-1])
    assert fields['waiting_for'].startswith('a controller')
    assert status.messages[-1].level == DiagnosticStatus.WARN
    controller = ros_graph.start('robot_control.nodes.joint_pid_controller',
                                 *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: status_fields(status.messages[-1])['command_source'] ==
                         '/joint_pid_controller', 20, 'the controller to answer')
    # running: between two ticks the wait for the answer is short, and not a warning
    assert float(status_fields(status.messages[-1])['waiting_s']) < 0.2
    assert status.messages[-1].level == DiagnosticStatus.OK
    ros_graph.stop(controller, signal.SIGKILL)
    ros_graph.spin_until(lambda: status_fields(status.messages[-1])['waiting_for'].startswith(
        'the answer to t=') and float(status_fields(status.messages[-1])['waiting_s']) > 0.2,
        10, 'the status to report the wait')
    assert status_fields(status.messages[-1])['command_source'] == ''  # the dead one released
