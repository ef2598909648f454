<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robot_control</name>
  <version>0.1.0</version>
  <description>
    Robot control course as software: a MuJoCo DC-motor plant (sim_bridge) and independent-joint,
    inverse-dynamics, adaptive, passivity-based and impedance controllers, tuned through ROS 2
    parameters checked against control theory.
  </description>
  <maintainer email="robot-control@example.com">robot_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- From PyPI (no Debian/ROS binary of these versions): mujoco>=4.0, pin>=3.4, mcap,
       mcap-ros2-support, rosbags. rosdep keys with the -pip suffix. -->
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- the tuner node and robot-control tune (Optuna; pip install 'robot_control[tune]') -->
  <exec_depend>python3-optuna-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>launch_testing</test_depend>
  <test_depend>launch_testing_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
