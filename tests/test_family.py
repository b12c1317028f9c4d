# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The rest of the DeePC family (regularized DeePC, SPC, gamma-DDPC): condensed == direct.

Each method's condensed QP (OSQP over the Tf inputs) is compared with the method's problem as
written (g, or gamma, a decision variable; the box on u) solved by a dense KKT solve with an
active set, which is certified optimal by its own multipliers: no OSQP in the reference.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from deepc_ros.config import ConfigError, OsqpConfig, PlantConfig
from deepc_ros.control import family, methods
from deepc_ros.control.controller import ClosedLoopController, build_qp
from deepc_ros.control.instrumental import iv_gain
from deepc_ros.control.model import DataModel
from deepc_ros.control.predictor import split_columns
from deepc_ros.control.projection import op_predictor
from deepc_ros.control.qp import CondensedQP
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.loop import run_closed_loop

TIGHT = OsqpConfig(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000)
TOL_W = 1e-5  # W on the first input


# -- the reference: a dense KKT solve of the direct problem with an active set ---------------------

def box_qp(P: np.ndarray, q: np.ndarray, A: np.ndarray, b: np.ndarray, idx: np.ndarray,
           lo: np.ndarray, hi: np.ndarray, max_iter: int = 200) -> np.ndarray:
    """Solve min 1/2 x'Px + q'x s.t. A x = b, lo <= x[idx] <= hi by a primal-dual active set.

    Each iterate is a dense KKT solve with the active bounds as equalities; the result is
    returned only if it is certified optimal (feasible, every active bound's multiplier of the
    right sign), else the test fails.
    """
    n = q.size
    at_lo = np.zeros(idx.size, bool)
    at_hi = np.zeros(idx.size, bool)
    scale = max(1.0, float(np.abs(P).max()), float(np.abs(q).max()))
    for _ in range(max_iter):
        act = np.flatnonzero(at_lo | at_hi)
        E = np.zeros((act.size, n))
        E[np.arange(act.size), idx[act]] = 1.0
        Aeq = np.vstack([A, E])
        beq = np.concatenate([b, np.where(at_lo[act], lo[act], hi[act])])
        m = Aeq.shape[0]
        K = np.block([[P, Aeq.T], [Aeq, np.zeros((m, m))]])
        sol = scipy.linalg.solve(K, np.concatenate([-q, beq]), assume_a="sym")
        x = sol[:n]
        nu = np.zeros(idx.size)
        nu[act] = sol[n + A.shape[0]:]
        # P x + q + A' mu + E' nu = 0: an active lower bound needs nu <= 0, an upper one nu >= 0
        tol = 1e-9 * scale
        new_lo = (at_lo & (nu <= tol)) | (~(at_lo | at_hi) & (x[idx] < lo))
        new_hi = (at_hi & (nu >= -tol)) | (~(at_lo | at_hi) & (x[idx] > hi))
        if np.array_equal(new_lo, at_lo) and np.array_equal(new_hi, at_hi):
            free = ~(at_lo | at_hi)
            xi = x[idx][free]
            assert np.all(xi >= lo[free] - 1e-9) and np.all(xi <= hi[free] + 1e-9)
            assert np.abs(A @ x - b).max() < 1e-8 * max(1.0, np.abs(b).max())
            return x
        at_lo, at_hi = new_lo, new_hi
    raise AssertionError("the active-set reference did not converge")


def direct_reg(b, p, r, lam, lo, hi):
    """Eq. deepc with lam ||g||^2 as written: x = [g; u], H-hat g = [p; u], box on u."""
    n, tf = b.columns, b.tf
    P = np.zeros((n + tf, n + tf))
    P[:n, :n] = 2.0 * (b.Yf.T @ b.Yf + lam * np.eye(n))
    q = np.concatenate([-2.0 * b.Yf.T @ r, np.zeros(tf)])
    known = b.known
    A = np.block([[known, np.zeros((known.shape[0], tf))], [b.Uf, -np.eye(tf)]])
    beq = np.concatenate([p, np.zeros(tf)])
    x = box_qp(P, q, A, beq, np.arange(n, n + tf), lo, hi)
    return x[n:]


def direct_spc(b, p, r, lo, hi):
    """SPC as written: x = [u; y], y = Theta [p; u] with Theta from scipy's least squares."""
    theta = scipy.linalg.lstsq(b.hhat.T, b.Yf.T, lapack_driver="gelsy")[0].T
    F, G = split_columns(theta, b.tini, b.tf, b.nw)
    tf = b.tf
    P = np.zeros((2 * tf, 2 * tf))
    P[tf:, tf:] = 2.0 * np.eye(tf)
    q = np.concatenate([np.zeros(tf), -2.0 * r])
    A = np.hstack([-G, np.eye(tf)])
    x = box_qp(P, q, A, F @ p, np.arange(tf), lo, hi)
    return x[:tf]


def lq_by_cholesky(b):
    """L of [Z_p; U_f; Y_f] / sqrt(N) = L Q as the Cholesky factor of the Gram matrix (scipy)."""
    Z = np.vstack([b.known, b.Uf, b.Yf])
    return scipy.linalg.cholesky(Z @ Z.T / b.columns, lower=True)


def direct_gddpc(b, p, r, beta2, beta3, lo, hi):
    """gamma-DDPC as written: x = [gamma_1; gamma_2; gamma_3; u; y], [p; u; y] = L gamma."""
    L = lq_by_cholesky(b)
    nk, tf = b.known.shape[0], b.tf
    ng = nk + 2 * tf
    nx = ng + 2 * tf
    P = np.zeros((nx, nx))
    P[nk:nk + tf, nk:nk + tf] = 2.0 * beta2 * np.eye(tf)
    if beta3 is not None:
        P[nk + tf:ng, nk + tf:ng] = 2.0 * beta3 * np.eye(tf)
    P[ng + tf:, ng + tf:] = 2.0 * np.eye(tf)
    q = np.concatenate([np.zeros(ng + tf), -2.0 * r])
    rows = [np.hstack([L, np.zeros((ng, 2 * tf))])]
    rows[0][nk:nk + tf, ng:ng + tf] = -np.eye(tf)  # L21 g1 + L22 g2 = u
    rows[0][nk + tf:, ng + tf:] = -np.eye(tf)  # L31 g1 + L32 g2 + L33 g3 = y
    beq = [np.concatenate([p, np.zeros(2 * tf)])]
    if beta3 is None:  # gamma_3 = 0
        E = np.zeros((tf, nx))
        E[:, nk + tf:ng] = np.eye(tf)
        rows.append(E)
        beq.append(np.zeros(tf))
    # gamma_1 (fixed by p: L11 is invertible) and gamma_2 (by u) need no cost of their own
    x = box_qp(P, q, np.vstack(rows), np.concatenate(beq), np.arange(ng, ng + tf), lo, hi)
    return x[ng:ng + tf]


# -- the closed loop whose steps are compared ------------------------------------------------------

# Steps of an IV closed loop over a day whose (p, r) are given to every method: night tracking,
# pre-heating, the 07:00 set-point change and the day, the 19:00 change down and the evening.
STEPS = (10, 29, 41, 42, 43, 50, 100, 113, 114, 130)


@pytest.fixture(scope="module")
def loop():
    """The data model and (p, r) of the steps of STEPS of an IV closed loop over a day."""
    cfg = ControllerConfig(method="iv")
    ctrl = ClosedLoopController(cfg)
    solved = []

    def record(k, status):
        qp = ctrl._last_qp
        if status.phase == "control" and not hasattr(qp, "_recorded"):
            solve = qp.solve

            def recorded(p, r, warm=None):
                solved.append((p.copy(), np.array(r, float)))
                return solve(p, r, warm)
            qp.solve, qp._recorded = recorded, True

    run_closed_loop(PlantConfig(), cfg, max(STEPS) + 1, controller=ctrl, on_step=record)
    # the first closed-loop step is solved before the wrapper exists: solved[i] is step i + 1
    return ctrl.model, [solved[s - 1] for s in STEPS]


def first_input_w(model, u_n):
    return float(model.norm.u_phys(np.asarray(u_n[:1]))[0])


def compare(model, steps, cfg_kw, direct, label):
    """Condensed (OSQP) against direct (dense KKT) first inputs over the steps; returns them."""
    m = DataModel(model.data, replace(model.cfg, osqp=TIGHT, **cfg_kw))
    qp = build_qp(m, label, "condensed")
    assert isinstance(qp, CondensedQP)
    lo, hi = m.bounds(m.cfg.u_min, m.cfg.u_max)
    out = []
    for p, r in steps:
        sol = qp.solve(p, r)
        assert sol.ok, sol.status
        u_ref = direct(m, p, r, lo, hi)
        a, b = first_input_w(m, sol.u), first_input_w(m, u_ref)
        assert abs(a - b) <= TOL_W, f"{label} {cfg_kw}: condensed {a!r} W, direct {b!r} W"
        out.append((a, np.isclose(u_ref, lo).any() or np.isclose(u_ref, hi).any()))
    u = [a for a, _ in out]
    assert np.ptp(u) > 100.0  # the steps move the input: the comparison is not trivial
    assert any(bound for _, bound in out)  # and an input bound is active at some step
    return u


@pytest.fixture(scope="module")
def model(loop):
    """The loop's data model."""
    return loop[0]


@pytest.fixture(scope="module")
def steps(loop):
    """The loop's (p, r) at the steps of STEPS."""
    return loop[1]


@pytest.mark.parametrize("lam", [1e-2, 10.0, 1e4])
def test_regularized_deepc_condensed_equals_direct(model, steps, lam):
    """Eq. deepc with lam ||g||^2: the condensed QP's first input is the direct problem's."""
    compare(model, steps, {"reg_lam": lam},
            lambda m, p, r, lo, hi: direct_reg(m.blocks, p, r, lam, lo, hi), "reg")


def test_spc_condensed_equals_direct(model, steps):
    compare(model, steps, {}, lambda m, p, r, lo, hi: direct_spc(m.blocks, p, r, lo, hi), "spc")


@pytest.mark.parametrize("beta2,beta3", [(0.0, None), (1.0, None), (10.0, None), (1.0, 0.5)])
def test_gamma_ddpc_condensed_equals_direct(model, steps, beta2, beta3):
    """gamma-DDPC (LQ form) with its weights: condensed == the problem in gamma."""
    compare(model, steps, {"gddpc_beta2": beta2, "gddpc_beta3": beta3},
            lambda m, p, r, lo, hi: direct_gddpc(m.blocks, p, r, beta2, beta3, lo, hi), "gddpc")


def test_family_methods_differ_from_each_other(model, steps):
    """The comparisons above are of different controllers, not one controller three times."""
    first = {}
    for name, kw in (("reg", {"reg_lam": 1e-2}), ("reg", {"reg_lam": 1e4}), ("spc", {}),
                     ("gddpc", {"gddpc_beta2": 10.0})):
        m = DataModel(model.data, replace(model.cfg, osqp=TIGHT, **kw))
        qp = build_qp(m, name, "condensed")
        first[(name, tuple(kw.items()))] = [first_input_w(m, qp.solve(p, r).u)
                                            for p, r in steps]
    vals = list(first.values())
    for i in range(len(vals)):
        for j in range(i):
            assert np.abs(np.subtract(vals[i], vals[j])).max() > 1.0


# -- relations between the methods -----------------------------------------------------------------

def test_spc_gain_is_the_least_squares_predictor_and_the_iv_gain(model):
    b = model.blocks
    theta = family.spc_gain(b)
    ref = scipy.linalg.lstsq(b.hhat.T, b.Yf.T, lapack_driver="gelsy")[0].T
    np.testing.assert_allclose(theta, ref, rtol=0, atol=1e-8 * np.abs(ref).max())
    np.testing.assert_allclose(theta, iv_gain(b), rtol=0, atol=1e-8 * np.abs(ref).max())


def test_op_tends_to_spc_as_lambda_grows(model, steps):
    """OP DeePC (Method 1) -> SPC as lam -> infinity, numerically: first inputs converge."""
    m = DataModel(model.data, replace(model.cfg, osqp=TIGHT))
    lo, hi = m.bounds(m.cfg.u_min, m.cfg.u_max)
    spc = CondensedQP(family.spc_predictor(m.blocks), lo, hi, TIGHT)
    gaps = []
    for lam in (1e0, 1e2, 1e4, 1e6):
        op = CondensedQP(op_predictor(m.blocks, lam), lo, hi, TIGHT)
        gaps.append(max(abs(first_input_w(m, op.solve(p, r).u)
                            - first_input_w(m, spc.solve(p, r).u)) for p, r in steps))
    assert all(b < a for a, b in zip(gaps, gaps[1:])), gaps
    assert gaps[0] > 1.0 and gaps[-1] < 1e-2, gaps


def test_gamma_ddpc_prediction_is_spc_and_its_l_is_the_cholesky_factor(model):
    b = model.blocks
    L = family.lq_blocks(b)
    ref = lq_by_cholesky(b)
    nk, tf = b.known.shape[0], b.tf
    cut = (slice(0, nk), slice(nk, nk + tf), slice(nk + tf, nk + 2 * tf))
    for i in range(3):
        for j in range(i + 1):
            blk = ref[cut[i], cut[j]]
            np.testing.assert_allclose(L[f"L{i + 1}{j + 1}"], blk, rtol=0,
                                       atol=1e-7 * np.abs(ref).max())
    g = family.gamma_ddpc_predictor(b, 0.0, None)
    s = family.spc_predictor(b)
    np.testing.assert_allclose(g.G, s.G, rtol=0, atol=1e-7 * np.abs(s.G).max())
    np.testing.assert_allclose(g.F, s.F, rtol=0, atol=1e-7 * np.abs(s.F).max())


def test_condensed_sizes_do_not_depend_on_the_data_length():
    """The condensed QPs are over the Tf inputs with matrices of the Hankel rows, for any T."""
    shapes = {}
    for T in (300, 1440):
        _, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=T), 1)
        for name in methods.FAMILY:
            pred = methods.get(name).build_predictor(ctrl.model)
            H, Qp, Qr = pred.cost_matrices()
            shapes.setdefault(name, set()).add((H.shape, Qp.shape, Qr.shape))
    assert all(len(s) == 1 for s in shapes.values()), shapes


# -- the data-driven lambda ------------------------------------------------------------------------

def test_cv_errors_are_the_held_out_ridge_errors(model):
    """cv_errors against a direct ridge solve per fold, the overlapping columns left out."""
    b = model.blocks
    lams = np.array([1e-3, 1.0, 1e3])
    folds = 3
    err = family.cv_errors(b, lams, folds)
    n, gap = b.columns, b.tini + b.tf - 1
    edges = np.linspace(0, n, folds + 1).round().astype(int)
    ref = np.zeros(lams.size)
    for i, lam in enumerate(lams):
        sse = 0.0
        for a, c in zip(edges[:-1], edges[1:]):
            train = np.r_[0:max(a - gap, 0), min(c + gap, n):n]
            H, Y = b.hhat[:, train], b.Yf[:, train]
            theta = np.linalg.solve(H @ H.T + lam * np.eye(H.shape[0]), H @ Y.T).T
            sse += float(np.sum((theta @ b.hhat[:, a:c] - b.Yf[:, a:c]) ** 2))
        ref[i] = sse / (n * b.tf)
    np.testing.assert_allclose(err, ref, rtol=1e-8)
    assert family.cv_lambda(b, lams, folds, rule="min") == lams[np.argmin(ref)]


def test_cv_one_standard_error_rule_takes_the_largest_lambda_within_one_se(model):
    b = model.blocks
    lams = family.CV_GRID
    sse, count = family.cv_fold_errors(b, lams, 5)
    per_fold = sse / count[:, None]  # (folds, lams)
    mean = sse.sum(axis=0) / count.sum()
    i0 = int(np.argmin(mean))
    se = per_fold[:, i0].std(ddof=1) / np.sqrt(5)
    chosen = family.cv_lambda(b, lams, 5)  # the default rule
    assert chosen == max(lam for lam, e in zip(lams, mean) if e <= mean[i0] + se)
    assert chosen >= family.cv_lambda(b, lams, 5, rule="min")
    with pytest.raises(ValueError, match="rule='median': expected one of 1se, min"):
        family.cv_lambda(b, lams, 5, rule="median")


def test_cv_lambda_is_the_models_lambda_and_a_grid_value(model):
    m = DataModel(model.data, replace(model.cfg, reg_lam_cv=True, reg_cv_folds=4))
    lam = m.reg_lambda
    assert lam in family.CV_GRID
    assert lam == family.cv_lambda(m.blocks, folds=4, rule="1se")
    m3 = DataModel(model.data, replace(model.cfg, reg_lam_cv=True, reg_cv_rule="min"))
    assert m3.reg_lambda == family.cv_lambda(m3.blocks, rule="min")
    assert m.predictor("reg").meta["lam"] == lam
    m2 = DataModel(model.data, replace(model.cfg, reg_lam=123.0))
    assert m2.reg_lambda == 123.0


def test_cv_with_too_little_data_for_its_folds_is_refused():
    """Each training set needs as many Hankel columns as H-hat has rows; the config says so."""
    cfg = ControllerConfig(ident_steps=300)
    _, ctrl = run_closed_loop(PlantConfig(), cfg, 1)
    with pytest.raises(ValueError, match=r"training columns .*expected >= 168"):
        family.cv_errors(ctrl.model.blocks, folds=5)
    with pytest.raises(ConfigError, match=r"reg_cv_folds=5 with ident_steps=300.*expected >= 168"):
        ControllerConfig(ident_steps=300, reg_lam_cv=True)
    assert ControllerConfig(ident_steps=300, reg_cv_folds=5).reg_cv_folds == 5  # CV off: fine
    assert ControllerConfig(reg_lam_cv=True).cv_min_train_columns >= 168


# -- bad input ------------------------------------------------------------------------------------

@pytest.mark.parametrize("field,value,rng", [
    ("reg_lam", -1.0, r"\(0, inf\)"), ("reg_lam", 0.0, r"\(0, inf\)"),
    ("reg_lam", math.nan, r"\(0, inf\)"), ("reg_lam", math.inf, r"\(0, inf\)"),
    ("reg_lam", "ten", r"\(0, inf\)"), ("reg_lam", True, r"\(0, inf\)"),
    ("gddpc_beta2", -0.5, r"\[0, inf\)"), ("gddpc_beta2", math.nan, r"\[0, inf\)"),
    ("gddpc_beta3", 0.0, r"\(0, inf\)"), ("gddpc_beta3", -math.inf, r"\(0, inf\)"),
    ("reg_cv_folds", 1, "an integer >= 2"), ("reg_cv_folds", 2.5, "an integer >= 2"),
    ("reg_cv_rule", "median", "one of 1se, min"),
])
def test_bad_weights_are_rejected_naming_the_parameter_and_range(field, value, rng):
    with pytest.raises(ConfigError, match=rf"{field}=.*expected {rng}"):
        ControllerConfig(method="reg", **{field: value})


def test_a_bad_weight_at_run_time_keeps_the_method_and_its_qp():
    _, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method="reg"), 3)
    qp = ctrl.qp("reg")
    cfg = ctrl.cfg
    for kw in ({"reg_lam": -1.0}, {"reg_lam": math.nan}, {"gddpc_beta3": 0.0},
               {"tini": 4}, {"reg_lam": 5.0, "gddpc_beta2": -1.0}):
        with pytest.raises(ConfigError, match=next(iter(kw)) if len(kw) == 1 else "gddpc_beta2"):
            ctrl.set_method_params(**kw)
        assert ctrl.method == "reg" and ctrl.cfg is cfg and ctrl.qp("reg") is qp


def test_a_new_lambda_at_run_time_rebuilds_only_that_methods_qp():
    traj, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method="reg"), 3)
    old_reg, old_iv = ctrl.qp("reg"), ctrl.qp("iv")
    assert ctrl.set_method_params(reg_lam=1e3) == ("reg",)
    assert ctrl.method == "reg" and ctrl.cfg.reg_lam == 1e3
    new = ctrl.qp("reg")
    assert new is not old_reg and ctrl.qp("iv") is old_iv
    assert new.predictor.meta["lam"] == 1e3
    assert old_reg.predictor.meta["lam"] == ControllerConfig().reg_lam
    assert ctrl.set_method_params(reg_lam=1e3) == ()  # unchanged: nothing rebuilt
    assert ctrl.qp("reg") is new


def test_family_methods_are_in_the_table_and_off_the_default_schedule():
    assert methods.FAMILY == ("reg", "spc", "gddpc")
    assert methods.BUILTIN == ("arx", "op", "bl", "iv")
    assert methods.default_schedule() == methods.BUILTIN
    assert set(methods.method_params()) >= {"reg_lam", "gddpc_beta2", "gddpc_beta3"}


@pytest.mark.parametrize("name", ["reg", "spc", "gddpc"])
def test_family_method_runs_the_closed_loop_in_bounds(name):
    traj, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method=name), 48)
    mask = traj.control_mask()
    assert ctrl.fallbacks == 0 and set(np.array(traj.method)[mask]) == {name}
    assert traj.u[mask].min() >= 0.0 and traj.u[mask].max() <= 600.0


def test_lifted_regularized_deepc_applies_the_condensed_input(model, steps):
    """The lifted form (eq. deepc, g a decision variable, OSQP) against the condensed one."""
    m = DataModel(model.data, replace(model.cfg, osqp=TIGHT, reg_lam=1.0))
    cond = build_qp(m, "reg", "condensed")
    lifted = build_qp(m, "reg", "lifted")
    assert not isinstance(lifted, CondensedQP)
    for p, r in steps[:4]:
        a, b = cond.solve(p, r), lifted.solve(p, r)
        assert a.ok and b.ok, b.status
        assert abs(first_input_w(m, a.u) - first_input_w(m, b.u)) < 1e-2


def test_affine_runs_only_the_methods_with_a_constant_column_variant():
    """The family has no constant-column variant: refused with affine, the method kept."""
    with pytest.raises(ConfigError, match=r"method='reg' with affine=true: .*expected one of "
                                          r"arx, op, bl, iv or affine=false"):
        ControllerConfig(method="reg", affine=True)
    cfg = ControllerConfig(method="op", affine=True, ident_steps=300)
    _, ctrl = run_closed_loop(PlantConfig(), cfg, 2)
    assert ctrl.runnable() == methods.BUILTIN
    with pytest.raises(ConfigError, match="'gddpc' has no constant-column variant"):
        ctrl.set_method("gddpc")
    assert ctrl.method == "op"
    ctrl.prepare()
    assert set(ctrl._qps) == set(methods.BUILTIN)
    _, plain = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=300), 1)
    assert plain.runnable() == methods.names()
