<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS transport profile shipped with goal_ros (the node entry points point
  FASTRTPS_DEFAULT_PROFILES_FILE here unless the user already set it).

  Why: a 640x480 rgb8 frame is 0.9 MB. With Fast DDS's default transports (512 KB shared
  memory segment, 64 KB UDP datagrams) such a sample is cut into fragments, and a best-effort
  reader loses the whole sample when one fragment is dropped: on a loaded 2-core machine a
  sensor-QoS subscriber received 0 of 20 rgb frames (msgs_doc/transport.md). A larger
  shared-memory segment carries a whole frame in one piece; UDP stays for other hosts.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>goal_shm</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
      <maxMessageSize>16777216</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>goal_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <!--
    Services: a response waits up to 5 s (not Fast DDS's 100 ms) for the client's response
    reader to be matched. A call made right after wait_for_service() can reach the server
    before the server has discovered the client's reader; under load that took > 100 ms and
    the response was dropped ("failed to send response (timeout): client will not receive
    response"; seen once in tests/ros, session 15). rmw_fastrtps takes this limit from the
    publisher profile named "service" (ros2/rmw_fastrtps#704). A client that has gone is
    answered at once, so only a client still being discovered makes the service wait.
  -->
  <publisher profile_name="service">
    <qos>
      <reliability>
        <max_blocking_time>
          <sec>5</sec>
        </max_blocking_time>
      </reliability>
    </qos>
  </publisher>
  <participant profile_name="goal_ros_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>goal_shm</transport_id>
        <transport_id>goal_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
