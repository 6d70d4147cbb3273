<?xml version="1.0"?>
<!--
  The experimenter's laptop: the live view (MSDV per axis, latest MISC, bus status) of what the
  vehicle PC's relay republishes on the experimenter domain. Nothing here can reach the car.

    ros2 launch road2track laptop.launch.xml [domain_id:=73]

  Same as ros2 run road2track road2track watch, with the domain id option.
-->
<launch>
  <arg name="domain_id" default="73" description="experimenter domain (the relay's experimenter.domain_id)"/>
  <arg name="rate" default="2.0" description="screen refreshes per second"/>
  <executable cmd="$(exec-in-pkg road2track road2track) watch --domain-id $(var domain_id) --rate $(var rate)"
              name="watch" output="screen" emulate_tty="true" on_exit="shutdown"/>
</launch>
