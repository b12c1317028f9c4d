"""The Monte-Carlo study: statistics, verdict rules, and ``deepc-ros study --seeds`` end to end."""
from __future__ import annotations

import json
import math

import pytest

from deepc_ros.cli import build_parser, main
from deepc_ros.config import ConfigError, StudyConfig
from deepc_ros.studies.montecarlo import MonteCarloConfig, Results, interval, plan, verdicts

FINDINGS = ("ARX-MPC has the smallest tracking RMSE", "ARX-MPC has the smoothest input",
            "the DeePC variants perform similarly", "OP and IV DeePC are nearly identical",
            "OP and IV DeePC show a steady-state offset under internal gains, BL and ARX do not",
            "compute cost BL > OP > ARX ~ IV")


def test_interval_is_the_student_t_interval():
    c = interval([1.0, 2.0, 3.0])
    h = 4.302652729911275 * 1.0 / math.sqrt(3)  # t_{0.975, 2} * sd / sqrt(n)
    assert c["mean"] == pytest.approx(2.0) and c["lo"] == pytest.approx(2 - h) and c["hi"] == pytest.approx(2 + h)
    assert interval([5.0])["n"] == 1 and math.isnan(interval([5.0])["lo"])
    assert interval([float("nan"), 1.0, 3.0])["n"] == 2


def _runs(values: dict[str, list[float]], key: str = "rmse", sc: str = "with_gains") -> list[dict]:
    return [{"experiment": "main", "variant": sc, "label": m, "seed": s, "kpi": {key: v, "smoothness": 0.9}}
            for m, vs in values.items() for s, v in enumerate(vs)]


def test_paired_differences_use_matching_seeds():
    res = Results(_runs({"arx": [1.0, 2.0, 3.0], "iv": [1.1, 2.1, 3.1]}), 0.95)
    d = res.paired(("main", "with_gains", "iv"), ("main", "with_gains", "arx"), "rmse")
    assert d["mean"] == pytest.approx(0.1) and d["hi"] - d["lo"] < 1e-9  # paired: no seed-to-seed spread


@pytest.mark.parametrize("deepc, verdict", [
    ([0.21, 0.22, 0.215, 0.212], "reproduced"),  # every DeePC worse than ARX on every seed
    ([0.19, 0.18, 0.185, 0.188], "not reproduced"),  # DeePC better
    ([0.21, 0.19, 0.205, 0.195], "inconclusive"),
])
def test_arx_best_rmse_verdict(deepc, verdict):
    arx = [0.2, 0.2, 0.2, 0.2]
    res = Results(_runs({"arx": arx, "op": deepc, "bl": deepc, "iv": deepc}), 0.95)
    cfg = StudyConfig(scenarios=("with_gains",))
    f = [v for v in verdicts(res, cfg, MonteCarloConfig(seeds=4, offset_seeds=0, robust_seeds=0, lifted_seeds=0))
         if v["finding"] == "ARX-MPC has the smallest tracking RMSE"]
    assert f[0]["verdict"] == verdict


def test_montecarlo_config_validated():
    with pytest.raises(ConfigError, match="seeds=1: expected an integer >= 2"):
        MonteCarloConfig(seeds=1)
    with pytest.raises(ConfigError, match="offset_seeds=5: expected <= seeds=3"):
        MonteCarloConfig(seeds=3, offset_seeds=5)


def test_seeds_flag_defaults_to_20_and_plan_varies_noise_weather_excitation():
    assert build_parser().parse_args(["study", "--seeds"]).seeds == 20
    assert build_parser().parse_args(["study"]).seeds is None  # the single-seed study is unchanged
    specs = plan(StudyConfig(), MonteCarloConfig(seeds=3, offset_seeds=1, robust_seeds=1, lifted_seeds=1))
    main_arx = [s for s in specs if s.experiment == "main" and s.label == "arx" and s.variant == "with_gains"]
    assert [s.plant.seed for s in main_arx] == [0, 1, 2]
    assert [s.controller.excitation_seed for s in main_arx] == [1, 2, 3]
    rbl = [s for s in specs if s.label == "rbl"]
    assert len(rbl) == 1 and rbl[0].controller.robust_bl and rbl[0].forecast == (2.0, 100.0)
    assert {s.label for s in specs if s.experiment == "forecast"} == {"arx", "op", "bl", "iv"}
    assert {s.label for s in specs if s.experiment == "forecast_robust"} == {"arx", "op", "bl", "iv", "rbl"}
    assert len({s.seed for s in specs if s.experiment == "forecast"}) == 3  # every seed
    assert {s.method for s in specs if s.experiment == "lifted"} == {"op", "bl", "iv"}


def test_cli_montecarlo_writes_intervals_verdicts_and_figures(tmp_path):
    out = tmp_path / "mc"
    argv = ["study", "--seeds", "2", "--days", "3", "--offset-seeds", "1", "--robust-seeds", "1",
            "--robust-days", "0.1", "--lifted-seeds", "1", "--lifted-steps", "2", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    kpi = json.loads((out / "kpi.json").read_text())
    assert {f["finding"] for f in kpi["findings"]} == set(FINDINGS)
    assert all(f["verdict"] in ("reproduced", "not reproduced", "inconclusive") for f in kpi["findings"])
    main_t = kpi["summary"]["main"]["with_gains"]
    for m in ("arx", "op", "bl", "iv"):
        assert main_t[m]["rmse"]["n"] == 2 and main_t[m]["rmse"]["lo"] < main_t[m]["rmse"]["hi"]
    assert set(main_t["paired_vs_arx"]) == {"op", "bl", "iv"}
    assert "rbl" in kpi["robust"]["table"] and kpi["offset"]["sweep"]
    report = (out / "report.md").read_text()
    for f in FINDINGS:
        assert f in report
    assert "### Explanation" in report and "offset_free" in report
    for name in ("fig_mc_kpis", "fig_mc_paired", "fig_offset_sweep", "fig_offset_experiments",
                 "fig_robust", "fig_compute"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"({name}.png)" in report
    assert kpi["n_runs"] == len(kpi["runs"]) and all(r["kpi"]["fallbacks"] == 0 for r in kpi["runs"])


def test_cli_rejects_bad_montecarlo_values(capsys):
    assert main(["study", "--seeds", "1", "--out", "/nonexistent/x"]) == 2
    assert "expected an integer >= 2" in capsys.readouterr().err
    assert main(["study", "--seeds", "3", "--forecast-error", "2", "--out", "/nonexistent/x"]) == 2
    assert "expected AMB,SOL" in capsys.readouterr().err
