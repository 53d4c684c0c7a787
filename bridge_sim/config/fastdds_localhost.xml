<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile that keeps every DDS socket of a bridge_sim process on loopback.
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps discovery traffic local, but Fast DDS
  still binds its UDP sockets on 0.0.0.0 and on every interface; this profile replaces
  the built-in transports with a UDPv4 transport restricted to 127.0.0.1 plus shared
  memory. run.sh exports FASTDDS_DEFAULT_PROFILES_FILE=<this file> unless it is set.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>bridge_sim_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>bridge_sim_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bridge_sim_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>bridge_sim_udp_loopback</transport_id>
          <transport_id>bridge_sim_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
