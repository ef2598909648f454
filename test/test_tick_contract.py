"""The per-tick contract, pure: which command sim_bridge takes, ticks gathered by stamp, and a
PID that knows when its output was not applied (no ROS needed)."""

import numpy as np
import pytest

from robot_control import messages as msgs
from robot_control.controllers import JointPID
from robot_control.runner import run, run_parameters
from robot_control.scenario import load_scenario
from robot_control.signals import Measurement, ReferenceSample
from robot_control.ticks import TickAssembler
from sim_bridge.command_gate import ANSWER, IGNORE, REFUSE, CommandGate
from sim_bridge.plant import Plant

from conftest import CONFIG

MS = 1_000_000


def test_lockstep_takes_only_the_answer_to_the_pending_stamp():
    gate = CommandGate(lockstep=True)
    gate.offered(0)
    # unstamped messages, late answers, repeats: none steps the simulation
    assert gate.decide(0, '', 0).reason == 'unstamped' and gate.owner is None
    assert gate.decide(0, '/pid', 0).action == ANSWER and gate.owner == '/pid'
    assert not gate.waiting
    assert gate.decide(0, '/pid', 0).action == IGNORE  # re-sent answer
    gate.offered(MS)
    assert gate.decide(5 * MS, '/pid', MS).action == IGNORE  # answers nothing pending
    assert gate.decide(MS, '/pid', MS).action == ANSWER
    assert gate.ignored == {'unstamped': 1, 'repeated answer': 1,
                            'stamp answers no pending measurement': 1}


def test_a_second_source_is_refused_and_named_and_a_release_hands_over():
    gate = CommandGate(lockstep=True)
    gate.offered(0)
    assert gate.decide(0, '/a', 0).action == ANSWER
    gate.offered(MS)
    verdict = gate.decide(MS, '/b', MS)
    assert verdict.action == REFUSE
    assert verdict.reason == ('/b answers the same measurement as /a (which owns the drives): '
                              'two controllers')
    assert gate.waiting  # the refused answer did not count
    assert gate.decide(5 * MS, '/stray', MS).reason.startswith('/stray publishes while /a')
    assert gate.refused_count == 2
    assert gate.release() == '/a'
    # /b was refused while /a owned the drives: on standby, it does not take them over
    standby = gate.decide(MS, '/b', MS)
    assert standby.action == REFUSE and 'on standby' in standby.reason and gate.waiting
    assert gate.owner is None
    assert gate.hand_to('/b') is None  # explicitly: sim_bridge's active_controller
    assert gate.decide(MS, '/b', MS).action == ANSWER and gate.owner == '/b'


def test_the_owner_restarted_takes_the_drives_again_but_a_switched_out_one_does_not():
    gate = CommandGate(lockstep=True)
    gate.offered(0)
    assert gate.decide(0, '/a', 0).action == ANSWER
    gate.release()  # /a was killed; its restart has the same name and was never refused
    gate.offered(MS)
    assert gate.decide(MS, '/a', MS).action == ANSWER
    assert gate.hand_to('/b') == '/a'
    gate.offered(2 * MS)
    # switched out: on standby, its answers ignored (counted, not a second controller)
    assert gate.decide(2 * MS, '/a', 2 * MS).reason == 'standby'
    assert gate.decide(2 * MS, '/c', 2 * MS).action == REFUSE  # assigned to /b alone
    assert gate.decide(2 * MS, '/b', 2 * MS).action == ANSWER
    assert gate.hand_to('') == '/b'
    gate.offered(3 * MS)
    assert gate.decide(3 * MS, '/b', 3 * MS).action == REFUSE
    assert gate.decide(3 * MS, '/c', 3 * MS).action == ANSWER  # '' = the first to answer


def test_reset_forgets_the_owner_and_every_earlier_answer():
    gate = CommandGate(lockstep=True)
    gate.offered(7 * MS)
    gate.decide(7 * MS, '/a', 7 * MS)
    gate.reset()
    gate.offered(0)
    assert gate.decide(7 * MS, '/a', 0).action == IGNORE  # the answer from before the reset
    assert gate.decide(0, '/b', 0).action == ANSWER


def test_realtime_takes_the_newest_command_never_one_from_the_future():
    gate = CommandGate(lockstep=False)
    assert gate.decide(0, '', MS).action == ANSWER and gate.answered_ns == MS  # unstamped: now
    gate.release()
    assert gate.decide(3 * MS, '/a', 2 * MS).action == IGNORE
    assert gate.decide(2 * MS, '/a', 2 * MS).action == ANSWER
    assert gate.decide(1 * MS, '/a', 3 * MS).action == IGNORE  # older than the one held
    assert gate.decide(3 * MS, '/a', 4 * MS).action == ANSWER
    assert gate.ignored == {'stamp in the future': 1, 'not newer than the last command': 1}


def test_ticks_are_answered_complete_whatever_the_order_of_their_parts():
    ticks = TickAssembler(('joint_states', 'applied', 'wrench'))
    assert ticks.add('joint_states', MS, 'q1') is None
    assert ticks.add('wrench', 2 * MS, 'w2') is None
    assert ticks.add('applied', MS, 'v1') is None
    assert ticks.add('wrench', MS, 'w1') == {'joint_states': 'q1', 'applied': 'v1',
                                             'wrench': 'w1'}
    assert ticks.add('applied', 3 * MS, 'v3') is None
    ticks.add('joint_states', 3 * MS, 'q3')
    assert ticks.add('wrench', 3 * MS, 'w3') is not None
    assert ticks.dropped == 1  # tick 2 never completed and was overtaken
    for k in range(100):  # a part that never comes does not grow memory
        ticks.add('joint_states', (10 + k) * MS, k)
    assert len(ticks._ticks) <= 65


def _measurement(t: float, q: float, applied: float) -> Measurement:
    return Measurement(t, ('joint1',), np.array([q]), np.zeros(1), np.zeros(1), np.zeros(1),
                       np.array([applied]), None)


def test_pid_freezes_its_integral_while_the_drive_overrides_it():
    plant = Plant({'robot': 'single_link', 'gravity': False})
    pid = JointPID(plant.description, {'k_p': [0.003], 'k_d': [0.0001], 'k_i': [0.01]})
    reference = ReferenceSample(np.array([0.2]), np.zeros(1), np.zeros(1))
    volts = pid.step(_measurement(0.0, 0.0, 0.0), reference, 0.001)
    integral = pid.integral.copy()
    assert integral[0] > 0 and pid.last_state['overridden'][0] == 0.0
    # an e-stop: the drive applied 0 V instead of what the PID asked; the integral holds
    for k in range(1, 50):
        pid.step(_measurement(0.001 * k, 0.0, 0.0), reference, 0.001)
        assert pid.last_state['overridden'][0] == 1.0
    assert pid.integral == pytest.approx(integral, abs=0.0)
    # the drive follows again: integration resumes from where it was, and the PID joins its
    # reference from where the joint is (it was re-anchored every tick of the stop): no kick
    pid.step(_measurement(0.05, 0.0, float(pid._last_output[0])), reference, 0.001)
    assert pid.last_state['overridden'][0] == 0.0 and pid.integral[0] > integral[0]
    assert pid.resumes == 49 and abs(pid.last_state['error'][0]) < 1e-5  # one tick in
    joined = [pid.step(_measurement(0.05 + 0.001 * k, 0.0, float(pid._last_output[0])),
                       reference, 0.001) for k in range(1, int(pid.RESUME_SECONDS / 0.001) + 2)]
    assert pid.resumed is None and pid.last_state['error'][0] == pytest.approx(0.2 * pid.gear[0])
    assert max(abs(float(v[0])) for v in joined) < abs(float(volts[0])) * 50


def test_a_current_limited_drive_counts_as_an_override_in_the_embedded_runner():
    scenario = load_scenario(CONFIG / 'pid_windup.yaml')
    limited = run_parameters(scenario, sim={'current_limit': 1.0})
    states = []
    run(limited, 0.3, on_tick=lambda plant, controller, k: states.append(
        dict(controller.last_state)))
    overridden = [s['overridden'][0] for s in states[1:]]
    assert 0 < sum(overridden) < len(overridden)  # while the 1 A limit bites, and only then


def test_every_per_tick_message_carries_the_measurement_stamp():
    names = ('joint1',)
    time = 0.123456789
    assert msgs.voltages(time, names, [1.5], '/pid')['header'] == {
        'stamp': {'sec': 0, 'nanosec': 123456789}, 'frame_id': '/pid'}
    state = msgs.controller_state(time, {'error': np.array([0.1]), 'integral': np.array([2.0])})
    assert state['name'] == ['error.0', 'integral.0'] and state['position'] == [0.1, 2.0]
    assert msgs.stamp_ns(state['header']['stamp']) == 123456789


def test_the_observer_corrects_its_prediction_by_what_the_drive_really_applied():
    from robot_control.controllers import StateFeedbackController
    from robot_control.runner import build
    plant, controller = build(load_scenario(CONFIG / 'flexible_state_feedback.yaml'))
    assert isinstance(controller, StateFeedbackController)
    reference = controller.reference(0.2)
    first = plant.measure()
    volts = controller.step(first, reference, 0.001)
    assert volts[0] != 0.0
    predicted = controller.observer.x_hat.copy()  # assumes `volts` is applied over [0, dt)
    plant.hold_zero()  # an e-stop: the drive applies 0 V instead
    plant.step()
    second = plant.measure()
    assert second.voltage[0] == 0.0
    controller.step(second, reference, 0.001)
    du = (0.0 - volts[0]) * controller.flex.torque_per_volt
    expected = predicted + controller.observer.B_d[:, 0] * du
    used = [controller.last_state[k][0] for k in ('theta_l', 'theta_l_dot', 'theta_m',
                                                   'theta_m_dot')]
    assert used == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert controller.last_state['overridden'][0] == 1.0


def test_the_plant_time_is_the_float_its_stamp_gives_back():
    times = np.concatenate([np.arange(5000) * 1e-3, np.random.default_rng(1).uniform(0, 1e4,
                                                                                     5000)])
    assert all(msgs.stamped_seconds(t) == msgs.seconds(msgs.stamp(t)) for t in times)
