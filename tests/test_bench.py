# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The benchmark command runs (quick mode) and writes every section with finite numbers.

No timing bound is asserted here: the figures are measured by ``scripts/bench.sh`` and judged in
bench/results.md. This test checks that the command works, its output is complete, and the
figures keep their relations: each ratio is of the same run's figures, a median is at most its
p95, a total is the sum of its processes. How the loop with the recorder compares with the loop
without (CPU per step, steps/s) is a figure of the benchmark: at a quick run's few hundred steps
the two differ by less than a loaded machine's noise.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from rosutil import fresh_domain_id, ros_env

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bench.run import SECTIONS as BENCH_SECTIONS  # noqa: E402
from deepc_ros.control import methods as method_table  # noqa: E402
from deepc_ros.ros import wire  # noqa: E402

SECTIONS = ("steps", "baseline", "t_sweep", "study", "season", "ros", "coupled", "scaling",
            "executors", "memory", "targets")


def numbers(obj, path=""):
    """(path, value) of every number in a nested structure."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from numbers(v, f"{path}[{i}]")
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield path, obj


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("bench")
    # every section but middleware, which its own fixture below runs (with the profile helper)
    sections = ",".join(s for s in BENCH_SECTIONS if s != "middleware")
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "bench.sh"), "--quick", "--sections",
                           sections, "--out", str(out)],
                          env=ros_env(fresh_domain_id()), cwd=str(out), capture_output=True,
                          text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    return json.loads((out / "results.json").read_text()), (out / "results.md").read_text()


def test_quick_bench_writes_every_section_with_finite_numbers(quick_results) -> None:
    res, _ = quick_results
    assert res["meta"]["quick"] is True
    for sec in SECTIONS:
        assert res.get(sec), f"section {sec} missing or empty"
    bad = [(p, v) for p, v in numbers({k: res[k] for k in SECTIONS}) if not math.isfinite(v)]
    assert not bad, bad


def test_quick_bench_has_each_figure_of_the_issue(quick_results) -> None:
    res, md = quick_results
    methods = method_table.names()  # the paper's four and the rest of the family
    st = res["steps"]
    for m in methods:
        for key in ("median_ms", "p95_ms", "max_ms", "iterations_median"):
            fig = st["condensed"][m][key]
            assert (fig["min"] <= fig["median"] <= fig["max"]
                    and len(fig["runs"]) == res["steps"]["reps"])
    reps = st["reps"]
    for m in methods:  # per run: median <= p95 <= max of the same steps
        for i in range(reps):
            c = st["condensed"][m]
            assert 0 < c["median_ms"]["runs"][i] <= c["p95_ms"]["runs"][i] <= c["max_ms"]["runs"][i]
    for m in ("op", "bl", "iv", "reg"):  # ARX, SPC and gamma-DDPC have no lifted form
        assert st["lifted"][m]["median_ms"]["median"] > 0
        for i in range(reps):  # the ratio is of the same run's figures (same window)
            assert st["condensed_over_lifted"][m]["median"]["runs"][i] == pytest.approx(
                st["condensed_window"][m]["median_ms"]["runs"][i]
                / st["lifted"][m]["median_ms"]["runs"][i], rel=1e-12)
    for i in range(reps):
        medians = [st["condensed"][m]["median_ms"]["runs"][i] for m in methods]
        assert st["slowest_over_fastest_median"]["runs"][i] == pytest.approx(
            max(medians) / min(medians), rel=1e-12)
    assert st["slowest_over_fastest_median"]["min"] >= 1.0
    bl = res["baseline"]
    for fam, names in (("op", ("op_param", "op_rebuilt")), ("reg", ("reg_param", "reg_rebuilt"))):
        for name in names:
            assert bl[fam][name]["baseline_over_project"]["median"] > 0
            assert bl[fam][name]["du_max_W"]["median"] >= 0
    # cvxpy solves the project's OP problem: the same applied input
    assert bl["op"]["op_param"]["du_max_W"]["max"] < 1e-1
    sw = res["t_sweep"]
    assert sw["T"] == [300, 720, 1440, 2880]
    for T in sw["T"]:
        for m in methods:
            assert sw[str(T)][m]["build_s"]["median"] > 0
    assert set(sw["ratio_median_tmax_over_tmin"]) == set(methods)
    for m in methods:
        for i, r in enumerate(sw["ratio_median_tmax_over_tmin"][m]["runs"]):
            assert r == pytest.approx(sw[str(max(sw["T"]))][m]["median_ms"]["runs"][i]
                                      / sw[str(min(sw["T"]))][m]["median_ms"]["runs"][i],
                                      rel=1e-12)
    assert res["study"]["wall_s"]["median"] > 0 and res["study"]["peak_rss_mb"]["median"] > 0
    se = res["season"]
    assert se["days"] == 3 and se["runs"] == 8 * se["seeds"]  # quick: a shortened season
    assert se["steps_per_s"]["median"] > 0 and se["baseline_ms_per_step"]["median"] > 0
    assert se["season_over_baseline"]["median"] > 0
    ros = res["ros"]
    assert ros["steps_per_s"]["median"] > 0
    assert ros["recorder_written"]["median"] <= ros["messages_expected"]["median"]
    assert ros["controller_cpu_ms_per_step"]["median"] > 0
    assert set(ros["peak_rss_mb"]) == {"plant", "controller", "recorder"}
    assert {t["figure"] for t in res["targets"]} >= {"default study, wall",
                                                     "slowest / fastest method, median"}
    for heading in ("## Targets", "## Per-step controller time", "## cvxpy baselines",
                    "## Identification length T", "## Default study", "## Heating-season study",
                    "## ROS 2 lockstep loop",
                    "## Peak memory"):
        assert heading in md


def test_quick_bench_has_the_executors_section(quick_results) -> None:
    """Executors: the study through each of them, Dask's overhead, runs/s measured and on paper."""
    res, md = quick_results
    ex = res["executors"]
    assert ex["executors"] == ["in-process", "local-2", "dask-1", "dask-2"]
    for name in ex["executors"]:
        assert ex["wall_s"][name]["median"] > 0
        assert ex["runs_per_s"][name]["median"] > 0
    assert set(ex["paper_runs_per_s"]) == {"1", "2", "8", "64"}
    # on paper, more workers never give fewer runs/s
    paper = [ex["paper_runs_per_s"][w]["median"] for w in ("1", "2", "8", "64")]
    assert paper == sorted(paper) and ex["task_overhead_ms"]["median"] > 0
    assert "Dask LocalCluster overhead vs local processes, 2 workers, same run" in {
        t["figure"] for t in res["targets"]}
    assert "## Studies on each executor" in md


def test_quick_bench_has_the_scaling_section(quick_results) -> None:
    """Scaling: N = 1, 2 zones, separate processes and composed, each with its figures."""
    res, md = quick_results
    sc = res["scaling"]
    assert sc["zones"] == [1, 2] and not sc["errors"]
    for layout in ("separate", "composed"):
        for n in (1, 2):
            f = sc["results"][layout][str(n)]
            assert f["steps"] == n * sc["steps_per_zone"]
            assert f["steps_per_s"]["median"] > 0 and f["window_s"]["median"] > 0
            assert (f["latency_ms_max_p95"]["median"]
                    >= f["latency_ms_median_of_medians"]["median"] > 0)
            assert (f["peak_rss_mb_per_zone"]["median"]
                    > f["peak_rss_mb_per_zone_no_recorder"]["median"] > 0)
            assert f["messages_expected"]["median"] == len(wire.LOOP_TOPICS) * f["steps"]
            assert 0 <= f["recorder_written"]["median"] <= f["messages_expected"]["median"]
            assert f["held"]["median"] >= 0 and f["messages_lost"]["median"] >= 0
            assert f["cpu"]["total_cpus"]["median"] > 0 and f["cpu"]["recorder_cpus"]["median"] > 0
    assert "## Scaling" in md


# --------------------------------------------------------------------------------------------
# The middleware section alone (--sections middleware), with the profile helper
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def quick_middleware(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("bench-middleware")
    proc = subprocess.run([sys.executable, "-m", "bench", "--quick", "--sections", "middleware",
                           "--out", str(out), "--profile", str(out / "profile")],
                          env=ros_env(fresh_domain_id()), cwd=str(ROOT), capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    return (json.loads((out / "results.json").read_text()), (out / "results.md").read_text(),
            out / "profile")


def test_quick_middleware_section_has_every_figure(quick_middleware) -> None:
    """Ping-pong, the loop with and without the recorder, their ratios, the targets."""
    res, md, _ = quick_middleware
    mw = res["middleware"]
    assert set(res) == {"meta", "middleware", "memory", "targets"}
    bad = [(p, v) for p, v in numbers(mw) if not math.isfinite(v)]
    assert not bad, bad
    reps = res["meta"]["settings"]["reps"]
    for variant in ("float64", "typed", "controlled"):
        pp = mw["pingpong"][variant]
        assert len(pp["round_trips_per_s"]["runs"]) == reps
        assert pp["round_trips_per_s"]["median"] > 0
        for run, ping, pong in zip(pp["total_cpu_ms_per_rt"]["runs"],
                                   pp["ping_cpu_ms_per_rt"]["runs"],
                                   pp["pong_cpu_ms_per_rt"]["runs"]):
            assert ping > 0 and pong > 0 and run == pytest.approx(ping + pong)
    assert set(mw["loops"]) == {"current"} and "error" not in mw["trees"]["current"]
    for layout, procs in (("no_recorder", {"plant", "controller"}),
                          ("recorder", {"plant", "controller", "recorder"})):
        lp = mw["loops"]["current"][layout]
        # timed from the schedule's first method switch, one closed-loop day in
        assert lp["steps"] == mw["closed_loop_steps"] - 144
        cpu = lp["cpu_ms_per_step"]
        assert set(cpu) == procs | {"total"}
        for i in range(reps):
            assert cpu["total"]["runs"][i] == pytest.approx(sum(cpu[p]["runs"][i] for p in procs))
            for variant in ("float64", "typed", "controlled"):
                rate = mw["pingpong"][variant]["round_trips_per_s"]["runs"][i]
                assert lp["fraction_of_pingpong"][variant]["runs"][i] == pytest.approx(
                    lp["steps_per_s"]["runs"][i] / rate)
        assert all(cpu[p]["median"] > 0 for p in procs) and lp["steps_per_s"]["median"] > 0
        assert ("steps_per_s_bag" in lp) == (layout == "recorder")
    # How much the recorder costs (CPU per step, steps/s) is the benchmark's figure, not a
    # test's: at a quick run's few hundred steps the two loops differ by less than a loaded
    # machine's noise, in CPU per step as in steps/s.
    assert {t["figure"] for t in res["targets"]} == {
        "ROS 2 lockstep loop with recorder, closed-loop steps/s (middleware section)",
        "loop with recorder / float64 ping-pong round trips/s, same run",
        "loop with recorder, CPU per step, all processes",
        "loop with recorder, controller CPU per step",
        "loop with recorder, recorder CPU per step"}
    assert "## Middleware limit and the lockstep loop" in md


def test_quick_middleware_profile_names_the_nodes_functions(quick_middleware) -> None:
    """--profile: each node's profile and its top functions by cumulative and by own time."""
    _, _, prof = quick_middleware
    for node in ("controller", "plant"):
        assert (prof / f"{node}.prof").stat().st_size > 0
        cumulative = (prof / f"{node}_cumulative.txt").read_text()
        assert "Ordered by: cumulative time" in cumulative
        assert f"deepc_ros/nodes/{node}_node.py" in cumulative
        assert "Ordered by: internal time" in (prof / f"{node}_tottime.txt").read_text()


def test_checkout_of_a_commit_imports_its_own_sources_and_is_removed() -> None:
    """The baseline's tree: a git worktree whose deepc_ros the venv imports, gone afterwards."""
    from bench.middleware import checkout, domain_id

    with checkout("HEAD") as tree:
        root = tree.root
        assert (root / "deepc_ros" / "nodes" / "plant_node.py").is_file()
        found = subprocess.run(
            [sys.executable, "-c", "import deepc_ros; print(deepc_ros.__file__)"],
            env=tree.env(domain_id()), cwd=str(root), capture_output=True, text=True,
            check=True).stdout.strip()
        assert Path(found).is_relative_to(root)
        assert str(root) in subprocess.run(["git", "worktree", "list"], cwd=str(ROOT),
                                           capture_output=True, text=True, check=True).stdout
    assert not root.exists()
    assert str(root) not in subprocess.run(["git", "worktree", "list"], cwd=str(ROOT),
                                           capture_output=True, text=True, check=True).stdout


def test_controlled_pingpong_is_the_closed_loop_and_runs_a_repeated_ping_once() -> None:
    """The controlled variant's pong answers with the offline closed loop's inputs, step for step.

    Ping fills each Forecast from the generated weather, pong steps its controller and plant on
    it; a ping sent again during the warm-up (its answer was late) gets the same input without
    running the step twice; an exchange out of order is an error.
    """
    from types import SimpleNamespace

    from bench.middleware import _controlling, _first_exchanged_step, _forecasting
    from deepc_ros.control.settings import ControllerConfig
    from deepc_ros.config import PlantConfig
    from deepc_ros.sim.loop import run_closed_loop

    last = 12
    put = _forecasting(lambda m, i: setattr(m, "first_step", i), last)
    control = _controlling(last)
    msg = SimpleNamespace(first_step=0, step_s=wire.STEP_S, ambient_degc=[], solar_w_m2=[])
    answers = {}
    for i in [0, 0, 1, 2, 2, 3] + list(range(4, last + 1)):
        put(msg, i)
        u = control(i, msg)
        assert answers.setdefault(i, u) == u
    k0 = _first_exchanged_step()
    cfg = ControllerConfig(method="op")
    traj, _ = run_closed_loop(PlantConfig(), cfg, k0 - cfg.ident_steps + last + 1)
    assert [answers[i] for i in range(last + 1)] == list(traj.u[k0:k0 + last + 1])
    with pytest.raises(ValueError, match="exchange 14 after 12"):
        put(msg, 14)
        control(14, msg)
