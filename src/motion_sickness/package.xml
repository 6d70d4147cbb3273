<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>motion_sickness</name>
  <version>0.1.0</version>
  <description>ISO 2631-1 motion sickness metrics: frequency weightings, MSDV (offline and streaming), spectra, the paper's zero-phase low-pass, MISC series rules. Plain Python, no ROS.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>road2track_core</exec_depend>  <!-- the Param rows (params), the message shortener (text) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
