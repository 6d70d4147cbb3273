<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>recorder_node</name>
  <version>0.1.0</version>
  <description>The suite recorder (one crash-safe MCAP file or rosbag2 bag per run) and player (recorded topics and raw CAN frames at recorded timing), each a thin node over a plain core.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>road2track_ros</exec_depend>
  <exec_depend>road2track_core</exec_depend>
  <exec_depend>road2track_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
