"""Block recording (bag_blocks): every message byte-identical to the ROS 2 CDR encoder's, and
the file a standard MCAP reader opens through its summary, chunk and message indexes."""

import dataclasses
import os
import struct

import lz4.frame
import numpy as np
import pytest

from robot_control import messages as msgs
from robot_control.bag import read_bag
from robot_control.bag_blocks import (FixedShapeMessage, TickBagProcess, TickBagWriter,
                                      TickTopic, _encoder)
from robot_control.runner import run
from robot_control.scenario import load_scenario
from robot_control.signals import Measurement, ReferenceSample

from conftest import CONFIG


def _samples() -> list[tuple[str, str, dict]]:
    measurement = Measurement(0.0, ('joint1', 'joint2'), np.zeros(2), np.zeros(2), np.zeros(2),
                              np.zeros(2), np.zeros(2), np.zeros(6))
    reference = ReferenceSample(np.zeros(2), np.zeros(2), np.zeros(2))
    return [
        (msgs.TOPIC_WRENCH, msgs.WRENCH_STAMPED, msgs.wrench_stamped(0.0, 'ft_sensor',
                                                                     np.zeros(6))),
        (msgs.TOPIC_APPLIED_VOLTAGE, msgs.JOINT_STATE,
         msgs.voltages(0.0, ('joint1', 'joint2'), np.zeros(2), '/sim_bridge')),
        (msgs.TOPIC_JOINT_STATES, msgs.JOINT_STATE, msgs.joint_state(measurement)),
        ('/c/desired', msgs.JOINT_TRAJECTORY,
         msgs.desired_point(0.0, ('joint1', 'joint2'), reference)),
        ('/c/state', msgs.JOINT_STATE,
         msgs.controller_state(0.0, {'error': np.zeros(2), 'rho': np.zeros(1)})),
        (msgs.TOPIC_MOTOR_VOLTAGE, msgs.JOINT_STATE,
         msgs.voltages(0.0, ('joint1', 'joint2'), np.zeros(2), '/c')),
    ]


def _filled(sample: dict, values: list[float], time_ns: int) -> dict:
    """``sample`` with its floats replaced, in FixedShapeMessage.values order, and stamped."""
    values = iter(values)

    def fill(value):
        if isinstance(value, dict):
            return {k: ({'sec': time_ns // 10**9, 'nanosec': time_ns % 10**9} if k == 'stamp'
                        else fill(v)) for k, v in value.items()}
        if isinstance(value, list):
            return [fill(v) for v in value]
        return next(values) if isinstance(value, float) else value
    return fill(sample)


def test_every_message_is_the_ros2_encoders_bytes_and_every_index_points_at_it(tmp_path):
    from mcap.reader import make_reader
    samples = _samples()
    topics = [TickTopic(t, FixedShapeMessage(m, s)) for t, m, s in samples]
    path = tmp_path / 'ticks.mcap'
    writer = TickBagWriter(path, topics, period=0.001)
    rng = np.random.default_rng(3)
    n = 3 * writer.chunk_ticks + 7  # whole chunks and a partial one
    times = (np.arange(n) * 1_000_000 + 3 * 10**9 - 5_000_000).astype(np.int64)  # crosses 3 s
    values = rng.normal(size=(n, writer.n_values)) * 10.0 ** rng.integers(-9, 9, (n, 1))
    writer.write_ticks(times[:50], values[:50])
    writer.write_ticks(times[50:], values[50:])
    writer.close()

    expected = []
    for k in range(n):
        column = 0
        for (topic, msgtype, sample), item in zip(samples, topics):
            count = item.message.n_values
            message = _filled(sample, list(values[k, column:column + count]), int(times[k]))
            expected.append((topic, int(times[k]), bytes(_encoder(msgtype)(message))))
            column += count
    with open(path, 'rb') as stream:  # the seeking reader: summary and chunk indexes
        reader = make_reader(stream)
        summary = reader.get_summary()
        got = [(channel.topic, message.log_time, bytes(message.data), message.sequence)
               for _, channel, message in reader.iter_messages(log_time_order=False)]
    assert summary.statistics.message_count == len(expected) == len(got)
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) == 4
    assert [g[:3] for g in got] == expected
    assert [g[3] for g in got] == list(range(1, len(got) + 1))
    assert {schema.name for schema in summary.schemas.values()} == \
        {msgs.WRENCH_STAMPED, msgs.JOINT_STATE, msgs.JOINT_TRAJECTORY}

    data = path.read_bytes()
    for index in summary.chunk_indexes:  # every MessageIndex entry is a Message at its time
        header = struct.calcsize('<BQQQQI')
        start = index.chunk_start_offset
        (length,) = struct.unpack_from('<I', data, start + header)
        records = lz4.frame.decompress(data[start + header + 4 + length + 8:
                                            start + index.chunk_length])
        for channel_id, at in index.message_index_offsets.items():
            opcode, _, channel, size = struct.unpack_from('<BQHI', data, at)
            assert opcode == 0x07 and channel == channel_id
            entries = np.frombuffer(data, '<u8', size // 8, at + 15).reshape(-1, 2)
            for time_ns, offset in entries:
                opcode, _, channel, _, log_time = struct.unpack_from('<BQHIQ', records,
                                                                     int(offset))
                assert (opcode, channel, log_time) == (0x05, channel_id, time_ns)


def test_a_shape_change_mid_run_is_an_error_not_a_wrong_bag(tmp_path):
    from robot_control.runner import BagRecorder
    recorder = BagRecorder(tmp_path / 'x.mcap', 'c', 0.001, ('j',), ('j',))
    measurement = Measurement(0.0, ('j',), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1),
                              np.zeros(1), None)
    reference = ReferenceSample(np.zeros(1), np.zeros(1), np.zeros(1))
    recorder.tick(measurement, reference, np.zeros(1), {'e': np.zeros(1)})
    later = dataclasses.replace(measurement, time=0.001)
    with pytest.raises(RuntimeError, match='changed shape at t=0.001000'):
        recorder.tick(later, reference, np.zeros(1), {'e': np.zeros(2)})
    recorder.close()
    assert len(read_bag(tmp_path / 'x.mcap').topic(msgs.TOPIC_JOINT_STATES)) == 1


@pytest.mark.parametrize('kind', ['float32', 'strided', 'int64'])
def test_arrays_of_another_type_or_layout_are_recorded_as_their_values(tmp_path, kind):
    from robot_control.runner import BagRecorder
    recorder = BagRecorder(tmp_path / 'x.mcap', 'c', 0.001, ('j',), ('j',))
    reference = ReferenceSample(np.zeros(1), np.zeros(1), np.zeros(1))
    odd = {'float32': np.array([1.5, 2.5], dtype=np.float32),
           'strided': np.array([1.5, 0.0, 2.5])[::2],
           'int64': np.array([3, 4])}[kind]
    for k in range(3):
        measurement = Measurement(k * 0.001, ('j',), np.full(1, k * 1.0), np.zeros(1),
                                  np.zeros(1), np.zeros(1), np.zeros(1), None)
        recorder.tick(measurement, reference, np.zeros(1),
                      {'e': odd if k == 2 else np.array([1.5, 2.5])})
    recorder.close()
    states = read_bag(tmp_path / 'x.mcap').topic('/c/state')
    expected = [1.5, 2.5] if kind != 'int64' else [3.0, 4.0]
    assert [list(m.message.position) for m in states] == [[1.5, 2.5]] * 2 + [expected]
    positions = [m.message.position[0] for m in read_bag(tmp_path / 'x.mcap')
                 .topic(msgs.TOPIC_JOINT_STATES)]
    assert positions == [0.0, 1.0, 2.0]


def test_an_int64_array_from_a_law_on_any_tick_is_recorded_as_its_values(tmp_path):
    """Issue 26: int64 has float64's size, so its bytes fit a float64 row -- as wrong
    numbers -- unless every tick's law arrays are checked, not one tick a chunk."""
    from robot_control.runner import BagRecorder
    recorder = BagRecorder(tmp_path / 'x.mcap', 'c', 0.001, ('j',), ('j',))
    reference = ReferenceSample(np.zeros(1), np.zeros(1), np.zeros(1))
    for k in range(20):
        measurement = Measurement(k * 0.001, ('j',), np.full(1, k * 1.0), np.zeros(1),
                                  np.zeros(1), np.zeros(1), np.zeros(1), None)
        state = {'e': np.array([k, k + 1]) if k in (7, 13) else np.array([0.5, 1.5])}
        command = np.array([2]) if k == 11 else np.zeros(1)
        recorder.tick(measurement, reference, command, state)
    recorder.close()
    contents = read_bag(tmp_path / 'x.mcap')
    states = {round(m.stamp_ns / 1e6): list(m.message.position)
              for m in contents.topic('/c/state')}
    assert states[7] == [7.0, 8.0] and states[13] == [13.0, 14.0] and states[8] == [0.5, 1.5]
    commands = {round(m.stamp_ns / 1e6): list(m.message.effort)
                for m in contents.topic(msgs.TOPIC_MOTOR_VOLTAGE)}
    assert commands[11] == [2.0] and commands[10] == [0.0]


@pytest.mark.parametrize('name', ['two_link_wall', 'two_link_task_circle',
                                  'flexible_state_feedback'])
def test_a_recorded_run_holds_every_tick_of_every_topic(tmp_path, name):
    bag = tmp_path / 'run.mcap'
    log = run(load_scenario(CONFIG / f'{name}.yaml'), 0.25, record=bag)
    contents = read_bag(bag)
    assert contents.summary and not contents.truncated and not contents.corrupt
    ticks = len(log.time)
    for topic, messages in contents.messages.items():
        stamps = [m.stamp_ns for m in messages]
        if topic in msgs.LATCHED_TOPICS:  # sent once, at the first tick's time
            assert stamps == [0], topic
            continue
        assert len(stamps) == ticks and stamps == sorted(stamps), topic
    states = contents.topic(msgs.TOPIC_JOINT_STATES)
    assert np.array_equal([m.message.position for m in states], log.position)


def _both_ways(tmp_path, n_of, piece: int | None = None, seed: int = 5) -> list[bytes]:
    """The same ticks written by a TickBagWriter here and by a TickBagProcess, ``piece``
    ticks at a time (default: a chunk's worth): both files' bytes."""
    samples = _samples()
    writer = TickBagWriter(tmp_path / 'here.mcap',
                           [TickTopic(t, FixedShapeMessage(m, s)) for t, m, s in samples],
                           period=0.001)
    n = n_of(writer.chunk_ticks)
    values = np.random.default_rng(seed).normal(size=(n, writer.n_values))
    times = np.arange(n) * 0.001
    process = TickBagProcess(tmp_path / 'process.mcap', samples, period=0.001)
    piece = piece or process.chunk_ticks
    for start in range(0, n, piece):  # (a piece is a chunk, or several, in both)
        writer.write_ticks(msgs.nanoseconds_array(times[start:start + piece]),
                           values[start:start + piece])
    writer.close()
    for start in range(0, n, piece):
        process.write_rows(list(times[start:start + piece]), values[start:start + piece]
                           .tobytes())
    process.close()
    return [(tmp_path / name).read_bytes() for name in ('here.mcap', 'process.mcap')]


def test_the_writer_process_writes_the_bytes_this_process_would(tmp_path):
    here, process = _both_ways(tmp_path, lambda chunk: 2 * chunk + 3)
    assert here == process and len(here) > 10_000


def test_stamps_of_a_chunk_are_the_stamps_of_each_tick():
    rng = np.random.default_rng(11)
    times = np.concatenate([np.arange(5000) * 0.001, rng.uniform(0, 700, 5000),
                            (np.arange(100) + 0.5) * 1e-9])  # half-nanosecond ties
    assert list(msgs.nanoseconds_array(list(times))) == [msgs.nanoseconds(t) for t in times]


def test_chunks_wrap_around_the_ring_to_the_writer_unchanged(tmp_path, monkeypatch):
    from robot_control import bag_blocks
    monkeypatch.setattr(bag_blocks._Ring, 'CAPACITY', 50_000)  # a few chunks: it wraps often
    monkeypatch.setattr(bag_blocks, '_spare', None)  # (a spare has a ring of its own size)
    here, process = _both_ways(tmp_path, lambda chunk: 25 * chunk + 11, piece=37, seed=8)
    assert here == process


def test_a_started_writer_process_is_the_one_the_next_bag_uses(tmp_path):
    from robot_control import bag_blocks
    bag_blocks.start_writer_process()
    spare = bag_blocks._spare
    bag_blocks.start_writer_process()  # idempotent: the same one
    assert spare is not None and bag_blocks._spare is spare
    bag = TickBagProcess(tmp_path / 'x.mcap', _samples(), period=0.001)
    assert bag._process.child is spare[0] and bag_blocks._spare is None
    bag.close()  # the bag is whole when close returns; the process leaves on its own
    assert read_bag(tmp_path / 'x.mcap').summary and spare[0].wait(10) == 0


def test_a_dead_writer_process_is_an_error_not_a_hang(tmp_path, monkeypatch):
    from robot_control import bag_blocks
    monkeypatch.setattr(bag_blocks._Ring, 'CAPACITY', 200_000)
    monkeypatch.setattr(bag_blocks, '_spare', None)
    bag = TickBagProcess(tmp_path / 'x.mcap', _samples(), period=0.001)
    bag._process.child.kill()
    bag._process.child.wait()
    rows = np.zeros((bag.chunk_ticks, 25)).tobytes()
    with pytest.raises(OSError, match='writer process ended'):
        for k in range(100):  # until the ring is full
            bag.write_rows([0.001 * k] * bag.chunk_ticks, rows)
    with pytest.raises(OSError):
        bag.close()


def test_rows_of_another_length_than_the_topics_are_a_recording_error(tmp_path):
    bag = TickBagProcess(tmp_path / 'x.mcap', _samples(), period=0.001)
    bag.write_rows([0.0, 0.001], np.zeros((2, 5)).tobytes())  # the topics hold 25 values
    with pytest.raises(OSError, match='values, the topics hold 25'):
        bag.close()


def test_a_forked_process_starts_its_own_writer_not_its_parents(tmp_path):
    from robot_control import bag_blocks
    bag_blocks.start_writer_process()
    parents = bag_blocks._spare
    assert parents is not None
    pid = os.fork()
    if pid == 0:  # the child: a bag of its own, through a writer of its own
        code = 1
        try:
            bag = TickBagProcess(tmp_path / 'child.mcap', _samples(), period=0.001)
            code = 0 if bag._process.child is not parents[0] else 2
            bag.close()
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    assert bag_blocks._spare is parents and parents[0].poll() is None  # still the parent's
    assert read_bag(tmp_path / 'child.mcap').summary
