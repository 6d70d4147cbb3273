<?xml version="1.0"?>
<!--
  road2track on the vehicle PC: CAN bridge (a managed node, brought to active), planner, MSDV
  monitor, MISC logger, recorder and the one-way relay to the experimenter's laptop.

    ros2 launch road2track vehicle.launch.xml plan_file:=/data/plans/route.mcap
        participant:=P33 condition:=test-track session:=2 mapping:=mapping_vw_mqb.yaml

  The MISC logger owns the participant's stop rule (MISC >= 6 ends the run), so it starts by
  default on every vehicle PC, with or without a display: without a terminal it takes the
  ratings from the CAN keypad and the misc/submit service. The bridge drives only while the
  logger beats on misc/heartbeat, and stops the vehicle when it falls silent. Its terminal UI
  (the experimenter's keys) is an option: misc_prefix:='xterm -e' opens it in an xterm (needs
  a display and apt install xterm; without them the logger cannot start and nothing drives),
  or with_misc:=false and start it in a terminal yourself with ros2 run (see the README).
  A node marked on_exit="shutdown" ends the whole graph when it dies; every node then shuts
  down cleanly (the recorder closes its bag, the bridge sends its stop request).
  The suite's own launcher (road2track.bringup.launch_xml) reads this file too: the demo runs it.
-->
<launch>
  <!-- the run -->
  <arg name="plan_file" description="plan file written by road2track plan (MCAP); the bridge streams only this plan"/>
  <arg name="plan_sha256" default="" description="SHA-256 of the plan (from its report); empty: the plan file's"/>
  <arg name="participant" description="participant id, e.g. P33"/>
  <arg name="condition" description="on-road | test-track | generated"/>
  <arg name="session" default="1" description="session number"/>
  <arg name="run_id" default="" description="run id; empty: PARTICIPANT-sSESSION-CONDITION-UTC start time"/>
  <arg name="planned_duration_s" default="1500.0" description="planned ride length [s]"/>
  <arg name="recording" default="" description="bag directory of the recorder; empty: recordings/road2track_UTC start time"/>
  <arg name="misc_dir" default="~/road2track/misc" description="folder of the MISC logger's run files"/>
  <!-- the bus -->
  <arg name="bus_interface" default="socketcan" description="socketcan | virtual | remote"/>
  <arg name="bus_channel" default="can0" description="SocketCAN / virtual channel"/>
  <arg name="bus_remote_url" default="ws://127.0.0.1:54701/" description="python-can-remote server (bus_interface remote)"/>
  <arg name="mapping" default="mapping_road2track.yaml" description="DBC-to-VehicleState mapping: bundled name or path"/>
  <arg name="bridge_autostart" default="true" description="configure and activate the managed bridge at start (false: ros2 lifecycle set /can_bridge_node configure|activate)"/>
  <!-- parameter files (each node's shipped one by default) -->
  <arg name="bridge_params" default="$(find-pkg-share can_bridge_node)/config/can_bridge_node.yaml"/>
  <arg name="planner_params" default="$(find-pkg-share mpc_planner_node)/config/mpc_planner_node.yaml"/>
  <arg name="monitor_params" default="$(find-pkg-share msdv_monitor_node)/config/msdv_monitor_node.yaml"/>
  <arg name="misc_params" default="$(find-pkg-share misc_logger_node)/config/misc_logger_node.yaml"/>
  <arg name="recorder_params" default="$(find-pkg-share recorder_node)/config/recorder_node.yaml"/>
  <arg name="relay_params" default="$(find-pkg-share experimenter_relay_node)/config/experimenter_relay_node.yaml"/>
  <!-- what runs -->
  <arg name="with_misc" default="true" description="start the MISC logger (false: run it in a terminal of your own; the bridge drives only while a logger beats)"/>
  <arg name="misc_prefix" default="" description="launch-prefix of the MISC logger; empty: no terminal (keypad and misc/submit); 'xterm -e': its terminal UI in an xterm (needs a display)"/>
  <arg name="with_relay" default="true" description="start the relay to the experimenter domain"/>
  <arg name="experimenter_domain" default="73" description="ROS_DOMAIN_ID of the experimenter's laptop"/>
  <!-- time -->
  <arg name="use_sim_time" default="false" description="every node on /clock (rosgraph_msgs/Clock) instead of the wall clock: only with a simulated vehicle or a replay publishing /clock; the bridge refuses it on a real SocketCAN bus"/>

  <!-- first, so it records the latched plan and session and every topic from the start -->
  <node pkg="recorder_node" exec="recorder_node" name="recorder" output="screen" on_exit="shutdown">
    <param from="$(var recorder_params)"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
    <param name="output.path" value="$(var recording)" type="str"/>
    <param name="session.participant_id" value="$(var participant)" type="str"/>
    <param name="session.condition" value="$(var condition)" type="str"/>
    <param name="session.session_number" value="$(var session)" type="int"/>
    <param name="session.run_id" value="$(var run_id)" type="str"/>
    <param name="session.planned_duration_s" value="$(var planned_duration_s)" type="float"/>
  </node>

  <node pkg="can_bridge_node" exec="can_bridge_node" name="can_bridge_node" output="screen" on_exit="shutdown">
    <param from="$(var bridge_params)"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
    <param name="bus.interface" value="$(var bus_interface)" type="str"/>
    <param name="bus.channel" value="$(var bus_channel)" type="str"/>
    <param name="bus.remote_url" value="$(var bus_remote_url)" type="str"/>
    <param name="mapping.file" value="$(var mapping)" type="str"/>
    <param name="plan.expected_file" value="$(var plan_file)" type="str"/>
    <param name="plan.expected_sha256" value="$(var plan_sha256)" type="str"/>
    <param name="lifecycle.autostart" value="$(var bridge_autostart)" type="bool"/>
  </node>

  <node pkg="mpc_planner_node" exec="mpc_planner_node" name="mpc_planner" output="screen" on_exit="shutdown">
    <param from="$(var planner_params)"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
    <param name="plan_file" value="$(var plan_file)" type="str"/>
    <param name="expected_sha256" value="$(var plan_sha256)" type="str"/>
  </node>

  <node pkg="msdv_monitor_node" exec="msdv_monitor_node" name="msdv_monitor" output="screen" on_exit="shutdown">
    <param from="$(var monitor_params)"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
  </node>

  <node pkg="misc_logger_node" exec="misc_logger_node" name="misc_logger" output="screen" on_exit="shutdown"
        launch-prefix="$(var misc_prefix)" if="$(var with_misc)">
    <param from="$(var misc_params)"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
    <param name="session.participant_id" value="$(var participant)" type="str"/>
    <param name="session.condition" value="$(var condition)" type="str"/>
    <param name="session.session_number" value="$(var session)" type="int"/>
    <param name="session.run_id" value="$(var run_id)" type="str"/>
    <param name="session.planned_duration_s" value="$(var planned_duration_s)" type="float"/>
    <param name="output.dir" value="$(var misc_dir)" type="str"/>
  </node>

  <!-- the laptop's view only: its death does not end the run -->
  <node pkg="experimenter_relay_node" exec="experimenter_relay_node" name="experimenter_relay" output="screen"
        if="$(var with_relay)">
    <param from="$(var relay_params)"/>
    <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
    <param name="experimenter.domain_id" value="$(var experimenter_domain)" type="int"/>
  </node>
</launch>
