<?xml version="1.0" encoding="UTF-8" ?>
<!-- The real-time recorder's DDS participant (rig_common/experiments.py, RECORDER_DDS_PROFILE):
     UDP on the loopback only, no shared memory. A recorder paused for a few seconds on shared
     memory stopped both control loops for 2 s, and sometimes never received again
     (docs/reliability.md, "recorder paused"). Loaded with ROS_AUTOMATIC_DISCOVERY_RANGE
     SYSTEM_DEFAULT, because under LOCALHOST rmw_fastrtps replaces the profile's transports;
     the whitelist keeps discovery and data on 127.0.0.1. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="recorder_udp_loopback" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>udp_loopback</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
