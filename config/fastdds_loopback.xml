<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS settings of Pincer's Python participants (rclpy: sim_bridge, the trial runner, launch_scripts/ros2)
     when PINCER_DDS_NETWORK=loopback (launch_scripts/env.sh). UDP on 127.0.0.1 only, as the Rust nodes: RustDDS
     then sends them samples up to the loopback MTU in one datagram (its fragments of a service reply never reach
     a Fast DDS client, docs/graph.md), and 4 MB socket buffers take the camera stream. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>pincer_udp_loopback</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="pincer_loopback" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>pincer_udp_loopback</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
