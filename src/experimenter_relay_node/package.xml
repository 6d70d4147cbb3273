<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>experimenter_relay_node</name>
  <version>0.1.0</version>
  <description>One-way relay from the vehicle graph to the experimenter domain (MSDV, MISC, bus status).</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>road2track_ros</exec_depend>
  <exec_depend>road2track_core</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>road2track_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
