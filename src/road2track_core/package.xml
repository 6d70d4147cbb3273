<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>road2track_core</name>
  <version>0.1.0</version>
  <description>What several road2track packages share, without ROS: the plan format with its hash and its MCAP file, the file and MCAP I/O (io), the vehicle model, the CAN codec and transport, parameter rows, status levels, the suite's one ConfigError and its vocabulary (conditions, abort sources, event levels). Plain Python, no rclpy, no node code.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-can</exec_depend>  <!-- road2track_core.can: the bus -->
  <exec_depend>python3-cantools-pip</exec_depend>  <!-- road2track_core.can: DBCs -->
  <exec_depend>python3-yaml</exec_depend>  <!-- road2track_core.yamlio: the strict YAML loader -->
  <!-- python-can-remote (the remote bus) has no rosdep key: pip, requirements/vehicle-pc.txt -->
  <exec_depend>python3-yaml</exec_depend>  <!-- io/bag.py: metadata.yaml -->
  <exec_depend>mcap-ros2-support</exec_depend>  <!-- io (its MCAP modules): pip mcap-ros2-support, pulls mcap -->
  <exec_depend>road2track_interfaces</exec_depend>  <!-- io/mcap_schema.py: the .msg definitions it embeds -->

  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-pyproj</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>road2track_interfaces</test_depend>  <!-- the vocabulary matches the messages -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
