# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The benchmark command runs (quick mode) and writes every section with finite numbers.

No timing is asserted here: the figures are measured by ``scripts/bench.sh`` and judged in
bench/results.md; this test only checks that the command works and its output is complete.
"""
from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest
from rosutil import fresh_domain_id, ros_env

from deepc_ros import wire

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = ("steps", "baseline", "t_sweep", "study", "season", "ros", "scaling", "memory", "targets")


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
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "bench.sh"), "--quick", "--out", str(out)],
                          env=ros_env(fresh_domain_id()), cwd=str(out), capture_output=True, text=True,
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
    methods = ("arx", "op", "bl", "iv")
    st = res["steps"]
    for m in methods:
        for key in ("median_ms", "p95_ms", "max_ms", "iterations_median"):
            fig = st["condensed"][m][key]
            assert fig["min"] <= fig["median"] <= fig["max"] and len(fig["runs"]) == res["steps"]["reps"]
    for m in ("op", "bl", "iv"):  # ARX has no lifted form
        assert st["lifted"][m]["median_ms"]["median"] > 0
        assert st["condensed_over_lifted"][m]["median"]["median"] > 0
    assert st["slowest_over_fastest_median"]["median"] >= 1.0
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
    assert {t["figure"] for t in res["targets"]} >= {"default study, wall", "slowest / fastest method, median"}
    for heading in ("## Targets", "## Per-step controller time", "## cvxpy baselines",
                    "## Identification length T", "## Default study", "## Heating-season study",
                    "## ROS 2 lockstep loop",
                    "## Peak memory"):
        assert heading in md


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
            assert f["latency_ms_max_p95"]["median"] >= f["latency_ms_median_of_medians"]["median"] > 0
            assert f["peak_rss_mb_per_zone"]["median"] > f["peak_rss_mb_per_zone_no_recorder"]["median"] > 0
            assert f["messages_expected"]["median"] == len(wire.LOOP_TOPICS) * f["steps"]
            assert 0 <= f["recorder_written"]["median"] <= f["messages_expected"]["median"]
            assert f["held"]["median"] >= 0 and f["messages_lost"]["median"] >= 0
            assert f["cpu"]["total_cpus"]["median"] > 0 and f["cpu"]["recorder_cpus"]["median"] > 0
    assert "## Scaling" in md
