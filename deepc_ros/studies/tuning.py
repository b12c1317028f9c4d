# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What tuning costs: regularized DeePC's lambda swept beside the methods that need no lambda.

The paper's argument for OP, BL and IV DeePC is that basic DeePC (eq. deepc) needs a weight
lambda on ||g||^2 whose tuning is non-trivial and matters. ``deepc-ros study --lambda-sweep``
measures it: for seeds s = seed .. seed+N-1 (each varies the measurement noise, the weather and
the identification excitation, as the Monte-Carlo study: PlantConfig.seed = s, excitation_seed =
excitation_seed + s) it runs, in one scenario,

* regularized DeePC (``reg``, :mod:`deepc_ros.control.family`) at every lambda of the sweep
  (default one per decade, 1e-4 .. 1e6, so that "off by 10x" and "off by 100x" are neighbours on
  the grid);
* regularized DeePC with lambda chosen from the identification data alone
  (``reg_lam_cv``: cross-validation of the multi-step prediction error,
  :func:`deepc_ros.control.family.cv_lambda`, by the one-standard-error rule and by the smallest
  error), no closed-loop experiment;
* the baselines (default ARX-MPC, OP, BL, IV DeePC, SPC and gamma-DDPC) on the same seeds.

It reports RMSE, smoothness and thermal discomfort against lambda with Student-t intervals over
seeds, the best-tuned lambda (smallest mean RMSE over the seeds), the spread between best and
worst, how much worse lambda off by 10x and 100x is (paired by seed), whether each baseline lies
within the interval of the best-tuned regularized DeePC, and how the cross-validated lambda
compares with the best-tuned one. The runs go through the Monte-Carlo study's executor and
runner (:func:`deepc_ros.studies.runner.run`: local processes, this process or Dask).
"""
from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from deepc_ros.config import SCENARIOS, ConfigError, check_weight, to_dict
from deepc_ros.control import methods as method_table
from deepc_ros.jsonio import write_json
from deepc_ros.studies.montecarlo import RunSpec, execute
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.statistics import Results

__all__ = [
    "LAMBDAS", "KPIS", "TuningConfig", "plan", "analyse", "run_tuning", "add_arguments",
    "cli_run",
]

LAMBDAS: tuple[float, ...] = tuple(10.0 ** e for e in range(-4, 7))
"""The default sweep: 1e-4 .. 1e6, one value per decade (11 values)."""
KPIS: tuple[str, ...] = ("rmse", "smoothness", "tdis_kh")
"""The KPIs swept: RMSE [K], smoothness (the paper's), thermal discomfort [K h]."""
EXPERIMENT = "tuning"
CV = {"cv_1se": "1se", "cv_min": "min"}  # variant -> reg_cv_rule of the cross-validated runs
BASELINE = "baseline"


def _variant(lam: float) -> str:
    return f"lam={lam:g}"


@dataclass(frozen=True)
class TuningConfig:
    """What ``deepc-ros study --lambda-sweep`` runs on top of the StudyConfig (validated here).

    Attributes
    ----------
    lambdas : tuple of float
        The swept lambdas of regularized DeePC, increasing, each finite and > 0.
    seeds : int
        Seeds s = seed .. seed + seeds - 1 (>= 2).
    scenario : str
        The plant scenario of every run.
    baselines : tuple of str
        The methods run beside the sweep (not ``reg``).
    cv_folds : int
        Folds of the cross-validated lambda (>= 2).
    workers : int
        Worker processes (1: in this process).
    confidence : float
        Of every Student-t interval.

    Raises
    ------
    ConfigError
        If a lambda is not finite and > 0 or the lambdas are not increasing, ``seeds`` < 2,
        ``scenario`` or a baseline is unknown, ``cv_folds`` < 2, ``workers`` < 1 or
        ``confidence`` is outside (0.5, 1).
    """

    lambdas: tuple[float, ...] = LAMBDAS
    seeds: int = 4  # seeds s = seed .. seed + seeds - 1 (>= 2: an interval needs two)
    scenario: str = "with_gains"
    baselines: tuple[str, ...] = ("arx", "op", "bl", "iv", "spc", "gddpc")
    cv_folds: int = 5  # folds of the cross-validated lambda
    workers: int = 2
    confidence: float = 0.95

    def __post_init__(self) -> None:
        lams = tuple(check_weight("lambda", v, True, "a weight of the sweep")
                     for v in self.lambdas)
        if not lams or any(b <= a for a, b in zip(lams, lams[1:])):
            raise ConfigError(f"lambdas={self.lambdas}: expected increasing values")
        object.__setattr__(self, "lambdas", lams)
        if int(self.seeds) != self.seeds or self.seeds < 2:
            raise ConfigError(f"seeds={self.seeds}: expected an integer >= 2 (a confidence "
                              "interval needs two seeds)")
        if self.scenario not in SCENARIOS:
            raise ConfigError(f"scenario={self.scenario!r}: expected one of "
                              f"{', '.join(SCENARIOS)}")
        for m in self.baselines:
            method_table.check(m)
        if "reg" in self.baselines:
            raise ConfigError("baselines: 'reg' is the swept method, expected the others")
        if int(self.cv_folds) != self.cv_folds or self.cv_folds < 2:
            raise ConfigError(f"cv_folds={self.cv_folds}: expected an integer >= 2")
        if self.workers < 1:
            raise ConfigError(f"workers={self.workers}: expected >= 1")
        if not 0.5 < self.confidence < 1.0:
            raise ConfigError(f"confidence={self.confidence}: expected in (0.5, 1)")


def plan(cfg: StudyConfig, tc: TuningConfig) -> list[RunSpec]:
    """Every run of the sweep: per seed, each lambda, the cross-validated lambda, the baselines.

    Parameters
    ----------
    cfg : StudyConfig
        Plant, controller, first seed, days and settling time.
    tc : TuningConfig
        The sweep.

    Returns
    -------
    list of RunSpec
        Experiment ``tuning``; variant ``lam=<value>`` (label ``reg``), ``cv`` (label ``reg``)
        or ``baseline`` (label: the method).
    """
    specs: list[RunSpec] = []
    for i in range(tc.seeds):
        s = cfg.seed + i
        plant = replace(cfg.plant, scenario=tc.scenario, seed=s)

        def spec(variant: str, method: str, **kw: Any) -> RunSpec:
            ctrl = replace(cfg.controller, method=method, noise_variance=plant.noise_variance,
                           excitation_seed=cfg.controller.excitation_seed + s, **kw)
            return RunSpec(EXPERIMENT, variant, method, s, cfg.days, plant, ctrl,
                           settle_hours=cfg.settle_hours)

        for lam in tc.lambdas:
            specs.append(spec(_variant(lam), "reg", reg_lam=lam, reg_lam_cv=False))
        for variant, rule in CV.items():
            specs.append(spec(variant, "reg", reg_lam_cv=True, reg_cv_folds=tc.cv_folds,
                              reg_cv_rule=rule))
        for m in tc.baselines:
            specs.append(spec(BASELINE, m))
    return specs


def _finite(c: dict[str, float]) -> bool:
    return bool(np.isfinite(c["lo"]) and np.isfinite(c["hi"]))


def analyse(res: Results, tc: TuningConfig) -> dict[str, Any]:
    """The sweep's intervals, the best-tuned lambda, the cost of mistuning and the verdicts.

    Parameters
    ----------
    res : Results
        The runs of :func:`plan`.
    tc : TuningConfig
        The sweep.

    Returns
    -------
    dict of str to Any
        ``sweep`` (lambda -> KPI -> interval, and ``minus_best``: the paired RMSE difference to
        the best-tuned lambda), ``best`` / ``worst`` (lambda and its intervals),
        ``spread`` (worst - best mean RMSE [K] and their ratio), ``off`` (factor -> the worse
        direction's paired RMSE difference to the best), ``baselines`` (method -> KPI intervals,
        the paired RMSE difference to the best-tuned and ``within``), ``cv`` (per rule of the
        cross-validated lambda: the chosen lambdas per seed, its intervals and the paired
        difference to the best-tuned) and ``claim``.
    """
    lams = tc.lambdas
    sweep = {f"{lam:g}": {k: res.ci(EXPERIMENT, _variant(lam), "reg", k) for k in KPIS}
             for lam in lams}
    mean_rmse = [sweep[f"{lam:g}"]["rmse"]["mean"] for lam in lams]
    ib, iw = int(np.nanargmin(mean_rmse)), int(np.nanargmax(mean_rmse))
    best, worst = lams[ib], lams[iw]
    best_run = (EXPERIMENT, _variant(best), "reg")
    best_rmse = sweep[f"{best:g}"]["rmse"]
    for lam in lams:
        sweep[f"{lam:g}"]["minus_best"] = res.paired((EXPERIMENT, _variant(lam), "reg"), best_run,
                                                     "rmse")
    off: dict[str, Any] = {}
    for factor in (10.0, 100.0):
        sides = {}
        for lam in (best * factor, best / factor):
            j = int(np.argmin([abs(math.log10(v / lam)) for v in lams]))
            if abs(math.log10(lams[j] / lam)) < 1e-9:
                d = res.paired((EXPERIMENT, _variant(lams[j]), "reg"), best_run, "rmse")
                sides[f"{lams[j]:g}"] = {"rmse": sweep[f"{lams[j]:g}"]["rmse"], "minus_best": d,
                                         "ratio": sweep[f"{lams[j]:g}"]["rmse"]["mean"]
                                         / best_rmse["mean"]}
        if sides:
            worse = max(sides, key=lambda k: sides[k]["minus_best"]["mean"])
            off[f"{factor:g}"] = {"sides": sides, "worse": worse}
    baselines: dict[str, Any] = {}
    for m in tc.baselines:
        if not res.has(EXPERIMENT, BASELINE, m):
            continue
        cis = {k: res.ci(EXPERIMENT, BASELINE, m, k) for k in KPIS}
        d = res.paired((EXPERIMENT, BASELINE, m), best_run, "rmse")
        # within (or below) the best-tuned interval: its mean RMSE is at most the interval's top
        within = bool(_finite(best_rmse) and cis["rmse"]["mean"] <= best_rmse["hi"])
        baselines[m] = {**cis, "minus_best": d, "within": within}
    cv: dict[str, Any] = {}
    for variant, rule in CV.items():
        lam_by_seed = res.values(EXPERIMENT, variant, "reg", "reg_lambda")
        c = {"rule": rule, "lambdas": {str(s): v for s, v in sorted(lam_by_seed.items())},
             **{k: res.ci(EXPERIMENT, variant, "reg", k) for k in KPIS},
             "minus_best": res.paired((EXPERIMENT, variant, "reg"), best_run, "rmse")}
        c["within"] = bool(_finite(best_rmse) and c["rmse"]["mean"] <= best_rmse["hi"])
        cv[rule] = c
    paper = [m for m in ("op", "bl", "iv") if m in baselines]
    claim = {"methods": paper, "holds": bool(paper) and all(baselines[m]["within"]
                                                            for m in paper)}
    return {"sweep": sweep, "best": {"lambda": best, **sweep[f"{best:g}"]},
            "worst": {"lambda": worst, **sweep[f"{worst:g}"]},
            "spread": {"rmse_K": sweep[f"{worst:g}"]["rmse"]["mean"] - best_rmse["mean"],
                       "ratio": sweep[f"{worst:g}"]["rmse"]["mean"] / best_rmse["mean"]},
            "off": off, "baselines": baselines, "cv": cv, "claim": claim}


def run_tuning(cfg: StudyConfig, tc: TuningConfig, out: Path | None = None,
               progress: bool = True, executor: Any = None) -> dict[str, Any]:
    """Run the sweep; with ``out`` write kpi.json, the figure and report.md there.

    Parameters
    ----------
    cfg : StudyConfig
        Plant, controller, first seed, days and settling time.
    tc : TuningConfig
        The sweep.
    out : Path or None, optional
        Output folder (created); None writes nothing.
    progress : bool, optional
        Progress lines on stderr.
    executor : runner.Executor or None, optional
        Where the runs execute (:mod:`deepc_ros.studies.runner`); None: ``tc.workers`` local
        processes (this process for one).

    Returns
    -------
    dict of str to Any
        ``config``, ``tuning``, ``analysis`` (:func:`analyse`), ``runs``, ``n_runs``,
        ``wall_s`` and ``workers``.
    """
    t0 = time.perf_counter()
    from deepc_ros.studies import runner

    specs = plan(cfg, tc)
    if executor is None:
        executor = runner.executor_from_options(tc.workers)
    runs = runner.run(specs, execute, executor, progress=progress,
                      line=runner.count_lines("tuning"), label="tuning")
    res = Results(runs, tc.confidence)
    result: dict[str, Any] = {
        "config": to_dict(cfg), "tuning": asdict(tc), "analysis": analyse(res, tc),
        "runs": runs, "n_runs": len(runs), "workers": tc.workers,
        "seeds": [cfg.seed + i for i in range(tc.seeds)],
        "cpu_s": float(sum(r["kpi"]["run_wall_s"] for r in runs)),
    }
    result["wall_s"] = time.perf_counter() - t0
    if out is not None:
        from deepc_ros.studies.tuning_report import figures, report
        out.mkdir(parents=True, exist_ok=True)
        figs = figures(result, out)
        (out / "report.md").write_text(report(result, figs))
        write_json(out / "kpi.json", result, indent=1, sort_keys=True)
    return result


def add_arguments(parser: Any) -> None:
    """The sweep's options of ``deepc-ros study`` (cli.py): ``--lambda-sweep`` and its own.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``study`` subcommand's parser (``--seeds`` and ``--workers`` are the Monte-Carlo
        study's and apply to the sweep too).
    """
    parser.add_argument("--lambda-sweep", action="store_true",
                        help="regularized DeePC over a lambda sweep beside the methods that need "
                             "no lambda, over --seeds N seeds (default "
                             f"{TuningConfig.seeds}): report, figure, kpi.json")
    parser.add_argument("--lambdas", default=None, metavar="L1,L2,...",
                        help="the swept lambdas (default 1e-4 .. 1e6, one per decade)")
    parser.add_argument("--cv-folds", type=int, default=None, metavar="K",
                        help=f"folds of the cross-validated lambda (default "
                             f"{TuningConfig.cv_folds})")


def config_from_args(args: Any, cfg: StudyConfig) -> TuningConfig:
    """The TuningConfig of the command line (``--seeds``, ``--workers``, ``--lambdas``, ...).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    cfg : StudyConfig
        The study's settings: the first of its scenarios is the sweep's.

    Returns
    -------
    TuningConfig
        Validated.

    Raises
    ------
    ConfigError
        If an option is invalid.
    """
    kw: dict[str, Any] = {"scenario": cfg.scenarios[0],
                          "workers": min(2, os.cpu_count() or 1) if args.workers is None
                          else args.workers}
    if args.seeds is not None:
        kw["seeds"] = int(args.seeds)
    if args.cv_folds is not None:
        kw["cv_folds"] = args.cv_folds
    if args.lambdas is not None:
        try:
            kw["lambdas"] = tuple(float(v) for v in str(args.lambdas).split(",") if v.strip())
        except ValueError:
            raise ConfigError(f"--lambdas {args.lambdas!r}: expected comma-separated numbers, "
                              "e.g. 1e-2,1,100") from None
    return TuningConfig(**kw)


def cli_run(args: Any, cfg: StudyConfig) -> int:
    """``deepc-ros study --lambda-sweep``: run, write, print the best lambda and the verdict.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (those of :func:`add_arguments`, ``seeds``, ``workers``, ``out``,
        ``quiet``).
    cfg : StudyConfig
        The study's settings.

    Returns
    -------
    int
        The exit code: 0, or 1 if a run applied an input outside the bounds.
    """
    tc = config_from_args(args, cfg)
    out = Path(args.out)
    from deepc_ros.studies import runner

    executor = runner.executor_from_options(tc.workers, getattr(args, "scheduler", None),
                                            getattr(args, "dask_local", None))
    result = run_tuning(cfg, tc, out, progress=not args.quiet, executor=executor)
    a = result["analysis"]
    print(f"best-tuned lambda {a['best']['lambda']:g}: RMSE {a['best']['rmse']['mean']:.4f} K; "
          f"worst {a['worst']['lambda']:g}: {a['worst']['rmse']['mean']:.4f} K; "
          "cross-validated: " + ", ".join(f"{r} RMSE {c['rmse']['mean']:.4f} K"
                                          for r, c in a["cv"].items()))
    print(f"OP/BL/IV within the best-tuned interval: {'yes' if a['claim']['holds'] else 'no'}")
    bad = [(r["variant"], r["label"], r["seed"]) for r in result["runs"]
           if r["kpi"]["u_min"] < cfg.controller.u_min - 1e-9
           or r["kpi"]["u_max"] > cfg.controller.u_max + 1e-9]
    if bad:
        print(f"error: inputs outside [{cfg.controller.u_min}, {cfg.controller.u_max}] W: "
              f"{bad[:5]}", file=sys.stderr)
        return 1
    print(f"wrote {out / 'kpi.json'}, {out / 'report.md'} and the figure "
          f"({result['wall_s']:.0f} s)")
    return 0
