# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The one QP builder shared by all four controllers (condensed form), solved with OSQP.

For a LinearPredictor the MPC problem of eq. refmpc / deepc with the cost
||y - y_ref||^2 and no output constraints is the box-constrained QP

    min_u  1/2 u' P u + q' u   s.t.  u_min <= u <= u_max,
    P = 2 H (fixed),  q = 2 (Qp p - Qr r) (updated every step),

over the Tf future inputs. OSQP is set up once; each step only q (and, after a
bound change, l and u) is updated and the solver is warm-started from the
previous plan shifted by one step.

The per-step calls go to the solver object that ``osqp.OSQP`` wraps, in the osqp versions this
was checked with (1.1): the wrapper's ``update`` keeps every vector for derivatives and its
``solve`` builds a namespace of every info field, 20-35 us of Python per step in the season
study's loop on top of a ~270 us solve. The setup goes through ``osqp.OSQP`` as usual; another
osqp is called through the wrapper.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from deepc_ros.config import OsqpConfig
from deepc_ros.control.predictor import LinearPredictor

__all__ = [
    "QPSolution", "osqp_settings", "solution_ok", "CondensedQP",
]

SOLVED = "solved"
_SOLVED_VAL = int(osqp.SolverStatus.OSQP_SOLVED)


@dataclass
class QPSolution:
    """One solve: plan in normalised units, OSQP status and timing.

    Attributes
    ----------
    u : numpy.ndarray
        Planned inputs (NaN when the solve failed).
    y : numpy.ndarray
        Planned outputs (NaN when the solve failed).
    status : str
        OSQP's status text.
    ok : bool
        True if OSQP solved the problem and the plan is finite.
    iterations : int
        OSQP iterations.
    solve_s : float
        Wall time of the update and solve [s].
    """

    u: np.ndarray
    y: np.ndarray
    status: str
    ok: bool
    iterations: int
    solve_s: float


def osqp_settings(cfg: OsqpConfig) -> dict:
    """OSQP setup keywords of a config (quiet, warm-started).

    Parameters
    ----------
    cfg : OsqpConfig
        Solver settings.

    Returns
    -------
    dict
        Keyword arguments of ``osqp.OSQP.setup``.
    """
    return {"verbose": False, "eps_abs": cfg.eps_abs, "eps_rel": cfg.eps_rel,
            "max_iter": cfg.max_iter, "polishing": cfg.polish, "adaptive_rho": cfg.adaptive_rho,
            "scaling": cfg.scaling, "sigma": cfg.sigma, "eps_dual_inf": cfg.eps_dual_inf,
            "warm_starting": True, "check_termination": 10}


def solution_ok(status_val: int, x: np.ndarray | None) -> bool:
    """Whether an OSQP result is usable.

    Parameters
    ----------
    status_val : int
        OSQP's ``info.status_val``.
    x : numpy.ndarray or None
        The primal solution.

    Returns
    -------
    bool
        True if solved and x is finite.
    """
    return (status_val == _SOLVED_VAL and x is not None
            and bool(np.isfinite(x).all()))


_DIRECT_OSQP = ("1.1.",)  # the osqp versions whose wrapper only forwards these calls


def _core(solver: osqp.OSQP):
    """The extension's solver object behind an ``osqp.OSQP`` of a checked version, or None."""
    if not str(getattr(osqp, "__version__", "")).startswith(_DIRECT_OSQP):
        return None
    core = getattr(solver, "_solver", None)
    needed = ("update_data_vec", "warm_start", "solve", "info", "solution")
    return core if core is not None and all(hasattr(core, a) for a in needed) else None


class CondensedQP:
    """The condensed MPC QP of one predictor, built once and updated per step.

    Parameters
    ----------
    predictor : LinearPredictor
        The predictor whose cost the QP minimises.
    lower, upper : numpy.ndarray
        Box bounds of the Tf inputs (normalised).
    settings : OsqpConfig or None, optional
        Solver settings; None uses the defaults.
    """

    def __init__(self, predictor: LinearPredictor, lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None) -> None:
        self.predictor = predictor
        H, self._Qp, self._Qr = predictor.cost_matrices()
        self.tf = predictor.tf
        self.n_u = int(predictor.G.shape[1])  # planned inputs: tf per input channel
        self._P = sp.triu(sp.csc_matrix(2.0 * H), format="csc")
        self._A = sp.identity(self.n_u, format="csc")
        self.lower = np.asarray(lower, float).copy()
        self.upper = np.asarray(upper, float).copy()
        self._q = np.zeros(self.n_u)
        self._solver = osqp.OSQP()
        self._solver.setup(self._P, self._q, self._A, self.lower, self.upper,
                           **osqp_settings(settings or OsqpConfig()))
        self._core = _core(self._solver)

    def set_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        """Change the input bounds (normalised).

        Parameters
        ----------
        lower, upper : numpy.ndarray
            New box bounds, shape (tf,).
        """
        self.lower = np.asarray(lower, float).copy()
        self.upper = np.asarray(upper, float).copy()
        self._solver.update(l=self.lower, u=self.upper)

    def solve(self, p: np.ndarray, r: np.ndarray, warm_u: np.ndarray | None = None) -> QPSolution:
        """Solve for one step.

        Parameters
        ----------
        p : numpy.ndarray
            Known vector [u_ini; w_ini; y_ini; w_f] (normalised).
        r : numpy.ndarray
            Reference over the horizon (normalised).
        warm_u : numpy.ndarray or None, optional
            Warm start of the inputs (usually the previous plan shifted).

        Returns
        -------
        QPSolution
            The plan (clipped to the bounds) or, if the solve failed, NaNs with ``ok`` False.
        """
        t0 = time.perf_counter()
        np.subtract(self._Qp @ p, self._Qr @ r, out=self._q)
        self._q *= 2.0
        core = self._core
        if core is not None:
            core.update_data_vec(self._q, None, None)
            if warm_u is not None:
                core.warm_start(warm_u, None)
            core.solve()  # a failed solve is handled by the caller
            info = core.info  # the solver's own: read before the next solve
            x = core.solution.x  # a new array per call
        else:
            self._solver.update(q=self._q)
            if warm_u is not None:
                self._solver.warm_start(x=warm_u)
            res = self._solver.solve(raise_error=False)
            info, x = res.info, res.x
        x = None if x is None else np.asarray(x, dtype=float)
        ok = solution_ok(info.status_val, x)
        if ok:
            # OSQP meets the box only to eps_abs (np.clip without its dispatch)
            x = np.minimum(np.maximum(x, self.lower), self.upper)
            y = self.predictor.planned_output(p, x, r)
        else:
            x, y = np.full(self.n_u, np.nan), np.full(self.tf, np.nan)
        return QPSolution(x, y, str(info.status), ok, int(info.iter), time.perf_counter() - t0)
