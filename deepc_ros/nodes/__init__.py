# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""ROS 2 nodes of deepc_ros (each node module has a ``main(args=None)`` entry point).

The only subpackage that imports rclpy. This ``__init__`` imports nothing, so that
``import deepc_ros.nodes.<module>`` pays only for what that module needs.

Modules
-------
plant_node
    The simulated building of the core (``BuildingPlant``) on ROS 2.
controller_node
    The core's ``ClosedLoopController`` on ROS 2.
recorder_node
    Writes topics into a rosbag2 bag folder with MCAP storage.
replay_node
    Publishes a recorded bag again, like ``ros2 bag play``.
live_node
    ``deepc-ros live``: the loop's topics served to Foxglove over its WebSocket protocol.
set_method
    ``set-method NAME``: switch a running controller's method.
lifecycle
    ``deepc-ros lifecycle NODE COMMAND ...``: drive a managed node's lifecycle services.
zones_node
    N zones (plant and/or controller nodes) composed into one process, one executor.
common
    What the plant and controller nodes share: QoS, array messages, parameters, the node process.
"""

__all__ = ["common", "controller_node", "lifecycle", "live_node", "plant_node", "recorder_node",
           "replay_node", "set_method", "zones_node"]
