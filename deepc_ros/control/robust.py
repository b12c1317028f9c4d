# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Imperfect forecasts and the robust bi-level DeePC that uses them (paper eq. bilevel - Kmatrix).

The paper forecasts perfectly, so its uncertainty set is W-tilde = 0 and "the robustness of BL is
not actively used". Here:

* The imperfect forecasts themselves are simulated in ``deepc_ros.sim.forecast``.
* ``RobustBLQP``: eq. bilevel with the box ``W-tilde = {delta : |delta_{j,c}| <= Delta_{j,c}}``
  around the nominal forecast w-bar and the causal disturbance feedback u = u-bar + K delta, K
  strictly lower block-triangular (eq. Kmatrix: u_i may react to the forecast errors of the
  steps j < i, which have been measured by then). It is the condensed BL of bilevel.py
  (y = F p + G u, the KKT map of the inner problem) with w_f = w-bar + delta, so
  y = F p-bar + G u-bar + (F_w + G K) delta.

Design choices (the paper leaves them to Lian and Jones):

* feedback on the forecast error delta = w-tilde_f - w-bar instead of on w-tilde_f itself: the same
  policy class (u-bar absorbs K w-bar), with the paper's 1e-10 costs on u-bar and K;
* the cost J is the expectation of ||y - r||^2 for delta uniform on the box, i.e. the nominal cost
  plus sum_c Delta_c^2 / 3 ||(F_w + G K)_c||^2. With a purely nominal cost and no output
  constraints, K could only tighten the input constraints, so K = 0 would be optimal and robust BL
  would be nominal BL by construction;
* the input constraints hold for every delta in the box:
  ``u-bar_i + sum_c |K_ic| Delta_c <= u_max`` and ``u-bar_i - sum_c |K_ic| Delta_c >= u_min``,
  with auxiliary ``t >= |K|`` (linear constraints).

With Delta = 0 the problem is the nominal condensed BL QP (K = 0, t = 0); tests/test_robust.py
checks that. The QP is solved with OSQP directly, set up once; only the linear term of u-bar
changes between steps.
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import osqp
import scipy.sparse as sp

from deepc_ros.config import ConfigError, OsqpConfig
from deepc_ros.control.identification import Normalizer
from deepc_ros.control.qp import QPSolution, osqp_settings, solution_ok
from deepc_ros.control.settings import ControllerConfig

if TYPE_CHECKING:
    from deepc_ros.control.model import DataModel

__all__ = [
    "lead_profile", "uncertainty_box", "RobustBLQP",
]


def lead_profile(tf: int) -> np.ndarray:
    """Forecast-error bound per lead j = 0..tf-1 relative to the last lead's: j / (tf - 1).

    Parameters
    ----------
    tf : int
        Horizon.

    Returns
    -------
    numpy.ndarray
        Shape (tf,), from 0 (the measured w_k) to 1.
    """
    return np.arange(tf) / max(tf - 1, 1)


def uncertainty_box(cfg: ControllerConfig, norm: Normalizer, nw: int = 2) -> np.ndarray:
    """Half-widths Delta of the uncertainty set W-tilde of eq. bilevel, in normalised units.

    Parameters
    ----------
    cfg : ControllerConfig
        Bounds ``bl_uncertainty_ambient`` [K] and ``bl_uncertainty_solar`` [W/m2] at the last lead.
    norm : Normalizer
        Scales of the disturbances.
    nw : int, optional
        Number of disturbance channels.

    Returns
    -------
    numpy.ndarray
        Delta, shape (tf, nw).
    """
    phys = np.array([cfg.bl_uncertainty_ambient, cfg.bl_uncertainty_solar])[:nw]
    return lead_profile(cfg.tf)[:, None] * phys[None, :] / np.asarray(norm.w_std)[None, :nw]


class RobustBLQP:
    """Robust condensed BL: variables x = [u-bar (tf); k (nK); t (nK)], k the free entries of K.

    K is stored column by column (forecast error delta_{j,c}, then the inputs i = j+1..tf-1 that may
    react to it), so the expected-cost Hessian is block diagonal: for column (j, c) the block
    2 Delta_{jc}^2/3 G_{:,j+1:}' G_{:,j+1:}. Only u-bar's linear term depends on the step.

    Parameters
    ----------
    model : DataModel
        The identification data.
    lower, upper : numpy.ndarray
        Normalised input bounds over the horizon.
    delta : numpy.ndarray or None, optional
        Half-widths (tf, nw); None derives them from the config (:func:`uncertainty_box`).
    settings : OsqpConfig or None, optional
        OSQP settings; None uses the defaults.
    """

    def __init__(self, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
                 delta: np.ndarray | None = None, settings: OsqpConfig | None = None) -> None:
        c, b = model.cfg, model.blocks
        tf, tini, nw = b.tf, b.tini, b.nw
        self.tf, self.nw = tf, nw
        self.predictor = model.predictor("bl")  # nominal BL: y = F p + G u plus the 1e-10 terms
        self.delta = uncertainty_box(c, model.norm, nw) if delta is None else np.asarray(delta,
                                                                                         float)
        if self.delta.shape != (tf, nw) or np.any(self.delta < 0):
            raise ConfigError(f"uncertainty box of shape {self.delta.shape}: expected ({tf}, {nw}) "
                              "half-widths >= 0")
        H0, self._Qp, self._Qr = self.predictor.cost_matrices()
        G = self.predictor.G
        Fw = self.predictor.F[:, tini * (2 + nw):]  # columns j * nw + c (time-major, as w_f in p)
        reg = max(c.bl_reg, 1e-12)  # the paper's 1e-10 on K; the same on t keeps t = |K| unique
        blocks, q_k, kij = [], [], []
        for j in range(tf):
            for ch in range(nw):
                rows = np.arange(j + 1, tf)
                if rows.size == 0:
                    continue
                s2 = self.delta[j, ch] ** 2 / 3.0  # variance of U(-Delta, Delta)
                Gc = G[:, rows]
                blocks.append(2.0 * s2 * (Gc.T @ Gc) + 2.0 * reg * np.eye(rows.size))
                q_k.append(2.0 * s2 * (Gc.T @ Fw[:, j * nw + ch]))
                kij.extend((i, j, ch) for i in rows)
        self._kij = np.array(kij, dtype=int).reshape(-1, 3)
        nK = self._kij.shape[0]
        self.nK = nK
        P = sp.block_diag([sp.csc_matrix(2.0 * H0)] + [sp.csc_matrix(B) for B in blocks]
                          + [2.0 * reg * sp.identity(nK)], format="csc")
        self._q = np.concatenate([np.zeros(tf)] + q_k + [np.zeros(nK)])
        # Robust input rows: u-bar_i +- sum_{(j,c)} Delta_{jc} t_{i,jc}.
        i_t = tf + nK
        kk = np.arange(nK)
        marg = self.delta[self._kij[:, 1], self._kij[:, 2]]
        M = sp.csc_matrix((marg, (self._kij[:, 0], i_t + kk)), shape=(tf, tf + 2 * nK))
        Iu = sp.hstack([sp.identity(tf), sp.csc_matrix((tf, 2 * nK))])
        T_minus_K = sp.hstack([sp.csc_matrix((nK, tf)), -sp.identity(nK), sp.identity(nK)])
        T_plus_K = sp.hstack([sp.csc_matrix((nK, tf)), sp.identity(nK), sp.identity(nK)])
        A = sp.vstack([Iu + M, Iu - M, T_minus_K, T_plus_K], format="csc")
        inf = np.inf
        self._l = np.concatenate([np.full(tf, -inf), np.asarray(lower, float), np.zeros(2 * nK)])
        self._u = np.concatenate([np.asarray(upper, float), np.full(tf, inf), np.full(2 * nK, inf)])
        self.lower, self.upper = np.asarray(lower, float).copy(), np.asarray(upper, float).copy()
        self._margin_rows = M
        self._solver = osqp.OSQP()
        self._solver.setup(sp.triu(P, format="csc"), self._q.copy(), A, self._l, self._u,
                           **osqp_settings(settings or c.osqp))
        self._x: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self.steps = 0
        self.tightened_steps = 0  # steps at which a robust (margin > 0) input constraint is active

    def set_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        """Change the input bounds.

        Parameters
        ----------
        lower, upper : numpy.ndarray
            Normalised box bounds over the horizon.
        """
        tf = self.tf
        self.lower, self.upper = np.asarray(lower, float).copy(), np.asarray(upper, float).copy()
        self._u[:tf] = self.upper
        self._l[tf:2 * tf] = self.lower
        self._solver.update(l=self._l, u=self._u)

    def solve(self, p: np.ndarray, r: np.ndarray, warm_u: np.ndarray | None = None) -> QPSolution:
        """Solve for one step.

        Parameters
        ----------
        p : numpy.ndarray
            Known vector [u_ini; w_ini; y_ini; w_f] (normalised).
        r : numpy.ndarray
            Reference over the horizon (normalised).
        warm_u : numpy.ndarray or None, optional
            Warm start of the inputs.

        Returns
        -------
        QPSolution
            The plan, or NaNs with ``ok`` False if the solve failed.
        """
        t0 = time.perf_counter()
        tf = self.tf
        q = self._q.copy()
        q[:tf] = 2.0 * (self._Qp @ p - self._Qr @ r)
        self._solver.update(q=q)
        if warm_u is not None and self._x is not None:
            x0 = self._x.copy()
            x0[:tf] = warm_u
            self._solver.warm_start(x=x0, y=self._y)  # the dual too: the active set barely moves
        res = self._solver.solve(raise_error=False)  # a failed solve is handled by the caller
        x = None if res.x is None else np.array(res.x, dtype=float)
        ok = solution_ok(res.info.status_val, x)
        self.steps += 1
        if not ok:
            nan = np.full(tf, np.nan)
            return QPSolution(nan, nan.copy(), str(res.info.status), False, int(res.info.iter),
                              time.perf_counter() - t0)
        self._x = x
        self._y = np.array(res.y, dtype=float)
        ubar = np.clip(x[:tf], self.lower, self.upper)
        margin = self.margins(x)
        tight = (margin > 1e-9) & ((ubar
                                    + margin >= self.upper - 1e-6) | (ubar - margin <= self.lower
                                                                      + 1e-6))
        self.tightened_steps += int(tight.any())
        # Applied plan and planned output at the nominal forecast (delta = 0): u = u-bar.
        return QPSolution(ubar, self.predictor.planned_output(p, ubar, r), str(res.info.status),
                          True,
                          int(res.info.iter), time.perf_counter() - t0)

    def margins(self, x: np.ndarray | None = None) -> np.ndarray:
        """How far the uncertainty box can move each u_i from u-bar_i: ``sum_c |K_ic| Delta_c``.

        Parameters
        ----------
        x : numpy.ndarray or None, optional
            A solution vector; None uses the last solution.

        Returns
        -------
        numpy.ndarray
            Shape (tf,).
        """
        x = self._x if x is None else x
        if x is None:
            return np.zeros(self.tf)
        return np.abs(self._margin_rows @ np.r_[np.zeros(self.tf + self.nK),
                                                np.abs(x[self.tf:self.tf + self.nK])])

    def K_matrix(self, x: np.ndarray | None = None) -> np.ndarray:
        """K of eq. Kmatrix, (tf, tf * nw), of the last (or given) solution.

        Parameters
        ----------
        x : numpy.ndarray or None, optional
            A solution vector; None uses the last solution.

        Returns
        -------
        numpy.ndarray
            K; column j * nw + c multiplies the forecast error delta_{j,c}.
        """
        x = self._x if x is None else x
        K = np.zeros((self.tf, self.tf * self.nw))
        if x is None or self.nK == 0:
            return K
        K[self._kij[:, 0], self._kij[:, 1] * self.nw + self._kij[:, 2]] = x[self.tf:self.tf
                                                                            + self.nK]
        return K
