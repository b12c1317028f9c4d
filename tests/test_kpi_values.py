# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The reported figures against expectations derived by hand, never from the code under test.

RMSE, measured RMSE and smoothness (the paper's Tab. kpi: RMSE of the tracking error and the
one-step lag autocorrelation of the control input), the solve-time statistics (median, p95 and
max in numpy's default "linear" percentile definition) and the pooled multi-zone totals of
``deepc-ros kpi``. Every expected value is a literal whose arithmetic is shown beside it, or
comes from the standard library's ``statistics`` module (another implementation of the same
definition). A figure off by 1 % fails here.
"""
from __future__ import annotations

import statistics
from pathlib import Path
from typing import Dict, List

import numpy as np
import pytest

from deepc_ros.bags import kpi as bag_kpi
from deepc_ros.bags.recorded import RecordedRun
from deepc_ros.metrics import rmse, settle_steps, smoothness, summarize

REL = 1e-12  # exact arithmetic up to float rounding: a 1 % error is 1e10 times larger


def test_rmse_by_hand() -> None:
    # e = y - r = [3, -4, 0, 0]; e^2 = [9, 16, 0, 0]; mean = 25 / 4 = 6.25; sqrt = 2.5
    assert rmse([23.0, 16.0, 20.0, 20.0], [20.0] * 4) == pytest.approx(2.5, rel=REL)
    # e = [1, -1, 2, -2]; mean of squares (1 + 1 + 4 + 4) / 4 = 2.5
    assert rmse([21.0, 19.0, 22.0, 18.0], [20.0] * 4) == pytest.approx(2.5 ** 0.5, rel=REL)
    # a time-varying reference: e = [0.5, -0.5]; mean of squares 0.25; sqrt = 0.5
    assert rmse([20.5, 17.5], [20.0, 18.0]) == pytest.approx(0.5, rel=REL)


def test_smoothness_is_the_lag_1_sample_autocorrelation_by_hand() -> None:
    """The smoothness r_1 = sum_t (u_t - mean)(u_{t+1} - mean) / sum_t (u_t - mean)^2.

    The sample ACF at lag 1, both sums around the mean of the whole series; not Pearson's r of
    u[:-1], u[1:].
    """
    # u = [1, 2, 3, 4]: mean 2.5, d = [-1.5, -0.5, 0.5, 1.5]
    # num = (-1.5)(-0.5) + (-0.5)(0.5) + (0.5)(1.5) = 0.75 - 0.25 + 0.75 = 1.25
    # den = 2.25 + 0.25 + 0.25 + 2.25 = 5  ->  r_1 = 0.25  (Pearson's r of the pairs: 1)
    assert smoothness([1.0, 2.0, 3.0, 4.0]) == pytest.approx(0.25, rel=REL)
    # u = [0, 1, 0, 1]: mean 0.5, d = [-0.5, 0.5, -0.5, 0.5]; num = 3 (-0.25) = -0.75; den = 1
    assert smoothness([0.0, 1.0, 0.0, 1.0]) == pytest.approx(-0.75, rel=REL)
    # u = [2, 2, 5, 5, 2, 2]: mean 3, d = [-1, -1, 2, 2, -1, -1]
    # num = 1 - 2 + 4 - 2 + 1 = 2; den = 1 + 1 + 4 + 4 + 1 + 1 = 12  ->  1/6
    assert smoothness([2.0, 2.0, 5.0, 5.0, 2.0, 2.0]) == pytest.approx(1.0 / 6.0, rel=REL)
    # Invariant to an affine change of units (W -> kW and an offset): still 1/6.
    assert smoothness([0.5 + 2e-3 * v for v in (2.0, 2.0, 5.0, 5.0, 2.0, 2.0)]) == \
        pytest.approx(1.0 / 6.0, rel=1e-9)
    # A constant input is perfectly smooth (documented convention: 0/0 taken as 1).
    assert smoothness([3.0, 3.0, 3.0]) == 1.0


def test_solve_time_statistics_follow_numpys_linear_percentile() -> None:
    """The median / p95 / max of the solve times.

    P95 interpolates linearly between order statistics at rank 0.95 (n - 1), numpy's default and
    ``statistics.quantiles``' inclusive method.
    """
    n = 5
    steps = summarize(np.zeros(n), np.zeros(n), np.arange(n, dtype=float), np.zeros(n),
                      [10.0, 1.0, 4.0, 2.0, 3.0], np.zeros(n, bool))
    # sorted [1, 2, 3, 4, 10]: median 3; rank 0.95 * 4 = 3.8 -> 4 + 0.8 (10 - 4) = 8.8
    assert steps["solve_ms_median"] == pytest.approx(3.0, rel=REL)
    assert steps["solve_ms_p95"] == pytest.approx(8.8, rel=REL)
    assert steps["solve_ms_max"] == 10.0
    times = [0.31, 0.12, 0.5, 0.27, 0.19, 0.44, 0.23, 0.9]
    k = summarize(np.zeros(8), np.zeros(8), np.arange(8.0), np.zeros(8), times, np.zeros(8, bool))
    assert k["solve_ms_median"] == pytest.approx(statistics.median(times), rel=REL)
    assert k["solve_ms_p95"] == pytest.approx(
        statistics.quantiles(times, n=20, method="inclusive")[-1], rel=REL)
    assert k["solve_ms_max"] == max(times)


def test_summarize_leaves_out_the_settle_steps_by_hand() -> None:
    """RMSE and smoothness over the steps after ``settle``.

    Solve times, fallbacks and the step count over all steps (as documented in deepc-ros kpi's table
    footer).
    """
    r = np.full(5, 20.0)
    y_true = np.array([30.0, 23.0, 16.0, 20.0, 20.0])   # step 0 (e = 10) is settling
    y_meas = np.array([-50.0, 21.0, 19.0, 22.0, 18.0])
    u = np.array([99.0, 1.0, 2.0, 3.0, 4.0])
    d = summarize(y_true, y_meas, u, r, [5.0, 1.0, 2.0, 3.0, 4.0],
                  np.array([True, False, True, False, False]), settle=1)
    assert d["rmse"] == pytest.approx(2.5, rel=REL)                 # e = [3, -4, 0, 0]
    assert d["rmse_measured"] == pytest.approx(2.5 ** 0.5, rel=REL)  # e = [1, -1, 2, -2]
    assert d["smoothness"] == pytest.approx(0.25, rel=REL)          # u = [1, 2, 3, 4]
    # solve times over all 5 steps: sorted [1, 2, 3, 4, 5]; rank 3.8 -> 4 + 0.8 = 4.8
    assert (d["solve_ms_median"], d["solve_ms_max"]) == (3.0, 5.0)
    assert d["solve_ms_p95"] == pytest.approx(4.8, rel=REL)
    assert (d["fallbacks"], d["steps"], d["evaluated_steps"]) == (2, 5, 4)


def _zone_run(method: str, e: List[float], u: List[float], solve: List[float],
              fallback: List[bool]) -> RecordedRun:
    """One zone.

    Step 0 identification, then one control step per entry (the first of them the settle step),
    reference 20, measured error twice the true error.
    """
    status: List[Dict] = [{"k": 0, "phase": "identification", "method": method, "u": 0.0,
                           "reference": 20.0, "solve_ms": 0.0, "fallback": False}]
    y_true, y_meas = {0: 20.0}, {0: 20.0}
    for i, (ei, ui, si, fi) in enumerate(zip(e, u, solve, fallback), start=1):
        status.append({"k": i, "phase": "control", "method": method, "u": ui, "reference": 20.0,
                       "solve_ms": si, "fallback": fi})
        y_true[i], y_meas[i] = 20.0 + ei, 20.0 + 2.0 * ei
    return RecordedRun(path=Path("mem"), truncated=False, message_count=0, topics={},
                       k=np.arange(len(status)), status=status, y_true=y_true, y_measured=y_meas)


def test_pooled_zone_totals_by_hand() -> None:
    """The multi-zone total pools the zones' samples for RMSE, solve times; averages smoothness.

    Not the mean of the zones' RMSEs; the smoothness is the mean of the zones' values.
    """
    settle_hours = 600.0 / 3600.0  # one 600 s step
    assert settle_steps(settle_hours) == 1
    a = _zone_run("op", e=[100.0, 1.0, -1.0, 1.0, -1.0], u=[100.0, 1.0, 2.0, 3.0, 4.0],
                  solve=[1.0, 2.0, 3.0, 4.0, 5.0], fallback=[False, False, True, False, False])
    b = _zone_run("bl", e=[100.0, 7.0, -7.0, 7.0, -7.0], u=[100.0, 0.0, 1.0, 0.0, 1.0],
                  solve=[6.0, 7.0, 8.0, 9.0, 10.0], fallback=[False] * 5)
    z = bag_kpi.zones_kpis({"/zone_a": a, "/zone_b": b}, settle_hours)
    za, zb, total = (z["zones"]["/zone_a"]["closed_loop"], z["zones"]["/zone_b"]["closed_loop"],
                     z["total"])
    # per zone, the settle step (e = 100, u = 100) left out: RMSE 1 and 7
    assert za["rmse"] == pytest.approx(1.0, rel=REL) and zb["rmse"] == pytest.approx(7.0, rel=REL)
    # smoothness: u = [1, 2, 3, 4] -> 0.25 and u = [0, 1, 0, 1] -> -0.75 (see above)
    assert za["smoothness"] == pytest.approx(0.25, rel=REL)
    assert zb["smoothness"] == pytest.approx(-0.75, rel=REL)
    # pooled: (4 * 1^2 + 4 * 7^2) / 8 = 200 / 8 = 25 -> 5 (the mean of the RMSEs would be 4)
    assert total["rmse"] == pytest.approx(5.0, rel=REL)
    # measured error 2 e: (4 * 4 + 4 * 196) / 8 = 100 -> 10
    assert total["rmse_measured"] == pytest.approx(10.0, rel=REL)
    # the mean of the zones' values: (0.25 - 0.75) / 2 = -0.25
    assert total["smoothness"] == pytest.approx(-0.25, rel=REL)
    # solve times of all 10 closed-loop steps, 1..10: median (5 + 6) / 2 = 5.5;
    # rank 0.95 * 9 = 8.55 -> 9 + 0.55 (10 - 9) = 9.55; max 10
    assert total["solve_ms_median"] == pytest.approx(5.5, rel=REL)
    assert total["solve_ms_p95"] == pytest.approx(9.55, rel=REL)
    assert total["solve_ms_max"] == 10.0
    assert (total["fallbacks"], total["steps"], total["evaluated_steps"], total["zones"]) == \
        (1, 10, 8, 2)
    # per method over the zones that ran it: here one zone each
    assert z["methods"]["op"]["rmse"] == pytest.approx(1.0, rel=REL)
    assert z["methods"]["bl"]["rmse"] == pytest.approx(7.0, rel=REL)
    assert z["methods"]["bl"]["rmse_measured"] == pytest.approx(14.0, rel=REL)
    assert (z["methods"]["op"]["zones"], z["methods"]["bl"]["steps"]) == (1, 5)
