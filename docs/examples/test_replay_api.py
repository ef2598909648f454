"""Pattern 1: assert that a bag replays -- robot_control.testing.assert_bag_replays.

Run with ``pytest docs/examples/test_replay_api.py``. Each test records a short run with the
embedded runner (in a real package the bags are recorded once and kept, see
bag_folder/) and asserts on it: the bag replays through the controller its parameter
file configures; a changed gain fails, naming the first differing tick; a controller subclass
and a controller already built replay too. (A bag with gaps -- skipped, unpaired or repeated
ticks -- fails unless they are allowed: ``allow={'skipped': 1}``.)
"""

import pytest

from robot_control.controllers import JointPD
from robot_control.testing import BagReplayError, assert_bag_replays, record_bag

PARAMS = '''\
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
joint_pd_controller:
  ros__parameters:
    kp: [20.0]
    kd: [0.0]
    reference:
      type: step
      amplitude: [0.5]
      start_time: 0.02
'''


@pytest.fixture
def recorded(tmp_path):
    """A parameter file and the 0.05 s bag recorded with it: (bag, params)."""
    params = tmp_path / 'step.yaml'
    params.write_text(PARAMS)
    return record_bag(params, tmp_path / 'step.mcap', 0.05), params


def test_a_bag_replays_through_the_controller_of_its_parameter_file(recorded):
    bag, params = recorded
    replayed = assert_bag_replays(bag, params, tolerance=1e-9)
    assert replayed.report.ticks == 50 and replayed.plot is None


def test_the_controller_state_can_be_compared_too(recorded):
    bag, params = recorded
    assert_bag_replays(bag, params, {'/motor_voltage': 1e-9,
                                     '/joint_pd_controller/state': 1e-9})


def test_a_changed_gain_fails_naming_the_first_differing_tick(recorded, tmp_path):
    bag, params = recorded
    changed = tmp_path / 'kp21.yaml'
    changed.write_text(PARAMS.replace('kp: [20.0]', 'kp: [21.0]'))
    with pytest.raises(BagReplayError) as failure:
        assert_bag_replays(bag, changed, output_dir=tmp_path / 'plots')
    message = str(failure.value)
    # the step comes at t = 0.02 s while q = 0: 21 * 0.5 V instead of 20 * 0.5 V
    assert ('first difference on /motor_voltage at tick 20 (t=0.020000 s), joint1: '
            'recorded 10, replayed 10.5') in message
    assert failure.value.replayed.plot == tmp_path / 'plots' / 'step.replay.png'
    assert failure.value.replayed.plot.is_file()


class DampedPD(JointPD):
    """A lab's own law: the base PD with some more damping."""

    def update(self, measurement, reference, dt):
        return self.saturate(super().update(measurement, reference, dt)
                             - 0.01 * measurement.velocity)


def test_a_subclass_replays_its_own_bags(tmp_path):
    params = tmp_path / 'step.yaml'
    params.write_text(PARAMS)
    bag = record_bag(params, tmp_path / 'damped.mcap', 0.05, controller=DampedPD)
    assert_bag_replays(bag, params, controller=DampedPD)
    with pytest.raises(BagReplayError, match='does not replay through joint_pd_controller'):
        assert_bag_replays(bag, params, output_dir=tmp_path)  # the base law: not the same


def test_a_controller_already_built_replays(recorded):
    bag, params = recorded
    from robot_control.replay import build_controller
    from robot_control.scenario import load_scenario
    controller = build_controller(load_scenario(params))
    controller.set_parameters({'kp': [20.0]})  # (a gain set on it, as a node would)
    assert_bag_replays(bag, controller)

