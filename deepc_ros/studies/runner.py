# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""One runner for every study: independent runs on this process, local processes or Dask.

A study is a list of picklable *specs* and a module-level function ``fn(spec) -> result``;
:func:`run` executes ``fn`` on every spec and returns the results in spec order::

    from deepc_ros.studies import runner
    results = runner.run(specs, fn, executor=runner.LocalProcesses(2), label="my study")

What every executor does alike:

* **longest first**: runs start in decreasing ``cost(spec)`` (default: the spec's ``cost``
  attribute, else 1; ties keep the spec order), so a long run does not start last and keep one
  worker busy while the others idle;
* **one BLAS thread per worker**, set once per worker process (threadpoolctl, and the
  ``*_NUM_THREADS`` variables for what the worker starts): the executor already fills the cores,
  and OpenBLAS threads that compete for a busy core spin (measured on the 2-core machines: a
  829x829 solve 0.2 s alone, 7 s contended). The in-process executor holds the same limit for
  the duration of the runs, so each run computes with the same BLAS on every executor and the
  results are identical;
* **faults**: a run that raises stops the study with :class:`RunError`, which names the spec
  (``describe()`` of the spec: seed, method, scenario) and carries the run's traceback; the other
  runs are cancelled. A worker process that dies (killed, out of memory) costs the runs it held
  a retry on another worker (Dask's scheduler does this itself, up to its ``allowed-failures``;
  the local processes rebuild their pool, up to ``retries`` times); a result is never missing;
* **Ctrl-C** (KeyboardInterrupt) cancels the queued runs, stops the workers (and a
  ``LocalCluster`` the runner started) and re-raises: no process is left behind;
* **progress**: with ``progress=True`` a progress bar (tqdm: runs done, rate, time left) on
  stderr when stderr is a terminal; otherwise the study's own lines (``line``), or nothing.

The executors (:func:`executor_from_options` builds one from the ``deepc-ros study`` options
:func:`add_arguments` adds):

* :class:`InProcess`: in this process, one run after the other (``--workers 1``);
* :class:`LocalProcesses`: spawned worker processes of this machine (the default; needs no Dask);
* :class:`Dask`: a ``dask.distributed`` cluster: a scheduler's address (``--scheduler
  tcp://HOST:8786``: workers on any number of hosts, started with the same environment) or a
  ``LocalCluster`` of this machine (``--dask-local N``, on 127.0.0.1; with
  :data:`LOCAL_CLUSTER_CONFIG`). Dask is imported only here. The dashboard's address is
  printed. A study of many more runs than workers goes to Dask in batches of consecutive runs
  (:func:`batches`, ``Dask.tasks_per_worker``): every task costs milliseconds of CPU in the
  scheduler, the worker and this process, on a LocalCluster on the cores the runs use.
"""
from __future__ import annotations

import os
import sys
import time
import traceback
import uuid
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol, Sequence, TypeVar

from deepc_ros.errors import ConfigError

__all__ = ["RunError", "InProcess", "LocalProcesses", "Dask", "Executor", "run", "describe",
           "add_arguments", "executor_from_options", "EXECUTION_KEYS", "without_execution",
           "count_lines", "LOCAL_CLUSTER_CONFIG", "dask_config_yaml", "batches"]

S = TypeVar("S")
R = TypeVar("R")

#: The variables a BLAS (OpenBLAS, MKL, OpenMP) reads its thread count from when it loads.
BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

#: The keys of a study's results that say how and how fast its runs executed: timings (wall,
#: CPU, per-run and per-solve times, the solve time over the step) and the workers they ran on.
#: Everything else a study writes is the same whatever the executor (tests/test_runner.py).
EXECUTION_KEYS = frozenset({"wall_s", "wall_s_total", "cpu_s", "run_wall_s", "run_s",
                            "setup_ms", "solve_ms_median", "solve_ms_p95", "solve_ms_max",
                            "time_ratio", "workers", "section_wall_s"})

#: The Dask configuration of a ``LocalCluster`` that :class:`Dask` starts (its scheduler,
#: nannies and worker processes). A study's runs hold the GIL of their worker process for
#: seconds; every wake-up of the worker's event loop beside them costs CPU on cores the runs
#: fill, and the same in the scheduler and nannies. Measured on the 2-core machines, a
#: LocalCluster of 2 idle workers with Dask's defaults burns about 9 % of a core (half of it in
#: the scheduler's process, the rest in the workers), with these settings under 2 %
#: (``bash scripts/bench.sh --sections executors``: "idle cluster"):
#:
#: * the worker's statistical profiler off (it samples the running task's stack every 10 ms,
#:   taking the GIL from the run; only the dashboard's Profile page uses it);
#: * the event-loop health tick every second instead of every 20 ms (in every server: the
#:   scheduler, each nanny and each worker; a blocked loop is still reported after
#:   ``distributed.admin.tick.limit``, 3 s);
#: * the memory monitor of each worker and nanny every second instead of every 100 ms (a
#:   worker over its memory limit is paused or restarted within a second);
#: * no ``MALLOC_TRIM_THRESHOLD_`` in the workers' environment (the nannies set it to 64 KiB
#:   by default, to hand freed memory back to the system). Setting it at all turns off glibc's
#:   adaptive mmap threshold: every array of 128 KiB or more is then mapped afresh and freed
#:   to the system, and its pages faulted in again at each use (system time beside the run's
#:   own). The runs allocate such arrays at every step, the robust and lifted QPs most.
#:
#: A cluster of your own (``--scheduler``) reads these from its own configuration
#: (:func:`dask_config_yaml`; docs/cluster.md).
LOCAL_CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}

_limited = False  # this process has set its BLAS to one thread (a worker, once)


def dask_config_yaml() -> str:
    """:data:`LOCAL_CLUSTER_CONFIG` as a Dask configuration file, for a cluster of your own.

    Dask reads every ``*.yaml`` of ``<venv>/etc/dask/`` (and ``~/.config/dask/``) in each of
    its processes: written there on every host of a cluster, it gives the scheduler, the
    nannies and the workers of ``dask scheduler`` / ``dask worker`` what the runner gives the
    ``LocalCluster`` it starts (docs/cluster.md; the SLURM example). A file, not ``DASK_...``
    variables: those are read in lower case, and the nannies' ``MALLOC_TRIM_THRESHOLD_`` is
    removed only by its own name.

    Returns
    -------
    str
        YAML text (``null`` removes a nanny variable).
    """
    import yaml

    tree: dict[str, Any] = {}
    for key, value in LOCAL_CLUSTER_CONFIG.items():
        *parents, leaf = key.split(".")
        node = tree
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return yaml.safe_dump(tree, default_flow_style=False, sort_keys=True)


def without_execution(obj: Any, keys: frozenset = EXECUTION_KEYS) -> Any:
    """A copy of ``obj`` (JSON-like: dicts, lists, values) without the ``keys`` at any depth.

    Parameters
    ----------
    obj : object
        A study's results, e.g. its kpi.json loaded.
    keys : frozenset of str, optional
        The keys dropped; default :data:`EXECUTION_KEYS`.

    Returns
    -------
    object
        The same structure without those keys.
    """
    if isinstance(obj, dict):
        return {k: without_execution(v, keys) for k, v in obj.items() if k not in keys}
    if isinstance(obj, (list, tuple)):
        return [without_execution(v, keys) for v in obj]
    return obj


class RunError(RuntimeError):
    """A run of a study raised: the study stops, naming the run.

    Parameters
    ----------
    index : int
        The run's position in the spec list (also an attribute).
    total : int
        How many runs the study has.
    spec : object
        The spec of the run (also an attribute).
    cause : BaseException
        What the run raised.
    remote_traceback : str, optional
        The traceback of the exception where the run executed (a worker's, or this process's;
        also an attribute).
    """

    def __init__(self, index: int, total: int, spec: Any, cause: BaseException,
                 remote_traceback: str = "") -> None:
        self.index, self.spec, self.remote_traceback = index, spec, remote_traceback
        super().__init__(f"run {index + 1} of {total} failed ({describe(spec)}): "
                         f"{type(cause).__name__}: {cause}")


def count_lines(label: str, every: int = 50) -> Callable[[int, int, Any, Any], str | None]:
    """A study's ``line`` for :func:`run`: ``[label] done/total runs (T s)`` every ``every`` runs.

    Parameters
    ----------
    label : str
        The study's name in the line.
    every : int, optional
        Runs between two lines (and the last run).

    Returns
    -------
    callable
        ``line(done, total, spec, result)``, timed from this call.
    """
    t0 = time.perf_counter()

    def line(done: int, total: int, spec: Any, result: Any) -> str | None:
        if done % every == 0 or done == total:
            return f"[{label}] {done}/{total} runs ({time.perf_counter() - t0:.0f} s)"
        return None

    return line


def describe(spec: Any) -> str:
    """Say what a spec is, for a message: its own description, else seed, method, scenario.

    The spec's own description is what its ``describe`` method returns.

    Parameters
    ----------
    spec : object
        A run's spec.

    Returns
    -------
    str
        E.g. ``main/with_gains op, seed 3, scenario with_gains``.
    """
    own = getattr(spec, "describe", None)
    if callable(own):
        return str(own())
    parts = [f"{k} {getattr(spec, k)}" for k in ("seed", "method", "scenario") if hasattr(spec, k)]
    return ", ".join(parts) or repr(spec)


def limit_blas_threads() -> None:
    """One BLAS thread in this process from now on (a worker's set-up; idempotent)."""
    global _limited
    if _limited:
        return
    for k in BLAS_ENV:
        os.environ[k] = "1"
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)  # the BLAS already loaded (numpy's OpenBLAS); never restored
    _limited = True


def _local_worker_init() -> None:
    """A local worker process: one BLAS thread, and Ctrl-C left to the parent.

    The terminal sends SIGINT to the whole foreground process group; the parent cancels the
    study and ends its workers, so a worker ignores it (no traceback from every worker).
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_blas_threads()


def _in_worker(fn: Callable[[Any], Any], spec: Any) -> Any:
    """One run in a worker: the worker's BLAS limited on its first run, then ``fn(spec)``."""
    limit_blas_threads()
    return fn(spec)


class _RunFailed(Exception):
    """A run of a batch raised in a worker: its index, the exception and its traceback."""

    def __init__(self, index: int, cause: BaseException, remote_traceback: str) -> None:
        super().__init__(index, cause, remote_traceback)  # the arguments make it picklable
        self.index, self.cause, self.remote_traceback = index, cause, remote_traceback


def _batch_in_worker(fn: Callable[[Any], Any], batch: Sequence[tuple[int, Any]]) -> list[Any]:
    """The runs of a batch ``[(index, spec), ...]`` one after the other in a worker."""
    limit_blas_threads()
    out = []
    for i, spec in batch:
        try:
            out.append(fn(spec))
        except Exception as exc:  # noqa: BLE001  (reported with its spec)
            raise _RunFailed(i, exc, _trace(exc)) from None
    return out


def batches(order: Sequence[int], cost: Sequence[float], tasks: int) -> list[list[int]]:
    """``order`` cut into about ``tasks`` consecutive batches of about equal total cost.

    A batch takes runs in ``order`` until its cost reaches the total over ``tasks``; a run that
    costs that much alone is a batch of its own. Runs start longest first, so the long runs
    stand alone and the short ones, last, share tasks.

    Parameters
    ----------
    order : sequence of int
        The runs (indices) in the order they start.
    cost : sequence of float
        The expected cost of each run, by index (> 0).
    tasks : int
        How many batches to aim at (>= 1); ``len(order)`` or more: one run per batch.

    Returns
    -------
    list of list of int
        The batches, in ``order``; together every index of ``order`` once.
    """
    if tasks >= len(order):
        return [[i] for i in order]
    share = sum(cost[i] for i in order) / tasks
    out: list[list[int]] = []
    load = 0.0
    for i in order:
        if not out or load >= share:
            out.append([])
            load = 0.0
        out[-1].append(i)
        load += cost[i]
    return out


@contextmanager
def _blas_env(drop: Sequence[str] = ()) -> Iterator[None]:
    """``*_NUM_THREADS=1``, and no ``drop`` variables, here while workers are spawned from here."""
    saved = {k: os.environ.get(k) for k in (*BLAS_ENV, *drop)}
    os.environ.update(dict.fromkeys(BLAS_ENV, "1"))
    for k in drop:
        os.environ.pop(k, None)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _trace(exc: BaseException) -> str:
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))


class Executor(Protocol):
    """What :func:`run` needs of an executor."""

    workers: int  # how many runs it executes at once

    def execute(self, fn: Callable[[Any], Any], specs: Sequence[Any], order: Sequence[int],
                done: Callable[[int, Any], None], log: Callable[[str], None],
                cost: Sequence[float] | None = None) -> None:
        """Run ``fn(specs[i])`` for every i of ``order`` (start in that order), ``done(i, r)``.

        Parameters
        ----------
        fn : callable
            ``fn(spec) -> result``, module-level (picklable by reference).
        specs : sequence
            The specs of the study.
        order : sequence of int
            Indices into ``specs``: the order the runs start in.
        done : callable
            ``done(i, result)``, called in this process for each finished run.
        log : callable
            ``log(text)`` for a note to the user (a retry, the dashboard's address).
        cost : sequence of float, optional
            The expected cost of each run, by index (Dask cuts batches by it; the others
            need only ``order``).
        """


@dataclass
class InProcess:
    """Every run in this process, one after the other (BLAS held at one thread meanwhile).

    Attributes
    ----------
    workers : int
        Always 1: one run at a time.
    """

    workers: int = 1

    def __str__(self) -> str:
        return "this process"

    def execute(self, fn: Callable[[Any], Any], specs: Sequence[Any], order: Sequence[int],
                done: Callable[[int, Any], None], log: Callable[[str], None],
                cost: Sequence[float] | None = None) -> None:
        """Run the specs in ``order``; the first that raises stops the study (RunError).

        Parameters
        ----------
        fn : callable
            ``fn(spec) -> result``, module-level (picklable by reference).
        specs : sequence
            The specs of the study.
        order : sequence of int
            Indices into ``specs``: the order the runs start in.
        done : callable
            ``done(i, result)``, called in this process for each finished run.
        log : callable
            ``log(text)`` for a note to the user (a retry, the dashboard's address).
        cost : sequence of float, optional
            The expected cost of each run, by index (Dask cuts batches by it; the others
            need only ``order``).
        """
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            for i in order:
                try:
                    result = fn(specs[i])
                except Exception as exc:  # noqa: BLE001  (reported with its spec)
                    raise RunError(i, len(specs), specs[i], exc, _trace(exc)) from exc
                done(i, result)


@dataclass
class LocalProcesses:
    """Spawned worker processes of this machine (``concurrent.futures``); needs no Dask.

    Attributes
    ----------
    workers : int
        Worker processes.
    retries : int
        How often the pool is rebuilt after a worker process died (its runs run again).
    """

    workers: int = 2
    retries: int = 2

    def __post_init__(self) -> None:
        if self.workers < 1 or self.retries < 0:
            raise ConfigError(f"workers={self.workers}, retries={self.retries}: expected "
                              "workers >= 1 and retries >= 0")

    def __str__(self) -> str:
        return f"{self.workers} local processes"

    def execute(self, fn: Callable[[Any], Any], specs: Sequence[Any], order: Sequence[int],
                done: Callable[[int, Any], None], log: Callable[[str], None],
                cost: Sequence[float] | None = None) -> None:
        """Run the specs on the pool, starting in ``order``; rebuild it when a worker dies.

        Parameters
        ----------
        fn : callable
            ``fn(spec) -> result``, module-level (picklable by reference).
        specs : sequence
            The specs of the study.
        order : sequence of int
            Indices into ``specs``: the order the runs start in.
        done : callable
            ``done(i, result)``, called in this process for each finished run.
        log : callable
            ``log(text)`` for a note to the user (a retry, the dashboard's address).
        cost : sequence of float, optional
            The expected cost of each run, by index (Dask cuts batches by it; the others
            need only ``order``).
        """
        import concurrent.futures as cf
        import multiprocessing as mp
        from concurrent.futures.process import BrokenProcessPool

        left = list(order)
        for attempt in range(self.retries + 1):
            with _blas_env():
                pool = cf.ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"),
                                              initializer=_local_worker_init)
            futures: dict[Any, int] = {}
            broken = False
            try:
                for i in left:  # submitted in order: the pool's queue is first in, first out
                    futures[pool.submit(_in_worker, fn, specs[i])] = i
                for f in cf.as_completed(futures):
                    exc = f.exception()
                    if isinstance(exc, BrokenProcessPool):
                        broken = True
                        break
                    if exc is not None:
                        i = futures[f]
                        raise RunError(i, len(specs), specs[i], exc, _trace(exc)) from exc
                    done(futures[f], f.result())
            except BaseException:
                _stop(pool)
                raise
            # the runs that finished are kept, even those not yet seen when the pool broke
            for f, i in futures.items():
                if f.done() and not f.cancelled() and f.exception() is None:
                    done(i, f.result())
            left = [i for i in left if not any(j == i and f.done() and not f.cancelled()
                                               and f.exception() is None
                                               for f, j in futures.items())]
            if not broken:
                pool.shutdown()
                return
            _stop(pool)
            log(f"a worker process died: {len(left)} run(s) start again on a new pool "
                f"(retry {attempt + 1} of {self.retries})")
        raise RuntimeError(f"worker processes died {self.retries + 1} times; {len(left)} run(s) "
                           f"did not finish, the first: {describe(specs[left[0]])}")


def _stop(pool: Any) -> None:
    """Cancel what is queued and end the worker processes now (not after their current run)."""
    procs = list(getattr(pool, "_processes", {}).values())  # no public way before Python 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=10)
        if p.is_alive():
            p.kill()
            p.join()


@dataclass
class Dask:
    """A ``dask.distributed`` cluster: a running scheduler, or a ``LocalCluster`` started here.

    Attributes
    ----------
    address : str or None
        The scheduler's address (``tcp://HOST:8786``); None starts a LocalCluster of
        ``n_workers`` single-threaded worker processes on ``host`` and closes it afterwards.
    n_workers : int
        Workers of the LocalCluster (ignored with ``address``).
    host : str
        Where the LocalCluster listens (loopback by default: nothing leaves this machine).
    dashboard_address : str
        The LocalCluster's dashboard (port 0: any free port; its address is printed).
    profile : bool
        The LocalCluster workers' statistical profiler (the dashboard's Profile page). Off by
        default: it samples the running run's Python stack every 10 ms, in the run's own
        process, and a study needs no profile. The LocalCluster's other settings:
        :data:`LOCAL_CLUSTER_CONFIG`. A remote cluster's workers have their own settings
        (docs/cluster.md).
    tasks_per_worker : int
        A study of more runs than ``tasks_per_worker`` x workers (those connected when the
        study starts) goes to Dask in that many tasks, each a batch of consecutive runs of
        about equal cost (:func:`batches`); fewer runs: one task per run. Each task costs the
        scheduler, the worker and this process some milliseconds of CPU, on the cores the runs
        need on a LocalCluster; a batch is a 32nd of a worker's share of the study, so the
        last batches still spread the end of the study over the workers.
    workers : int
        Filled in when connected: the workers the scheduler has.
    """

    address: str | None = None
    n_workers: int = 2
    host: str = "127.0.0.1"
    dashboard_address: str = "127.0.0.1:8787"
    profile: bool = False
    tasks_per_worker: int = 32
    workers: int = 0

    def __post_init__(self) -> None:
        if self.address is None and self.n_workers < 1:
            raise ConfigError(f"n_workers={self.n_workers}: expected >= 1")
        if self.tasks_per_worker < 1:
            raise ConfigError(f"tasks_per_worker={self.tasks_per_worker}: expected >= 1")
        if self.address is None:
            self.workers = self.n_workers

    def __str__(self) -> str:
        if self.address is None:
            return f"a Dask LocalCluster of {self.n_workers} workers"
        return f"the Dask scheduler at {self.address}"

    def execute(self, fn: Callable[[Any], Any], specs: Sequence[Any], order: Sequence[int],
                done: Callable[[int, Any], None], log: Callable[[str], None],
                cost: Sequence[float] | None = None) -> None:
        """Submit every run or batch (priority by ``order``), collect them as they finish.

        Parameters
        ----------
        fn : callable
            ``fn(spec) -> result``, module-level (picklable by reference).
        specs : sequence
            The specs of the study.
        order : sequence of int
            Indices into ``specs``: the order the runs start in.
        done : callable
            ``done(i, result)``, called in this process for each finished run.
        log : callable
            ``log(text)`` for a note to the user (a retry, the dashboard's address).
        cost : sequence of float, optional
            The expected cost of each run, by index, for the batches (default: all equal).
        """
        try:
            import dask
            from distributed import Client, LocalCluster, as_completed
        except ImportError as exc:  # pragma: no cover - a pinned dependency
            raise RuntimeError("the Dask executor needs dask.distributed (requirements.txt "
                               "pins it): pip install distributed") from exc
        cluster = None
        client = None
        futures: dict[Any, list[int]] = {}
        environ = dict(os.environ)  # the nannies write theirs into it before each spawn
        try:
            if self.address is None:
                # the nannies hand this configuration to the worker processes they start
                quiet = dict(LOCAL_CLUSTER_CONFIG)
                quiet["distributed.worker.profile.enabled"] = self.profile
                # a variable the nannies must not set must not come from here either (left by
                # another cluster's nannies, say)
                unset = [k.rsplit(".", 1)[1] for k, v in quiet.items()
                         if k.startswith("distributed.nanny.pre-spawn-environ.") and v is None]
                with _blas_env(drop=unset), dask.config.set(quiet):
                    cluster = LocalCluster(n_workers=self.n_workers, threads_per_worker=1,
                                           processes=True, host=self.host,
                                           dashboard_address=self.dashboard_address)
                client = Client(cluster)
            else:
                client = Client(self.address)
            self.workers = len(client.scheduler_info().get("workers", {})) or self.workers
            where = (f"a LocalCluster of {self.workers} workers" if cluster is not None
                     else f"scheduler {self.address}, {self.workers} workers now")
            log(f"Dask dashboard: {client.dashboard_link} ({where})")
            token = uuid.uuid4().hex[:8]
            tasks = (self.tasks_per_worker * self.workers if self.workers > 0
                     else len(order))  # no worker yet: one task per run
            groups = batches(order, cost or [1.0] * len(specs), tasks)
            for rank, group in enumerate(groups):
                # higher priority starts first; pure=False: a run is never taken from a cache;
                # a task is named after its first run (the dashboard's task stream)
                f = client.submit(_batch_in_worker, fn, [(i, specs[i]) for i in group],
                                  key=f"run-{group[0]}-{token}",
                                  priority=len(groups) - rank, pure=False)
                futures[f] = group
            for f in as_completed(list(futures)):
                group = futures[f]
                if f.status == "error":  # a run raised, or its workers died too often
                    exc = f.exception()
                    if isinstance(exc, _RunFailed):
                        i = exc.index
                        raise RunError(i, len(specs), specs[i], exc.cause,
                                       exc.remote_traceback) from exc.cause
                    tb = "".join(traceback.format_tb(f.traceback())) if f.traceback() else ""
                    raise RunError(group[0], len(specs), specs[group[0]], exc, tb) from exc
                if f.status != "finished":  # cancelled by someone else, scheduler lost
                    lost = RuntimeError(f"its Dask task was {f.status} (the scheduler restarted, "
                                        "or another client cancelled it)")
                    raise RunError(group[0], len(specs), specs[group[0]], lost)
                for i, result in zip(group, f.result()):
                    done(i, result)
                f.release()
        finally:
            if client is not None:
                if futures:
                    client.cancel(list(futures), force=True)
                client.close()
            if cluster is not None:
                cluster.close()
                # what the nannies set for their workers stays out of this process's later
                # children (a local pool started after the cluster)
                for k in set(os.environ) - set(environ):
                    del os.environ[k]
                os.environ.update(environ)


class _Progress:
    """The bar (stderr is a terminal) or the study's lines (it is not), or nothing."""

    def __init__(self, total: int, label: str, enabled: bool,
                 line: Callable[[int, int, Any, Any], str | None] | None) -> None:
        self.total, self.enabled, self.line, self.n = total, enabled, line, 0
        self.bar = None
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            # a terminal without a size (a pty of 0 x 0) would hide the bar: 80 x 24 there
            try:
                cols, rows = os.get_terminal_size(sys.stderr.fileno())
            except (OSError, ValueError):
                cols = rows = 0
            sized = cols > 0 and rows > 0
            self.bar = tqdm(total=total, desc=label, unit="run", file=sys.stderr,
                            dynamic_ncols=sized, ncols=None if sized else 80,
                            nrows=None if sized else 24)

    def log(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr, flush=True)

    def update(self, spec: Any, result: Any) -> None:
        self.n += 1
        if self.bar is not None:
            self.bar.update(1)  # the bar shows the count: no lines beside it
        elif self.enabled and self.line is not None:
            text = self.line(self.n, self.total, spec, result)
            if text:
                self.log(text)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(specs: Sequence[S], fn: Callable[[S], R], executor: Executor | None = None, *,
        cost: Callable[[S], float] | None = None, progress: bool = True,
        line: Callable[[int, int, S, R], str | None] | None = None,
        label: str = "runs") -> list[R]:
    """Run ``fn`` on every spec on ``executor``; the results in spec order.

    Parameters
    ----------
    specs : sequence
        Picklable specs (frozen dataclasses), one per run.
    fn : callable
        A module-level function ``fn(spec) -> result`` (picklable by reference); results must
        be picklable.
    executor : Executor, optional
        :class:`InProcess`, :class:`LocalProcesses` (default, 2 workers) or :class:`Dask`.
    cost : callable, optional
        Expected run time of a spec (relative); runs start in decreasing cost. Default: the
        spec's ``cost`` attribute, else 1.
    progress : bool, optional
        A progress bar on stderr if it is a terminal, else the ``line`` of each run; also the
        executor's notes (a retry) are printed. The Dask dashboard's address is printed always.
    line : callable, optional
        ``line(done, total, spec, result)`` -> a line for stderr (or None) after each run when
        stderr is not a terminal (a bar shows the count there).
    label : str, optional
        The bar's title.

    Returns
    -------
    list
        ``fn(spec)`` for every spec, in the order of ``specs``.

    Raises
    ------
    RunError
        If a run raised (the message names its spec); the other runs are cancelled.
    KeyboardInterrupt
        On Ctrl-C, after the queued runs are cancelled and the workers stopped.
    """
    specs = list(specs)
    executor = LocalProcesses() if executor is None else executor
    price = cost or (lambda s: float(getattr(s, "cost", 1.0)))
    costs = [price(s) for s in specs]
    order = sorted(range(len(specs)), key=lambda i: -costs[i])  # stable: ties in order
    results: list[Any] = [None] * len(specs)
    got = [False] * len(specs)
    bar = _Progress(len(specs), label, progress, line)

    def done(i: int, result: Any) -> None:
        if got[i]:
            return  # a run retried after its first result arrived: the first one stands
        results[i], got[i] = result, True
        bar.update(specs[i], result)

    def log(text: str) -> None:
        if progress or text.startswith("Dask dashboard"):
            bar.log(text)

    try:
        if specs:
            executor.execute(fn, specs, order, done, log, cost=costs)
    finally:
        bar.close()
    missing = [i for i, ok in enumerate(got) if not ok]
    if missing:  # an executor that lost a run without an error would be a bug: never silent
        raise RuntimeError(f"{len(missing)} of {len(specs)} runs returned no result, the first: "
                           f"{describe(specs[missing[0]])}")
    return results


# -- command line -----------------------------------------------------------------------------

def add_arguments(parser: Any) -> None:
    """The executor options of ``deepc-ros study``: ``--scheduler`` and ``--dask-local``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``study`` subcommand's parser (its ``--workers`` / ``--season-workers`` give the
        local processes).
    """
    g = parser.add_argument_group("where the runs execute (Monte-Carlo and season studies)")
    x = g.add_mutually_exclusive_group()
    x.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the Dask cluster of this scheduler (tcp://HOST:8786; workers "
                        "with the same environment); default: local processes")
    x.add_argument("--dask-local", type=int, default=None, metavar="N",
                   help="run on a Dask LocalCluster of N single-threaded worker processes on "
                        "127.0.0.1 (dashboard address printed)")


def executor_from_options(workers: int, scheduler: str | None = None,
                          dask_local: int | None = None) -> Executor:
    """The executor the options ask for.

    Parameters
    ----------
    workers : int
        Local worker processes (1: this process).
    scheduler : str or None
        A Dask scheduler's address.
    dask_local : int or None
        Workers of a Dask LocalCluster.

    Returns
    -------
    Executor
        :class:`Dask` for a scheduler or ``dask_local``, else :class:`InProcess` for one worker
        and :class:`LocalProcesses` for more.

    Raises
    ------
    ConfigError
        If ``workers`` or ``dask_local`` is < 1, or the address has no ``HOST:PORT``.
    """
    if scheduler is not None:
        if ":" not in scheduler:
            raise ConfigError(f"--scheduler {scheduler!r}: expected a scheduler address such "
                              "as tcp://HOST:8786")
        return Dask(address=scheduler)
    if dask_local is not None:
        if dask_local < 1:
            raise ConfigError(f"--dask-local {dask_local}: expected >= 1 workers")
        return Dask(n_workers=dask_local)
    if workers < 1:
        raise ConfigError(f"workers={workers}: expected >= 1")
    return InProcess() if workers == 1 else LocalProcesses(workers)
