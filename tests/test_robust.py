# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Imperfect forecasts (deepc_ros/sim/forecast.py) and robust bi-level DeePC (control/robust.py)."""
from __future__ import annotations

from functools import partial

import numpy as np
import pytest

from deepc_ros.config import OsqpConfig, PlantConfig
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.qp import CondensedQP
from deepc_ros.control.robust import RobustBLQP, lead_profile, uncertainty_box
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.building import BuildingPlant
from deepc_ros.sim.forecast import ForecastErrorConfig, ForecastErrorPlant, forecast_errors
from deepc_ros.sim.loop import run_closed_loop

TIGHT = OsqpConfig(eps_abs=1e-9, eps_rel=1e-9, max_iter=100000)
ERRORS = ForecastErrorConfig(ambient=2.0, solar=100.0, seed=4)


@pytest.fixture(scope="module")
def identified() -> ClosedLoopController:
    _, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method="bl"), 1)
    return ctrl


def test_forecast_errors_bounded_seeded_and_zero_at_lead_0():
    e = forecast_errors(300, 48, ERRORS)
    bound = np.array([2.0, 100.0])[None, None, :] * lead_profile(48)[None, :, None]
    assert np.all(np.abs(e) <= bound + 1e-12)
    assert np.all(e[:, 0] == 0.0)
    assert np.abs(e[:, -1]).max() > 0.5 * np.array([2.0, 100.0]).min()  # the bound is used
    assert np.array_equal(e, forecast_errors(300, 48, ERRORS))
    assert not np.array_equal(e, forecast_errors(300, 48, ForecastErrorConfig(2.0, 100.0, seed=5)))


def test_forecast_error_plant_changes_only_the_forecast():
    cfg = PlantConfig()
    true, noisy = BuildingPlant(cfg, 200), ForecastErrorPlant(cfg, 200, errors=ERRORS)
    for k in range(150):
        a, b = true.observe(), noisy.observe()
        assert a.y_measured == b.y_measured and np.array_equal(a.w_measured, b.w_measured)
        assert np.array_equal(a.forecast[0], b.forecast[0])  # lead 0 is the measurement
        assert np.all(b.forecast[:, 1] >= 0) and np.all(b.forecast[a.forecast[:, 1] == 0, 1] == 0)
        assert np.all(np.abs(b.forecast - a.forecast) <= np.array([2.0, 100.0]) + 1e-12)
        true.step(300.0)
        noisy.step(300.0)
    assert not np.array_equal(a.forecast, b.forecast)


def test_zero_uncertainty_set_robust_qp_equals_nominal_qp(identified):
    model = identified.model
    lo, hi = model.bounds(0, 600)
    nominal = CondensedQP(model.predictor("bl"), lo, hi, TIGHT)
    robust = RobustBLQP(model, lo, hi, delta=np.zeros((48, 2)), settings=TIGHT)
    rng = np.random.default_rng(0)
    for _ in range(5):
        p = rng.standard_normal(120) * 0.5
        r = np.full(48, rng.normal())
        a, b = nominal.solve(p, r), robust.solve(p, r)
        assert a.ok and b.ok
        assert np.abs(a.u - b.u).max() * model.norm.u_std < 1e-3  # W
        assert np.abs(robust.K_matrix()).max() < 1e-6


def test_zero_uncertainty_set_robust_bl_equals_nominal_bl_in_closed_loop(identified):
    """Same identification data, same imperfect forecasts, one day: the applied inputs agree."""
    data = identified.model.data
    cfg = ControllerConfig(method="bl", osqp=TIGHT)
    factory = partial(ForecastErrorPlant, errors=ERRORS)
    nominal = ClosedLoopController(cfg, ident=data)
    robust = ClosedLoopController(cfg, ident=data)
    lo, hi = robust.model.bounds(0, 600)
    robust._qps["bl"] = RobustBLQP(robust.model, lo, hi, delta=np.zeros((48, 2)), settings=TIGHT)
    ta, _ = run_closed_loop(PlantConfig(), cfg, 144, controller=nominal, plant_factory=factory)
    tb, _ = run_closed_loop(PlantConfig(), cfg, 144, controller=robust, plant_factory=factory)
    assert not ta.fallback.any() and not tb.fallback.any()
    assert np.ptp(ta.u) > 300.0
    assert np.abs(ta.u - tb.u).max() < 1e-2, np.abs(ta.u - tb.u).max()


def test_feedback_gain_is_strictly_lower_block_triangular_and_robust(identified):
    model = identified.model
    cfg = ControllerConfig(method="bl", bl_uncertainty_ambient=2.0, bl_uncertainty_solar=100.0)
    lo, hi = model.bounds(0, 600)
    delta = uncertainty_box(cfg, model.norm)
    qp = RobustBLQP(model, lo, hi, delta=delta)
    rng = np.random.default_rng(3)
    p = rng.standard_normal(120) * 0.5
    sol = qp.solve(p, np.full(48, 1.5))  # a high reference: the plan presses on u_max
    assert sol.ok
    K = qp.K_matrix()
    nw = 2
    assert K.shape == (48, 96)
    for i in range(48):
        # u_i never reacts to forecast errors of steps j >= i (eq. Kmatrix)
        assert not K[i, i * nw:].any()
    assert np.abs(K).max() > 1e-3  # and the feedback is really used
    # Robust input constraints: u = u_bar + K delta stays in the bounds for box vertices.
    ubar = qp._x[:48]
    for _ in range(200):
        d = delta.ravel() * rng.choice([-1.0, 1.0], size=96)
        u = ubar + K @ d
        assert np.all(u <= hi + 1e-4) and np.all(u >= lo - 1e-4)


def test_robust_bl_is_selected_by_the_uncertainty_config_and_runs(identified):
    cfg = ControllerConfig(method="bl", bl_uncertainty_ambient=1.0, bl_uncertainty_solar=50.0)
    ctrl = ClosedLoopController(cfg, ident=identified.model.data)
    traj, _ = run_closed_loop(PlantConfig(), cfg, 12, controller=ctrl,
                              plant_factory=partial(ForecastErrorPlant, errors=ERRORS))
    assert isinstance(ctrl.qp("bl"), RobustBLQP)
    mask = traj.control_mask()
    assert not traj.fallback[mask].any() and np.all((traj.u >= 0) & (traj.u <= 600))
