# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Unit tests of the numerical core: Hankel blocks, normalisation, predictors, QP, controller."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from deepc_ros.config import ConfigError, OsqpConfig, PlantConfig, build
from deepc_ros.control.arx import fit_arx
from deepc_ros.control.bilevel import bl_maps, bl_predictor, kkt_matrix
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.hankel import DataBlocks, hankel, known_vector
from deepc_ros.control.identification import (IdentificationData, IdentificationError, Normalizer,
                                              check_persistent_excitation, excitation_signal)
from deepc_ros.control.instrumental import iv_gain, iv_predictor
from deepc_ros.control.model import DataModel
from deepc_ros.control.projection import op_predictor
from deepc_ros.control.qp import CondensedQP
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.building import A, B, C, E, BuildingPlant, equilibrium
from deepc_ros.sim.loop import run_closed_loop

TINI, TF = 6, 48


def ident_data(noise: float = 0.05, scenario: str = "with_gains", T: int = 720,
               seed: int = 0) -> IdentificationData:
    """Run the identification experiment open loop on the plant."""
    cfg = ControllerConfig(ident_steps=T)
    plant = BuildingPlant(PlantConfig(scenario=scenario, seed=seed, noise_amplitude=noise), T + 1)
    u = excitation_signal(T, 0.0, 600.0, cfg.excitation_seed)
    w, y = [], []
    for k in range(T):
        o = plant.observe()
        w.append(o.w_measured)
        y.append(o.y_measured)
        plant.step(u[k])
    y.append(plant.observe().y_measured)
    return IdentificationData(u, np.array(w), np.array(y))


# -- Hankel and normalisation ----------------------------------------------------------------

def test_hankel_shape_and_values():
    x = np.arange(10.0)
    H = hankel(x, 4)
    assert H.shape == (4, 7)
    assert np.array_equal(H[:, 0], [0, 1, 2, 3])
    assert np.array_equal(H[2], np.arange(2, 9))
    X = np.column_stack([np.arange(6.0), 10 + np.arange(6.0)])
    H2 = hankel(X, 3)
    assert H2.shape == (6, 4)
    # time-major: channels of t, then of t+1
    assert np.array_equal(H2[:, 1], [1, 11, 2, 12, 3, 13])


def test_hankel_rejects_too_deep():
    with pytest.raises(ValueError, match="depth 11"):
        hankel(np.arange(10.0), 11)


def test_normalizer_statistics_and_inverse():
    d = ident_data()
    n = d.normalizer()
    un, wn, yn = n.u(d.u), n.w(d.w), n.y(d.y[:d.T])
    assert abs(un.mean()) < 1e-12 and abs(un.std() - 1) < 1e-12
    assert np.allclose(wn.mean(axis=0), 0, atol=1e-12) and np.allclose(wn.std(axis=0), 1)
    assert abs(yn.mean()) < 1e-12 and abs(yn.std() - 1) < 1e-12
    assert np.allclose(n.u_phys(un), d.u) and np.allclose(n.y_phys(yn), d.y[:d.T])


def test_normalizer_rejects_constant_signal():
    with pytest.raises(IdentificationError, match="constant"):
        Normalizer.from_data(np.ones(10), np.random.default_rng(0).normal(size=(10, 2)),
                             np.arange(10.0))


def test_block_alignment_matches_online_known_vector():
    """Hankel column j is the window the controller sees at k = j + Tini (hankel.py docstring)."""
    d = ident_data()
    n = d.normalizer()
    un, wn, yn = n.u(d.u), n.w(d.w), n.y(d.y)
    b = DataBlocks.from_signals(un, wn, yn[1:], TINI, TF)
    assert b.Up.shape == (TINI, 720 - TINI - TF + 1)
    assert b.Wp.shape == (2 * TINI, b.columns) and b.Wf.shape == (2 * TF, b.columns)
    for j in (0, 17, b.columns - 1):
        k = j + TINI
        p = known_vector(un[k - TINI:k], wn[k - TINI:k], yn[k - TINI + 1:k + 1], wn[k:k + TF])
        assert np.array_equal(b.known[:, j], p)
        assert np.array_equal(b.Uf[:, j], un[k:k + TF])
        assert np.array_equal(b.Yf[:, j], yn[k + 1:k + 1 + TF])  # y_{k+1..k+Tf}


def test_controller_known_vector_is_the_normalised_parts_bit_for_bit():
    """ClosedLoopController.known normalises in one pass what known_vector joins part by part."""
    ctrl = ClosedLoopController(ControllerConfig(), ident=ident_data())
    rng = np.random.default_rng(3)
    u, w, y = rng.uniform(0, 600, TINI), rng.normal(5, 3, (TINI, 2)), rng.normal(20, 1, TINI)
    ctrl.preload_history(u, w, y)
    forecast = np.column_stack([rng.normal(5, 3, TF), rng.uniform(0, 600, TF)])
    n = ctrl.model.norm
    expected = known_vector(n.u(u), n.w(w), n.y(y), n.w(forecast))
    assert np.array_equal(ctrl.known(forecast), expected)
    ctrl.set_model(DataModel(ident_data(seed=1), ctrl.cfg))  # another normalisation
    n = ctrl.model.norm
    assert np.array_equal(ctrl.known(forecast), known_vector(n.u(u), n.w(w), n.y(y),
                                                             n.w(forecast)))


def test_set_model_rebuilds_the_qps_and_keeps_the_plan():
    """A model set at run time is the one the QPs are built from; the last plan carries over."""
    traj, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method="op"), 20)
    old_model, old_qp = ctrl.model, ctrl.qp("op")
    plan_w = old_model.norm.u_phys(ctrl._plan_n)
    new_model = DataModel(ident_data(seed=2), ctrl.cfg)
    ctrl.set_model(new_model)
    qp = ctrl.qp("op")
    assert ctrl.model is new_model and qp is not old_qp
    expected = new_model.predictor("op")
    assert np.array_equal(qp.predictor.F, expected.F) and np.array_equal(qp.predictor.G,
                                                                         expected.G)
    assert not np.allclose(qp.predictor.F, old_qp.predictor.F)
    assert np.allclose(new_model.norm.u_phys(ctrl._plan_n), plan_w, rtol=0, atol=1e-9)  # W
    plant = BuildingPlant(PlantConfig(), 800, horizon=TF)
    obs = plant.observe()
    u = ctrl.step(len(traj.u), obs.y_measured, obs.forecast)
    assert ctrl.last.phase == "control" and not ctrl.last.fallback and 0.0 <= u <= 600.0


def test_bounds_widened_at_run_time_reach_the_plan():
    """After narrowing and widening the bounds, plans use the wide range again (no stale clip)."""
    traj, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method="arx"), 0)
    k = len(traj.u)  # the identification is over: the next step builds the model and controls
    cold = np.column_stack([np.full(TF, -10.0), np.zeros(TF)])  # ambient degC, solar W/m2
    ctrl.set_bounds(0.0, 50.0)
    for _ in range(3):
        u = ctrl.step(k, 17.0, cold)
        k += 1
        assert u == pytest.approx(50.0, abs=1e-3) and ctrl.last.u_plan.max() <= 50.0
    ctrl.set_bounds(0.0, 600.0)
    u = ctrl.step(k, 17.0, cold)
    assert u > 100.0 and ctrl.last.u_plan.max() > 100.0


def test_plant_matches_printed_model():
    assert A.shape == (3, 3) and A[0, 0] == 0.8511 and A[2, 2] == 0.7541
    assert B[0] == 0.0035 and E[2, 2] == pytest.approx(0.1960444) and C[0] == 1
    x = equilibrium(300.0, np.array([0.0, 0.0, 0.0]))
    assert np.allclose(A @ x + B * 300.0, x)


def test_profiles_of_a_longer_run_extend_a_shorter_one():
    short, long_ = BuildingPlant(PlantConfig(seed=2), 300), BuildingPlant(PlantConfig(seed=2), 2000)
    assert np.array_equal(short.w, long_.w[:short.w.shape[0]])
    assert np.array_equal(short.noise, long_.noise[:short.noise.shape[0]])
    other = BuildingPlant(PlantConfig(seed=3), 300)
    assert not np.allclose(short.w[:, 0], other.w[:, 0])


def test_noise_is_uniform_and_shared():
    p1 = BuildingPlant(PlantConfig(seed=3), 500)
    p2 = BuildingPlant(PlantConfig(seed=3, scenario="without_gains"), 500)
    assert np.array_equal(p1.noise, p2.noise)
    assert p1.noise.max() <= 0.05 and p1.noise.min() >= -0.05 and p1.noise.std() > 0.025
    assert np.array_equal(p1.w[:, :2], p2.w[:, :2]) and not p2.w[:, 2].any() and p1.w[:, 2].any()


# -- persistency of excitation and bad data ---------------------------------------------------

def test_excitation_is_persistently_exciting_and_in_bounds():
    u = excitation_signal(720, 0.0, 600.0, seed=1)
    assert u.min() >= 0 and u.max() <= 600
    check_persistent_excitation(u, TINI + TF)


def test_non_exciting_data_rejected():
    u = np.tile([0.0, 600.0], 360)  # period 2: rank 2 only
    with pytest.raises(IdentificationError, match="not persistently exciting of order 54"):
        check_persistent_excitation(u, 54)
    with pytest.raises(IdentificationError, match="too short"):
        check_persistent_excitation(np.arange(60.0), 54)


def test_short_identification_rejected():
    d = ident_data(T=720)
    short = IdentificationData(d.u[:200], d.w[:200], d.y[:201])
    with pytest.raises(ConfigError, match="200 samples: expected >= 221"):
        DataModel(short, ControllerConfig(ident_steps=720))


def test_constant_input_rejected_by_model():
    d = ident_data()
    flat = IdentificationData(np.full(720, 300.0), d.w, d.y)
    with pytest.raises(IdentificationError, match="not persistently exciting"):
        DataModel(flat, ControllerConfig())


@pytest.mark.parametrize("kwargs,match", [
    ({"method": "mpc"}, "unknown method 'mpc': expected one of arx, op, bl, iv"),
    ({"tini": 0}, "tini=0: expected an integer >= 1"),
    ({"u_min": 500.0, "u_max": 100.0}, "reversed"),
    ({"u_max": 900.0}, "outside the hardware range"),
    ({"ident_steps": 100},
     "ident_steps=100 too short for Hankel depth L=tini\\+tf=54: expected >= 221"),
    ({"formulation": "dense"}, "unknown formulation 'dense'"),
])
def test_bad_controller_config(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ControllerConfig(**kwargs)


def test_build_rejects_unknown_key_and_wrong_type():
    # The one unknown-key error of config files and node parameters: the closest known key.
    with pytest.raises(ConfigError, match=r"^x.yaml: unknown key 'tinni'; did you mean 'tini'\? "
                                          r"\(expected one of .*\btf\b"):
        build(ControllerConfig, {"tinni": 3}, "x.yaml")
    with pytest.raises(ConfigError, match=r"unknown key 'reference.day_setpont'; did you mean "
                                          r"'day_setpoint'\?"):
        build(ControllerConfig, {"reference": {"day_setpont": 21.0}}, "x.yaml")
    with pytest.raises(ConfigError, match="x.yaml: key 'tf' has '48' of type str; expected int"):
        build(ControllerConfig, {"tf": "48"}, "x.yaml")
    with pytest.raises(ConfigError, match="key 'reference.day_setpoint'"):
        build(ControllerConfig, {"reference": {"day_setpoint": "warm"}}, "x.yaml")


def test_eps_g_from_eq_bleps():
    assert ControllerConfig().eps_g_value == pytest.approx(0.03)  # 6^2 * 0.1^2 / 12
    assert ControllerConfig(tini=3, noise_variance=0.01).eps_g_value == pytest.approx(0.09)
    assert ControllerConfig(eps_g=0.5).eps_g_value == 0.5


# -- predictors --------------------------------------------------------------------------------

def test_arx_fit_recovers_coefficients_noise_free():
    rng = np.random.default_rng(4)
    T = 400
    a, b, c = np.array([0.6, -0.2]), np.array([0.5, 0.3]), np.array([[0.1, -0.05], [0.02, 0.04]])
    u, w = rng.normal(size=T), rng.normal(size=(T, 2))
    y = np.zeros(T + 1)
    for t in range(1, T):
        y[t + 1] = a @ y[[t, t - 1]] + b @ u[[t, t - 1]] + np.sum(c * w[[t, t - 1]])
    m = fit_arx(u, w, y, 2, 2)
    assert (np.allclose(m.a, a, atol=1e-8) and np.allclose(m.b, b, atol=1e-8)
            and np.allclose(m.c, c, atol=1e-8))


def _new_trajectory(seed: int = 9):
    """A fresh noise-free trajectory of the plant (without gains) with a new input sequence."""
    rng = np.random.default_rng(seed)
    n = TINI + TF + 1
    plant = BuildingPlant(PlantConfig(scenario="without_gains", noise_amplitude=0.0, seed=5), n + 1)
    plant.x = equilibrium(200.0, plant.w[0]) + rng.normal(0, 0.5, 3)
    u = rng.uniform(0, 600, n)
    y, w = [], []
    for k in range(n):
        o = plant.observe()
        y.append(o.y_true)
        w.append(o.w_measured)
        plant.step(u[k])
    y.append(plant.y_true)
    return u, np.array(w), np.array(y)


@pytest.mark.parametrize("method", ["arx", "iv", "op", "bl"])
def test_fundamental_lemma_noise_free(method):
    """On noise-free plant data each predictor reproduces the true future output (1e-6 K)."""
    d = ident_data(noise=0.0, scenario="without_gains")
    cfg = ControllerConfig(noise_variance=0.0)  # eps_g = 0 from eq. bleps
    model = DataModel(d, cfg)
    pred = model.predictor(method)
    u, w, y = _new_trajectory()
    n = model.norm
    k = TINI
    p = known_vector(n.u(u[k - TINI:k]), n.w(w[k - TINI:k]), n.y(y[k - TINI + 1:k + 1]),
                     n.w(w[k:k + TF]))
    y_hat = n.y_phys(pred.predict(p, n.u(u[k:k + TF])))
    assert np.max(np.abs(y_hat - y[k + 1:k + 1 + TF])) < 1e-6


def test_iv_equals_multistep_least_squares():
    d = ident_data()
    model = DataModel(d, ControllerConfig())
    b = model.blocks
    Hh = b.hhat
    # Normal equations, one least-squares fit of each future output on v-hat.
    theta = np.linalg.solve(Hh @ Hh.T, Hh @ b.Yf.T).T
    assert np.allclose(iv_gain(b), theta, rtol=1e-6, atol=1e-8)
    for j in (0, 23, 47):
        row = np.linalg.lstsq(Hh.T, b.Yf[j], rcond=None)[0]
        assert np.allclose(model.iv_gain[j], row, atol=1e-8)


def test_op_approaches_iv_as_lambda_grows():
    d = ident_data()
    model = DataModel(d, ControllerConfig())
    b = model.blocks
    iv = iv_predictor(b)
    lo, hi = model.bounds(0, 600)
    rng = np.random.default_rng(2)
    p = b.known[:, 100]
    # A reference the predictor cannot follow exactly, so the weight W matters.
    r = iv.predict(p, np.zeros(TF)) + 0.3 * rng.normal(size=TF)
    u_iv = CondensedQP(iv, lo, hi, OsqpConfig(eps_abs=1e-10, eps_rel=1e-10,
                                              max_iter=100000)).solve(p, r).u
    dist, wdist = [], []
    for lam in (1e-2, 1e0, 1e2, 1e4, 1e6):
        op = op_predictor(b, lam)
        wdist.append(np.linalg.norm(op.W - np.eye(TF)))
        sol = CondensedQP(op, lo, hi, OsqpConfig(eps_abs=1e-10, eps_rel=1e-10,
                                                 max_iter=100000)).solve(p, r)
        assert sol.ok
        dist.append(np.max(np.abs(model.norm.u_phys(sol.u) - model.norm.u_phys(u_iv))))
    assert all(a > b_ for a, b_ in zip(wdist, wdist[1:]))
    assert all(a > b_ for a, b_ in zip(dist, dist[1:])) and dist[0] > 10.0  # W
    assert dist[-1] < 1e-3  # W


def test_bl_predictor_satisfies_inner_optimality():
    d = ident_data()
    cfg = ControllerConfig()
    model = DataModel(d, cfg)
    b = model.blocks
    Zp, Zu = bl_maps(b, cfg.eps_g_value)
    M, H = kkt_matrix(b, cfg.eps_g_value)
    ng = b.columns
    rng = np.random.default_rng(1)
    p = rng.normal(size=Zp.shape[1])
    u = rng.normal(size=TF)
    gk = Zp @ p + Zu @ u
    g, kappa = gk[:ng], gk[ng:]
    u_ini, w_ini = p[:TINI], p[TINI:3 * TINI]
    y_ini, w_f = p[3 * TINI:4 * TINI], p[4 * TINI:]
    stationarity = (b.Yp.T @ b.Yp + cfg.eps_g_value * np.eye(ng)) @ g + H.T @ kappa - b.Yp.T @ y_ini
    assert np.max(np.abs(stationarity)) < 1e-8
    assert np.allclose(H @ g, np.concatenate([u_ini, w_ini, u, w_f]), atol=1e-8)
    pred = bl_predictor(b, cfg.eps_g_value)
    assert np.allclose(pred.predict(p, u), b.Yf @ g, atol=1e-9)


def test_condensed_qp_minimises_the_predictor_cost():
    d = ident_data()
    model = DataModel(d, ControllerConfig())
    pred = model.predictor("bl")
    lo, hi = model.bounds(0, 600)
    qp = CondensedQP(pred, lo, hi, OsqpConfig(eps_abs=1e-10, eps_rel=1e-10, max_iter=100000))
    p = model.blocks.known[:, 50]
    r = np.full(TF, float(model.norm.y(21.0)))
    sol = qp.solve(p, r)
    assert sol.ok and np.all(sol.u >= lo - 1e-12) and np.all(sol.u <= hi + 1e-12)
    j_opt = pred.cost(p, sol.u, r)
    rng = np.random.default_rng(0)
    for _ in range(20):  # no feasible perturbation does better
        v = np.clip(sol.u + 0.05 * rng.normal(size=TF), lo, hi)
        assert pred.cost(p, v, r) >= j_opt - 1e-9


def test_condensed_qp_answers_alike_through_osqps_wrapper():
    """Direct calls to the solver object osqp.OSQP wraps give the wrapper's plans bit for bit.

    The same OSQP calls either way, so the same plans, statuses and failures.
    """
    d = ident_data()
    model = DataModel(d, ControllerConfig())
    lo, hi = model.bounds(0, 600)
    direct, wrapped = (CondensedQP(model.predictor("op"), lo, hi) for _ in range(2))
    assert direct._core is not None
    wrapped._core = None
    r = np.full(TF, float(model.norm.y(21.0)))
    warm = None
    for j in (10, 11, 12, 200):
        p = model.blocks.known[:, j]
        a, b = direct.solve(p, r, warm), wrapped.solve(p, r, warm)
        assert a.ok and b.ok and a.status == b.status and a.iterations == b.iterations
        assert np.array_equal(a.u, b.u) and np.array_equal(a.y, b.y)
        warm = np.concatenate((a.u[1:], a.u[-1:]))
    direct, wrapped = (CondensedQP(model.predictor("op"), lo, hi, OsqpConfig(max_iter=1))
                       for _ in range(2))
    wrapped._core = None
    a, b = direct.solve(p, r), wrapped.solve(p, r)
    assert not a.ok and not b.ok and a.status == b.status == "maximum iterations reached"
    assert np.isnan(a.u).all() and np.isnan(b.y).all()


# -- closed loop -------------------------------------------------------------------------------

def test_closed_loop_inputs_in_bounds_no_fallback():
    for method in ("arx", "op", "bl", "iv"):
        traj, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method=method), 144)
        assert traj.u.min() >= 0.0 and traj.u.max() <= 600.0 and np.all(np.isfinite(traj.u))
        assert ctrl.fallbacks == 0 and int(traj.fallback.sum()) == 0
        assert traj.phase.count("identification") == 720 and traj.phase.count("control") == 144


def test_method_swap_keeps_model_and_history():
    ctrl = ClosedLoopController(ControllerConfig(method="arx"))
    seen = {}
    K = 800

    def schedule(k):
        return "iv" if k >= K else None

    def on_step(k, st):
        if k == K - 1:
            seen["model"] = ctrl.model
        if k == K:
            seen["status"] = st

    traj, _ = run_closed_loop(PlantConfig(), ctrl.cfg, 140, controller=ctrl, schedule=schedule,
                              on_step=on_step)
    assert ctrl.model is seen["model"]  # no re-identification
    assert seen["status"].method == "iv" and traj.method[K - 1] == "arx" and traj.method[K] == "iv"
    # Bumpless: IV's first command uses the real history (the ARX-controlled past), i.e. it
    # equals what an IV QP built separately from the same data commands from that history.
    n = ctrl.model.norm
    p = known_vector(n.u(traj.u[K - TINI:K]), n.w(traj.w[K - TINI:K, :2]),
                     n.y(traj.y_measured[K - TINI + 1:K + 1]), n.w(traj.w[K:K + TF, :2]))
    from deepc_ros.control.reference import setpoint
    r = n.y(setpoint(np.arange(K + 1, K + 1 + TF), ctrl.cfg.reference))
    lo, hi = ctrl.model.bounds(0, 600)
    fresh = CondensedQP(DataModel(ctrl.model.data, ctrl.cfg).predictor("iv"), lo, hi,
                        OsqpConfig(eps_abs=1e-9, eps_rel=1e-9, max_iter=100000)).solve(p, r)
    # W (the online solve runs at eps 1e-6)
    assert abs(float(n.u_phys(fresh.u[0])) - traj.u[K]) < 0.5
    with pytest.raises(ConfigError, match="unknown method 'pid'"):
        ctrl.set_method("pid")
    assert ctrl.method == "iv"


def test_failed_solve_falls_back_within_bounds():
    # OSQP cannot converge in 1 iteration
    cfg = ControllerConfig(method="op", osqp=OsqpConfig(max_iter=1))
    traj, ctrl = run_closed_loop(PlantConfig(), cfg, 30)
    mask = traj.control_mask()
    assert ctrl.fallbacks == 30 and traj.fallback[mask].all()
    assert np.all(np.isfinite(traj.u)) and traj.u.min() >= 0 and traj.u.max() <= 600
    assert all(s == "maximum iterations reached" for s, m in zip(traj.status, mask) if m)
    # after max_consecutive_fallbacks the configured safe input is applied
    assert np.allclose(traj.u[mask][cfg.max_consecutive_fallbacks:], cfg.safe_input)


def test_bound_change_takes_effect():
    ctrl = ClosedLoopController(ControllerConfig(method="arx"))
    traj, _ = run_closed_loop(PlantConfig(), ctrl.cfg, 20, controller=ctrl)
    assert traj.u.max() > 200.0
    ctrl.set_bounds(100.0, 200.0)
    with pytest.raises(ConfigError, match="reversed"):
        ctrl.set_bounds(300.0, 200.0)
    assert (ctrl.u_min, ctrl.u_max) == (100.0, 200.0)
    plant = BuildingPlant(PlantConfig(), 900)
    for _ in range(740):
        plant.step(300.0)
    o = plant.observe()
    u = ctrl.step(740, o.y_measured, o.forecast)
    assert (100.0 <= u <= 200.0 and np.all(ctrl.last.u_plan >= 100.0)
            and np.all(ctrl.last.u_plan <= 200.0))


def test_controller_from_recorded_identification_warms_up():
    d = ident_data()
    cfg = ControllerConfig(method="iv")
    ctrl = ClosedLoopController(cfg, ident=d)
    plant = BuildingPlant(PlantConfig(), 40)
    phases = []
    for k in range(20):
        o = plant.observe()
        u = ctrl.step(k, o.y_measured, o.forecast)
        phases.append(ctrl.last.phase)
        assert 0 <= u <= 600
        plant.step(u)
    assert phases[:TINI] == ["warmup"] * TINI and set(phases[TINI:]) == {"control"}


def test_forecast_shape_checked():
    ctrl = ClosedLoopController(ControllerConfig())
    with pytest.raises(ValueError, match=r"forecast shape \(10, 2\): expected \(48, 2\)"):
        ctrl.step(0, 20.0, np.zeros((10, 2)))


def test_study_config_defaults_file_loads():
    from pathlib import Path

    from deepc_ros.studies.settings import load_study_config
    cfg = load_study_config(Path(__file__).parent.parent / "config" / "study.yaml")
    assert cfg.controller.tini == 6 and cfg.controller.eps_g_value == pytest.approx(0.03)
    assert replace(cfg, days=1.0).control_steps == 144
