<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS 2.14 profile for `uav-formation run --loss P`: reliable repair within tens of
     milliseconds instead of the default 3 s heartbeat period, so a lost sample is resent before
     the mission notices (lockstep: before the clock's node timeout; realtime: well inside the
     0.5 s stale limit). ROS QoS (history, depth, reliability, durability) still comes from rmw. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="uav_formation_lossy_writer" is_default_profile="true">
    <times>
      <initialHeartbeatDelay><sec>0</sec><nanosec>5000000</nanosec></initialHeartbeatDelay>
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>1000000</nanosec></nackResponseDelay>
    </times>
  </data_writer>
  <data_reader profile_name="uav_formation_lossy_reader" is_default_profile="true">
    <times>
      <initialAcknackDelay><sec>0</sec><nanosec>5000000</nanosec></initialAcknackDelay>
      <heartbeatResponseDelay><sec>0</sec><nanosec>1000000</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>
