# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The internal gains of the paper's building (eq. buildEq, w_3): the office schedule.

Shared by the seeded weather profiles (:mod:`deepc_ros.sim.building`) and the weather read
from a file (:mod:`deepc_ros.sim.weather`): real weather files carry no occupancy.
"""
from __future__ import annotations

import numpy as np

from deepc_ros.config import DT_S, WeatherConfig

__all__ = ["internal_gains"]


def internal_gains(n: int, weather: WeatherConfig, with_gains: bool = True,
                   dt_s: float = DT_S) -> np.ndarray:
    """The office schedule of the internal gains from step 0 = Monday 00:00.

    ``gains_on`` in office hours [gains_start_hour, gains_end_hour) on weekdays (every day with
    ``gains_weekend``), ``gains_off`` otherwise; unit-less, as in the paper.

    Parameters
    ----------
    n : int
        Number of steps.
    weather : WeatherConfig
        The schedule.
    with_gains : bool, optional
        False gives zeros (the ``without_gains`` scenario).
    dt_s : float, optional
        Step length [s].

    Returns
    -------
    numpy.ndarray
        Shape (n,).
    """
    if not with_gains:
        return np.zeros(n)
    hod = (np.arange(n) / (3600.0 / dt_s)) % 24.0  # the same arithmetic as disturbance_profile
    day = (np.arange(n) // int(round(86400.0 / dt_s))).astype(int)
    occupied = (hod >= weather.gains_start_hour) & (hod < weather.gains_end_hour)
    if not weather.gains_weekend:
        occupied &= (day % 7) < 5
    return np.where(occupied, weather.gains_on, weather.gains_off)
