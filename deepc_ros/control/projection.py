# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Orthogonal-projection DeePC (paper, Method 1, after Doerfler et al.).

    min_{u,y,g} ||y - r||^2 + lam ||(I - Pi) g||^2   s.t.  H g = v,   Pi = H1^+ H1,  H1 = H-hat

Condensed form. Every g with H-hat g = v-hat is g = H-hat^+ v-hat + N z with N
an orthonormal basis of null(H-hat), and (I - Pi) g = N z. With no output
constraints z is free, and minimising over it in closed form leaves

    J(u) = e' W e,   e = Y_f H-hat^+ v-hat - r,   W = (I + Y_f (I - Pi) Y_f' / lam)^-1

(Woodbury). So OP is the IV predictor of eq. iv2b under the output weight W,
and W -> I as lam -> infinity: OP approaches IV. The output of OP's own optimum
is y = Y_f g = r + W e.
"""
from __future__ import annotations

import numpy as np

from deepc_ros.control.hankel import DataBlocks
from deepc_ros.control.instrumental import iv_gain
from deepc_ros.control.predictor import LinearPredictor, split_columns

__all__ = [
    "op_weight", "op_predictor",
]


def op_weight(blocks: DataBlocks, K: np.ndarray, lam: float) -> np.ndarray:
    """OP output weight W = (I + Y_f (I - Pi) Y_f' / lam)^-1, with Y_f Pi Y_f' = K (H-hat Y_f').

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    K : numpy.ndarray
        The IV gain Y_f H-hat^+ (:func:`deepc_ros.control.instrumental.iv_gain`).
    lam : float
        Regularisation weight lambda of eq. deepc.

    Returns
    -------
    numpy.ndarray
        W, shape (tf, tf), symmetric positive definite.
    """
    Yf = blocks.Yf
    resid = Yf @ Yf.T - K @ (blocks.hhat @ Yf.T)
    resid = 0.5 * (resid + resid.T)
    return np.linalg.inv(np.eye(Yf.shape[0]) + resid / lam)


def op_predictor(blocks: DataBlocks, lam: float, rtol: float = 1e-10,
                 gain: np.ndarray | None = None) -> LinearPredictor:
    """OP DeePC (Method 1) as the IV predictor of eq. iv2b with output weight W.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    lam : float
        Regularisation weight lambda.
    rtol : float, optional
        Relative cut-off of the pseudo-inverse (unused when ``gain`` is given).
    gain : numpy.ndarray or None, optional
        A precomputed IV gain.

    Returns
    -------
    LinearPredictor
        The OP predictor; its planned output is r + W (F p + G u - r).
    """
    K = iv_gain(blocks, rtol) if gain is None else gain
    F, G = split_columns(K, blocks.tini, blocks.tf, blocks.nw, blocks.nu, blocks.ny)
    W = op_weight(blocks, K, lam)

    def plan_output(p: np.ndarray, u: np.ndarray, r: np.ndarray) -> np.ndarray:
        return r + W @ (F @ p + G @ u - r)

    return LinearPredictor("op", F, G, W=W, plan_output=plan_output, meta={"gain": K, "lam": lam})
