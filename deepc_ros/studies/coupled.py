# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The coupled-zones study: centralized, decentralized and distributed control over the coupling.

For every number of zones N, partition coupling kappa and seed, one identification experiment
(every heater its own pseudo-random signal, the same samples for every architecture) and then,
from the building's state at its end, one closed loop per method and *variant*:

* ``decentralized``: one controller per zone from its own data;
* ``distributed``: the neighbours' temperatures as measured inputs, their previous plans (shifted)
  as the forecast of them: one exchange of plans per step;
* ``jacobi``: the same agents, up to ``rounds`` Jacobi rounds of plan exchange per step;
* ``cooperative``, ``cooperative_jacobi``: the same two with cooperative agents, each minimising
  its own and its neighbours' tracking costs (the Jacobi rounds take half of each new plan);
* ``centralized``: one multi-input multi-output controller of all zones (the reference);
* ``oracle``: MPC with the true coupled model, state and disturbances (the best these heaters
  can do; one run per seed, not per method).

The KPIs of each run (:func:`deepc_ros.sim.coupled_loop.coupled_kpis`) are summarised over seeds
with 95 % Student-t intervals; differences between variants are paired by seed. The gap closure
of a distributed variant is GC = (J_decentralized - J_variant) / (J_decentralized -
J_centralized), computed from the seed means of the two paired differences.

Topologies: N = 4 is the four-room layout (partitions 1-2, 1-4, 2-3, 2-4, 3-4); any other N a
chain. ``deepc-ros study --coupled`` runs it; :func:`report` writes report.md.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from deepc_ros.config import ConfigError, PlantConfig
from deepc_ros.control import methods
from deepc_ros.control.multizone import ORACLE, ArchitectureConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.jsonio import write_json
from deepc_ros.studies import presentation
from deepc_ros.studies.statistics import interval

__all__ = [
    "VARIANTS", "CoupledStudyConfig", "Task", "variants", "plan", "execute", "summarise",
    "run_coupled_study", "report", "add_arguments", "cli_run",
]

VARIANTS: tuple[str, ...] = ("decentralized", "distributed", "jacobi", "cooperative",
                             "cooperative_jacobi", "centralized")
DISTRIBUTED: tuple[str, ...] = ("distributed", "jacobi", "cooperative", "cooperative_jacobi")
SETTLE_STEPS = 18  # the first 3 h of every closed loop are left out (as in the paper's study)


@dataclass(frozen=True)
class CoupledStudyConfig:
    """What the coupled-zones study runs.

    Attributes
    ----------
    zones : tuple of int
        Numbers of zones (4: the four-room layout, others a chain).
    kappas : tuple of float
        Partition couplings K_ij / UA.
    seeds : int
        Seeds per (zones, kappa): weather and noise seed s, excitation seeds from 1 + 100 s.
    methods : tuple of str
        Methods of the method table.
    days : float
        Closed-loop days per run.
    ident_steps : int
        Identification samples, the same for every architecture (enough for the largest
        centralized Hankel matrix).
    rounds : int
        Jacobi rounds per step at most (variant ``jacobi``).
    tolerance : float
        Jacobi stopping tolerance on the plans [K].
    workers : int
        Processes.

    Raises
    ------
    ConfigError
        On construction, for an empty list, an unknown method, fewer than 2 seeds or days <= 0.
    """

    zones: tuple[int, ...] = (2, 4, 8)
    kappas: tuple[float, ...] = (0.0, 0.1, 0.3, 1.0, 2.0)
    seeds: int = 4
    methods: tuple[str, ...] = ("arx", "op", "bl", "iv")
    days: float = 2.0
    ident_steps: int = 1440
    rounds: int = 10
    tolerance: float = 1e-3
    workers: int = 2

    def __post_init__(self) -> None:
        if not self.zones or not self.kappas or not self.methods:
            raise ConfigError("zones, kappas and methods must each name at least one entry")
        for m in self.methods:
            methods.check(m)
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 2:
            raise ConfigError(f"seeds={self.seeds!r}: expected a whole number >= 2 (an interval "
                              "needs two seeds)")
        if not (math.isfinite(self.days) and self.days > 0):
            raise ConfigError(f"days={self.days!r}: expected a number of closed-loop days > 0")
        for n in self.zones:
            building(n, 0.0, 0)  # a bad count or kappa is refused before any run
        for k in self.kappas:
            building(self.zones[0], k, 0)
        ArchitectureConfig("distributed", self.rounds, self.tolerance)

    @property
    def steps(self) -> int:
        """Closed-loop steps per run."""
        return int(round(self.days * 144))


def building(n: int, kappa: float, seed: int) -> Any:
    """The study's building of n zones (4: four-room, else a chain) at one coupling and seed.

    Parameters
    ----------
    n : int
        Zones.
    kappa : float
        Coupling.
    seed : int
        Weather and noise seed.

    Returns
    -------
    CoupledConfig
        The building.

    Raises
    ------
    ConfigError
        For a bad zone count or coupling.
    """
    from deepc_ros.sim.coupled import CoupledConfig
    topology = "four_room" if n == 4 else "chain"
    return CoupledConfig(zones=n, topology=topology, kappa=float(kappa),
                         plant=PlantConfig(seed=int(seed)))


def variants(cfg: CoupledStudyConfig) -> dict[str, ArchitectureConfig]:
    """Variant name -> its architecture settings.

    Parameters
    ----------
    cfg : CoupledStudyConfig
        The study.

    Returns
    -------
    dict of str to ArchitectureConfig
        One entry per :data:`VARIANTS`.
    """
    return {"decentralized": ArchitectureConfig("decentralized"),
            "distributed": ArchitectureConfig("distributed", 1, cfg.tolerance),
            "jacobi": ArchitectureConfig("distributed", cfg.rounds, cfg.tolerance),
            "cooperative": ArchitectureConfig("distributed", 1, cfg.tolerance, cooperative=True),
            "cooperative_jacobi": ArchitectureConfig("distributed", cfg.rounds, cfg.tolerance,
                                                     cooperative=True, damping=0.5),
            "centralized": ArchitectureConfig("centralized")}


@dataclass(frozen=True)
class Task:
    """One (zones, kappa, seed): its identification experiment and every run from it.

    Attributes
    ----------
    zones : int
        Zones of the building.
    kappa : float
        Coupling.
    seed : int
        Weather, noise and excitation seed.
    study : CoupledStudyConfig
        The study (methods, days, identification length, rounds).
    """

    zones: int
    kappa: float
    seed: int
    study: CoupledStudyConfig = field(default_factory=CoupledStudyConfig)

    @property
    def cost(self) -> float:
        return float(self.zones ** 2)


def plan(cfg: CoupledStudyConfig) -> list[Task]:
    """Every task of the study.

    Parameters
    ----------
    cfg : CoupledStudyConfig
        The study.

    Returns
    -------
    list of Task
        zones x kappas x seeds.
    """
    return [Task(n, float(k), s, cfg) for n in cfg.zones for k in cfg.kappas
            for s in range(cfg.seeds)]


def controller_config(task: Task) -> ControllerConfig:
    """The controller settings of a task (its excitation seed and identification length).

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    ControllerConfig
        The defaults with ``ident_steps`` and ``excitation_seed = 1 + 100 seed``.
    """
    return ControllerConfig(ident_steps=task.study.ident_steps,
                            excitation_seed=1 + 100 * task.seed)


def execute(task: Task) -> list[dict[str, Any]]:
    """Run one task: the experiment, then every method x variant and the oracle.

    Parameters
    ----------
    task : Task
        The task.

    Returns
    -------
    list of dict
        One record per run: ``zones``, ``kappa``, ``seed``, ``method`` (``oracle`` for the
        oracle), ``variant``, ``kpi``, ``wall_s``.
    """
    from deepc_ros.sim.coupled_loop import coupled_kpis, identify, run_controller
    cfg = task.study
    ctrl = controller_config(task)
    exp = identify(building(task.zones, task.kappa, task.seed), ctrl, cfg.steps)
    out = []

    def record(method: str, variant: str, arch: ArchitectureConfig) -> None:
        t0 = time.perf_counter()
        tr = run_controller(exp, method, arch, ctrl, cfg.steps)
        kpi = coupled_kpis(tr, SETTLE_STEPS, ctrl.tf)
        kpi["u_min"], kpi["u_max"] = float(np.min(tr.u)), float(np.max(tr.u))
        out.append({"zones": task.zones, "kappa": task.kappa, "seed": task.seed,
                    "method": method, "variant": variant, "kpi": kpi,
                    "wall_s": time.perf_counter() - t0})

    for m in cfg.methods:
        for name, arch in variants(cfg).items():
            record(m, name, arch)
    record(ORACLE, ORACLE, ArchitectureConfig())
    return out


def run_tasks(tasks: list[Task], workers: int, progress: bool = True,
              executor: Any = None) -> list[dict[str, Any]]:
    """Execute the tasks, largest first, through the studies' runner.

    Parameters
    ----------
    tasks : list of Task
        The tasks.
    workers : int
        Local worker processes when no ``executor`` is given (1: this process).
    progress : bool
        A progress bar (a terminal) or a line per finished task on stderr.
    executor : runner.Executor or None
        Where the tasks execute (:mod:`deepc_ros.studies.runner`: this process, local
        processes or Dask); None: ``workers`` local processes.

    Returns
    -------
    list of dict
        Every run record of every task, tasks in decreasing cost.
    """
    from deepc_ros.studies import runner

    order = sorted(tasks, key=lambda t: -t.cost)
    if executor is None:
        executor = runner.executor_from_options(workers)
    t0 = time.perf_counter()

    def line(i: int, total: int, t: Task, _: Any) -> str:
        return (f"[coupled] {i}/{total} N={t.zones} kappa={t.kappa:g} seed={t.seed} "
                f"({time.perf_counter() - t0:.0f} s)")

    results = runner.run(order, execute, executor, progress=progress, line=line,
                         label="coupled")
    return [record for records in results for record in records]


# -- summary ----------------------------------------------------------------------------------

KPIS = ("J", "tdis_kh", "energy_kwh", "rmse", "rounds", "messages", "bytes", "solve_ms_zone",
        "fallbacks", "hankel_rows_max", "hankel_rows_total")


def _by_seed(records: list[dict[str, Any]], n: int, kappa: float, method: str, variant: str,
             key: str) -> dict[int, float]:
    return {r["seed"]: float(r["kpi"][key]) for r in records
            if r["zones"] == n and r["kappa"] == kappa and r["method"] == method
            and r["variant"] == variant}


def _paired(a: dict[int, float], b: dict[int, float]) -> list[float]:
    return [a[s] - b[s] for s in sorted(a) if s in b]


def summarise(records: list[dict[str, Any]], cfg: CoupledStudyConfig) -> dict[str, Any]:
    """Intervals of every KPI, paired differences, gap closures and the expected-shape checks.

    Parameters
    ----------
    records : list of dict
        The run records (:func:`execute`).
    cfg : CoupledStudyConfig
        The study.

    Returns
    -------
    dict
        ``cells``: per (zones, kappa, method, variant) the intervals of :data:`KPIS` and of the
        per-zone RMSE, discomfort and energy; ``pairs``: per (zones, kappa, method, variant) the
        paired J difference to decentralized and the gap closure; ``checks``: the expected
        shape, each with its verdict and the deciding figures.
    """
    cells: list[dict[str, Any]] = []
    pairs: list[dict[str, Any]] = []
    runs = [(m, v) for m in cfg.methods for v in VARIANTS] + [(ORACLE, ORACLE)]
    for n in cfg.zones:
        for k in cfg.kappas:
            for m, v in runs:
                sel = [r for r in records if r["zones"] == n and r["kappa"] == k
                       and r["method"] == m and r["variant"] == v]
                if not sel:
                    continue
                c: dict[str, Any] = {"zones": n, "kappa": k, "method": m, "variant": v}
                for key in KPIS:
                    c[key] = interval(float(r["kpi"][key]) for r in sel)
                for key in ("rmse_zones", "tdis_kh_zones", "energy_kwh_zones"):
                    c[key] = [interval(float(r["kpi"][key][i]) for r in sel)["mean"]
                              for i in range(n)]
                cells.append(c)
            for m in cfg.methods:
                dec = _by_seed(records, n, k, m, "decentralized", "J")
                cen = _by_seed(records, n, k, m, "centralized", "J")
                gap = _paired(dec, cen)
                for v in (*DISTRIBUTED, "centralized"):
                    var = _by_seed(records, n, k, m, v, "J")
                    gain = _paired(dec, var)
                    d_gap, d_gain = interval(gap), interval(gain)
                    gc = (d_gain["mean"] / d_gap["mean"]
                          if d_gap["n"] and d_gap["lo"] > 0 else math.nan)
                    pairs.append({"zones": n, "kappa": k, "method": m, "variant": v,
                                  "dec_minus_variant": d_gain, "dec_minus_cen": d_gap,
                                  "gc": gc})
    return {"cells": cells, "pairs": pairs, "checks": checks(pairs, cells, cfg)}


def _cell(cells: list[dict[str, Any]], n: int, k: float, m: str, v: str) -> dict[str, Any]:
    for c in cells:
        if c["zones"] == n and c["kappa"] == k and c["method"] == m and c["variant"] == v:
            return c
    raise KeyError((n, k, m, v))


def _pair(pairs: list[dict[str, Any]], n: int, k: float, m: str, v: str) -> dict[str, Any]:
    for p in pairs:
        if p["zones"] == n and p["kappa"] == k and p["method"] == m and p["variant"] == v:
            return p
    raise KeyError((n, k, m, v))


def checks(pairs: list[dict[str, Any]], cells: list[dict[str, Any]],
           cfg: CoupledStudyConfig) -> list[dict[str, Any]]:
    """The issue's expected shape, each statement with its verdict and the figures deciding it.

    * at kappa = 0 all architectures are equal: every paired J difference to decentralized has
      an interval containing 0, or is below 1 % of J;
    * at kappa >= 0.3 decentralized is measurably worse: J_dec - J_cen has an interval above 0;
    * the distributed variants reach GC >= 0.8 (at kappa >= 0.3, where the gap is measurable);
    * the per-zone QP does not grow with N: Tf decision variables for every N, and the median
      solve time per agent and round of the one-exchange variant at the largest N is at most
      1.2 times that at the smallest (a loaded machine makes this a rough figure; bench/ measures
      it in isolation).

    Parameters
    ----------
    pairs, cells : list of dict
        From :func:`summarise`.
    cfg : CoupledStudyConfig
        The study.

    Returns
    -------
    list of dict
        ``statement``, ``holds`` (bool), ``evidence`` (text).
    """
    out = []
    if 0.0 in cfg.kappas:
        bad = []
        for n in cfg.zones:
            for m in cfg.methods:
                for v in (*DISTRIBUTED, "centralized"):
                    d = _pair(pairs, n, 0.0, m, v)["dec_minus_variant"]
                    j = _cell(cells, n, 0.0, m, "decentralized")["J"]["mean"]
                    if not (d["lo"] <= 0 <= d["hi"] or abs(d["mean"]) < 0.01 * j):
                        bad.append(f"N={n} {m} {v}: {d['mean']:+.4f} [{d['lo']:+.4f}, "
                                   f"{d['hi']:+.4f}] K^2")
        out.append({"statement": "at kappa = 0 all architectures perform equally",
                    "holds": not bad,
                    "evidence": "; ".join(bad) if bad else
                    "every paired J difference to decentralized contains 0 or is < 1 % of J"})
    strong = [k for k in cfg.kappas if k >= 0.3]
    if strong:
        worse, not_worse = [], []
        for n in cfg.zones:
            for k in strong:
                for m in cfg.methods:
                    d = _pair(pairs, n, k, m, "centralized")["dec_minus_cen"]
                    (worse if d["lo"] > 0 else not_worse).append(
                        f"N={n} kappa={k:g} {m}: {d['mean']:+.4f} [{d['lo']:+.4f}, "
                        f"{d['hi']:+.4f}]")
        out.append({"statement": "at kappa >= 0.3 decentralized is measurably worse than "
                                 "centralized (J_dec - J_cen > 0, 95 % interval)",
                    "holds": not not_worse,
                    "evidence": f"{len(worse)} of {len(worse) + len(not_worse)} cells; not: "
                                + ("; ".join(not_worse) if not_worse else "none")})
        for v in DISTRIBUTED:
            gcs = [(n, k, m, _pair(pairs, n, k, m, v)["gc"]) for n in cfg.zones
                   for k in strong for m in cfg.methods]
            fin = [g for g in gcs if math.isfinite(g[3])]
            low = [f"N={n} kappa={k:g} {m}: {g:.2f}" for n, k, m, g in fin if g < 0.8]
            out.append({"statement": f"{v}: gap closure GC >= 0.8 at kappa >= 0.3",
                        "holds": bool(fin) and not low,
                        "evidence": (f"GC over the {len(fin)} cells with a measurable gap: "
                                     f"median {np.median([g[3] for g in fin]):.2f}, min "
                                     f"{min(g[3] for g in fin):.2f}, max "
                                     f"{max(g[3] for g in fin):.2f}" if fin else "no cell with a "
                                     "measurable gap")})
    tf = ControllerConfig().tf
    rows = {n: _cell(cells, n, cfg.kappas[0], cfg.methods[0], "distributed")["hankel_rows_max"]
            ["mean"] for n in cfg.zones}
    ms = {v: {n: float(np.median([_cell(cells, n, k, m, v)["solve_ms_zone"]["mean"]
                                  for k in cfg.kappas for m in cfg.methods]))
              for n in cfg.zones} for v in ("distributed", "cooperative", "centralized")}
    lo, hi = min(cfg.zones), max(cfg.zones)
    out.append({"statement": "the distributed per-zone QP does not grow with N (solve time per "
                             "agent and round at the largest N at most 1.2 times the smallest's)",
                "holds": ms["distributed"][hi] <= 1.2 * ms["distributed"][lo],
                "evidence": f"decision variables per zone: Tf = {tf} for every N; the largest "
                            "agent's Hankel rows (its predictor's size): "
                            + ", ".join(f"N={n}: {int(r)}" for n, r in rows.items())
                            + " (they grow with a zone's neighbours, not with N); median "
                            "solve time per agent and round [ms] "
                            + "; ".join(f"{LABELS[v]}: "
                                        + ", ".join(f"N={n} {t:.2f}" for n, t in d.items())
                                        for v, d in ms.items())
                            + f" (N={hi} over N={lo}: distributed "
                            f"{ms['distributed'][hi] / ms['distributed'][lo]:.2f}x, centralized "
                            f"{ms['centralized'][hi] / ms['centralized'][lo]:.2f}x)"})
    return out


def run_coupled_study(cfg: CoupledStudyConfig, out: Path | None = None,
                      progress: bool = True, executor: Any = None) -> dict[str, Any]:
    """Run the study and (with ``out``) write kpi.json, the figure and report.md.

    Parameters
    ----------
    cfg : CoupledStudyConfig
        The study.
    out : Path or None
        Output folder.
    progress : bool
        Progress lines on stderr.
    executor : runner.Executor or None
        Where the runs execute (:func:`run_tasks`).

    Returns
    -------
    dict
        ``config``, ``records``, the :func:`summarise` result, ``wall_s``.
    """
    t0 = time.perf_counter()
    records = run_tasks(plan(cfg), cfg.workers, progress, executor)
    result = {"config": asdict(cfg), "records": records, **summarise(records, cfg),
              "wall_s": time.perf_counter() - t0,
              "command": command(cfg, out)}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "kpi.json", result, indent=None, separators=(",", ":"))
        figs = figures(result, cfg, out)
        (out / "report.md").write_text(report(result, cfg, figs))
    return result


def command(cfg: CoupledStudyConfig, out: Path | None) -> str:
    """The command line that reproduces a run of the study.

    Parameters
    ----------
    cfg : CoupledStudyConfig
        The study.
    out : Path or None
        Its output folder.

    Returns
    -------
    str
        ``.venv/bin/deepc-ros study --coupled ...``.
    """
    return (".venv/bin/deepc-ros study --coupled "
            f"--coupled-zones {','.join(map(str, cfg.zones))} "
            f"--coupled-kappas {','.join(f'{k:g}' for k in cfg.kappas)} "
            f"--coupled-seeds {cfg.seeds} --coupled-days {cfg.days:g} "
            f"--methods {','.join(cfg.methods)} --ident-steps {cfg.ident_steps} "
            f"--coupled-rounds {cfg.rounds} --coupled-workers {cfg.workers} "
            f"--out {out if out is not None else 'out/coupled'}")


# -- figures and report -----------------------------------------------------------------------

LABELS = {"decentralized": "decentralized", "distributed": "distributed (1 exchange)",
          "jacobi": "distributed (Jacobi)", "cooperative": "cooperative (1 exchange)",
          "cooperative_jacobi": "cooperative (Jacobi)", "centralized": "centralized",
          ORACLE: "oracle"}
COLORS = {"decentralized": "tab:red", "distributed": "tab:blue", "jacobi": "tab:cyan",
          "cooperative": "tab:green", "cooperative_jacobi": "tab:olive", "centralized": "k",
          ORACLE: "tab:gray"}


def figures(result: dict[str, Any], cfg: CoupledStudyConfig, out: Path) -> dict[str, str]:
    """fig_coupled_J.png: J above the oracle's over kappa, per N and method.

    Parameters
    ----------
    result : dict
        From :func:`run_coupled_study`.
    cfg : CoupledStudyConfig
        The study.
    out : Path
        Output folder.

    Returns
    -------
    dict of str to str
        Figure key -> file name.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cells = result["cells"]
    nz, nm = len(cfg.zones), len(cfg.methods)
    fig, axes = plt.subplots(nz, nm, figsize=(3.2 * nm, 2.6 * nz), squeeze=False, sharex=True)
    ks = list(cfg.kappas)
    x = np.arange(len(ks))
    for i, n in enumerate(cfg.zones):
        oracle = np.array([_cell(cells, n, k, ORACLE, ORACLE)["J"]["mean"] for k in ks])
        for j, m in enumerate(cfg.methods):
            ax = axes[i][j]
            for v in VARIANTS:
                y = np.array([_cell(cells, n, k, m, v)["J"]["mean"] for k in ks]) - oracle
                ax.plot(x, y, "o-", color=COLORS[v], label=LABELS[v], ms=3)
            ax.set_xticks(x, [f"{k:g}" for k in ks])
            ax.set_title(f"{presentation.label(m)}, N={n}", fontsize=9)
            if j == 0:
                ax.set_ylabel("J - J_oracle [K$^2$]")
            if i == nz - 1:
                ax.set_xlabel("kappa")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.text(0.01, 0.005, result["command"], fontsize=7, color="0.4")
    name = "fig_coupled_J.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return {"J": name}


def _ci(c: dict[str, float], d: int = 3) -> str:
    if not math.isfinite(c.get("lo", math.nan)):
        return f"{c['mean']:.{d}f}"
    return f"{c['mean']:.{d}f} [{c['lo']:.{d}f}, {c['hi']:.{d}f}]"


def _table(header: list[Any], rows: list[list[Any]]) -> list[str]:
    from deepc_ros.studies.markdown import md_table
    return md_table(header, rows) + [""]


def report(result: dict[str, Any], cfg: CoupledStudyConfig, figs: dict[str, str]) -> str:
    """report.md of the study.

    Parameters
    ----------
    result : dict
        From :func:`run_coupled_study`.
    cfg : CoupledStudyConfig
        The study.
    figs : dict of str to str
        From :func:`figures`.

    Returns
    -------
    str
        Markdown.
    """
    from deepc_ros.studies.markdown import heading, image, join, paragraph
    cells, pairs = result["cells"], result["pairs"]
    blocks: list[list[str]] = [heading("The coupled-zones study", 1), paragraph(
        f"Produced by `{result['command']}` ({result['wall_s'] / 60:.1f} min). "
        f"{cfg.seeds} seeds per cell, {cfg.days:g} closed-loop days per run (the first "
        f"{SETTLE_STEPS} steps left out), {cfg.ident_steps} identification samples for every "
        "architecture, 95 % Student-t intervals over seeds; differences paired by seed. N = 4 is "
        "the four-room layout, other N a chain. J is the mean over steps of the zones' summed "
        "squared tracking error of the true temperatures [K^2]; GC = (J_dec - J_variant) / "
        "(J_dec - J_cen) from the seed means of the paired differences (n/a where J_dec - J_cen "
        "is not measurably above 0).")]
    blocks.append(heading("Expected shape"))
    blocks.append(_table(["statement", "holds", "evidence"],
                         [[c["statement"], "yes" if c["holds"] else "**no**", c["evidence"]]
                          for c in result["checks"]]))
    blocks.append(image("J above the oracle over kappa", figs.get("J")))
    blocks.append(heading("Closed-loop cost J and gap closure"))
    blocks.append(paragraph(
        "J: seed means [K^2] (the weather differs between seeds, so absolute intervals are wide; "
        "the differences are paired by seed and their intervals decide)."))
    rows = []
    for n in cfg.zones:
        for k in cfg.kappas:
            for m in cfg.methods:
                row = [n, f"{k:g}", presentation.label(m)]
                for v in VARIANTS:
                    row.append(f"{_cell(cells, n, k, m, v)['J']['mean']:.4f}")
                row.append(f"{_cell(cells, n, k, ORACLE, ORACLE)['J']['mean']:.4f}")
                row.append(_ci(_pair(pairs, n, k, m, "centralized")["dec_minus_cen"], 4))
                for v in DISTRIBUTED:
                    g = _pair(pairs, n, k, m, v)["gc"]
                    row.append(f"{g:.2f}" if math.isfinite(g) else "n/a")
                rows.append(row)
    blocks.append(_table(["N", "kappa", "method", *(f"J {LABELS[v]}" for v in VARIANTS),
                          "J oracle", "J_dec - J_cen", *(f"GC {LABELS[v]}" for v in DISTRIBUTED)],
                         rows))
    blocks.append(heading("Discomfort, energy and RMSE (totals over zones)"))
    rows = []
    for n in cfg.zones:
        for k in cfg.kappas:
            for m, v in [(m, v) for m in cfg.methods for v in VARIANTS] + [(ORACLE, ORACLE)]:
                c = _cell(cells, n, k, m, v)
                rows.append([n, f"{k:g}", presentation.label(m) if m != ORACLE else "oracle",
                             LABELS[v], _ci(c["tdis_kh"], 2), _ci(c["energy_kwh"], 2),
                             _ci(c["rmse"], 3)])
    blocks.append(_table(["N", "kappa", "method", "architecture", "discomfort [K h]",
                          "energy [kWh]", "RMSE [K]"], rows))
    n4 = 4 if 4 in cfg.zones else cfg.zones[0]
    kmax = max(cfg.kappas)
    blocks.append(heading(f"Per zone (seed means), N = {n4}, kappa = {kmax:g}"))
    rows = []
    for m, v in [(m, v) for m in cfg.methods for v in VARIANTS] + [(ORACLE, ORACLE)]:
        c = _cell(cells, n4, kmax, m, v)
        rows.append([presentation.label(m) if m != ORACLE else "oracle", LABELS[v],
                     " / ".join(f"{x:.3f}" for x in c["rmse_zones"]),
                     " / ".join(f"{x:.2f}" for x in c["tdis_kh_zones"]),
                     " / ".join(f"{x:.2f}" for x in c["energy_kwh_zones"])])
    blocks.append(_table(["method", "architecture", f"RMSE per zone [K] (N={n4}, "
                          f"kappa={kmax:g})", "discomfort per zone [K h]",
                          "energy per zone [kWh]"], rows))
    blocks.append(heading("Coordination, solve time and data"))
    rows = []
    for n in cfg.zones:
        for v in VARIANTS:
            m = cfg.methods[0]
            cs = [_cell(cells, n, k, m, v) for k in cfg.kappas]
            rows.append([n, LABELS[v],
                         " / ".join(f"{c['rounds']['mean']:.2f}" for c in cs),
                         f"{np.mean([c['messages']['mean'] for c in cs]):.1f}",
                         f"{np.mean([c['bytes']['mean'] for c in cs]):.0f}",
                         " / ".join(f"{np.median([_cell(cells, n, k, mm, v)['solve_ms_zone']['mean'] for k in cfg.kappas]):.2f}"  # noqa: E501
                                    for mm in cfg.methods),
                         int(cs[0]["hankel_rows_max"]["mean"]),
                         int(cs[0]["hankel_rows_total"]["mean"])])
    blocks.append(_table(
        ["N", "architecture", f"rounds per step ({presentation.label(cfg.methods[0])}, per "
         "kappa)", "plans sent per step", "bytes per step",
         f"solve time per agent and round [ms] ({' / '.join(cfg.methods)})",
         "Hankel rows, largest agent", "Hankel rows, all agents"], rows))
    blocks.append(paragraph(
        "Solve times are medians of one agent's OSQP call over steps (the study's processes share "
        "a loaded machine: compare them within a row, not across runs; the bench measures them "
        "in isolation). A plan is Tf float64 temperatures; bytes count the payload only. The "
        "Hankel rows of an agent are the columns its data must provide at least."))
    return join(*blocks)


# -- command line -----------------------------------------------------------------------------

def add_arguments(p: argparse.ArgumentParser) -> None:
    """The coupled study's options on ``deepc-ros study``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The study's parser (it has --methods, --ident-steps, --out and --quiet already).
    """
    d = CoupledStudyConfig()
    g = p.add_argument_group("coupled-zones study (--coupled)")
    g.add_argument("--coupled", action="store_true",
                   help="centralized / decentralized / distributed control of thermally coupled "
                        "zones over the coupling kappa (docs/coupled is the committed report)")
    g.add_argument("--coupled-zones", default=",".join(map(str, d.zones)), metavar="N,N",
                   help=f"numbers of zones (default {','.join(map(str, d.zones))}; 4 is the "
                        "four-room layout)")
    g.add_argument("--coupled-kappas", default=",".join(f"{k:g}" for k in d.kappas),
                   metavar="K,K", help="couplings K_ij / UA (default "
                                       f"{','.join(f'{k:g}' for k in d.kappas)})")
    g.add_argument("--coupled-seeds", type=int, default=d.seeds, metavar="N",
                   help=f"seeds per cell (default {d.seeds})")
    g.add_argument("--coupled-days", type=float, default=d.days, metavar="D",
                   help=f"closed-loop days per run (default {d.days:g})")
    g.add_argument("--coupled-rounds", type=int, default=d.rounds, metavar="M",
                   help=f"Jacobi rounds per step at most (default {d.rounds})")
    g.add_argument("--coupled-workers", type=int, default=d.workers, metavar="P",
                   help=f"processes (default {d.workers})")


def _numbers(text: str, kind: type, what: str) -> tuple[Any, ...]:
    try:
        return tuple(kind(x) for x in str(text).split(",") if x.strip())
    except ValueError:
        raise ConfigError(f"{what} {text!r}: expected comma-separated numbers") from None


def config_from_args(args: argparse.Namespace) -> CoupledStudyConfig:
    """The study's settings from parsed arguments.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``deepc-ros study --coupled`` arguments.

    Returns
    -------
    CoupledStudyConfig
        The settings.

    Raises
    ------
    ConfigError
        For a malformed or invalid option.
    """
    d = CoupledStudyConfig()
    kw: dict[str, Any] = {
        "zones": _numbers(args.coupled_zones, int, "--coupled-zones"),
        "kappas": _numbers(args.coupled_kappas, float, "--coupled-kappas"),
        "seeds": args.coupled_seeds, "days": args.coupled_days, "rounds": args.coupled_rounds,
        "workers": args.coupled_workers}
    if args.methods:
        kw["methods"] = tuple(args.methods)
    kw["ident_steps"] = args.ident_steps or d.ident_steps
    return replace(d, **kw)


def cli_run(args: argparse.Namespace) -> int:
    """``deepc-ros study --coupled``: run, write, print the expected-shape verdicts.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.

    Returns
    -------
    int
        0, or 1 if a run applied an input outside the bounds.
    """
    from deepc_ros.studies import runner

    cfg = config_from_args(args)
    out = Path(args.out)
    executor = runner.executor_from_options(cfg.workers, getattr(args, "scheduler", None),
                                            getattr(args, "dask_local", None))
    result = run_coupled_study(cfg, out, progress=not args.quiet, executor=executor)
    for c in result["checks"]:
        print(f"  [{'holds' if c['holds'] else 'does not hold'}] {c['statement']}: "
              f"{c['evidence']}")
    ctrl = ControllerConfig()
    bad = [(r["zones"], r["kappa"], r["method"], r["variant"], r["seed"])
           for r in result["records"]
           if r["kpi"]["u_min"] < ctrl.u_min - 1e-9 or r["kpi"]["u_max"] > ctrl.u_max + 1e-9]
    if bad:
        print(f"error: inputs outside [{ctrl.u_min}, {ctrl.u_max}] W: {bad}", file=sys.stderr)
        return 1
    print(f"\nwrote {out / 'kpi.json'}, {out / 'report.md'} ({result['wall_s']:.0f} s)")
    return 0
