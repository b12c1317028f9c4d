"""Lifted formulations: the DeePC problems exactly as the paper writes them, g a decision variable.

These are the faithful references that the condensed forms (qp.py with the
predictors) are tested against; they are slower because the QP carries the
Hankel columns. Each is an OSQP problem set up once; per step only the
vectors (and, for the bi-level form, the entries multiplying the forecast)
are updated, and the solver is warm-started.

Variable orders:
    OP (Method 1):        x = [g; u; y]
    IV (eq. ivorig):      x = [g_hat; u; y]
    BL (eq. bilevel):     x = [g; kappa; u_bar; K; y],  u = u_bar + K w_f
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import osqp
import scipy.sparse as sp

from .bilevel import kkt_matrix
from .config import OsqpConfig
from .predictor import pinv_rows
from .qp import QPSolution, solution_ok

if TYPE_CHECKING:
    from .controller import DataModel

LIFTED_OSQP = OsqpConfig(eps_abs=1e-7, eps_rel=1e-7, max_iter=20000, polish=False, adaptive_rho=True, scaling=0)


def _settings(cfg: OsqpConfig) -> dict:
    # Notes from the issue, confirmed here: scaling off and no polishing make the
    # lifted forms converge; adaptive rho keeps OP's iteration count down.
    return dict(verbose=False, eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel, max_iter=cfg.max_iter,
                polishing=cfg.polish, adaptive_rho=cfg.adaptive_rho, scaling=cfg.scaling, warm_starting=True)


class _LiftedBase:
    """Shared bookkeeping: offsets of u and y in x, bounds rows, solve loop."""

    def __init__(self, tf: int, settings: OsqpConfig | None) -> None:
        self.tf = tf
        self.settings = settings or LIFTED_OSQP
        self._solver = osqp.OSQP()
        self._x_prev: np.ndarray | None = None

    def _setup(self, P: sp.spmatrix, A: sp.csc_matrix, l: np.ndarray, u: np.ndarray) -> None:
        self._l, self._u = l, u
        self._solver.setup(sp.triu(P, format="csc"), np.zeros(P.shape[0]), A, l, u, **_settings(self.settings))

    def set_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self._l[self._box] = lower
        self._u[self._box] = upper
        self._lower, self._upper = np.asarray(lower, float).copy(), np.asarray(upper, float).copy()
        self._solver.update(l=self._l, u=self._u)

    def _inputs(self, x: np.ndarray) -> np.ndarray:
        return x[self._iu:self._iu + self.tf]

    def _run(self, q: np.ndarray, t0: float) -> QPSolution:
        self._solver.update(q=q, l=self._l, u=self._u)
        res = self._solver.solve()
        x = None if res.x is None else np.array(res.x, dtype=float)
        ok = solution_ok(res.info.status_val, x)
        if ok:
            self._x_prev = x
            uu = np.clip(self._inputs(x), self._lower, self._upper)
            y = x[self._iy:self._iy + self.tf]
        else:
            uu = np.full(self.tf, np.nan)
            y = np.full(self.tf, np.nan)
        return QPSolution(uu, y, str(res.info.status), ok, int(res.info.iter), time.perf_counter() - t0)


class LiftedOP(_LiftedBase):
    """Method 1: min ||y - r||^2 + lam ||(I - Pi) g||^2 s.t. H g = v, Pi = H-hat^+ H-hat."""

    def __init__(self, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None) -> None:
        b, c = model.blocks, model.cfg
        super().__init__(b.tf, settings)
        Hh = b.hhat
        ng, tf = b.columns, b.tf
        Pi = pinv_rows(Hh, c.pinv_rtol) @ Hh
        IminusPi = np.eye(ng) - Pi
        IminusPi = 0.5 * (IminusPi + IminusPi.T)
        self._iu, self._iy = ng, ng + tf
        P = sp.block_diag([sp.csc_matrix(2.0 * c.lam * IminusPi), sp.csc_matrix((tf, tf)),
                           2.0 * sp.identity(tf)], format="csc")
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
        l = np.zeros(A.shape[0])
        u = np.zeros(A.shape[0])
        l[self._box], u[self._box] = lower, upper
        self._lower, self._upper = np.asarray(lower, float), np.asarray(upper, float)
        self._setup(P, A, l, u)

    def solve(self, p: np.ndarray, r: np.ndarray, warm_u: np.ndarray | None = None) -> QPSolution:
        t0 = time.perf_counter()
        self._l[:self._nk] = p
        self._u[:self._nk] = p
        q = np.zeros(self._iy + self.tf)
        q[self._iy:] = -2.0 * r
        return self._run(q, t0)


class LiftedIV(_LiftedBase):
    """Eq. ivorig: min ||y - r||^2 s.t. H-hat H-hat' g_hat = v-hat, Y_f H-hat' g_hat = y."""

    def __init__(self, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None) -> None:
        b = model.blocks
        super().__init__(b.tf, settings)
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
        l = np.zeros(A.shape[0])
        u = np.zeros(A.shape[0])
        l[self._box], u[self._box] = lower, upper
        self._lower, self._upper = np.asarray(lower, float), np.asarray(upper, float)
        self._setup(P, A, l, u)

    def solve(self, p: np.ndarray, r: np.ndarray, warm_u: np.ndarray | None = None) -> QPSolution:
        t0 = time.perf_counter()
        self._l[:self._nk] = p
        self._u[:self._nk] = p
        q = np.zeros(self._iy + self.tf)
        q[self._iy:] = -2.0 * r
        return self._run(q, t0)


class LiftedBL(_LiftedBase):
    """Eq. bilevel with the causal disturbance feedback K of eq. Kmatrix (uncertainty set zero).

    K is strictly lower block-triangular: u_i may depend on w_j only for j < i.
    Its entries multiply the forecast, so those A entries are updated each step.
    """

    def __init__(self, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
                 settings: OsqpConfig | None = None) -> None:
        b, c = model.blocks, model.cfg
        super().__init__(b.tf, settings)
        tf, tini, nw = b.tf, b.tini, b.nw
        M, H = kkt_matrix(b, c.eps_g_value)
        ng, nh = b.columns, H.shape[0]
        # K entries: (i, j, ch) with j < i.
        kij = [(i, j, ch) for i in range(tf) for j in range(i) for ch in range(nw)]
        nK = len(kij)
        self._kij = np.array(kij, dtype=int).reshape(-1, 3)
        i_g, i_k, i_ub, i_K, i_y = 0, ng, ng + nh, ng + nh + tf, ng + nh + tf + nK
        n = i_y + tf
        self._iu, self._iy, self._iK = i_ub, i_y, i_K
        reg = c.bl_reg
        P = sp.diags(np.r_[np.full(i_y, 2.0 * reg), np.full(tf, 2.0)], format="csc")
        # Rows: [KKT stationarity (ng); H g = b (nh); Y_f g - y = 0 (tf); box on u (tf)].
        r_stat, r_H, r_y, r_box = 0, ng, ng + nh, ng + nh + tf
        i_uf = tini * (1 + nw)  # Uf rows inside H = [Up; Wp; Uf; Wf]
        parts_r, parts_c, parts_v = [], [], []

        def add_dense(r0: int, c0: int, D: np.ndarray) -> None:
            rr, cc = np.nonzero(np.ones_like(D, dtype=bool))
            parts_r.append(rr + r0)
            parts_c.append(cc + c0)
            parts_v.append(D.ravel())

        add_dense(r_stat, i_g, M[:ng, :ng])
        add_dense(r_stat, i_k, M[:ng, ng:])
        add_dense(r_H, i_g, H)
        add_dense(r_y, i_g, b.Yf)
        eye = np.arange(tf)
        parts_r += [r_H + i_uf + eye, r_y + eye, r_box + eye]
        parts_c += [i_ub + eye, i_y + eye, i_ub + eye]
        parts_v += [-np.ones(tf), -np.ones(tf), np.ones(tf)]
        # K w_f terms, placeholder values 1 (kept structural, overwritten each step).
        kk = np.arange(nK)
        rows_i = self._kij[:, 0]
        parts_r += [r_H + i_uf + rows_i, r_box + rows_i]
        parts_c += [i_K + kk, i_K + kk]
        parts_v += [np.ones(nK), np.ones(nK)]
        A = sp.csc_matrix((np.concatenate(parts_v), (np.concatenate(parts_r), np.concatenate(parts_c))),
                          shape=(r_box + tf, n))
        A.sum_duplicates()
        A.sort_indices()
        # Index of each K entry in A.data: column i_K + kk holds exactly two rows.
        self._ax_eq = A.indptr[i_K + kk]  # row r_H + ... comes first (smaller row index)
        self._ax_box = A.indptr[i_K + kk] + 1
        self._ax_idx = np.r_[self._ax_eq, self._ax_box]
        self._A = A
        self._ng, self._nh, self._tini, self._nw = ng, nh, tini, nw
        self._Yp = b.Yp
        self._r_H, self._i_uf, self._r_box = r_H, i_uf, r_box
        self._box = slice(r_box, r_box + tf)
        l = np.zeros(A.shape[0])
        u = np.zeros(A.shape[0])
        l[self._box], u[self._box] = lower, upper
        self._lower, self._upper = np.asarray(lower, float), np.asarray(upper, float)
        self._w_f = np.zeros((tf, nw))
        self._setup(P, A, l, u)

    def solve(self, p: np.ndarray, r: np.ndarray, warm_u: np.ndarray | None = None) -> QPSolution:
        t0 = time.perf_counter()
        tini, nw, tf, ng = self._tini, self._nw, self.tf, self._ng
        u_ini = p[:tini]
        w_ini = p[tini:tini + tini * nw]
        y_ini = p[tini + tini * nw:tini + tini * nw + tini]
        w_f = p[tini + tini * nw + tini:]
        rhs_stat = self._Yp.T @ y_ini
        rhs_H = np.concatenate([u_ini, w_ini, np.zeros(tf), w_f])
        for vec in (self._l, self._u):
            vec[:ng] = rhs_stat
            vec[ng:ng + self._nh] = rhs_H
        self._w_f = w_f.reshape(tf, nw)
        wv = self._w_f[self._kij[:, 1], self._kij[:, 2]]
        self._solver.update(Ax=np.r_[-wv, wv], Ax_idx=self._ax_idx)
        q = np.zeros(self._iy + tf)
        q[self._iy:] = -2.0 * r
        return self._run(q, t0)

    def _inputs(self, x: np.ndarray) -> np.ndarray:
        """u = u_bar + K w_f."""
        u = x[self._iu:self._iu + self.tf].copy()
        K = x[self._iK:self._iK + self._kij.shape[0]]
        wv = self._w_f[self._kij[:, 1], self._kij[:, 2]]
        np.add.at(u, self._kij[:, 0], K * wv)
        return u

    def K_matrix(self, x: np.ndarray | None = None) -> np.ndarray:
        """K as a (tf, tf * nw) matrix from a solution (strictly lower block-triangular)."""
        x = self._x_prev if x is None else x
        K = np.zeros((self.tf, self.tf * self._nw))
        vals = x[self._iK:self._iK + self._kij.shape[0]]
        K[self._kij[:, 0], self._kij[:, 1] * self._nw + self._kij[:, 2]] = vals
        return K


def lifted_qp(method: str, model: "DataModel", lower: np.ndarray, upper: np.ndarray,
              settings: OsqpConfig | None = None):
    """The lifted QP of a DeePC method."""
    cls = {"op": LiftedOP, "iv": LiftedIV, "bl": LiftedBL}.get(method)
    if cls is None:
        raise ValueError(f"no lifted form for method {method!r}: expected one of op, iv, bl")
    return cls(model, lower, upper, settings)
