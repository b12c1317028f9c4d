# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Condensed == lifted: the fast forms solve exactly the paper's problems."""
from __future__ import annotations

import numpy as np
import pytest

from deepc_ros.config import OsqpConfig, PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.loop import run_closed_loop

TIGHT = OsqpConfig(eps_abs=1e-9, eps_rel=1e-9, max_iter=100000)


# Closed-loop steps per identification length. T = 300 runs a whole day (both set-point changes,
# 07:00 and 19:00). T = 1440 costs ~5x more per lifted step (g has T - L + 1 = 1387 entries), so it
# runs from midnight to 10:00 (60 steps): the night set-point, the 07:00 step up to the day
# set-point (step 42) with the input driven onto its bound, and three hours of tracking after it.
# What makes condensed == lifted is a per-step identity of two QPs; the closed loop matters
# because each step starts from the trajectory the previous answers made (shared history, warm
# starts). A window with a large set-point change, an active bound and steady tracking exercises
# every regime the day has, and a disagreement anywhere in it would change every later input.
STEPS = {300: 144, 1440: 60}


# A short and a long identification (720 is the default). The lifted BL costs 0.3-0.7 s a step
# at T = 300 and 2-8 s at T = 1440 (a KKT factorisation with dense blocks of T - L + 1 columns),
# so its loops and OP's at T = 1440 are in the extended tier; the default suite runs OP's loop at
# T = 300 and checks the other cases per step (test_lifted_equals_condensed_per_step).
@pytest.mark.parametrize("method,ident_steps", [
    ("op", 300),
    pytest.param("bl", 300, marks=pytest.mark.extended),
    pytest.param("op", 1440, marks=pytest.mark.extended),
    pytest.param("bl", 1440, marks=pytest.mark.extended),
])
def test_lifted_equals_condensed_closed_loop(method, ident_steps):
    """Two independent closed loops, condensed and lifted.

    Same input within 1e-2 W every step, for T = 300 (one day) and T = 1440 (midnight to 10:00, see
    STEPS) identification samples.
    """
    plant = PlantConfig()
    n = STEPS[ident_steps]
    cond, _ = run_closed_loop(plant, ControllerConfig(method=method, osqp=TIGHT,
                                                      ident_steps=ident_steps), n)
    lift, ctrl = run_closed_loop(plant, ControllerConfig(method=method, formulation="lifted",
                                                         osqp=TIGHT,
                                                         ident_steps=ident_steps), n)
    mask = cond.control_mask()
    assert ctrl.fallbacks == 0 and not lift.fallback.any()
    # the verified polishing path (lifted.POLISH_EPS) answered steps of this loop
    if method == "bl":
        assert ctrl.qp("bl").polished > 0
    assert np.array_equal(cond.u[~mask], lift.u[~mask])  # identical identification phase
    diff = np.abs(cond.u[mask] - lift.u[mask])
    assert diff.max() < 1e-2, (f"max |u_condensed - u_lifted| = {diff.max():.3g} W at step "
                               f"{diff.argmax()}")
    # the loop actually moves the input, so the comparison is not trivial: the 07:00 set-point
    # change is in the window and drives the input onto a bound
    assert np.ptp(cond.u[mask]) > 300.0
    ref = cond.reference[mask]
    assert ref.min() < ref.max()
    assert np.isclose(cond.u[mask], 600.0).any() or np.isclose(cond.u[mask], 0.0).any()


# Closed-loop steps at which the lifted QP is solved with the condensed loop's own data: night
# tracking (10), the steps around the 07:00 set-point change (41-43; at T = 1440 the input is on
# its upper bound there) and tracking after it (50); over the whole day at T = 300 also the
# pre-heating on the upper bound (29), the afternoon step on a bound (100), the 19:00 change
# down (113-115) and the evening (130).
PER_STEP = {1440: (10, 41, 42, 43, 50), 300: (10, 29, 41, 42, 43, 50, 100, 113, 114, 115, 130)}


@pytest.mark.parametrize("method,ident_steps", [("op", 1440), ("bl", 1440), ("bl", 300)])
def test_lifted_equals_condensed_per_step(method, ident_steps):
    """At the steps of PER_STEP the lifted QP applies the condensed loop's input within 1e-2 W.

    The lifted QP is given the known vector and reference the condensed closed loop solved with.
    """
    from deepc_ros.control.controller import ClosedLoopController, build_qp

    steps = PER_STEP[ident_steps]
    cfg = ControllerConfig(method=method, osqp=TIGHT, ident_steps=ident_steps)
    ctrl = ClosedLoopController(cfg)
    solved = []  # (p, r, solution) of every closed-loop step, in order

    def record(k, status):
        qp = ctrl._last_qp
        if status.phase == "control" and not hasattr(qp, "_recorded"):
            solve = qp.solve

            def recorded(p, r, warm=None):
                sol = solve(p, r, warm)
                solved.append((p.copy(), np.array(r, float), sol))
                return sol
            qp.solve, qp._recorded = recorded, True

    traj, _ = run_closed_loop(PlantConfig(), cfg, max(steps) + 1, controller=ctrl, on_step=record)
    cond_u = traj.u[traj.control_mask()]
    # the first closed-loop step is solved before the wrapper exists: solved[i] is step i + 1
    lifted = build_qp(ctrl.model, method, "lifted")
    n = ctrl.model.norm
    lo, hi = cfg.u_min, cfg.u_max
    at_bound = 0
    for step in steps:
        p, r, cond = solved[step - 1]
        assert cond.ok
        u_cond = float(np.clip(n.u_phys(cond.u[:1]), lo, hi)[0])
        assert u_cond == pytest.approx(cond_u[step], abs=1e-12)  # the recorded step is that step
        sol = lifted.solve(p, r)
        assert sol.ok, sol.status
        u_lift = float(np.clip(n.u_phys(sol.u[:1]), lo, hi)[0])
        assert abs(u_cond - u_lift) < 1e-2, f"step {step}: {u_cond} vs {u_lift} W"
        at_bound += np.isclose(u_cond, hi) or np.isclose(u_cond, lo)
    assert at_bound > 0  # an active input bound is among the compared steps
    assert np.ptp([cond_u[s] for s in steps]) > 250.0  # and inputs far apart (285 W and more)


def test_lifted_iv_matches_condensed_on_a_few_steps():
    plant = PlantConfig()
    cond, _ = run_closed_loop(plant, ControllerConfig(method="iv", osqp=TIGHT), 12)
    lift, _ = run_closed_loop(plant, ControllerConfig(method="iv", formulation="lifted",
                                                      osqp=TIGHT), 12)
    mask = cond.control_mask()
    assert np.abs(cond.u[mask] - lift.u[mask]).max() < 5e-2


def test_lifted_bl_feedback_gain_is_strictly_lower_block_triangular():
    from deepc_ros.control.lifted import LiftedBL
    traj, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method="bl", formulation="lifted"),
                                 3)
    qp = ctrl.qp("bl")
    assert isinstance(qp, LiftedBL)
    K = qp.K_matrix()
    nw = 2
    for i in range(K.shape[0]):
        assert not K[i, i * nw:].any()  # u_i never depends on w_j for j >= i (causal, eq. Kmatrix)


@pytest.mark.parametrize("ident_steps", [300, 1440])
def test_bl_block_elimination_equals_the_dense_kkt_solve(ident_steps):
    """The condensed BL's KKT solve by blocks (bilevel._solve_kkt_blocks) is the dense one of M."""
    from deepc_ros.control import bilevel
    from deepc_ros.control.model import DataModel

    cfg = ControllerConfig(ident_steps=ident_steps)
    _, ctrl = run_closed_loop(PlantConfig(), cfg, 1)
    b = DataModel(ctrl.model.data, cfg).blocks
    M, H = bilevel.kkt_matrix(b, cfg.eps_g_value)
    R = np.random.default_rng(0).normal(size=(M.shape[0], 20))
    X = bilevel._solve_kkt_blocks(b, H, cfg.eps_g_value, R)
    assert X is not None
    assert np.abs(M @ X - R).max() < 1e-9
    np.testing.assert_allclose(X, bilevel._solve_kkt(M, R), rtol=0, atol=1e-8 * np.abs(X).max())
    assert bilevel._solve_kkt_blocks(b, H, 0.0, R) is None  # eps_g = 0: the dense path
