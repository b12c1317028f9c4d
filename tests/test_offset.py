# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The offset measurement (deepc_ros/studies/offset.py) and its variants (control/offset.py)."""
from __future__ import annotations

from dataclasses import replace
from functools import partial

import numpy as np
import pytest

from deepc_ros.config import ConfigError, PlantConfig, WeatherConfig
from deepc_ros.control import methods
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.offset import OffsetQP
from deepc_ros.control.qp import CondensedQP
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.building import disturbance_profile
from deepc_ros.sim.loop import run_closed_loop
from deepc_ros.studies.offset import (GainsProfilePlant, VariantController, VariantModel,
                                      initial_condition_carry_over, office_hours, offset_metrics,
                                      unsaturated)

NO_GAINS = replace(WeatherConfig(), gains_on=0.0, gains_off=0.0)


@pytest.fixture(scope="module")
def identified() -> ClosedLoopController:
    """A controller after its identification experiment (seed 0, with gains)."""
    _, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(), 1)
    return ctrl


def test_office_hours_is_the_gains_schedule():
    w = WeatherConfig()
    k = np.arange(14 * 144)
    gains = disturbance_profile(k.size, w, seed=3)[:, 2]
    assert np.array_equal(office_hours(k, w), gains == w.gains_on)


def test_unsaturated_needs_the_whole_window_inside():
    u = np.array([300, 300, 0, 300, 300, 300, 600, 300.0])
    assert unsaturated(u, 0, 600, window=2).tolist() == [False, False, False, False, False, True,
                                                         False, False]


def test_offset_metrics_split_regimes_and_exclude_saturation():
    cfg = ControllerConfig(method="arx")
    traj, _ = run_closed_loop(PlantConfig(), cfg, 3 * 144)  # Sat, Sun, Mon
    pred1 = np.full(traj.k.size, np.nan)
    m = offset_metrics(traj, WeatherConfig(), 0.0, 600.0, pred1)
    assert m["n_office"] > 0 and m["n_off_hours"] > 0
    assert m["n_office"] + m["n_off_hours"] <= m["n_flat_unsat"] <= m["n_flat"]
    assert 0.0 <= m["flat_saturated_share"] < 1.0
    assert abs(m["offset_office"]) < 0.1 and np.isnan(m["pred1_bias_office"])


def test_offset_qp_is_the_condensed_qp_with_a_shifted_reference(identified):
    model = identified.model
    lo, hi = model.bounds(0, 600)
    rng = np.random.default_rng(1)
    p = rng.standard_normal(6 * 4 + 96) * 0.3
    r = np.full(48, 0.5)
    for method in ("arx", "op", "bl", "iv"):
        base = model.predictor(method)
        c = rng.standard_normal(48) * 0.1
        qp = OffsetQP(base, c, lo, hi, 6, 2)
        qp.d = 0.05
        ref = CondensedQP(base, lo, hi).solve(p, r - c - 0.05)
        sol = qp.solve(p, r)
        assert sol.ok and np.allclose(sol.u, ref.u, atol=1e-6)
        assert np.allclose(sol.y, ref.y + c + 0.05, atol=1e-9)  # the plan includes the shift
        assert np.allclose(qp.predictor.predict(p, sol.u), base.predict(p, sol.u) + c + 0.05)


def test_disturbance_estimate_is_the_one_step_error_and_resets_on_a_gap(identified):
    model = identified.model
    lo, hi = model.bounds(0, 600)
    base = model.predictor("arx")
    qp = OffsetQP(base, None, lo, hi, 6, 2, estimate=True, gain=1.0)
    rng = np.random.default_rng(2)
    p0 = rng.standard_normal(120) * 0.3
    sol = qp.solve(p0, np.zeros(48))
    # The next known vector: histories shifted by one,
    # the applied input and a new measurement appended.
    p1 = p0.copy()
    p1[:5], p1[5] = p0[1:6], sol.u[0]
    p1[6:16], p1[16:18] = p0[8:18], [0.1, -0.2]
    p1[18:23], p1[23] = p0[19:24], 0.7
    qp.solve(p1, np.zeros(48))
    expected = 0.7 - base.predict(p0, sol.u)[0]
    assert qp.d == pytest.approx(expected, abs=1e-9)
    qp.solve(rng.standard_normal(120), np.zeros(48))  # not a continuation of p1
    assert qp.d == 0.0


def test_affine_arx_constant_follows_the_recursion(identified):
    pred, c = methods.get("arx").build_affine(identified.model)
    arx = pred.meta["model"]
    expected = np.zeros(48)
    for j in range(48):
        expected[j] = arx.const + sum(arx.a[i] * expected[j - 1 - i] for i in range(arx.na)
                                      if j - 1 - i >= 0)
    assert np.allclose(c, expected)


@pytest.mark.parametrize("method", ["op", "bl", "iv"])
def test_affine_deepc_constant_is_small_on_centred_data(identified, method):
    """With centred data the constant column has (almost) nothing left to explain."""
    pred, c = methods.get(method).build_affine(identified.model)
    plain = identified.model.predictor(method)
    assert np.abs(c).max() < 0.1  # normalised units (y_std ~ 1.5 K)
    assert np.abs(pred.G - plain.G).max() < 0.05


def test_variant_model_knobs(identified):
    data, cfg = identified.model.data, identified.cfg
    v = VariantModel(data, cfg, center=False, drop_latest_y=True)
    assert v.norm.u_mean == 0.0 and v.norm.y_mean == 0.0 and np.all(v.norm.w_mean == 0.0)
    for method in ("op", "bl", "iv"):
        co = initial_condition_carry_over(v.predictor(method), cfg.tini, 2)
        F = v.predictor(method).F
        assert np.abs(F[:, 6 + 12 + 5]).max() < 1e-9, method  # y_k no longer enters
        assert np.isfinite(co).all()
    assert np.abs(v.predictor("arx").F[:, 6 + 12 + 5]).max() > 0.1  # ARX keeps the measured y_k


def test_offset_free_removes_the_offset_of_a_bias_change():
    """A bias that appears after identification offsets the controller; offset_free removes it."""
    plant = PlantConfig(scenario="with_gains", weather=NO_GAINS)
    factory = partial(GainsProfilePlant, switch_step=720, before=0.0, after=1.0)
    out = {}
    for free in (False, True):
        cfg = ControllerConfig(method="iv", offset_free=free)
        traj, ctrl = run_closed_loop(plant, cfg, 2 * 144, plant_factory=factory)
        assert ctrl.fallbacks == 0
        out[free] = offset_metrics(traj, NO_GAINS, 0.0, 600.0)["offset_flat_unsat"]
    assert out[False] > 0.04
    assert abs(out[True]) < 0.015


def test_gains_profile_plant_adds_the_bias_at_the_switch():
    base = GainsProfilePlant(PlantConfig(weather=NO_GAINS), 100, 48, switch_step=40, before=0.5,
                             after=2.0)
    assert np.all(base.w[:40, 2] == 0.5) and np.all(base.w[40:, 2] == 2.0)


def test_variant_controller_builds_its_variant_model():
    ctrl = VariantController(ControllerConfig(method="arx"), center=False)
    run_closed_loop(PlantConfig(), ctrl.cfg, 2, controller=ctrl)
    assert isinstance(ctrl.model, VariantModel) and ctrl.model.norm.y_mean == 0.0


@pytest.mark.parametrize("kwargs, match", [
    ({"offset_filter": 0.0}, "offset_filter=0.0: expected a gain in"),
    ({"offset_filter": 1.5}, "offset_filter=1.5"),
    ({"offset_free": True, "formulation": "lifted"}, "need formulation 'condensed'"),
    ({"affine": True, "formulation": "lifted"}, "need formulation 'condensed'"),
    ({"bl_uncertainty_solar": -1.0}, "expected >= 0"),
])
def test_offset_and_robust_options_validated(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ControllerConfig(**kwargs)


def test_options_default_off():
    c = ControllerConfig()
    assert not c.offset_free and not c.affine and not c.robust_bl
