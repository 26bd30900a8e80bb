<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile of the reliability tests (run_helpers.loopback_udp_only), through
     FASTRTPS_DEFAULT_PROFILES_FILE with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT (with
     LOCALHOST the rmw sets its own transports, shared memory included): UDPv4 on the
     loopback interface only, discovery through unicast to 127.0.0.1. No shared memory,
     whose port locks a SIGKILLed process can leave held, blocking the others for good. -->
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
</dds>
