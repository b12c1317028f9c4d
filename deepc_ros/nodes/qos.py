# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The loop's QoS, stamps and forecast messages, as the plant and controller nodes use them.

Topic names, message types and the step convention (stamps ``k * 600 s``, the step in the
package's own messages) are :mod:`deepc_ros.ros.wire`'s, which the bag tools share without
rclpy.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional, Tuple

from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

from deepc_ros.ros import wire

if TYPE_CHECKING:
    import numpy as np

__all__ = ["loop_qos", "set_stamp", "read_forecast"]


def loop_qos(depth: int) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``.

    Deep enough that a recorder that lags behind the lockstep loop for a while loses nothing,
    without KEEP_ALL back-pressure on the loop.
    """
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)


def set_stamp(msg: Any, k: int) -> None:
    """Stamp a message with the simulation time of step ``k`` (``header.stamp = k * 600 s``)."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)


def read_forecast(msg: Any, rows: int
                  ) -> Tuple[Optional[int], Optional["np.ndarray"], Optional[str]]:
    """(step, rows x 2 array, problem) of a ``deepc_ros_interfaces/Forecast``.

    The core's :func:`deepc_ros.control.faults.forecast_of_message`, which the bag reader uses too.
    """
    from deepc_ros.control.faults import forecast_of_message

    return forecast_of_message(msg, rows)
