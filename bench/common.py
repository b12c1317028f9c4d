# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What every section of the benchmark shares: statistics over repetitions.

The processes and their /proc figures are tools/process.py's.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Iterable, List, Optional, Sequence

import numpy as np


def step_stats(ms: Sequence[float], iterations: Optional[Sequence[float]] = None) -> Dict[str,
                                                                                          float]:
    """Median, p95 and max of per-step times (ms) of one run, and the median OSQP iterations."""
    a = np.asarray(ms, dtype=float)
    out = {"median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95)),
           "max_ms": float(a.max()), "steps": int(a.size)}
    if iterations is not None:
        out["iterations_median"] = float(np.median(np.asarray(iterations, dtype=float)))
    return out


def spread(values: Iterable[float]) -> Dict[str, Any]:
    """A figure over repeated runs: median, quartiles, min, max and every run's value."""
    v = np.asarray([float(x) for x in values], dtype=float)
    if v.size == 0:
        raise ValueError("no runs to summarise")
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return {"median": float(med), "q1": float(q1), "q3": float(q3), "min": float(v.min()),
            "max": float(v.max()), "runs": [float(x) for x in v]}


def over_runs(runs: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Per-run dicts of numbers (possibly nested) -> the same keys, each summarised by spread."""
    first = runs[0]
    out: Dict[str, Any] = {}
    for key, value in first.items():
        if isinstance(value, dict):
            out[key] = over_runs([r[key] for r in runs])
        elif isinstance(value, bool) or value is None or isinstance(value, str):
            out[key] = value
        elif key == "steps":
            out[key] = int(value)
        else:
            out[key] = spread(r[key] for r in runs)
    return out


def ratio(a: float, b: float) -> float:
    return float(a / b) if b > 0 else float("inf")


def all_finite(obj: Any) -> bool:
    """True if every number in a nested structure is finite."""
    if isinstance(obj, dict):
        return all(all_finite(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(all_finite(v) for v in obj)
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return True
    if isinstance(obj, (int, float)):
        return math.isfinite(obj)
    return True
