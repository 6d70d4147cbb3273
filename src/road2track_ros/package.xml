<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>road2track_ros</name>
  <version>0.1.0</version>
  <description>ROS 2 helpers shared by the suite's nodes: topic names, QoS profiles, declared parameters, the Jazzy-safe main.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>road2track_core</exec_depend>  <!-- parameter rows, status levels, ConfigError -->
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>road2track_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>  <!-- an independent reader of what the suite writes -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
