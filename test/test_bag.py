"""Bags: ROS 2 MCAP that rosbags opens; determinism; a truncated bag is still readable."""

import numpy as np
import pytest

from robot_control import messages as msgs
from robot_control.bag import read_bag
from robot_control.runner import run, run_parameters
from robot_control.scenario import load_scenario

from conftest import CONFIG


@pytest.fixture(scope='module')
def scenario():
    return load_scenario(CONFIG / 'two_link_wall.yaml')


def raw_messages(path):
    from mcap.reader import make_reader
    with open(path, 'rb') as stream:
        return [(c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
                for _, c, m in make_reader(stream).iter_messages()]


def test_bag_opens_in_rosbags_with_jazzy_types(tmp_path, scenario):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    path = tmp_path / 'run.mcap'
    log = run(scenario, 0.2, record=path)
    ticks = len(log.time)
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        last = None
        for connection, timestamp, raw in reader.messages():
            if connection.topic == msgs.TOPIC_JOINT_STATES:
                last = (timestamp, reader.deserialize(raw, connection.msgtype))
    assert counts == {'/joint_states': ticks, '/motor_voltage': ticks, '/wrench': ticks,
                      '/joint_pd_controller/desired': ticks, '/joint_pd_controller/state': ticks,
                      '/sim_bridge/applied_voltage': ticks}
    assert types['/wrench'] == msgs.WRENCH_STAMPED
    timestamp, message = last
    assert timestamp == msgs.nanoseconds(log.time[-1])  # sim time, not wall time
    assert list(message.name) == ['joint1', 'joint2']
    assert np.allclose(message.position, log.position[-1])


def test_two_runs_give_identical_bags(tmp_path, scenario):
    noisy = run_parameters(scenario, sim={'encoder_noise_counts': 1.0, 'current_noise': 0.01,
                                          'seed': 7})
    first, second, third = tmp_path / 'a.mcap', tmp_path / 'b.mcap', tmp_path / 'c.mcap'
    run(noisy, 0.3, record=first)
    run(noisy, 0.3, record=second)
    run(run_parameters(noisy, sim={'seed': 8}), 0.3, record=third)
    assert raw_messages(first) == raw_messages(second)
    assert first.read_bytes() == second.read_bytes()
    assert raw_messages(first) != raw_messages(third)


def test_truncated_bag_keeps_every_complete_message(tmp_path, scenario):
    path = tmp_path / 'whole.mcap'
    run(scenario, 0.5, record=path)
    whole = read_bag(path)
    assert not whole.truncated
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * 0.6)])
    partial = read_bag(cut)
    assert partial.truncated and partial.problem
    n_whole = len(whole.topic(msgs.TOPIC_JOINT_STATES))
    n_partial = len(partial.topic(msgs.TOPIC_JOINT_STATES))
    assert 0.3 * n_whole < n_partial < n_whole
    # what survives is exactly the head of the full recording
    for a, b in zip(partial.topic(msgs.TOPIC_JOINT_STATES), whole.topic(msgs.TOPIC_JOINT_STATES)):
        assert a.log_time_ns == b.log_time_ns and list(a.message.position) == \
            list(b.message.position)
