"""No tracebacks, and clear messages (issue 26, item 3): each bad input gets exactly one line
on stderr, ``robot-control: error: ...``, a non-zero exit (2 for bad input, 1 for a write that
fails, 130 for Ctrl-C) and leaves no output file behind.

Cases, each with the test that fails on the code before the fix (``test_`` left out):

- a binary, UTF-16 or UTF-32 config to run, analyze, replay --params, plot --scenario, plan:
  a_config_that_is_not_utf8_text_is_one_line
- a YAML merge key (named as such), an alias, a list as a key:
  yaml_the_ros_parser_refuses_is_named
- plot (and replay) of an MCAP of another tool, or of bad CDR:
  a_bag_of_another_tool_or_of_bad_cdr_is_one_line; a foreign topic beside ours is plotted
  and listed: a_foreign_topic_beside_ours_is_listed_not_fatal
- a 0-byte bag is not called readable (plot, replay, recover): an_empty_bag_is_called_empty
- state_feedback on single_link, gravity_pd on flexible_joint (run, analyze, replay, plot):
  a_controller_the_robot_cannot_take_is_one_line
- --duration 1e308, analyze --omega-n 1e308, --zeta 1e308: numbers_beyond_what_runs_are_refused
- --zeta without --omega-n, --omega-n on a controller without a PID design:
  analyze_design_options_are_refused_where_they_mean_nothing
- no raw RuntimeWarning (analyze --omega-n 1e150 overflowed): no_raw_runtime_warning
- bag recover to a directory: recover_to_a_directory_is_one_line
- plan --plot config.yaml (or a hard link to it): plan_plot_onto_the_config_is_refused
- Ctrl-C during run (the bag complete, one line, exit 130): ctrl_c_during_a_recorded_run
- an unwritable output path, root's too: an_unwritable_output_is_refused_before_any_work
- stdout to a full device (/dev/full): stdout_to_a_full_device_is_one_line
- plan failures on stderr, not stdout: a_plan_that_fails_says_so_on_stderr
- start == goal: a_goal_that_is_the_start_is_refused
- seed limits printed exactly: limits_are_printed_exactly
- "outside the joint limits" only where the joints have limits:
  outside_the_limits_only_where_there_are_limits
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from robot_control.cli import main

from conftest import CONFIG, DATA, REPO, cli_error

STEP = CONFIG / 'single_link_step.yaml'
PID = CONFIG / 'pid_step.yaml'
PLANNED = CONFIG / 'two_link_planned.yaml'
GOLDEN = DATA / 'golden_pid_step.mcap'


def _cli(*argv: str, stdout=subprocess.PIPE) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'robot_control.cli', *argv], cwd=REPO,
                          stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=300)


def _commands(config) -> list[list[str]]:
    """Every command that reads a parameter file, given ``config``."""
    return [['run', str(config), '--duration', '0.1'], ['analyze', str(config)],
            ['replay', str(GOLDEN), '--params', str(config)],
            ['plot', str(GOLDEN), '--scenario', str(config), '--output', 'never.png'],
            ['plan', str(config)]]


@pytest.mark.parametrize('kind, said', [
    ('utf-16', 'UTF-16 text; a parameter file is UTF-8 (convert it, e.g. iconv -f UTF-16 -t '
               'UTF-8)'),
    ('utf-32', 'UTF-32 text; a parameter file is UTF-8'),
    ('binary', 'not UTF-8 text (byte 0xff at offset 4): a parameter file is a UTF-8 YAML file'),
    ('nul', 'a binary file (a NUL byte at offset 3): a parameter file is a UTF-8 YAML file')])
def test_a_config_that_is_not_utf8_text_is_one_line(tmp_path, capsys, monkeypatch, kind,
                                                   said):
    monkeypatch.chdir(tmp_path)
    config = tmp_path / 'config.yaml'
    text = STEP.read_text()
    config.write_bytes({'utf-16': text.encode('utf-16'), 'utf-32': text.encode('utf-32'),
                        'binary': b'\x7fELF\xff\xfe\x00\x01', 'nul': b'abc\x00'}[kind])
    for argv in _commands(config):
        assert said in cli_error(capsys, argv), argv
    assert sorted(p.name for p in tmp_path.iterdir()) == ['config.yaml']


@pytest.mark.parametrize('edit, said', [
    (('kp: [20.0]', '<<: {kp: [20.0]}'),
     "line 11: a YAML merge key '<<': ROS 2 merges no keys in a parameter file"),
    (('kd: [0.0]', 'kd: &gains [0.0]\n    kp: *gains'),
     "line 13: a YAML alias (*gains): a ROS 2 parameter file takes none (rcl's parser: 'Will "
     "not support aliasing')"),
    (('kp: [20.0]', '? [kp]\n    : [20.0]'),
     'line 11: a key that is a list; a parameter file names its keys with plain words')])
def test_yaml_the_ros_parser_refuses_is_named(tmp_path, capsys, edit, said):
    config = tmp_path / 'config.yaml'
    text = STEP.read_text()
    assert edit[0] in text
    config.write_text(text.replace(*edit))
    assert cli_error(capsys, ['run', str(config)]).startswith(
        f'robot-control: error: {config}: {said}')


def _foreign_bags(tmp_path):
    """An MCAP of JSON messages, one with a protobuf channel and no schema, and one whose
    JointState CDR does not parse."""
    import json

    from mcap.writer import Writer

    from robot_control.bag import message_definition
    paths = {}
    for name, (encoding, schema, data) in {
            'json': ('json', ('Foo', 'jsonschema', b'{}'), json.dumps({'a': 1}).encode()),
            'protobuf': ('protobuf', None, b'\x08\x01'),
            'cdr': ('cdr', ('sensor_msgs/msg/JointState', 'ros2msg',
                            message_definition('sensor_msgs/msg/JointState').encode()),
                    b'\x00\x01\x00\x00garbage')}.items():
        path = paths[name] = tmp_path / f'{name}.mcap'
        with open(path, 'wb') as stream:
            writer = Writer(stream)
            writer.start(profile='', library='another tool')
            schema_id = writer.register_schema(*schema) if schema else 0
            channel = writer.register_channel('/joint_states' if name == 'cdr' else '/foo',
                                              encoding, schema_id)
            for k in range(3):
                writer.add_message(channel, k, data, k)
            writer.finish()
    return paths


def test_a_bag_of_another_tool_or_of_bad_cdr_is_one_line(tmp_path, capsys):
    bags = _foreign_bags(tmp_path)
    for name, said in (('json', '/foo: 3 messages not decoded (json encoding, jsonschema '
                                'schema: only CDR with a ros2msg schema is read)'),
                       ('protobuf', '/foo: 3 messages not decoded (protobuf encoding without '
                                    'a schema)'),
                       ('cdr', '/joint_states: 3 messages not decoded (the CDR does not '
                               'parse: ')):
        output = tmp_path / f'{name}.png'
        line = cli_error(capsys, ['plot', str(bags[name]), '--output', str(output)])
        assert line.startswith(f'robot-control: error: {bags[name]}: no messages to plot ('
                               f'{said}'), line
        assert not output.exists()
        line = cli_error(capsys, ['replay', str(bags[name]), '--params', str(PID)])
        assert 'cannot replay through joint_pid_controller' in line


def test_a_foreign_topic_beside_ours_is_listed_not_fatal(tmp_path, capsys):
    from mcap.writer import Writer
    bag = tmp_path / 'mixed.mcap'
    with open(bag, 'wb') as stream:  # the golden bag's records, and a JSON topic
        from robot_control.bag import _records
        from mcap.records import Channel, Message, Schema
        writer = Writer(stream)
        writer.start(profile='ros2', library='test')
        ids = {}
        for record, _ in _records(GOLDEN):
            if isinstance(record, Schema):
                ids['s', record.id] = writer.register_schema(record.name, record.encoding,
                                                             record.data)
            elif isinstance(record, Channel):
                ids['c', record.id] = writer.register_channel(
                    record.topic, record.message_encoding, ids['s', record.schema_id])
            elif isinstance(record, Message):
                writer.add_message(ids['c', record.channel_id], record.log_time, record.data,
                                   record.publish_time)
        other = writer.register_channel('/foo', 'json',
                                        writer.register_schema('Foo', 'jsonschema', b'{}'))
        writer.add_message(other, 0, b'{}', 0)
        writer.finish()
    assert main(['plot', str(bag), '--output', str(tmp_path / 'mixed.png')]) == 0
    out = capsys.readouterr().out
    assert '/foo: 1 message not decoded (json encoding' in out
    assert (tmp_path / 'mixed.png').stat().st_size > 1000
    assert main(['replay', str(bag), '--params', str(PID)]) == 0


def test_an_empty_bag_is_called_empty(tmp_path, capsys):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    said = f'robot-control: error: {empty}: empty (0 bytes): not an MCAP bag'
    for argv in (['plot', str(empty)], ['replay', str(empty), '--params', str(PID)],
                 ['bag', 'recover', str(empty), str(tmp_path / 'out.mcap')]):
        line = cli_error(capsys, argv)
        assert line == said and 'readable' not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ['empty.mcap']


SINGLE_LINK_STATE_FEEDBACK = '''sim_bridge:
  ros__parameters:
    robot: single_link
state_feedback_controller:
  ros__parameters:
    poles: [-60.0, -80.0, -200.0, -250.0]
'''
FLEXIBLE_GRAVITY_PD = '''sim_bridge:
  ros__parameters:
    robot: flexible_joint
    physics_step: 0.0001
gravity_pd_controller:
  ros__parameters:
    kp: [50.0]
    kd: [2.0]
'''


@pytest.mark.parametrize('text, said', [
    (SINGLE_LINK_STATE_FEEDBACK,
     "state_feedback_controller: robot 'single_link' has no flexible joint (the state "
     'feedback of notes section 4 is designed for flexible_joint)'),
    (FLEXIBLE_GRAVITY_PD,
     "gravity_pd_controller: robot 'flexible_joint' is not rigid (eq 55 needs q = the link "
     'joints)')])
def test_a_controller_the_robot_cannot_take_is_one_line(tmp_path, capsys, monkeypatch, text,
                                                      said):
    """Caught at the CLI's boundary: the controllers' own model checks raise a ValueError
    (Pinocchio's, for gravity_pd) that is not theirs to word."""
    monkeypatch.chdir(tmp_path)
    path = tmp_path / 'config.yaml'
    path.write_text(text)
    for argv in _commands(path)[:4]:
        assert cli_error(capsys, argv) == f'robot-control: error: {path}: {said}', argv
    assert sorted(p.name for p in tmp_path.iterdir()) == ['config.yaml']


def test_numbers_beyond_what_runs_are_refused(capsys, tmp_path):
    bag = tmp_path / 'x.mcap'
    assert cli_error(capsys, ['run', str(STEP), '--duration', '1e308', '--record', str(bag)]) \
        == ('robot-control: error: --duration 1e+308: beyond the last sim time a ROS stamp '
            'holds (2147483647 s)')
    assert not bag.exists()
    assert cli_error(capsys, ['analyze', str(PID), '--omega-n', '1e308']) == \
        ('robot-control: error: --omega-n 1e+308: design.omega_n=1e+308 is above the maximum '
         '100000')
    assert cli_error(capsys, ['analyze', str(PID), '--omega-n', '40', '--zeta', '1e308']) == \
        'robot-control: error: --zeta 1e+308: design.zeta=1e+308 is above the maximum 100'


def test_analyze_design_options_are_refused_where_they_mean_nothing(capsys):
    assert cli_error(capsys, ['analyze', str(PID), '--zeta', '0.5']) == \
        ('robot-control: error: --zeta 0.5: give --omega-n too (a design places omega_n and '
         'zeta together)')
    assert cli_error(capsys, ['analyze', str(STEP), '--omega-n', '30']) == \
        (f'robot-control: error: --omega-n: the gain design is for joint_pid_controller; '
         f'{STEP} runs joint_pd_controller')
    assert main(['analyze', str(PID), '--omega-n', '40']) == 0  # the default zeta, 0.7
    assert 'design for omega_n=40, zeta=0.7' in capsys.readouterr().out


def test_no_raw_runtime_warning(capsys, monkeypatch):
    """analyze --omega-n 1e150 overflowed in numpy (a raw RuntimeWarning and its source line):
    refused now; and any library's warning comes out as one line of ours."""
    line = cli_error(capsys, ['analyze', str(PID), '--omega-n', '1e150'])
    assert 'above the maximum' in line and 'Warning' not in line
    import warnings

    import robot_control.tuning

    def warns(*args):
        warnings.warn('overflow encountered in multiply', RuntimeWarning)
        return ['analysed']
    monkeypatch.setattr(robot_control.tuning, 'analyze', warns)
    assert main(['analyze', str(PID)]) == 0
    captured = capsys.readouterr()
    assert captured.out == 'analysed\n'
    assert captured.err.startswith('robot-control: warning: overflow encountered in multiply '
                                   '(RuntimeWarning, test_cli_robustness.py:')
    assert len(captured.err.splitlines()) == 1


def test_recover_to_a_directory_is_one_line(tmp_path, capsys):
    assert cli_error(capsys, ['bag', 'recover', str(GOLDEN), str(tmp_path)]) == \
        f'robot-control: error: {tmp_path}: is a directory; give a file name'


def test_plan_plot_onto_the_config_is_refused(tmp_path, capsys):
    config = tmp_path / 'planned.yaml'
    config.write_text(PLANNED.read_text())
    assert cli_error(capsys, ['plan', str(config), '--plot', str(config)]) == \
        (f'robot-control: error: --plot {config}: the name must end in one of .png, .pdf, '
         '.svg')
    link = tmp_path / 'planned.png'
    os.link(config, link)
    assert cli_error(capsys, ['plan', str(config), '--plot', str(link)]) == \
        (f'robot-control: error: --plot {link}: is the parameter file; an input is never '
         'overwritten')
    assert config.read_text() == PLANNED.read_text()


def test_ctrl_c_during_a_recorded_run(tmp_path):
    from robot_control.bag import read_bag
    bag = tmp_path / 'long.mcap'
    process = subprocess.Popen([sys.executable, '-m', 'robot_control.cli', 'run', str(PID),
                                '--duration', '10000', '--record', str(bag)], cwd=REPO,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not list(tmp_path.glob('long.mcap.partial-*')):
            time.sleep(0.1)
        time.sleep(0.5)
    finally:
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    # (a 2 GB bag: its size estimated and announced before the run, docs/trust.md)
    assert process.returncode == 130 and out.startswith('bag: about ') and \
        out.count('\n') == 1 and ' GB estimated (10000000 ticks x ' in out, out
    contents = read_bag(bag)
    ticks = len(contents.topic('/joint_states'))
    assert contents.summary and ticks > 250
    assert err == (f'robot-control: interrupted; the bag {bag} is complete ({ticks} '
                   'ticks)\n')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['long.mcap']


@pytest.mark.parametrize('argv', [
    ['run', str(STEP), '--plot', '{out}.png'], ['run', str(STEP), '--record', '{out}.mcap'],
    ['plot', str(GOLDEN), '--output', '{out}.png'], ['bag', 'recover', str(GOLDEN),
                                                     '{out}.mcap'],
    ['plan', str(PLANNED), '--plot', '{out}.png']])
def test_an_unwritable_output_is_refused_before_any_work(tmp_path, capsys, argv):
    """/proc takes no new file, root's included (os.access says yes to root: tried instead);
    nor does a path under a file."""
    file = tmp_path / 'a-file'
    file.write_text('')
    for out, why in (('/proc/robot-control-test/x', 'No such file or directory'),
                     (f'{file}/x', 'Not a directory')):
        line = cli_error(capsys, [a.format(out=out) for a in argv])
        assert line.endswith(f'{out}{argv[-1][5:]}: cannot write there ({why})'), line
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a-file']


@pytest.mark.parametrize('argv', [('robots',), ('params',), ('analyze', str(PID)),
                                  ('run', str(STEP), '--duration', '0.1')])
def test_stdout_to_a_full_device_is_one_line(argv):
    with open('/dev/full', 'w') as full:
        result = _cli(*argv, stdout=full)
    assert result.returncode == 1
    assert result.stderr == ('robot-control: error: cannot write to standard output: No '
                             'space left on device\n')


def test_a_plan_that_fails_says_so_on_stderr():
    result = _cli('plan', str(PLANNED), '--goal', '2.2', '0')  # into the block
    assert result.returncode == 1 and result.stdout == ''
    assert result.stderr.startswith('robot-control: error: rrt_connect in scene '
                                    'two_link_obstacles: no path (goal [2.2, 0.0] is in '
                                    'collision)')
    assert len(result.stderr.splitlines()) == 1


def test_a_goal_that_is_the_start_is_refused(capsys):
    assert cli_error(capsys, ['plan', str(PLANNED), '--goal', '-0.6', '1.2']) == \
        ('robot-control: error: planner: the goal [-0.6, 1.2] is the start: nothing to plan '
         '(give another goal)')


def test_limits_are_printed_exactly(capsys):
    assert cli_error(capsys, ['plan', str(PLANNED), '--seed', '3000000000']) == \
        'robot-control: error: seed=3000000000 is above the maximum 2147483648'
    from robot_control.params import exact
    assert [exact(x) for x in (2**31, 16777216, 1e5, 0.001, 2.5, 1e-9, 100)] == \
        ['2147483648', '16777216', '100000', '0.001', '2.5', '1e-09', '100']


def test_outside_the_limits_only_where_there_are_limits(capsys):
    from robot_control.planning.collision import CollisionChecker
    line = cli_error(capsys, ['plan', str(PLANNED), '--goal', '10', '0'], code=1)
    assert ('goal [10.0, 0.0] is outside [-3.142, 3.142], the range planned for joint1 (it has '
            'no limits; angles do not wrap)') in line and 'joint limits' not in line
    arm7 = CollisionChecker('arm7', None)
    assert arm7.outside(np.full(7, 3.0)) == 'outside the limits [-2.9, 2.9] of joint1'
    assert arm7.outside(np.zeros(7)) == ''
