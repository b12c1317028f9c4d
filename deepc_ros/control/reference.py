# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Day/night set-point schedule of the zone temperature (the tracking reference)."""
from __future__ import annotations

import numpy as np

from deepc_ros.config import DT_S, ReferenceConfig

__all__ = [
    "setpoint",
]


def setpoint(k: np.ndarray | int, cfg: ReferenceConfig, dt_s: float = DT_S) -> np.ndarray:
    """Reference temperature at step(s) k; step 0 is 00:00 of day 0.

    Parameters
    ----------
    k : numpy.ndarray or int
        Step index or indices.
    cfg : ReferenceConfig
        Day/night schedule.
    dt_s : float, optional
        Step length [s].

    Returns
    -------
    numpy.ndarray
        Set point [degC], shaped like k.
    """
    hod = (np.asarray(k, dtype=float) * dt_s / 3600.0) % 24.0
    day = (hod >= cfg.day_start_hour) & (hod < cfg.day_end_hour)
    return np.where(day, cfg.day_setpoint, cfg.night_setpoint)
