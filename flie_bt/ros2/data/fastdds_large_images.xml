<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for camera images on one host: a 16 MB shared-memory segment (the default 0.5 MB
     sends a 848x480 RGB frame as UDP fragments, whose reliable repair takes seconds), plus UDPv4 for
     other hosts. Use with FASTDDS_DEFAULT_PROFILES_FILE=<this file> in every process (docs/vehicle.md). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>flie_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>flie_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="flie_bt_large_images" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>flie_shm</transport_id>
        <transport_id>flie_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="flie_bt_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
