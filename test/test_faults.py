"""Fault campaign without ROS: a non-finite measurement never reaches a law, and a diverging
simulation is latched as a fault with zero volts -- never silently reset by MuJoCo."""

import dataclasses

import numpy as np
import pytest

from robot_control.bag import read_bag
from robot_control.cli import main
from robot_control.controllers.base import Controller
from robot_control.runner import build, run, run_parameters
from robot_control.scenario import load_scenario

from conftest import CONFIG

DT = 0.001


def _diverging():
    """A lab blunder that blows MuJoCo up: a stiff joint spring at a 1 ms physics step."""
    return run_parameters(load_scenario(CONFIG / 'flexible_motor_pd.yaml'),
                          sim={'physics_step': 0.001, 'flexible.stiffness': 1e5})


@pytest.mark.parametrize('field', ['position', 'velocity', 'effort', 'voltage'])
def test_a_non_finite_measurement_holds_the_output_then_zero_and_leaves_the_law_alone(field):
    plant, controller = build(load_scenario(CONFIG / 'pid_step.yaml'))
    for _ in range(150):  # into the step response, with an integral built up
        measurement = plant.measure()
        plant.command(controller.step(measurement, controller.reference(measurement.time), DT))
        plant.step()
    held = controller.step(measurement, controller.reference(measurement.time), DT)
    integral = controller.integral.copy()
    bad = dataclasses.replace(measurement, **{field: np.full_like(
        getattr(measurement, field), np.nan if field != 'voltage' else np.inf)})
    # the plant vouches for its own measurements only: a copy is checked again
    assert measurement.known_finite and not bad.known_finite
    outputs = [controller.step(bad, controller.reference(bad.time), DT)
               for _ in range(Controller.FAULT_HOLD_TICKS + 3)]
    assert all(np.array_equal(o, held) for o in outputs[:Controller.FAULT_HOLD_TICKS])
    assert all(np.array_equal(o, np.zeros(1)) for o in outputs[Controller.FAULT_HOLD_TICKS:])
    assert np.array_equal(controller.integral, integral)  # the law never saw it
    assert controller.measurement_faults == Controller.FAULT_HOLD_TICKS + 3
    assert f'non-finite {field}' in controller.fault and 'zero volts' in controller.fault
    reference = controller.reference(measurement.time)
    expected = controller.__class__(controller.robot, controller.values)
    expected.integral, expected.derivative = integral, controller.derivative
    expected._filter_primed, expected._last_output = True, controller._last_output
    assert np.array_equal(controller.step(measurement, reference, DT),
                          expected.step(measurement, reference, DT))
    assert controller.fault == ''


def test_a_diverging_simulation_is_latched_with_zero_volts_and_never_reset(tmp_path):
    plant, controller = build(_diverging())
    for _ in range(500):
        measurement = plant.measure()
        plant.command(controller.step(measurement, controller.reference(measurement.time), DT))
        plant.step()
        if plant.fault:
            break
    assert 'diverged at t=0.05' in plant.fault and 'bad qacc' in plant.fault
    assert measurement.known_finite and not plant.measure().known_finite  # checked again
    frozen = plant.time
    assert frozen > 0.04  # MuJoCo's automatic reset would have sent it back to t = 0
    plant.command(np.array([5.0]))
    assert np.array_equal(plant._command, np.zeros(1))  # zero volts while latched
    plant.step()
    assert plant.time == frozen  # no more steps
    plant.reset()  # only an explicit reset clears it
    assert plant.fault == '' and plant.time == 0.0
    assert not plant.measure().known_finite  # (a state set by hand: MuJoCo has not checked it)
    plant.step()
    assert plant.measure().known_finite


def test_the_run_stops_at_the_fault_keeps_the_bag_and_the_cli_says_so(tmp_path, capsys):
    bag = tmp_path / 'fault.mcap'
    log = run(_diverging(), 0.5, record=bag)
    assert log.fault and 0 < log.ticks < 500
    contents = read_bag(bag)
    assert contents.summary and not contents.truncated
    assert len(contents.topic('/joint_states')) == log.ticks
    config = tmp_path / 'diverging.yaml'
    text = (CONFIG / 'flexible_motor_pd.yaml').read_text()
    config.write_text(text.replace('physics_step: 0.0001', 'physics_step: 0.001')
                      .replace('stiffness: 500.0', 'stiffness: 100000.0'))
    assert main(['run', str(config), '--duration', '0.5']) == 1
    out = capsys.readouterr()
    assert f'stopped after {log.ticks} of 500 ticks' in out.out
    assert 'fault: the simulation diverged' in out.err
