<?xml version="1.0" encoding="UTF-8"?>
<!--
  road2track: Fast DDS profile of every vehicle-graph participant (road2track_ros.domains).

  Everything on the vehicle graph is local to the vehicle PC:
  - no built-in transports; shared memory for local data, and UDPv4 restricted to the loopback
    interface (127.0.0.1): every UDP socket, unicast and multicast, is bound to 127.0.0.1, so a
    datagram from another host (or network namespace) is never delivered to this participant;
  - no multicast at all: discovery is unicast on 127.0.0.1 (metatraffic) with 127.0.0.1 as the
    initial peer (participant ids 0..31 on this machine);
  - the node's main sets ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT so that rmw_fastrtps adds
    nothing to this profile (LOCALHOST would add an unrestricted UDPv4 transport of its own).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>road2track_vehicle_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>road2track_vehicle_loopback_udp</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaces>
        <allowlist>
          <interface name="127.0.0.1"/>
        </allowlist>
      </interfaces>
    </transport_descriptor>
  </transport_descriptors>

  <participant profile_name="road2track_vehicle_graph" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>road2track_vehicle_shm</transport_id>
        <transport_id>road2track_vehicle_loopback_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
