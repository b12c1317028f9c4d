# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The studies' runner: one runner, three executors, the same results; faults, Ctrl-C, progress.

The Dask tests start their own LocalCluster of 2 single-threaded workers on 127.0.0.1 and run
tiny studies (runs of milliseconds, or a Monte-Carlo study of half a day on one scenario).
"""
from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest
from runner_jobs import CALLS, Job, work, worker_settings

from deepc_ros.cli import main
from deepc_ros.config import ConfigError
from deepc_ros.studies import montecarlo, runner
from deepc_ros.studies.settings import StudyConfig

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent


def _cluster():
    from distributed import LocalCluster

    return LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address="127.0.0.1:0")


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 workers, started by the test module itself."""
    with _cluster() as c:
        yield c


def _executor(kind: str, cluster) -> runner.Executor:
    if kind == "in-process":
        return runner.InProcess()
    if kind == "local":
        return runner.LocalProcesses(2)
    if kind == "dask-batches":  # 2 workers x 1: the runs in 2 tasks of about equal cost
        return runner.Dask(address=cluster.scheduler_address, tasks_per_worker=1)
    return runner.Dask(address=cluster.scheduler_address)


KINDS = ("in-process", "local", "dask")


def test_in_process_runs_longest_first_and_returns_spec_order():
    jobs = [Job(seed=i, cost=c) for i, c in enumerate([1.0, 3.0, 2.0, 3.0, 0.5])]
    CALLS.clear()
    results = runner.run(jobs, work, runner.InProcess(), progress=False)
    assert CALLS == [1, 3, 2, 0, 4]  # decreasing cost, ties in spec order
    assert [r["seed"] for r in results] == [0, 1, 2, 3, 4]
    assert [r["value"] for r in results] == [j.seed ** 2 + 0.5 for j in jobs]


@pytest.mark.parametrize("kind", KINDS + ("dask-batches",))
def test_every_executor_returns_every_result_in_spec_order_with_one_blas_thread(kind, cluster):
    jobs = [Job(seed=i, cost=float(i % 3)) for i in range(9)]
    results = runner.run(jobs, work, _executor(kind, cluster), progress=False)
    assert [r["seed"] for r in results] == list(range(9))
    assert [r["value"] for r in results] == [i ** 2 + 0.5 for i in range(9)]
    # numpy's OpenBLAS is limited to one thread where the runs execute
    assert all(r["blas"] and set(r["blas"]) == {1} for r in results), results
    if kind != "in-process":
        assert os.getpid() not in {r["pid"] for r in results}


def test_the_local_cluster_the_runner_starts_has_quiet_workers():
    """--dask-local: no profiler, tick and memory monitor slowed, no MALLOC_TRIM_THRESHOLD_.

    The runs hold the GIL of their worker; these callbacks wake the worker's event loop beside
    them (bench/executors.py measures what they cost an idle cluster).
    """
    import dask
    import distributed  # noqa: F401  (puts Dask's defaults of distributed into dask.config)
    from dask.utils import parse_timedelta

    conf = runner.LOCAL_CLUSTER_CONFIG
    keys = ("distributed.admin.tick.interval", "distributed.worker.memory.monitor-interval")
    ms = {k: 1e3 * parse_timedelta(conf[k]) for k in keys}
    # the settings change Dask's defaults (this process has the defaults)
    assert conf["distributed.worker.profile.enabled"] is False
    assert dask.config.get("distributed.worker.profile.enabled") is True
    for key, period in ms.items():
        assert period > 1e3 * parse_timedelta(dask.config.get(key)), key
    before = dict(os.environ)
    [got] = runner.run([Job(seed=0)], worker_settings,
                       runner.Dask(n_workers=1, dashboard_address="127.0.0.1:0"), progress=False)
    assert dict(os.environ) == before  # the nannies' environment does not stay in this process
    assert "profile" not in got["callbacks"] and "profile-cycle" not in got["callbacks"], got
    assert got["callbacks"]["tick"] == ms["distributed.admin.tick.interval"], got
    assert got["callbacks"]["memory_monitor"] == ms[
        "distributed.worker.memory.monitor-interval"], got
    # glibc's adaptive mmap threshold left on in the worker; one BLAS thread
    assert got["environ"].get("MALLOC_TRIM_THRESHOLD_") is None, got
    assert got["environ"]["OPENBLAS_NUM_THREADS"] == "1", got
    # the profiler on again when asked for (the dashboard's Profile page)
    [got] = runner.run([Job(seed=0)], worker_settings,
                       runner.Dask(n_workers=1, dashboard_address="127.0.0.1:0", profile=True),
                       progress=False)
    assert "profile" in got["callbacks"], got
    assert got["callbacks"]["tick"] == ms["distributed.admin.tick.interval"], got


def test_the_dask_config_file_is_the_local_clusters_settings(tmp_path):
    """dask_config_yaml: read by Dask as a config file, it gives LOCAL_CLUSTER_CONFIG back."""
    import dask
    import distributed  # noqa: F401  (Dask's defaults of distributed into dask.config)
    from distributed.nanny import _get_env_variables

    (tmp_path / "deepc-ros.yaml").write_text(runner.dask_config_yaml())
    read = dask.config.collect(paths=[str(tmp_path)], env={})
    merged = dask.config.merge(dask.config.config, read)
    for key, value in runner.LOCAL_CLUSTER_CONFIG.items():
        assert dask.config.get(key, config=merged) == value, key
    # the nannies then spawn their workers without MALLOC_TRIM_THRESHOLD_, still one BLAS thread
    with dask.config.set(merged):
        env = _get_env_variables("distributed.nanny.pre-spawn-environ")
    assert "MALLOC_TRIM_THRESHOLD_" not in env and env["OPENBLAS_NUM_THREADS"] == "1"
    assert "MALLOC_TRIM_THRESHOLD_" in _get_env_variables("distributed.nanny.pre-spawn-environ")


def test_batches_cut_the_order_into_runs_of_equal_cost():
    cost = [1.0] * 40 + [30.0, 20.0]  # two long runs, started first
    order = sorted(range(len(cost)), key=lambda i: -cost[i])
    groups = runner.batches(order, cost, 8)
    assert [i for g in groups for i in g] == order  # every run once, in the order given
    assert groups[0] == [40] and groups[1] == [41]  # a run of a share or more stands alone
    share = sum(cost) / 8
    # a batch closes once it reaches the share: below it by less than one run's cost
    assert all(sum(cost[i] for i in g) < share + 1.0 for g in groups[2:])
    assert len(groups) <= 8 + 1
    assert runner.batches(order, cost, len(order)) == [[i] for i in order]


def test_executors_give_identical_kpi_json_except_execution_keys(cluster, capsys):
    """The same Monte-Carlo study on each executor: kpi.json equal byte for byte, timings aside.

    kpi.json's text is montecarlo.kpi_json of the study's result (what run_montecarlo writes;
    the figures are left out here to keep the test short).
    """
    cfg = StudyConfig(days=0.5, scenarios=("with_gains",))
    mc = montecarlo.MonteCarloConfig(seeds=2, offset_seeds=0, robust_seeds=0, lifted_seeds=0)
    texts = {}
    for kind in KINDS:
        result = montecarlo.run_montecarlo(cfg, mc, None, progress=False,
                                           executor=_executor(kind, cluster))
        kpi = json.loads(montecarlo.kpi_json(result))
        assert kpi["n_runs"] == len(montecarlo.plan(cfg, mc)) and kpi["wall_s"] > 0
        texts[kind] = json.dumps(montecarlo.comparable(kpi), indent=1, sort_keys=True)
    assert texts["local"] == texts["in-process"]
    assert texts["dask"] == texts["in-process"]
    # what is compared is the study's content: per-run KPIs and the findings
    assert '"rmse"' in texts["dask"] and '"verdict"' in texts["dask"]
    assert "Dask dashboard: http://127.0.0.1:" in capsys.readouterr().err


def test_season_on_every_executor_writes_the_same_kpi_json(cluster, tmp_path):
    """The season study too: its kpi.json equal through each executor, execution keys aside."""
    from deepc_ros.studies.season import run_season

    cfg = StudyConfig(methods=("arx", "op"), scenarios=("with_gains",))
    texts = {}
    for kind in KINDS:
        out = tmp_path / kind
        run_season(cfg, seeds=2, days=1, out=out, progress=False,
                   executor=_executor(kind, cluster))
        kpi = json.loads((out / "kpi.json").read_text())
        assert len(kpi["runs"]) == 4 and all(r["run_s"] > 0 for r in kpi["runs"])
        texts[kind] = json.dumps(runner.without_execution(kpi), indent=1, sort_keys=True)
    assert texts["local"] == texts["in-process"] and texts["dask"] == texts["in-process"]
    assert '"rmse"' in texts["dask"] and '"months"' in texts["dask"]


def _marks(folder: Path) -> list[tuple[int, int, str]]:
    """(seed, pid, state) of every marker work() left."""
    out = []
    for p in folder.iterdir():
        seed, pid, _ = p.stem.split("-")
        out.append((int(seed), int(pid), p.suffix[1:]))
    return out


def _kill_a_busy_worker(folder: Path, pids: set[int], killed: dict) -> None:
    """Once the held run (seed HOLD) has started on a worker, SIGKILL that worker."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        busy = [(s, p) for s, p, state in _marks(folder)
                if s == HOLD and state == "started" and p in pids]
        if busy:
            killed["seed"], killed["pid"] = busy[0]
            os.kill(busy[0][1], signal.SIGKILL)
            return
        time.sleep(0.01)


HOLD = 2  # its first attempt waits until killed: the kill always lands in the middle of a run


@pytest.mark.parametrize("kind", ("local", "dask"))
def test_a_killed_worker_costs_its_run_a_retry_never_a_result(kind, tmp_path):
    """A worker SIGKILLed in the middle of a run: the run starts again elsewhere, none is lost."""
    marks = tmp_path / "marks"
    marks.mkdir()
    jobs = [Job(seed=i, sleep=0.5, marks=str(marks), hold_seed=HOLD) for i in range(10)]
    killed: dict = {}
    if kind == "dask":
        with _cluster() as c:
            from distributed import Client

            with Client(c) as client:
                pids = set(client.run(os.getpid).values())
            t = threading.Thread(target=_kill_a_busy_worker, args=(marks, pids, killed))
            t.start()
            results = runner.run(jobs, work, runner.Dask(address=c.scheduler_address),
                                 progress=False)
            t.join()
    else:
        # the pool's workers are spawned when the run starts: any pid but ours is a worker
        pids_seen = _ChildPids()
        t = threading.Thread(target=_kill_a_busy_worker, args=(marks, pids_seen, killed))
        t.start()
        results = runner.run(jobs, work, runner.LocalProcesses(2), progress=False)
        t.join()
    assert killed, "no worker was killed: the test did not exercise a retry"
    assert [r["seed"] for r in results] == list(range(10))
    assert [r["value"] for r in results] == [i ** 2 + 0.5 for i in range(10)]
    seen = _marks(marks)
    again = [(s, p, state) for s, p, state in seen if s == killed["seed"]]
    # the killed run started twice: once on the killed worker (never done), once elsewhere
    assert (killed["seed"], killed["pid"], "started") in again
    assert any(state == "done" and p != killed["pid"] for _, p, state in again), again
    assert results[killed["seed"]]["pid"] != killed["pid"]


class _ChildPids:
    """Tell whether a pid is a child process of this one (now): ``pid in _ChildPids()``."""

    def __contains__(self, pid: int) -> bool:
        return pid in {p.pid for p in psutil.Process().children(recursive=True)}


@pytest.mark.parametrize("kind", KINDS + ("dask-batches",))
def test_a_run_that_raises_stops_the_study_naming_its_spec(kind, cluster):
    jobs = [Job(seed=i, method="bl", scenario="without_gains", fail_seed=3) for i in range(6)]
    with pytest.raises(runner.RunError) as err:
        runner.run(jobs, work, _executor(kind, cluster), progress=False)
    msg = str(err.value)
    assert msg.startswith("run 4 of 6 failed (seed 3, method bl, scenario without_gains): ")
    assert msg.endswith("ValueError: seed 3 refuses")
    assert err.value.index == 3 and err.value.spec == jobs[3]
    assert "raise ValueError" in err.value.remote_traceback  # where it raised, in the worker


def test_study_cli_reports_the_run_that_raised_with_its_spec(monkeypatch, tmp_path, capsys):
    real = montecarlo.execute

    def execute(spec):
        if spec.seed == 1 and spec.method == "op":
            raise FloatingPointError("the QP diverged")
        return real(spec)

    monkeypatch.setattr(montecarlo, "execute", execute)
    argv = ["study", "--seeds", "2", "--days", "0.5", "--offset-seeds", "0", "--robust-seeds",
            "0", "--lifted-seeds", "0", "--workers", "1", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "FloatingPointError: the QP diverged" in err
    assert "seed 1, method op, scenario" in err and "deepc-ros study: error: run " in err
    assert not (tmp_path / "kpi.json").exists()  # a study with a failed run writes no results


@pytest.mark.parametrize("kind", ("local", "dask-local"))
def test_ctrl_c_stops_the_study_and_leaves_no_process_behind(kind, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(TESTS), str(ROOT)]))
    p = subprocess.Popen([sys.executable, str(TESTS / "runner_jobs.py"), kind, str(marks)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)  # its own process group, as a terminal's job
    try:
        deadline = time.monotonic() + 120
        while len(list(marks.iterdir())) < 2:  # both workers are in a run of 60 s
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "the runs did not start"
            time.sleep(0.05)
        family = psutil.Process(p.pid).children(recursive=True)
        assert len(family) >= 2
        os.killpg(p.pid, signal.SIGINT)  # Ctrl-C: the whole foreground group gets SIGINT
        out, err = p.communicate(timeout=50)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 130 and "interrupted" in out, (out, err)
    gone, alive = psutil.wait_procs(family, timeout=15)
    assert not alive, f"left behind: {alive}"
    left = []
    for q in psutil.process_iter(["pid"]):
        try:
            if os.getsid(q.pid) == p.pid:
                left.append(q)
        except OSError:
            pass
    assert not left, f"left behind in the study's session: {left}"
    assert all(s.endswith(".started") for s in os.listdir(marks))  # no run went on to its end


class _Terminal(io.StringIO):

    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("tty", (True, False))
def test_progress_bar_on_a_terminal_lines_otherwise(tty, monkeypatch):
    stream = _Terminal() if tty else io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    jobs = [Job(seed=i) for i in range(3)]
    runner.run(jobs, work, runner.InProcess(), label="tiny",
               line=lambda done, total, spec, r: f"line {done}/{total} seed {spec.seed}")
    text = stream.getvalue()
    if tty:  # tqdm: count, rate, time left; no lines beside the bar
        assert "tiny" in text and "3/3" in text and "run/s" in text and "line " not in text
    else:
        assert text.splitlines() == [f"line {n}/3 seed {s}" for n, s in ((1, 0), (2, 1), (3, 2))]
    stream.truncate(0)
    runner.run(jobs, work, runner.InProcess(), progress=False, line=lambda *a: "line")
    assert stream.getvalue().strip("\x00") == ""


def test_executor_options_build_the_executor_or_name_the_bad_value():
    assert isinstance(runner.executor_from_options(1), runner.InProcess)
    local = runner.executor_from_options(3)
    assert isinstance(local, runner.LocalProcesses) and local.workers == 3
    d = runner.executor_from_options(2, scheduler="tcp://10.0.0.5:8786")
    assert isinstance(d, runner.Dask) and d.address == "tcp://10.0.0.5:8786"
    d = runner.executor_from_options(2, dask_local=4)
    assert isinstance(d, runner.Dask) and d.address is None and d.n_workers == 4
    with pytest.raises(ConfigError, match="--dask-local 0: expected >= 1"):
        runner.executor_from_options(2, dask_local=0)
    with pytest.raises(ConfigError, match="--scheduler 'somehost': expected a scheduler address"):
        runner.executor_from_options(2, scheduler="somehost")
    with pytest.raises(ConfigError, match="workers=0: expected >= 1"):
        runner.executor_from_options(0)
    with pytest.raises(SystemExit) as ex:  # argparse: the two are exclusive
        main(["study", "--seeds", "2", "--dask-local", "2", "--scheduler", "tcp://h:1"])
    assert ex.value.code == 2


def test_one_runner_no_study_has_a_pool_of_its_own():
    """Only runner.py starts worker processes; the studies hand it their runs."""
    import ast

    studies = ROOT / "deepc_ros" / "studies"
    pools = {"multiprocessing", "concurrent", "distributed", "dask"}
    for f in sorted(studies.glob("*.py")):
        if f.name == "runner.py":
            continue
        text = f.read_text()
        for node in ast.walk(ast.parse(text)):  # imports, not words (a docstring may say
            if isinstance(node, ast.Import):    # "distributed control")
                roots = {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                roots = {(node.module or "").split(".")[0]}
            else:
                continue
            assert not roots & pools, f"{f.name} imports {roots & pools}: use runner.run"
        for word in ("ProcessPoolExecutor", "_worker_init", ".Pool("):
            assert word not in text, f"{f.name} uses {word}: runs go through runner.run"
    for name in ("montecarlo.py", "season.py", "study.py", "tuning.py", "coupled.py"):
        assert "runner.run(" in (studies / name).read_text(), name


def test_a_scheduler_that_cannot_be_reached_is_named(capsys, tmp_path):
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["study", "--seeds", "2", "--days", "0.5", "--scheduler", "tcp://127.0.0.1:1",
                     "--out", str(tmp_path)]) == 2
    assert ("deepc-ros study: error: timed out trying to connect to tcp://127.0.0.1:1"
            in capsys.readouterr().err)
