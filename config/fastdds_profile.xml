<?xml version="1.0" encoding="UTF-8" ?>
<!-- The Fast DDS participant profile of the package's nodes (nodes/main.py run_node uses it
     unless FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE is set).
     A participant announces itself every 0.25 s instead of every 3 s: when its first
     announcements are lost (they often are at start-up), the others discover a new or
     restarted node within 0.25 s, not up to 3 s later. Nothing else changes. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="wmr_controller_node" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
