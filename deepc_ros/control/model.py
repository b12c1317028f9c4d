# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The identification data, normalised, and everything built from it once (eq. Hu, Hy, extH).

``DataModel`` is what every method's predictor and QP is built from: the normaliser of the
identification data, the block-Hankel matrices of the normalised signals (hankel.py alignment:
every input paired with the output it first moves) and, built on first use and cached, the IV
gain (eq. iv2b) and the ARX fit (eq. arxBook) that more than one method shares.
"""
from __future__ import annotations

import numpy as np

from deepc_ros.config import ConfigError
from deepc_ros.control import methods
from deepc_ros.control.arx import ArxModel, fit_arx
from deepc_ros.control.family import cv_lambda
from deepc_ros.control.hankel import DataBlocks
from deepc_ros.control.identification import (IdentificationData, Normalizer,
                                              check_persistent_excitation)
from deepc_ros.control.instrumental import iv_gain
from deepc_ros.control.predictor import LinearPredictor
from deepc_ros.control.settings import ControllerConfig

__all__ = ["DataModel"]


class DataModel:
    """Normalised identification data and everything derived from it, built once.

    Parameters
    ----------
    data : IdentificationData
        The identification experiment in physical units.
    cfg : ControllerConfig
        Window lengths, regularisation and the pseudo-inverse tolerance.

    Raises
    ------
    ConfigError
        If the data has fewer than ``cfg.min_ident_steps`` samples.
    IdentificationError
        If the input is not persistently exciting of order Tini + Tf, or a signal is constant.
    """

    def __init__(self, data: IdentificationData, cfg: ControllerConfig) -> None:
        if data.T < cfg.min_ident_steps:
            raise ConfigError(
                f"identification data has {data.T} samples: expected >= {cfg.min_ident_steps} "
                f"for Tini={cfg.tini}, Tf={cfg.tf}")
        check_persistent_excitation(data.u, cfg.depth)
        self.data = data
        self.cfg = cfg
        self.norm: Normalizer = data.normalizer()
        n = self.norm
        self.un, self.wn, self.yn = n.u(data.u), n.w(data.w), n.y(data.y)
        # z_t = y_{t+1}: every input paired with the output it first moves (hankel.py).
        self.blocks = DataBlocks.from_signals(self.un, self.wn, self.yn[1:], cfg.tini, cfg.tf)
        self._iv_gain: np.ndarray | None = None
        self._arx: ArxModel | None = None
        self._cv_lam: dict[tuple[int, str], float] = {}

    @property
    def iv_gain(self) -> np.ndarray:
        if self._iv_gain is None:
            self._iv_gain = iv_gain(self.blocks, self.cfg.pinv_rtol)
        return self._iv_gain

    @property
    def arx_model(self) -> ArxModel:
        if self._arx is None:
            self._arx = fit_arx(self.un, self.wn, self.yn, self.cfg.tini, self.cfg.tini)
        return self._arx

    @property
    def reg_lambda(self) -> float:
        """Regularized DeePC's lambda: ``cfg.reg_lam``, or cross-validated (``cfg.reg_lam_cv``).

        The cross-validation (:func:`deepc_ros.control.family.cv_lambda`) runs once per fold
        count and rule, and is cached.
        """
        c = self.cfg
        if not c.reg_lam_cv:
            return float(c.reg_lam)
        key = (int(c.reg_cv_folds), c.reg_cv_rule)
        if key not in self._cv_lam:
            self._cv_lam[key] = cv_lambda(self.blocks, folds=key[0], rule=key[1])
        return self._cv_lam[key]

    def predictor(self, method: str) -> LinearPredictor:
        """The condensed predictor of a registered method (the method table's builder).

        Parameters
        ----------
        method : str
            A method name (deepc_ros.control.methods).

        Returns
        -------
        LinearPredictor
            y = F p + G u of the method, from this data.

        Raises
        ------
        ConfigError
            If the method is not registered.
        """
        return methods.get(method).build_predictor(self)

    def bounds(self, u_min: float, u_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Normalised input bounds over the horizon.

        Parameters
        ----------
        u_min, u_max : float
            Input bounds [W].

        Returns
        -------
        tuple of numpy.ndarray
            (lower, upper), each of shape (tf,).
        """
        lo = np.full(self.cfg.tf, float(self.norm.u(u_min)))
        hi = np.full(self.cfg.tf, float(self.norm.u(u_max)))
        return lo, hi
