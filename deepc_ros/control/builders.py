# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The predictor builders the method table names: ``DataModel -> LinearPredictor`` per method.

Each function builds one method's condensed predictor y = F p + G u from the identification data
of a :class:`~deepc_ros.control.model.DataModel` (which dispatches to them through the method
table, :meth:`~deepc_ros.control.model.DataModel.predictor`). They only read the model, so this
module imports the method implementations and not the table: no import circle.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from deepc_ros.control.arx import arx_predictor
from deepc_ros.control.bilevel import bl_predictor
from deepc_ros.control.family import gamma_ddpc_predictor, regularized_predictor, spc_predictor
from deepc_ros.control.instrumental import iv_predictor
from deepc_ros.control.predictor import LinearPredictor
from deepc_ros.control.projection import op_predictor

if TYPE_CHECKING:
    from deepc_ros.control.model import DataModel

__all__ = ["build_arx", "build_iv", "build_op", "build_bl", "build_reg", "build_spc",
           "build_gddpc"]


def build_arx(model: "DataModel") -> LinearPredictor:
    """ARX-MPC: the multi-step predictor of the ARX fit (eq. arxBook, eq. refmpc).

    Parameters
    ----------
    model : DataModel
        The identification data and its shared derived quantities.

    Returns
    -------
    LinearPredictor
        The condensed predictor.
    """
    c = model.cfg
    return arx_predictor(model.arx_model, c.tini, c.tf, model.blocks.nw)


def build_iv(model: "DataModel") -> LinearPredictor:
    """IV DeePC: eq. iv2b with the shared IV gain.

    Parameters
    ----------
    model : DataModel
        The identification data and its shared derived quantities.

    Returns
    -------
    LinearPredictor
        The condensed predictor.
    """
    return iv_predictor(model.blocks, model.cfg.pinv_rtol, gain=model.iv_gain)


def build_op(model: "DataModel") -> LinearPredictor:
    """OP DeePC (Method 1) condensed: the IV gain under the projection weight.

    Parameters
    ----------
    model : DataModel
        The identification data and its shared derived quantities.

    Returns
    -------
    LinearPredictor
        The condensed predictor.
    """
    c = model.cfg
    return op_predictor(model.blocks, c.lam, c.pinv_rtol, gain=model.iv_gain)


def build_bl(model: "DataModel") -> LinearPredictor:
    """BL DeePC: eq. bilevel with the inner problem condensed (eps_g of eq. bleps).

    Parameters
    ----------
    model : DataModel
        The identification data and its shared derived quantities.

    Returns
    -------
    LinearPredictor
        The condensed predictor.
    """
    c = model.cfg
    return bl_predictor(model.blocks, c.eps_g_value, c.bl_reg)


def build_reg(model: "DataModel") -> LinearPredictor:
    """Regularized DeePC: eq. deepc with lambda ||g||^2, condensed (family.py).

    Parameters
    ----------
    model : DataModel
        The identification data and its shared derived quantities.

    Returns
    -------
    LinearPredictor
        The condensed predictor, lambda from :attr:`DataModel.reg_lambda`.
    """
    return regularized_predictor(model.blocks, model.reg_lambda, model.cfg.pinv_rtol,
                                 gain=model.iv_gain)


def build_spc(model: "DataModel") -> LinearPredictor:
    """SPC: the least-squares multi-step predictor (family.py).

    Parameters
    ----------
    model : DataModel
        The identification data.

    Returns
    -------
    LinearPredictor
        The condensed predictor.
    """
    return spc_predictor(model.blocks, model.cfg.pinv_rtol)


def build_gddpc(model: "DataModel") -> LinearPredictor:
    """gamma-DDPC in the LQ form with the config's weights beta2, beta3 (family.py).

    Parameters
    ----------
    model : DataModel
        The identification data.

    Returns
    -------
    LinearPredictor
        The condensed predictor.
    """
    c = model.cfg
    return gamma_ddpc_predictor(model.blocks, c.gddpc_beta2, c.gddpc_beta3, c.pinv_rtol)
