<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile that keeps every socket of a bridge_sim process on loopback.

  It does what ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST asks, with its own transports:
  discovery by unicast with 127.0.0.1 as the initial peer (ports of participants 0..31
  tried, no multicast), data on a UDPv4 transport restricted to 127.0.0.1 plus shared
  memory (no defaultUnicastLocatorList: one would leave the shared-memory locators out). Under LOCALHOST itself rmw_fastrtps (jazzy, participant.cpp) appends a UDPv4
  transport of its own with no interface allowlist, whose send sockets bind 0.0.0.0 and
  each external address; so bridge-sim processes that find this profile in force turn
  LOCALHOST into SYSTEM_DEFAULT, where rmw leaves the transports to the profile
  (bridge_sim.ros.lifecycle.loopback_discovery). Peers under plain LOCALHOST, with or
  without this profile, discover them as usual (unicast to 127.0.0.1).
  run.sh exports FASTDDS_DEFAULT_PROFILES_FILE=<this file> unless it is set.
  Check with: ss -H -u -a -n -p | grep pid=<pid>,

  The default data_reader and data_writer profiles below set the history memory policy,
  which rmw_fastrtps (jazzy) otherwise forces to PREALLOCATED_WITH_REALLOC; it leaves it
  to the profile only with RMW_FASTRTPS_USE_QOS_FROM_XML=1, which bridge_sim.ros.dds sets
  for bridge-sim processes that find this profile in force. Readers: DYNAMIC (Fast DDS
  2.14 DynamicTopicPayloadPool), so a sample's payload is freed once it is taken. Under
  PREALLOCATED_WITH_REALLOC the reader's payload pool keeps every payload at the largest
  size it was ever given (realloc, then memset of the new part) until the topic's last
  reader goes, and a new reader on the topic shares that pool: 100 x 20 MB from a peer
  left a recorder at 2.4 GB for good (malloc_trim freed nothing of it); under DYNAMIC,
  94 MB (docs/hardening.md). Writers, services and clients: what rmw sets without the
  variable (PREALLOCATED_WITH_REALLOC, synchronous publication, no data sharing).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>bridge_sim_udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>bridge_sim_shm</transport_id>
        <type>SHM</type>
        <!-- messages waiting in a participant's shared-memory port, all its readers'
             together (default 512; one 5 MB message is about 80 of them): a peer's
             flood of big messages to one reader filled the port while the process
             waited for CPU, and a best-effort message to another reader found it full
             and was lost (a wind among 225, most likely so; docs/hardening.md). About 0.8 MB of
             /dev/shm a port (52 kB at 512). -->
        <port_queue_capacity>8192</port_queue_capacity>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bridge_sim_loopback" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>bridge_sim_udp_loopback</transport_id>
          <transport_id>bridge_sim_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="bridge_sim_writer" is_default_profile="true">
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
      <qos>
        <publishMode><kind>SYNCHRONOUS</kind></publishMode>
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
    </data_writer>
    <data_reader profile_name="bridge_sim_reader" is_default_profile="true">
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
      <qos>
        <data_sharing><kind>OFF</kind></data_sharing>
      </qos>
    </data_reader>
  </profiles>
</dds>
