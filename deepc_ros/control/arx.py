# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""ARX model and ARX-MPC predictor (paper eq. refmpc, eq. arx1 - arxBook).

    y_{t+1} = sum_{i=1}^{na} a_i y_{t+1-i} + sum_{i=0}^{nb-1} b_i u_{t-i}
              + sum_{i=0}^{nb-1} c_i' w_{t-i}

identified by least squares on the normalised identification data (eq.
arxBook: theta = Phi^+ Y; no constant term, as MATLAB's arx with default
settings). With na = nb = Tini the regressor at step k uses exactly the window
of eq. refmpc: y_{k-Tini+1..k}, u_{k-Tini+1..k}, w_{k-Tini+1..k}.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepc_ros.control.hankel import known_length
from deepc_ros.control.predictor import LinearPredictor

__all__ = [
    "ArxModel", "regressors", "fit_arx", "arx_predictor", "MimoArxModel", "fit_arx_mimo",
]


@dataclass(frozen=True)
class ArxModel:
    """ARX coefficients of eq. arx1 (normalised units).

    Attributes
    ----------
    a : numpy.ndarray
        Output coefficients a_1..a_na, shape (na,).
    b : numpy.ndarray
        Input coefficients b_0..b_{nb-1}, shape (nb,).
    c : numpy.ndarray
        Disturbance coefficients c_0..c_{nb-1}, shape (nb, nw).
    const : float
        Constant term (0 without one, as in the paper).
    """

    a: np.ndarray  # (na,)
    b: np.ndarray  # (nb,)
    c: np.ndarray  # (nb, nw)
    const: float = 0.0

    @property
    def na(self) -> int:
        return int(self.a.shape[0])

    @property
    def nb(self) -> int:
        return int(self.b.shape[0])

    def poles(self) -> np.ndarray:
        """The model's poles: roots of z^na - a_1 z^(na-1) - ... - a_na.

        Returns
        -------
        numpy.ndarray
            The na (complex) poles.
        """
        return np.roots(np.concatenate([[1.0], -self.a]))


def regressors(u: np.ndarray, w: np.ndarray, y: np.ndarray, na: int, nb: int) -> tuple[np.ndarray,
                                                                                       np.ndarray]:
    """Regressor matrix and targets (Phi, Y) of eq. arxBook.

    Parameters
    ----------
    u : numpy.ndarray
        Input for t = 0..T-1, shape (T,).
    w : numpy.ndarray
        Disturbances for t = 0..T-1, shape (T,) or (T, nw).
    y : numpy.ndarray
        Output for t = 0..T, shape (T + 1,).
    na, nb : int
        Output and input orders.

    Returns
    -------
    tuple of numpy.ndarray
        Phi (one row per usable t) and Y = y_{t+1} of those rows.
    """
    T = u.shape[0]
    w = w.reshape(T, -1)
    start = max(na, nb) - 1
    rows = []
    for t in range(start, T):
        rows.append(np.concatenate([y[t - na + 1:t + 1][::-1], u[t - nb + 1:t + 1][::-1],
                                    w[t - nb + 1:t + 1][::-1].ravel()]))
    return np.array(rows), y[start + 1:T + 1]


def fit_arx(u: np.ndarray, w: np.ndarray, y: np.ndarray, na: int, nb: int,
            constant: bool = False) -> ArxModel:
    """Least-squares ARX fit, theta = Phi^+ Y (eq. arxBook).

    Parameters
    ----------
    u : numpy.ndarray
        Input, shape (T,).
    w : numpy.ndarray
        Disturbances, shape (T,) or (T, nw).
    y : numpy.ndarray
        Output, one sample more than u: shape (T + 1,).
    na, nb : int
        Output and input orders.
    constant : bool, optional
        Fit a constant term too (the offset-free/affine option).

    Returns
    -------
    ArxModel
        The fitted coefficients.

    Raises
    ------
    ValueError
        If y does not have len(u) + 1 samples or there are fewer rows than parameters.
    """
    u = np.asarray(u, float)
    y = np.asarray(y, float)
    w = np.asarray(w, float).reshape(u.shape[0], -1)
    if y.shape[0] != u.shape[0] + 1:
        raise ValueError(f"y has {y.shape[0]} samples: expected len(u) + 1 = {u.shape[0] + 1}")
    Phi, Y = regressors(u, w, y, na, nb)
    if constant:
        Phi = np.hstack([Phi, np.ones((Phi.shape[0], 1))])
    if Phi.shape[0] < Phi.shape[1]:
        raise ValueError(f"{Phi.shape[0]} regression rows for {Phi.shape[1]} ARX parameters: "
                         "too few data")
    theta = np.linalg.lstsq(Phi, Y, rcond=None)[0]
    nw = w.shape[1]
    a, b = theta[:na], theta[na:na + nb]
    c = theta[na + nb:na + nb + nb * nw].reshape(nb, nw)
    return ArxModel(a, b, c, float(theta[-1]) if constant else 0.0)


def arx_predictor(model: ArxModel | MimoArxModel, tini: int, tf: int,
                  nw: int = 2) -> LinearPredictor:
    """Iterate the ARX model over the horizon into y = F p + G u (eq. refmpc).

    Each output is tracked as a row vector of coefficients over [p; u];
    p = [u_ini; w_ini; y_ini; w_f] as in hankel.py (time-major for several channels).

    Parameters
    ----------
    model : ArxModel or MimoArxModel
        A model without constant term (a MimoArxModel: several inputs and outputs).
    tini, tf : int
        Past window and horizon; Tini >= na and Tini >= nb - 1.
    nw : int, optional
        Number of disturbance channels.

    Returns
    -------
    LinearPredictor
        The ARX-MPC predictor (name "arx", the model in ``meta["model"]``).

    Raises
    ------
    ValueError
        If the model has a constant term or orders the window cannot hold.
    """
    if isinstance(model, MimoArxModel):
        return _mimo_arx_predictor(model, tini, tf)
    if model.const != 0.0:
        raise ValueError("arx_predictor takes a model without constant term (the predictor "
                         "has no offset)")
    if model.na > tini or model.nb > tini + 1:
        raise ValueError(f"ARX orders na={model.na}, nb={model.nb} need Tini >= na and Tini >= nb "
                         f"- 1 (Tini={tini})")
    n_p = known_length(tini, tf, nw)
    n = n_p + tf
    o_u, o_w, o_y, o_wf, o_fu = 0, tini, tini + tini * nw, tini + tini * nw + tini, n_p

    def unit(i: int) -> np.ndarray:
        e = np.zeros(n)
        e[i] = 1.0
        return e

    def u_at(t: int) -> np.ndarray:  # t relative to k
        return unit(o_u + tini + t) if t < 0 else unit(o_fu + t)

    def w_at(t: int, ch: int) -> np.ndarray:
        return unit(o_w + (tini + t) * nw + ch) if t < 0 else unit(o_wf + t * nw + ch)

    ys: dict[int, np.ndarray] = {t: unit(o_y + tini - 1 + t) for t in range(-tini + 1, 1)}
    for j in range(tf):  # predict y_{k+1+j}
        t = j  # input time paired with output t+1
        row = np.zeros(n)
        for i in range(model.na):
            row += model.a[i] * ys[t - i]
        for i in range(model.nb):
            row += model.b[i] * u_at(t - i)
            for ch in range(nw):
                row += model.c[i, ch] * w_at(t - i, ch)
        ys[t + 1] = row
    rows = np.array([ys[t] for t in range(1, tf + 1)])
    F = rows[:, :n_p]
    G = rows[:, o_fu:o_fu + tf]
    return LinearPredictor("arx", F, G, meta={"model": model})


@dataclass(frozen=True)
class MimoArxModel:
    """ARX coefficients of eq. arx1 for several inputs and outputs (normalised units).

    y_{t+1} = sum_i A_i y_{t+1-i} + sum_i (B_i u_{t-i} + C_i w_{t-i}), one least-squares fit
    per output channel on the regressors of every channel (eq. arxBook).

    Attributes
    ----------
    a : numpy.ndarray
        Output coefficients A_1..A_na, shape (na, ny, ny).
    b : numpy.ndarray
        Input coefficients B_0..B_{nb-1}, shape (nb, ny, nu).
    c : numpy.ndarray
        Disturbance coefficients C_0..C_{nb-1}, shape (nb, ny, nw).
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    @property
    def na(self) -> int:
        return int(self.a.shape[0])

    @property
    def nb(self) -> int:
        return int(self.b.shape[0])


def fit_arx_mimo(u: np.ndarray, w: np.ndarray, y: np.ndarray, na: int, nb: int) -> MimoArxModel:
    """Least-squares multi-output ARX fit, theta = Phi^+ Y (eq. arxBook, one column per output).

    Parameters
    ----------
    u : numpy.ndarray
        Inputs, shape (T, nu).
    w : numpy.ndarray
        Disturbances, shape (T, nw).
    y : numpy.ndarray
        Outputs, one sample more than u: shape (T + 1, ny).

    na, nb : int
        Output and input orders.

    Returns
    -------
    MimoArxModel
        The fitted coefficients.

    Raises
    ------
    ValueError
        If y does not have len(u) + 1 samples or there are fewer rows than parameters.
    """
    u = np.asarray(u, float)
    T = u.shape[0]
    u = u.reshape(T, -1)
    w = np.asarray(w, float).reshape(T, -1)
    y = np.asarray(y, float)
    y = y.reshape(y.shape[0], -1)
    if y.shape[0] != T + 1:
        raise ValueError(f"y has {y.shape[0]} samples: expected len(u) + 1 = {T + 1}")
    nu, nw, ny = u.shape[1], w.shape[1], y.shape[1]
    start = max(na, nb) - 1
    rows = [np.concatenate([y[t - na + 1:t + 1][::-1].ravel(), u[t - nb + 1:t + 1][::-1].ravel(),
                            w[t - nb + 1:t + 1][::-1].ravel()]) for t in range(start, T)]
    Phi, Y = np.array(rows), y[start + 1:T + 1]
    if Phi.shape[0] < Phi.shape[1]:
        raise ValueError(f"{Phi.shape[0]} regression rows for {Phi.shape[1]} ARX parameters: "
                         "too few data")
    theta = np.linalg.lstsq(Phi, Y, rcond=None)[0]  # (regressors, ny)
    a = theta[:na * ny].reshape(na, ny, ny).transpose(0, 2, 1)
    b = theta[na * ny:na * ny + nb * nu].reshape(nb, nu, ny).transpose(0, 2, 1)
    c = theta[na * ny + nb * nu:].reshape(nb, nw, ny).transpose(0, 2, 1)
    return MimoArxModel(a, b, c)


def _mimo_arx_predictor(model: MimoArxModel, tini: int, tf: int) -> LinearPredictor:
    """:func:`arx_predictor` of a MimoArxModel: every output a block of coefficient rows."""
    if model.na > tini or model.nb > tini + 1:
        raise ValueError(f"ARX orders na={model.na}, nb={model.nb} need Tini >= na and Tini >= nb "
                         f"- 1 (Tini={tini})")
    ny, nu, nw = model.b.shape[1], model.b.shape[2], model.c.shape[2]
    n_p = known_length(tini, tf, nw, nu, ny)
    n = n_p + tf * nu
    o_u, o_w = 0, tini * nu
    o_y = o_w + tini * nw
    o_wf = o_y + tini * ny
    eye = np.eye(n)

    def u_at(t: int) -> np.ndarray:  # (nu, n), t relative to k
        i0 = o_u + (tini + t) * nu if t < 0 else n_p + t * nu
        return eye[i0:i0 + nu]

    def w_at(t: int) -> np.ndarray:
        i0 = o_w + (tini + t) * nw if t < 0 else o_wf + t * nw
        return eye[i0:i0 + nw]

    ys = {t: eye[o_y + (tini - 1 + t) * ny:o_y + (tini + t) * ny] for t in range(-tini + 1, 1)}
    for t in range(tf):
        row = np.zeros((ny, n))
        for i in range(model.na):
            row += model.a[i] @ ys[t - i]
        for i in range(model.nb):
            row += model.b[i] @ u_at(t - i) + model.c[i] @ w_at(t - i)
        ys[t + 1] = row
    rows = np.vstack([ys[t] for t in range(1, tf + 1)])
    return LinearPredictor("arx", rows[:, :n_p], rows[:, n_p:], meta={"model": model})
