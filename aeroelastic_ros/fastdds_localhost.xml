<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS on this host only, tuned for the 1 kHz telemetry of a loaded 2-core machine.

     Transports: shared memory, and UDPv4 on 127.0.0.1. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
     limits discovery, not the sockets: without this file Fast DDS listens on 0.0.0.0 and the
     machine's interfaces. scripts/env.sh and the launcher set FASTRTPS_DEFAULT_PROFILES_FILE to it
     when the range is LOCALHOST (docs/security.md).

     Losslessness (docs/robustness.md, "The composed system"): a reader whose receive thread a busy
     neighbour delays drops shared-memory descriptors once its port queue is full; a reliable
     writer resends them only when the reader answers a heartbeat, and only while they are still
     in its history. Fast DDS's defaults (a 512-descriptor port, one heartbeat every 3 s against a
     history of 1 s of samples) made such a drop permanent. Here a port holds 4096 descriptors
     (1 s of the four telemetry topics), writers send a heartbeat every 100 ms. -->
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
        <segment_size>4194304</segment_size>
        <port_queue_capacity>4096</port_queue_capacity>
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
    <data_writer profile_name="aeroelastic_ros_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
