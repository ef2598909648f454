"""robot-control plot: step metrics against analytic responses, plots of the embedded runner's,
the recorder node's and rosbag2's bags, and the predicted closed-loop step response."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import optimize, signal

from robot_control import analysis
from robot_control import messages as msgs
from robot_control.bag import RawBagWriter, read_bag
from robot_control.cli import main
from robot_control.controllers import CONTROLLERS
from robot_control.metrics import closed_loop_step, find_step, step_metrics
from robot_control.plotting import StepResponse, plot_bag, predict_step
from robot_control.replay import robot_description
from robot_control.runner import run, run_parameters
from robot_control.scenario import load_scenario

from conftest import CONFIG

PID_STEP = CONFIG / 'pid_step.yaml'
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def second_order(t, zeta, omega_n):
    """Unit step response of omega_n^2 / (s^2 + 2 zeta omega_n s + omega_n^2), zeta < 1."""
    root = math.sqrt(1.0 - zeta ** 2)
    return 1.0 - np.exp(-zeta * omega_n * t) / root * np.sin(omega_n * root * t
                                                               + math.acos(zeta))


# -- metrics against analytic responses ------------------------------------------------------

def test_first_order_rise_time_is_ln9_over_a_and_settling_ln50_over_a():
    a = 5.0
    t = np.linspace(0.0, 3.0, 30001)
    m = step_metrics(t, 1.0 - np.exp(-a * t), 1.0, start_value=0.0)
    assert m.rise_time == pytest.approx(math.log(9.0) / a, rel=1e-6)
    assert m.settling_time == pytest.approx(math.log(50.0) / a, rel=1e-6)
    assert m.overshoot == 0.0 and m.settled
    assert m.steady_state_error == pytest.approx(math.exp(-a * 3.0), rel=1e-9)


@pytest.mark.parametrize('zeta', [0.3, 0.5, 0.7])
def test_second_order_overshoot_peak_rise_and_settling(zeta):
    omega_n = 10.0
    t = np.linspace(0.0, 3.0, 60001)
    m = step_metrics(t, second_order(t, zeta, omega_n), 1.0, start_value=0.0)
    root = math.sqrt(1.0 - zeta ** 2)
    assert m.overshoot == pytest.approx(100.0 * math.exp(-math.pi * zeta / root), abs=1e-6)
    assert m.peak_time == pytest.approx(math.pi / (omega_n * root), abs=t[1])
    if zeta == 0.5:
        assert m.overshoot == pytest.approx(16.3, abs=0.05)

    def crossing(level, lo, hi):
        return optimize.brentq(lambda s: second_order(s, zeta, omega_n) - level, lo, hi)
    peak = math.pi / (omega_n * root)
    assert m.rise_time == pytest.approx(crossing(0.9, 0.0, peak) - crossing(0.1, 0.0, peak),
                                        abs=1e-6)
    # settling: the last entry into the 2 % band, below the envelope's bound, near 4/(zeta w)
    assert abs(second_order(m.settling_time, zeta, omega_n) - 1.0) == pytest.approx(0.02,
                                                                                   abs=1e-6)
    later = t > m.settling_time
    assert np.all(np.abs(second_order(t[later], zeta, omega_n) - 1.0) <= 0.02 + 1e-12)
    envelope = math.log(1.0 / (0.02 * root)) / (zeta * omega_n)
    assert envelope - math.pi / (omega_n * root) < m.settling_time <= envelope
    assert m.settling_time == pytest.approx(4.0 / (zeta * omega_n), rel=0.2)


def test_a_step_down_from_an_offset_measures_the_same():
    t = np.linspace(0.0, 2.0, 20001)
    y = second_order(t, 0.4, 12.0)
    up = step_metrics(t, y, 1.0, start_value=0.0)
    down = step_metrics(t + 5.0, 2.0 - 0.5 * y, 1.5, start_value=2.0)
    assert down.rise_time == pytest.approx(up.rise_time, rel=1e-9)
    assert down.overshoot == pytest.approx(up.overshoot, rel=1e-9)
    assert down.settling_time == pytest.approx(up.settling_time, rel=1e-9)
    assert down.peak_time == pytest.approx(up.peak_time, rel=1e-9)  # from times[0]
    assert down.peak_value == pytest.approx(2.0 - 0.5 * (1.0 + up.overshoot / 100.0))
    assert down.steady_state_error == pytest.approx(-0.5 * up.steady_state_error)


def test_unfinished_and_invalid_records():
    t = np.linspace(0.0, 0.1, 101)  # 10-90 % takes 0.12 s
    short = step_metrics(t, second_order(t, 0.2, 10.0), 1.0, 0.0)
    assert short.rise_time is None and short.settling_time is None and not short.settled
    assert short.duration == pytest.approx(0.1)
    for args in (([0.0, 1.0], [0.0, 1.0], 0.0),  # no step
                 ([0.0, 1.0, 2.0], [0.0, 1.0], 1.0), ([0.0], [0.0], 1.0),
                 ([0.0, 0.0, 1.0], [0.0, 0.5, 1.0], 1.0), ([0.0, 1.0], [0.0, np.nan], 1.0)):
        with pytest.raises(ValueError):
            step_metrics(*args)
    with pytest.raises(ValueError):
        step_metrics([0.0, 1.0], [0.0, 1.0], 1.0, band=0.0)


def test_find_step_and_closed_loop_step():
    assert find_step([0.0, 0.0, 0.2, 0.2, 0.2]) == (2, 0.2)
    assert find_step([0.3, 0.3, 0.3]) is None
    assert find_step([0.0, 0.1, 0.2, 0.3]) is None  # a ramp
    assert find_step([0.0, 0.2, 0.2, 0.4]) is None  # two steps
    t = np.linspace(0.0, 2.0, 2001)
    assert np.allclose(closed_loop_step([100.0], [1.0, 10.0, 100.0], t),
                       second_order(t, 0.5, 10.0), atol=1e-9)


# -- bags ------------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def pid_step():
    return load_scenario(PID_STEP)


@pytest.fixture(scope='module')
def runner_bag(tmp_path_factory, pid_step):
    path = tmp_path_factory.mktemp('plot') / 'pid_step.mcap'
    log = run(pid_step, 0.5, record=path)
    return path, log


def log_step_metrics(log):
    """The step metrics of the run's own log (time, position, desired), no bag involved."""
    time = np.asarray(log.time)
    q = np.asarray(log.position)[:, 0]
    index, target = find_step(np.asarray(log.desired)[:, 0])
    return step_metrics(time[index:] - time[index], q[index:], target, q[index])


def row(out, name):
    return next(line for line in out.splitlines() if line.startswith(f'  {name}'))


def test_plot_of_a_runner_bag_prints_the_metrics_of_the_runs_log(runner_bag, tmp_path,
                                                                   capsys):
    bag, log = runner_bag
    expected = log_step_metrics(log)
    png = tmp_path / 'pid_step.png'
    assert main(['plot', str(bag), '--output', str(png)]) == 0
    out = capsys.readouterr().out
    assert png.read_bytes().startswith(PNG_MAGIC) and png.stat().st_size > 10_000
    assert f'plot: {png.resolve()}' in out
    assert 'joint1: step 0 -> 0.2 rad at t = 0.1 s' in out
    assert f'{expected.rise_time:.4g} s' in row(out, 'rise time (10-90 %)')
    assert f'{expected.overshoot:.4g} %' in row(out, 'overshoot')
    assert f'> {expected.duration:.4g} s (not settled)' in row(out, 'settling time (2 %)')
    assert f'{expected.steady_state_error:+.4g} rad' in row(out, 'steady-state error')
    assert 'predicted' not in out


def test_scenario_overlay_predicts_what_the_analysis_computes(runner_bag, pid_step, tmp_path):
    bag, log = runner_bag
    png = tmp_path / 'overlay.png'
    result = plot_bag(bag, png, PID_STEP, joint='joint1')
    assert png.read_bytes().startswith(PNG_MAGIC)
    out = '\n'.join(result.lines())  # what robot-control plot --scenario prints
    # measured: from the bag's stamps, the very numbers of the run's own log
    expected = log_step_metrics(log)
    measured = result.steps['joint1'].metrics
    for name in ('rise_time', 'overshoot', 'peak_value', 'peak_time', 'steady_state_error',
                 'duration'):
        assert getattr(measured, name) == pytest.approx(getattr(expected, name), abs=1e-9)
    assert measured.settling_time is None and expected.settling_time is None
    # predicted: the closed loop the way tuning.py builds it (nominal model, eq 28, roots)
    robot = robot_description(pid_step)
    controller = CONTROLLERS[pid_step.controller_name](robot, pid_step.controller)
    values = dict(controller.values)
    model = controller.nominal_models(values)[0]
    k_p, k_d, k_i = values['k_p'][0], values['k_d'][0], values['k_i'][0]
    char = analysis.pid_char(model.inertia, model.damping, k_p, k_d, k_i)
    poles = analysis.closed_loop_poles(char)
    pair = poles[np.argmax(np.abs(poles.imag))]
    omega_n, zeta = analysis.second_order_from_poles([pair, pair.conjugate()])
    t = np.linspace(0.0, 4.0, 40001)
    _, response = signal.step(signal.lti([k_p, k_i], char), T=t)
    theory = step_metrics(t, 0.2 * response, 0.2, 0.0)
    assert theory.overshoot > 50.0 and theory.settled  # lightly damped: zeta = 0.115
    predicted = result.predictions['joint1']
    assert np.allclose(np.sort_complex(predicted.poles), np.sort_complex(poles))
    assert (predicted.omega_n, predicted.zeta) == (pytest.approx(omega_n), pytest.approx(zeta))
    assert predicted.metrics.overshoot == pytest.approx(theory.overshoot, abs=1e-3)
    assert predicted.metrics.rise_time == pytest.approx(theory.rise_time, rel=1e-3)
    assert predicted.metrics.settling_time == pytest.approx(theory.settling_time, rel=1e-3)
    assert predicted.metrics.steady_state_error == 0.0  # k_i > 0: type 1
    assert f'{theory.overshoot:.4g} %' in row(out, 'overshoot')
    assert f'{theory.rise_time:.4g} s' in row(out, 'rise time')
    assert f'omega_n={omega_n:.4g} rad/s, zeta={zeta:.3g}' in out
    # side by side: the sampled loop, which saturates, overshoots a little more
    line = row(out, 'overshoot')
    assert line.index(f'{measured.overshoot:.4g} %') < line.index(f'{theory.overshoot:.4g} %')
    assert 0.0 < measured.overshoot - theory.overshoot < 10.0
    assert measured.rise_time == pytest.approx(theory.rise_time, rel=0.1)
    assert 'the command saturated for' in out


def test_a_designed_pd_predicts_the_second_order_formulas(pid_step):
    # design.omega_n / zeta on the same joint, k_i = 0: eq 25 is exactly second order
    pd = run_parameters(pid_step, controller={'k_i': [0.0], 'design.omega_n': [30.0],
                                              'design.zeta': [0.5]})
    step = StepResponse('joint1', 0.1, 0.0, 0.2, 0.0,
                        step_metrics([0.0, 0.1], [0.0, 0.2], 0.2, 0.0))
    predicted = predict_step(pd, step, window=0.4)
    assert predicted.omega_n == pytest.approx(30.0) and predicted.zeta == pytest.approx(0.5)
    zeta, omega_n = 0.5, 30.0
    root = math.sqrt(1 - zeta ** 2)
    assert predicted.metrics.overshoot == pytest.approx(100 * math.exp(-math.pi * zeta / root),
                                                        abs=1e-3)
    assert predicted.metrics.peak_time == pytest.approx(math.pi / (omega_n * root), rel=1e-3)
    assert predicted.metrics.settling_time == pytest.approx(4.0 / (zeta * omega_n), rel=0.2)
    assert 'PD k_p=' in predicted.law


def test_a_bag_written_as_the_recorder_node_writes_plots_the_same(runner_bag, tmp_path):
    """RawBagWriter (zstd, raw CDR, log time = stamp), the topics in another order, and one
    measurement offered twice (sim_bridge re-offers an unanswered one)."""
    bag, log = runner_bag
    contents = read_bag(bag)
    recorded = tmp_path / 'recorder.mcap'
    with RawBagWriter(recorded) as writer:
        for topic in reversed(sorted(contents.messages)):
            writer.add_topic(topic, contents.messages[topic][0].msgtype)
        for topic in reversed(sorted(contents.messages)):
            for message in contents.messages[topic]:
                writer.write_raw(topic, message.data, message.stamp_ns)
        again = contents.topic(msgs.TOPIC_JOINT_STATES)[150]
        writer.write_raw(again.topic, again.data, again.stamp_ns)
    result = plot_bag(recorded, tmp_path / 'recorder.png')
    measured, expected = result.steps['joint1'].metrics, log_step_metrics(log)
    for name in ('rise_time', 'overshoot', 'peak_value', 'peak_time', 'steady_state_error'):
        assert getattr(measured, name) == pytest.approx(getattr(expected, name), abs=1e-9)
    assert '/joint_states: 1 duplicate stamps' in result.lines()


def test_bad_arguments_exit_2(runner_bag, tmp_path, capsys):
    bag, _ = runner_bag
    assert main(['plot', str(bag), '--joint', 'elbow', '--output',
                 str(tmp_path / 'x.png')]) == 2
    assert 'not in the bag (joints: joint1)' in capsys.readouterr().err
    assert main(['plot', str(bag), '--output', str(tmp_path / 'x.mcap')]) == 2
    assert main(['plot', str(tmp_path / 'absent.mcap')]) == 2
    assert 'no such bag' in capsys.readouterr().err


@pytest.mark.ros
@pytest.mark.rosbag2
def test_a_ros2_bag_record_directory_plots_like_the_embedded_run(ros_graph, tmp_path):
    """pid_step on the ROS graph, recorded by ``ros2 bag record -s mcap`` (the recipe of
    docs/ros_interface.md: deep queues, the graph paused until rosbag2 subscribed), 0.3 s of
    sim time."""
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool

    from test_ros_graph import Collector, KEEP_ALL, params
    controller = 'joint_pid_controller'
    topics = ['/joint_states', '/motor_voltage', '/sim_bridge/applied_voltage',
              f'/{controller}/desired', f'/{controller}/state']
    bag = tmp_path / 'rb'
    process = ros_graph.record_bag(topics, bag)
    states = Collector(ros_graph, JointState, '/joint_states', KEEP_ALL)
    ros_graph.start('sim_bridge.node', *params('pid_step.yaml'), '-p', 'paused:=true')
    ros_graph.start(f'robot_control.nodes.{controller}', *params('pid_step.yaml'))
    ros_graph.spin_until(lambda: ros_graph.log('rosbag').count('Subscribed to topic')
                         >= len(topics), 30, 'ros2 bag record to subscribe')
    assert ros_graph.call(SetBool, '/sim_bridge/pause', SetBool.Request(data=False)).success
    ros_graph.spin_until(lambda: states.last_stamp() >= 0.3, 60, '0.3 s of sim time')
    assert ros_graph.stop(process) in (0, -2), ros_graph.log('rosbag')
    # rosbag2 logs the receive time (wall clock); the plot goes by the header stamps
    first = next(iter(read_bag(bag).topic(msgs.TOPIC_JOINT_STATES)))
    assert first.log_time_ns > 10 ** 18 and first.stamp_ns == 0
    result = plot_bag(bag, tmp_path / 'rb.png', load_scenario(PID_STEP))
    assert (tmp_path / 'rb.png').read_bytes().startswith(PNG_MAGIC)
    measured = result.steps['joint1'].metrics
    positions = result.series.positions
    assert positions is not None and positions.time[0] == 0.0
    expected = log_step_metrics(run(load_scenario(PID_STEP), positions.time[-1] + 0.001))
    for name in ('rise_time', 'overshoot', 'peak_value', 'peak_time', 'steady_state_error'):
        assert getattr(measured, name) == pytest.approx(getattr(expected, name), abs=1e-9)
    assert 'joint1' in result.predictions
