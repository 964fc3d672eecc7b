<?xml version="1.0" encoding="UTF-8" ?>
<!-- UDP on the loopback only, no shared memory (rig_common/core/experiments.py,
     UDP_LOOPBACK_PROFILE): the DDS participant of the real-time recorder and of every node started
     again after it died.
     A recorder paused for a few seconds on shared memory stopped both control loops for 2 s, and
     sometimes never received again (docs/reliability.md, "recorder paused"). A restarted node
     on shared memory can take its dead predecessor's port number while the survivors still
     write into the old segment, and hear nothing (docs/reliability.md, "controller
     restarted"). Loaded with ROS_AUTOMATIC_DISCOVERY_RANGE
     SYSTEM_DEFAULT, because under LOCALHOST rmw_fastrtps replaces the profile's transports;
     the whitelist keeps discovery and data on 127.0.0.1.
     receiveBufferSize: the default socket buffer (net.core.rmem_default, 208 KiB here) holds 166
     datagrams of 300 bytes, 50 ms of the planar graph's streams to the recorder; whenever the
     loops kept the recorder off the CPU for longer, the kernel dropped the rest (the `d` count
     of `ss -uampn`). 4 MiB is asked for (Linux caps it at net.core.rmem_max and doubles it):
     6553 such datagrams, about 2 s. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_loopback" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>udp_loopback</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
