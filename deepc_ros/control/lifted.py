# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Lifted formulations: the DeePC problems exactly as the paper writes them, g a decision variable.

These are the faithful references that the condensed forms (qp.py with the
predictors) are tested against; they are slower because the QP carries the
Hankel columns. Each is an OSQP problem set up once; per step only the
vectors (and, for the bi-level form, the entries multiplying the forecast)
are updated, and the solver is warm-started.

Variable orders:
    OP (Method 1):        x = [g; u; y]
    regularized (deepc):  x = [g; u; y]
    IV (eq. ivorig):      x = [g_hat; u; y]
    BL (eq. bilevel):     x = [g; kappa; u_bar; K; y],  u = u_bar + K w_f
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import osqp
import scipy.sparse as sp

from deepc_ros.config import OsqpConfig
from deepc_ros.control.predictor import pinv_rows
from deepc_ros.control.qp import QPSolution, solution_ok

if TYPE_CHECKING:
    from deepc_ros.control.hankel import DataBlocks
    from deepc_ros.control.model import DataModel

__all__ = [
    "LiftedOP", "LiftedReg", "LiftedIV", "LiftedBL",
]

# The per-method OSQP settings and polish_eps of these forms are in the method table
# (deepc_ros.control.methods: LiftedForm.osqp, .fixed, .polish_eps; see _settings for why); the
# table builds each form with them (Method.build_lifted). Read-only views of the built-in
# methods' values under the default config: deepc_ros.control.controller.LIFTED_OSQP.

# Fast path of IV and BL (it keeps the lifted forms' step time down): ADMM only to polish_eps, then
# OSQP's polishing (the KKT system of the active set that ADMM found, solved directly), then an
# explicit check of the
# polished point against the KKT conditions of the unscaled problem (primal and dual residual,
# complementarity) at the method's tight tolerance (its settings). Only a verified point is
# returned; otherwise the tight ADMM solve runs, warm-started, exactly as without the fast path
# (counted in ``tight_solves``). Measured on 48 steps of a one-day loop (CPU time per step):
# BL at T = 1440 median 0.8 s, max 1.5 s, 46 of 48 verified, |du| <= 3e-5 W, where the tight
# ADMM alone needs 200 to 20000 iterations (up to 30 s a step; it hit max_iter once in a
# one-day loop, which then differed from the condensed one by 1.5 W); BL at T = 720: p95 0.56 s
# instead of 1.2 s; IV at T = 720: 1.8x less CPU and |du| <= 1.4e-5 W instead of 4.5e-3 W. With
# OSQP's polishing defaults (delta 1e-6, 3 refinement steps) the near-singular KKT systems of
# these problems gave polished points that OSQP accepted with residuals ~1e-5 and inputs ~1 W
# off, hence delta 1e-10 and 100 refinement steps. OP keeps the tight ADMM solve: its A is
# fixed (no refactorisation per step) and polishing made it 3x slower (the dense (I - Pi) block).
POLISH_SETTINGS = {"delta": 1e-10, "polish_refine_iter": 100}


def _settings(cfg: OsqpConfig) -> dict:
    # Measured here: without scaling the eq. ivorig form (H-hat H-hat', squared
    # conditioning) and the bi-level form stall at the iteration limit; the
    # bi-level form (cost 1e-10 on almost every variable) also stalls at some
    # steps unless sigma is raised to 1e-3 (sigma is a proximal term: the optimum
    # is unchanged), and its near-zero curvature trips OSQP's dual-infeasibility
    # test unless eps_dual_inf is ~0; the tight solves do not polish (the form's polish_eps).
    return {"verbose": False, "eps_abs": cfg.eps_abs, "eps_rel": cfg.eps_rel,
            "max_iter": cfg.max_iter, "polishing": cfg.polish, "adaptive_rho": cfg.adaptive_rho,
            "scaling": cfg.scaling, "sigma": cfg.sigma, "eps_dual_inf": cfg.eps_dual_inf,
            "warm_starting": True}


class _LiftedBase:
    """Shared bookkeeping: offsets of u and y in x, bounds rows, solve loop."""

    def __init__(self, tf: int, settings: OsqpConfig | None,
                 polish_eps: float | None = None) -> None:
        self.tf = tf
        self.settings = settings or OsqpConfig()  # (the table passes the form's own)
        self._solver = osqp.OSQP()
        self._x_prev: np.ndarray | None = None
        self._polish_eps = polish_eps
        self.polished = 0  # solves answered by a verified polished point
        self.tight_solves = 0  # solves that needed the tight ADMM run

    def _setup(self, P: sp.spmatrix, A: sp.csc_matrix, lo: np.ndarray, u: np.ndarray) -> None:
        self._l, self._u = lo, u
        self._P, self._A = sp.csc_matrix(P), A  # kept for the KKT check (A's data tracks updates)
        opts = _settings(self.settings)
        self._tight = {"eps_abs": opts["eps_abs"], "eps_rel": opts["eps_rel"],
                       "polishing": opts["polishing"]}
        if self._polish_eps is not None:
            self._fast = {"eps_abs": self._polish_eps, "eps_rel": self._polish_eps,
                          "polishing": True}
            opts.update(self._fast, **POLISH_SETTINGS)
        self._solver.setup(sp.triu(P, format="csc"), np.zeros(P.shape[0]), A, lo, u, **opts)

    def _kkt_ok(self, x: np.ndarray, y: np.ndarray, q: np.ndarray) -> bool:
        """x, y satisfy the KKT conditions to the tight tolerance.

        OSQP's unscaled criteria, plus complementarity, which ADMM's criteria leave to convergence.
        """
        eps_abs, eps_rel = self._tight["eps_abs"], self._tight["eps_rel"]
        Ax = self._A @ x
        z = np.clip(Ax, self._l, self._u)
        Px, Aty = self._P @ x, self._A.T @ y
        inf = lambda v: float(np.max(np.abs(v)))  # noqa: E731
        prim = inf(Ax - z)
        dual = inf(Px + q + Aty)
        gap = np.where(y > 0, self._u - Ax, np.where(y < 0, Ax - self._l, 0.0))
        comp = inf(y * gap)
        return (prim <= eps_abs + eps_rel * max(inf(Ax), inf(z))
                and dual <= eps_abs + eps_rel * max(inf(Px), inf(Aty), inf(q))
                and comp <= eps_abs * (1.0 + inf(y)))

    def set_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self._l[self._box] = lower
        self._u[self._box] = upper
        self._lower, self._upper = np.asarray(lower, float).copy(), np.asarray(upper, float).copy()
        self._solver.update(l=self._l, u=self._u)

    def _inputs(self, x: np.ndarray) -> np.ndarray:
        return x[self._iu:self._iu + self.tf]

    def solve(self, p: np.ndarray, r: np.ndarray, warm_u: np.ndarray | None = None) -> QPSolution:
        """OP and IV: the first rows pin the known vector p; cost ||y - r||^2 (+ fixed terms)."""
        t0 = time.perf_counter()
        self._l[:self._nk] = p
        self._u[:self._nk] = p
        q = np.zeros(self._iy + self.tf)
        q[self._iy:] = -2.0 * r
        return self._run(q, t0)

    def _run(self, q: np.ndarray, t0: float) -> QPSolution:
        self._solver.update(q=q, l=self._l, u=self._u)
        res = self._solver.solve(raise_error=False)  # a failed solve is handled by the caller
        x = None if res.x is None else np.array(res.x, dtype=float)
        ok = solution_ok(res.info.status_val, x)
        iterations = int(res.info.iter)
        if self._polish_eps is not None:
            if ok and res.info.status_polish == 1 and self._kkt_ok(x, np.asarray(res.y, float), q):
                self.polished += 1
            else:  # not verified: the tight ADMM solve, warm-started from this one
                self.tight_solves += 1
                self._solver.update_settings(**self._tight)
                res = self._solver.solve(raise_error=False)
                self._solver.update_settings(**self._fast)
                x = None if res.x is None else np.array(res.x, dtype=float)
                ok = solution_ok(res.info.status_val, x)
                iterations += int(res.info.iter)
        if ok:
            self._x_prev = x
            uu = np.clip(self._inputs(x), self._lower, self._upper)
            y = x[self._iy:self._iy + self.tf]
        else:
            uu = np.full(self.tf, np.nan)
            y = np.full(self.tf, np.nan)
        return QPSolution(uu, y, str(res.info.status), ok, iterations, time.perf_counter() - t0)


class LiftedOP(_LiftedBase):
    """Method 1: min ||y - r||^2 + lam ||(I - Pi) g||^2 s.t. H g = v (eq. deepc).

    Pi = H-hat^+ H-hat.

    Parameters
    ----------
    model : DataModel
        The identification data.
    lower, upper : numpy.ndarray
        Normalised input bounds over the horizon.
    settings : OsqpConfig or None, optional
        OSQP settings; None uses the defaults.
    polish_eps : float or None, optional
        ADMM tolerance of the fast path (then polishing and a KKT check); None: tight ADMM only.
    """

    def __init__(self, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None, polish_eps: float | None = None) -> None:
        b, c = model.blocks, model.cfg
        super().__init__(b.tf, settings, polish_eps)
        Hh = b.hhat
        Pi = pinv_rows(Hh, c.pinv_rtol) @ Hh
        IminusPi = np.eye(b.columns) - Pi
        IminusPi = 0.5 * (IminusPi + IminusPi.T)
        self._setup_g(b, sp.csc_matrix(2.0 * c.lam * IminusPi), lower, upper)

    def _setup_g(self, b: "DataBlocks", Pg: sp.spmatrix, lower: np.ndarray,
                 upper: np.ndarray) -> None:
        """Set up x = [g; u; y]: cost ||y - r||^2 + g' Pg g / 2, H g = v and the box on u."""
        ng, tf = b.columns, b.tf
        self._iu, self._iy = ng, ng + tf
        P = sp.block_diag([Pg, sp.csc_matrix((tf, tf)), 2.0 * sp.identity(tf)], format="csc")
        known = b.known
        nk = known.shape[0]
        A = sp.bmat([
            [sp.csc_matrix(known), None, None],
            [sp.csc_matrix(b.Uf), -sp.identity(tf), None],
            [sp.csc_matrix(b.Yf), None, -sp.identity(tf)],
            [None, sp.identity(tf), None],
        ], format="csc")
        self._nk = nk
        self._box = slice(nk + 2 * tf, nk + 3 * tf)
        lo = np.zeros(A.shape[0])
        u = np.zeros(A.shape[0])
        lo[self._box], u[self._box] = lower, upper
        self._lower, self._upper = np.asarray(lower, float), np.asarray(upper, float)
        self._setup(P, A, lo, u)


class LiftedReg(LiftedOP):
    """Eq. deepc with lam ||g||^2: min ||y - r||^2 + lam ||g||^2 s.t. H g = v (regularized DeePC).

    The same constraints as :class:`LiftedOP`; lam is the model's ``reg_lambda`` (the config's
    ``reg_lam`` or its cross-validated value).

    Parameters
    ----------
    model : DataModel
        The identification data.
    lower, upper : numpy.ndarray
        Normalised input bounds over the horizon.
    settings : OsqpConfig or None, optional
        OSQP settings; None uses the defaults.
    polish_eps : float or None, optional
        ADMM tolerance of the fast path (then polishing and a KKT check); None: tight ADMM only.
    """

    def __init__(self, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None, polish_eps: float | None = None) -> None:
        b = model.blocks
        _LiftedBase.__init__(self, b.tf, settings, polish_eps)
        self._setup_g(b, 2.0 * model.reg_lambda * sp.identity(b.columns, format="csc"), lower,
                      upper)


class LiftedIV(_LiftedBase):
    """Eq. ivorig: min ||y - r||^2 s.t. H-hat H-hat' g_hat = v-hat, Y_f H-hat' g_hat = y.

    Parameters
    ----------
    model : DataModel
        The identification data.
    lower, upper : numpy.ndarray
        Normalised input bounds over the horizon.
    settings : OsqpConfig or None, optional
        OSQP settings; None uses the defaults.
    polish_eps : float or None, optional
        ADMM tolerance of the fast path (then polishing and a KKT check); None: tight ADMM only.
    """

    def __init__(self, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None, polish_eps: float | None = None) -> None:
        b = model.blocks
        super().__init__(b.tf, settings, polish_eps)
        tf, tini, nw = b.tf, b.tini, b.nw
        Hh = b.hhat
        HH = Hh @ Hh.T
        nh = Hh.shape[0]
        i_uf = tini * (2 + nw)  # Uf rows inside H-hat
        rows_known = np.r_[0:i_uf, i_uf + tf:nh]
        self._iu, self._iy = nh, nh + tf
        P = sp.block_diag([sp.csc_matrix((nh + tf, nh + tf)), 2.0 * sp.identity(tf)], format="csc")
        A = sp.bmat([
            [sp.csc_matrix(HH[rows_known]), None, None],
            [sp.csc_matrix(HH[i_uf:i_uf + tf]), -sp.identity(tf), None],
            [sp.csc_matrix(b.Yf @ Hh.T), None, -sp.identity(tf)],
            [None, sp.identity(tf), None],
        ], format="csc")
        self._nk = rows_known.size
        self._box = slice(self._nk + 2 * tf, self._nk + 3 * tf)
        lo = np.zeros(A.shape[0])
        u = np.zeros(A.shape[0])
        lo[self._box], u[self._box] = lower, upper
        self._lower, self._upper = np.asarray(lower, float), np.asarray(upper, float)
        self._setup(P, A, lo, u)


class LiftedBL(_LiftedBase):
    """Eq. bilevel with the causal disturbance feedback K of eq. Kmatrix (uncertainty set zero).

    The inner problem's stationarity (Y_p'Y_p + eps_g I) g + H' kappa = Y_p' y_ini is
    written with the residual e = Y_p g - y_ini as eps_g g + Y_p' e + H' kappa = 0:
    the same constraint set without the dense, squared-conditioned Y_p'Y_p block.
    K is strictly lower block-triangular: u_i may depend on w_j only for j < i.
    Its entries multiply the forecast, so those A entries are updated each step.

    Parameters
    ----------
    model : DataModel
        The identification data.
    lower, upper : numpy.ndarray
        Normalised input bounds over the horizon.
    settings : OsqpConfig or None, optional
        OSQP settings; None uses the defaults.
    with_K : bool, optional
        Keep the disturbance-feedback gain K as variables (False: u = u_bar).
    polish_eps : float or None, optional
        ADMM tolerance of the fast path (then polishing and a KKT check); None: tight ADMM only.
    """

    def __init__(self, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None, with_K: bool = True,
                 polish_eps: float | None = None) -> None:
        b, c = model.blocks, model.cfg
        super().__init__(b.tf, settings, polish_eps)
        tf, tini, nw = b.tf, b.tini, b.nw
        H = np.vstack([b.Up, b.Wp, b.Uf, b.Wf])
        ng, nh = b.columns, H.shape[0]
        eps_g = c.eps_g_value
        kij = [(i, j, ch) for i in range(tf) for j in range(i)
               for ch in range(nw)] if with_K else []
        nK = len(kij)
        self._kij = np.array(kij, dtype=int).reshape(-1, 3)
        # x = [g (from 0); kappa (from ng); e; u_bar; K; y]
        i_e, i_ub = ng + nh, ng + nh + tini
        i_K = i_ub + tf
        i_y = i_K + nK
        n = i_y + tf
        self._iu, self._iy, self._iK = i_ub, i_y, i_K
        reg = c.bl_reg
        # The paper's 1e-10 cost on g, kappa, u_bar, K; e carries none.
        diag = np.full(n, 2.0 * reg)
        diag[i_e:i_e + tini] = 0.0
        diag[i_y:] = 2.0
        P = sp.diags(diag, format="csc")
        # Rows: [stationarity (ng); e = Y_p g - y_ini (tini); H g = b (nh); Y_f g - y = 0 (tf);
        # box (tf)]; the stationarity rows start at 0.
        r_e, r_H = ng, ng + tini
        r_y = r_H + nh
        r_box = r_y + tf
        i_uf = tini * (1 + nw)  # Uf rows inside H = [Up; Wp; Uf; Wf]
        eye = sp.identity
        Z = None
        A_static = sp.bmat([
            [eps_g * eye(ng) if eps_g > 0 else sp.csc_matrix((ng, ng)), sp.csc_matrix(H.T),
             sp.csc_matrix(b.Yp.T), Z, Z, Z],
            [sp.csc_matrix(b.Yp), Z, -eye(tini), Z, Z, Z],
            [sp.csc_matrix(H), Z, Z, -sp.csc_matrix(np.eye(nh)[:, i_uf:i_uf + tf]), Z, Z],
            [sp.csc_matrix(b.Yf), Z, Z, Z, Z, -eye(tf)],
            [Z, Z, Z, eye(tf), Z, Z],
        ], format="coo")
        # Pad with the K columns: placeholder 1 (kept structural, overwritten each step).
        rows_i = self._kij[:, 0]
        kk = np.arange(nK)
        rr = np.concatenate([A_static.row, r_H + i_uf + rows_i, r_box + rows_i])
        cc = np.concatenate([np.where(A_static.col >= i_K, A_static.col + nK, A_static.col),
                             i_K + kk, i_K + kk])
        vv = np.concatenate([A_static.data, np.ones(nK), np.ones(nK)])
        A = sp.csc_matrix((vv, (rr, cc)), shape=(r_box + tf, n))
        A.sum_duplicates()
        A.sort_indices()
        # Column i_K + kk holds two rows: the H g = b row first (smaller index), then the box row.
        self._ax_idx = np.r_[A.indptr[i_K + kk], A.indptr[i_K + kk] + 1]
        self._ng, self._nh, self._tini, self._nw = ng, nh, tini, nw
        self._r_e, self._r_H = r_e, r_H
        self._box = slice(r_box, r_box + tf)
        lo = np.zeros(A.shape[0])
        u = np.zeros(A.shape[0])
        lo[self._box], u[self._box] = lower, upper
        self._lower, self._upper = np.asarray(lower, float), np.asarray(upper, float)
        self._w_f = np.zeros((tf, nw))
        self._setup(P, A, lo, u)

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
        tini, nw, tf = self._tini, self._nw, self.tf
        u_ini = p[:tini]
        w_ini = p[tini:tini + tini * nw]
        y_ini = p[tini + tini * nw:tini + tini * nw + tini]
        w_f = p[tini + tini * nw + tini:]
        rhs_H = np.concatenate([u_ini, w_ini, np.zeros(tf), w_f])
        for vec in (self._l, self._u):
            vec[self._r_e:self._r_e + tini] = y_ini
            vec[self._r_H:self._r_H + self._nh] = rhs_H
        self._w_f = w_f.reshape(tf, nw)
        if self._kij.size:
            wv = self._w_f[self._kij[:, 1], self._kij[:, 2]]
            ax = np.r_[-wv, wv]
            self._A.data[self._ax_idx] = ax
            self._solver.update(Ax=ax, Ax_idx=self._ax_idx)
        q = np.zeros(self._iy + tf)
        q[self._iy:] = -2.0 * r
        return self._run(q, t0)

    def _inputs(self, x: np.ndarray) -> np.ndarray:
        """The inputs u = u_bar + K w_f."""
        u = x[self._iu:self._iu + self.tf].copy()
        if self._kij.size:
            K = x[self._iK:self._iK + self._kij.shape[0]]
            wv = self._w_f[self._kij[:, 1], self._kij[:, 2]]
            np.add.at(u, self._kij[:, 0], K * wv)
        return u

    def K_matrix(self, x: np.ndarray | None = None) -> np.ndarray:
        """K of eq. Kmatrix as a (tf, tf * nw) matrix (strictly lower block-triangular).

        Parameters
        ----------
        x : numpy.ndarray or None, optional
            A solution vector; None uses the last solution.

        Returns
        -------
        numpy.ndarray
            K; column j * nw + c multiplies the forecast w_{j,c}.
        """
        x = self._x_prev if x is None else x
        K = np.zeros((self.tf, self.tf * self._nw))
        vals = x[self._iK:self._iK + self._kij.shape[0]]
        K[self._kij[:, 0], self._kij[:, 1] * self._nw + self._kij[:, 2]] = vals
        return K
