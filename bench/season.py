# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The heating-season study's wall time and throughput, against the plain closed loop's step.

Each run: the season study (``deepc_ros.studies.season.run_season``: every seed x scenario x
method on pvlib's Greensboro TMY3, a process pool of ``workers``), then, in the same run, the
baseline: the plain condensed closed loop (``run_closed_loop``, OP, the generated weather) over
the same number of closed-loop steps as one season run, timed per step. The ratio compares the
season's cost per step and worker with that baseline: near 1 means the season costs what its
closed-loop steps cost, and the pool spreads them evenly.
"""
from __future__ import annotations

import time
from dataclasses import replace
from typing import Any, Dict, List

from deepc_ros.config import STEPS_PER_DAY, PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.loop import run_closed_loop
from deepc_ros.studies.season import run_season
from deepc_ros.studies.settings import StudyConfig

from .common import over_runs, ratio


def season_section(reps: int, days: int, seeds: int, workers: int = 2, log=print) -> Dict[str, Any]:
    """Per rep: the season study of ``days`` days and ``seeds`` seeds, then the baseline loop."""
    runs: List[Dict[str, Any]] = []
    cfg = StudyConfig()
    for rep in range(reps):
        t0 = time.perf_counter()
        result = run_season(cfg, seeds=seeds, days=days, workers=workers, out=None, progress=False)
        wall = time.perf_counter() - t0
        n_runs = len(result["runs"])
        lead = -(-cfg.controller.ident_steps // STEPS_PER_DAY) * STEPS_PER_DAY
        # every step of every run: the identification days up to 1 November, then the season
        steps = n_runs * (lead + days * STEPS_PER_DAY)
        run_s = sum(r["run_s"] for r in result["runs"])
        # the baseline, same run: the plain loop over one season run's closed-loop steps
        ctrl = replace(ControllerConfig(), method="op")
        control = lead + days * STEPS_PER_DAY - ctrl.ident_steps  # the same steps as one season run
        tb = time.perf_counter()
        run_closed_loop(PlantConfig(), ctrl, control)
        base_s = time.perf_counter() - tb
        base_ms = 1e3 * base_s / (ctrl.ident_steps + control)
        per_step_worker_ms = 1e3 * wall * workers / steps
        runs.append({"wall_s": wall, "runs_s": run_s, "steps_per_s": steps / wall,
                     "ms_per_step_per_worker": per_step_worker_ms, "baseline_ms_per_step": base_ms,
                     "season_over_baseline": ratio(per_step_worker_ms, base_ms)})
        log(f"  season rep {rep}: {n_runs} runs x {days} days in {wall:.1f} s, {steps / wall:.0f} "
            f"steps/s, {per_step_worker_ms:.3f} ms/step/worker vs plain loop {base_ms:.3f} ms/step")
    out = over_runs(runs)
    out.update(days=days, seeds=seeds, workers=workers, runs=n_runs, steps=steps,
               command=f"deepc-ros study --season --season-seeds {seeds} --season-days {days}")
    return out
