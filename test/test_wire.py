"""The raw per-tick messages: bytes equal to the full serializer's, readings equal to its
decoder's, and anything unusual left to rclpy (None)."""

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from robot_control import messages as msgs
from robot_control import wire
from robot_control.bag import message_definition
from robot_control.signals import Measurement, ReferenceSample

JOINT_STATE, WRENCH, TRAJECTORY, CLOCK = (msgs.JOINT_STATE, msgs.WRENCH_STAMPED,
                                          msgs.JOINT_TRAJECTORY, 'rosgraph_msgs/msg/Clock')


def serialize(msgtype: str, message: dict) -> bytes:
    return bytes(serialize_dynamic(msgtype, message_definition(msgtype))[msgtype](message))


def deserialize(msgtype: str, raw: bytes):
    return generate_dynamic(msgtype, message_definition(msgtype))[msgtype](raw)


def measurement(time: float, names: tuple[str, ...], rng) -> Measurement:
    n = len(names)
    return Measurement(time, names, rng.normal(size=n), rng.normal(size=n), rng.normal(size=n),
                       np.zeros(n), np.zeros(n), rng.normal(size=6))


@pytest.mark.parametrize('names', [('joint1',), ('a', 'bb', 'ccc'), ('shoulder_pitch',) * 7])
def test_encoded_ticks_equal_the_serializer_at_every_stamp(names):
    rng = np.random.default_rng(1)
    first = measurement(0.0, names, rng)
    encoder = wire.TickEncoder(JOINT_STATE, msgs.joint_state(first))
    for time in (0.001, 1.5, 12345.678901234):
        m = measurement(time, names, rng)
        values = wire.float64_bytes([m.position, m.velocity, m.effort])
        assert encoder.encode(msgs.nanoseconds(time), values) == \
            serialize(JOINT_STATE, msgs.joint_state(m))
    assert encoder.encode(0, values[:-8]) is None  # another number of values


def test_every_tick_message_encodes_as_the_serializer_does():
    rng = np.random.default_rng(2)
    m = measurement(0.25, ('j1', 'j2'), rng)
    reference = ReferenceSample(rng.normal(size=2), rng.normal(size=2), rng.normal(size=2))
    state = {'error': rng.normal(size=2), 'integral': rng.normal(size=2)}
    ns = msgs.nanoseconds(m.time)
    cases = [
        (WRENCH, msgs.wrench_stamped(m.time, 'ft_sensor', m.wrench), [m.wrench]),
        (JOINT_STATE, msgs.voltages(m.time, ('j1', 'j2'), m.effort, '/joint_pd_controller'),
         [m.effort]),
        (TRAJECTORY, msgs.desired_point(m.time, ('j1', 'j2'), reference),
         [reference.position, reference.velocity, reference.acceleration]),
        (JOINT_STATE, msgs.controller_state(m.time, state), list(state.values()))]
    for msgtype, sample, arrays in cases:
        encoder = wire.ShapedEncoder(msgtype)
        assert encoder.encode('shape', ns, arrays, lambda: sample) == serialize(msgtype, sample)
    assert wire.clock_bytes(ns) == serialize(CLOCK, {'clock': msgs.stamp(m.time)})


def test_a_shaped_encoder_follows_a_change_of_shape():
    encoder = wire.ShapedEncoder(JOINT_STATE)
    calls = []

    def sample(state):
        def make():
            calls.append(1)
            return msgs.controller_state(0.5, state)
        return make
    one = {'error': np.array([1.0])}
    two = {'error': np.array([1.0, 2.0])}
    renamed = {'voltage': np.array([1.0, 2.0])}
    assert encoder.encode(('error', 1), 500_000_000, [one['error']], sample(one)) == \
        serialize(JOINT_STATE, msgs.controller_state(0.5, one))
    # a length the key does not name is caught by the number of values
    assert encoder.encode(('error', 1), 500_000_000, [two['error']], sample(two)) == \
        serialize(JOINT_STATE, msgs.controller_state(0.5, two))
    # new names of the same length are caught by the key
    assert encoder.encode(('voltage', 2), 500_000_000, [renamed['voltage']],
                          sample(renamed)) == \
        serialize(JOINT_STATE, msgs.controller_state(0.5, renamed))
    assert len(calls) == 3
    # float32, int and strided values are converted to float64
    strided = np.array([1.0, 9.0, 2.0])[::2]
    assert wire.float64_bytes([np.array([1, 2]), np.float32([1.5]), strided]) == \
        np.array([1.0, 2.0, 1.5, 1.0, 2.0]).tobytes()


@pytest.mark.parametrize('names, frame', [(['joint1'], '/sim_bridge'), ([], ''),
                                          (['a', 'bb', 'ccc', 'dddd'], 'x')])
def test_joint_states_read_as_the_deserializer_reads_them(names, frame):
    rng = np.random.default_rng(3)
    n = len(names)
    message = {'header': {'stamp': {'sec': 12, 'nanosec': 345}, 'frame_id': frame},
               'name': names, 'position': rng.normal(size=n).tolist(), 'velocity': [],
               'effort': rng.normal(size=n).tolist()}
    raw = serialize(JOINT_STATE, message)
    reading = wire.read_joint_state(raw)
    expected = deserialize(JOINT_STATE, raw)
    assert reading is not None
    assert (reading.header.stamp.sec, reading.header.stamp.nanosec, reading.header.frame_id) \
        == (12, 345, frame) == (expected.header.stamp.sec, expected.header.stamp.nanosec,
                                 expected.header.frame_id)
    assert reading.name == list(expected.name) == names
    for field in ('position', 'velocity', 'effort'):
        assert np.array_equal(getattr(reading, field), np.asarray(getattr(expected, field)))
        assert getattr(reading, field).flags.writeable
    assert msgs.stamp_ns(reading.header.stamp) == 12_000_000_345


def test_a_wrench_reads_as_the_deserializer_reads_it():
    values = np.arange(1.0, 7.0) * 0.1
    raw = serialize(WRENCH, msgs.wrench_stamped(0.002, 'tool_ft', values))
    reading = wire.read_wrench_stamped(raw)
    assert reading is not None and reading.header.frame_id == 'tool_ft'
    assert msgs.stamp_ns(reading.header.stamp) == 2_000_000
    assert np.array_equal(msgs.wrench_vector(reading), values)


def test_what_the_readers_cannot_read_is_left_to_rclpy():
    raw = serialize(JOINT_STATE, msgs.voltages(0.1, ['joint1'], [1.0], '/c'))
    assert wire.read_joint_state(raw[:-4]) is None  # truncated
    assert wire.read_joint_state(b'\x00\x00' + raw[2:]) is None  # big-endian CDR
    assert wire.read_joint_state(raw[:4]) is None
    wrench = serialize(WRENCH, msgs.wrench_stamped(0.0, 'f', np.zeros(6)))
    assert wire.read_wrench_stamped(wrench[:-1]) is None
