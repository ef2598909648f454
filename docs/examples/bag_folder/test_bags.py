"""Pattern 2: one test per bag in a folder -- the robot_control_bags pytest plugin.

This folder's pytest.ini enables the plugin (``addopts = -p robot_control_bags``). The test
runs once per ``bags/*.mcap``, each replayed with the parameter file of its name beside it,
through the controller that file configures:

    pytest docs/examples/bag_folder                     # replay every bag
    pytest docs/examples/bag_folder --update-goldens    # record them again, deliberately
"""

import pytest


@pytest.mark.robot_control_bags('bags')
def test_every_bag_replays(bag_case):
    bag_case.assert_replays(tolerance={'/motor_voltage': 1e-9,
                                       '/joint_pd_controller/state': 1e-9})
