<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>can_bridge_node</name>
  <version>0.1.0</version>
  <description>DBC-driven CAN bridge between the suite and the vehicle's path follower and bus.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>road2track_ros</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>road2track_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>road2track_core</exec_depend>  <!-- the plan type and its SHA-256 -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-shapely</exec_depend>  <!-- the geofence on the test area -->
  <exec_depend>lifecycle_msgs</exec_depend>  <!-- the managed (lifecycle) bridge -->
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-cantools-pip</exec_depend>
  <!-- python-can-remote has no rosdep key: pip, requirements/vehicle-pc.txt -->

  <exec_depend>nav_msgs</exec_depend>  <!-- vehicle/odometry -->
  <exec_depend>sensor_msgs</exec_depend>  <!-- vehicle/imu -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python-crccheck-pip</test_depend>  <!-- the tests check the CRCs with an independent implementation -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
