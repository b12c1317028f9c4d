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

__all__ = ["loop_qos", "set_stamp", "read_forecast", "publish_weather"]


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


def publish_weather(obs: Any, stamp: Tuple[int, int], dist: Any, dist_pub: Any, forecast: Any,
                    forecast_pub: Any) -> None:
    """Publish a plant step's measured disturbance and forecast (the messages are reused).

    Parameters
    ----------
    obs : object
        What the plant shows at its step (``k``, ``w_measured``, ``forecast``).
    stamp : tuple of int
        The step's stamp (sec, nanosec).
    dist, forecast : object
        The ``Disturbance`` and ``Forecast`` messages to fill.
    dist_pub, forecast_pub : object
        Their publishers.
    """
    dist.header.stamp.sec, dist.header.stamp.nanosec = stamp
    dist.step = int(obs.k)
    dist.ambient_degc, dist.solar_w_m2 = float(obs.w_measured[0]), float(obs.w_measured[1])
    dist_pub.publish(dist)
    forecast.header.stamp.sec, forecast.header.stamp.nanosec = stamp
    forecast.first_step = int(obs.k)
    forecast.ambient_degc, forecast.solar_w_m2 = obs.forecast[:, 0], obs.forecast[:, 1]
    forecast_pub.publish(forecast)
