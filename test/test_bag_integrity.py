"""Bags at any length and after any accident: linear-time writing, a crash leaves a readable
file that `robot-control bag recover` completes, corrupt chunks are named (no ROS needed)."""

import os
import signal
import subprocess
import sys
import time

import numpy as np

from robot_control import messages as msgs
from robot_control.bag import read_bag, recover_bag
from robot_control.bag_blocks import CHUNK_SECONDS
from robot_control.cli import main
from robot_control.replay import replay
from robot_control.runner import run
from robot_control.scenario import load_scenario

from conftest import CONFIG, REPO

STEP = CONFIG / 'pid_step.yaml'


def test_a_bag_without_its_summary_is_read_and_recovered(tmp_path, capsys):
    bag = tmp_path / 'run.mcap'
    run(load_scenario(STEP), 0.5, record=bag)
    whole = read_bag(bag)
    assert whole.summary and not whole.truncated and not whole.corrupt
    data = bag.read_bytes()
    from mcap.reader import make_reader
    with open(bag, 'rb') as stream:
        summary_start = make_reader(stream).get_summary().chunk_indexes[-1].chunk_start_offset
    crashed = tmp_path / 'crashed.mcap'  # what kill -9 leaves: the chunks, no summary
    crashed.write_bytes(data[:summary_start])
    partial = read_bag(crashed)
    assert not partial.summary
    chunk = round(CHUNK_SECONDS / 0.001)  # the last chunk's ticks, at most
    assert len(partial.topic(msgs.TOPIC_JOINT_STATES)) >= 500 - chunk
    fixed = tmp_path / 'fixed.mcap'
    assert main(['bag', 'recover', str(crashed), str(fixed)]) == 0
    assert 'recovered' in capsys.readouterr().out
    recovered = read_bag(fixed)
    assert recovered.summary and not recovered.truncated
    with open(fixed, 'rb') as stream:  # a seeking reader (what ros2 bag info uses) opens it
        summary = make_reader(stream).get_summary()
    assert summary.statistics.message_count == sum(len(v) for v in recovered.messages.values())
    report = replay(fixed, STEP, tolerance=1e-12)
    assert report.ok and report.ticks >= 500 - chunk, report.lines()


def test_a_corrupt_chunk_is_reported_with_the_time_it_covered(tmp_path, capsys):
    bag = tmp_path / 'run.mcap'
    run(load_scenario(STEP), 1.0, record=bag)  # four chunks
    from mcap.reader import make_reader
    with open(bag, 'rb') as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[2]
    data = bytearray(bag.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 50] = bytes(50)  # 50 bytes overwritten inside the chunk
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    contents = read_bag(bad)
    assert len(contents.corrupt) == 1
    damaged = contents.corrupt[0]
    assert (damaged.start_ns, damaged.end_ns) == (chunk.message_start_time,
                                                 chunk.message_end_time)
    report = replay(bad, STEP)
    assert not report.ok and report.verdict().startswith('the bag is corrupt: 1 chunk(s)')
    assert main(['replay', str(bad), '--params', str(STEP)]) == 1
    out = capsys.readouterr().out
    assert f'corrupt chunk, its messages dropped: t={chunk.message_start_time * 1e-9:.6f}' in out


def _partial(bag):
    """The file a bag is written as until it is complete (NAME.partial-PID), if any."""
    return next(iter(bag.parent.glob(f'{bag.name}.partial-*')), None)


def _killed_recording(bag, group: bool) -> bytes:
    """A 600 s recorded run, killed with SIGKILL once its bag -- written as NAME.partial-PID
    until complete -- holds a few chunks: the run's process alone, or (``group``) with its bag
    writer process. Returns what they wrote to stderr (the run's and the writer's: once the
    writer too has ended)."""
    process = subprocess.Popen([sys.executable, '-m', 'robot_control.cli', 'run', str(STEP),
                                '--duration', '600', '--record', str(bag)], cwd=REPO,
                               start_new_session=True, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (_partial(bag) is None or
                                              _partial(bag).stat().st_size < 200_000):
            time.sleep(0.1)
        assert not bag.exists()  # (nothing under the bag's name before it is complete)
    finally:
        if group:
            os.killpg(process.pid, signal.SIGKILL)
        else:
            process.send_signal(signal.SIGKILL)
        process.wait(10)
    assert process.stderr is not None
    with process.stderr:
        return process.stderr.read()


def _stamps_without_a_gap(contents) -> list[int]:
    stamps = [m.stamp_ns for m in contents.topic(msgs.TOPIC_JOINT_STATES)]
    assert stamps and np.all(np.diff(stamps) == 1_000_000)  # nothing lost in the middle
    return stamps


def test_kill_9_of_a_recording_run_leaves_a_complete_bag(tmp_path):
    """The bag writer process sees the pipe close and ends the bag with its summary; only
    the ticks not yet handed to it (at most a chunk) are lost."""
    bag = tmp_path / 'long.mcap'
    errors = _killed_recording(bag, group=False)  # (read once the writer has ended)
    assert bag.stat().st_size >= 200_000 and _partial(bag) is None  # (renamed when whole)
    assert bag.read_bytes().endswith(b'\x89MCAP0\r\n')  # the footer: it ended the bag
    assert b'Traceback' not in errors, errors.decode()  # (it had nobody left to tell)
    contents = read_bag(bag)
    assert contents.summary and not contents.truncated and not contents.corrupt
    stamps = _stamps_without_a_gap(contents)
    report = replay(bag, STEP, tolerance=1e-12)
    assert report.ok and report.ticks == len(stamps), report.lines()


def test_kill_9_of_the_run_and_its_writer_loses_at_most_the_last_chunk(tmp_path):
    """The bag's name is never taken by half a bag: the partial file is left beside it."""
    _killed_recording(tmp_path / 'long.mcap', group=True)
    bag = _partial(tmp_path / 'long.mcap')
    assert not (tmp_path / 'long.mcap').exists() and bag.stat().st_size >= 200_000
    contents = read_bag(bag)
    assert not contents.summary and not contents.corrupt
    stamps = _stamps_without_a_gap(contents)
    written, _ = recover_bag(bag, tmp_path / 'recovered.mcap')
    # 5 topics a tick on the single link; every tick in the file is whole but the last
    assert written >= 5 * len(stamps) - 5
    report = replay(tmp_path / 'recovered.mcap', STEP, tolerance=1e-12)
    assert report.ok and report.ticks >= len(stamps) - 1, report.lines()


def test_a_full_disk_stops_the_recording_not_the_run_and_leaves_no_bag(tmp_path):
    """The file-size limit stands in for a full disk (EFBIG instead of ENOSPC, same path). The
    run goes on to its end; the unfinished bag is removed (no half bag under its name, no
    partial file), said in one line, and the exit status is 1."""
    bag = tmp_path / 'full.mcap'
    limit = ('import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); '
             'resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000)); '
             'from robot_control.cli import main; '
             f'sys.exit(main(["run", "{STEP}", "--duration", "3", "--record", "{bag}"]))')
    result = subprocess.run([sys.executable, '-c', limit], cwd=REPO, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 1, result.stderr
    assert 'ran joint_pid_controller' in result.stdout and '(3000 ticks)' in result.stdout
    assert 'bag:' not in result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'robot-control: error: --record {bag}: '
                                                   'recording stopped at t='), result.stderr
    assert lines[0].endswith('File too large; no bag written')
    assert list(tmp_path.iterdir()) == []
