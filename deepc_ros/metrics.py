"""Key performance indicators of the paper (Tab. kpi): tracking RMSE and input smoothness."""
from __future__ import annotations

import numpy as np

from deepc_ros.config import DT_S

__all__ = [
    "rmse", "smoothness", "settle_steps", "summarize",
]


def rmse(y: np.ndarray, r: np.ndarray) -> float:
    """Root-mean-square tracking error [K] (the paper's RMSE KPI).

    Parameters
    ----------
    y : numpy.ndarray
        Zone temperature [degC].
    r : numpy.ndarray
        Reference [degC], same shape.

    Returns
    -------
    float
        sqrt(mean((y - r)^2)).
    """
    e = np.asarray(y, float) - np.asarray(r, float)
    return float(np.sqrt(np.mean(e * e)))


def smoothness(u: np.ndarray) -> float:
    """Lag-1 sample autocorrelation of u (higher is smoother; the paper's smoothness KPI).

    Parameters
    ----------
    u : numpy.ndarray
        Input sequence [W].

    Returns
    -------
    float
        The autocorrelation; 1.0 for a constant input.
    """
    d = np.asarray(u, float) - np.mean(u)
    den = float(d @ d)
    if den == 0.0:
        return 1.0  # a constant input is perfectly smooth
    return float(d[:-1] @ d[1:] / den)


def settle_steps(hours: float, dt_s: float = DT_S) -> int:
    """Steps in a settling time.

    Parameters
    ----------
    hours : float
        Settling time [h].
    dt_s : float, optional
        Step length [s].

    Returns
    -------
    int
        The number of steps, rounded.
    """
    return int(round(hours * 3600.0 / dt_s))


def summarize(y_true: np.ndarray, y_meas: np.ndarray, u: np.ndarray, r: np.ndarray,
              solve_ms: np.ndarray, fallbacks: np.ndarray, settle: int = 0) -> dict:
    """KPIs over the closed-loop samples after the first ``settle`` steps.

    Parameters
    ----------
    y_true, y_meas : numpy.ndarray
        Zone temperature without and with measurement noise [degC].
    u : numpy.ndarray
        Heating power [W].
    r : numpy.ndarray
        Reference [degC].
    solve_ms : numpy.ndarray
        QP solve times [ms] (all steps).
    fallbacks : numpy.ndarray
        Fallback flags per step.
    settle : int, optional
        Steps left out at the start of the tracking KPIs.

    Returns
    -------
    dict
        rmse, rmse_measured, smoothness, solve_ms_median/p95/max, fallbacks, steps, evaluated_steps.
    """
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
