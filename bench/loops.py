# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Per-step controller time in the closed loop (condensed vs lifted) and the sweep over T."""
from __future__ import annotations

import time
from typing import Any, Dict, List, Sequence

from deepc_ros.config import PlantConfig
from deepc_ros.control import methods
from deepc_ros.control.controller import build_qp
from deepc_ros.control.model import DataModel
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.loop import run_closed_loop

from .common import over_runs, ratio, step_stats

# Every registered method: the paper's four and the rest of the DeePC family (regularized DeePC,
# SPC, gamma-DDPC), each in its condensed form.
METHODS = methods.names()


def closed_loop_steps(method: str, formulation: str, ident_steps: int, control_steps: int):
    """One closed loop; per-step times (ms) and OSQP iterations of its control steps."""
    cfg = ControllerConfig(method=method, formulation=formulation, ident_steps=ident_steps)
    traj, ctrl = run_closed_loop(PlantConfig(), cfg, control_steps)
    mask = traj.control_mask()
    return traj.solve_ms[mask], traj.iterations[mask], int(ctrl.fallbacks), ctrl


def steps_section(reps: int, days_steps: int, lifted_steps: int, ident_steps: int = 720,
                  log=print) -> Dict[str, Any]:
    """Per rep: every method condensed over ``days_steps``, those with a lifted form lifted.

    The DeePC methods are lifted over the first ``lifted_steps`` of the same loop; condensed/lifted
    ratios on that same window.
    """
    runs: List[Dict[str, Any]] = []
    fallbacks: Dict[str, int] = {}
    for rep in range(reps):
        run: Dict[str, Any] = {"condensed": {}, "lifted": {}, "condensed_over_lifted": {},
                               "condensed_window": {}}
        medians = {}
        for m in METHODS:
            ms, it, fb, _ = closed_loop_steps(m, "condensed", ident_steps, days_steps)
            run["condensed"][m] = step_stats(ms, it)
            medians[m] = run["condensed"][m]["median_ms"]
            fallbacks[f"condensed/{m}"] = fallbacks.get(f"condensed/{m}", 0) + fb
            if methods.get(m).lifted is not None and lifted_steps > 0:  # ARX: condensed only
                t0 = time.perf_counter()
                lms, lit, lfb, _ = closed_loop_steps(m, "lifted", ident_steps, lifted_steps)
                fallbacks[f"lifted/{m}"] = fallbacks.get(f"lifted/{m}", 0) + lfb
                run["lifted"][m] = step_stats(lms, lit)
                win = step_stats(ms[:lifted_steps], it[:lifted_steps])
                run["condensed_window"][m] = win
                run["condensed_over_lifted"][m] = {
                    "median": ratio(win["median_ms"], run["lifted"][m]["median_ms"]),
                    "p95": ratio(win["p95_ms"], run["lifted"][m]["p95_ms"])}
                log(f"  steps rep {rep + 1}/{reps} {m} lifted {lifted_steps} steps in "
                    f"{time.perf_counter() - t0:.1f} s (median {run['lifted'][m]['median_ms']:.1f} "
                    "ms)")
        run["slowest_over_fastest_median"] = ratio(max(medians.values()), min(medians.values()))
        log(f"  steps rep {rep + 1}/{reps}: condensed medians " +
            ", ".join(f"{m} {v:.3f} ms" for m, v in medians.items()))
        runs.append(run)
    out = over_runs(runs)
    out["control_steps"] = {"condensed": days_steps, "lifted": lifted_steps}
    out["ident_steps"] = ident_steps
    out["fallbacks"] = fallbacks
    return out


def build_s(data, cfg: ControllerConfig, method: str) -> float:
    """One-off build time of a method: DataModel from the identification data plus its QP."""
    t0 = time.perf_counter()
    build_qp(DataModel(data, cfg), method)
    return time.perf_counter() - t0


def t_sweep_section(reps: int, ts: Sequence[int], control_steps: int, log=print) -> Dict[str, Any]:
    """Per rep and T: condensed per-step time and build time of every method; T_max/T_min ratio."""
    runs: List[Dict[str, Any]] = []
    for rep in range(reps):
        run: Dict[str, Any] = {str(T): {} for T in ts}
        run["ratio_median_tmax_over_tmin"] = {}
        for T in ts:
            for m in METHODS:
                ms, it, _, ctrl = closed_loop_steps(m, "condensed", T, control_steps)
                st = step_stats(ms, it)
                st["build_s"] = build_s(ctrl.model.data, ctrl.cfg, m)
                run[str(T)][m] = st
            log(f"  T sweep rep {rep + 1}/{reps} T={T}: " + ", ".join(
                f"{m} {run[str(T)][m]['median_ms']:.3f} ms / build {run[str(T)][m]['build_s']:.2f} "
                "s"
                for m in METHODS))
        lo, hi = str(min(ts)), str(max(ts))
        for m in METHODS:
            run["ratio_median_tmax_over_tmin"][m] = ratio(run[hi][m]["median_ms"],
                                                          run[lo][m]["median_ms"])
        runs.append(run)
    out = over_runs(runs)
    out["T"] = list(ts)
    out["control_steps"] = control_steps
    return out
