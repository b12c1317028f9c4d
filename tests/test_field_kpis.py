# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The building-control field's KPIs (deepc_ros/metrics.py) against values worked out by hand.

Thermal discomfort is BOPTEST's ``tdis_tot`` (trapezoidal integral of the deviation outside the
comfort band, K h), energy the integral of the held heating power (kWh), peak power the
largest input (W), saturated hours the time at a bound (h) and the time ratio BOPTEST's
``time_rat`` (mean computation time per step / step length). Every expected value is a literal
with its arithmetic beside it.
"""
from __future__ import annotations

import numpy as np
import pytest

from deepc_ros.metrics import (FIELD_KPI_KEYS, heating_energy, peak_power, saturated_hours,
                               summarize,
                               thermal_discomfort, time_ratio)

REL = 1e-12


def test_thermal_discomfort_by_hand() -> None:
    # band [20, 22]: y = [20, 19, 22.5, 21] -> deviation [0, 1, 0.5, 0] trapezoid, dx = 600
    # s = 1/6 h: ((0 + 1) / 2 + (1 + 0.5) / 2 + (0.5 + 0) / 2) / 6 = 1.5 / 6 = 0.25 K h
    assert thermal_discomfort([20.0, 19.0, 22.5, 21.0], 20.0, 22.0) == pytest.approx(0.25, rel=REL)
    # a band that moves with the schedule: lower [18, 20], upper [20, 22], y = [17, 23]
    # deviation [1, 1]: (1 + 1) / 2 * (1/6) = 1/6 K h
    assert thermal_discomfort([17.0, 23.0], [18.0, 20.0], [20.0, 22.0]) == pytest.approx(1 / 6,
                                                                                         rel=REL)
    # inside the band: nothing; one sample has no duration
    assert thermal_discomfort([21.0, 21.5, 20.5], 20.0, 22.0) == 0.0
    assert thermal_discomfort([15.0], 20.0, 22.0) == 0.0
    # hourly samples (dt 3600 s): deviation [2, 0, 2] -> (2 + 0) / 2 + (0 + 2) / 2 = 2 K h
    assert thermal_discomfort([18.0, 21.0, 24.0], 20.0, 22.0, dt_s=3600.0) == pytest.approx(2.0,
                                                                                            rel=REL)


def test_energy_peak_saturation_and_time_ratio_by_hand() -> None:
    # (600 + 300 + 0 + 600) W * 600 s = 900 000 J = 900 000 / 3.6e6 kWh = 0.25 kWh
    assert heating_energy([600.0, 300.0, 0.0, 600.0]) == pytest.approx(0.25, rel=REL)
    assert peak_power([120.0, 599.0, 30.0]) == 599.0
    # bounds [0, 600], tolerance 1e-3 * 600 = 0.6 W: at u_min 0 and 0.3 (2 steps = 2/6 h),
    # at u_max 599.5, 600, 600 (3 steps = 0.5 h); 1.0 and 300 are neither
    lo, hi = saturated_hours([0.0, 0.3, 1.0, 300.0, 599.5, 600.0, 600.0], 0.0, 600.0)
    assert (lo, hi) == (pytest.approx(1 / 3, rel=REL), pytest.approx(0.5, rel=REL))
    # mean of [1, 2, 3] ms = 2 ms = 0.002 s per 600 s step: 0.002 / 600 = 3.333...e-6
    assert time_ratio([1.0, 2.0, 3.0]) == pytest.approx(0.002 / 600, rel=REL)
    with pytest.raises(ValueError, match="u_min=600.0, u_max=0.0"):
        saturated_hours([1.0], 600.0, 0.0)


def test_summarize_adds_the_field_kpis_over_the_evaluated_steps() -> None:
    # 5 steps, the first (settle = 1) left out: r = 21 throughout, band +- 1 K -> [20, 22]
    y = np.array([15.0, 19.0, 21.0, 23.5, 21.0])  # evaluated deviations [1, 0, 1.5, 0]
    u = np.array([600.0, 600.0, 300.0, 0.0, 150.0])
    d = summarize(y, y, u, np.full(5, 21.0), [4.0, 1.0, 2.0, 3.0, 5.0], np.zeros(5, bool), settle=1)
    assert set(FIELD_KPI_KEYS) <= set(d)
    # trapezoid: ((1 + 0) + (0 + 1.5) + (1.5 + 0)) / 2 / 6 = 4 / 12 = 1/3 K h
    assert d["tdis_kh"] == pytest.approx(1 / 3, rel=REL)
    # (600 + 300 + 0 + 150) W * 600 s / 3.6e6 = 630 000 / 3.6e6 = 0.175 kWh
    assert d["energy_kwh"] == pytest.approx(0.175, rel=REL)
    assert d["peak_w"] == 600.0  # the settled-out 600 W of step 0 does not count, step 1's does
    # at u_max: step 1 (1/6 h); at u_min: step 3 (1/6 h)
    assert (d["saturated_max_h"], d["saturated_min_h"]) == (pytest.approx(1 / 6),
                                                            pytest.approx(1 / 6))
    assert d["saturated_h"] == pytest.approx(1 / 3, rel=REL)
    # time ratio over all 5 solves: mean (4 + 1 + 2 + 3 + 5) / 5 = 3 ms -> 0.003 / 600 = 5e-6
    assert d["time_ratio"] == pytest.approx(5e-6, rel=REL)
    # other bounds and band: u clipped to [0, 300] W is [300, 300, 0, 150] over
    # the evaluated steps: 3 saturated steps = 0.5 h; band +- 2 K -> [19, 23]:
    # only 23.5 leaves it: ((0 + 0) + (0 + 0.5) + (0.5 + 0)) / 2 / 6 = 1/12 K h
    d2 = summarize(y, y, np.minimum(u, 300.0), np.full(5, 21.0), [1.0] * 5, np.zeros(5, bool),
                   settle=1,
                   u_bounds=(0.0, 300.0), comfort_band=2.0)
    # steps 1, 2 at 300 and 3 at 0; 4 at 150 not
    assert d2["saturated_h"] == pytest.approx(0.5, rel=REL)
    assert d2["tdis_kh"] == pytest.approx(1 / 12, rel=REL)
