<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>road2track_report</name>
  <version>0.1.0</version>
  <description>The study report: the paper's results (MSDV table, synchronised time traces, spectra, MSDV and MISC over time, MISC_max correlation, Mann-Whitney U and repeated-measures ANOVA, NDRT counts) from the suite's MCAP recordings, as HTML with CSV, plus a study generator with known effects. Plain Python, no rclpy.</description>
  <maintainer email="dev@road2track.org">road2track developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>road2track_ros</exec_depend>
  <exec_depend>motion_sickness</exec_depend>
  <exec_depend>road2track_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>  <!-- pip mcap-ros2-support, pulls mcap -->
  <!-- statsmodels and pingouin have no rosdep key: pip, requirements/vehicle-pc.txt -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>recorder_node</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
