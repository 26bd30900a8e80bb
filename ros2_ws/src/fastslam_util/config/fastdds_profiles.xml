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
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_reader profile_name="fastslam_reader" is_default_profile="true">
    <times>
      <heartbeatResponseDelay>
        <sec>0</sec>
        <nanosec>0</nanosec>
      </heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
