"""Pattern 3: record on the graph, assert on the bag -- a launch test to copy into a package.

It starts robot_control's ``sim.launch.py`` (sim_bridge in lockstep, the package's recorder,
and *your* controller node instead of robot_control's: ``controller:=PACKAGE/EXECUTABLE``),
waits until the recorder has taken DURATION s of sim time (``/recorder_progress``), lets
launch_testing stop the graph (SIGINT: the recorder closes the bag), and replays the bag
through your controller class with ``robot_control.testing.assert_bag_replays``: what the
graph commanded is what the law computes from what the graph measured.

Copy it into your package's test/ folder and change the four names below. Run it, with ROS
sourced and your workspace built (both packages), by launch_testing's runner:

    launch_test test/live_replay_launch_test.py

(launch_testing's pytest plugin does not support pytest >= 8; ``launch_test`` is what
ament_cmake's ``add_launch_test`` runs.) Keep DDS on the machine when testing:
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
"""

import os
import tempfile
import time
import unittest
from pathlib import Path

import launch_testing
import launch_testing.actions
import launch_testing.asserts
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource

PACKAGE = 'my_lab_controllers'  # your package
EXECUTABLE = 'friction_pd_controller'  # its controller node (run_controller(YourClass))
CONTROLLER = 'my_lab_controllers.friction_pd:FrictionCompensatedPD'  # the class it runs
SCENARIO = 'step.yaml'  # a parameter file in your package's share/PACKAGE/config
DURATION = 0.3  # s of sim time to record (lockstep: as long as it takes)
TOLERANCE = {'/motor_voltage': 1e-9, '/joint_pd_controller/state': 1e-9}


def controller_class():
    """The class CONTROLLER names."""
    import importlib
    module, name = CONTROLLER.split(':')
    return getattr(importlib.import_module(module), name)


def generate_test_description():
    """sim_bridge + your controller + the recorder, recording to a new folder (or to
    $LIVE_REPLAY_BAG_DIR), where a failure's plot goes too."""
    params = Path(get_package_share_directory(PACKAGE)) / 'config' / SCENARIO
    folder = os.environ.get('LIVE_REPLAY_BAG_DIR') or tempfile.mkdtemp(prefix='live-replay-')
    bag = Path(folder) / 'live.mcap'
    launch_file = Path(get_package_share_directory('robot_control')) / 'launch' / \
        'sim.launch.py'
    graph = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(str(launch_file)),
        launch_arguments={'scenario': str(params), 'record': 'true', 'bag': str(bag),
                          'mode': 'lockstep', 'controller': f'{PACKAGE}/{EXECUTABLE}'}.items())
    return LaunchDescription([graph, launch_testing.actions.ReadyToTest()]), \
        {'bag': bag, 'params': params}


class TestRecording(unittest.TestCase):
    """While the graph runs: until the recorder has DURATION s of sim time."""

    def test_the_recorder_takes_the_run(self, proc_output):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import TimeReference
        context = rclpy.Context()
        rclpy.init(context=context)
        try:
            node = rclpy.create_node('live_replay_test', context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            taken = [-1.0]  # the newest joint_states stamp the recorder has written [s]
            node.create_subscription(
                TimeReference, '/recorder_progress',
                lambda m: taken.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), 10)
            give_up = time.monotonic() + float(os.environ.get('LIVE_REPLAY_TIMEOUT', '120'))
            while taken[-1] < DURATION and time.monotonic() < give_up:
                executor.spin_once(timeout_sec=0.1)
            self.assertGreaterEqual(taken[-1], DURATION, 'the recorder took no more than '
                                    f'{max(taken):.3f} s of sim')
        finally:
            rclpy.try_shutdown(context=context)


@launch_testing.post_shutdown_test()
class TestTheBag(unittest.TestCase):
    """Once the graph has stopped: the bag replays through your controller."""

    def test_every_node_exited_cleanly(self, proc_info):
        launch_testing.asserts.assertExitCodes(proc_info)

    def test_the_bag_replays_through_the_controller(self, bag, params):
        from robot_control.testing import assert_bag_replays
        replayed = assert_bag_replays(bag, params, TOLERANCE, controller=controller_class(),
                                      output_dir=bag.parent)
        from robot_control.testing import bag_duration
        self.assertGreater(replayed.report.ticks, 0)
        self.assertGreaterEqual(bag_duration(bag, params), DURATION)
