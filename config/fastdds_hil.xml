<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS (2.14, ROS 2 Jazzy) thread settings for a HIL plant: FASTRTPS_DEFAULT_PROFILES_FILE.
     Its receive threads (shared memory and UDPv4) and its timed-events thread at SCHED_FIFO
     (scheduling_policy 1 on Linux) priority 70, below the loop's thread_priority 80, on core 0
     (affinity is a bit mask: 1 = core 0); adjust them to the machine (docs/hil.md). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>hil_shm</transport_id>
        <type>SHM</type>
        <default_reception_threads>
          <scheduling_policy>1</scheduling_policy>
          <priority>70</priority>
          <affinity>1</affinity>
        </default_reception_threads>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>hil_udp</transport_id>
        <type>UDPv4</type>
        <default_reception_threads>
          <scheduling_policy>1</scheduling_policy>
          <priority>70</priority>
          <affinity>1</affinity>
        </default_reception_threads>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="hil_plant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>hil_shm</transport_id>
          <transport_id>hil_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <timed_events_thread>
          <scheduling_policy>1</scheduling_policy>
          <priority>70</priority>
          <affinity>1</affinity>
        </timed_events_thread>
      </rtps>
    </participant>
  </profiles>
</dds>
