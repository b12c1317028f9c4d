# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Statistics over seeds shared by the Monte-Carlo study and its report.

Student-t intervals, the per-seed results addressed by (experiment, variant, label), paired
differences and their formatting.

Kept apart from :mod:`deepc_ros.studies.montecarlo` (which runs the study) and
:mod:`deepc_ros.studies.montecarlo_report` (figures and report.md) so that both import it and
neither imports the other at module level.
"""
from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, Callable, Iterable

import numpy as np

from deepc_ros.studies import presentation

__all__ = [
    "STUDY_LABELS", "labels", "colors", "t_quantile", "interval", "Results", "fmt_ci",
    "log_ratio", "fmt_ratio",
]

# Run labels of the study beyond the method table's names: the robust BL runs of the
# imperfect-forecast scenario ("rbl": BL with the uncertainty set, a variant of BL, not a method).
STUDY_LABELS = {"rbl": "robust BL DeePC"}
STUDY_COLORS = {"rbl": "tab:purple"}


def labels() -> dict[str, str]:
    """Run label -> display label: every registered method (the method table) and STUDY_LABELS.

    Returns
    -------
    dict of str to str
        E.g. ``{"bl": "BL DeePC", ..., "rbl": "robust BL DeePC"}``.
    """
    return {**presentation.labels(), **STUDY_LABELS}


def colors() -> dict[str, str]:
    """Run label -> plot colour: every registered method (the method table) and STUDY_COLORS.

    Returns
    -------
    dict of str to str
        A matplotlib colour per run label.
    """
    return {**presentation.colors(), **STUDY_COLORS}


def t_quantile(conf: float, dof: int) -> float:
    """The two-sided Student-t quantile of confidence ``conf`` with ``dof`` degrees of freedom.

    Parameters
    ----------
    conf : float
        Confidence level in (0, 1), e.g. 0.95.
    dof : int
        Degrees of freedom (the number of seeds - 1).

    Returns
    -------
    float
        The ``0.5 + conf / 2`` quantile of Student's t distribution.
    """
    from scipy.stats import t
    return float(t.ppf(0.5 + conf / 2.0, dof))


def interval(x: Iterable[float], conf: float = 0.95) -> dict[str, float]:
    """Mean and Student-t confidence interval of the finite values of x.

    Parameters
    ----------
    x : iterable of float
        Per-seed values; None and non-finite values are left out.
    conf : float
        Confidence level of the interval.

    Returns
    -------
    dict of str to float
        ``mean``, ``lo``, ``hi`` (the interval; NaN with fewer than two values), ``n`` (the
        number of values used) and ``sd`` (sample standard deviation).
    """
    a = np.asarray([v for v in x if v is not None and np.isfinite(v)], dtype=float)
    n = int(a.size)
    if n == 0:
        return {"mean": math.nan, "lo": math.nan, "hi": math.nan, "n": 0, "sd": math.nan}
    m = float(a.mean())
    if n == 1:
        return {"mean": m, "lo": math.nan, "hi": math.nan, "n": 1, "sd": math.nan}
    sd = float(a.std(ddof=1))
    h = t_quantile(conf, n - 1) * sd / math.sqrt(n)
    return {"mean": m, "lo": m - h, "hi": m + h, "n": n, "sd": sd}


class Results:
    """Per-seed KPI values of the runs, addressed by (experiment, variant, label).

    Parameters
    ----------
    runs : list of dict
        One record per run, with the keys ``experiment``, ``variant``, ``label``, ``seed``,
        ``kpi`` (KPI name -> value) and optionally ``trajectory``.
    conf : float
        Confidence level of every interval computed from these results.
    """

    def __init__(self, runs: list[dict[str, Any]], conf: float) -> None:
        self.conf = conf
        self.runs = runs
        self._by: dict[tuple[str, str, str], dict[int, dict[str, Any]]] = defaultdict(dict)
        for r in runs:
            self._by[(r["experiment"], r["variant"], r["label"])][r["seed"]] = r["kpi"]

    def has(self, exp: str, variant: str, label: str) -> bool:
        """Whether any run of (experiment, variant, label) is present.

        Parameters
        ----------
        exp, variant, label : str
            The experiment, the plant/forecast variant and the run label.

        Returns
        -------
        bool
            True if at least one seed of that run is present.
        """
        return (exp, variant, label) in self._by

    def values(self, exp: str, variant: str, label: str, key: str) -> dict[int, float]:
        """One KPI of a run, per seed.

        Parameters
        ----------
        exp, variant, label : str
            The experiment, the plant/forecast variant and the run label.
        key : str
            The KPI name (e.g. ``rmse``).

        Returns
        -------
        dict of int to float
            Seed -> value (NaN where the run lacks the KPI); empty if the run is absent.
        """
        return {s: float(k.get(key, math.nan)) for s,
                k in self._by.get((exp, variant, label), {}).items()}

    def ci(self, exp: str, variant: str, label: str, key: str) -> dict[str, float]:
        """Mean and confidence interval of one KPI of a run over its seeds.

        Parameters
        ----------
        exp, variant, label : str
            The experiment, the plant/forecast variant and the run label.
        key : str
            The KPI name.

        Returns
        -------
        dict of str to float
            As :func:`interval`.
        """
        return interval(self.values(exp, variant, label, key).values(), self.conf)

    def paired(self, a: tuple[str, str, str], b: tuple[str, str, str], key: str,
               key_b: str | None = None,
               transform: Callable[[float], float] | None = None) -> dict[str, float]:
        """Interval of a - b over the seeds both have (optionally of transform(a) - transform(b)).

        Parameters
        ----------
        a, b : tuple of str
            The two runs, each ``(experiment, variant, label)``.
        key : str
            The KPI of ``a`` (and of ``b`` unless ``key_b`` is given).
        key_b : str or None
            The KPI of ``b``; None: ``key``.
        transform : callable or None
            Applied to each value before the difference (e.g. ``math.log``); None: identity.

        Returns
        -------
        dict of str to float
            As :func:`interval`, of the per-seed differences.
        """
        va, vb = self.values(*a, key), self.values(*b, key_b or key)
        f = transform or (lambda v: v)
        d = [f(va[s]) - f(vb[s]) for s in sorted(set(va) & set(vb))]
        return interval(d, self.conf)

    def trajectory(self, exp: str, variant: str, label: str) -> dict[str, list[float]] | None:
        """The stored trajectory of a run (the first seed that has one).

        Parameters
        ----------
        exp, variant, label : str
            The experiment, the plant/forecast variant and the run label.

        Returns
        -------
        dict of str to list of float, or None
            Signal name -> values; None if no seed of the run stored a trajectory.
        """
        for r in self.runs:
            if (r["experiment"], r["variant"], r["label"]) == (exp, variant,
                                                               label) and "trajectory" in r:
                return r["trajectory"]
        return None


def fmt_ci(c: dict[str, float], digits: int = 4, unit: str = "") -> str:
    """``mean [lo, hi]`` of an interval: signed where it reaches below zero, ``n/a`` without values.

    Parameters
    ----------
    c : dict of str to float
        An interval as :func:`interval` returns it.
    digits : int
        Decimals of every number.
    unit : str
        Appended to the text (e.g. ``" K"``).

    Returns
    -------
    str
        ``mean [lo, hi]<unit>``, the mean alone if there is no interval, ``n/a`` if no mean.
    """
    if not np.isfinite(c["mean"]):
        return "n/a"
    if not np.isfinite(c["lo"]):
        return f"{c['mean']:.{digits}f}{unit}"
    if c["mean"] < 0 or c["lo"] < 0:
        return f"{c['mean']:+.{digits}f} [{c['lo']:+.{digits}f}, {c['hi']:+.{digits}f}]{unit}"
    return f"{c['mean']:.{digits}f} [{c['lo']:.{digits}f}, {c['hi']:.{digits}f}]{unit}"


def log_ratio(res: Results, a: tuple[str, str, str], b: tuple[str, str, str]) -> dict[str, float]:
    """Interval of log(time_a / time_b), paired by seed, back-transformed as ratios.

    Parameters
    ----------
    res : Results
        The per-seed results.
    a, b : tuple of str
        The two runs, each ``(experiment, variant, label)``; their ``solve_ms_median`` KPIs
        are compared.

    Returns
    -------
    dict of str to float
        ``mean``, ``lo``, ``hi`` (ratios time_a / time_b; NaN without an interval) and ``n``.
    """
    d = res.paired(a, b, "solve_ms_median", transform=lambda v: math.log(v) if v > 0 else math.nan)
    return {"mean": math.exp(d["mean"]),
            "lo": math.exp(d["lo"]) if np.isfinite(d["lo"]) else math.nan,
            "hi": math.exp(d["hi"]) if np.isfinite(d["hi"]) else math.nan, "n": d["n"]}


def fmt_ratio(c: dict[str, float]) -> str:
    """``x<mean> [lo, hi]`` of a ratio interval (log_ratio).

    Parameters
    ----------
    c : dict of str to float
        A ratio interval as :func:`log_ratio` returns it.

    Returns
    -------
    str
        ``x<mean> [lo, hi]``, ``x<mean>`` without an interval, ``n/a`` without a mean.
    """
    if not np.isfinite(c["mean"]):
        return "n/a"
    if not np.isfinite(c["lo"]):
        return f"x{c['mean']:.3g}"
    return f"x{c['mean']:.3g} [{c['lo']:.3g}, {c['hi']:.3g}]"
