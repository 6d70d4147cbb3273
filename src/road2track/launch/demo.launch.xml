<?xml version="1.0"?>
<!--
  The closed-loop demo's graph (road2track demo starts it with the suite's launcher): the
  simulated vehicle on a python-can-remote bus, the vehicle PC's graph of vehicle.launch.xml
  with the demo's parameter files (config/demo), and the scripted MISC participant. No relay
  (the demo stays on its own domain) and no MISC terminal UI.
-->
<launch>
  <arg name="plan_file" description="the plan to drive"/>
  <arg name="plan_sha256" default=""/>
  <arg name="bus_remote_url" description="the demo's python-can-remote server"/>
  <arg name="x0_m" description="start pose of the simulated vehicle (the plan's first point)"/>
  <arg name="y0_m"/>
  <arg name="psi0_rad"/>
  <arg name="participant" default="P00"/>
  <arg name="run_id" default="P00-s1-test-track-demo"/>
  <arg name="planned_duration_s"/>
  <arg name="recording" description="bag directory of the run"/>
  <arg name="misc_dir"/>
  <arg name="profile" default="medium" description="susceptibility of the scripted participant"/>
  <arg name="use_sim_time" default="false" description="every node on /clock (road2track demo --speed starts clock_node first)"/>
  <let name="demo_config" value="$(find-pkg-share road2track)/config/demo"/>

  <!-- the car first: the bridge finds a live bus -->
  <node pkg="vehicle_sim_node" exec="vehicle_sim_node" name="vehicle_sim_node" output="screen" on_exit="shutdown">
    <param from="$(var demo_config)/vehicle_sim_node.yaml"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
    <param name="bus.remote_url" value="$(var bus_remote_url)" type="str"/>
    <param name="sim.x0_m" value="$(var x0_m)" type="float"/>
    <param name="sim.y0_m" value="$(var y0_m)" type="float"/>
    <param name="sim.psi0_rad" value="$(var psi0_rad)" type="float"/>
  </node>

  <group>
    <include file="$(find-pkg-share road2track)/launch/vehicle.launch.xml">
      <arg name="plan_file" value="$(var plan_file)"/>
      <arg name="plan_sha256" value="$(var plan_sha256)"/>
      <arg name="participant" value="$(var participant)"/>
      <arg name="condition" value="test-track"/>
      <arg name="session" value="1"/>
      <arg name="run_id" value="$(var run_id)"/>
      <arg name="planned_duration_s" value="$(var planned_duration_s)"/>
      <arg name="recording" value="$(var recording)"/>
      <arg name="misc_dir" value="$(var misc_dir)"/>
      <arg name="bus_interface" value="remote"/>
      <arg name="bus_remote_url" value="$(var bus_remote_url)"/>
      <arg name="mapping" value="$(var demo_config)/mapping_demo.yaml"/>
      <arg name="bridge_params" value="$(var demo_config)/can_bridge_node.yaml"/>
      <arg name="planner_params" value="$(var demo_config)/mpc_planner_node.yaml"/>
      <arg name="monitor_params" value="$(var demo_config)/msdv_monitor_node.yaml"/>
      <arg name="misc_params" value="$(var demo_config)/misc_logger_node.yaml"/>
      <arg name="recorder_params" value="$(var demo_config)/recorder_node.yaml"/>
      <arg name="misc_prefix" value=""/>
      <arg name="with_relay" value="false"/>
      <arg name="use_sim_time" value="$(var use_sim_time)"/>
    </include>
  </group>

  <node pkg="misc_logger_node" exec="scripted_participant" name="scripted_participant" output="screen">
    <param from="$(var demo_config)/scripted_participant.yaml"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
    <param name="participant.profile" value="$(var profile)" type="str"/>
  </node>
</launch>
