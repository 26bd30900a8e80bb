<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile of the multi-host test (test_multi_host.py), through
     FASTRTPS_DEFAULT_PROFILES_FILE: UDPv4 is the only transport. Processes in different
     network namespaces of one machine still share /dev/shm, so the default shared-memory
     transport could carry their data past a broken network path; without it, everything
     between the namespaces goes over the veths, where the test counts the bytes.
     The timings are those of the nodes' own profile (fastslam_util/config/fastdds_profiles.xml,
     which says why; tests/test_fastdds_profiles.py keeps them equal). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udpv4_only</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="udpv4_only_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udpv4_only</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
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
