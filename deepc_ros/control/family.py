# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The rest of the DeePC family: regularized DeePC (eq. deepc), SPC and gamma-DDPC, condensed.

All three reduce, like the paper's methods, to a :class:`~deepc_ros.control.predictor.
LinearPredictor` (y = F p + G u, an output weight W and fixed quadratic terms in u and p) whose
matrices have the size of the Hankel rows, never of the number of columns T - L + 1: the
condensed QP over the Tf inputs is the same size for any data length T.

Regularized DeePC (paper eq. deepc with the squared 2-norm)
-----------------------------------------------------------
    min_{u,y,g} ||y - r||^2 + lam ||g||^2   s.t.  H-hat g = v-hat,  Y_f g = y,  u in U.

Condensed form. Every g with H-hat g = v-hat is g = H-hat^+ v-hat + N z, N an orthonormal basis
of null(H-hat); H-hat^+ v-hat lies in the row space of H-hat, orthogonal to N z, so
||g||^2 = ||H-hat^+ v-hat||^2 + ||z||^2 and, with e = Y_f H-hat^+ v-hat - r,

    J = ||e + Y_f N z||^2 + lam ||z||^2 + lam v-hat' (H-hat H-hat')^+ v-hat.

Given (p, u), the optimal g is a ridge regression of the reference on the free directions of the
data: z* = -(lam I + N' Y_f' Y_f N)^-1 N' Y_f' e (Tikhonov: Hoerl and Kennard, Technometrics 12,
1970; for DeePC's 2-norm regulariser see Dorfler, Coulson and Markovsky, IEEE TAC 68, 2023).
Putting it back (Woodbury, N N' = I - Pi):

    J(u) = e' W e + lam ||C v-hat||^2,   W = (I + Y_f (I - Pi) Y_f' / lam)^-1,
    C' C = (H-hat H-hat')^+,

i.e. the SPC / IV tracking error under OP's output weight (projection.py) plus a Tikhonov term
on v-hat = [u_ini; w_ini; y_ini; u; w_f] in the metric of the data's Gram matrix; the output of
the optimum is y = Y_f g* = r + W e, as OP's. As lam -> 0 the weight W vanishes (the free columns
fit any output: the controller ignores the tracking error); as lam -> infinity W -> I but the
Tikhonov term dominates and pulls the plan to the least-norm g (a trajectory near the data mean):
unlike OP (whose regulariser ||(I - Pi) g||^2 leaves H-hat^+ v-hat unpenalised and tends to SPC),
regularized DeePC tends to SPC for no lam. In between, lam trades the two; that is the tuning
the paper's methods remove.

The 1-norm regulariser lam ||g||_1 fits the lifted QP (g = g+ - g-) but has no condensed form:
its optimal g given (p, u) is a lasso solution, piecewise affine in (p, u, r) with pieces set by
the sign pattern of g, so no fixed quadratic cost in u exists and the QP keeps the T - L + 1
entries of g. The package therefore runs the squared 2-norm only.

SPC (subspace predictive control; Favoreel, De Moor and Van Overschee, 1999)
----------------------------------------------------------------------------
The multi-step predictor fitted by least squares on the data, y = Theta v-hat,
Theta = argmin ||Y_f - Theta H-hat||_F. With the forecast w_f among the regressors this is the
predictor of eq. iv2b (van Wingerden et al. show IV DeePC reduces to it), computed here as its
own least-squares fit; OP (Method 1) tends to it as lam -> infinity (its W -> I).

gamma-DDPC (Breschi, Chiuso and Formentin, Automatica 152, 2023)
-----------------------------------------------------------------
The LQ decomposition of the scaled data [Z_p; U_f; Y_f] / sqrt(N) = L Q (Q orthonormal rows, L
lower block-triangular with blocks L_ij; Z_p = [U_p; W_p; Y_p; W_f] the rows of the known
vector p, N = T - L + 1 the columns) gives g = Q' gamma with

    p = L11 gamma_1,  u = L21 gamma_1 + L22 gamma_2,  y = L31 gamma_1 + L32 gamma_2 + L33 gamma_3,

and gamma-DDPC solves min ||y - r||^2 + beta2 ||gamma_2||^2 + beta3 ||gamma_3||^2. gamma_1 and
gamma_2 are fixed by p and u, and minimising over gamma_3 gives the output weight
W = (I + L33 L33' / beta3)^-1 (beta3 = None: gamma_3 = 0, W = I, the authors' recommended
choice, since L33 gamma_3 carries the innovation). The 1/sqrt(N) scaling makes L, and so the
meaning of beta2 and beta3, independent of the data length; L31 gamma_1 + L32 gamma_2 is the SPC
prediction.

Choosing lam without closed-loop experiments
--------------------------------------------
:func:`cv_lambda`: K-fold cross-validation (Stone, J. R. Stat. Soc. B 36, 1974; Hastie, Tibshirani
and Friedman, Elements of Statistical Learning, 2nd ed., Sec. 7.10) of the multi-step prediction
error of the ridge-regression predictor y = Y_f g, g = argmin ||H-hat g - v-hat||^2 + lam ||g||^2
(the data equations of eq. deepc in least squares), on contiguous blocks of Hankel columns with
the L - 1 columns that share samples with a held-out block left out of its training set. The
pick is the smallest error or, by default, the one-standard-error rule of the same section (the
largest lam within one standard error of the smallest error). This ridge predictor weighs lam
against the data equations, regularized DeePC against the tracking error under hard data
equations, so the chosen lam is a data-driven guess of the scale, not the closed-loop optimum;
``deepc-ros study --lambda-sweep`` measures how far it is from the best-tuned lam.
"""
from __future__ import annotations

import math

import numpy as np

from deepc_ros.config import CV_RULES  # how cv_lambda picks (ControllerConfig.reg_cv_rule)
from deepc_ros.control.hankel import DataBlocks
from deepc_ros.control.predictor import LinearPredictor, pinv_rows, split_columns
from deepc_ros.control.projection import op_weight

__all__ = [
    "CV_GRID", "regularized_predictor", "spc_gain", "spc_predictor", "lq_blocks",
    "gamma_ddpc_predictor", "cv_fold_errors", "cv_errors", "CV_RULES", "cv_lambda",
]

CV_GRID: np.ndarray = np.logspace(-4, 6, 41)
"""The candidate lambdas of :func:`cv_lambda`: 1e-4 .. 1e6, four per decade."""


def _u_columns(blocks: DataBlocks) -> np.ndarray:
    """Indices of the u entries in v-hat = [u_ini; w_ini; y_ini; u; w_f]."""
    i0 = blocks.tini * (2 + blocks.nw)
    return np.arange(i0, i0 + blocks.tf)


def regularized_predictor(blocks: DataBlocks, lam: float, rtol: float = 1e-10,
                          gain: np.ndarray | None = None) -> LinearPredictor:
    """Regularized DeePC (eq. deepc, lam ||g||^2) condensed: OP's W plus a Tikhonov term on v-hat.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    lam : float
        The weight lambda of ||g||^2 (> 0).
    rtol : float, optional
        Relative cut-off of the pseudo-inverses.
    gain : numpy.ndarray or None, optional
        A precomputed SPC / IV gain Y_f H-hat^+.

    Returns
    -------
    LinearPredictor
        J(u) = e' W e + lam ||Ku u + Kp p||^2 (module docstring); planned output r + W e.
    """
    Hh = blocks.hhat
    K = blocks.Yf @ pinv_rows(Hh, rtol) if gain is None else gain
    F, G = split_columns(K, blocks.tini, blocks.tf, blocks.nw)
    W = op_weight(blocks, K, lam)
    # (H-hat H-hat')^+ = C'C from its eigen-decomposition (rows x rows: independent of T).
    gram = Hh @ Hh.T
    s, V = np.linalg.eigh(0.5 * (gram + gram.T))
    keep = s > rtol * s.max()
    C = (V[:, keep] / np.sqrt(s[keep])).T
    Kp, Ku = split_columns(C, blocks.tini, blocks.tf, blocks.nw)

    def plan_output(p: np.ndarray, u: np.ndarray, r: np.ndarray) -> np.ndarray:
        return r + W @ (F @ p + G @ u - r)

    return LinearPredictor("reg", F, G, W=W, reg=[(float(lam), Ku, Kp)], plan_output=plan_output,
                           meta={"gain": K, "lam": float(lam)})


def spc_gain(blocks: DataBlocks, rtol: float = 1e-10) -> np.ndarray:
    """The least-squares multi-step predictor Theta = argmin ||Y_f - Theta H-hat||_F (SPC).

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    rtol : float, optional
        Relative singular-value cut-off of the least-squares solve.

    Returns
    -------
    numpy.ndarray
        Theta, shape (tf, rows of H-hat), a map over v-hat = [u_ini; w_ini; y_ini; u; w_f].
    """
    theta, *_ = np.linalg.lstsq(blocks.hhat.T, blocks.Yf.T, rcond=rtol)
    return theta.T


def spc_predictor(blocks: DataBlocks, rtol: float = 1e-10) -> LinearPredictor:
    """SPC as y = F p + G u (the least-squares multi-step predictor, no regularisation).

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    rtol : float, optional
        Relative singular-value cut-off of the least-squares solve.

    Returns
    -------
    LinearPredictor
        The SPC predictor.
    """
    theta = spc_gain(blocks, rtol)
    F, G = split_columns(theta, blocks.tini, blocks.tf, blocks.nw)
    return LinearPredictor("spc", F, G, meta={"gain": theta})


def lq_blocks(blocks: DataBlocks) -> dict[str, np.ndarray]:
    """The blocks L_ij of the LQ decomposition [Z_p; U_f; Y_f] / sqrt(N) = L Q (gamma-DDPC).

    Computed as the transpose of the QR decomposition of the data's transpose, the signs made
    so that L has a non-negative diagonal (the unique L of full-rank data).

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.

    Returns
    -------
    dict of str to numpy.ndarray
        ``"L11"`` .. ``"L33"`` (row blocks: p, u, y; column blocks likewise).
    """
    Z = np.vstack([blocks.known, blocks.Uf, blocks.Yf]) / math.sqrt(blocks.columns)
    R = np.linalg.qr(Z.T, mode="r")
    sign = np.where(np.diag(R) < 0, -1.0, 1.0)
    L = (sign[:, None] * R).T
    nk, tf = blocks.known.shape[0], blocks.tf
    cut = (slice(0, nk), slice(nk, nk + tf), slice(nk + tf, nk + 2 * tf))
    return {f"L{i + 1}{j + 1}": L[cut[i], cut[j]] for i in range(3) for j in range(i + 1)}


def gamma_ddpc_predictor(blocks: DataBlocks, beta2: float, beta3: float | None,
                         rtol: float = 1e-10) -> LinearPredictor:
    """gamma-DDPC (Breschi, Chiuso, Formentin: LQ form) as y = F p + G u with its weights.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    beta2 : float
        Weight of ||gamma_2||^2 (>= 0).
    beta3 : float or None
        Weight of ||gamma_3||^2 (> 0); None fixes gamma_3 = 0.
    rtol : float, optional
        Relative cut-off of the pseudo-inverse of L11.

    Returns
    -------
    LinearPredictor
        Prediction L31 gamma_1 + L32 gamma_2 (the SPC one), the term beta2 ||gamma_2||^2 in u and
        p, and the output weight of gamma_3 (module docstring).
    """
    L = lq_blocks(blocks)
    L11i = pinv_rows(L["L11"], rtol)
    L22i = np.linalg.inv(L["L22"])
    # gamma_1 = L11^-1 p, gamma_2 = L22^-1 (u - L21 gamma_1) = K2u u + K2p p
    K2u, K2p = L22i, -L22i @ L["L21"] @ L11i
    G = L["L32"] @ K2u
    F = L["L31"] @ L11i + L["L32"] @ K2p
    reg = [(float(beta2), K2u, K2p)] if beta2 > 0 else []
    meta = {"beta2": float(beta2), "beta3": beta3, "L": L}
    if beta3 is None:
        return LinearPredictor("gddpc", F, G, reg=reg, meta=meta)
    L33 = L["L33"]
    W = np.linalg.inv(np.eye(blocks.tf) + L33 @ L33.T / float(beta3))
    W = 0.5 * (W + W.T)

    def plan_output(p: np.ndarray, u: np.ndarray, r: np.ndarray) -> np.ndarray:
        return r + W @ (F @ p + G @ u - r)

    return LinearPredictor("gddpc", F, G, W=W, reg=reg, plan_output=plan_output, meta=meta)


def cv_fold_errors(blocks: DataBlocks, lams: np.ndarray = CV_GRID,
                   folds: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Held-out multi-step prediction errors of the ridge predictor, per fold and lambda.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    lams : numpy.ndarray, optional
        Candidate lambdas (> 0).
    folds : int, optional
        Number of contiguous blocks of Hankel columns (>= 2).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The sum of squared held-out errors, shape (folds, len(lams)), and the number of
        held-out values (columns x leads) of each fold, shape (folds,).

    Raises
    ------
    ValueError
        If a fold leaves fewer training columns than H-hat has rows (too little data for
        ``folds``; ``ControllerConfig`` checks the same for its ``reg_cv_folds``).
    """
    lams = np.asarray(lams, dtype=float)
    Hh, Yf = blocks.hhat, blocks.Yf
    n = blocks.columns
    gap = blocks.tini + blocks.tf - 1  # columns that share a sample with a neighbouring column
    edges = np.linspace(0, n, folds + 1).round().astype(int)
    sse = np.zeros((folds, lams.size))
    count = np.zeros(folds)
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        train = np.r_[0:max(a - gap, 0), min(b + gap, n):n]
        if train.size < Hh.shape[0]:
            raise ValueError(f"fold of columns {a}..{b - 1} of {n}: {train.size} training "
                             f"columns left outside it and its {gap} overlapping neighbours, "
                             f"expected >= {Hh.shape[0]} (the rows of H-hat): fewer than "
                             f"{folds} folds or more data")
        U, s, Vt = np.linalg.svd(Hh[:, train], full_matrices=False)
        A = Yf[:, train] @ Vt.T  # (tf, r)
        B = U.T @ Hh[:, a:b]  # (r, test)
        for i, lam in enumerate(lams):
            # Y_f H' (H H' + lam I)^-1 v = Y_f V diag(s / (s^2 + lam)) U' v
            pred = (A * (s / (s ** 2 + lam))) @ B
            sse[k, i] = float(np.sum((pred - Yf[:, a:b]) ** 2))
        count[k] = (b - a) * blocks.tf
    return sse, count


def cv_errors(blocks: DataBlocks, lams: np.ndarray = CV_GRID, folds: int = 5) -> np.ndarray:
    """K-fold cross-validated multi-step prediction error of the ridge predictor, per lambda.

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    lams : numpy.ndarray, optional
        Candidate lambdas (> 0).
    folds : int, optional
        Number of contiguous blocks of Hankel columns (>= 2).

    Returns
    -------
    numpy.ndarray
        Mean squared held-out error over every held-out column and lead, per lambda.

    Raises
    ------
    ValueError
        As :func:`cv_fold_errors`.
    """
    sse, count = cv_fold_errors(blocks, lams, folds)
    return sse.sum(axis=0) / count.sum()


def cv_lambda(blocks: DataBlocks, lams: np.ndarray = CV_GRID, folds: int = 5,
              rule: str = "1se") -> float:
    """Regularized DeePC's lambda from the cross-validated prediction error (:func:`cv_errors`).

    Parameters
    ----------
    blocks : DataBlocks
        Hankel blocks of the identification data.
    lams : numpy.ndarray, optional
        Candidate lambdas.
    folds : int, optional
        Number of folds.
    rule : str, optional
        ``"min"``: the lambda of the smallest error (the largest of equal minima). ``"1se"``:
        the one-standard-error rule (Hastie, Tibshirani and Friedman, Sec. 7.10): the largest
        lambda whose error is at most the smallest error plus the standard error of that
        smallest error over the folds; the ridge error is flat at small lambda on long data, and
        the rule takes the most regularised of the equally good.

    Returns
    -------
    float
        The chosen lambda.

    Raises
    ------
    ValueError
        If ``rule`` is not one of :data:`CV_RULES`, or as :func:`cv_fold_errors`.
    """
    if rule not in CV_RULES:
        raise ValueError(f"rule={rule!r}: expected one of {', '.join(CV_RULES)}")
    lams = np.asarray(lams, dtype=float)
    sse, count = cv_fold_errors(blocks, lams, folds)
    err = sse.sum(axis=0) / count.sum()
    i0 = int(np.flatnonzero(err <= err.min() * (1.0 + 1e-12))[-1])
    if rule == "min":
        return float(lams[i0])
    per_fold = sse[:, i0] / count
    se = float(per_fold.std(ddof=1) / math.sqrt(per_fold.size))
    return float(lams[np.flatnonzero(err <= err[i0] + se)[-1]])
