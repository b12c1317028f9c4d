<?xml version="1.0" encoding="UTF-8"?>
<!-- SPDX-FileCopyrightText: 2026 deepc_ros developers -->
<!-- SPDX-License-Identifier: BSD-3-Clause -->
<!-- The Fast DDS default profile of the deepc_ros nodes (deepc_ros.nodes.common.use_dds_profile),
     used only where FASTDDS_DEFAULT_PROFILES_FILE is not set. A reliable writer heartbeats every
     100 ms instead of Fast DDS's 3 s: its readers acknowledge (and ask for what they missed) at
     a heartbeat, so a node that waits for every acknowledgement before it exits (the plant, the
     replay) waits ~0.1 s instead of up to 3 s. ROS QoS (history, depth, reliability,
     durability) still comes from the nodes. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="deepc_ros_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
