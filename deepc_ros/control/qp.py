"""The one QP builder shared by all four controllers (condensed form), solved with OSQP.

For a LinearPredictor the MPC problem of eq. refmpc / deepc with the cost
||y - y_ref||^2 and no output constraints is the box-constrained QP

    min_u  1/2 u' P u + q' u   s.t.  u_min <= u <= u_max,
    P = 2 H (fixed),  q = 2 (Qp p - Qr r) (updated every step),

over the Tf future inputs. OSQP is set up once; each step only q (and, after a
bound change, l and u) is updated and the solver is warm-started from the
previous plan shifted by one step.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from deepc_ros.config import OsqpConfig
from deepc_ros.control.predictor import LinearPredictor

SOLVED = "solved"


@dataclass
class QPSolution:
    """One solve: plan in normalised units, OSQP status and timing."""

    u: np.ndarray
    y: np.ndarray
    status: str
    ok: bool
    iterations: int
    solve_s: float


def osqp_settings(cfg: OsqpConfig) -> dict:
    return dict(verbose=False, eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel, max_iter=cfg.max_iter,
                polishing=cfg.polish, adaptive_rho=cfg.adaptive_rho, scaling=cfg.scaling, sigma=cfg.sigma,
                eps_dual_inf=cfg.eps_dual_inf, warm_starting=True, check_termination=10)


def solution_ok(status_val: int, x: np.ndarray | None) -> bool:
    return status_val == osqp.SolverStatus.OSQP_SOLVED and x is not None and bool(np.all(np.isfinite(x)))


class CondensedQP:
    """The condensed MPC QP of one predictor, built once and updated per step."""

    def __init__(self, predictor: LinearPredictor, lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None) -> None:
        self.predictor = predictor
        H, self._Qp, self._Qr = predictor.cost_matrices()
        self.tf = predictor.tf
        self._P = sp.triu(sp.csc_matrix(2.0 * H), format="csc")
        self._A = sp.identity(self.tf, format="csc")
        self.lower = np.asarray(lower, float).copy()
        self.upper = np.asarray(upper, float).copy()
        self._q = np.zeros(self.tf)
        self._solver = osqp.OSQP()
        self._solver.setup(self._P, self._q, self._A, self.lower, self.upper,
                           **osqp_settings(settings or OsqpConfig()))

    def set_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower = np.asarray(lower, float).copy()
        self.upper = np.asarray(upper, float).copy()
        self._solver.update(l=self.lower, u=self.upper)

    def solve(self, p: np.ndarray, r: np.ndarray, warm_u: np.ndarray | None = None) -> QPSolution:
        t0 = time.perf_counter()
        np.subtract(self._Qp @ p, self._Qr @ r, out=self._q)
        self._q *= 2.0
        self._solver.update(q=self._q)
        if warm_u is not None:
            self._solver.warm_start(x=warm_u)
        res = self._solver.solve(raise_error=False)  # a failed solve is handled by the caller
        x = None if res.x is None else np.array(res.x, dtype=float)
        ok = solution_ok(res.info.status_val, x)
        if ok:
            x = np.clip(x, self.lower, self.upper)  # OSQP meets the box only to eps_abs
            y = self.predictor.planned_output(p, x, r)
        else:
            y = np.full(self.tf, np.nan)
        return QPSolution(x if ok else np.full(self.tf, np.nan), y, str(res.info.status), ok,
                          int(res.info.iter), time.perf_counter() - t0)
