<?xml version="1.0" encoding="UTF-8" ?>
<!--
  cone-mission: Fast DDS profile that keeps all DDS traffic on the loopback interface.
  Used by the tests, CI and the localhost option of the cone-mission robot and sim-ros
  commands (mission/ros/env.py and scripts/ros_env.sh point FASTRTPS_DEFAULT_PROFILES_FILE and
  FASTDDS_DEFAULT_PROFILES_FILE here; mission/ros/env.py holds the same text).
  - builtin transports (UDPv4 on every interface, shared memory) are disabled;
  - one UDPv4 transport, allowed on 127.0.0.1 only;
  - unicast user and metatraffic locators and the initial peer are 127.0.0.1: no multicast;
  - maxInitialPeersRange 32: with unicast-only discovery Fast DDS probes only
    maxInitialPeersRange participant ids per peer (default 4), so discovery would silently
    fail once several ROS processes share the domain;
  - participants announce 10 times at 100 ms, then every second (lease 10 s), so that short
    test processes find each other in well under a second even when the first announcements
    are missed.
  Not for robots: there the robot's own DDS set-up is used.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cone_mission_udp_loopback</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cone_mission_loopback" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>cone_mission_udp_loopback</transport_id>
      </userTransports>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>10</sec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>1</sec>
          </leaseAnnouncement>
          <initialAnnouncements>
            <count>10</count>
            <period>
              <nanosec>100000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
        <avoid_builtin_multicast>true</avoid_builtin_multicast>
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
