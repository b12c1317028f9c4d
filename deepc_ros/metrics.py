# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Key performance indicators: the paper's (Tab. kpi) and the building-control field's.

The paper judges a controller by the tracking RMSE and the input smoothness. Beside them,
:func:`summarize` reports the KPIs of BOPTEST (Blum et al., "Building optimization testing
framework (BOPTEST) for simulation-based benchmarking of control strategies in buildings",
J. Building Performance Simulation 14(5), 2021; its ``kpis/kpi_calculator.py``):

* thermal discomfort (BOPTEST ``tdis_tot``) [K h]: the time integral of the zone temperature's
  deviation below the lower or above the upper comfort limit, by the trapezoidal rule over the
  samples as BOPTEST integrates it (:func:`thermal_discomfort`). The comfort band here is the
  set-point schedule +- ``COMFORT_BAND_K``.
* heating energy (BOPTEST ``ener_tot`` for one heater, without its per-area normalisation) [kWh]:
  the input is held over each step (zero-order hold), so its integral is exact
  (:func:`heating_energy`); of the power the plant applied (on a step where no command came in
  time, the input it held), where that is known.
* peak power [W]: the largest input (BOPTEST's peak demand ``pele_tot``/``pdih_tot`` without the
  per-area normalisation; :func:`peak_power`).
* saturated hours [h]: time with the input at a bound, u_min or u_max, each step against the
  bounds in force at that step (:func:`saturated_hours`).
* computational time ratio (BOPTEST ``time_rat``): the mean controller computation time per step
  divided by the step length (:func:`time_ratio`).
"""
from __future__ import annotations

import numpy as np

from deepc_ros.config import DT_S

__all__ = [
    "rmse", "smoothness", "settle_steps", "summarize", "COMFORT_BAND_K", "SATURATION_TOL",
    "FIELD_KPI_KEYS",
    "thermal_discomfort", "heating_energy", "peak_power", "saturated_hours", "time_ratio",
]

COMFORT_BAND_K: float = 1.0  # K: the comfort band is the set-point schedule +- this
# An input counts as saturated within this share of the input range of a bound: OSQP meets a
# bound only to its tolerances (eps 1e-6), so an exact comparison would miss most saturated steps.
SATURATION_TOL: float = 1e-3
# The keys :func:`summarize` adds for the field's KPIs (beside the paper's).
FIELD_KPI_KEYS: tuple[str, ...] = ("tdis_kh", "energy_kwh", "peak_w", "saturated_h",
                                   "saturated_max_h",
                                   "saturated_min_h", "time_ratio")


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


def thermal_discomfort(y: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                       dt_s: float = DT_S) -> float:
    """Thermal discomfort [K h], BOPTEST's ``tdis_tot`` for one zone.

    The integral over time of max(lower - y, 0) + max(y - upper, 0), by the trapezoidal rule
    over samples ``dt_s`` apart (BOPTEST integrates its samples the same way), in Kelvin-hours.

    Parameters
    ----------
    y : numpy.ndarray
        Zone temperature samples [degC].
    lower, upper : numpy.ndarray
        Comfort limits at the same samples [degC] (scalars broadcast).
    dt_s : float, optional
        Sample spacing [s].

    Returns
    -------
    float
        The discomfort [K h]; 0 for fewer than two samples.
    """
    y = np.asarray(y, float)
    dev = np.maximum(np.asarray(lower, float) - y, 0.0) + np.maximum(y - np.asarray(upper, float),
                                                                     0.0)
    dev = np.broadcast_to(dev, y.shape)
    if dev.size < 2:
        return 0.0
    return float(np.trapezoid(dev, dx=dt_s / 3600.0))


def heating_energy(u: np.ndarray, dt_s: float = DT_S) -> float:
    """Heating energy [kWh] of an input held over each step (zero-order hold).

    Parameters
    ----------
    u : numpy.ndarray
        Heating power per step [W].
    dt_s : float, optional
        Step length [s].

    Returns
    -------
    float
        sum(u) dt / 3.6e6.
    """
    return float(np.sum(np.asarray(u, float)) * dt_s / 3.6e6)


def peak_power(u: np.ndarray) -> float:
    """Peak heating power [W], the largest input.

    Parameters
    ----------
    u : numpy.ndarray
        Heating power per step [W].

    Returns
    -------
    float
        max(u); NaN for no steps.
    """
    u = np.asarray(u, float)
    return float(np.max(u)) if u.size else float("nan")


def saturated_hours(u: np.ndarray, u_min: float | np.ndarray, u_max: float | np.ndarray,
                    dt_s: float = DT_S, tol: float = SATURATION_TOL) -> tuple[float, float]:
    """Hours with the input at its lower and at its upper bound.

    A step counts when u is within ``tol * (u_max - u_min)`` of the bound. The bounds may change
    from step to step (changed at run time): then each step is judged against its own.

    Parameters
    ----------
    u : numpy.ndarray
        Heating power per step [W].
    u_min, u_max : float or numpy.ndarray
        The input bounds [W]: one pair for all steps, or the bounds in force at each step (same
        shape as ``u``).
    dt_s : float, optional
        Step length [s].
    tol : float, optional
        Tolerance as a share of the input range.

    Returns
    -------
    tuple of (float, float)
        Hours at u_min, hours at u_max.

    Raises
    ------
    ValueError
        If u_min >= u_max (at any step).
    """
    lo, hi = np.broadcast_arrays(np.asarray(u_min, float), np.asarray(u_max, float))
    bad = np.flatnonzero(~(lo < hi))
    if bad.size:
        i = int(bad[0])
        at = f" at step {i}" if lo.ndim else ""
        raise ValueError(f"bounds u_min={float(lo.flat[i])!r}, u_max={float(hi.flat[i])!r}{at}: "
                         "expected u_min < u_max")
    u = np.asarray(u, float)
    band = tol * (hi - lo)
    h = dt_s / 3600.0
    return float(np.sum(u <= lo + band) * h), float(np.sum(u >= hi - band) * h)


def time_ratio(compute_ms: np.ndarray, dt_s: float = DT_S) -> float:
    """Computational time ratio, BOPTEST's ``time_rat``: mean computation time per step / step.

    Parameters
    ----------
    compute_ms : numpy.ndarray
        Controller computation time per step [ms].
    dt_s : float, optional
        Step length [s].

    Returns
    -------
    float
        mean(compute_ms) / 1000 / dt_s; NaN for no steps.
    """
    c = np.asarray(compute_ms, float)
    return float(np.mean(c) / 1000.0 / dt_s) if c.size else float("nan")


def summarize(y_true: np.ndarray, y_meas: np.ndarray, u: np.ndarray, r: np.ndarray,
              solve_ms: np.ndarray, fallbacks: np.ndarray, settle: int = 0,
              u_bounds: tuple[float | np.ndarray, float | np.ndarray] = (0.0, 600.0),
              dt_s: float = DT_S, comfort_band: float = COMFORT_BAND_K,
              u_applied: np.ndarray | None = None) -> dict:
    """The KPIs over the closed-loop samples after the first ``settle`` steps.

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
    u_bounds : tuple of (float or numpy.ndarray, float or numpy.ndarray), optional
        The input bounds (u_min, u_max) [W] that saturation is counted against: one pair, or
        the bounds in force at each step (arrays like ``u``).
    dt_s : float, optional
        Step length [s].
    comfort_band : float, optional
        Half-width of the comfort band around the reference [K].
    u_applied : numpy.ndarray or None, optional
        The heating power the plant applied at each step [W] (where it held its last input, not
        the command); None: ``u``. Energy and peak are of the applied power; smoothness and
        saturation of the controller's input ``u``.

    Returns
    -------
    dict
        The paper's: rmse, rmse_measured, smoothness; solve_ms_median/p95/max, fallbacks, steps,
        evaluated_steps; and the field's (FIELD_KPI_KEYS, over the same steps as the tracking
        KPIs except time_ratio, over all steps): tdis_kh (true temperature), energy_kwh, peak_w,
        saturated_h (= saturated_min_h + saturated_max_h), time_ratio (of the QP solve times).
    """
    sl = slice(settle, None)
    s = np.asarray(solve_ms, float)
    u_ev, r_ev = np.asarray(u, float)[sl], np.asarray(r, float)[sl]
    applied_ev = u_ev if u_applied is None else np.asarray(u_applied, float)[sl]
    lo, hi = (b if np.ndim(b) == 0 else np.asarray(b, float)[sl] for b in u_bounds)
    at_min, at_max = saturated_hours(u_ev, lo, hi, dt_s)
    field_kpis = {
        "tdis_kh": thermal_discomfort(np.asarray(y_true, float)[sl], r_ev - comfort_band,
                                      r_ev + comfort_band, dt_s),
        "energy_kwh": heating_energy(applied_ev, dt_s),
        "peak_w": peak_power(applied_ev),
        "saturated_h": at_min + at_max,
        "saturated_max_h": at_max,
        "saturated_min_h": at_min,
        "time_ratio": time_ratio(s, dt_s),
    }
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
        **field_kpis,
    }
