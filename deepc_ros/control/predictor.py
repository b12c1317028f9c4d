# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Linear multi-step predictors: what every controller of the study reduces to.

With no output constraints, each of the four methods eliminates its auxiliary
variables (g, g-hat, kappa, the ARX recursion) into an affine map from the
known vector p = [u_ini; w_ini; y_ini; w_f] and the future inputs u to the
predicted outputs, plus a fixed quadratic cost:

    J(u) = (F p + G u - r)' W (F p + G u - r) + sum_i w_i ||Ku_i u + Kp_i p||^2

W is the identity except for the orthogonal-projection DeePC, and the extra
terms carry the bi-level method's small regularisation. The QP builder in
qp.py needs nothing else. All quantities are in normalised units.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

__all__ = [
    "LinearPredictor", "split_columns", "pinv_rows",
]


@dataclass
class LinearPredictor:
    """A multi-step linear predictor y = F p + G u and the tracking cost it defines.

    The cost is J(u) = (y - r)' W (y - r) + sum_i weight_i ||Ku_i u + Kp_i p||^2.

    Attributes
    ----------
    name : str
        Method name.
    F : numpy.ndarray
        Map of the known vector p, shape (tf, len(p)).
    G : numpy.ndarray
        Map of the planned inputs u, shape (tf, tf).
    W : numpy.ndarray or None
        Symmetric positive-definite output weight (tf, tf); None is the identity.
    reg : list of tuple
        Extra quadratic terms (weight, Ku, Kp).
    plan_output : callable or None
        ``(p, u, r) -> y``: the output of the method's own optimum when it differs from F p + G u
        (OP: r + W (F p + G u - r)); None uses :meth:`predict`.
    meta : dict
        Method-specific data (e.g. the ARX model, the BL maps).
    """

    name: str
    F: np.ndarray  # (tf, np)
    G: np.ndarray  # (tf, tf)
    W: np.ndarray | None = None  # (tf, tf) SPD output weight; None means identity
    reg: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    # Optional: the predicted output of the method's own optimum (OP: r + W (F p + G u - r)).
    plan_output: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def tf(self) -> int:
        return int(self.G.shape[0])

    def predict(self, p: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The multi-step prediction F p + G u.

        Parameters
        ----------
        p : numpy.ndarray
            Known vector [u_ini; w_ini; y_ini; w_f] (normalised).
        u : numpy.ndarray
            Planned inputs, shape (tf,).

        Returns
        -------
        numpy.ndarray
            Predicted outputs y_{k+1..k+tf}.
        """
        return self.F @ p + self.G @ u

    def planned_output(self, p: np.ndarray, u: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The output trajectory the method's optimisation plans with (y of its QP).

        Parameters
        ----------
        p : numpy.ndarray
            Known vector.
        u : numpy.ndarray
            Planned inputs, shape (tf,).
        r : numpy.ndarray
            Reference, shape (tf,).

        Returns
        -------
        numpy.ndarray
            Planned outputs, shape (tf,).
        """
        if self.plan_output is not None:
            return self.plan_output(p, u, r)
        return self.predict(p, u)

    def cost_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The condensed QP cost matrices.

        Returns
        -------
        tuple of numpy.ndarray
            (H, Qp, Qr) with J(u) = u' H u + 2 (Qp p - Qr r)' u + const.
        """
        W = np.eye(self.tf) if self.W is None else self.W
        GtW = self.G.T @ W
        H = GtW @ self.G
        Qp = GtW @ self.F
        for weight, Ku, Kp in self.reg:
            H = H + weight * (Ku.T @ Ku)
            Qp = Qp + weight * (Ku.T @ Kp)
        return 0.5 * (H + H.T), Qp, GtW

    def cost(self, p: np.ndarray, u: np.ndarray, r: np.ndarray) -> float:
        """J(u) evaluated directly (used by tests to check the QP).

        Parameters
        ----------
        p : numpy.ndarray
            Known vector.
        u : numpy.ndarray
            Planned inputs, shape (tf,).
        r : numpy.ndarray
            Reference, shape (tf,).

        Returns
        -------
        float
            The cost.
        """
        W = np.eye(self.tf) if self.W is None else self.W
        e = self.predict(p, u) - r
        j = float(e @ W @ e)
        for weight, Ku, Kp in self.reg:
            v = Ku @ u + Kp @ p
            j += weight * float(v @ v)
        return j


def split_columns(K: np.ndarray, tini: int, tf: int, nw: int, nu: int = 1,
                  ny: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Split a map over v-hat = [u_ini; w_ini; y_ini; u; w_f] into (F over p, G over u).

    Parameters
    ----------
    K : numpy.ndarray
        Map over v-hat, shape (rows, tini (nu + nw + ny) + tf (nu + nw)).
    tini, tf : int
        Past window and horizon.
    nw : int
        Number of disturbance channels.
    nu, ny : int, optional
        Number of input and output channels.

    Returns
    -------
    tuple of numpy.ndarray
        F (columns of p = [u_ini; w_ini; y_ini; w_f]) and G (columns of u).
    """
    n_u_ini, n_w_ini, n_y_ini = tini * nu, tini * nw, tini * ny
    i0 = n_u_ini + n_w_ini + n_y_ini
    G = K[:, i0:i0 + tf * nu]
    F = np.hstack([K[:, :i0], K[:, i0 + tf * nu:]])
    return F, G


def pinv_rows(Hhat: np.ndarray, rtol: float) -> np.ndarray:
    """Moore-Penrose inverse of a wide data matrix via SVD with a relative cut-off.

    A relative tolerance keeps exactly rank-deficient, noise-free data (where
    rank H-hat = m L + n < rows) as well-posed as noisy data.

    Parameters
    ----------
    Hhat : numpy.ndarray
        Data matrix.
    rtol : float
        Singular values below rtol * the largest are cut.

    Returns
    -------
    numpy.ndarray
        The pseudo-inverse, shape of Hhat transposed.
    """
    U, s, Vt = np.linalg.svd(Hhat, full_matrices=False)
    keep = s > rtol * s[0]
    return (Vt[keep].T / s[keep]) @ U[:, keep].T
