"""Controller switching, embedded (issue 24, item 6): PID -> computed torque mid-move and back.

The oracle is the incoming law itself: at each switch the voltage steps by no more than one
tick of that law changes it when it runs alone (its largest tick-to-tick change over the same
stretch of the move), and the tracking error stays at the level either law holds alone -- no
transient from a stale integral, a stale reference or a voltage kick.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from robot_control.errors import ConfigError
from robot_control.runner import run
from robot_control.scenario import load_scenario, parse_scenario
from robot_control.switching import Switch, schedule

CONFIG = Path(__file__).resolve().parent.parent / 'config' / 'two_link_switch.yaml'
PID, CT = '/joint_pid_controller', '/inverse_dynamics_controller'
DURATION = 1.4
DT = 0.001


def _alone(scenario, name: str):
    """The scenario with only the controller ``name`` (no switches)."""
    sim = {k: v for k, v in scenario.sim.items()
           if not k.startswith('switch.') and k != 'active_controller'}
    return run(replace(scenario, sim=sim, controller_name=name,
                       controller=scenario.controllers[name], controllers={}), DURATION)


@pytest.fixture(scope='module')
def runs():
    scenario = load_scenario(CONFIG)
    return (run(scenario, DURATION), _alone(scenario, 'joint_pid_controller'),
            _alone(scenario, 'inverse_dynamics_controller'))


def _error(log) -> np.ndarray:
    a = log.arrays()
    return np.abs(a['position'] - a['desired'])


def _steps(log) -> np.ndarray:
    """|u_k - u_k-1| per tick (the largest over the motors), index k - 1."""
    return np.abs(np.diff(log.arrays()['command'], axis=0)).max(axis=1)


def test_the_schedule_switches_at_the_first_tick_at_or_after_each_time(runs):
    switched, _, _ = runs
    assert switched.switches == [(0.5, PID, CT), (1.0, CT, PID)]
    commands = {name: np.array(c) for name, c in switched.commands.items()}
    applied = switched.arrays()['command']
    # the owner's answers are what the drives take; the other law answers every tick too
    assert np.array_equal(applied[:500], commands[PID][:500])
    assert np.array_equal(applied[500:1000], commands[CT][500:1000])
    assert np.array_equal(applied[1000:], commands[PID][1000:])


def test_before_the_first_switch_the_run_is_the_owners_alone(runs):
    switched, pid, _ = runs
    assert np.abs(switched.arrays()['command'][:500] - pid.arrays()['command'][:500]).max() \
        <= 1e-12


@pytest.mark.parametrize('tick, incoming', [(500, 'ct'), (1000, 'pid')])
def test_the_voltage_steps_no_more_than_one_tick_of_the_incoming_law(runs, tick, incoming):
    switched, pid, ct = runs
    alone = {'pid': pid, 'ct': ct}[incoming]
    # one tick of the incoming law, running alone over the same stretch of the move
    one_tick = _steps(alone)[tick - 200:tick + 200].max()
    steps = _steps(switched)
    assert steps[tick - 1] <= one_tick  # the switch itself (measured: 0 V, bumpless)
    assert steps[tick - 1:tick + 50].max() <= one_tick  # and the ticks after it


@pytest.mark.parametrize('tick', [500, 1000])
def test_the_tracking_error_has_no_transient_at_a_switch(runs, tick):
    switched, pid, ct = runs
    window = slice(tick, tick + 400)
    either = max(_error(pid)[window].max(), _error(ct)[window].max())
    assert _error(switched)[window].max() <= 1.5 * either


def test_the_incoming_law_first_answers_the_voltage_the_drives_applied(runs):
    """Handed the drives, a law's first answer is the voltage applied over the last period
    (the PID's integral takes the difference; computed torque carries it, fading)."""
    switched, _, _ = runs
    applied = switched.arrays()['command']
    commands = {name: np.array(c) for name, c in switched.commands.items()}
    for tick, incoming in ((500, CT), (1000, PID)):
        assert np.abs(commands[incoming][tick] - applied[tick - 1]).max() < 1e-12
        # on standby it answered otherwise (its answer was not applied)
        assert np.abs(commands[incoming][tick - 1] - applied[tick - 1]).max() > 1e-6


@pytest.mark.parametrize('law, gains', [
    ('joint_pid_controller', {'k_p': [0.003], 'k_d': [1e-5], 'k_i': [0.05]}),
    ('inverse_dynamics_controller', {}),
])
def test_an_activated_law_answers_the_applied_voltage_first(law, gains):
    """JointPID: the integral takes the difference; a law without one carries it as a
    transfer offset that is gone TRANSFER_SECONDS later."""
    from robot_control.controllers import CONTROLLERS
    from robot_control.signals import ReferenceSample
    from sim_bridge.plant import Plant
    plant = Plant({'robot': 'two_link_arm'})
    controller = CONTROLLERS[law](plant.description, gains)
    n = plant.description.n_joints
    hold = ReferenceSample(np.zeros(n), np.zeros(n), np.zeros(n))
    controller.step(plant.measure(), hold, DT)
    plant.step()
    controller.activate()
    applied = np.array([1.25, -0.5])
    measurement = replace(plant.measure(), voltage=applied)
    assert np.abs(controller.step(measurement, hold, DT) - applied).max() < 1e-12
    assert controller.switches == 1
    later = replace(measurement, time=measurement.time + controller.TRANSFER_SECONDS)
    controller.step(later, hold, DT)
    assert controller.transfer is None


@pytest.mark.parametrize('sim, message', [
    ({}, 'names the one that owns the drives at t = 0'),
    ({'active_controller': '/joint_pd_controller'}, "it names 'joint_pd_controller'"),
    ({'active_controller': '/joint_pid_controller', 'switch': {'at': [1.0], 'to': ['/x']}},
     'switch.to names /x, which has no section'),
    ({'active_controller': '/joint_pid_controller',
      'switch': {'at': [1.0, 2.0], 'to': ['/joint_pid_controller']}},
     'switch.at has 2 times and switch.to 1 nodes'),
    ({'active_controller': '/joint_pid_controller',
      'switch': {'at': [2.0, 1.0], 'to': ['/joint_pid_controller', '/gravity_pd_controller']}},
     'switch.at must ascend'),
])
def test_a_schedule_that_cannot_run_is_refused_before_the_run(sim, message):
    document = {'sim_bridge': {'ros__parameters': {'robot': 'two_link_arm', **sim}},
                'joint_pid_controller': {'ros__parameters': {}},
                'gravity_pd_controller': {'ros__parameters': {}}}
    with pytest.raises(ConfigError, match=message.replace('(', r'\(').replace(')', r'\)')):
        parse_scenario(document)


def test_a_switch_is_due_at_the_first_tick_at_or_after_its_time():
    switch = schedule({'switch.at': [1.0], 'switch.to': ['inverse_dynamics_controller']})[0]
    assert switch == Switch(1.0, CT)
    assert switch.due(0.9999999999999999) and switch.due(1.0) and not switch.due(0.999)
