<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vehicle_sim_node</name>
  <version>0.1.0</version>
  <description>A simulated vehicle on the CAN bus: path follower on the bicycle model and the 50 Hz vehicle bus.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>road2track_ros</exec_depend>
  <exec_depend>road2track_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>road2track_core</exec_depend>  <!-- the vehicle model, the CAN codec and bus -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>can_bridge_node</test_depend>  <!-- the tests decode with the bridge's decoder -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
