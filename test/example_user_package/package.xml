<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>my_lab_controllers</name>
  <version>0.1.0</version>
  <description>
    An example of a lab's own package on robot_control: a controller subclass, its parameter
    files and the bags it was recorded with, replayed as tests (robot_control's docs/testing.md).
  </description>
  <maintainer email="lab@example.com">my lab</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>robot_control</exec_depend>
  <exec_depend>rclpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>launch_testing</test_depend>
  <test_depend>launch_testing_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
