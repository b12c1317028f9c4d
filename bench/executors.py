# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The studies' runner on each executor: the Monte-Carlo study of record, same run, and scaling.

Per rep, one after the other (interleaved, so that a change of the machine's load hits every
executor alike), the Monte-Carlo study (``run_montecarlo``, no files written) through:

``in-process``
    :class:`~deepc_ros.studies.runner.InProcess` (1 worker);
``local-2``
    :class:`~deepc_ros.studies.runner.LocalProcesses` of 2 spawned workers (the default);
``dask-1``, ``dask-2``
    :class:`~deepc_ros.studies.runner.Dask` on a ``LocalCluster`` of 1 and 2 workers that the
    runner starts and closes (its start-up counted: what ``--dask-local N`` costs a user).

The order of the executors is reversed in every other rep, so that a load that rises or falls
through a rep does not always favour the same one. Each wall time is ``run_montecarlo``'s
``wall_s`` (the plan, the executor's start, every run, the statistics; no figures). The overhead
of Dask is per rep: wall(dask-2) / wall(local-2) - 1, in percent (the target: <= 5 %). Runs/s =
runs / wall. Beside the wall time, the CPU time of the study (this process and its worker
processes, ``getrusage`` of self and of the children reaped when the executor closes) and
Dask's overhead in CPU, cpu(dask-2) / cpu(local-2) - 1: on a shared machine the wall time
follows the load of others, the CPU time much less.

The idle cluster: a LocalCluster of 2 workers, started with Dask's defaults and with the
runner's settings (``runner.LOCAL_CLUSTER_CONFIG``), idle for some seconds once its
workers are up (``idle_s``, ``--idle-s``): the CPU it burns (this process, where the scheduler
and nannies run, and the worker processes), in percent of one core.

The scheduler's per-task overhead: a LocalCluster of 2 workers, ``task_probe`` tasks that do
nothing (``client.map``, ``pure=False``), timed from submission to the last result: seconds per
task. With it and the runs' own times (``run_wall_s`` of every run of the in-process pass), the
wall time on W workers is estimated on paper as ``max(sum(t) / W, max(t), runs x task_s)``
(the work spread evenly, but never below the longest run nor the scheduler's rate); the
scaling table gives it for W = 1, 2, 8, 64 beside the measured 1 and 2. It ignores start-up and
the network between hosts.
"""
from __future__ import annotations

import os
import resource
import time
from contextlib import contextmanager
from typing import Any, Callable, Dict, Iterator, List, Mapping, Sequence

from deepc_ros.studies import runner
from deepc_ros.studies.montecarlo import config_from_args, plan, run_montecarlo

from .common import over_runs

#: The Monte-Carlo study of record (docs/montecarlo/report.md), as its command's options.
RECORD = ("--seeds 20 --seed 0 --days 7 --offset-seeds 8 --robust-seeds 4 --robust-days 1 "
          "--lifted-seeds 3 --lifted-steps 12 --forecast-error 2,100")
#: The quick run's study: 2 seeds, half a day, no offset, robust or lifted extras.
QUICK_STUDY = ("--seeds 2 --seed 0 --days 0.5 --offset-seeds 0 --robust-seeds 0 "
               "--lifted-seeds 0")
EXECUTORS = ("in-process", "local-2", "dask-1", "dask-2")
PAPER_WORKERS = (1, 2, 8, 64)


def _noop(i: int) -> int:
    return i


def _executor(name: str) -> runner.Executor:
    if name == "in-process":
        return runner.InProcess()
    if name == "local-2":
        return runner.LocalProcesses(2)
    return runner.Dask(n_workers=int(name.split("-")[1]), dashboard_address="127.0.0.1:0")


def _study(options: str) -> tuple[Any, Any]:
    """(StudyConfig, MonteCarloConfig) exactly as ``deepc-ros study OPTIONS`` builds them."""
    from deepc_ros.cli import build_parser
    from deepc_ros.studies.settings import load_study_config

    args = build_parser().parse_args(["study", *options.split()])
    cfg = load_study_config(args.config, days=args.days, seed=args.seed, methods=args.methods,
                            scenarios=args.scenarios)
    return cfg, config_from_args(args)


@contextmanager
def _environ_kept() -> Iterator[None]:
    """This process's environment as it was, after a LocalCluster's nannies wrote to it."""
    saved = dict(os.environ)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def task_overhead_s(tasks: int) -> float:
    """Seconds per task of a LocalCluster of 2 workers (the runner's settings), empty tasks."""
    import dask
    from distributed import Client, LocalCluster

    with _environ_kept(), dask.config.set(runner.LOCAL_CLUSTER_CONFIG), LocalCluster(
            n_workers=2, threads_per_worker=1, host="127.0.0.1",
            dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        client.gather(client.map(_noop, range(20), pure=False))  # warm: connections, imports
        t0 = time.perf_counter()
        client.gather(client.map(_noop, range(tasks), pure=False))
        return (time.perf_counter() - t0) / tasks


def _cpu_s() -> float:
    """CPU seconds of this process and of its reaped children so far."""
    usage = (resource.getrusage(resource.RUSAGE_SELF),
             resource.getrusage(resource.RUSAGE_CHILDREN))
    return sum(u.ru_utime + u.ru_stime for u in usage)


def idle_cluster_cpu_pct(config: Mapping[str, Any], seconds: float) -> float:
    """CPU of an idle LocalCluster of 2 workers with this Dask ``config``, % of one core."""
    import dask
    import psutil
    from distributed import Client, LocalCluster

    with _environ_kept(), dask.config.set(dict(config)), LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        client.wait_for_workers(2)
        client.gather(client.map(_noop, range(4), pure=False))  # connections made
        procs = [psutil.Process()] + [psutil.Process(p) for p in client.run(os.getpid).values()]

        def cpu() -> float:
            return sum(t.user + t.system for t in (p.cpu_times() for p in procs))

        c0, t0 = cpu(), time.perf_counter()
        time.sleep(seconds)
        return 100.0 * (cpu() - c0) / (time.perf_counter() - t0)


def on_paper(run_s: Sequence[float], task_s: float, workers: int) -> float:
    """Estimated wall time of runs of these durations on ``workers`` workers (no start-up)."""
    return max(sum(run_s) / workers, max(run_s), len(run_s) * task_s)


def executors_section(reps: int, options: str, task_probe: int,
                      log: Callable[[str], None] = print,
                      names: Sequence[str] = EXECUTORS, idle_s: float = 20.0) -> Dict[str, Any]:
    """Per rep: the study through every executor, then the scheduler's per-task overhead.

    ``names`` a subset of :data:`EXECUTORS` (``--executors-only``) measures only those; the
    figures that need the others are left out (the runs on paper need ``in-process``).
    """
    bad = [n for n in names if n not in EXECUTORS]
    if bad or not names:
        raise ValueError(f"executors {list(names)}: expected a subset of {list(EXECUTORS)}")
    cfg, mc = _study(options)
    n_runs = len(plan(cfg, mc))
    reps_out: List[Dict[str, Any]] = []
    run_s: List[float] = []
    for rep in range(reps):
        walls: Dict[str, float] = {}
        cpus: Dict[str, float] = {}
        for name in (names if rep % 2 == 0 else names[::-1]):
            c0 = _cpu_s()
            result = run_montecarlo(cfg, mc, None, progress=False, executor=_executor(name))
            cpus[name] = _cpu_s() - c0
            walls[name] = result["wall_s"]
            if name == "in-process":
                run_s = [r["kpi"]["run_wall_s"] for r in result["runs"]]
            log(f"  executors rep {rep}: {name}: {n_runs} runs in {walls[name]:.1f} s "
                f"(CPU {cpus[name]:.1f} s, load {os.getloadavg()[0]:.1f})")
        task_s = task_overhead_s(task_probe)
        idle = {"defaults": idle_cluster_cpu_pct({}, idle_s),
                "runner": idle_cluster_cpu_pct(runner.LOCAL_CLUSTER_CONFIG, idle_s)}
        log(f"  executors rep {rep}: idle LocalCluster of 2: {idle['defaults']:.1f} % of a core "
            f"with Dask's defaults, {idle['runner']:.1f} % with the runner's settings")
        row: Dict[str, Any] = {"wall_s": walls, "cpu_s": cpus,
                               "runs_per_s": {k: n_runs / v for k, v in walls.items()},
                               "task_overhead_ms": 1e3 * task_s, "idle_cpu_pct": idle}
        pairs = {"dask2_overhead_pct": ("dask-2", "local-2"),
                 "dask1_over_in_process": ("dask-1", "in-process"),
                 "local2_speedup": ("in-process", "local-2"),
                 "dask2_speedup": ("dask-1", "dask-2")}
        for key, (a, b) in pairs.items():
            if a in walls and b in walls:
                row[key] = walls[a] / walls[b]
        if "dask2_overhead_pct" in row:
            row["dask2_overhead_pct"] = 100.0 * (row["dask2_overhead_pct"] - 1.0)
            row["dask2_cpu_overhead_pct"] = 100.0 * (cpus["dask-2"] / cpus["local-2"] - 1.0)
            log(f"  executors rep {rep}: Dask overhead at 2 workers "
                f"{row['dask2_overhead_pct']:+.1f} % wall, "
                f"{row['dask2_cpu_overhead_pct']:+.1f} % CPU")
        if run_s:
            row.update(run_s_mean=sum(run_s) / len(run_s), run_s_max=max(run_s),
                       paper_runs_per_s={str(w): n_runs / on_paper(run_s, task_s, w)
                                         for w in PAPER_WORKERS})
        reps_out.append(row)
        log(f"  executors rep {rep}: {1e3 * task_s:.2f} ms/task")
    out = over_runs(reps_out)
    out.update(runs=n_runs, options=options, command=f"deepc-ros study {options}",
               executors=list(names), paper_workers=list(PAPER_WORKERS),
               task_probe=task_probe, reps=reps, idle_s=idle_s,
               local_cluster_config=dict(runner.LOCAL_CLUSTER_CONFIG))
    return out
