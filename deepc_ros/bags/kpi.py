# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``deepc-ros kpi BAG [BAG_B] [--json FILE] [--plots DIR] [--settle-hours H]``: KPIs of a bag.

Reads a bag written by the recorder (folder or bare ``.mcap``) with the ``mcap`` library and its
ROS 2 decoder, no rclpy, and reports for the whole closed-loop part and for every segment in
which one method was in force (from the ``status`` topic): the RMSE of the true and of the
measured zone temperature against the reference, the smoothness (lag-1 autocorrelation of u),
both without the first H hours after the identification phase (default 3, as in the study),
the solve time median / p95 / max, the fallbacks, the held steps (the plant's own record,
``applied_input``, where the bag has it, so they equal the plant's summary; else inferred from
the publish times) and the number of steps. These are the study's KPI functions
(:func:`deepc_ros.metrics.summarize`, the paper's Tab. kpi) applied to the recorded
trajectories, with two choices of what a recorded step means: saturation counts the command against
the input bounds in force at its step (the status records them, so bounds changed at run time
count from the step they took effect), and energy and peak are of the power the plant applied
(on a held step the input it held, not the late command). With two bags the table compares them
side by side (per method).
"""
from __future__ import annotations

import argparse
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from deepc_ros.bags.bagfile import BagError, BagTruncatedWarning
from deepc_ros.bags.recorded import (RecordedRun, add_loop_node_arguments, bag_namespaces,
                                     check_output_outside, read_run,
                                     skipped_text, write_json)
from deepc_ros.config import DT_S
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.metrics import COMFORT_BAND_K, FIELD_KPI_KEYS, settle_steps, summarize, time_ratio
from deepc_ros.ros.wire import (
    PHASE_CONTROL,
    PHASE_IDENTIFICATION,
    PHASE_WARMUP,
    STATUS_U_MAX,
    STATUS_U_MIN,
)

__all__ = [
    "bag_kpis", "zones_kpis", "input_bounds", "applied_power", "format_table", "format_comparison",
    "format_zones_table", "write_plots", "main",
]

METRICS = (  # (key, label, format)
    ("steps", "steps", "d"),
    ("evaluated_steps", "evaluated", "d"),
    ("rmse", "RMSE true [K]", ".4f"),
    ("rmse_measured", "RMSE meas. [K]", ".4f"),
    ("smoothness", "smoothness", ".4f"),
    ("solve_ms_median", "solve median [ms]", ".3f"),
    ("solve_ms_p95", "solve p95 [ms]", ".3f"),
    ("solve_ms_max", "solve max [ms]", ".3f"),
    ("fallbacks", "fallbacks", "d"),
    ("held", "held", "d"),
    # the field's KPIs (deepc_ros.metrics, BOPTEST's definitions)
    ("tdis_kh", "discomfort [K h]", ".3f"),
    ("energy_kwh", "heating energy [kWh]", ".3f"),
    ("peak_w", "peak power [W]", ".1f"),
    ("saturated_h", "saturated [h]", ".2f"),
    ("saturated_max_h", "at u_max [h]", ".2f"),
    ("time_ratio", "time ratio", ".2e"),
)


@dataclass(frozen=True)
class Segment:
    """A maximal run of consecutive closed-loop steps with one method."""

    method: str
    idx: np.ndarray  # indices into the run's status arrays, ascending

    def k_range(self, run: RecordedRun) -> tuple[int, int]:
        return int(run.k[self.idx[0]]), int(run.k[self.idx[-1]])


def segments(run: RecordedRun, mask: np.ndarray) -> List[Segment]:
    """Split the masked (closed-loop) steps wherever the method changes."""
    out: List[Segment] = []
    current: List[int] = []
    methods = run.method
    for i in np.flatnonzero(mask):
        if current and methods[i] != methods[current[-1]]:
            out.append(Segment(methods[current[-1]], np.array(current)))
            current = []
        current.append(int(i))
    if current:
        out.append(Segment(methods[current[-1]], np.array(current)))
    return out


def _summarize(y_true: np.ndarray, y_meas: np.ndarray, u: np.ndarray, r: np.ndarray,
               solve_ms: np.ndarray, fallback: np.ndarray, settle: int,
               applied: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> Dict[str, Any]:
    with warnings.catch_warnings():  # an all-settling segment has no samples: NaN, not noise
        warnings.simplefilter("ignore", RuntimeWarning)
        with np.errstate(invalid="ignore", divide="ignore"):
            return summarize(y_true, y_meas, u, r, solve_ms, fallback, settle, u_bounds=bounds,
                             u_applied=applied)


def input_bounds(run: RecordedRun) -> tuple[np.ndarray, np.ndarray, str]:
    """The input bounds in force at each status step (indexed like ``run.k``).

    The status carries them (``u_min_w``, ``u_max_w``: changed at run time, they change there);
    a status of a bag recorded before it did has the controller's default bounds.

    Parameters
    ----------
    run : RecordedRun
        The recorded run.

    Returns
    -------
    tuple of (numpy.ndarray, numpy.ndarray, str)
        u_min and u_max per step [W], and where they came from: ``status`` (every status carries
        them) or ``defaults`` (some or all are the defaults).
    """
    default = ControllerConfig()
    pairs = [(s.get(STATUS_U_MIN), s.get(STATUS_U_MAX)) for s in run.status]
    known = [lo is not None and hi is not None for lo, hi in pairs]
    lo = np.array([float(p[0]) if ok else default.u_min for p, ok in zip(pairs, known)])
    hi = np.array([float(p[1]) if ok else default.u_max for p, ok in zip(pairs, known)])
    return lo, hi, "status" if all(known) else "defaults"


def applied_power(run: RecordedRun) -> np.ndarray:
    """The power the plant applied at each status step [W] (indexed like ``run.k``).

    The plant's record (``applied_input``) where the bag has one for the step; on a held step
    without one (held inferred from the publish times) the power applied at the step before;
    else the step's command (the status' ``u``).

    Parameters
    ----------
    run : RecordedRun
        The recorded run.

    Returns
    -------
    numpy.ndarray
        The applied power per status step.
    """
    if not run.k.size:
        return np.zeros(0)
    command = {int(k): float(u) for k, u in zip(run.k, run.u)}
    power: Dict[int, float] = {}
    before = float("nan")  # the power applied at the step before
    for k in range(int(run.k[0]), int(run.k[-1]) + 1):
        if k in run.applied:
            p = float(run.applied[k])
        elif run.held.get(k, False) and np.isfinite(before):
            p = before
        else:
            p = command.get(k, float("nan"))
        power[k] = p
        if np.isfinite(p):
            before = p
    return np.array([power[int(k)] for k in run.k])


def bag_kpis(run: RecordedRun, settle_hours: float = 3.0) -> Dict[str, Any]:
    """The KPIs of one recorded run (see the module docstring) as a JSON-ready dict.

    Steps count when they have a status and both zone temperatures (a truncated bag loses its
    tail). Warm-up steps of a controller built from recorded data are not closed-loop steps.
    The settle exclusion is by step index: closed-loop steps k < k_0 + H * 6, with k_0 the first
    closed-loop step; so a segment's own exclusion is only what of it falls in that window.

    Parameters
    ----------
    run : RecordedRun
        The recorded run (one namespace of a bag).
    settle_hours : float
        Hours of closed loop after the identification phase left out of RMSE and smoothness.

    Returns
    -------
    dict of str to Any
        ``bag``, ``truncated``, ``notes``, ``skipped`` (topic -> reason -> messages not used,
        :attr:`RecordedRun.skipped`), ``held_from`` (``applied_input``: the plant's record;
        ``publish_times``: inferred, :attr:`RecordedRun.held_from`), ``bounds_from`` (the
        saturation's bounds: ``status``, those in force at each step, or ``defaults``, see
        :func:`input_bounds`), ``settle_hours``,
        ``steps`` (counts per phase, ``held`` the plant's held steps),
        ``closed_loop`` (the KPIs of deepc_ros.metrics.summarize with ``held``, ``k_first``,
        ``k_last`` and ``method``; None without closed-loop steps), ``segments`` (the same per
        method segment) and ``methods`` (the same per method over its segments).
    """
    ok = run.complete()
    phase = np.array(run.phase, dtype=object)
    ctrl = ok & (phase == PHASE_CONTROL)
    held_steps = sorted(k for k, h in run.held.items() if h)
    u_min, u_max, bounds_from = input_bounds(run)
    result: Dict[str, Any] = {
        "bag": str(run.path),
        "truncated": run.truncated,
        "notes": list(run.notes),
        "skipped": {t: dict(r) for t, r in run.skipped.items()},
        "held_from": run.held_from,
        "bounds_from": bounds_from,
        "weather_source": run.weather_source,
        "settle_hours": float(settle_hours),
        "steps": {
            "recorded": int(run.k.size),
            "complete": int(ok.sum()),
            "identification": int(np.sum(ok & (phase == PHASE_IDENTIFICATION))),
            "warmup": int(np.sum(ok & (phase == PHASE_WARMUP))),
            "control": int(ctrl.sum()),
            "plant": len(run.y_measured),
            "held": len(held_steps),
        },
        "closed_loop": None,
        "segments": [],
        "methods": {},
    }
    if not ctrl.any():
        return result
    y_true, y_meas = run.series(run.y_true), run.series(run.y_measured)
    u, r, solve, fb = run.u, run.reference, run.solve_ms, run.fallback
    applied = applied_power(run)
    k0 = int(run.k[np.flatnonzero(ctrl)[0]])
    cutoff = k0 + settle_steps(settle_hours)
    segs = segments(run, ctrl)
    # A held step without a status belongs to the segment whose steps it lies among.
    starts = [seg.k_range(run)[0] for seg in segs]

    def held_in(first: int, last: int) -> int:
        return sum(1 for k in held_steps if first <= k <= last)

    def kpis(idx: np.ndarray, held: int) -> Dict[str, Any]:
        settle = int(np.sum(run.k[idx] < cutoff))  # a prefix: idx ascends
        d = _summarize(y_true[idx], y_meas[idx], u[idx], r[idx], solve[idx], fb[idx], settle,
                       applied[idx], (u_min[idx], u_max[idx]))
        d["held"] = held
        d["k_first"], d["k_last"] = int(run.k[idx[0]]), int(run.k[idx[-1]])
        return d

    k_end = max(run.plant_steps + [int(run.k[-1])])
    result["closed_loop"] = kpis(np.flatnonzero(ctrl), held_in(k0, k_end))
    result["closed_loop"]["method"] = "+".join(dict.fromkeys(s.method for s in segs))
    for i, seg in enumerate(segs):
        last = starts[i + 1] - 1 if i + 1 < len(segs) else k_end
        d = kpis(seg.idx, held_in(starts[i], last))
        d["method"] = seg.method
        result["segments"].append(d)
    methods = np.array(run.method, dtype=object)
    for m in dict.fromkeys(s.method for s in segs):
        # Across a method's segments (smoothness then spans their joins).
        d = kpis(np.flatnonzero(ctrl & (methods == m)),
                 sum(s["held"] for s in result["segments"] if s["method"] == m))
        d["segments"] = sum(1 for s in segs if s.method == m)
        result["methods"][m] = d
    return result


# --------------------------------------------------------------------------------------------
# Several zones in one bag (deepc_ros/ros/zones.py: one namespace per zone)
# --------------------------------------------------------------------------------------------

def _closed_loop_samples(run: RecordedRun, settle_hours: float) -> Dict[str, np.ndarray]:
    """The closed-loop steps of a run as arrays.

    ``evaluated`` marks the steps after the settle window (the same selection as
    :func:`bag_kpis`).
    """
    ctrl = run.complete() & (np.array(run.phase, dtype=object) == PHASE_CONTROL)
    idx = np.flatnonzero(ctrl)
    u_min, u_max, _ = input_bounds(run)
    out = {"y_true": run.series(run.y_true)[idx], "y_meas": run.series(run.y_measured)[idx],
           "u": run.u[idx], "applied": applied_power(run)[idx], "u_min": u_min[idx],
           "u_max": u_max[idx], "r": run.reference[idx], "solve_ms": run.solve_ms[idx],
           "fallback": run.fallback[idx], "method": np.array(run.method, dtype=object)[idx],
           "k": run.k[idx]}
    cutoff = (int(run.k[idx[0]]) + settle_steps(settle_hours)) if idx.size else 0
    out["evaluated"] = out["k"] >= cutoff
    return out


def _field_kpis(part: Dict[str, np.ndarray]) -> Dict[str, float]:
    """The field's KPIs of one zone's samples (evaluated steps), for pooling."""
    ev = part["evaluated"]
    d = _summarize(part["y_true"][ev], part["y_meas"][ev], part["u"][ev], part["r"][ev],
                   part["solve_ms"], part["fallback"][ev], 0, part["applied"][ev],
                   (part["u_min"][ev], part["u_max"][ev]))
    return {key: d[key] for key in FIELD_KPI_KEYS}


def _pooled(parts: List[Dict[str, np.ndarray]], smooth: List[float], held: int) -> Dict[str, Any]:
    """The KPIs over the samples of several zones.

    RMSE and solve times over all samples pooled, smoothness the mean of the zones' own values
    (a lag-1 autocorrelation does not pool).
    """
    parts_field = [_field_kpis(p) for p in parts if p["u"].size]

    def cat(key: str, evaluated: bool = False) -> np.ndarray:
        arrays = [p[key][p["evaluated"]] if evaluated else p[key] for p in parts]
        return np.concatenate(arrays) if arrays else np.zeros(0)

    e_true = cat("y_true", True) - cat("r", True)
    e_meas = cat("y_meas", True) - cat("r", True)
    solve = cat("solve_ms")
    smooth = [v for v in smooth if v is not None and np.isfinite(v)]

    def rms(e: np.ndarray) -> float:
        return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")

    return {
        "rmse": rms(e_true), "rmse_measured": rms(e_meas),
        "smoothness": float(np.mean(smooth)) if smooth else float("nan"),
        "solve_ms_median": float(np.median(solve)) if solve.size else float("nan"),
        "solve_ms_p95": float(np.percentile(solve, 95)) if solve.size else float("nan"),
        "solve_ms_max": float(np.max(solve)) if solve.size else float("nan"),
        "fallbacks": int(np.sum(cat("fallback"))), "steps": int(cat("u").size),
        "evaluated_steps": int(e_true.size), "held": int(held),
        # the field's KPIs: totals over the zones (K h, kWh, zone-hours), the largest zone peak
        **{key: float(np.sum([p[key] for p in parts_field])) if parts_field else float("nan")
           for key in ("tdis_kh", "energy_kwh", "saturated_h", "saturated_max_h",
                       "saturated_min_h")},
        "peak_w": float(np.max([p["peak_w"] for p in parts_field])) if parts_field
        else float("nan"),
        "time_ratio": time_ratio(solve),
    }


def zones_kpis(runs: Dict[str, RecordedRun], settle_hours: float = 3.0) -> Dict[str, Any]:
    """The KPIs per zone, in total and per method.

    Per zone: :func:`bag_kpis` of its namespace; the total over all zones; each method over the
    zones and days it ran.

    Zones combine as pooled samples: RMSE and solve times over all samples of the zones,
    smoothness the mean of the zones' own values (a lag-1 autocorrelation does not pool),
    counts summed.

    Parameters
    ----------
    runs : dict of str to RecordedRun
        Namespace -> the recorded run of that zone.
    settle_hours : float
        Hours of closed loop after each zone's identification left out of RMSE and smoothness.

    Returns
    -------
    dict of str to Any
        ``bag``, ``settle_hours``, ``zones`` (namespace -> :func:`bag_kpis`), ``total`` (pooled
        over the zones with a closed loop, with ``zones``; None if none has one) and ``methods``
        (method -> pooled over the zones that ran it, with ``zones``).
    """
    zones = {ns: bag_kpis(run, settle_hours) for ns, run in runs.items()}
    samples = {ns: _closed_loop_samples(run, settle_hours) for ns, run in runs.items()}
    with_loop = [ns for ns in zones if zones[ns]["closed_loop"] is not None]
    total = None
    if with_loop:
        total = _pooled([samples[ns] for ns in with_loop],
                        [zones[ns]["closed_loop"]["smoothness"] for ns in with_loop],
                        sum(zones[ns]["closed_loop"]["held"] for ns in with_loop))
        total["zones"] = len(with_loop)
    methods: Dict[str, Any] = {}
    for m in dict.fromkeys(m for ns in with_loop for m in zones[ns]["methods"]):
        having = [ns for ns in with_loop if m in zones[ns]["methods"]]
        parts = []
        for ns in having:
            sel = samples[ns]["method"] == m
            parts.append({key: value[sel] for key, value in samples[ns].items()})
        d = _pooled(parts, [zones[ns]["methods"][m]["smoothness"] for ns in having],
                    sum(zones[ns]["methods"][m]["held"] for ns in having))
        d["zones"] = len(having)
        methods[m] = d
    first = next(iter(zones.values()), None)
    return {"bag": first["bag"] if first else "", "settle_hours": float(settle_hours),
            "zones": zones, "total": total, "methods": methods}


def format_zones_table(z: Dict[str, Any]) -> str:
    """One row per zone (its closed loop), the total, and each method over the zones.

    Parameters
    ----------
    z : dict of str to Any
        What :func:`zones_kpis` returns.

    Returns
    -------
    str
        The text table printed by ``deepc-ros kpi`` for a bag with several zones.
    """
    rows = []
    for ns, k in z["zones"].items():
        d = k["closed_loop"]
        if d is None:
            rows.append((ns, None, "(no closed loop)"))
        else:
            rows.append((ns, d, d["method"]))
    if z["total"] is not None:
        rows.append((f"total ({z['total']['zones']} zones)", z["total"], ""))
    for m, d in z["methods"].items():
        rows.append((f"{m} (all zones)", d, f"{d['zones']} zone{'s' if d['zones'] != 1 else ''}"))
    width = max([len(name) for name, _, _ in rows] + [4])
    mwidth = max([len(text) for _, _, text in rows] + [7])
    n_zones = len(z["zones"])
    lines = [f"{z['bag']}: {n_zones} zone{'s' if n_zones != 1 else ''}"]
    lines.append(f"{'zone':<{width}}  {'methods':<{mwidth}} {'steps':>5} {'eval':>5} "
                 f"{'RMSE true':>9} {'RMSE meas':>9} {'smooth':>7} {'solve ms med/p95/max':>22} "
                 f"{'fallbacks':>9} {'held':>5}")
    for name, d, text in rows:
        if d is None:
            lines.append(f"{name:<{width}}  {text}")
            continue
        solve = "/".join(_fmt(d[f"solve_ms_{q}"], ".2f") for q in ("median", "p95", "max"))
        lines.append(f"{name:<{width}}  {text:<{mwidth}} {d['steps']:>5d} "
                     f"{d['evaluated_steps']:>5d} {_fmt(d['rmse'], '.4f'):>9} "
                     f"{_fmt(d['rmse_measured'], '.4f'):>9} {_fmt(d['smoothness'], '.4f'):>7} "
                     f"{solve:>22} {d['fallbacks']:>9d} {d['held']:>5d}")
    lines.append(_field_table(rows, width, "zone"))
    lines.append(f"(per zone as for one bag, without the first {z['settle_hours']:g} h after its "
                 "identification; total and per method: RMSE and solve times over all samples "
                 "of the zones, smoothness the mean of the zones' values, counts summed)")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Text output
# --------------------------------------------------------------------------------------------

def _fmt(value: Any, spec: str) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return format(value, spec)


def weather_text(source: Optional[Dict[str, Any]]) -> str:
    """One line naming a run's weather: ``weather: FILE from START (...)``.

    Parameters
    ----------
    source : dict or None
        A :attr:`RecordedRun.weather_source`; None for a plant on the generated weather.

    Returns
    -------
    str
        The line, without a newline.
    """
    if not source:
        return "weather: generated (no weather_source in the bag: the plant had no weather file)"
    return (f"weather: {source['file']} from {source['start']} ({source['scenario']}, "
            f"step {source['step_s']:g} s, sha256 {source['sha256'][:12]})")


def _header(k: Dict[str, Any]) -> str:
    s = k["steps"]
    return (f"{k['bag']}: {s['complete']} steps ({s['identification']} identification, "
            f"{s['warmup']} warm-up, {s['control']} closed loop), held {s['held']}"
            + (" (inferred from publish times)" if k.get("held_from") == "publish_times" else ""))


def format_table(k: Dict[str, Any]) -> str:
    """One bag: the closed loop, each segment, and each method that had several segments.

    Parameters
    ----------
    k : dict of str to Any
        What :func:`bag_kpis` returns.

    Returns
    -------
    str
        The text table printed by ``deepc-ros kpi BAG``.
    """
    lines = [_header(k)]
    if k["closed_loop"] is None:
        lines.append("no closed-loop steps in the bag")
        return "\n".join(lines)
    rows = [("closed loop", k["closed_loop"])]
    rows += [(f"#{i + 1} {s['method']} k {s['k_first']}-{s['k_last']}", s)
             for i, s in enumerate(k["segments"])]
    rows += [(f"{m} (all segments)", d) for m, d in k["methods"].items() if d["segments"] > 1]
    width = max(len(name) for name, _ in rows)
    head = ["steps", "eval", "RMSE true", "RMSE meas", "smooth", "solve ms med/p95/max",
            "fallbacks", "held"]
    lines.append(f"{'segment':<{width}}  {head[0]:>5} {head[1]:>5} {head[2]:>9} {head[3]:>9} "
                 f"{head[4]:>7} {head[5]:>22} {head[6]:>9} {head[7]:>5}")
    for name, d in rows:
        solve = "/".join(_fmt(d[f"solve_ms_{q}"], ".2f") for q in ("median", "p95", "max"))
        lines.append(f"{name:<{width}}  {d['steps']:>5d} {d['evaluated_steps']:>5d} "
                     f"{_fmt(d['rmse'], '.4f'):>9} {_fmt(d['rmse_measured'], '.4f'):>9} "
                     f"{_fmt(d['smoothness'], '.4f'):>7} {solve:>22} {d['fallbacks']:>9d} "
                     f"{d['held']:>5d}")
    lines.append(f"(RMSE [K] of the true and the measured zone temperature against the reference "
                 f"and lag-1 autocorrelation of u, without the first {k['settle_hours']:g} h "
                 "after identification; solve times over all closed-loop steps)")
    lines.append(_field_table(rows, width, "segment"))
    return "\n".join(lines)


def _field_table(rows: List[tuple], width: int, first: str) -> str:
    """The field's KPIs (deepc_ros.metrics: BOPTEST's tdis_tot, energy, peak, saturation, ...)."""
    lines = [f"{first:<{width}}  {'discomfort Kh':>13} {'energy kWh':>10} {'peak W':>7} "
             f"{'sat. h':>7} {'at max h':>8} {'time ratio':>10}"]
    for row in rows:
        name, d = row[0], row[1]
        if d is None:
            continue
        lines.append(f"{name:<{width}}  {_fmt(d.get('tdis_kh'), '.3f'):>13} "
                     f"{_fmt(d.get('energy_kwh'), '.3f'):>10} {_fmt(d.get('peak_w'), '.1f'):>7} "
                     f"{_fmt(d.get('saturated_h'), '.2f'):>7} "
                     f"{_fmt(d.get('saturated_max_h'), '.2f'):>8} "
                     f"{_fmt(d.get('time_ratio'), '.2e'):>10}")
    lines.append(f"(discomfort: K h outside the reference +- {COMFORT_BAND_K:g} K, BOPTEST "
                 "tdis_tot; energy and peak of the heating power the plant applied (held steps: "
                 "the input it held); hours with u at a bound in force at its step (the status' "
                 "u_min_w / u_max_w; [0, 600] W for a bag without them); time ratio: mean solve "
                 "time / step length, BOPTEST time_rat)")
    return "\n".join(lines)


def format_comparison(a: Dict[str, Any], b: Dict[str, Any]) -> str:
    """Two bags side by side: the closed loop and every method found in either.

    Parameters
    ----------
    a, b : dict of str to Any
        What :func:`bag_kpis` returns for bag A and bag B.

    Returns
    -------
    str
        The text table printed by ``deepc-ros kpi BAG_A BAG_B`` (A, B and B - A per KPI).
    """
    lines = [f"A = {_header(a)}", f"B = {_header(b)}"]
    groups = [("closed loop", a["closed_loop"], b["closed_loop"])]
    for m in dict.fromkeys(list(a["methods"]) + list(b["methods"])):
        groups.append((f"method {m}", a["methods"].get(m), b["methods"].get(m)))
    width = max(len(label) for _, label, _ in METRICS) + 2
    lines.append(f"{'':<{width}} {'A':>12} {'B':>12} {'B - A':>12}")
    for title, da, db in groups:
        lines.append(title)
        for key, label, spec in METRICS:
            va = None if da is None else da.get(key)
            vb = None if db is None else db.get(key)
            diff = (vb - va) if va is not None and vb is not None else None
            dspec = "+d" if spec == "d" else "+" + spec
            lines.append(f"  {label:<{width - 2}} {_fmt(va, spec):>12} {_fmt(vb, spec):>12} "
                         f"{_fmt(diff, dspec):>12}")
    lines.append(f"(settle: first {a['settle_hours']:g} h after identification excluded)")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------

def write_plots(run: RecordedRun, k: Dict[str, Any], out: Path, prefix: str = "") -> List[Path]:
    """Figures of a recorded run.

    Temperature (with reference, one panel per segment), heating power, solve times.

    Parameters
    ----------
    run : RecordedRun
        The recorded run.
    k : dict of str to Any
        Its KPIs (:func:`bag_kpis`), which give the segments and the settle window.
    out : Path
        The folder written (created if missing).
    prefix : str
        Prepended to every file name (e.g. ``a_`` for the first of two bags).

    Returns
    -------
    list of Path
        ``<prefix>temperature.png``, ``<prefix>heating_power.png`` and ``<prefix>solve_times.png``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    hours = run.k * DT_S / 3600.0
    y_true, y_meas = run.series(run.y_true), run.series(run.y_measured)
    paths: List[Path] = []
    segs = k["segments"] or [{"method": "", "k_first": int(run.k[0]), "k_last": int(run.k[-1])}]

    cutoff = None  # end of the settle window, shaded where it overlaps a segment
    if k["closed_loop"] is not None:
        cutoff = k["closed_loop"]["k_first"] + settle_steps(k["settle_hours"])
    fig, axes = plt.subplots(len(segs), 1, figsize=(9, 2.4 * len(segs) + 0.6), squeeze=False)
    for ax, seg in zip(axes[:, 0], segs):
        sel = (run.k >= seg["k_first"]) & (run.k <= seg["k_last"])
        if cutoff is not None and seg["k_first"] < cutoff:
            ax.axvspan(seg["k_first"] * DT_S / 3600.0, min(cutoff, seg["k_last"] + 1) * DT_S
                       / 3600.0, color="0.85", lw=0, label="not evaluated (settling)")
        ax.plot(hours[sel], y_meas[sel], lw=0.5, color="0.6", label="measured")
        ax.plot(hours[sel], y_true[sel], lw=1.0, color="C0", label="true")
        ax.step(hours[sel], run.reference[sel], where="post", lw=1.0, color="k", ls="--",
                label="reference")
        ax.set_ylabel("zone [°C]")
        ax.set_title(f"{seg['method']} k {seg['k_first']}-{seg['k_last']}", fontsize=9)
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("time [h]")
    fig.tight_layout()
    paths.append(out / f"{prefix}temperature.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 3))
    ax.step(hours, run.u, where="post", lw=0.7, color="k")
    for i, seg in enumerate(k["segments"]):
        lo, hi = seg["k_first"] * DT_S / 3600.0, (seg["k_last"] + 1) * DT_S / 3600.0
        ax.axvspan(lo, hi, color=f"C{i % 10}", alpha=0.12, lw=0)
        ax.text(lo, 1.0, seg["method"], transform=ax.get_xaxis_transform(), va="bottom",
                fontsize=8)
    ax.set_xlabel("time [h]")
    ax.set_ylabel("heating power [W]")
    fig.tight_layout()
    paths.append(out / f"{prefix}heating_power.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 3.5))
    phase = np.array(run.phase, dtype=object)
    methods = np.array(run.method, dtype=object)
    names = list(k["methods"]) or ["-"]
    data = [run.solve_ms[(phase == PHASE_CONTROL) & (methods == m)] for m in names]
    if any(d.size for d in data):
        ax.boxplot([d if d.size else [np.nan] for d in data], tick_labels=names, whis=(5, 95))
        ax.set_yscale("log")
    ax.set_ylabel("solve time [ms]")
    ax.set_title("solve time per method (whiskers p5-p95)", fontsize=9)
    fig.tight_layout()
    paths.append(out / f"{prefix}solve_times.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------

def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="deepc-ros kpi", description=__doc__.splitlines()[0])
    p.add_argument("bags", nargs="+", metavar="BAG",
                   help="bag folder or .mcap file written by the recorder; two bags: compared")
    p.add_argument("--json", metavar="FILE", help="write the KPIs as JSON")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    p.add_argument("--settle-hours", type=float, default=3.0, metavar="H",
                   help="hours after the identification phase left out of RMSE and smoothness "
                        "(default 3)")
    p.add_argument("--namespace", default=None, help="one zone's namespace (e.g. /zone_02); "
                   "default: a bag with several zones gets a row per zone and the total")
    add_loop_node_arguments(p)
    args = p.parse_args(argv)
    if len(args.bags) > 2:
        p.error("give one bag, or two to compare")
    if not args.settle_hours >= 0:
        p.error(f"--settle-hours {args.settle_hours}: expected >= 0")
    return args


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``deepc-ros kpi``: print the KPI table(s), optionally write JSON and figures.

    Parameters
    ----------
    argv : sequence of str or None
        The command-line arguments (without the program name); None: ``sys.argv[1:]``.

    Returns
    -------
    int
        0; 1 if a bag (or a zone) has no closed-loop steps; 2 if a bag cannot be read.

    Raises
    ------
    SystemExit
        If the arguments are invalid (argparse's usage error, exit code 2).
    """
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        for output, what in ((args.json, "the JSON file"), (args.plots, "the figures")):
            if output:
                check_output_outside(output, args.bags, what)
        if args.namespace is None and len(args.bags) == 1:
            spaces = bag_namespaces(args.bags[0])
            if len(spaces) > 1 or (spaces and spaces[0] != "/"):
                return _main_zones(args, spaces)
        runs, results = [], []
        for bag in args.bags:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", BagTruncatedWarning)  # printed from notes below
                run = read_run(bag, namespace=args.namespace, plant_name=args.plant_name,
                               controller_name=args.controller_name)
            for note in run.notes:
                print(f"deepc-ros kpi: warning: {note}", file=sys.stderr)
            runs.append(run)
            results.append(bag_kpis(run, args.settle_hours))
    except BagError as exc:
        print(f"deepc-ros kpi: error: {exc}", file=sys.stderr)
        return 2
    if len(results) == 1:
        print(format_table(results[0]))
    else:
        print(format_comparison(*results))
    for run in runs:  # the plant's weather, from its latched weather_source
        print(f"{'' if len(runs) == 1 else str(run.path) + ': '}{weather_text(run.weather_source)}")
    for run in runs:  # what the controller's rules left out (deepc_ros.bags.recorded.read_run)
        print(f"skipped messages{'' if len(runs) == 1 else ' ' + str(run.path)}: "
              f"{skipped_text(run.skipped)}")
    if args.json:
        doc = results[0] if len(results) == 1 else {"bags": results}
        print(f"wrote {write_json(args.json, doc)}")
    if args.plots:
        for i, (run, k) in enumerate(zip(runs, results)):
            prefix = "" if len(runs) == 1 else f"{'ab'[i]}_"
            for path in write_plots(run, k, Path(args.plots), prefix):
                print(f"wrote {path}")
    return 0 if all(r["closed_loop"] is not None for r in results) else 1


def _main_zones(args: argparse.Namespace, spaces: List[str]) -> int:
    """``deepc-ros kpi`` of a bag with several zones (namespaces): the zones table."""
    runs: Dict[str, RecordedRun] = {}
    try:
        for ns in spaces:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", BagTruncatedWarning)
                runs[ns] = read_run(args.bags[0], namespace=ns, plant_name=args.plant_name,
                                    controller_name=args.controller_name)
            for note in runs[ns].notes:
                print(f"deepc-ros kpi: warning: {ns}: {note}", file=sys.stderr)
    except BagError as exc:
        print(f"deepc-ros kpi: error: {exc}", file=sys.stderr)
        return 2
    z = zones_kpis(runs, args.settle_hours)
    print(format_zones_table(z))
    if args.json:
        print(f"wrote {write_json(args.json, z)}")
    if args.plots:
        for ns, run in runs.items():
            prefix = ns.strip("/").replace("/", "_")
            for path in write_plots(run, z["zones"][ns], Path(args.plots),
                                    f"{prefix}_" if prefix else "root_"):
                print(f"wrote {path}")
    return 0 if all(k["closed_loop"] is not None for k in z["zones"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
