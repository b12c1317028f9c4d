# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The lambda sweep (deepc-ros study --lambda-sweep) on a short run: analysis, report, options."""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from deepc_ros.cli import main as cli_main
from deepc_ros.config import ConfigError
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.statistics import Results
from deepc_ros.studies.tuning import CV, TuningConfig, plan, run_tuning

LAMS = (1e-2, 1.0, 100.0)


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    out = tmp_path_factory.mktemp("tuning")
    cfg = replace(StudyConfig(), days=0.4)
    tc = TuningConfig(lambdas=LAMS, seeds=2, workers=1, baselines=("arx", "op", "iv"))
    return run_tuning(cfg, tc, out, progress=False), out, cfg, tc


def test_plan_runs_every_lambda_both_cv_rules_and_the_baselines_per_seed():
    tc = TuningConfig(lambdas=LAMS, seeds=3)
    specs = plan(StudyConfig(), tc)
    assert len(specs) == 3 * (len(LAMS) + len(CV) + len(tc.baselines))
    reg = [s for s in specs if s.label == "reg" and s.variant.startswith("lam=")]
    assert sorted({s.controller.reg_lam for s in reg}) == list(LAMS)
    assert all(not s.controller.reg_lam_cv for s in reg)
    cv = [s for s in specs if s.variant in CV]
    assert {(s.variant, s.controller.reg_cv_rule) for s in cv} == set(CV.items())
    assert all(s.controller.reg_lam_cv for s in cv)
    # paired by seed: every run of a seed has the same plant and excitation
    for seed in {s.seed for s in specs}:
        of = [s for s in specs if s.seed == seed]
        assert len({(s.plant, s.controller.excitation_seed) for s in of}) == 1


def test_best_lambda_spread_and_verdicts_follow_from_the_runs(short):
    result, out, cfg, tc = short
    a = result["analysis"]
    res = Results(result["runs"], tc.confidence)
    means = {lam: np.mean(list(res.values("tuning", f"lam={lam:g}", "reg", "rmse").values()))
             for lam in LAMS}
    assert a["best"]["lambda"] == min(means, key=means.get)
    assert a["worst"]["lambda"] == max(means, key=means.get)
    assert math.isclose(a["spread"]["rmse_K"], max(means.values()) - min(means.values()))
    best_hi = a["best"]["rmse"]["hi"]
    for m, b in a["baselines"].items():
        assert b["within"] == (b["rmse"]["mean"] <= best_hi)
    assert a["claim"]["methods"] == ["op", "iv"]
    assert a["claim"]["holds"] == all(a["baselines"][m]["within"] for m in ("op", "iv"))
    for rule, c in a["cv"].items():  # the lambdas the cross-validated runs used, per seed
        assert set(c["lambdas"]) == {"0", "1"} and all(v > 0 for v in c["lambdas"].values())
    if a["best"]["lambda"] == 1.0:  # both neighbours are 100x off: the worse is reported
        o = a["off"]["100"]
        assert set(o["sides"]) == {"0.01", "100"}
        assert o["worse"] == max(o["sides"], key=lambda k: o["sides"][k]["minus_best"]["mean"])


def test_report_figure_and_json_are_written_with_the_command(short):
    result, out, cfg, tc = short
    md = (out / "report.md").read_text()
    assert "deepc-ros study --lambda-sweep --seeds 2" in md and "--lambdas 0.01,1,100" in md
    assert "## Does the paper's claim hold?" in md
    assert (out / "fig_lambda_sweep.png").stat().st_size > 10_000
    data = json.loads((out / "kpi.json").read_text())
    assert data["analysis"]["best"]["lambda"] == result["analysis"]["best"]["lambda"]


@pytest.mark.parametrize("kw,match", [
    ({"lambdas": (1.0, -1.0)}, r"lambda=-1\.0: expected \(0, inf\)"),
    ({"lambdas": (1.0, math.inf)}, r"lambda=inf: expected \(0, inf\)"),
    ({"lambdas": (10.0, 1.0)}, "increasing"),
    ({"seeds": 1}, "seeds=1: expected an integer >= 2"),
    ({"baselines": ("op", "reg")}, "'reg' is the swept method"),
    ({"baselines": ("nosuch",)}, "unknown method 'nosuch'"),
])
def test_bad_sweep_settings_are_refused(kw, match):
    with pytest.raises(ConfigError, match=match):
        TuningConfig(**kw)


def test_cli_refuses_a_bad_lambda_list(tmp_path, capsys):
    assert cli_main(["study", "--lambda-sweep", "--lambdas", "1,x", "--out", str(tmp_path)]) == 2
    assert "--lambdas '1,x': expected comma-separated numbers" in capsys.readouterr().err
    assert cli_main(["study", "--lambda-sweep", "--lambdas", "1,0", "--out", str(tmp_path)]) == 2
    assert "lambda=0.0: expected (0, inf)" in capsys.readouterr().err
