<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for pgp-fetch: traffic stays on this machine. A 16 MB shared-memory
     segment carries camera images in about 3 ms; UDP is limited to loopback; extra initial
     discovery announcements make nodes match in well under a second: 40 at 50 ms (a 2 s
     window). With 10 (0.5 s), a freshly started planner was matched by a running client
     only at the next periodic announcement, 3.5 s after its start, in 5 of 8 starts;
     with 40, 6 of 6 within 0.9 s (docs/hardening.md). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>pgp_shm</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>pgp_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="pgp_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>pgp_shm</transport_id>
          <transport_id>pgp_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>40</count>
              <period>
                <sec>0</sec>
                <nanosec>50000000</nanosec>
              </period>
            </initialAnnouncements>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
