# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The KPI functions at their edges, by hand: empty inputs, bounds at and around a limit.

What tests/test_kpi_values.py and tests/test_field_kpis.py leave open (found by the mutation
score, docs/testing.md): an empty series gives NaN, not an error; bounds that are equal are
refused, each step's own with its index; the saturation band is a fraction of the range
(u_max - u_min), not of u_max + u_min, and a step exactly on the band's edge counts; the step
length reaches every integral.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from deepc_ros import metrics


def test_an_empty_series_gives_nan() -> None:
    assert math.isnan(metrics.peak_power(np.array([])))
    assert math.isnan(metrics.time_ratio(np.array([])))
    k = metrics.summarize(np.array([20.0]), np.array([20.0]), np.array([100.0]), np.array([20.0]),
                          np.array([]), np.array([False]))
    keys = ("solve_ms_median", "solve_ms_p95", "solve_ms_max", "time_ratio")
    assert all(math.isnan(k[key]) for key in keys)


def test_equal_bounds_are_refused_naming_them() -> None:
    with pytest.raises(ValueError, match=r"^bounds u_min=300\.0, u_max=300\.0: expected "
                                         r"u_min < u_max$"):
        metrics.saturated_hours(np.array([300.0]), 300.0, 300.0)
    with pytest.raises(ValueError, match=r"^bounds u_min=200\.0, u_max=200\.0 at step 1: "
                                         r"expected u_min < u_max$"):
        metrics.saturated_hours(np.array([0.0, 200.0, 50.0]), np.array([0.0, 200.0, 0.0]),
                                np.array([600.0, 200.0, 100.0]))


def test_the_saturation_band_is_a_fraction_of_the_range() -> None:
    """Bounds [100, 400] W, tol 0.01: the band is 3 W (1 % of 300 W), not 5 W (of 500 W).

    One step each: 103 W (on the lower band's edge: counts), 104 W (outside), 397 W (on the upper
    edge: counts), 396 W (outside). Steps of 10 min: 1/6 h each side.
    """
    u = np.array([103.0, 104.0, 397.0, 396.0])
    lo, hi = metrics.saturated_hours(u, 100.0, 400.0, tol=0.01)
    assert (lo, hi) == (pytest.approx(1 / 6, rel=1e-12), pytest.approx(1 / 6, rel=1e-12))
    # 104 W is inside a band of 5 W: a band of the sum would count it
    lo_w, _ = metrics.saturated_hours(np.array([104.0]), 100.0, 400.0, tol=0.01)
    assert lo_w == 0.0
    # per-step bounds: the same rule, each step against its own
    lo2, hi2 = metrics.saturated_hours(u, np.full(4, 100.0), np.full(4, 400.0), tol=0.01)
    assert (lo2, hi2) == (lo, hi)


def test_the_step_length_reaches_every_integral() -> None:
    """Steps of 5 min (dt_s = 300): every hour figure and the energy half those of 10 min.

    The time ratio (solve time over step length) doubles.
    """
    y = np.array([18.0, 22.0, 20.0, 20.0])  # 1 K below and 1 K above the band of +-1 K at 20
    r = np.full(4, 20.0)
    u = np.array([0.0, 600.0, 300.0, 300.0])
    k10 = metrics.summarize(y, y, u, r, np.array([60.0, 60.0]), np.zeros(4, bool))
    k5 = metrics.summarize(y, y, u, r, np.array([60.0, 60.0]), np.zeros(4, bool), dt_s=300.0)
    # 10 min: discomfort, the trapezoid over the deviations [1, 1, 0, 0] K: (1 + 1) / 2 +
    # (1 + 0) / 2 + 0 = 1.5 K steps = 0.25 K h; energy 1200 W * 600 s = 0.2 kWh; 1/6 h at each
    # bound
    assert k10["tdis_kh"] == pytest.approx(0.25, rel=1e-12)
    assert k10["energy_kwh"] == pytest.approx(0.2, rel=1e-12)
    assert k10["saturated_h"] == pytest.approx(2 / 6, rel=1e-12)
    assert k10["time_ratio"] == pytest.approx(0.06 / 600, rel=1e-12)
    for key in ("tdis_kh", "energy_kwh", "saturated_h", "saturated_min_h", "saturated_max_h"):
        assert k5[key] == pytest.approx(k10[key] / 2, rel=1e-12), key
    assert k5["tdis_kh"] == pytest.approx(0.125, rel=1e-12)
    assert k5["energy_kwh"] == pytest.approx(0.1, rel=1e-12)
    assert k5["time_ratio"] == pytest.approx(0.06 / 300, rel=1e-12)


def test_summarize_evaluates_every_step_by_default() -> None:
    y = np.array([21.0, 20.0, 20.0])
    r = np.full(3, 20.0)
    k = metrics.summarize(y, y, np.array([0.0, 100.0, 200.0]), r, np.ones(3), np.zeros(3, bool))
    assert k["evaluated_steps"] == 3 and k["steps"] == 3
    assert k["rmse"] == pytest.approx(math.sqrt(1 / 3), rel=1e-12)


def test_settle_steps_rounds_hours_of_steps() -> None:
    assert metrics.settle_steps(3.0) == 18
    assert metrics.settle_steps(600.0) == 3600  # 600 h of 10 min: exact, no drift
    assert metrics.settle_steps(1.0, dt_s=300.0) == 12
    assert metrics.settle_steps(0.05) == 0  # 3 min: no whole step
