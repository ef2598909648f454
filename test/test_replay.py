r"""Bag replay: recorded measurements and references through the configured controller.

The golden bag ``test/data/golden_single_link_pd.mcap`` was made, from the repository root, by

    .venv/bin/robot-control run config/single_link_step.yaml --duration 0.5 \
        --record test/data/golden_single_link_pd.mcap

(the embedded runner is deterministic: the same command writes the same bytes).
``legacy_single_link_pd_before_urdf.mcap`` is that golden as it was before the bags carried
the URDF, /tf and the markers (issue 24): old bags must keep replaying. Rerun it when
the bag format or the single-link scenario changes on purpose. One golden bag per independent
joint scenario (notes 3-4) was made the same way, 0.3 s each:

    for s in pid_step pid_disturbance pid_ramp pid_windup flexible_motor_pd \
             flexible_load_pd flexible_state_feedback two_link_gravity_pd \
             two_link_computed_torque two_link_payload_robust two_link_task_circle \
             arm7_pose_target two_link_passivity two_link_payload_passivity_robust \
             two_link_payload_adaptive two_link_wall_impedance two_link_table_hybrid \
             two_link_push_admittance arm7_peg_in_hole; do
        .venv/bin/robot-control run config/$s.yaml --duration 0.3 \
            --record test/data/golden_$s.mcap
    done
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from robot_control import messages as msgs
from robot_control.bag import BagWriter
from robot_control.cli import main
from robot_control.controllers import JointPD
from robot_control.errors import BagError
from robot_control.replay import replay
from robot_control.runner import run, run_parameters
from robot_control.scenario import load_scenario
from robot_control.signals import Measurement, ReferenceSample

from conftest import CONFIG, DATA

GOLDEN = DATA / 'golden_single_link_pd.mcap'
SINGLE_LINK = CONFIG / 'single_link_step.yaml'
DESIRED = msgs.desired_topic('joint_pd_controller')
PERIOD_NS = 1_000_000


@pytest.fixture(scope='module')
def single_link():
    return load_scenario(SINGLE_LINK)


def expected_volts(q: float) -> float:
    """What the single-link PD of config/single_link_step.yaml commands (kp 20, kd 0)."""
    return float(np.clip(20.0 * (0.5 - q), -12.0, 12.0))


def write_ticks(path: Path, ticks, topics=(msgs.TOPIC_JOINT_STATES, DESIRED,
                                          msgs.TOPIC_MOTOR_VOLTAGE), only=None) -> Path:
    """Write the ticks in the order given, (k, q[, volts]) each, one message per topic.

    ``only`` maps a tick number to the topics it gets (the others are left out).
    """
    types = {msgs.TOPIC_JOINT_STATES: msgs.JOINT_STATE, DESIRED: msgs.JOINT_TRAJECTORY,
             msgs.TOPIC_MOTOR_VOLTAGE: msgs.JOINT_STATE}
    with BagWriter(path) as bag:
        for topic in topics:
            bag.add_topic(topic, types[topic])
        for tick in ticks:
            k, q = tick[:2]
            volts = tick[2] if len(tick) > 2 else expected_volts(q)
            time, ns = k * PERIOD_NS * 1e-9, k * PERIOD_NS
            measurement = Measurement(time, ('joint1',), np.array([q]), np.array([0.0]),
                                      np.array([0.05]), np.array([0.0]), np.zeros(1), None)
            reference = ReferenceSample(np.array([0.5]), np.zeros(1), np.zeros(1))
            body = {msgs.TOPIC_JOINT_STATES: msgs.joint_state(measurement),
                    DESIRED: msgs.desired_point(time, ('joint1',), reference),
                    msgs.TOPIC_MOTOR_VOLTAGE: msgs.voltages(time, ('joint1',), [volts])}
            for topic in (only or {}).get(k, topics):
                bag.write(topic, body[topic], ns)
    return path


def test_a_bag_from_before_the_urdf_and_tf_replays_exactly(single_link):
    """Issue 24: the bags now carry the URDF, /tf and the markers; one made before replays as
    it did, as the new golden does."""
    legacy = replay(DATA / 'legacy_single_link_pd_before_urdf.mcap', single_link, tolerance=1e-12)
    assert legacy.ok and legacy.ticks == 500
    new = replay(GOLDEN, single_link, tolerance=1e-12)
    assert new.ticks == legacy.ticks and new.ok


def test_golden_bag_replays_exactly(single_link, capsys):
    report = replay(GOLDEN, single_link, tolerance=1e-12)
    assert report.ok and report.ticks == 500
    assert report.largest_difference <= 1e-12
    assert set(report.differences) == {'/motor_voltage'}
    assert (report.skipped, report.duplicates, report.out_of_order) == ({}, {}, {})
    assert report.missing_topics == () and not report.truncated and report.irregular_steps == 0
    assert main(['replay', str(GOLDEN), '--params', str(SINGLE_LINK)]) == 0
    out = capsys.readouterr().out
    assert '/motor_voltage: largest difference 0 V at tick 0' in out
    assert 'skipped ticks: 0' in out and 'truncated: no' in out
    assert out.rstrip().endswith('within tolerance 1e-09')


def test_a_changed_gain_fails_naming_the_topic_and_the_difference(single_link, tmp_path,
                                                                  capsys):
    changed = run_parameters(single_link, controller={'kp': [21.0]})
    report = replay(GOLDEN, changed)
    assert not report.ok
    worst = report.differences['/motor_voltage']
    # the step reaches 0.5 rad at t = 0.1 s while q = 0: 21 * 0.5 - 20 * 0.5 volts
    assert worst.largest == pytest.approx(0.5)
    assert (worst.index, worst.time, worst.channel) == (100, pytest.approx(0.1), 'joint1')
    assert report.verdict() == ('beyond tolerance 1e-09: /motor_voltage differs by 0.5 V at '
                                'tick 100 (t=0.100000 s)')
    document = yaml.safe_load(SINGLE_LINK.read_text())
    document['joint_pd_controller']['ros__parameters']['kp'] = [21.0]
    params = tmp_path / 'kp21.yaml'
    params.write_text(yaml.safe_dump(document))
    assert main(['replay', str(GOLDEN), '--params', str(params)]) == 1
    out = capsys.readouterr().out
    assert 'beyond tolerance 1e-09: /motor_voltage differs by 0.5 V at tick 100' in out
    assert main(['replay', str(GOLDEN), '--params', str(params), '--tolerance', '0.6']) == 0
    assert 'within tolerance 0.6' in capsys.readouterr().out


def test_missing_topics_raise_a_bag_error_naming_them(single_link, tmp_path, capsys):
    path = write_ticks(tmp_path / 'states_only.mcap', [(k, 0.0) for k in range(5)],
                       topics=(msgs.TOPIC_JOINT_STATES,))
    with pytest.raises(BagError) as error:
        replay(path, single_link)
    text = str(error.value)
    assert 'no messages on /joint_pd_controller/desired, /motor_voltage' in text
    assert text.endswith('the bag holds /joint_states')
    assert main(['replay', str(path), '--params', str(SINGLE_LINK)]) == 2
    assert 'robot-control: error: ' in capsys.readouterr().err
    assert main(['replay', str(tmp_path / 'absent.mcap'), '--params', str(SINGLE_LINK)]) == 2
    assert 'no such bag' in capsys.readouterr().err
    assert main(['replay', str(GOLDEN), '--params', str(tmp_path / 'absent.yaml')]) == 2
    assert 'cannot read' in capsys.readouterr().err


def test_duplicate_out_of_order_and_incomplete_ticks_are_counted(single_link, tmp_path,
                                                                 capsys, monkeypatch):
    # tick 2 twice (the second copy, with a wrong command, must be dropped), 4 before 3
    ticks = [(0, 0.0), (1, 0.1), (2, 0.2), (2, 0.3, 99.0), (4, 0.4), (3, 0.35), (5, 0.45)]
    messy = write_ticks(tmp_path / 'messy.mcap', ticks)
    report = replay(messy, single_link)
    assert report.ok and report.ticks == 6 and report.largest_difference == 0.0
    each = {'/joint_states': 1, DESIRED: 1, '/motor_voltage': 1}
    # the second desired point of tick 2 is the same message again: a repeat, not a conflict
    assert report.duplicates == {'/joint_states': 1, '/motor_voltage': 1}
    assert report.repeats == {DESIRED: 1} and report.out_of_order == each
    assert report.skipped == {} and report.irregular_steps == 0
    assert main(['replay', str(messy), '--params', str(SINGLE_LINK)]) == 0
    out = capsys.readouterr().out
    assert 'duplicate stamps: 2 (/joint_states: 1, /motor_voltage: 1)' in out
    assert 'repeated messages (re-offers, dropped): 1 (/joint_pd_controller/desired: 1)' in out
    assert 'out-of-order stamps: 3 (/joint_states: 1, ' in out
    # tick 3 lacks its command and tick 4 its desired point: both skipped, and the controller
    # then sees a step of three periods, given as the stamps' difference
    gaps = write_ticks(tmp_path / 'gaps.mcap', [(k, 0.1 * k) for k in range(6)],
                       only={3: (msgs.TOPIC_JOINT_STATES, DESIRED),
                             4: (msgs.TOPIC_JOINT_STATES, msgs.TOPIC_MOTOR_VOLTAGE)})
    seen = []
    original = JointPD.update

    def spy(self, measurement, reference, dt):
        seen.append((measurement.time, dt))
        return original(self, measurement, reference, dt)

    monkeypatch.setattr(JointPD, 'update', spy)
    report = replay(gaps, single_link)
    monkeypatch.undo()
    assert report.ok and report.ticks == 4
    assert report.skipped == {'/motor_voltage': 1, DESIRED: 1} and report.irregular_steps == 1
    assert [dt for _, dt in seen] == [0.001, 0.001, 0.001, pytest.approx(0.003, abs=1e-15)]
    assert main(['replay', str(gaps), '--params', str(SINGLE_LINK)]) == 0
    assert 'skipped ticks: 2 (no /joint_pd_controller/desired: 1, no /motor_voltage: 1)' in \
        capsys.readouterr().out


def test_a_truncated_bag_replays_its_complete_part(single_link, tmp_path, capsys):
    data = GOLDEN.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * 0.6)])
    report = replay(cut, single_link, tolerance=1e-12)
    assert report.truncated and report.problem
    assert report.ok and 150 < report.ticks < 500
    # at most the one tick whose command sat in the lost chunk is left without it
    assert report.skipped_ticks <= 1
    assert main(['replay', str(cut), '--params', str(SINGLE_LINK)]) == 0
    out = capsys.readouterr().out
    assert f'truncated: yes, the reader stopped with {report.reader_problem}; replayed the ' \
        'complete part' in out
    assert out.rstrip().endswith('within tolerance 1e-09')


def test_two_link_wall_recorded_then_replayed(tmp_path, monkeypatch):
    scenario = load_scenario(CONFIG / 'two_link_wall.yaml')
    path = tmp_path / 'wall.mcap'
    log = run(scenario, 0.2, record=path)
    seen = []
    original = JointPD.update

    def spy(self, measurement, reference, dt):
        seen.append((measurement, dt))
        return original(self, measurement, reference, dt)

    monkeypatch.setattr(JointPD, 'update', spy)
    report = replay(path, scenario, tolerance=1e-12)
    assert report.ok and report.ticks == len(log.time) == 200
    assert report.missing_topics == () and report.skipped == {}
    # what the controller saw is what the runner gave it, time step included
    assert all(dt == 0.001 for _, dt in seen)
    replayed = [m for m, _ in seen]
    assert np.array_equal([m.wrench for m in replayed], log.wrench)
    assert np.array_equal([m.position for m in replayed], log.position)
    assert np.allclose([m.current for m in replayed], log.current, rtol=1e-12, atol=0.0)
    assert np.abs(np.array([m.time for m in replayed]) - log.time).max() < 1e-12
    assert np.abs(np.array(log.wrench)).max() > 0.1  # the tool does touch the wall


SCENARIO_GOLDENS = ['pid_step', 'pid_disturbance', 'pid_ramp', 'pid_windup',
                    'flexible_motor_pd', 'flexible_load_pd', 'flexible_state_feedback',
                    'two_link_gravity_pd', 'two_link_computed_torque', 'two_link_payload_robust',
                    'two_link_task_circle', 'arm7_pose_target', 'two_link_passivity',
                    'two_link_payload_passivity_robust', 'two_link_payload_adaptive',
                    'two_link_wall_impedance', 'two_link_table_hybrid', 'two_link_push_admittance',
                    'arm7_peg_in_hole']


# Laws designed with LAPACK at start-up: the state feedback's discrete pole placement
# (scipy's place_poles on expm's A_d) gives gains that differ in the last digits between numpy
# and scipy builds, which the closed loop carries to ~2e-9 V over 300 ticks (numpy 2.4.6,
# scipy 1.17.1 against the bag's recording). Every other law replays to 1e-12.
DESIGN_TOLERANCE = {'flexible_state_feedback': 1e-7}


@pytest.mark.parametrize('name', SCENARIO_GOLDENS)
def test_every_scenario_golden_bag_replays_through_its_controller(name):
    report = replay(DATA / f'golden_{name}.mcap', CONFIG / f'{name}.yaml',
                    tolerance=DESIGN_TOLERANCE.get(name, 1e-12))
    assert report.ticks == 300
    assert report.ok, report.lines()
