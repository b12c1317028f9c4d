# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What the nodes, the bag tools and the benchmarks agree on, without rclpy.

Nothing here imports rclpy: these modules are the contract of the wire and of the nodes'
configuration, usable (and tested) without a ROS context.

* :mod:`~deepc_ros.ros.wire` - topics, their types, QoS depths, stamps and steps;
* :mod:`~deepc_ros.ros.interfaces` - the interface package's message definitions;
* :mod:`~deepc_ros.ros.params` - the one params-file reader and writer (ROS 2 YAML);
* :mod:`~deepc_ros.ros.node_params` - one validated dataclass per node's parameters;
* :mod:`~deepc_ros.ros.diagnostics` - the /diagnostics levels' rules;
* :mod:`~deepc_ros.ros.zones` - N zones' namespaces and per-zone parameters.

The layers, bottom to top: the base (:mod:`deepc_ros.config`, :mod:`deepc_ros.metrics`,
:mod:`deepc_ros.errors`, :mod:`deepc_ros.jsonio`), the core (:mod:`deepc_ros.control`,
:mod:`deepc_ros.sim`), this package, the applications (:mod:`deepc_ros.bags`,
:mod:`deepc_ros.studies`), and the ROS 2 nodes (:mod:`deepc_ros.nodes`) and the command line on
top. ``tests/test_structure.py`` enforces that order.
"""

__all__ = ["diagnostics", "interfaces", "node_params", "params", "typesupport", "wire", "zones"]
