<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS transports on this host only: shared memory, and UDPv4 on 127.0.0.1.
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST limits discovery, not the sockets: without this file
     Fast DDS listens on 0.0.0.0 and the machine's interfaces. scripts/env.sh and the launcher
     set FASTRTPS_DEFAULT_PROFILES_FILE to it when the range is LOCALHOST (docs/security.md). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="aeroelastic_ros_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>shm</transport_id>
          <transport_id>udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
