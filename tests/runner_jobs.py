# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Tiny picklable runs for the runner's tests (tests/test_runner.py), and a study to interrupt.

:func:`work` is what a study's ``fn`` is: a module-level function of a frozen spec. It can
leave a marker file when it starts (``Job.marks``: ``<seed>-<pid>-<n>.started``, renamed
``.done`` when it returns), hold its first attempt of one seed (``hold_seed``: a run to kill
that cannot finish first), sleep, and raise for one seed; it returns a value computed from the
seed, the worker's pid and its BLAS thread count. :func:`worker_settings` is a run that returns
what the Dask worker it runs on was configured with.

``python tests/runner_jobs.py EXECUTOR MARKS``: a study of 8 runs of 60 s each on the executor
``local`` (2 local processes) or ``dask-local`` (a Dask LocalCluster of 2), markers in MARKS;
prints ``interrupted`` and exits 130 on Ctrl-C.
"""
from __future__ import annotations

import itertools
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List

CALLS: List[int] = []  # the seeds in the order work() ran them in this process
_count = itertools.count()


@dataclass(frozen=True)
class Job:
    """One tiny run: a seed, a method and a scenario (what RunError names), and how it runs."""

    seed: int
    method: str = "op"
    scenario: str = "with_gains"
    cost: float = 1.0
    sleep: float = 0.0
    marks: str = ""
    fail_seed: int = -1
    hold_seed: int = -1


def work(job: Job) -> Dict[str, Any]:
    """The run: marker, sleep, maybe raise; its value, pid and BLAS threads."""
    CALLS.append(job.seed)
    mark = None
    if job.marks:
        first = not any(Path(job.marks).glob(f"{job.seed}-*"))
        mark = Path(job.marks) / f"{job.seed}-{os.getpid()}-{next(_count)}.started"
        mark.write_text("")
        if job.seed == job.hold_seed and first:
            time.sleep(600.0)  # the first attempt waits to be killed (never returns in a test)
    if job.sleep:
        time.sleep(job.sleep)
    if job.seed == job.fail_seed:
        raise ValueError(f"seed {job.seed} refuses")
    import numpy  # noqa: F401  (a study's runs load numpy's BLAS)
    from threadpoolctl import threadpool_info

    blas = [p["num_threads"] for p in threadpool_info() if p.get("user_api") == "blas"]
    if mark is not None:
        mark.rename(mark.with_suffix(".done"))
    return {"seed": job.seed, "value": job.seed ** 2 + 0.5, "pid": os.getpid(), "blas": blas}


def worker_settings(job: Job) -> Dict[str, Any]:
    """Inside a Dask worker: the period (ms) of each of its periodic callbacks, its environment."""
    from distributed import get_worker

    return {"callbacks": {name: pc.callback_time
                          for name, pc in get_worker().periodic_callbacks.items()},
            "environ": dict(os.environ)}


def main(argv: List[str]) -> int:
    from runner_jobs import Job as Spec, work as fn  # by module, not __main__, for the workers

    from deepc_ros.studies import runner

    kind, marks = argv
    executor = (runner.LocalProcesses(2) if kind == "local"
                else runner.Dask(n_workers=2, dashboard_address="127.0.0.1:0"))
    jobs = [Spec(seed=i, sleep=60.0, marks=marks) for i in range(8)]
    try:
        runner.run(jobs, fn, executor, progress=False)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
