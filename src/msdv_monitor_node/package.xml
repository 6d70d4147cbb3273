<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>msdv_monitor_node</name>
  <version>0.1.0</version>
  <description>Live running MSDV (ISO 2631-1) from the vehicle state topic, and the experimenter's watch view.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>road2track_ros</exec_depend>
  <exec_depend>road2track_core</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>road2track_interfaces</exec_depend>
  <exec_depend>motion_sickness</exec_depend>
  <exec_depend>python3-rich</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-numpy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
