# Parameters of the recorder node (deepc_ros/nodes/recorder_node.py).
#
# ROS 2 --params-file format. `out` is given on the command line (run_demo.sh: --out DIR).
#
# Generated from RecorderNodeParams (deepc_ros/ros/node_params.py) by
# `deepc-ros params --write config/`: edit the dataclass, not this file.
/**:
  ros__parameters:
    # bag folder to create; empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory
    # out: ""
    # topics: []                 # unset = every topic except /rosout, /parameter_events
    discovery_period: 0.2        # s
    qos_depth: 10000             # per topic: a recorder this far behind loses the oldest samples
    chunk_size: 65536            # bytes
    flush_interval: 1.0          # s; a SIGKILL loses about this much
    metadata_interval: 2.0       # s
    # s; at stop, keep taking what had arrived before the signal until none is left, at most
    # this long
    drain_timeout: 60.0
    # s between two reads of every topic's queue (taken in batches: no executor wake-up per
    # message; doubling while nothing arrives, up to 8 x); 0: a callback per message
    poll_period: 0.02
    # s, at most, of discovery before the bag is created (a node's name can take over 2 s to
    # be seen); another node of this name seen meanwhile: exit 3 at once (0: no check)
    collision_check: 5.0
