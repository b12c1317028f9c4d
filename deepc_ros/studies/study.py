# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The offline study: the paper's Tab. kpi and kpi_noin, Figs. 1-5, and a report.

For each scenario (with and without internal gains) and each method, one
closed loop: the identification experiment, then ``days`` of receding-horizon
control. The first ``settle_hours`` of control are excluded from the KPIs, as
in the paper.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from deepc_ros.config import to_dict
from deepc_ros.control import methods as method_table
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.identification import IdentificationData
from deepc_ros.jsonio import write_json
from deepc_ros.metrics import COMFORT_BAND_K, FIELD_KPI_KEYS, settle_steps, summarize
from deepc_ros.sim.loop import Trajectory, run_closed_loop
from deepc_ros.studies import presentation
from deepc_ros.studies.markdown import heading, image, join, md_table, paragraph
from deepc_ros.studies.settings import StudyConfig

__all__ = [
    "run_study", "run_one", "StudyRun", "run_study_one", "findings", "table", "field_table",
]

# Labels and the paper's Tab. kpi / kpi_noin values come
# from the method table and how the studies show them (presentation: labels, the paper's KPIs).
SIMILAR_REL = 0.10  # "DeePC variants similar": RMSE spread within 10 % of their mean
OP_IV_REL = 0.01  # OP and IV RMSE within 1 %

# report.md: the columns of the KPI tables (Tab. kpi / kpi_noin) and the scenarios' section titles
TABLE_HEADER = ("Controller", "RMSE [K]", "paper", "Smoothness", "paper", "solve median [ms]",
                "p95 [ms]",
                "fallbacks")
SCENARIO_TITLES = {"with_gains": "With internal gains", "without_gains": "Without internal gains"}


def steady_offset(traj: Trajectory, settle_h: float = 3.0) -> float:
    """Mean tracking error y_true - r over the flat parts of the reference.

    A sample counts when the reference has not changed for ``settle_h`` hours,
    so transients after each set-point step are excluded.

    Parameters
    ----------
    traj : Trajectory
        A closed-loop run; only its control steps count.
    settle_h : float
        Hours the reference must have stayed unchanged.

    Returns
    -------
    float
        The mean offset [K]; NaN if no sample counts.
    """
    mask = traj.control_mask()
    r = traj.reference
    n = settle_steps(settle_h)
    flat = np.zeros_like(mask)
    since = 0
    for i in range(len(r)):
        since = since + 1 if i > 0 and r[i] == r[i - 1] else 0
        flat[i] = since >= n
    sel = mask & flat
    return float(np.mean(traj.y_true[sel] - r[sel])) if sel.any() else float("nan")


def run_one(cfg: StudyConfig, scenario: str, method: str,
            ident: IdentificationData | None = None) -> tuple[Trajectory, dict]:
    """One closed loop; with ``ident`` (e.g. from a recorded bag) no experiment, Tini warm-up.

    Parameters
    ----------
    cfg : StudyConfig
        The study's plant, controller, seed, length and settling time.
    scenario : str
        ``with_gains`` or ``without_gains``.
    method : str
        A registered method (the method table).
    ident : IdentificationData or None
        Identification data to start from; None runs the identification experiment first.

    Returns
    -------
    tuple of (Trajectory, dict)
        The run and its KPIs over the control steps (deepc_ros.metrics.summarize, the paper's
        Tab. kpi / kpi_noin) plus ``steady_offset``, ``u_min``, ``u_max``,
        ``iterations_median`` and, for ARX, ``arx_poles_abs_max``.
    """
    plant_cfg = replace(cfg.plant, scenario=scenario, seed=cfg.seed)
    ctrl_cfg = replace(cfg.controller, method=method, noise_variance=plant_cfg.noise_variance)
    controller = None if ident is None else ClosedLoopController(ctrl_cfg, ident=ident)
    traj, ctrl = run_closed_loop(plant_cfg, ctrl_cfg, cfg.control_steps, controller=controller)
    mask = traj.control_mask()
    k = summarize(traj.y_true[mask], traj.y_measured[mask], traj.u[mask], traj.reference[mask],
                  traj.solve_ms[mask], traj.fallback[mask], settle_steps(cfg.settle_hours),
                  u_bounds=(ctrl_cfg.u_min, ctrl_cfg.u_max))
    k["steady_offset"] = steady_offset(traj)
    k["u_min"] = float(traj.u[mask].min())
    k["u_max"] = float(traj.u[mask].max())
    k["iterations_median"] = float(np.median(traj.iterations[mask]))
    if method == "arx" and ctrl.model is not None:
        k["arx_poles_abs_max"] = float(np.max(np.abs(ctrl.model.arx_model.poles())))
    return traj, k


def findings(kpi: dict[str, dict[str, dict]]) -> list[dict[str, Any]]:
    """Each of the paper's findings: reproduced or not, with the numbers that decide it.

    Parameters
    ----------
    kpi : dict of str to dict of str to dict
        Scenario -> method -> KPIs, as :func:`run_one` returns them.

    Returns
    -------
    list of dict
        One record per finding that the methods present can decide: ``scenario``,
        ``finding``, ``reproduced`` (bool) and ``evidence`` (the deciding numbers).
    """
    out = []
    for sc, by in kpi.items():
        methods = list(by)
        deepc = [m for m in methods if method_table.get(m).is_deepc]
        if "arx" in by and deepc:
            best = min(by[m]["rmse"] for m in deepc)
            out.append({"scenario": sc, "finding": "ARX-MPC has the smallest tracking RMSE",
                        "reproduced": by["arx"]["rmse"] < best,
                        "evidence": f"ARX {by['arx']['rmse']:.4f} K vs best DeePC {best:.4f} K"})
            smooth = max(by[m]["smoothness"] for m in deepc)
            out.append({"scenario": sc, "finding": "ARX-MPC has the smoothest input",
                        "reproduced": by["arx"]["smoothness"] > smooth,
                        "evidence": f"ARX {by['arx']['smoothness']:.4f} vs smoothest DeePC "
                                    f"{smooth:.4f}"})
        if len(deepc) >= 2:
            r = np.array([by[m]["rmse"] for m in deepc])
            spread = float((r.max() - r.min()) / r.mean())
            out.append({"scenario": sc, "finding": "the DeePC variants perform similarly",
                        "reproduced": spread <= SIMILAR_REL,
                        "evidence": f"RMSE spread {100 * spread:.2f} % of their mean (threshold "
                                    f"{100 * SIMILAR_REL:.0f} %)"})
        if "op" in by and "iv" in by:
            rel = abs(by["op"]["rmse"] - by["iv"]["rmse"]) / by["iv"]["rmse"]
            out.append({"scenario": sc, "finding": "OP and IV DeePC are nearly identical",
                        "reproduced": rel <= OP_IV_REL,
                        "evidence": f"|RMSE_OP - RMSE_IV| / RMSE_IV = {100 * rel:.3f} % "
                                    "(threshold 1 %)"})
    if "with_gains" in kpi and "without_gains" in kpi:
        wg, ng = kpi["with_gains"], kpi["without_gains"]
        if all(m in wg and m in ng for m in ("arx", "op", "bl", "iv")):
            off = {m: wg[m]["steady_offset"] for m in ("arx", "op", "bl", "iv")}
            base = {m: ng[m]["steady_offset"] for m in ("arx", "op", "bl", "iv")}
            shift = {m: off[m] - base[m] for m in off}
            # The paper: OP and IV show offsets under internal gains, BL and ARX do not.
            op_iv = min(abs(shift["op"]), abs(shift["iv"]))
            others = max(abs(shift["arx"]), abs(shift["bl"]))
            reproduced = op_iv > 0.05 and op_iv > 2 * others
            out.append({"scenario": "with_gains vs without_gains",
                        "finding": "OP and IV DeePC show a steady-state offset under internal "
                                   "gains, BL and ARX do not",
                        "reproduced": bool(reproduced),
                        "evidence": "steady-state offset with gains minus without [K]: "
                                    + ", ".join(f"{m.upper()} {shift[m]:+.3f}"
                                                for m in ("arx", "op", "bl", "iv"))
                                    + " (reproduced if OP and IV exceed 0.05 K and "
                                      "twice ARX and BL)"})
    return out


def table(kpi_sc: dict[str, dict], scenario: str) -> str:
    """One of the paper's KPI tables (Tab. kpi / kpi_noin), the paper's values beside this study's.

    Parameters
    ----------
    kpi_sc : dict of str to dict
        Method -> KPIs of one scenario.
    scenario : str
        The scenario, which selects the paper's values.

    Returns
    -------
    str
        A Markdown table, one row per method.
    """
    rows = []
    for m, k in kpi_sc.items():
        entry = method_table.get(m)
        pr, ps = presentation.paper_kpi(entry.name, scenario)
        rows.append([presentation.label(entry.name), f"{k['rmse']:.4f}", f"{pr:.4f}",
                     f"{k['smoothness']:.4f}", f"{ps:.4f}",
                     f"{k['solve_ms_median']:.3f}", f"{k['solve_ms_p95']:.3f}", k["fallbacks"]])
    return "\n".join(md_table(TABLE_HEADER, rows))


FIELD_HEADER = ("Controller", "discomfort [K h]", "energy [kWh]", "peak [W]", "saturated [h]",
                "at u_max [h]",
                "time ratio")


def field_table(kpi_sc: dict[str, dict]) -> str:
    """The field's KPIs of one scenario (deepc_ros.metrics: BOPTEST's tdis_tot, energy, peak, ...).

    Parameters
    ----------
    kpi_sc : dict of str to dict
        Method -> KPIs of one scenario (with the keys of deepc_ros.metrics.FIELD_KPI_KEYS).

    Returns
    -------
    str
        A Markdown table, one row per method.
    """
    rows = [[presentation.label(m), f"{k['tdis_kh']:.3f}", f"{k['energy_kwh']:.2f}",
             f"{k['peak_w']:.1f}",
             f"{k['saturated_h']:.2f}", f"{k['saturated_max_h']:.2f}", f"{k['time_ratio']:.2e}"]
            for m, k in kpi_sc.items()]
    return "\n".join(md_table(FIELD_HEADER, rows))


@dataclass(frozen=True)
class StudyRun:
    """One run of the study (a picklable spec for the runner): scenario x method.

    Attributes
    ----------
    cfg : StudyConfig
        The study's settings.
    scenario : str
        ``with_gains`` or ``without_gains``.
    method : str
        A registered method.
    ident : IdentificationData or None
        Identification data for the run (see :func:`run_one`).
    """

    cfg: StudyConfig
    scenario: str
    method: str
    ident: IdentificationData | None = None

    def describe(self) -> str:
        """The run in words, for a message.

        Returns
        -------
        str
            Seed, method and scenario.
        """
        return f"study: seed {self.cfg.seed}, method {self.method}, scenario {self.scenario}"


def run_study_one(run: StudyRun) -> tuple[Trajectory, dict, float]:
    """Run :func:`run_one` on a spec, and time it.

    Parameters
    ----------
    run : StudyRun
        The run.

    Returns
    -------
    tuple
        The trajectory, the KPIs and the run's wall time in seconds (for the progress line).
    """
    t0 = time.perf_counter()
    traj, k = run_one(run.cfg, run.scenario, run.method, run.ident)
    return traj, k, time.perf_counter() - t0


def _run_line(done: int, total: int, run: StudyRun, r: tuple[Trajectory, dict, float]) -> str:
    """The progress line of a finished run (when stderr is not a terminal)."""
    k = r[1]
    return (f"[{done}/{total}] {run.scenario:13s} {run.method:3s}  RMSE {k['rmse']:.4f} K  "
            f"smoothness {k['smoothness']:.4f}  solve {k['solve_ms_median']:.3f} ms  fallbacks "
            f"{k['fallbacks']}  ({r[2]:.1f} s)")


def run_study(cfg: StudyConfig, out: Path | None = None, progress: bool = True,
              ident: IdentificationData | None = None, executor: Any = None) -> dict:
    """Run every scenario x method, write kpi.json, figures and report.md to ``out``.

    Parameters
    ----------
    cfg : StudyConfig
        Scenarios, methods, plant, controller, seed, length and settling time.
    out : Path or None
        The folder written (created if missing); None writes nothing.
    progress : bool
        Print a line per run to stderr (a progress bar on a terminal).
    ident : IdentificationData or None
        Identification data for every run (see :func:`run_one`); None runs the experiment.
    executor : runner.Executor or None
        Where the runs execute (:mod:`deepc_ros.studies.runner`); None: this process.

    Returns
    -------
    dict
        ``scenarios`` (scenario -> method -> KPIs), ``findings`` (:func:`findings`),
        ``config`` (the settings as a dict) and ``wall_s``: what kpi.json holds.
    """
    from deepc_ros.studies import runner

    t_start = time.perf_counter()
    runs = [StudyRun(cfg, sc, m, ident) for sc in cfg.scenarios for m in cfg.methods]
    done = runner.run(runs, run_study_one, executor or runner.InProcess(), progress=progress,
                      line=_run_line, label="study")
    kpi: dict[str, dict[str, dict]] = {sc: {} for sc in cfg.scenarios}
    trajs: dict[str, dict[str, Trajectory]] = {sc: {} for sc in cfg.scenarios}
    for run, (traj, k, _) in zip(runs, done):
        kpi[run.scenario][run.method], trajs[run.scenario][run.method] = k, traj
    result = {"scenarios": kpi, "findings": findings(kpi), "config": to_dict(cfg),
              "wall_s": time.perf_counter() - t_start}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        # matplotlib only when figures are written
        from deepc_ros.studies.plots import study_figures
        figs = study_figures(trajs, cfg, out)
        write_json(out / "kpi.json", result)
        (out / "report.md").write_text(report(result, figs))
    return result


def report(result: dict, figures: dict[str, str]) -> str:
    """The study's report.md.

    Parameters
    ----------
    result : dict
        What :func:`run_study` returns.
    figures : dict of str to str
        Caption -> file name of each figure (deepc_ros.studies.plots.study_figures).

    Returns
    -------
    str
        Markdown: the KPI tables, the steady-state offsets, the findings and the figures.
    """
    return join(_header(result["config"]),
                *(_scenario_section(sc, kp) for sc, kp in result["scenarios"].items()),
                _findings_section(result["findings"]),
                *(heading(name, 3) + image(name, path) for name, path in figures.items()))


def _header(cfg: dict[str, Any]) -> list[str]:
    """Title and the command and settings that generated the report."""
    c = cfg["controller"]
    return ["# deepc_ros study report", ""] + paragraph(
        f"Generated by `deepc-ros study --days {cfg['days']:g} --seed {cfg['seed']} "
        f"--formulation {c['formulation']}`; {c['ident_steps']} identification samples, Tini = "
        f"{c['tini']}, Tf = {c['tf']}, first {cfg['settle_hours']:g} h of control excluded. "
        "Paper values from Koch and Jones, Tab. kpi and kpi_noin."
        + _weather_note(cfg["plant"]))


def _weather_note(plant: dict[str, Any]) -> str:
    """Where the weather came from: a file and its start day, or the generated profiles."""
    if plant.get("weather_file"):
        return (f" Weather: `{Path(plant['weather_file']).name}` from {plant['weather_start']} "
                "(dry-bulb temperature and GHI, deepc_ros/sim/weather.py).")
    return ""


def _scenario_section(sc: str, kp: dict[str, dict]) -> list[str]:
    """One scenario: its KPI table beside the paper's and the steady-state offsets."""
    offs = ", ".join(f"{presentation.label(m)} {k['steady_offset']:+.3f} K" for m,
                     k in kp.items())
    head = (heading(SCENARIO_TITLES.get(sc, sc)) + paragraph(table(kp, sc))
            + paragraph("Steady-state offset (mean y - r on flat reference, 3 h after each "
                        f"step): {offs}."))
    if not all(key in k for k in kp.values() for key in FIELD_KPI_KEYS):
        return head  # a kpi.json written before the field's KPIs: the report renders what it holds
    return (head + paragraph(field_table(kp))
            + paragraph("The field's KPIs (deepc_ros.metrics): discomfort is BOPTEST's tdis_tot, "
                        f"K h outside the reference +- {COMFORT_BAND_K:g} K; heating energy and "
                        "peak power of the input; hours with the input at a bound; time ratio is "
                        "BOPTEST's time_rat (mean QP solve time / step length)."))


def _findings_section(found: list[dict[str, Any]]) -> list[str]:
    """The paper's findings: reproduced or not, with the deciding numbers."""
    rows = [[f["finding"], f["scenario"], "yes" if f["reproduced"] else "no", f["evidence"]]
            for f in found]
    return heading("The paper's findings") + md_table(("finding", "scenario", "reproduced",
                                                       "evidence"), rows) + [""]
