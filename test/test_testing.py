"""robot_control.testing: a bag asserted to replay, its failure message, its counts, its plot."""

from pathlib import Path

import pytest
import yaml

from robot_control.bag import BagContents, RawBagWriter, iter_bag
from robot_control.controllers import JointPD, JointPID
from robot_control.errors import ConfigError
from robot_control.replay import build_controller
from robot_control.runner import run_parameters
from robot_control.scenario import load_scenario
from robot_control.testing import (BagReplayError, assert_bag_replays, bag_duration,
                                   record_bag)

from conftest import CONFIG, DATA
from test_replay import write_ticks

GOLDEN = DATA / 'golden_single_link_pd.mcap'
SINGLE_LINK = CONFIG / 'single_link_step.yaml'
STATE = '/joint_pd_controller/state'


def test_the_golden_bag_replays_commands_and_state_exactly(tmp_path):
    replayed = assert_bag_replays(GOLDEN, SINGLE_LINK, {'/motor_voltage': 1e-12, STATE: 0.0},
                                  output_dir=tmp_path)
    assert replayed.report.ticks == 500 and replayed.mismatches == {}
    assert replayed.plot is None and list(tmp_path.iterdir()) == []  # nothing written


def test_a_changed_gain_fails_naming_the_first_tick_topic_joint_values_and_time(tmp_path):
    document = yaml.safe_load(SINGLE_LINK.read_text())
    document['joint_pd_controller']['ros__parameters']['kp'] = [21.0]
    params = tmp_path / 'kp21.yaml'
    params.write_text(yaml.safe_dump(document))
    with pytest.raises(BagReplayError) as failure:
        assert_bag_replays(GOLDEN, params, {'/motor_voltage': 1e-9, STATE: 1e-9},
                           output_dir=tmp_path / 'out')
    lines = str(failure.value).splitlines()
    assert lines[0] == (f'{GOLDEN} does not replay through joint_pd_controller with {params} '
                        '(500 ticks replayed):')
    # the step reaches 0.5 rad at t = 0.1 s while q = 0: 21 * 0.5 V instead of 20 * 0.5 V
    assert lines[1] == ('  first difference on /motor_voltage at tick 100 (t=0.100000 s), '
                        'joint1: recorded 10, replayed 10.5 (|difference| 0.5 V > tolerance '
                        '1e-09)')
    assert lines[2].startswith(f'  first difference on {STATE} at tick 100 (t=0.100000 s), '
                               'voltage.0: recorded 10, replayed 10.5')
    plot = tmp_path / 'out' / 'golden_single_link_pd.replay.png'
    assert lines[-1] == f'  plot of the recorded and replayed values: {plot}'
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert failure.value.replayed.plot == plot
    assert isinstance(failure.value, AssertionError)  # pytest reports it as a failed assert


def test_the_first_differing_tick_is_named_not_the_largest(tmp_path):
    # the law commands 10 V at every tick; ticks 3 and 7 recorded 10.1 V and 10.5 V
    ticks = [(k, 0.0, 10.1 if k == 3 else 10.5 if k == 7 else 10.0) for k in range(10)]
    bag = write_ticks(tmp_path / 'two.mcap', ticks)
    with pytest.raises(BagReplayError) as failure:
        assert_bag_replays(bag, SINGLE_LINK, 0.01, output_dir=tmp_path,
                           allow={'missing_topics': 1})  # (no applied voltage in this bag)
    message = str(failure.value)
    assert 'first difference on /motor_voltage at tick 3 (t=0.003000 s), joint1: recorded ' \
        '10.1, replayed 10 (|difference| 0.1 V > tolerance 0.01)' in message
    assert '/motor_voltage: largest difference 0.5 V at tick 7' in message
    with pytest.raises(BagReplayError, match=r'missing topics: 1 \(allowed 0\)'):
        assert_bag_replays(bag, SINGLE_LINK, 1.0, output_dir=tmp_path)


def _drop(source: Path, target: Path, topic: str, stamps_ns: set[int]) -> Path:
    """``source`` rewritten without ``topic``'s messages of ``stamps_ns``."""
    contents = BagContents({}, False)
    with RawBagWriter(target) as writer:
        for message in iter_bag(source, contents):
            writer.add_topic(message.topic, message.msgtype)
            if not (message.topic == topic and message.stamp_ns in stamps_ns):
                writer.write_raw(message.topic, message.data, message.log_time_ns)
    return target


def test_a_bag_with_gaps_fails_loudly_unless_they_are_allowed(tmp_path):
    gappy = _drop(GOLDEN, tmp_path / 'gappy.mcap', '/motor_voltage', {200_000_000, 300_000_000})
    with pytest.raises(BagReplayError) as failure:
        assert_bag_replays(gappy, SINGLE_LINK, output_dir=tmp_path)
    message = str(failure.value)
    assert '(498 ticks replayed)' in message
    # the tick after each skipped one comes 2 ms after the last replayed: irregular steps
    assert '  the bag has gaps: skipped: 2 (allowed 0); irregular steps: 2 (allowed 0) -- ' \
        'pass allow={...} if they are expected' in message
    assert 'difference' not in message  # the ticks it replayed are exact
    with pytest.raises(BagReplayError, match=r'gaps: skipped: 2 \(allowed 1\) --'):
        assert_bag_replays(gappy, SINGLE_LINK, allow={'skipped': 1, 'irregular_steps': 2},
                           output_dir=tmp_path)
    allowed = {'skipped': 2, 'irregular_steps': 2}
    assert assert_bag_replays(gappy, SINGLE_LINK, allow=allowed).report.ticks == 498


def test_a_repeated_message_is_counted(tmp_path):
    repeated = tmp_path / 'repeated.mcap'  # the measurement of tick 5 written twice
    contents = BagContents({}, False)
    with RawBagWriter(repeated) as writer:
        for message in iter_bag(GOLDEN, contents):
            writer.add_topic(message.topic, message.msgtype)
            writer.write_raw(message.topic, message.data, message.log_time_ns)
            if message.topic == '/joint_states' and message.stamp_ns == 5_000_000:
                writer.write_raw(message.topic, message.data, message.log_time_ns)
    with pytest.raises(BagReplayError, match=r'gaps: repeated: 1 \(allowed 0\)'):
        assert_bag_replays(repeated, SINGLE_LINK, output_dir=tmp_path)
    assert_bag_replays(repeated, SINGLE_LINK, allow={'repeated': 1})


class DampedPD(JointPD):
    """A user's subclass: more damping than the base."""

    def update(self, measurement, reference, dt):
        return self.saturate(super().update(measurement, reference, dt)
                             - 0.02 * measurement.velocity)


def test_a_subclass_records_and_replays_its_own_bags_deterministically(tmp_path):
    first = record_bag(SINGLE_LINK, tmp_path / 'a.mcap', 0.15, controller=DampedPD)
    second = record_bag(SINGLE_LINK, tmp_path / 'b.mcap', 0.15, controller=DampedPD)
    assert first.read_bytes() == second.read_bytes()
    assert bag_duration(first, SINGLE_LINK) == pytest.approx(0.15)
    assert_bag_replays(first, SINGLE_LINK, {'/motor_voltage': 0.0, STATE: 0.0},
                       controller=DampedPD)
    with pytest.raises(BagReplayError) as failure:  # the base law does not damp as much
        assert_bag_replays(first, SINGLE_LINK, output_dir=tmp_path)
    assert 'through joint_pd_controller with' in str(failure.value)
    with pytest.raises(BagReplayError, match='through DampedPD \\(as joint_pd_controller\\)'):
        assert_bag_replays(GOLDEN, SINGLE_LINK, controller=DampedPD, output_dir=tmp_path)


def test_a_controller_already_built_is_reset_and_replayed(tmp_path):
    controller = build_controller(load_scenario(SINGLE_LINK))
    assert_bag_replays(GOLDEN, SINGLE_LINK, controller=None)
    assert_bag_replays(GOLDEN, controller)
    assert_bag_replays(GOLDEN, controller)  # again: it was reset, not left at t = 0.5 s
    changed = build_controller(run_parameters(load_scenario(SINGLE_LINK),
                                              controller={'kd': [0.01]}))
    with pytest.raises(BagReplayError, match='through joint_pd_controller \\(500 ticks'):
        assert_bag_replays(GOLDEN, changed, output_dir=tmp_path)


@pytest.mark.parametrize('kwargs, message', [
    ({'tolerance': -1.0}, 'tolerance of /motor_voltage: -1.0 must be a number >= 0'),
    ({'tolerance': {'/wrench': 1.0}}, "tolerance: cannot compare '/wrench'; replay compares "
     '/motor_voltage and /joint_pd_controller/state'),
    ({'tolerance': {STATE: 1.0}}, 'tolerance: give one for /motor_voltage too'),
    ({'allow': {'gaps': 1}}, "allow: unknown count 'gaps' (known: skipped, unpaired"),
    ({'allow': {'skipped': -1}}, "allow['skipped']: -1 must be a whole number >= 0"),
    ({'controller': JointPID}, 'configures joint_pd_controller (JointPD): the controller to '
     'build from it must be JointPD or a subclass of it'),
])
def test_bad_arguments_say_what_is_wrong(kwargs, message):
    with pytest.raises(ConfigError) as error:
        assert_bag_replays(GOLDEN, SINGLE_LINK, **kwargs)
    assert message in str(error.value)


def test_a_subclass_with_another_node_name_is_refused():
    class Renamed(JointPD):
        NODE_NAME = 'my_controller'
    with pytest.raises(ConfigError, match="Renamed.NODE_NAME is 'my_controller': a subclass "
                       'of JointPD runs as joint_pd_controller'):
        assert_bag_replays(GOLDEN, SINGLE_LINK, controller=Renamed)
