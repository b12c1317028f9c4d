"""Statistics over seeds shared by the Monte-Carlo study and its report: Student-t intervals, the
per-seed results addressed by (experiment, variant, label), paired differences and their formatting.

Kept apart from :mod:`deepc_ros.studies.montecarlo` (which runs the study) and
:mod:`deepc_ros.studies.montecarlo_report` (figures and report.md) so that both import it and
neither imports the other at module level.
"""
from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, Callable, Iterable

import numpy as np

from deepc_ros import methods

# Run labels of the study beyond the method table's names: the robust BL runs of the
# imperfect-forecast scenario ("rbl": BL with the uncertainty set, a variant of BL, not a method).
STUDY_LABELS = {"rbl": "robust BL DeePC"}
STUDY_COLORS = {"rbl": "tab:purple"}


def labels() -> dict[str, str]:
    """Run label -> display label: every registered method (the method table) and STUDY_LABELS."""
    return {**methods.labels(), **STUDY_LABELS}


def colors() -> dict[str, str]:
    """Run label -> plot colour: every registered method (the method table) and STUDY_COLORS."""
    return {**methods.colors(), **STUDY_COLORS}


def t_quantile(conf: float, dof: int) -> float:
    """The two-sided Student-t quantile of confidence ``conf`` with ``dof`` degrees of freedom."""
    from scipy.stats import t
    return float(t.ppf(0.5 + conf / 2.0, dof))


def interval(x: Iterable[float], conf: float = 0.95) -> dict[str, float]:
    """Mean and Student-t confidence interval of the finite values of x."""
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
    """Per-seed KPI values of the runs, addressed by (experiment, variant, label)."""

    def __init__(self, runs: list[dict[str, Any]], conf: float) -> None:
        self.conf = conf
        self.runs = runs
        self._by: dict[tuple[str, str, str], dict[int, dict[str, Any]]] = defaultdict(dict)
        for r in runs:
            self._by[(r["experiment"], r["variant"], r["label"])][r["seed"]] = r["kpi"]

    def has(self, exp: str, variant: str, label: str) -> bool:
        return (exp, variant, label) in self._by

    def values(self, exp: str, variant: str, label: str, key: str) -> dict[int, float]:
        return {s: float(k.get(key, math.nan)) for s, k in self._by.get((exp, variant, label), {}).items()}

    def ci(self, exp: str, variant: str, label: str, key: str) -> dict[str, float]:
        return interval(self.values(exp, variant, label, key).values(), self.conf)

    def paired(self, a: tuple[str, str, str], b: tuple[str, str, str], key: str,
               key_b: str | None = None, transform: Callable[[float], float] | None = None) -> dict[str, float]:
        """Interval of a - b over the seeds both have (optionally of transform(a) - transform(b))."""
        va, vb = self.values(*a, key), self.values(*b, key_b or key)
        f = transform or (lambda v: v)
        d = [f(va[s]) - f(vb[s]) for s in sorted(set(va) & set(vb))]
        return interval(d, self.conf)

    def trajectory(self, exp: str, variant: str, label: str) -> dict[str, list[float]] | None:
        for r in self.runs:
            if (r["experiment"], r["variant"], r["label"]) == (exp, variant, label) and "trajectory" in r:
                return r["trajectory"]
        return None


def fmt_ci(c: dict[str, float], digits: int = 4, unit: str = "") -> str:
    """``mean [lo, hi]`` of an interval (signed where it reaches below zero; ``n/a`` without values)."""
    if not np.isfinite(c["mean"]):
        return "n/a"
    if not np.isfinite(c["lo"]):
        return f"{c['mean']:.{digits}f}{unit}"
    return f"{c['mean']:+.{digits}f} [{c['lo']:+.{digits}f}, {c['hi']:+.{digits}f}]{unit}" if c["mean"] < 0 or c["lo"] < 0 \
        else f"{c['mean']:.{digits}f} [{c['lo']:.{digits}f}, {c['hi']:.{digits}f}]{unit}"


def log_ratio(res: Results, a: tuple[str, str, str], b: tuple[str, str, str]) -> dict[str, float]:
    """Interval of log(time_a / time_b), paired by seed, back-transformed as ratios."""
    d = res.paired(a, b, "solve_ms_median", transform=lambda v: math.log(v) if v > 0 else math.nan)
    return {"mean": math.exp(d["mean"]), "lo": math.exp(d["lo"]) if np.isfinite(d["lo"]) else math.nan,
            "hi": math.exp(d["hi"]) if np.isfinite(d["hi"]) else math.nan, "n": d["n"]}


def fmt_ratio(c: dict[str, float]) -> str:
    """``x<mean> [lo, hi]`` of a ratio interval (log_ratio)."""
    if not np.isfinite(c["mean"]):
        return "n/a"
    if not np.isfinite(c["lo"]):
        return f"x{c['mean']:.3g}"
    return f"x{c['mean']:.3g} [{c['lo']:.3g}, {c['hi']:.3g}]"
