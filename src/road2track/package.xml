<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>road2track</name>
  <version>0.1.0</version>
  <description>The road2track umbrella CLI (plan, demo, msdv, report, record, replay, watch), the demo and its bringup, launch files and parameters.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>road2track_ros</exec_depend>
  <exec_depend>road2track_core</exec_depend>
  <exec_depend>road2track_interfaces</exec_depend>
  <exec_depend>motion_sickness</exec_depend>
  <exec_depend>mpc_planner_node</exec_depend>
  <exec_depend>can_bridge_node</exec_depend>
  <exec_depend>misc_logger_node</exec_depend>
  <exec_depend>msdv_monitor_node</exec_depend>
  <exec_depend>vehicle_sim_node</exec_depend>
  <exec_depend>experimenter_relay_node</exec_depend>  <!-- launch/vehicle.launch.xml -->
  <exec_depend>road2track_report</exec_depend>
  <exec_depend>recorder_node</exec_depend>  <!-- record, replay; launch files -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>  <!-- player_node.py: /clock of a replay -->
  <exec_depend>ros2launch</exec_depend>  <!-- ros2 launch road2track vehicle.launch.xml -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>  <!-- pip mcap-ros2-support, pulls mcap -->

  <exec_depend>launch_ros</exec_depend>  <!-- launch/*.launch.xml: <node> -->
  <exec_depend>launch_xml</exec_depend>  <!-- launch/*.launch.xml: the XML front end -->
  <exec_depend>ros2lifecycle</exec_depend>  <!-- ros2 lifecycle set /can_bridge_node ... (bridge_autostart:=false) -->
  <exec_depend>ament_index_python</exec_depend>  <!-- road2track foxglove: the shipped layout -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>  <!-- an independent reader of every bag and MCAP file -->
  <test_depend>python3-pandas</test_depend>
  <test_depend>python3-cantools-pip</test_depend>  <!-- test/vcan -->
  <test_depend>std_msgs</test_depend>
  <test_depend>nav_msgs</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>  <!-- test/test_package_xml.py -->
  <test_depend>python3-websockets</test_depend>  <!-- the Foxglove client of the tests -->
  <test_depend>python3-shapely</test_depend>  <!-- test_demo_area: the recorded path against the area -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
