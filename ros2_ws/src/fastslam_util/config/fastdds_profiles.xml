<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS settings of the FastSLAM nodes (Jazzy's rmw_fastrtps_cpp, Fast DDS 2.14), loaded
  through FASTRTPS_DEFAULT_PROFILES_FILE: fastslam_util.dds.dds_environment sets it for every
  node the runner, the tests and the launch files start, unless the environment names its own.
  The QoS itself (reliability, durability, history, depth) is the nodes' own and overrides these
  profiles; only what ROS has no QoS setting for is set here.

  A reliable reader answers a writer's heartbeat at once instead of after Fast DDS's default
  5 ms. A latest-state writer of a recorded run waits until its readers acknowledged the
  sample it replaces (fastslam_util.qos.publish_latest), and the broker's fused map is on
  every synchronous step's critical path: with the default delay that wait was 2.5 ms of a
  6.3 ms two-robot step (docs/speed.md).

  A reliable writer with samples not yet acknowledged sends a heartbeat every 100 ms instead of
  Fast DDS's 3 s: a node that stops waits for its readers to acknowledge what it sent, and the
  last samples of a run were acknowledged only at the next heartbeat (a 50-step run spent 2.9 s
  of its 12 s waiting for the simulator to exit).

  A participant announces itself every 1 s instead of 3 s. A process that joins a running
  system learned of some of the others only from their next periodic announcement: 0-3 s of
  discovery at every start-up (docs/speed.md, "Start-up"). Idle participants then cost a
  little CPU: each one's announcement reaches every other once a second.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="fastslam_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>1</sec>
            <nanosec>0</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_reader profile_name="fastslam_reader" is_default_profile="true">
    <times>
      <heartbeatResponseDelay>
        <sec>0</sec>
        <nanosec>0</nanosec>
      </heartbeatResponseDelay>
    </times>
  </data_reader>
  <data_writer profile_name="fastslam_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
