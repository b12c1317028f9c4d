# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The offered offset variants: a constant column and the offset-free disturbance estimate.

The paper (Sec. IV) sees a steady-state offset of OP and IV DeePC under the internal gains (an
unobserved, biased input noise, eq. buildEq with w_3 hidden) and none for BL and ARX, and has no
explanation. This module holds what the study (montecarlo.py) needs to answer that:

* **Offered variants** (ControllerConfig fields, default off):

  - ``affine``: a constant column in the data. DeePC: the row 1' appended to H-hat (and to H of
    eq. bilevel) with the entry 1 appended to v-hat, i.e. the affine constraint 1'g = 1; ARX: a
    constant term in eq. arxBook. The predictor becomes y = F p + G u + c.
  - ``offset_free``: the disturbance estimate d_k = y_k - yhat_{k|k-1} (the one-step prediction
    error of the method's own predictor, filtered with gain ``offset_filter``) added to every
    predicted output, y = F p + G u + c + 1 d_k. Both enter the condensed QP (qp.py) as a shift
    of the reference, r - c - 1 d_k, so the Hessian is unchanged.

The measurement of the offset and the experiment knobs of the offset study are in
``deepc_ros.studies.offset``.
"""
from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from deepc_ros.config import OsqpConfig
from deepc_ros.control.arx import arx_predictor, fit_arx
from deepc_ros.control.bilevel import _solve_kkt
from deepc_ros.control.hankel import DataBlocks, known_length
from deepc_ros.control.predictor import LinearPredictor, pinv_rows, split_columns
from deepc_ros.control.qp import CondensedQP, QPSolution

if TYPE_CHECKING:
    from deepc_ros.control.model import DataModel

__all__ = [
    "affine_arx", "affine_iv_gain", "affine_iv", "affine_op", "affine_bl", "OffsetQP",
]


# -- affine predictors (constant column) ---------------------------------------------------------

def affine_arx(model: DataModel) -> tuple[LinearPredictor, np.ndarray]:
    """ARX with a constant term (eq. arxBook with a column of ones in Phi): y = F p + G u + c.

    The constant enters every step of the recursion: c_{j+1} = const + sum_i a_i c_{j-i}.

    Parameters
    ----------
    model : DataModel
        The identification data.

    Returns
    -------
    tuple
        (LinearPredictor, c): the predictor of y - c and the constant c over the horizon, shape
        (tf,).
    """
    c = model.cfg
    arx = fit_arx(model.un, model.wn, model.yn, c.tini, c.tini, constant=True)
    pred = arx_predictor(replace(arx, const=0.0), c.tini, c.tf, model.blocks.nw)
    const = np.zeros(c.tf + arx.na)  # leading na zeros: the measured past carries no constant
    for j in range(c.tf):
        const[arx.na + j] = arx.const + sum(arx.a[i] * const[arx.na + j - 1 - i]
                                            for i in range(arx.na))
    pred.meta["model"] = arx
    return pred, const[arx.na:]


def affine_iv_gain(blocks: DataBlocks, rtol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Y_f [H-hat; 1']^+ split into the gain over v-hat and the constant; also [H-hat; 1'].

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    rtol : float
        Relative cut-off of the pseudo-inverse.

    Returns
    -------
    tuple of numpy.ndarray
        (gain over v-hat, constant over the horizon, augmented H-hat).
    """
    hh = np.vstack([blocks.hhat, np.ones((1, blocks.columns))])
    K = blocks.Yf @ pinv_rows(hh, rtol)
    return K[:, :-1], K[:, -1], hh


def affine_iv(model: DataModel) -> tuple[LinearPredictor, np.ndarray]:
    """Eq. iv2b with the constraint 1'g = 1: y = Y_f [H-hat; 1']^+ [v-hat; 1].

    Parameters
    ----------
    model : DataModel
        The identification data.

    Returns
    -------
    tuple
        (LinearPredictor, c): the predictor of y - c and the constant c over the horizon, shape
        (tf,).
    """
    b = model.blocks
    K, const, _ = affine_iv_gain(b, model.cfg.pinv_rtol)
    F, G = split_columns(K, b.tini, b.tf, b.nw)
    return LinearPredictor("iv", F, G, meta={"gain": K, "affine": True}), const


def affine_op(model: DataModel) -> tuple[LinearPredictor, np.ndarray]:
    """Method 1 with 1'g = 1 in H g = v: the affine IV predictor under projection.py's weight W.

    W = (I + Y_f (I - Pi) Y_f' / lam)^-1 with Pi the projector of the augmented H-hat.

    Parameters
    ----------
    model : DataModel
        The identification data.

    Returns
    -------
    tuple
        (LinearPredictor, c): the predictor of y - c and the constant c over the horizon, shape
        (tf,).
    """
    b = model.blocks
    K, const, hh = affine_iv_gain(b, model.cfg.pinv_rtol)
    Kfull = np.hstack([K, const[:, None]])
    resid = b.Yf @ b.Yf.T - Kfull @ (hh @ b.Yf.T)
    W = np.linalg.inv(np.eye(b.tf) + 0.5 * (resid + resid.T) / model.cfg.lam)
    F, G = split_columns(K, b.tini, b.tf, b.nw)

    def plan_output(p: np.ndarray, u: np.ndarray, r: np.ndarray) -> np.ndarray:
        return r + W @ (F @ p + G @ u - r)  # r arrives already shifted by the constant (OffsetQP)

    return LinearPredictor("op", F, G, W=W, plan_output=plan_output,
                           meta={"gain": K, "affine": True}), const


def affine_bl(model: DataModel) -> tuple[LinearPredictor, np.ndarray]:
    """Eq. bilevel with the row 1' appended to H and 1 to its right-hand side.

    That is 1'g = 1 in the inner problem, condensed as in bilevel.py: [g; kappa] = Zp p + Zu u + z1.

    The paper's 1e-10 terms act on Zp p + Zu u (their constant part z1 is left out: at weight 1e-10
    it moves the optimum by far less than the solver tolerance).

    Parameters
    ----------
    model : DataModel
        The identification data.

    Returns
    -------
    tuple
        (LinearPredictor, c): the predictor of y - c and the constant c over the horizon, shape
        (tf,).
    """
    b, c = model.blocks, model.cfg
    tini, tf, nw = b.tini, b.tf, b.nw
    H = np.vstack([b.Up, b.Wp, b.Uf, b.Wf, np.ones((1, b.columns))])
    ng, nh = b.columns, H.shape[0]
    M = np.zeros((ng + nh, ng + nh))
    M[:ng, :ng] = b.Yp.T @ b.Yp + c.eps_g_value * np.eye(ng)
    M[:ng, ng:] = H.T
    M[ng:, :ng] = H
    n_p = known_length(tini, tf, nw)
    R = np.zeros((ng + nh, n_p + tf + 1))
    o_y, o_wf = tini + tini * nw, tini + tini * nw + tini
    R[:ng, o_y:o_y + tini] = b.Yp.T
    R[ng:ng + tini, 0:tini] = np.eye(tini)
    R[ng + tini:ng + tini + tini * nw, tini:tini + tini * nw] = np.eye(tini * nw)
    R[ng + tini + tini * nw:ng + tini + tini * nw + tf, n_p:n_p + tf] = np.eye(tf)
    R[ng + tini + tini * nw + tf:ng + nh - 1, o_wf:o_wf + tf * nw] = np.eye(tf * nw)
    R[ng + nh - 1, -1] = 1.0
    X = _solve_kkt(M, R)
    Zp, Zu, z1 = X[:, :n_p], X[:, n_p:n_p + tf], X[:, -1]
    terms = [(c.bl_reg, Zu, Zp), (c.bl_reg, np.eye(tf),
                                  np.zeros((tf, n_p)))] if c.bl_reg > 0 else []
    pred = LinearPredictor("bl", b.Yf @ Zp[:ng], b.Yf @ Zu[:ng], reg=terms,
                           meta={"Zp": Zp, "Zu": Zu, "z1": z1, "affine": True})
    return pred, b.Yf @ z1[:ng]


# Which builder is each method's constant-column variant: Method.affine in
# deepc_ros.control.methods.


# -- the QP with a constant and a disturbance estimate -------------------------------------------

class _ShiftedPredictor:
    """What the controller's fallback path needs: the prediction including c and d_k."""

    def __init__(self, qp: "OffsetQP") -> None:
        self._qp = qp

    def predict(self, p: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self._qp.base.predict(p, u) + self._qp.c + self._qp.d


class OffsetQP:
    """The condensed QP (qp.py) of y = F p + G u + c + 1 d_k, as a shift of the reference.

    ``estimate`` turns on the offset-free augmentation: at step k, with the known vector p_{k-1}
    and the inputs of the step before (the applied u_{k-1}, read from u_ini of p_k, then the rest
    of the previous plan), yhat_{k|k-1} = (F p_{k-1} + G u + c)_0 and
    d_k = d_{k-1} + gain (y_k - yhat_{k|k-1} - d_{k-1}). A gap in the history (the method was not
    the active one at step k-1) resets d to 0.

    Parameters
    ----------
    base : LinearPredictor
        Predictor of y - c.
    c : numpy.ndarray or None
        Constant over the horizon (None: zero).
    lower, upper : numpy.ndarray
        Normalised input bounds over the horizon.
    tini, nw : int
        Past window and number of disturbance channels (the layout of p).
    estimate : bool, optional
        Estimate the disturbance d_k (offset-free) each step.
    gain : float, optional
        Filter gain of the estimate.
    settings : OsqpConfig or None, optional
        OSQP settings; None uses the defaults.
    """

    def __init__(self, base: LinearPredictor, c: np.ndarray | None, lower: np.ndarray,
                 upper: np.ndarray,
                 tini: int, nw: int, estimate: bool = False, gain: float = 1.0,
                 settings: OsqpConfig | None = None) -> None:
        self.base = base
        self.inner = CondensedQP(base, lower, upper, settings)
        self.tf = base.tf
        self.c = np.zeros(self.tf) if c is None else np.asarray(c, float)
        self.tini, self.nw = tini, nw
        self.estimate, self.gain = estimate, float(gain)
        self.d = 0.0
        self._prev: tuple[np.ndarray, np.ndarray | None] | None = None
        self.predictor = _ShiftedPredictor(self)

    def set_bounds(self, lower: np.ndarray, upper: np.ndarray) -> None:
        """Change the input bounds.

        Parameters
        ----------
        lower, upper : numpy.ndarray
            Normalised box bounds over the horizon.
        """
        self.inner.set_bounds(lower, upper)

    def _continues(self, p0: np.ndarray, p: np.ndarray) -> bool:
        """Whether p is the known vector of the step after p0 (u_ini, w_ini, y_ini shifted)."""
        t, nw = self.tini, self.nw
        oy = t + t * nw
        return (np.allclose(p0[1:t], p[:t - 1], atol=1e-12, rtol=0)
                and np.allclose(p0[t + nw:oy], p[t:oy - nw], atol=1e-12, rtol=0)
                and np.allclose(p0[oy + 1:oy + t], p[oy:oy + t - 1], atol=1e-12, rtol=0))

    def update_estimate(self, p: np.ndarray) -> None:
        """Update d_k from the measurement in p (reset to 0 after a gap in the history).

        Parameters
        ----------
        p : numpy.ndarray
            Known vector of step k; its last y_ini entry is y_k.
        """
        if self._prev is None or not self._continues(self._prev[0], p):
            self.d = 0.0
            return
        p0, plan = self._prev
        u_applied = p[self.tini - 1]
        u = np.full(self.tf, u_applied) if plan is None else plan.copy()
        u[0] = u_applied
        y_hat = float(self.base.predict(p0, u)[0] + self.c[0])
        y_k = float(p[self.tini + self.tini * self.nw + self.tini - 1])
        self.d += self.gain * (y_k - y_hat - self.d)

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
        if self.estimate:
            self.update_estimate(p)
        shift = self.c + self.d
        sol = self.inner.solve(p, r - shift, warm_u)
        if sol.ok:
            sol.y = sol.y + shift
        self._prev = (np.array(p, float),
                      sol.u.copy() if sol.ok else (None if warm_u is None else warm_u.copy()))
        return sol
