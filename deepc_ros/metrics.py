"""Key performance indicators of the paper (Tab. kpi): tracking RMSE and input smoothness."""
from __future__ import annotations

import numpy as np

from deepc_ros.config import DT_S


def rmse(y: np.ndarray, r: np.ndarray) -> float:
    """Root-mean-square tracking error [K]."""
    e = np.asarray(y, float) - np.asarray(r, float)
    return float(np.sqrt(np.mean(e * e)))


def smoothness(u: np.ndarray) -> float:
    """Lag-1 sample autocorrelation of u (higher is smoother; the paper's smoothness)."""
    d = np.asarray(u, float) - np.mean(u)
    den = float(d @ d)
    if den == 0.0:
        return 1.0  # a constant input is perfectly smooth
    return float(d[:-1] @ d[1:] / den)


def settle_steps(hours: float, dt_s: float = DT_S) -> int:
    return int(round(hours * 3600.0 / dt_s))


def summarize(y_true: np.ndarray, y_meas: np.ndarray, u: np.ndarray, r: np.ndarray,
              solve_ms: np.ndarray, fallbacks: np.ndarray, settle: int = 0) -> dict:
    """KPIs over the closed-loop samples after the first ``settle`` steps."""
    sl = slice(settle, None)
    s = np.asarray(solve_ms, float)
    return {
        "rmse": rmse(y_true[sl], r[sl]),
        "rmse_measured": rmse(y_meas[sl], r[sl]),
        "smoothness": smoothness(u[sl]),
        "solve_ms_median": float(np.median(s)) if s.size else float("nan"),
        "solve_ms_p95": float(np.percentile(s, 95)) if s.size else float("nan"),
        "solve_ms_max": float(np.max(s)) if s.size else float("nan"),
        "fallbacks": int(np.sum(fallbacks)),
        "steps": int(len(u)),
        "evaluated_steps": int(len(u[sl])),
    }
