# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Instrumental-variable DeePC (paper eq. ivorig and its reshaped form eq. iv2b).

The constraints H-hat H-hat' g-hat = v-hat, Y_f H-hat' g-hat = y of eq. ivorig
eliminate g-hat into the linear multi-step predictor y = Y_f H-hat^+ v-hat
(eq. iv2b): one least-squares fit per future step on the multi-step regressor
v-hat, i.e. a multi-step ARX.
"""
from __future__ import annotations

import numpy as np

from deepc_ros.control.hankel import DataBlocks
from deepc_ros.control.predictor import LinearPredictor, pinv_rows, split_columns

__all__ = [
    "iv_gain", "iv_predictor",
]


def iv_gain(blocks: DataBlocks, rtol: float = 1e-10) -> np.ndarray:
    """The IV gain Y_f H-hat^+ of eq. iv2b, a map over v-hat = [u_ini; w_ini; y_ini; u; w_f].

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    rtol : float, optional
        Relative singular-value cut-off of the pseudo-inverse.

    Returns
    -------
    numpy.ndarray
        Shape (tf, rows of H-hat).
    """
    return blocks.Yf @ pinv_rows(blocks.hhat, rtol)


def iv_predictor(blocks: DataBlocks, rtol: float = 1e-10,
                 gain: np.ndarray | None = None) -> LinearPredictor:
    """IV DeePC, eq. iv2b, as y = F p + G u.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    rtol : float, optional
        Relative cut-off of the pseudo-inverse (unused when ``gain`` is given).
    gain : numpy.ndarray or None, optional
        A precomputed :func:`iv_gain` (shared between methods).

    Returns
    -------
    LinearPredictor
        The IV predictor.
    """
    K = iv_gain(blocks, rtol) if gain is None else gain
    F, G = split_columns(K, blocks.tini, blocks.tf, blocks.nw, blocks.nu, blocks.ny)
    return LinearPredictor("iv", F, G, meta={"gain": K})
