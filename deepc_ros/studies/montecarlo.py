# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Monte-Carlo study: the paper's findings with confidence intervals, and further questions.

The further questions: the offset, the robust bi-level form on imperfect forecasts, and the
compute cost.

``deepc-ros study --seeds N`` runs, for seeds s = seed .. seed+N-1 (each varies the measurement
noise, the weather and the identification excitation: PlantConfig.seed = s, excitation_seed =
excitation_seed + s), every method in both scenarios of the paper, and on top:

* ``offset_free``: the same runs with the offered offset-free option (offset.py), N seeds;
* the offset experiments (first ``offset_seeds`` seeds): a sweep of the internal gains' magnitude,
  a constant bias present during identification and/or control, the normalisation's mean removal
  off, y_ini without the latest measurement, the constant column, the estimate's filter gain;
* ``forecast``: imperfect forecasts (robust.py) for the four methods, N seeds; ``forecast_robust``:
  the four methods and robust BL on the same forecasts (first ``robust_seeds`` seeds,
  ``robust_days`` days: the robust QP carries K and costs ~50 ms a step);
* ``lifted``: a short sample of the lifted forms (lifted.py) for the compute-cost finding.

The parts: :mod:`~deepc_ros.studies.montecarlo_plan` (the settings, one run, the plan),
:mod:`~deepc_ros.studies.montecarlo_verdicts` (the paper's findings decided),
:mod:`~deepc_ros.studies.montecarlo_analysis` (the offset, the robust form, the tables); this
module runs the study, writes its JSON and is its command line, and re-exports the parts' names.

Runs are independent and go to the studies' runner (runner.py: local worker processes with one
BLAS thread each by default, two workers on two cores; or a Dask cluster). Statistics are over
seeds: mean and a Student-t confidence interval; differences are paired by seed (same noise,
weather and excitation).
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from deepc_ros.config import ConfigError, to_dict
from deepc_ros.jsonio import dumps
from deepc_ros.studies.montecarlo_analysis import (offset_analysis, robust_analysis,  # noqa: F401
                                                   summary_tables)
from deepc_ros.studies.montecarlo_plan import (REGIMES, MonteCarloConfig, RunSpec,  # noqa: F401
                                               arx_gain_ratios, execute, plan)
from deepc_ros.studies.montecarlo_verdicts import (COMPUTE_FINDING, compute_verdicts,  # noqa: F401
                                                   verdicts)
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.statistics import (STUDY_LABELS, Results, fmt_ci, fmt_ratio,  # noqa: F401
                                          interval, labels, log_ratio, t_quantile)

__all__ = [
    "MonteCarloConfig", "RunSpec", "plan", "verdicts", "run_montecarlo", "add_arguments", "cli_run",
]


def run_montecarlo(cfg: StudyConfig, mc: MonteCarloConfig, out: Path | None = None,
                   progress: bool = True, executor: Any = None) -> dict[str, Any]:
    """Run the whole study and write kpi.json, report.md and the figures to ``out``.

    Parameters
    ----------
    cfg : StudyConfig
        Scenarios, methods, plant, controller, first seed, days and settling time.
    mc : MonteCarloConfig
        Seeds, workers and settings of the experiments.
    out : Path or None
        The folder written (created if missing); None writes nothing.
    progress : bool
        Print the progress of the runs to stderr.
    executor : runner.Executor or None
        Where the runs execute (:mod:`deepc_ros.studies.runner`); None: ``mc.workers`` local
        processes (this process for one).

    Returns
    -------
    dict of str to Any
        What kpi.json holds: ``config``, ``montecarlo``, ``seeds``, ``summary``, ``findings``
        (:func:`verdicts`), ``offset``, ``robust``, ``runs`` (without trajectories), ``n_runs``,
        ``wall_s``, ``cpu_s``, ``workers`` and ``wall_s_total``.
    """
    t0 = time.perf_counter()
    from deepc_ros.studies import runner

    specs = plan(cfg, mc)
    if executor is None:
        executor = runner.executor_from_options(mc.workers)
    runs = runner.run(specs, execute, executor, progress=progress,
                      line=runner.count_lines("montecarlo"), label="montecarlo")
    mc = replace(mc, workers=executor.workers or mc.workers)
    wall = time.perf_counter() - t0
    res = Results(runs, mc.confidence)
    result: dict[str, Any] = {
        "config": to_dict(cfg), "montecarlo": to_dict(mc),
        "seeds": [cfg.seed + i for i in range(mc.seeds)],
        "summary": summary_tables(res, cfg),
        "findings": verdicts(res, cfg, mc),
        "offset": offset_analysis(res, cfg, mc),
        "robust": robust_analysis(res, cfg, mc),
        "runs": [{k: v for k, v in r.items() if k != "trajectory"} for r in runs],
        "n_runs": len(runs), "wall_s": wall,
        "cpu_s": float(sum(r["kpi"]["run_wall_s"] for r in runs)),
        "workers": mc.workers,
    }
    if out is not None:
        from deepc_ros.studies.montecarlo_report import figures, report
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        figs = figures(res, result, cfg, mc, out)
        result["wall_s_total"] = time.perf_counter() - t0
        (out / "kpi.json").write_text(kpi_json(result))
        (out / "report.md").write_text(report(result, figs))
    else:
        result["wall_s_total"] = time.perf_counter() - t0
    return result


def kpi_json(result: dict[str, Any]) -> str:
    """The text of kpi.json: the study's result, JSON-safe (NaN as null), 7 significant digits.

    Parameters
    ----------
    result : dict
        What :func:`run_montecarlo` returns.

    Returns
    -------
    str
        The file's text, as :func:`run_montecarlo` writes it.
    """
    return dumps(result, indent=1, digits=7)


def comparable(kpi: dict[str, Any]) -> dict[str, Any]:
    """kpi.json without what depends on where and how fast the runs executed.

    Drops :data:`deepc_ros.studies.runner.EXECUTION_KEYS` at any depth (wall and CPU times,
    per-run and per-solve times, workers), the table of the lifted forms' solve times
    (``summary.lifted``) and the compute-cost findings (:data:`COMPUTE_FINDING`: decided by
    solve times). What is left is the same on every executor.

    Parameters
    ----------
    kpi : dict
        A Monte-Carlo study's kpi.json, loaded.

    Returns
    -------
    dict
        Its executor-independent part.
    """
    from deepc_ros.studies.runner import without_execution

    out = without_execution(kpi)
    out["findings"] = [f for f in out.get("findings", []) if f.get("finding") != COMPUTE_FINDING]
    out.get("summary", {}).pop("lifted", None)
    return out


# -- command line
# ------------------------------------------------------------------------------------

def add_arguments(parser: Any) -> None:
    """The Monte-Carlo options of ``deepc-ros study`` (cli.py).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``study`` subcommand's parser; ``--seeds``, ``--offset-seeds``, ``--robust-seeds``,
        ``--robust-days``, ``--lifted-seeds``, ``--lifted-steps``, ``--forecast-error`` and
        ``--workers`` are added.
    """
    parser.add_argument("--seeds", type=int, nargs="?", const=MonteCarloConfig.seeds, default=None,
                        metavar="N",
                        help="Monte-Carlo study over N seeds (default N=20): intervals, "
                             "verdicts, the offset experiments, robust BL on imperfect forecasts, "
                             "compute cost")
    parser.add_argument("--offset-seeds", type=int, default=None, metavar="N",
                        help="seeds of the offset experiments (default min(10, N))")
    parser.add_argument("--robust-seeds", type=int, default=None, metavar="N",
                        help="seeds of the imperfect-forecast scenario (default min(6, N))")
    parser.add_argument("--robust-days", type=float, default=None, metavar="D",
                        help="closed-loop days of the imperfect-forecast scenario (default "
                             f"{MonteCarloConfig.robust_days:g})")
    parser.add_argument("--lifted-seeds", type=int, default=None, metavar="N",
                        help="seeds of the lifted-form timing sample (default min(3, N))")
    parser.add_argument("--lifted-steps", type=int, default=None, metavar="K",
                        help="control steps of each lifted run (default "
                             f"{MonteCarloConfig.lifted_steps})")
    parser.add_argument("--forecast-error", default=None, metavar="AMB,SOL",
                        help="forecast error bounds at the last lead: ambient K, solar "
                             "W/m2 (default "
                             f"{MonteCarloConfig.forecast_ambient:g},"
                             f"{MonteCarloConfig.forecast_solar:g})")
    parser.add_argument("--workers", type=int, default=None, metavar="P",
                        help="worker processes (default: min(2, CPU count))")


def config_from_args(args: Any) -> MonteCarloConfig:
    n = int(args.seeds)
    if n < 2:
        raise ConfigError(f"--seeds {n}: expected an integer >= 2 (a confidence interval "
                          "needs two seeds)")
    d = MonteCarloConfig()
    kw: dict[str, Any] = {"seeds": n,
                          "offset_seeds": min(d.offset_seeds, n) if args.offset_seeds is None
                          else args.offset_seeds,
                          "robust_seeds": min(d.robust_seeds, n) if args.robust_seeds is None
                          else args.robust_seeds,
                          "lifted_seeds": min(d.lifted_seeds, n) if args.lifted_seeds is None
                          else args.lifted_seeds,
                          "workers": _workers(args)}
    if args.robust_days is not None:
        kw["robust_days"] = args.robust_days
    if args.lifted_steps is not None:
        kw["lifted_steps"] = args.lifted_steps
    if args.forecast_error is not None:
        try:
            a, s = (float(v) for v in str(args.forecast_error).split(","))
        except ValueError:
            raise ConfigError(f"--forecast-error {args.forecast_error!r}: expected "
                              "AMB,SOL, e.g. 2,100") from None
        kw["forecast_ambient"], kw["forecast_solar"] = a, s
    return MonteCarloConfig(**kw)


def _workers(args: Any) -> int:
    """Workers of the study: ``--dask-local N``, else ``--workers P`` (default min(2, CPUs))."""
    if getattr(args, "dask_local", None) is not None:
        return int(args.dask_local)
    return min(2, os.cpu_count() or 1) if args.workers is None else int(args.workers)


def cli_run(args: Any, cfg: StudyConfig) -> int:
    """``deepc-ros study --seeds N``: run, write, print the verdicts and the runtime.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (those of :func:`add_arguments`, ``out`` and ``quiet``).
    cfg : StudyConfig
        The study's settings.

    Returns
    -------
    int
        The exit code: 0, or 1 if a run applied an input outside the bounds.

    Raises
    ------
    ConfigError
        If an option is invalid (e.g. ``--seeds 1``, a malformed ``--forecast-error``).
    """
    from deepc_ros.studies import runner

    mc = config_from_args(args)
    executor = runner.executor_from_options(mc.workers, getattr(args, "scheduler", None),
                                            getattr(args, "dask_local", None))
    out = Path(args.out)
    result = run_montecarlo(cfg, mc, out, progress=not args.quiet, executor=executor)
    print(f"\nThe paper's findings over {mc.seeds} seeds ({100 * mc.confidence:g} % intervals, "
          "paired by seed):")
    for f in result["findings"]:
        print(f"  [{f['verdict']}] {f['finding']} ({f['scenario']}): {f['deciding']}")
    bad = [(r["experiment"], r["variant"], r["label"], r["seed"]) for r in result["runs"]
           if r["kpi"]["u_min"] < cfg.controller.u_min - 1e-9
           or r["kpi"]["u_max"] > cfg.controller.u_max + 1e-9]
    if bad:
        print(f"error: inputs outside [{cfg.controller.u_min}, {cfg.controller.u_max}] W: "
              f"{bad[:5]}", file=sys.stderr)
        return 1
    print(f"\nwrote {out / 'kpi.json'}, {out / 'report.md'} and figures: "
          f"{result['n_runs']} runs in {result['wall_s_total']:.0f} s on {executor}")
    return 0
