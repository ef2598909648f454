"""Issue 26, items 2 and 5 (the rest): no silently wrong answer from plot, run and the
recorder, and the task target where a user looks for it. Each case of the campaign is named
in its test:

- plot_corrupt_chunk: step metrics are not computed across a corrupt chunk;
- plot_scenario_other_controller / plot_scenario_other_robot: refused in one line;
- run_recorder_section: recorder.output is honoured, bad chunk sizes refused (run and analyze),
  --record wins, the planner section checked by run and analyze;
- run_disk_too_small: the bag's size is estimated before the run and refused beyond the disk;
- run_unreachable_target: a WARN while the task error stays large;
- impedance_desired: ~/desired is the task target the law uses;
- plot_tracking_error: the tracking and force errors get panels of their own.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from robot_control.cli import main
from robot_control.runner import run
from robot_control.scenario import load_scenario

from conftest import CONFIG, cli_error

PID_STEP = CONFIG / 'pid_step.yaml'


def scenario_file(tmp_path, source, name='scenario.yaml', **sections):
    """``source`` (a config) with ``sections`` (node -> ros__parameters to merge) changed."""
    document = yaml.safe_load(source.read_text())
    for node, values in sections.items():
        if values is None:
            document.pop(node, None)
            continue
        body = document.setdefault(node, {'ros__parameters': {}})['ros__parameters']
        body.update(values)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.fixture(scope='module')
def pid_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'pid_step.mcap'
    run(load_scenario(PID_STEP), 0.4, record=path)
    return path


# -- plot --scenario of another run --------------------------------------------------------

def test_plot_scenario_other_controller_is_refused(pid_bag, tmp_path, capsys):
    line = cli_error(capsys, ['plot', str(pid_bag), '--scenario',
                              str(CONFIG / 'single_link_step.yaml'), '--output',
                              str(tmp_path / 'x.png')])
    assert 'runs joint_pd_controller; the bag was recorded with joint_pid_controller' in line
    assert not (tmp_path / 'x.png').exists()


def test_plot_scenario_other_robot_is_refused(pid_bag, tmp_path, capsys):
    other = scenario_file(tmp_path, PID_STEP, sim_bridge={'robot': 'two_link_arm'},
                          joint_pid_controller={'k_p': [0.003, 0.003], 'k_d': [0.0, 0.0],
                                                'k_i': [0.2, 0.2]})
    line = cli_error(capsys, ['plot', str(pid_bag), '--scenario', str(other), '--output',
                              str(tmp_path / 'x.png')])
    assert "runs robot 'two_link_arm' (joints joint1, joint2)" in line
    assert 'joint states are of joint1: another robot' in line


# -- run and the recorder / planner sections -------------------------------------------------

def test_run_recorder_section_output_is_honoured(tmp_path, monkeypatch, capsys):
    bag = tmp_path / 'from_the_file.mcap'
    config = scenario_file(tmp_path, PID_STEP, recorder={'output': str(bag)})
    assert main(['run', str(config), '--duration', '0.05']) == 0
    assert f'bag:  {bag.resolve()}' in capsys.readouterr().out
    from robot_control.bag import bag_topics
    assert bag_topics(bag)['/joint_states'] == 50
    # --record on the command line wins: the file's output is not touched
    bag.unlink()
    given = tmp_path / 'given.mcap'
    assert main(['run', str(config), '--duration', '0.05', '--record', str(given)]) == 0
    assert given.exists() and not bag.exists()
    # the section's default output, relative to where the run starts (as the node's)
    monkeypatch.chdir(tmp_path)
    default = scenario_file(tmp_path, PID_STEP, 'default.yaml', recorder={'topics':
                                                                         ['/joint_states']})
    assert main(['run', str(default), '--duration', '0.05']) == 0
    assert (tmp_path / 'out' / 'recording.mcap').exists()


def test_run_recorder_section_output_never_the_config(tmp_path, capsys):
    config = tmp_path / 'scenario.yaml'
    scenario_file(tmp_path, PID_STEP, recorder={'output': str(config)})
    text = config.read_text()
    line = cli_error(capsys, ['run', str(config), '--duration', '0.05'])
    assert 'is the parameter file; an input is never overwritten' in line
    assert config.read_text() == text


@pytest.mark.parametrize('command', ['run', 'analyze'])
@pytest.mark.parametrize('section, values, expected', [
    ('recorder', {'chunk_size': 10}, 'chunk_size'),
    ('recorder', {'chunk_size': 1 << 30}, 'chunk_size'),
    ('recorder', {'chunk': 4096}, "recorder: unknown parameter 'chunk'"),
    ('planner', {'planner': 'astar'}, 'planner'),
    ('planner', {'goal': [0.1, 0.2, 0.3]}, 'goal'),
    ('planner', {'clearence': 0.1}, "planner: unknown parameter 'clearence'"),
])
def test_run_recorder_section_and_planner_section_are_checked(tmp_path, capsys, command,
                                                                section, values, expected):
    config = scenario_file(tmp_path, PID_STEP, **{section: values})
    line = cli_error(capsys, [command, str(config)] + (['--duration', '0.05']
                                                        if command == 'run' else []))
    assert str(config) in line and expected in line
    assert not (tmp_path / 'out').exists()


# -- plot across a corrupt chunk -------------------------------------------------------------

def corrupted(bag, chunk_number, tmp_path):
    """A copy of ``bag`` with 50 bytes zeroed inside its ``chunk_number``-th chunk of ticks
    (the latched messages -- the descriptions, the static frames -- have a chunk of their own
    at the first tick's time, before them); that chunk's index entry (its time span)."""
    from mcap.reader import make_reader
    with open(bag, 'rb') as stream:
        chunk = [c for c in make_reader(stream).get_summary().chunk_indexes
                 if c.message_end_time > c.message_start_time][chunk_number]
    data = bytearray(bag.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 50] = bytes(50)
    bad = tmp_path / f'bad{chunk_number}.mcap'
    bad.write_bytes(bytes(data))
    return bad, chunk


@pytest.fixture(scope='module')
def step_run(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'pid_step_1s.mcap'
    log = run(load_scenario(PID_STEP), 1.0, record=path)  # four chunks of 0.25 s
    return path, log


def test_plot_corrupt_chunk_after_the_step_measures_the_intact_span_and_says_so(
        step_run, tmp_path, capsys):
    from robot_control.metrics import step_metrics
    bag, log = step_run
    bad, chunk = corrupted(bag, 2, tmp_path)
    assert main(['plot', str(bad), '--output', str(tmp_path / 'bad.png')]) == 0
    captured = capsys.readouterr()
    warnings = captured.err.strip().splitlines()
    lost = chunk.message_start_time * 1e-9
    assert len(warnings) == 1 and warnings[0].startswith(
        'robot-control: warning: joint1: step metrics on the intact span t = 0.1 .. ')
    assert f'a corrupt chunk dropped t = {lost:.6g} .. ' in warnings[0]
    # the metrics of the run's own log up to the chunk, not across the gap
    time, q = np.asarray(log.time), np.asarray(log.position)[:, 0]
    keep = (time >= 0.1 - 1e-12) & (time < lost)
    start = q[np.nonzero(time <= 0.1 + 1e-12)[0][-1]]
    expected = step_metrics(time[keep] - 0.1, q[keep], 0.2, start)
    whole = step_metrics(time[time >= 0.1 - 1e-12] - 0.1, q[time >= 0.1 - 1e-12], 0.2, start)
    assert expected.steady_state_error != pytest.approx(whole.steady_state_error, abs=1e-4)
    assert f'{expected.steady_state_error:+.4g} rad' in captured.out
    assert f'{expected.overshoot:.4g} %' in captured.out


def test_plot_corrupt_chunk_holding_the_step_gives_no_metrics(step_run, tmp_path, capsys):
    bag, _ = step_run
    bad, _ = corrupted(bag, 0, tmp_path)  # t = 0 .. 0.25 s: the step at 0.1 s is lost
    assert main(['plot', str(bad), '--output', str(tmp_path / 'bad.png')]) == 0
    captured = capsys.readouterr()
    assert captured.err.startswith('robot-control: warning: joint1: no step metrics: a '
                                   'corrupt chunk dropped t = 0 .. ')
    assert 'rise time' not in captured.out


# -- the bag's size, estimated before the run -------------------------------------------------

def test_run_disk_too_small_for_the_bag_is_refused_before_the_run(tmp_path, capsys,
                                                                 monkeypatch):
    import shutil
    from collections import namedtuple
    usage = namedtuple('usage', 'total used free')
    monkeypatch.setattr(shutil, 'disk_usage', lambda path: usage(200e9, 100e9, 100e9))
    import robot_control.runner
    probe = robot_control.runner.run

    def run_no_longer_than_a_probe(scenario, duration, *args, **kwargs):
        assert duration <= 10.0, f'a run of {duration:g} s started'  # (not the 1e7 s one)
        return probe(scenario, duration, *args, **kwargs)
    monkeypatch.setattr(robot_control.runner, 'run', run_no_longer_than_a_probe)
    bag = tmp_path / 'out.mcap'
    line = cli_error(capsys, ['run', str(PID_STEP), '--duration', '1e7', '--record', str(bag)])
    # 1e10 ticks of about 200 B each (measured on this scenario's bag: 211 B)
    size, unit = line.split('the bag would take about ')[1].split()[:2]
    assert unit == 'TB' and 1.5 < float(size) < 3.0, line
    assert '(10000000000 ticks x ' in line and f'{tmp_path} has 100 GB free' in line
    assert not list(tmp_path.iterdir())  # nothing written, not even a partial bag


def test_run_large_bag_estimate_is_printed_and_close_to_the_bag_written(tmp_path, capsys,
                                                                        monkeypatch):
    from robot_control import cli
    monkeypatch.setattr(cli, 'LARGE_BAG', 0)  # (every probed bag is "large")
    bag = tmp_path / 'out.mcap'
    assert main(['run', str(PID_STEP), '--duration', '4.5', '--record', str(bag)]) == 0
    out = capsys.readouterr().out
    estimate = next(line for line in out.splitlines() if line.startswith('bag: about '))
    size, unit = estimate.split()[2:4]
    assert '4500 ticks x ' in estimate
    scale = {'kB': 1e3, 'MB': 1e6}[unit]
    assert float(size) * scale == pytest.approx(bag.stat().st_size, rel=0.15)
    # a short run is not probed: nothing announced
    assert main(['run', str(PID_STEP), '--duration', '0.5', '--record', str(bag)]) == 0
    assert 'bag: about' not in capsys.readouterr().out


# -- a target not reached: warned about during the run ------------------------------------------

def test_run_unreachable_target_detector_warns_once_on_a_stall_never_on_progress():
    from robot_control.reach import StalledError
    times = np.arange(0.0, 3.0, 0.001)

    def first_warning(errors):
        stalled = StalledError('test', 0.05, 'mrad', 1e3, window=0.5)
        lines = [(t, stalled.update(t, e)) for t, e in zip(times, errors)]
        said = [(t, line) for t, line in lines if line]
        return said, stalled
    said, stalled = first_warning(np.full(times.size, 0.2))  # stuck: two windows, then once
    assert len(said) == 1 and said[0][0] == pytest.approx(1.0, abs=2e-3)
    assert 'stayed above 50 mrad for 1 s' in said[0][1] and 'now 200 mrad' in said[0][1]
    assert stalled.warning == said[0][1]
    # stuck but oscillating (a circle beyond the workspace): still a stall
    said, _ = first_warning(0.2 + 0.1 * np.sin(2 * np.pi * 3 * times))
    assert len(said) == 1
    # converging slowly, above the threshold all along (a 1.5 s time constant): no warning
    said, _ = first_warning(0.2 + 0.8 * np.exp(-times / 1.5))
    assert said == []
    # a stall, the error back below the threshold (warning cleared), then a second stall
    errors = np.where((times > 1.2) & (times < 1.3), 0.0, 0.2)
    said, stalled = first_warning(errors)
    assert [round(t, 1) for t, _ in said] == [1.0, 2.3] and stalled.warning
    # a threshold off by 2: 0.09 stuck is no stall at 0.1 (it is at 0.05)
    stalled = StalledError('test', 0.1, 'mrad', 1e3, window=0.5)
    assert not any(stalled.update(t, 0.09) for t in times)


def test_run_unreachable_target_off_the_arms_plane_warns_on_stderr(tmp_path, capsys):
    # the two-link arm moves in x-z: a pose 0.1 m off that plane is inside its reach sphere
    # (the check before the run passes it) and no configuration gets the tool there
    config = scenario_file(tmp_path, CONFIG / 'two_link_task_circle.yaml',
                           inverse_dynamics_controller={'target': {
                               'type': 'pose', 'position': [0.3, 0.1, 0.3], 'duration': 0.5,
                               'start_time': 0.0}})
    assert main(['run', str(config), '--duration', '2']) == 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        'robot-control: warning: the tool position error has stayed above 10 mm for '), \
        captured.err
    assert 'the target may be out of reach' in lines[0]
    assert 'now 100 mm' in lines[0]  # the y offset the plane cannot take


def test_run_unreachable_target_a_wall_in_the_way_warns_and_reachable_runs_do_not(capsys):
    log = run(load_scenario(CONFIG / 'two_link_wall.yaml'), 1.5)  # a joint PD into the wall
    assert len(log.warnings) == 1 and 'joint tracking error has stayed above 50 mrad' \
        in log.warnings[0]
    for name in ('two_link_task_circle.yaml', 'two_link_payload_robust.yaml',
                 'two_link_passivity.yaml', 'pid_windup.yaml'):
        assert run(load_scenario(CONFIG / name), 2.0).warnings == [], name
    # a wall in the way of the impedance law is its force, not a failure: not watched
    assert run(load_scenario(CONFIG / 'two_link_wall_impedance.yaml'), 1.5).warnings == []


@pytest.mark.ros
def test_run_unreachable_target_node_warns_in_its_log_and_on_diagnostics(ros_graph):
    """The controller node's reach monitor is the runner's (robot_control.reach): the joint
    PD into the wall of two_link_wall says so once in its log and WARN on /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import JointState

    from ros_harness import Collector, diagnostic, params, stamp_of
    states = Collector(ros_graph, JointState, '/joint_states')
    diagnostics = Collector(ros_graph, DiagnosticArray, '/diagnostics')
    ros_graph.start('sim_bridge.node', *params('two_link_wall.yaml'))
    ros_graph.start('robot_control.nodes.joint_pd_controller', *params('two_link_wall.yaml'),
                    label='controller')
    ros_graph.spin_until(lambda: states.messages and stamp_of(states.messages[-1]) > 1.2, 60,
                         '1.2 s of sim time')
    entry = ros_graph.spin_until(lambda: (lambda e: e if e is not None and e.level ==
                                          DiagnosticStatus.WARN else None)(
        diagnostic(diagnostics, '/joint_pd_controller')), 5, 'WARN on /diagnostics')
    assert entry.message.startswith('the joint tracking error has stayed above 50 mrad')
    log = ros_graph.log('controller')
    assert log.count('the target may be out of reach') == 1, log


# -- ~/desired: the target the law follows -----------------------------------------------------

@pytest.mark.parametrize('config, controller, effort', [
    ('two_link_wall_impedance.yaml', 'impedance_controller', True),
    ('two_link_task_circle.yaml', 'inverse_dynamics_controller', False),
])
def test_impedance_desired_is_the_task_target_the_law_uses(tmp_path, config, controller,
                                                           effort):
    from robot_control.bag import read_bag
    from robot_control.replay import replay
    bag = tmp_path / 'run.mcap'
    run(load_scenario(CONFIG / config), 0.6, record=bag)
    contents = read_bag(bag)
    desired = contents.topic(f'/{controller}/desired')
    states = contents.topic(f'/{controller}/state')
    assert len(desired) == len(states) == 600
    for point, state in zip(desired, states):
        message = point.message
        assert tuple(message.joint_names) == ('x', 'y', 'z')
        assert message.header.frame_id == 'world'
        values = dict(zip(state.message.name, state.message.position))
        target = [values[f'desired_position.{i}'] for i in range(3)]
        assert list(message.points[0].positions) == target  # what the law used, exactly
        if effort:  # F_d: zero in the impedance mode (no force axis)
            assert list(message.points[0].effort) == [values[f'desired_wrench.{i}']
                                                      for i in range(3)]
    # the target moves as the scenario says (the joint step it published before did not)
    x = np.array([m.message.points[0].positions for m in desired])
    xd = np.array([m.message.points[0].velocities for m in desired])
    assert np.allclose(np.diff(x, axis=0) / 0.001, 0.5 * (xd[1:] + xd[:-1]), atol=2e-3)
    if controller == 'inverse_dynamics_controller':  # on the 0.1 m circle through the start
        radius = np.hypot(x[:, 0] - (x[0, 0] - 0.1), x[:, 2] - x[0, 2])
        assert np.allclose(radius, 0.1, atol=1e-12) and np.allclose(x[:, 1], x[0, 1])
        assert np.ptp(x[:, 2]) > 0.01  # (and it moved along it)
    report = replay(bag, CONFIG / config, tolerance=1e-12)  # (the law computes it itself)
    assert report.ok and report.ticks == 600, report.lines()


def test_impedance_desired_of_a_task_law_into_a_joint_law_is_refused(tmp_path):
    from robot_control.errors import BagError
    from robot_control.replay import replay
    bag = tmp_path / 'task.mcap'
    run(load_scenario(CONFIG / 'two_link_task_circle.yaml'), 0.05, record=bag)
    joint = scenario_file(tmp_path, CONFIG / 'two_link_task_circle.yaml',
                          inverse_dynamics_controller={'space': 'joint', 'target': {}})
    with pytest.raises(BagError, match='a task-space target .x, y, z.; '
                       'inverse_dynamics_controller here follows joints'):
        replay(bag, joint)


# -- the plot of a tracking run: the error on its own panel -------------------------------------

@pytest.fixture
def figures(monkeypatch):
    """The figures robot_control.plotting writes, kept open for the test to read."""
    from robot_control import plotting
    kept = []
    write = plotting.write_figure

    def keep(figure, path):
        kept.append({axis.get_ylabel(): axis for axis in figure.axes})
        return write(figure, path)
    monkeypatch.setattr(plotting, 'write_figure', keep)
    return kept


def lines_of(axis):
    return {line.get_label(): np.asarray(line.get_ydata()) for line in axis.get_lines()
            if not line.get_label().startswith('_')}


def test_plot_tracking_error_of_a_joint_run_in_mrad(tmp_path, figures):
    from robot_control.plotting import TRACKING_ERROR, plot_bag, plot_run
    bag = tmp_path / 'robust.mcap'
    log = run(load_scenario(CONFIG / 'two_link_payload_robust.yaml'), 0.5, record=bag)
    plot_run(log, tmp_path / 'run.png')
    error = 1e3 * (np.asarray(log.position) - np.asarray(log.desired))  # mrad
    assert np.abs(error).max() < 30.0  # (against 1 rad moves: invisible on the angles' axis)
    drawn = lines_of(figures[-1][TRACKING_ERROR])
    assert set(drawn) == {'joint1', 'joint2'}
    assert np.allclose(drawn['joint1'], error[:, 0]) and np.allclose(drawn['joint2'],
                                                                     error[:, 1])
    plot_bag(bag, tmp_path / 'bag.png')  # the same panel from the bag, by stamp
    drawn = lines_of(figures[-1][TRACKING_ERROR])
    assert np.allclose(drawn['joint1'], error[:, 0], atol=1e-9)
    assert np.allclose(drawn['joint2'], error[:, 1], atol=1e-9)


def test_plot_tracking_error_of_a_task_space_run_in_mm_and_force_error_in_n(tmp_path,
                                                                             figures):
    from robot_control.plotting import FORCE_ERROR, TASK_ERROR, plot_bag, plot_run
    log = run(load_scenario(CONFIG / 'two_link_task_circle.yaml'), 0.5)
    plot_run(log, tmp_path / 'task.png')
    axes = figures[-1]
    drawn = lines_of(axes[TASK_ERROR])
    assert np.allclose(drawn['x'], 1e3 * np.asarray(log.task_error)[:, 0])
    assert np.allclose(drawn['z'], 1e3 * np.asarray(log.task_error)[:, 2])
    assert not any('desired' in name for name in lines_of(axes['angle [rad]']))
    assert FORCE_ERROR not in axes
    bag = tmp_path / 'table.mcap'
    log = run(load_scenario(CONFIG / 'two_link_table_hybrid.yaml'), 0.5, record=bag)
    plot_run(log, tmp_path / 'table.png')
    drawn = lines_of(figures[-1][FORCE_ERROR])
    assert np.allclose(drawn['z'], np.asarray(log.force_error)[:, 2])
    assert np.ptp(drawn['z']) > 1.0  # (the approach, then the force regulated)
    plot_bag(bag, tmp_path / 'table_bag.png')
    axes = figures[-1]
    assert np.allclose(lines_of(axes[FORCE_ERROR])['z'], np.asarray(log.force_error)[:, 2])
    assert np.allclose(lines_of(axes[TASK_ERROR])['x'], 1e3 * np.asarray(log.task_error)[:, 0])
    assert 'position_error' not in axes and 'force_error' not in axes  # (not twice)


@pytest.mark.ros
def test_impedance_desired_on_the_graph_is_the_task_target(ros_graph):
    """The node publishes what the runner records (Controller.desired): the tool target,
    equal to the desired_position of ~/state at every stamp."""
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from test_ros_graph import KEEP_ALL

    from ros_harness import Collector, params, stamp_of
    desired = Collector(ros_graph, JointTrajectory, '/impedance_controller/desired', KEEP_ALL)
    states = Collector(ros_graph, JointState, '/impedance_controller/state', KEEP_ALL)
    ros_graph.start('sim_bridge.node', *params('two_link_wall_impedance.yaml'))
    ros_graph.start('robot_control.nodes.impedance_controller',
                    *params('two_link_wall_impedance.yaml'))
    ros_graph.spin_until(lambda: states.messages and stamp_of(states.messages[-1]) > 0.1, 60,
                         '0.1 s of sim time')
    targets = {stamp_of(m): m for m in desired.messages}
    checked = 0
    for state in states.messages:
        values = dict(zip(state.name, state.position))
        message = targets.get(stamp_of(state))
        if message is None:
            continue
        assert list(message.joint_names) == ['x', 'y', 'z']
        assert message.header.frame_id == 'world'
        assert list(message.points[0].positions) == [values[f'desired_position.{i}']
                                                     for i in range(3)]
        checked += 1
    assert checked >= 50
