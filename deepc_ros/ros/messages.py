# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The loop's messages read as the core's values, without rclpy.

The controller node and the bag reader (:mod:`deepc_ros.bags.recorded`) read a
``deepc_ros_interfaces/Forecast`` (rclpy's message class and mcap_ros2's decoded object alike)
with :func:`forecast_of_message`; the values are then judged by :mod:`deepc_ros.control.checks`.
"""
from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np


from deepc_ros.control.checks import WRONG_SHAPE, Problem
from deepc_ros.ros.wire import STEP_S

__all__ = [
    "forecast_of_message",
]


def forecast_of_message(msg: object, rows: int
                        ) -> Tuple[int, Optional[np.ndarray], Optional[Problem]]:
    """(step, rows x 2 array, layout problem) of a ``deepc_ros_interfaces/Forecast``.

    The controller node and the bag reader (:mod:`deepc_ros.bags.recorded`) both read a
    forecast message with this function (rclpy's message class and mcap_ros2's decoded object
    alike). The step is ``first_step``; the data (columns ambient, solar) are None and the
    problem names the fault if the message does not hold ``rows`` values of each, ``step_s``
    apart. The numbers are checked by :func:`forecast_problem` (in :meth:`StepSync.forecast`).

    Parameters
    ----------
    msg : object
        The message (fields ``first_step``, ``step_s``, ``ambient_degc``, ``solar_w_m2``).
    rows : int
        Rows expected (the controller's tf).

    Returns
    -------
    tuple
        (step, data or None, Problem or None).
    """
    m: Any = msg
    k = int(m.first_step)
    n_amb, n_sol = len(m.ambient_degc), len(m.solar_w_m2)
    if n_amb != rows or n_sol != rows:
        return k, None, Problem(f"{n_amb} ambient and {n_sol} solar values: expected {rows} "
                                "of each", WRONG_SHAPE)
    if m.step_s != STEP_S:
        return k, None, Problem(f"step_s {m.step_s!r}: expected {STEP_S:g} s", WRONG_SHAPE)
    return k, np.column_stack((np.asarray(m.ambient_degc, dtype=float),
                               np.asarray(m.solar_w_m2, dtype=float))), None
