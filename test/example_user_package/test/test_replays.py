"""Every bag in test/bags replays through our controller as it was recorded.

The bags were recorded by robot_control's embedded runner with config/<name>.yaml; after a
deliberate change of the law or of its gains, record them again with
``python -m pytest --update-goldens`` (the summary says which bags changed) and commit them.
"""

import pytest

from my_lab_controllers.friction_pd import FrictionCompensatedPD

TOLERANCE = {'/motor_voltage': 1e-9, '/joint_pd_controller/state': 1e-9}


@pytest.mark.robot_control_bags('bags', params='../config')
def test_bag_replays_through_our_controller(bag_case):
    bag_case.assert_replays(FrictionCompensatedPD, tolerance=TOLERANCE)
