# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""How the methods look in tables, figures and on the command line.

The method table (:mod:`deepc_ros.control.methods`) says what a method is and how it is built;
this module says how the studies show it: its label (``"IV DeePC"``), its matplotlib colour and
the paper's KPIs the study report prints beside the measured ones (Tab. kpi, kpi_noin). A method
registered without an entry here is shown by its name, in grey.
"""
from __future__ import annotations

import argparse
from typing import Dict, Mapping, Tuple

from deepc_ros.control import methods
from deepc_ros.errors import ConfigError

__all__ = ["LABELS", "COLORS", "PAPER_KPI", "label", "color", "labels", "colors", "paper_kpi",
           "method_arg"]

#: Name in tables, figures and reports, per method.
LABELS: Dict[str, str] = {
    "arx": "ARX-MPC", "op": "OP DeePC", "bl": "BL DeePC", "iv": "IV DeePC",
    "reg": "regularized DeePC", "spc": "SPC", "gddpc": "gamma-DDPC",
}
#: Matplotlib colour per method.
COLORS: Dict[str, str] = {
    "arx": "k", "op": "tab:blue", "bl": "tab:red", "iv": "tab:green",
    "reg": "tab:orange", "spc": "tab:brown", "gddpc": "tab:cyan",
}
#: The paper's (RMSE, smoothness) per scenario (Tab. kpi, kpi_noin), for the study report.
PAPER_KPI: Dict[str, Mapping[str, Tuple[float, float]]] = {
    "arx": {"with_gains": (0.2441, 0.9515), "without_gains": (0.2574, 0.9507)},
    "op": {"with_gains": (0.3329, 0.9301), "without_gains": (0.3174, 0.9290)},
    "bl": {"with_gains": (0.3064, 0.9346), "without_gains": (0.3095, 0.9307)},
    "iv": {"with_gains": (0.3328, 0.9303), "without_gains": (0.3174, 0.9289)},
}
DEFAULT_COLOR = "tab:gray"


def label(name: str) -> str:
    """The label of a method (its name if it has none).

    Parameters
    ----------
    name : str
        A method name.

    Returns
    -------
    str
        E.g. ``"IV DeePC"`` for ``"iv"``.
    """
    return LABELS.get(name, name)


def color(name: str) -> str:
    """The plot colour of a method (:data:`DEFAULT_COLOR` if it has none).

    Parameters
    ----------
    name : str
        A method name.

    Returns
    -------
    str
        A matplotlib colour.
    """
    return COLORS.get(name, DEFAULT_COLOR)


def labels() -> Dict[str, str]:
    """Name -> label of every registered method, in registration order.

    Returns
    -------
    dict of str to str
        E.g. ``{"arx": "ARX-MPC", ...}``.
    """
    return {n: label(n) for n in methods.names()}


def colors() -> Dict[str, str]:
    """Name -> plot colour of every registered method, in registration order.

    Returns
    -------
    dict of str to str
        A matplotlib colour per method.
    """
    return {n: color(n) for n in methods.names()}


def paper_kpi(name: str, scenario: str) -> Tuple[float, float]:
    """The paper's (RMSE, smoothness) of a method in a scenario, NaN where it prints none.

    Parameters
    ----------
    name : str
        A method name.
    scenario : str
        ``"with_gains"`` or ``"without_gains"``.

    Returns
    -------
    tuple of float
        (RMSE K, smoothness).
    """
    return tuple(PAPER_KPI.get(name, {}).get(scenario, (float("nan"), float("nan"))))


def method_arg(text: str) -> str:
    """An ``argparse`` type: a registered method's name, else the error naming the registered ones.

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    str
        The method name.

    Raises
    ------
    argparse.ArgumentTypeError
        If no method of that name is registered.
    """
    try:
        return methods.check(text.strip())
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
