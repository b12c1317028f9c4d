# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""rosbag2 (MCAP) bags without rclpy.

Writing, reading, recorded runs, KPIs, replay and offline evaluation.

Names are re-exported lazily (PEP 562); the ``kpi`` and ``evaluate`` command modules are used
through their ``main`` functions (``deepc-ros kpi``, ``deepc-ros evaluate``).

Modules
-------
bagfile
    ``BagWriter`` / ``BagReader``: MCAP rosbag2 storage with ROS 2 CDR messages.
recorded
    A recorded closed-loop run read from a bag; identification data from a bag.
kpi
    ``deepc-ros kpi``: the paper's KPIs of recorded runs, per zone and in total.
evaluate
    ``deepc-ros evaluate``: re-run controllers offline on a recorded run.
replay
    The replay plan and QoS of a bag (used by the replay node).
"""
from __future__ import annotations

from deepc_ros._lazy import lazy_loader

# public name -> the module of this package that defines it
_EXPORTS = {
    **dict.fromkeys(["BagError", "BagReader", "BagTruncatedWarning", "BagWriter"], "bagfile"),
    **dict.fromkeys(["RecordedRun", "identification_from_bag", "read_run"], "recorded"),
    **dict.fromkeys(["ReplayPlan", "plan_replay"], "replay"),
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_loader(__name__, _EXPORTS)
