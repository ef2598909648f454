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
                      '/sim_bridge/applied_voltage': ticks, '/tf': ticks,
                      '/sim_bridge/wrench_marker': ticks, '/robot_description': 1,
                      '/sim_bridge/plant_description': 1, '/tf_static': 1,
                      '/sim_bridge/environment': 1}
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


def _rosbag2_metadata(path):
    """The bag's rosbag2 metadata record, parsed (the YAML ros2 bag info reads)."""
    import yaml
    from mcap.reader import make_reader
    with open(path, 'rb') as stream:
        records = [m for m in make_reader(stream).iter_metadata() if m.name == 'rosbag2']
    assert len(records) == 1
    return yaml.safe_load(records[0].metadata['serialized_metadata'])


def _counts(metadata):
    return {t['topic_metadata']['name']: (t['topic_metadata']['type'], t['message_count'])
            for t in metadata['topics_with_message_count']}


def test_every_writer_leaves_rosbag2_metadata_with_the_distro_and_true_counts(tmp_path,
                                                                              scenario):
    from robot_control.bag import BagWriter, RawBagWriter, recover_bag
    embedded = tmp_path / 'embedded.mcap'
    run(scenario, 0.05, record=embedded)  # (the block writer)
    metadata = _rosbag2_metadata(embedded)
    assert metadata['ros_distro'] == 'jazzy' and metadata['version'] == 9
    assert metadata['message_count'] == 8 * 50 + 4  # 8 per-tick topics, 4 latched
    assert _counts(metadata)[msgs.TOPIC_JOINT_STATES] == (msgs.JOINT_STATE, 50)
    assert metadata['duration']['nanoseconds'] == 49_000_000
    for writer_class in (BagWriter, RawBagWriter):
        path = tmp_path / f'{writer_class.__name__}.mcap'
        with writer_class(path) as writer:
            writer.add_topic('/a', msgs.JOINT_STATE)
            writer.add_topic('/b', msgs.JOINT_STATE)
            for k, topic in enumerate(['/a', '/b', '/a']):
                message = msgs.voltages(0.001 * (k + 2), ('j',), np.zeros(1), '/c')
                if writer_class is BagWriter:
                    writer.write(topic, message, 1_000_000 * (k + 2))
                else:
                    writer.write_raw(topic, bytes(_cdr(message)), 1_000_000 * (k + 2))
        metadata = _rosbag2_metadata(path)
        assert _counts(metadata) == {'/a': (msgs.JOINT_STATE, 2), '/b': (msgs.JOINT_STATE, 1)}
        assert (metadata['starting_time']['nanoseconds_since_epoch'],
                metadata['duration']['nanoseconds']) == (2_000_000, 2_000_000)
    crashed = tmp_path / 'crashed.mcap'  # the chunks, no summary: what kill -9 leaves
    crashed.write_bytes(embedded.read_bytes()[:int(embedded.stat().st_size * 0.7)])
    written, _ = recover_bag(crashed, tmp_path / 'recovered.mcap')
    metadata = _rosbag2_metadata(tmp_path / 'recovered.mcap')
    assert metadata['message_count'] == written > 0 and metadata['ros_distro'] == 'jazzy'


def _cdr(message):
    from mcap_ros2._dynamic import serialize_dynamic

    from robot_control.bag import message_definition
    return serialize_dynamic(msgs.JOINT_STATE, message_definition(msgs.JOINT_STATE))[
        msgs.JOINT_STATE](message)
