# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Bi-level DeePC (paper eq. bilevel - Kmatrix, after Lian and Jones).

The inner problem identifies g from the past outputs,

    min_g 1/2 ||Y_p g - y_ini||^2 + eps_g/2 ||g||^2   s.t.  H g = b,
    H = [U_p; W_p; U_f; W_f],  b = [u_ini; w_ini; u; w_f],

whose KKT system is M [g; kappa] = [Y_p' y_ini; b] with
M = [[Y_p'Y_p + eps_g I, H'], [H, 0]] (eq. bilevel, last two lines), and the
outer problem tracks the reference with y = Y_f g. eps_g = Tini^2 tr(Sigma_v)
(eq. bleps). With the paper's perfect forecast the uncertainty set is zero,
u = u_bar, and the disturbance-feedback gain K of eq. Kmatrix is redundant with
u_bar: the condensed form drops it (the lifted form in lifted.py keeps it).

Condensed form: [g; kappa] = Zp p + Zu u is affine in the known vector and
the inputs, computed once by block elimination of M (_solve_kkt_blocks: O(ng nh^2), no
(ng + nh)^2 matrix; a dense factorisation of M only for eps_g = 0); the paper's 1e-10
quadratic cost on g, kappa and u_bar becomes fixed quadratic terms in u.
"""
from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

from deepc_ros.control.hankel import DataBlocks, known_length
from deepc_ros.control.predictor import LinearPredictor

__all__ = [
    "kkt_matrix", "bl_maps", "bl_predictor",
]


def kkt_matrix(blocks: DataBlocks, eps_g: float) -> tuple[np.ndarray, np.ndarray]:
    """KKT matrix M of the inner problem of eq. bilevel and its constraint matrix H.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    eps_g : float
        Inner regularisation eps_g (eq. bleps).

    Returns
    -------
    tuple of numpy.ndarray
        M = [[Y_p'Y_p + eps_g I, H'], [H, 0]] and H = [U_p; W_p; U_f; W_f].
    """
    H = np.vstack([blocks.Up, blocks.Wp, blocks.Uf, blocks.Wf])
    ng, nh = blocks.columns, H.shape[0]
    M = np.zeros((ng + nh, ng + nh))
    M[:ng, :ng] = blocks.Yp.T @ blocks.Yp + eps_g * np.eye(ng)
    M[:ng, ng:] = H.T
    M[ng:, :ng] = H
    return M, H


def _solve_kkt(M: np.ndarray, R: np.ndarray) -> np.ndarray:
    """M^-1 R; the minimum-norm least-squares solution where M is singular (eps_g = 0)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", scipy.linalg.LinAlgWarning)
        try:
            X = scipy.linalg.solve(M, R, assume_a="sym")
            if np.all(np.isfinite(X)):
                return X
        except (np.linalg.LinAlgError, scipy.linalg.LinAlgWarning):
            pass
    return scipy.linalg.lstsq(M, R, lapack_driver="gelsd")[0]


def _solve_kkt_blocks(blocks: DataBlocks, H: np.ndarray, eps_g: float,
                      R: np.ndarray) -> np.ndarray | None:
    """M^-1 R by block elimination, without forming or factorising the (ng + nh)^2 matrix M.

    A = Y_p'Y_p + eps_g I is a rank-Tini update of eps_g I, so A^-1 X = (X - Y_p' C^-1 Y_p X) /
    eps_g with C = eps_g I + Y_p Y_p' (Tini x Tini, Woodbury), and with the Schur complement S = H
    A^-1 H' (nh x nh): kappa = S^-1 (H A^-1 R_1 - R_2), g = A^-1 (R_1 - H' kappa). O(ng nh^2)
    instead of O((ng + nh)^3): milliseconds instead of seconds at T = 2880. None where it does not
    apply (eps_g = 0, or S not positive definite): the caller then solves with M.
    """
    if eps_g <= 0:
        return None
    ng = blocks.columns
    Yp = blocks.Yp
    with warnings.catch_warnings():
        warnings.simplefilter("error", scipy.linalg.LinAlgWarning)
        try:
            C = scipy.linalg.cho_factor(eps_g * np.eye(Yp.shape[0]) + Yp @ Yp.T)

            def a_inv(X: np.ndarray) -> np.ndarray:
                return (X - Yp.T @ scipy.linalg.cho_solve(C, Yp @ X)) / eps_g

            AiHt = a_inv(H.T)
            S = scipy.linalg.cho_factor(0.5 * (H @ AiHt + (H @ AiHt).T))

            def solve(R1: np.ndarray, R2: np.ndarray) -> np.ndarray:
                AiR1 = a_inv(R1)
                kappa = scipy.linalg.cho_solve(S, H @ AiR1 - R2)
                return np.vstack([AiR1 - AiHt @ kappa, kappa])

            X = solve(R[:ng], R[ng:])
            # One step of iterative refinement, the residual R - M X computed from the blocks.
            g, kappa = X[:ng], X[ng:]
            X += solve(R[:ng] - (Yp.T @ (Yp @ g) + eps_g * g + H.T @ kappa), R[ng:] - H @ g)
        except (np.linalg.LinAlgError, scipy.linalg.LinAlgWarning):
            return None
    return X if np.all(np.isfinite(X)) else None


def bl_maps(blocks: DataBlocks, eps_g: float) -> tuple[np.ndarray, np.ndarray]:
    """The inner solution of eq. bilevel as an affine map: [g; kappa] = Zp p + Zu u.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    eps_g : float
        Inner regularisation eps_g (eq. bleps).

    Returns
    -------
    tuple of numpy.ndarray
        (Zp, Zu), the maps over p = [u_ini; w_ini; y_ini; w_f] and over u.
    """
    tini, tf, nw = blocks.tini, blocks.tf, blocks.nw
    nu, ny = blocks.nu, blocks.ny
    H = np.vstack([blocks.Up, blocks.Wp, blocks.Uf, blocks.Wf])  # as in kkt_matrix
    ng, nh = blocks.columns, H.shape[0]
    n_p = known_length(tini, tf, nw, nu, ny)
    # Right-hand side [Y_p' y_ini; u_ini; w_ini; u; w_f] written as R_p p + R_u u.
    Rp = np.zeros((ng + nh, n_p))
    Ru = np.zeros((ng + nh, tf * nu))
    tu, tw, ty, fu = tini * nu, tini * nw, tini * ny, tf * nu
    o_u, o_w, o_y, o_wf = 0, tu, tu + tw, tu + tw + ty
    Rp[:ng, o_y:o_y + ty] = blocks.Yp.T
    Rp[ng:ng + tu, o_u:o_u + tu] = np.eye(tu)
    Rp[ng + tu:ng + tu + tw, o_w:o_w + tw] = np.eye(tw)
    Ru[ng + tu + tw:ng + tu + tw + fu, :] = np.eye(fu)
    Rp[ng + tu + tw + fu:, o_wf:o_wf + tf * nw] = np.eye(tf * nw)
    R = np.hstack([Rp, Ru])
    X = _solve_kkt_blocks(blocks, H, eps_g, R)
    if X is None:
        X = _solve_kkt(kkt_matrix(blocks, eps_g)[0], R)
    return X[:, :n_p], X[:, n_p:]


def bl_predictor(blocks: DataBlocks, eps_g: float, reg: float = 1e-10) -> LinearPredictor:
    """BL DeePC, eq. bilevel with zero uncertainty set, as y = F p + G u plus quadratic terms.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    eps_g : float
        Inner regularisation eps_g (eq. bleps).
    reg : float, optional
        The paper's small quadratic cost on g, kappa and u_bar (0 leaves it out).

    Returns
    -------
    LinearPredictor
        The BL predictor (Zp, Zu, eps_g and ng in ``meta``).
    """
    Zp, Zu = bl_maps(blocks, eps_g)
    ng = blocks.columns
    F = blocks.Yf @ Zp[:ng]
    G = blocks.Yf @ Zu[:ng]
    nf = blocks.tf * blocks.nu  # the planned inputs
    terms: list[tuple[float, np.ndarray, np.ndarray]] = []
    if reg > 0:
        # ||g||^2 + ||kappa||^2 = ||Zu u + Zp p||^2, and ||u_bar||^2 = ||u||^2.
        terms = [(reg, Zu, Zp), (reg, np.eye(nf), np.zeros((nf, Zp.shape[1])))]
    return LinearPredictor("bl", F, G, reg=terms,
                           meta={"Zp": Zp, "Zu": Zu, "eps_g": eps_g, "ng": ng})
