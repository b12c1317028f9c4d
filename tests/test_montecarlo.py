# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The Monte-Carlo study: statistics, verdict rules, and ``deepc-ros study --seeds`` end to end."""
from __future__ import annotations

import json
import math

import pytest

from deepc_ros.cli import build_parser, main
from deepc_ros.config import ConfigError
from deepc_ros.studies.montecarlo import MonteCarloConfig, Results, interval, plan, verdicts
from deepc_ros.studies.settings import StudyConfig

FINDINGS = ("ARX-MPC has the smallest tracking RMSE", "ARX-MPC has the smoothest input",
            "the DeePC variants perform similarly", "OP and IV DeePC are nearly identical",
            "OP and IV DeePC show a steady-state offset under internal gains, BL and ARX do not",
            "compute cost BL > OP > ARX ~ IV")


def test_interval_is_the_student_t_interval():
    c = interval([1.0, 2.0, 3.0])
    h = 4.302652729911275 * 1.0 / math.sqrt(3)  # t_{0.975, 2} * sd / sqrt(n)
    assert (c["mean"] == pytest.approx(2.0) and c["lo"] == pytest.approx(2 - h)
            and c["hi"] == pytest.approx(2 + h))
    assert interval([5.0])["n"] == 1 and math.isnan(interval([5.0])["lo"])
    assert interval([float("nan"), 1.0, 3.0])["n"] == 2


def _runs(values: dict[str, list[float]], key: str = "rmse", sc: str = "with_gains") -> list[dict]:
    return [{"experiment": "main", "variant": sc, "label": m, "seed": s,
             "kpi": {key: v, "smoothness": 0.9}}
            for m, vs in values.items() for s, v in enumerate(vs)]


def test_paired_differences_use_matching_seeds():
    res = Results(_runs({"arx": [1.0, 2.0, 3.0], "iv": [1.1, 2.1, 3.1]}), 0.95)
    d = res.paired(("main", "with_gains", "iv"), ("main", "with_gains", "arx"), "rmse")
    # paired: no seed-to-seed spread
    assert d["mean"] == pytest.approx(0.1) and d["hi"] - d["lo"] < 1e-9


@pytest.mark.parametrize("deepc, verdict", [
    ([0.21, 0.22, 0.215, 0.212], "reproduced"),  # every DeePC worse than ARX on every seed
    ([0.19, 0.18, 0.185, 0.188], "not reproduced"),  # DeePC better
    ([0.21, 0.19, 0.205, 0.195], "inconclusive"),
])
def test_arx_best_rmse_verdict(deepc, verdict):
    arx = [0.2, 0.2, 0.2, 0.2]
    res = Results(_runs({"arx": arx, "op": deepc, "bl": deepc, "iv": deepc}), 0.95)
    cfg = StudyConfig(scenarios=("with_gains",))
    f = [v
         for v in verdicts(res, cfg, MonteCarloConfig(seeds=4, offset_seeds=0, robust_seeds=0,
                                                      lifted_seeds=0))
         if v["finding"] == "ARX-MPC has the smallest tracking RMSE"]
    assert f[0]["verdict"] == verdict


MC4 = MonteCarloConfig(seeds=4, offset_seeds=0, robust_seeds=0, lifted_seeds=0)
# Defaults the rules below are written against (the synthetic values are chosen around them).
assert (MC4.similar_rel, MC4.op_iv_rel, MC4.offset_threshold, MC4.ratio_equiv) == (0.10, 0.01, 0.05,
                                                                                   2.0)


def _seed_runs(table: dict, experiment: str = "main") -> list[dict]:
    """Runs from {(scenario, method): {kpi key: [value per seed]}} (4 seeds)."""
    runs = []
    for (sc, m), kpis in table.items():
        for s in range(4):
            runs.append({"experiment": experiment, "variant": sc, "label": m, "seed": s,
                         "kpi": {k: v[s] for k, v in kpis.items()}})
    return runs


def _finding(runs: list[dict], name: str, scenarios=("with_gains",)) -> list[dict]:
    found = [v for v in verdicts(Results(runs, 0.95), StudyConfig(scenarios=scenarios), MC4)
             if v["finding"] == name]
    assert found, name
    return found


def _const(v: float) -> list[float]:
    return [v] * 4


def _alt(mean: float, half: float) -> list[float]:
    """Per-seed values alternating mean +- half.

    A paired interval that straddles the mean widely (t_{0.975,3} = 3.18: half-width 3.18 * half * 2
    / sqrt(3) / 2 = 1.84 half).
    """
    return [mean + half, mean - half, mean + half, mean - half]


@pytest.mark.parametrize("deepc, verdict", [
    (_const(0.90), "reproduced"),       # ARX 0.95 smoother than every variant on every seed
    (_const(0.97), "not reproduced"),   # every variant smoother than ARX
    (_alt(0.95, 0.01), "inconclusive"),  # smoothness_ARX - smoothness_m straddles 0
])
def test_arx_smoothest_input_verdict(deepc, verdict):
    table = {("with_gains", "arx"): {"rmse": _const(0.2), "smoothness": _const(0.95)}}
    for m in ("op", "bl", "iv"):
        table[("with_gains", m)] = {"rmse": _const(0.21), "smoothness": deepc}
    f = _finding(_seed_runs(table), "ARX-MPC has the smoothest input")
    assert f[0]["verdict"] == verdict


@pytest.mark.parametrize("bl, verdict", [
    # paired differences constant: BL - OP = 0.001 K, IV - OP = 0.0005 K, all inside
    # +-10 % of the mean RMSE (0.2005 -> +-0.02 K)
    (_const(0.201), "reproduced"),
    # OP - BL = -0.1 K, beyond -10 % of the mean (0.2333 -> 0.0233 K)
    (_const(0.300), "not reproduced"),
    # OP - BL = -0.02 +- 0.01 per seed: interval [-0.038, -0.002], margin 0.1 * 0.2067 =
    # 0.0207 K: neither inside nor wholly beyond
    ([0.21, 0.23, 0.21, 0.23], "inconclusive"),
])
def test_deepc_variants_similar_verdict(bl, verdict):
    table = {("with_gains", "arx"): {"rmse": _const(0.19), "smoothness": _const(0.9)},
             ("with_gains", "op"): {"rmse": _const(0.2), "smoothness": _const(0.9)},
             ("with_gains", "bl"): {"rmse": bl, "smoothness": _const(0.9)},
             ("with_gains", "iv"): {"rmse": _const(0.2005), "smoothness": _const(0.9)}}
    f = _finding(_seed_runs(table), "the DeePC variants perform similarly")
    assert f[0]["verdict"] == verdict


@pytest.mark.parametrize("op, verdict", [
    (_const(0.2005), "reproduced"),       # OP - IV = 0.0005 K inside +-1 % of 0.2 (0.002 K)
    (_const(0.2100), "not reproduced"),   # OP - IV = 0.01 K beyond 0.002 K
    (_alt(0.2, 0.003), "inconclusive"),   # OP - IV = 0 +- 0.0055 K: reaches beyond 0.002 K
])
def test_op_iv_nearly_identical_verdict(op, verdict):
    table = {("with_gains", "arx"): {"rmse": _const(0.19), "smoothness": _const(0.9)},
             ("with_gains", "op"): {"rmse": op, "smoothness": _const(0.9)},
             ("with_gains", "bl"): {"rmse": _const(0.2), "smoothness": _const(0.9)},
             ("with_gains", "iv"): {"rmse": _const(0.2), "smoothness": _const(0.9)}}
    f = _finding(_seed_runs(table), "OP and IV DeePC are nearly identical")
    assert f[0]["verdict"] == verdict


@pytest.mark.parametrize("op_shift, bl_shift, verdict", [
    (_const(0.2), _const(0.0), "reproduced"),       # OP, IV shifted 0.2 K > 0.05; BL, ARX 0
    (_const(0.2), _const(0.2), "not reproduced"),   # BL shifted too: "BL does not" refuted
    ([0.06, 0.0, 0.06, 0.0], _const(0.0), "inconclusive"),  # OP's shift 0.03 +- 0.055 K
])
def test_offset_under_gains_verdict(op_shift, bl_shift, verdict):
    shift = {"arx": _const(0.0), "op": op_shift, "bl": bl_shift, "iv": _const(0.2)}
    table = {}
    for m in ("arx", "op", "bl", "iv"):
        base = {"rmse": _const(0.2), "smoothness": _const(0.9)}
        table[("without_gains", m)] = {**base, "offset_office": _const(0.01),
                                       "offset_off_hours": _const(-0.01)}
        # the shift in office hours only; off hours unchanged
        table[("with_gains", m)] = {**base,
                                    "offset_office": [0.01 + v for v in shift[m]],
                                    "offset_off_hours": _const(-0.01)}
    f = _finding(_seed_runs(table), "OP and IV DeePC show a steady-state offset under internal "
                 "gains, BL and ARX do not", scenarios=("with_gains", "without_gains"))
    assert f[0]["verdict"] == verdict


@pytest.mark.parametrize("bl, verdict", [
    # BL/OP = 2, OP/ARX = 4, OP/IV = 4/1.2 = 3.3 (all > 1), IV/ARX = 1.2 in [1/2, 2]
    (_const(8.0), "reproduced"),
    # BL/OP = 1: inside [1/2, 2], equal cost, so "BL > OP" is refuted
    (_const(4.0), "not reproduced"),
    # BL/OP = 4 or 1/1.5 by seed: log-ratio interval ~[0.31, 8.5], neither > 1 nor refuted
    ([16.0, 4.0 / 1.5, 16.0, 4.0 / 1.5], "inconclusive"),
])
def test_compute_cost_verdict(bl, verdict):
    solve = {"arx": _const(1.0), "op": _const(4.0), "bl": bl, "iv": _const(1.2)}
    table = {("with_gains", m): {"rmse": _const(0.2), "smoothness": _const(0.9),
                                 "solve_ms_median": solve[m]} for m in solve}
    f = _finding(_seed_runs(table), "compute cost BL > OP > ARX ~ IV")
    # without lifted runs only the condensed reading can be judged
    assert [(v["scenario"], v["verdict"]) for v in f] == \
        [("condensed (all four as deepc_ros runs them)", verdict)]


def test_compute_cost_verdict_reads_the_lifted_runs():
    """The paper's forms take OP and BL from the lifted runs.

    Slow lifted OP/BL with a fast condensed BL still reproduce the paper there, while the condensed
    reading refutes it.
    """
    solve = {"arx": _const(1.0), "op": _const(4.0), "bl": _const(4.0), "iv": _const(1.2)}
    runs = _seed_runs({("with_gains", m): {"rmse": _const(0.2), "smoothness": _const(0.9),
                                           "solve_ms_median": solve[m]} for m in solve})
    # lifted: BL/OP = 80/40 = 2, OP/ARX = 40, OP/IV (eq. iv2b) = 40/1.2; IV lifted 1.1
    runs += _seed_runs({("with_gains", m): {"solve_ms_median": _const(v)}
                        for m, v in (("op", 40.0), ("bl", 80.0), ("iv", 1.1))}, "lifted")
    f = {v["scenario"]: v["verdict"] for v in _finding(runs, "compute cost BL > OP > ARX ~ IV")}
    assert f == {"paper's forms (OP, BL lifted; IV eq. iv2b; ARX)": "reproduced",
                 "condensed (all four as deepc_ros runs them)": "not reproduced",
                 "lifted (IV as eq. ivorig)": "reproduced"}


def test_montecarlo_config_validated():
    with pytest.raises(ConfigError, match="seeds=1: expected an integer >= 2"):
        MonteCarloConfig(seeds=1)
    with pytest.raises(ConfigError, match="offset_seeds=5: expected <= seeds=3"):
        MonteCarloConfig(seeds=3, offset_seeds=5)


def test_seeds_flag_defaults_to_20_and_plan_varies_noise_weather_excitation():
    assert build_parser().parse_args(["study", "--seeds"]).seeds == 20
    assert build_parser().parse_args(["study"]).seeds is None  # the single-seed study is unchanged
    specs = plan(StudyConfig(), MonteCarloConfig(seeds=3, offset_seeds=1, robust_seeds=1,
                                                 lifted_seeds=1))
    main_arx = [s for s in specs if s.experiment == "main" and s.label == "arx"
                and s.variant == "with_gains"]
    assert [s.plant.seed for s in main_arx] == [0, 1, 2]
    assert [s.controller.excitation_seed for s in main_arx] == [1, 2, 3]
    rbl = [s for s in specs if s.label == "rbl"]
    assert len(rbl) == 1 and rbl[0].controller.robust_bl and rbl[0].forecast == (2.0, 100.0)
    assert {s.label for s in specs if s.experiment == "forecast"} == {"arx", "op", "bl", "iv"}
    assert {s.label for s in specs if s.experiment == "forecast_robust"} == {"arx", "op", "bl",
                                                                             "iv", "rbl"}
    assert len({s.seed for s in specs if s.experiment == "forecast"}) == 3  # every seed
    assert {s.method for s in specs if s.experiment == "lifted"} == {"op", "bl", "iv"}


def test_cli_montecarlo_writes_intervals_verdicts_and_figures(tmp_path):
    out = tmp_path / "mc"
    argv = ["study", "--seeds", "2", "--days", "3", "--offset-seeds", "1", "--robust-seeds", "1",
            "--robust-days", "0.1", "--lifted-seeds", "1", "--lifted-steps", "2", "--out", str(out),
            "--quiet"]
    assert main(argv) == 0
    kpi = json.loads((out / "kpi.json").read_text())
    assert {f["finding"] for f in kpi["findings"]} == set(FINDINGS)
    # The written verdicts of two findings, worked out here from the written runs by hand
    # (paired differences by seed, the Student-t interval with scipy's quantile), not by the
    # study's functions; the rules themselves are tested one by one on hand-made runs above.
    _check_rmse_verdicts_by_hand(kpi)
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
    assert kpi["n_runs"] == len(kpi["runs"]) and all(r["kpi"]["fallbacks"] == 0
                                                     for r in kpi["runs"])


def _paired_by_hand(runs: list, scenario: str, a: str, b: str, key: str) -> tuple[float, float]:
    """The 95 % interval of KPI_a - KPI_b over the seeds both have (main experiment)."""
    from scipy import stats

    def by_seed(label: str) -> dict:
        return {r["seed"]: r["kpi"][key] for r in runs
                if r["experiment"] == "main" and r["variant"] == scenario and r["label"] == label}

    ka, kb = by_seed(a), by_seed(b)
    d = [ka[s] - kb[s] for s in sorted(set(ka) & set(kb))]
    n = len(d)
    mean = sum(d) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1))
    h = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return mean - h, mean + h


def _check_rmse_verdicts_by_hand(kpi: dict) -> None:
    """ARX-best-RMSE and OP-IV-identical verdicts of a written study, recomputed by hand."""
    runs = kpi["runs"]
    found = {(f["finding"], f["scenario"]): f["verdict"] for f in kpi["findings"]}
    scenarios = sorted({r["variant"] for r in runs if r["experiment"] == "main"})
    assert scenarios, runs[:1]
    for sc in scenarios:
        # ARX best: RMSE_m - RMSE_ARX > 0 for every DeePC variant (interval above 0)
        ci = {m: _paired_by_hand(runs, sc, m, "arx", "rmse") for m in ("op", "bl", "iv")}
        want = ("reproduced" if all(lo > 0 for lo, _ in ci.values())
                else "not reproduced" if any(hi < 0 for _, hi in ci.values())
                else "inconclusive")
        assert found[("ARX-MPC has the smallest tracking RMSE", sc)] == want, (sc, ci)
        # OP and IV: the interval of RMSE_OP - RMSE_IV within +-op_iv_rel of IV's mean RMSE
        iv = [r["kpi"]["rmse"] for r in runs
              if r["experiment"] == "main" and r["variant"] == sc and r["label"] == "iv"]
        margin = MonteCarloConfig().op_iv_rel * sum(iv) / len(iv)
        lo, hi = _paired_by_hand(runs, sc, "op", "iv", "rmse")
        want = ("reproduced" if -margin < lo and hi < margin
                else "not reproduced" if lo > margin or hi < -margin else "inconclusive")
        assert found[("OP and IV DeePC are nearly identical", sc)] == want, (sc, lo, hi, margin)


def test_cli_rejects_bad_montecarlo_values(capsys):
    assert main(["study", "--seeds", "1", "--out", "/nonexistent/x"]) == 2
    assert "expected an integer >= 2" in capsys.readouterr().err
    assert main(["study", "--seeds", "3", "--forecast-error", "2", "--out", "/nonexistent/x"]) == 2
    assert "expected AMB,SOL" in capsys.readouterr().err
