# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A heating season on measured weather: the four methods, both gains scenarios, November to March.

``deepc-ros study --season [--weather FILE] [--seeds N] [--reidentify-days N] [--out DIR]``.
Each run identifies once at the start, as the paper does: the identification experiment takes
the ``ident_steps`` (default 5 days) before 1 November, then the controller runs in closed loop
from 1 November 00:00 to 31 March 24:00 (151 days, 21,744 steps) on the weather file
(deepc_ros/sim/weather.py; default pvlib's Greensboro NC TMY3). With ``--reidentify-days N`` the
data model is rebuilt every N days from the most recent ``ident_steps`` closed-loop samples; a
rebuild that fails (closed-loop data need not be persistently exciting) keeps the model in use
and is counted.

Seeds vary the measurement noise and the excitation signal (the weather is the file's); runs are
spread over the studies' runner (runner.py: 2 local processes, or a Dask cluster) like the
Monte-Carlo study. The report gives the KPIs per
method and month (the paper's and the field's, deepc_ros.metrics), the paper's findings C1-C5
with 95 % Student-t intervals over the seeds of the numbers that decide them
(deepc_ros.studies.statistics.interval), and the hours per month with the heater at its 600 W
limit.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from deepc_ros.config import DT_S, STEPS_PER_DAY, ConfigError, to_dict
from deepc_ros.control import methods as method_table
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.identification import IdentificationData
from deepc_ros.jsonio import write_json
from deepc_ros.metrics import settle_steps, summarize
from deepc_ros.sim.building import BuildingPlant
from deepc_ros.sim.loop import Trajectory
from deepc_ros.studies import presentation
from deepc_ros.studies.markdown import heading, join, md_table, paragraph
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.statistics import interval

__all__ = [
    "SEASON_START", "SEASON_DAYS", "MONTHS", "default_weather_file", "SeasonRun", "run_season_one",
    "season_findings", "run_season", "report", "add_arguments", "cli_run",
]

SEASON_START = "11-01"  # first closed-loop day
SEASON_DAYS = 151  # 1 November .. 31 March of a typical (365-day) year
MONTHS = ("Nov", "Dec", "Jan", "Feb", "Mar")
_MONTH_NUMBERS = (11, 12, 1, 2, 3)
SIMILAR_REL = 0.10  # C3: DeePC RMSE spread within 10 % of their mean (as deepc_ros.studies.study)
OP_IV_REL = 0.01  # C4: OP and IV RMSE within 1 %


def default_weather_file() -> str:
    """The TMY3 file that pvlib ships: Greensboro NC (USAF 723170).

    Returns
    -------
    str
        Its path.
    """
    import importlib.util

    spec = importlib.util.find_spec("pvlib")  # found, not imported (pandas and pvlib take ~1 s)
    if spec is None or spec.origin is None:
        raise ConfigError("pvlib is not installed: it ships the default weather file; give "
                          "--weather FILE")
    return str(Path(spec.origin).parent / "data" / "723170TYA.CSV")


def _ident_start(ident_steps: int) -> str:
    """The month-day at which the identification must start to end at 1 November 00:00."""
    days = int(np.ceil(ident_steps / STEPS_PER_DAY))
    start = _dt.date(2001, 11, 1) - _dt.timedelta(days=days)
    return f"{start.month:02d}-{start.day:02d}"


@dataclass(frozen=True)
class SeasonRun:
    """One run of the season study.

    Attributes
    ----------
    cfg : StudyConfig
        Plant (with its weather file) and controller.
    scenario : str
        ``with_gains`` or ``without_gains``.
    method : str
        A registered method.
    seed : int
        Noise and excitation seed.
    days : int
        Closed-loop days.
    reidentify_days : int
        Days between re-identifications; 0 = identified once.
    """

    cfg: StudyConfig
    scenario: str
    method: str
    seed: int
    days: int = SEASON_DAYS
    reidentify_days: int = 0

    @property
    def cost(self) -> float:
        """Expected run time (relative), for starting the longest first.

        The DeePC methods' QPs take more OSQP iterations per step than ARX's (about 75 against
        50): starting them first leaves the short runs for the end, where one worker would
        otherwise wait for the other's last long one.
        """
        return 1.5 if method_table.get(self.method).is_deepc else 1.0

    def describe(self) -> str:
        """The run in words, for a message.

        Returns
        -------
        str
            Seed, method and scenario.
        """
        return f"season: seed {self.seed}, method {self.method}, scenario {self.scenario}"


def run_season_one(run: SeasonRun) -> dict[str, Any]:
    """One closed loop over the season, with optional re-identification; KPIs overall and per month.

    Parameters
    ----------
    run : SeasonRun
        What to run.

    Returns
    -------
    dict
        ``scenario``, ``method``, ``seed``, ``kpi`` (deepc_ros.metrics.summarize over the
        closed loop, first ``settle_hours`` left out, plus ``steady_offset``), ``months``
        (month -> summarize over its days), ``reidentified`` and ``reidentify_failed``
        (counts), ``weather`` (the file's ``site`` and ``kind``; None for generated weather) and
        ``run_s`` (wall-clock seconds).
    """
    from deepc_ros.studies.study import steady_offset

    t0 = time.perf_counter()
    cfg = run.cfg
    start = _ident_start(cfg.controller.ident_steps)
    lead_days = int(np.ceil(cfg.controller.ident_steps / STEPS_PER_DAY))
    plant_cfg = replace(cfg.plant, scenario=run.scenario, seed=run.seed, weather_start=start)
    ctrl_cfg = replace(cfg.controller, method=run.method, noise_variance=plant_cfg.noise_variance,
                       excitation_seed=cfg.controller.excitation_seed + run.seed)
    ctrl = ClosedLoopController(ctrl_cfg)
    # an experiment shorter than whole days is followed by closed-loop "lead" steps up to
    # 1 November 00:00, which the KPIs leave out
    lead = lead_days * STEPS_PER_DAY
    n = lead + run.days * STEPS_PER_DAY
    plant = BuildingPlant(plant_cfg, n, horizon=ctrl_cfg.tf)
    y_true, y_meas, u = np.empty(n), np.empty(n), np.empty(n)
    rows = []
    every = run.reidentify_days * STEPS_PER_DAY
    reid, failed = 0, 0
    for k in range(n):
        obs = plant.observe()
        if every and k > lead and (k - lead) % every == 0:
            T = ctrl_cfg.ident_steps
            try:
                data = IdentificationData(u[k - T:k].copy(), plant.w[k - T:k, :2].copy(),
                                          np.r_[y_meas[k - T:k], obs.y_measured])
                ctrl.set_model(ctrl.build_model(data))
                reid += 1
            except Exception:  # noqa: BLE001  (closed-loop data may not identify: keep the model)
                failed += 1
        uk = ctrl.step(k, obs.y_measured, obs.forecast)
        plant.step(uk)
        y_true[k], y_meas[k], u[k] = obs.y_true, obs.y_measured, uk
        rows.append(ctrl.last)
    phase = [s.phase if k >= lead else ("identification" if s.phase == "identification" else "lead")
             for k, s in enumerate(rows)]
    traj = Trajectory(
        k=np.arange(n), y_true=y_true, y_measured=y_meas, u=u,
        reference=np.array([s.reference for s in rows]), w=plant.w[:n].copy(), phase=phase,
        method=[s.method for s in rows], solve_ms=np.array([s.solve_ms for s in rows]),
        iterations=np.array([s.iterations for s in rows]),
        fallback=np.array([s.fallback for s in rows]),
        status=[s.status for s in rows])
    mask = traj.control_mask()
    bounds = (ctrl_cfg.u_min, ctrl_cfg.u_max)
    settle = settle_steps(cfg.settle_hours)

    def kpis(sel: np.ndarray, skip: int) -> dict[str, Any]:
        return summarize(y_true[sel], y_meas[sel], u[sel], traj.reference[sel], traj.solve_ms[sel],
                         traj.fallback[sel], skip, u_bounds=bounds)

    k_all = kpis(mask, settle)
    k_all["steady_offset"] = steady_offset(traj, cfg.settle_hours)
    day = np.datetime64("2001-11-01") + (np.arange(n) - lead) // STEPS_PER_DAY
    month = (day.astype("datetime64[M]").astype(int) % 12) + 1
    months = {}
    for name, number in zip(MONTHS, _MONTH_NUMBERS):
        sel = mask & (month == number)
        if sel.any():
            months[name] = kpis(sel, settle if name == MONTHS[0] else 0)
    weather = None
    if plant_cfg.weather_file:
        from deepc_ros.sim.weather import read_weather  # read by the plant already: cached

        hw = read_weather(plant_cfg.weather_file)
        weather = {"site": hw.site, "kind": hw.kind}
    return {"scenario": run.scenario, "method": run.method, "seed": run.seed, "kpi": k_all,
            "months": months, "reidentified": reid, "reidentify_failed": failed,
            "weather": weather, "run_s": time.perf_counter() - t0}


def _deciding(by: dict[str, dict]) -> dict[str, float]:
    """The numbers that decide C1-C4 for one seed and scenario (method -> KPIs)."""
    deepc = [m for m in by if method_table.get(m).is_deepc]
    out: dict[str, float] = {}
    if "arx" in by and deepc:
        out["C1"] = by["arx"]["rmse"] - min(by[m]["rmse"] for m in deepc)
        out["C2"] = by["arx"]["smoothness"] - max(by[m]["smoothness"] for m in deepc)
    if len(deepc) >= 2:
        r = np.array([by[m]["rmse"] for m in deepc])
        out["C3"] = float((r.max() - r.min()) / r.mean())
    if "op" in by and "iv" in by:
        out["C4"] = abs(by["op"]["rmse"] - by["iv"]["rmse"]) / by["iv"]["rmse"]
    return out


FINDINGS = {
    "C1": ("ARX-MPC has the smallest tracking RMSE", "RMSE_ARX - min RMSE_DeePC [K]",
           lambda iv: iv["hi"] < 0),
    "C2": ("ARX-MPC has the smoothest input", "smoothness_ARX - max smoothness_DeePC",
           lambda iv: iv["lo"] > 0),
    "C3": ("the DeePC variants perform similarly", "(max - min) / mean of the DeePC RMSEs",
           lambda iv: iv["hi"] <= SIMILAR_REL),
    "C4": ("OP and IV DeePC are nearly identical", "abs(RMSE_OP - RMSE_IV) / RMSE_IV",
           lambda iv: iv["hi"] <= OP_IV_REL),
    "C5": ("OP and IV DeePC show a steady-state offset under internal gains, BL and ARX do not",
           "min(|shift_OP|, |shift_IV|) - 2 max(|shift_ARX|, |shift_BL|) [K], shift = "
           "offset with minus without gains", lambda iv: iv["lo"] > 0),
}


def season_findings(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The paper's findings C1-C5 with 95 % intervals over the seeds of their deciding numbers.

    A finding counts as reproduced when the whole interval lies on its side (with one seed: the
    value itself).

    Parameters
    ----------
    results : list of dict
        What :func:`run_season_one` returns, for every seed, scenario and method.

    Returns
    -------
    list of dict
        ``id``, ``finding``, ``scenario``, ``quantity``, ``interval`` (statistics.interval of the
        per-seed values), ``values`` and ``reproduced``.
    """
    by_seed: dict[int, dict[str, dict[str, dict]]] = {}
    for r in results:
        by_seed.setdefault(r["seed"], {}).setdefault(r["scenario"], {})[r["method"]] = r["kpi"]
    per: dict[tuple[str, str], list[float]] = {}
    for seed, scen in sorted(by_seed.items()):
        for sc, by in scen.items():
            for cid, v in _deciding(by).items():
                per.setdefault((cid, sc), []).append(float(v))
        if "with_gains" in scen and "without_gains" in scen and all(
                m in scen["with_gains"] and m in scen["without_gains"]
                for m in ("arx", "op", "bl", "iv")):
            shift = {m: scen["with_gains"][m]["steady_offset"]
                     - scen["without_gains"][m]["steady_offset"]
                     for m in ("arx", "op", "bl", "iv")}
            v = min(abs(shift["op"]), abs(shift["iv"])) - 2 * max(abs(shift["arx"]),
                                                                  abs(shift["bl"]))
            per.setdefault(("C5", "with_gains vs without_gains"), []).append(float(v))
    out = []
    for (cid, sc), values in per.items():
        finding, quantity, decide = FINDINGS[cid]
        iv = interval(values)
        if iv["n"] == 1:
            iv_decide = {"lo": iv["mean"], "hi": iv["mean"]}
        else:
            iv_decide = iv
        out.append({"id": cid, "finding": finding, "scenario": sc, "quantity": quantity,
                    "interval": iv,
                    "values": values, "reproduced": bool(decide(iv_decide))})
    return sorted(out, key=lambda f: (f["id"], f["scenario"]))


def _run_line(done: int, total: int, run: SeasonRun, r: dict[str, Any]) -> str:
    """The progress line of a finished run (when stderr is not a terminal)."""
    k = r["kpi"]
    return (f"[{done}/{total}] seed {r['seed']} {r['scenario']:13s} {r['method']:3s}  RMSE "
            f"{k['rmse']:.4f} K  discomfort {k['tdis_kh']:.1f} K h  energy "
            f"{k['energy_kwh']:.0f} kWh  ({r['run_s']:.1f} s)")


def run_season(cfg: StudyConfig, seeds: int = 2, reidentify_days: int = 0, days: int = SEASON_DAYS,
               workers: int = 2, out: Path | None = None, progress: bool = True,
               command: str = "deepc-ros study --season",
               executor: Any = None) -> dict[str, Any]:
    """Every seed x scenario x method over the season; write kpi.json and report.md to ``out``.

    Parameters
    ----------
    cfg : StudyConfig
        Methods, scenarios, plant (its ``weather_file``; "" uses :func:`default_weather_file`),
        controller, first seed and settling time.
    seeds : int, optional
        Number of seeds, ``cfg.seed`` .. ``cfg.seed + seeds - 1``.
    reidentify_days : int, optional
        Days between re-identifications; 0 identifies once.
    days : int, optional
        Closed-loop days from 1 November (151 = to 31 March).
    workers : int, optional
        Processes of the pool.
    out : Path or None, optional
        Folder written (created if missing); None writes nothing.
    progress : bool, optional
        A line per run on stderr.
    command : str, optional
        The command line recorded in the report.
    executor : runner.Executor or None, optional
        Where the runs execute (:mod:`deepc_ros.studies.runner`); None: ``workers`` local
        processes (this process for one).

    Returns
    -------
    dict
        ``runs`` (every :func:`run_season_one` result), ``summary`` (scenario -> method ->
        KPI -> interval over seeds), ``months`` (scenario -> method -> month -> mean over seeds),
        ``findings`` (:func:`season_findings`), ``config``, ``weather``, ``command``, ``wall_s``.

    Raises
    ------
    ConfigError
        For fewer than one seed or day, or negative ``reidentify_days``.
    """
    if seeds < 1 or days < 1 or reidentify_days < 0:
        raise ConfigError(f"seeds={seeds}, days={days}, reidentify_days={reidentify_days}: "
                          "expected seeds >= 1, days >= 1, reidentify_days >= 0")
    t0 = time.perf_counter()
    if not cfg.plant.weather_file:
        cfg = replace(cfg, plant=replace(cfg.plant, weather_file=default_weather_file()))
    runs = [SeasonRun(cfg, sc, m, cfg.seed + s, days, reidentify_days)
            for s in range(seeds) for sc in cfg.scenarios for m in cfg.methods]
    from deepc_ros.studies import runner

    if executor is None:
        executor = runner.executor_from_options(workers)
    results = runner.run(runs, run_season_one, executor, progress=progress, line=_run_line,
                         label="season")
    workers = executor.workers or workers
    summary: dict[str, dict[str, dict[str, Any]]] = {}
    months: dict[str, dict[str, dict[str, Any]]] = {}
    for sc in cfg.scenarios:
        summary[sc], months[sc] = {}, {}
        for m in cfg.methods:
            rs = [r for r in results if r["scenario"] == sc and r["method"] == m]
            keys = [k for k, v in rs[0]["kpi"].items() if isinstance(v, (int, float))]
            summary[sc][m] = {k: interval([r["kpi"][k] for r in rs]) for k in keys}
            months[sc][m] = {mo: {k: float(np.mean([r["months"][mo][k] for r in rs]))
                                  for k in rs[0]["months"][mo]
                                  if isinstance(rs[0]["months"][mo][k], (int, float))}
                             for mo in rs[0]["months"]}
    hw = results[0]["weather"]  # read in the workers: the main process needs no pvlib
    result = {"command": command, "seeds": list(range(cfg.seed, cfg.seed + seeds)), "days": days,
              "reidentify_days": reidentify_days,
              "weather": {"file": Path(cfg.plant.weather_file).name, "site": hw["site"],
                          "kind": hw["kind"],
                          "closed_loop_from": SEASON_START,
                          "identification_from": _ident_start(cfg.controller.ident_steps)},
              "summary": summary, "months": months, "findings": season_findings(results),
              "runs": [{k: v for k, v in r.items() if k not in ("run_s", "weather")}
                       | {"run_s": r["run_s"]} for r in results],
              "config": _portable(to_dict(cfg)), "workers": workers,
              "wall_s": time.perf_counter() - t0}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "kpi.json", result)
        (out / "report.md").write_text(report(result))
    return result


def _portable(config: dict[str, Any]) -> dict[str, Any]:
    """The config with the weather file as its name: the report names no path of this machine."""
    config["plant"]["weather_file"] = Path(config["plant"]["weather_file"]).name
    return config


def _ci(iv: dict[str, float], spec: str) -> str:
    if not np.isfinite(iv.get("lo", np.nan)):
        return format(iv["mean"], spec)
    return f"{format(iv['mean'], spec)} [{format(iv['lo'], spec)}, {format(iv['hi'], spec)}]"


SEASON_BUDGET_S = 60.0  # the wall time the study should take on the 2-core machine


def _reidentifications(runs: list[dict[str, Any]]) -> str:
    """How often the runs re-identified, and how often the closed-loop data did not identify."""
    done = sorted({int(r["reidentified"]) for r in runs})
    failed = sum(int(r["reidentify_failed"]) for r in runs)
    each = "/".join(str(n) for n in done)
    return (f"{each} times per run, {failed} attempt{'s' if failed != 1 else ''} over all runs "
            "kept the model because the data did not identify")


def _run_time_note(result: dict[str, Any]) -> list[str]:
    """What the study cost per closed-loop step and how many seeds fit :data:`SEASON_BUDGET_S`."""
    runs = result["runs"]
    workers = int(result.get("workers", 2))
    ident = int(result["config"]["controller"]["ident_steps"])
    lead = int(np.ceil(ident / STEPS_PER_DAY)) * STEPS_PER_DAY
    steps = len(runs) * (lead + result["days"] * STEPS_PER_DAY)  # the identification is in the lead
    run_s = sum(r["run_s"] for r in runs)
    per_seed = run_s / len(result["seeds"]) / workers  # one seed's 8 runs on the pool
    fit = int(SEASON_BUDGET_S // per_seed) if per_seed > 0 else 0
    verdict = (f"{fit} seed(s) fit {SEASON_BUDGET_S:.0f} s at this cost" if fit >= 1 else
               f"not even one seed fits {SEASON_BUDGET_S:.0f} s at this cost, so the "
               f"report keeps its {len(result['seeds'])} seeds")
    return paragraph(
        f"Run time: {result['wall_s']:.0f} s wall for {len(runs)} runs on {workers} "
        f"worker processes, {run_s:.0f} s of run time for {steps:,} steps (the identification "
        f"days included): {1e3 * run_s / steps:.2f} ms per step, about {per_seed:.0f} s of wall "
        "time per seed. Most of a step is the OSQP solve and the controller's fixed per-step work "
        f"(bench/README.md, section season, measures it against the plain closed loop); {verdict}. "
        "`--season-days N` shortens the season for a quick look.")


def _span(values: list[float], spec: str) -> str:
    lo, hi = min(values), max(values)
    return (format(lo, spec) if format(lo, spec) == format(hi, spec)
            else f"{format(lo, spec)}-{format(hi, spec)}")


def _overheating_section(result: dict[str, Any]) -> list[str]:
    """Why the season's RMSE is large: the hours at 0 W per month beside discomfort and RMSE.

    The plant can only heat (u_min = 0 W, no cooling): while solar and internal gains hold the
    zone above its set point every controller can only switch the heater off, so the error of
    those hours is the weather's, not the method's.
    """
    rows = []
    for sc, by in result["months"].items():
        for mo in MONTHS:
            ks = [months[mo] for months in by.values() if mo in months]
            if not ks:
                continue
            hours = ks[0]["evaluated_steps"] * DT_S / 3600.0
            rows.append([sc, mo, f"{hours:.0f}", _span([k["saturated_min_h"] for k in ks], ".0f"),
                         _span([100.0 * k["saturated_min_h"] / hours for k in ks], ".0f"),
                         _span([k["tdis_kh"] for k in ks], ".0f"),
                         _span([k["rmse"] for k in ks], ".2f")])
    if not rows:
        return []
    return (heading("Why the season's RMSE is large: overheating without cooling")
            + paragraph("The heater is the only actuator and it can only heat (u_min = 0 W); the "
                        "building has no cooling. When the solar gains (and, in the with-gains "
                        "scenario, the internal gains) hold the zone above its set point, the best "
                        "any controller can do is switch the heater off and wait for the zone to "
                        "cool, so the error of those hours belongs to the weather, not to the "
                        "method. The table gives, per month, the hours with the input at 0 W and "
                        "their share of the month's evaluated hours, beside the month's discomfort "
                        "and RMSE (the range over the methods of the means over the seeds). The "
                        "months with the most hours at 0 W (November, February and March, milder "
                        "and with more sun per hour of heating demand) carry almost all of the "
                        "discomfort and the large RMSE; in January, when the heater is needed "
                        "almost all the time, every method tracks the set point to about 0.3-0.4 "
                        "K. The season's RMSE therefore measures mostly the missing cooling, not "
                        "the controllers.")
            + md_table(("scenario", "month", "hours", "at 0 W [h]", "at 0 W [%]",
                        "discomfort [K h]", "RMSE [K]"),
                       rows) + [""])


def report(result: dict[str, Any]) -> str:
    """The season study's report.md.

    Parameters
    ----------
    result : dict
        What :func:`run_season` returns.

    Returns
    -------
    str
        Markdown: command and weather, KPIs per method (with intervals over the seeds) and per
        month, the hours at the heater's limit per month, and the findings C1-C5.
    """
    w = result["weather"]
    n_seeds = len(result["seeds"])
    parts = [["# deepc_ros heating-season study", ""] + paragraph(
        f"Generated by `{result['command']}` in {result['wall_s']:.0f} s. Weather: `{w['file']}` "
        f"({w['site']}, {w['kind'].upper()}; dry-bulb temperature interpolated between hourly "
        "stamps, GHI held over its hour as the model's solar input). Identification from "
        f"{w['identification_from']} (identified once"
        + (f", re-identified every {result['reidentify_days']} days from the latest "
           f"closed-loop data: {_reidentifications(result['runs'])}"
           if result["reidentify_days"] else "")
        + f"), closed loop from {w['closed_loop_from']} for {result['days']} days; seeds "
        f"{result['seeds'][0]}..{result['seeds'][-1]} ({n_seeds}) vary the measurement "
        "noise and the excitation. Values are means over the seeds with 95 % Student-t intervals "
        "in brackets.")
        + _run_time_note(result)]
    for sc, by in result["summary"].items():
        rows = [[presentation.label(m), _ci(k["rmse"], ".4f"), _ci(k["smoothness"], ".4f"),
                 _ci(k["tdis_kh"], ".1f"), _ci(k["energy_kwh"], ".0f"), _ci(k["peak_w"], ".0f"),
                 _ci(k["saturated_max_h"], ".1f"), _ci(k["time_ratio"], ".1e"),
                 _ci(k["fallbacks"], ".0f")]
                for m, k in by.items()]
        parts.append(heading(f"Season, {sc.replace('_', ' ')}")
                     + md_table(("Controller", "RMSE [K]", "Smoothness", "discomfort [K h]",
                                 "energy [kWh]",
                                 "peak [W]", "at 600 W [h]", "time ratio", "fallbacks"), rows)
                     + [""])
        mo_rows = []
        for m, months in result["months"][sc].items():
            for mo, k in months.items():
                mo_rows.append([presentation.label(m), mo, f"{k['rmse']:.4f}",
                                f"{k['smoothness']:.4f}",
                                f"{k['tdis_kh']:.1f}", f"{k['energy_kwh']:.0f}",
                                f"{k['saturated_max_h']:.1f}",
                                f"{k['saturated_min_h']:.1f}"])
        parts.append(heading(f"Per month, {sc.replace('_', ' ')}", 3)
                     + md_table(("Controller", "month", "RMSE [K]", "Smoothness",
                                 "discomfort [K h]",
                                 "energy [kWh]", "at u_max [h]", "at u_min [h]"), mo_rows) + [""])
    lim_rows = []
    for sc, by in result["months"].items():
        for m, months in by.items():
            lim_rows.append([sc, presentation.label(m)]
                            + [f"{months[mo]['saturated_max_h']:.1f}"
                               if mo in months else "-" for mo in MONTHS])
    parts.append(heading("Where the heater's 600 W limit binds")
                 + paragraph("Hours per month with the input at u_max (mean over the seeds); "
                             "the colder the month, the longer the controllers run the heater "
                             "at its limit.")
                 + md_table(("scenario", "Controller") + MONTHS, lim_rows) + [""])
    parts.append(_overheating_section(result))
    f_rows = [[f["id"], f["finding"], f["scenario"], f["quantity"], _ci(f["interval"], ".4f"),
               "yes" if f["reproduced"] else "no"] for f in result["findings"]]
    parts.append(heading("The paper's findings C1-C5")
                 + paragraph("Each finding is decided by a number per seed; reproduced when its "
                             "95 % interval over the seeds lies on the finding's side (C1 < 0, C2 "
                             "> 0, C3 <= 10 %, C4 <= 1 %, C5 > 0).")
                 + md_table(("", "finding", "scenario", "deciding number", "mean [95 % interval]",
                             "reproduced"),
                            f_rows) + [""])
    return join(*parts)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The season study's options on ``deepc-ros study``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The study's parser (it has --weather, --seed, --methods, --scenarios, --out already).
    """
    g = p.add_argument_group("heating-season study (--season)")
    g.add_argument("--season", action="store_true",
                   help="November to March on the weather file (default pvlib's Greensboro TMY3), "
                        "report in --out (docs/season is the committed one)")
    g.add_argument("--season-seeds", type=int, default=2, metavar="N",
                   help="seeds of the season study (default 2)")
    g.add_argument("--season-days", type=int, default=SEASON_DAYS, metavar="N",
                   help=f"closed-loop days from 1 November (default {SEASON_DAYS}, to 31 March)")
    g.add_argument("--reidentify-days", type=int, default=0, metavar="N",
                   help="rebuild the data model every N days from the latest closed-loop data "
                        "(default 0: never)")
    g.add_argument("--season-workers", type=int, default=2, metavar="N",
                   help="processes (default 2)")


def cli_run(args: argparse.Namespace, cfg: StudyConfig) -> int:
    """Run the season study from parsed ``deepc-ros study --season`` arguments.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.
    cfg : StudyConfig
        The study config built from them.

    Returns
    -------
    int
        The exit status, 0.
    """
    if args.start:
        raise ConfigError("--season sets the start (identification before 1 November); --start "
                          "does not apply")
    cmd = ["deepc-ros study --season"]
    if args.weather:
        cmd.append(f"--weather {args.weather}")
    cmd.append(f"--season-seeds {args.season_seeds}")
    if args.season_days != SEASON_DAYS:
        cmd.append(f"--season-days {args.season_days}")
    if args.reidentify_days:
        cmd.append(f"--reidentify-days {args.reidentify_days}")
    cmd.append(f"--out {args.out}")
    from deepc_ros.studies import runner

    workers = args.season_workers if args.dask_local is None else args.dask_local
    executor = runner.executor_from_options(workers, args.scheduler, args.dask_local)
    result = run_season(cfg, seeds=args.season_seeds, reidentify_days=args.reidentify_days,
                        days=args.season_days, workers=workers, out=Path(args.out),
                        progress=not args.quiet, command=" ".join(cmd), executor=executor)
    for f in result["findings"]:
        print(f"[{'reproduced' if f['reproduced'] else 'not reproduced'}] {f['id']} {f['finding']} "
              f"({f['scenario']}): {_ci(f['interval'], '.4f')}")
    print(f"season study: {len(result['runs'])} runs in {result['wall_s']:.1f} s; wrote "
          f"{args.out}/report.md")
    return 0
