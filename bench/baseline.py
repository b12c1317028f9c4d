# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""cvxpy baselines (the benchmark's only use of cvxpy), timed against the project in the same run.

Two DeePC problems with g a decision variable, written the plain cvxpy way:

* OP (Method 1): min ||y - r||^2 + lam ||(I - Pi) g||^2
  s.t.  H g = [u_ini; w_ini; y_ini; u; w_f; y],
  u_min <= u <= u_max, Pi = H-hat^+ H-hat; the project's OP solves exactly this problem.
* regularized DeePC: min ||y - r||^2 + lam_g ||g||^2 + lam_y ||sigma_y||^2 with
  y_ini + sigma_y in place of y_ini (lam_y = rho, lam_g = rho eps_g, rho = 1e3). The project
  has no such method; it is timed beside the project's BL, the nearest one (g regularised,
  y_ini fitted in least squares). It is a different controller: its input differs from BL's
  (|du| is reported for information only).

Each is built once with cvxpy Parameters for the known vector and the reference and solved
with the OSQP backend and ``warm_start=True`` (only the vectors change between solves); the
"rebuilt" variant builds and solves a new Problem with constants every step. Everything is in
the normalised units of the project's QPs, with the OSQP settings of the project's lifted OP.

The harness runs the project's own closed loop (condensed, the default) and, inside each
control step, solves the baseline on the same (p, r): the project's step time and the
baseline's solve time come from the same steps of the same run.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Dict, List

import numpy as np

from deepc_ros.config import PlantConfig
from deepc_ros.control.controller import LIFTED_OSQP, ClosedLoopController
from deepc_ros.control.lifted import _settings
from deepc_ros.control.model import DataModel
from deepc_ros.control.predictor import pinv_rows
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.loop import run_closed_loop

from .common import over_runs, ratio, step_stats

REG_RHO = 1e3  # weight of the inner (identification) objective in the regularized DeePC


def osqp_options() -> Dict[str, Any]:
    opts = _settings(LIFTED_OSQP["op"])
    opts.pop("verbose", None)  # cvxpy passes its own
    return opts


def _split(p: np.ndarray, tini: int, nw: int):
    i1, i2, i3 = tini, tini + tini * nw, 2 * tini + tini * nw
    return p[:i1], p[i1:i2], p[i2:i3], p[i3:]


class CvxOP:
    """OP DeePC in cvxpy with parameters (or constants, ``p``/``r`` given: rebuilt form)."""

    def __init__(self, model: DataModel, lo: np.ndarray, hi: np.ndarray,
                 p: np.ndarray | None = None, r: np.ndarray | None = None) -> None:
        import cvxpy as cp
        b, c = model.blocks, model.cfg
        ng, tf = b.columns, b.tf
        Hh = b.hhat
        IminusPi = np.eye(ng) - pinv_rows(Hh, c.pinv_rtol) @ Hh
        self.p = cp.Parameter(b.known.shape[0]) if p is None else p
        self.r = cp.Parameter(tf) if r is None else r
        g, self.u, y = cp.Variable(ng), cp.Variable(tf), cp.Variable(tf)
        cons = [b.known @ g == self.p, b.Uf @ g == self.u, b.Yf @ g == y, self.u >= lo,
                self.u <= hi]
        IminusPi = 0.5 * (IminusPi + IminusPi.T)
        # lam g'(I - Pi)g = lam ||(I - Pi) g||^2 (a projector); as a quadratic form, the QP that
        # reaches OSQP is the project's lifted OP (P = 2 lam (I - Pi)), not a lifted copy of it.
        cost = cp.sum_squares(y - self.r) + c.lam * cp.quad_form(g, cp.psd_wrap(IminusPi))
        self.prob = cp.Problem(cp.Minimize(cost), cons)

    def solve(self, p: np.ndarray, r: np.ndarray) -> np.ndarray:
        import cvxpy as cp
        if hasattr(self.p, "value"):
            self.p.value, self.r.value = p, r
        self.prob.solve(solver=cp.OSQP, warm_start=True, **osqp_options())
        return np.asarray(self.u.value, float)


class CvxRegularized:
    """Regularized DeePC in cvxpy (see the module docstring), parameters or constants."""

    def __init__(self, model: DataModel, lo: np.ndarray, hi: np.ndarray,
                 p: np.ndarray | None = None, r: np.ndarray | None = None) -> None:
        import cvxpy as cp
        b, c = model.blocks, model.cfg
        ng, tf, tini, nw = b.columns, b.tf, b.tini, b.nw
        self.tini, self.nw = tini, nw
        lam_y, lam_g = REG_RHO, REG_RHO * c.eps_g_value
        if p is None:
            self.pars = [cp.Parameter(tini), cp.Parameter(tini * nw), cp.Parameter(tini),
                         cp.Parameter(tf * nw)]
            self.r = cp.Parameter(tf)
        else:
            self.pars = list(_split(p, tini, nw))
            self.r = r
        u_ini, w_ini, y_ini, w_f = self.pars
        g, self.u, y, sig = cp.Variable(ng), cp.Variable(tf), cp.Variable(tf), cp.Variable(tini)
        cons = [b.Up @ g == u_ini, b.Wp @ g == w_ini, b.Yp @ g == y_ini + sig, b.Uf @ g == self.u,
                b.Wf @ g == w_f, b.Yf @ g == y, self.u >= lo, self.u <= hi]
        cost = cp.sum_squares(y - self.r) + lam_g * cp.sum_squares(g) + lam_y * cp.sum_squares(sig)
        self.prob = cp.Problem(cp.Minimize(cost), cons)

    def solve(self, p: np.ndarray, r: np.ndarray) -> np.ndarray:
        import cvxpy as cp
        if hasattr(self.r, "value"):
            for par, val in zip(self.pars, _split(p, self.tini, self.nw)):
                par.value = val
            self.r.value = r
        self.prob.solve(solver=cp.OSQP, warm_start=True, **osqp_options())
        return np.asarray(self.u.value, float)


class _Rebuilt:
    """Build a new Problem with constants every step, then solve it."""

    def __init__(self, cls, model: DataModel, lo: np.ndarray, hi: np.ndarray) -> None:
        self.cls, self.model, self.lo, self.hi = cls, model, lo, hi

    def solve(self, p: np.ndarray, r: np.ndarray) -> np.ndarray:
        return self.cls(self.model, self.lo, self.hi, p=p, r=r).solve(p, r)


BASELINES: Dict[str, Callable] = {
    "op_param": lambda model, lo, hi: CvxOP(model, lo, hi),
    "op_rebuilt": lambda model, lo, hi: _Rebuilt(CvxOP, model, lo, hi),
    "reg_param": lambda model, lo, hi: CvxRegularized(model, lo, hi),
    "reg_rebuilt": lambda model, lo, hi: _Rebuilt(CvxRegularized, model, lo, hi),
}
PROJECT_METHOD = {"op": "op", "reg": "bl"}  # which project method each baseline runs beside


def shadow_loop(method: str, shadows: Dict[str, int], control_steps: int, ident_steps: int = 720):
    """The project's closed loop of ``method``, shadowed by cvxpy baselines.

    At each of the first n control steps the baselines in ``shadows`` (name -> n) solve the same
    (p, r) right after the project's QP.
    """
    cfg = ControllerConfig(method=method, ident_steps=ident_steps)
    ctrl = ClosedLoopController(cfg)
    rec: Dict[str, Dict[str, List[float]]] = {name: {"ms": [], "du": [], "first_s": []}
                                              for name in shadows}
    shadow_ms: List[float] = []
    built: Dict[str, Any] = {}
    project_qp = ClosedLoopController.qp

    class Shadowed:

        def __init__(self, qp) -> None:
            self.qp = qp
            self.predictor = getattr(qp, "predictor", None)
            self.n = 0

        def set_bounds(self, lower, upper) -> None:
            self.qp.set_bounds(lower, upper)

        def solve(self, p, r, warm_u=None):
            sol = self.qp.solve(p, r, warm_u)
            t_in = time.perf_counter()
            norm = ctrl.model.norm
            u_proj = float(np.clip(norm.u_phys(sol.u[0]), ctrl.u_min, ctrl.u_max))
            for name, n_max in shadows.items():
                if self.n >= n_max:
                    continue
                if name not in built:
                    lo, hi = ctrl.model.bounds(ctrl.u_min, ctrl.u_max)
                    t0 = time.perf_counter()
                    built[name] = BASELINES[name](ctrl.model, lo, hi)
                    if not name.endswith("_rebuilt"):
                        built[name].solve(p, r)  # first solve: canonicalisation and OSQP setup
                        rec[name]["first_s"].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                u_b = built[name].solve(p, r)
                rec[name]["ms"].append(1e3 * (time.perf_counter() - t0))
                u_b0 = float(np.clip(norm.u_phys(u_b[0]), ctrl.u_min, ctrl.u_max))
                rec[name]["du"].append(abs(u_b0 - u_proj))
            self.n += 1
            shadow_ms.append(1e3 * (time.perf_counter() - t_in))
            return sol

    cache: Dict[str, Shadowed] = {}

    def qp(m: str):
        if m not in cache:
            cache[m] = Shadowed(project_qp(ctrl, m))
        return cache[m]

    ctrl.qp = qp  # type: ignore[method-assign]
    traj, _ = run_closed_loop(PlantConfig(), cfg, control_steps, controller=ctrl)
    mask = traj.control_mask()
    # The project's whole step (update, solve, extraction) without the baselines' time.
    project_ms = traj.solve_ms[mask] - np.asarray(shadow_ms)
    return project_ms, rec


def baseline_section(reps: int, param_steps: int, rebuilt_steps: int, log=print) -> Dict[str, Any]:
    runs: List[Dict[str, Any]] = []
    for rep in range(reps):
        run: Dict[str, Any] = {}
        for family, method in PROJECT_METHOD.items():
            t0 = time.perf_counter()
            shadows = {f"{family}_param": param_steps, f"{family}_rebuilt": rebuilt_steps}
            n = max(shadows.values())
            project_ms, rec = shadow_loop(method, shadows, n)
            fam: Dict[str, Any] = {"project_method": method}
            proj = step_stats(project_ms[:param_steps])
            for name, r in rec.items():
                st = step_stats(r["ms"])
                fam[name] = {**st, "first_solve_s": r["first_s"][0] if r["first_s"]
                             else st["median_ms"] / 1e3,
                             "du_max_W": float(np.max(r["du"])),
                             "du_median_W": float(np.median(r["du"])),
                             "project_median_ms": proj["median_ms"],
                             "baseline_over_project": ratio(st["median_ms"], proj["median_ms"])}
            run[family] = fam
            log(f"  baseline rep {rep + 1}/{reps} {family} (vs project {method}) in "
                f"{time.perf_counter() - t0:.1f} s: " + ", ".join(
                    f"{name} {fam[name]['median_ms']:.1f} ms "
                    f"(x{fam[name]['baseline_over_project']:.0f}, |du| max "
                    f"{fam[name]['du_max_W']:.2g} W)" for name in rec))
        runs.append(run)
    out = over_runs(runs)
    out["steps"] = {"param": param_steps, "rebuilt": rebuilt_steps}
    out["reg_rho"] = REG_RHO
    import cvxpy
    out["cvxpy_version"] = cvxpy.__version__
    return out
