"""Bad input to ``robot-control`` gets one line and exit 2, before any work is done."""

import pytest

from robot_control.errors import ConfigError
from robot_control.scenario import load_scenario

from conftest import CONFIG, cli_error as _error

STEP = str(CONFIG / 'single_link_step.yaml')


@pytest.mark.parametrize('duration', ['0', '-1', 'nan', 'inf', '1e-9'])
def test_run_refuses_a_duration_that_runs_nothing(capsys, tmp_path, duration):
    bag = tmp_path / 'x.mcap'
    line = _error(capsys, ['run', STEP, '--duration', duration, '--record', str(bag)])
    assert '--duration' in line
    assert not bag.exists()  # no empty bag left behind


def test_run_checks_its_outputs_before_it_runs(capsys, tmp_path):
    assert 'is a directory' in _error(capsys, ['run', STEP, '--record', str(tmp_path)])
    assert 'must end in one of .png, .pdf, .svg' in _error(
        capsys, ['run', STEP, '--plot', str(tmp_path / 'x')])
    assert 'must end in one of' in _error(capsys, ['run', STEP, '--plot',
                                                   str(tmp_path / 'x.bmp')])
    same = str(tmp_path / 'same.png')
    assert 'are the same file' in _error(capsys, ['run', STEP, '--record', same, '--plot',
                                                  same])
    assert 'is the parameter file' in _error(capsys, ['run', STEP, '--record', STEP])
    locked = tmp_path / 'locked'
    locked.mkdir()
    locked.chmod(0o500)
    try:
        import os
        if os.access(locked, os.W_OK):  # root writes anywhere: use a path under a file
            target = str(tmp_path / 'afile' / 'x.mcap')
            (tmp_path / 'afile').write_text('')
        else:
            target = str(locked / 'x.mcap')
        assert 'cannot write there' in _error(capsys, ['run', STEP, '--record', target])
    finally:
        locked.chmod(0o700)


def test_embedded_realtime_and_a_wrong_initial_position_are_refused(capsys, tmp_path):
    text = (CONFIG / 'single_link_step.yaml').read_text()
    realtime = tmp_path / 'realtime.yaml'
    realtime.write_text(text.replace('robot: single_link', 'robot: single_link\n    mode: '
                                     'realtime'))
    assert 'runs lockstep only' in _error(capsys, ['run', str(realtime)])
    wrong = tmp_path / 'initial.yaml'
    wrong.write_text(text.replace('robot: single_link', 'robot: single_link\n    '
                                  'initial_position: [0.1, 0.2]'))
    assert 'initial_position has 2 values, robot' in _error(capsys, ['run', str(wrong)])


def test_analyze_refuses_a_design_target_it_cannot_meet(capsys):
    for value in ('0', '-3', 'nan'):
        assert '--omega-n' in _error(capsys, ['analyze', STEP, '--omega-n', value])


def test_parameter_files_read_numbers_like_ros_and_refuse_duplicate_keys(tmp_path):
    text = (CONFIG / 'single_link_step.yaml').read_text()
    assert 'kp: [20.0]' in text
    exponent = tmp_path / 'exponent.yaml'
    exponent.write_text(text.replace('kp: [20.0]', 'kp: [2e1]'))
    assert load_scenario(exponent).controller['kp'] == [20.0]
    twice = tmp_path / 'twice.yaml'
    twice.write_text(text.replace('kp: [20.0]', 'kp: [20.0]\n    kp: [30.0]'))
    with pytest.raises(ConfigError, match=r"duplicate key 'kp' \(first on line \d+\)"):
        load_scenario(twice)


def test_replay_output_into_a_closed_pipe_ends_quietly():
    import subprocess
    import sys
    command = (f'{sys.executable} -m robot_control.cli replay '
               f'{CONFIG.parent / "test" / "data" / "golden_pid_step.mcap"} --params '
               f'{CONFIG / "pid_step.yaml"} | head -1')
    result = subprocess.run(['bash', '-c', command], capture_output=True, text=True,
                            timeout=120)
    assert result.stdout.startswith('replayed 300 ticks')
    assert 'Traceback' not in result.stderr and 'BrokenPipe' not in result.stderr
