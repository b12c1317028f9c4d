"""ROS 2 nodes of deepc_ros (each module has a ``main(args=None)`` entry point)."""
