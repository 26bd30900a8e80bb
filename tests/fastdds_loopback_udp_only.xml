<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile of the reliability tests (run_helpers.loopback_udp_only), through
     FASTRTPS_DEFAULT_PROFILES_FILE with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT (with
     LOCALHOST the rmw sets its own transports, shared memory included): UDPv4 on the
     loopback interface only, discovery through unicast to 127.0.0.1. No shared memory,
     whose port locks a SIGKILLed process can leave held, blocking the others for good.
     The timings are those of the nodes' own profile (fastslam_util/config/fastdds_profiles.xml,
     which says why; tests/test_fastdds_profiles.py keeps them equal). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udpv4_loopback</transport_id>
        <type>UDPv4</type>
        <!-- initial peers: participant ids 0-31 on 127.0.0.1 (a run has a dozen) -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="udpv4_loopback_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udpv4_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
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
    <data_reader profile_name="fastslam_reader" is_default_profile="true">
      <times>
        <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
      </times>
    </data_reader>
    <data_writer profile_name="fastslam_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
