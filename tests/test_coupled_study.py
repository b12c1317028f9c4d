# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The coupled-zones study (deepc_ros/studies/coupled.py): its statistics, its command, its errors.

* the gap closure is the ratio of the seed means of the paired differences, and n/a where the
  centralized controller is not measurably better; the expected-shape checks decide by the
  intervals;
* ``deepc-ros study --coupled`` (a tiny run) writes kpi.json, the figure and a report that names
  the command that made it;
* a bad zone count or coupling is refused by name before any run.
"""
from __future__ import annotations

import json

import pytest

from deepc_ros.cli import main
from deepc_ros.config import ConfigError
from deepc_ros.studies.coupled import VARIANTS, CoupledStudyConfig, summarise


def _records(cfg: CoupledStudyConfig, J: dict[str, list[float]]) -> list[dict]:
    out = []
    for n in cfg.zones:
        for k in cfg.kappas:
            for v in (*VARIANTS, "oracle"):
                for s, j in enumerate(J[v]):
                    kpi = dict.fromkeys(("tdis_kh", "energy_kwh", "rmse", "rounds", "messages",
                                         "bytes", "solve_ms_zone", "fallbacks",
                                         "hankel_rows_max", "hankel_rows_total"), 1.0)
                    kpi.update(J=j, rmse_zones=[1.0] * n, tdis_kh_zones=[1.0] * n,
                               energy_kwh_zones=[1.0] * n)
                    out.append({"zones": n, "kappa": k, "seed": s,
                                "method": "oracle" if v == "oracle" else "arx",
                                "variant": v, "kpi": kpi})
    return out


def test_gap_closure_is_the_ratio_of_paired_mean_differences():
    cfg = CoupledStudyConfig(zones=(2,), kappas=(1.0,), seeds=3, methods=("arx",))
    base = [1.0, 2.0, 3.0]  # seeds differ a lot; the differences are what is paired
    J = {"decentralized": [b + 0.10 for b in base], "distributed": [b + 0.05 for b in base],
         "jacobi": [b + 0.04 for b in base], "cooperative": [b + 0.02 for b in base],
         "cooperative_jacobi": [b + 0.02 for b in base], "centralized": base,
         "oracle": [b - 0.01 for b in base]}
    res = summarise(_records(cfg, J), cfg)
    gc = {p["variant"]: p["gc"] for p in res["pairs"]}
    assert gc["distributed"] == pytest.approx(0.5) and gc["jacobi"] == pytest.approx(0.6)
    assert gc["cooperative"] == pytest.approx(0.8) and gc["centralized"] == pytest.approx(1.0)
    checks = {c["statement"].split(":")[0]: c["holds"] for c in res["checks"]}
    assert checks["at kappa >= 0.3 decentralized is measurably worse than centralized (J_dec - "
                  "J_cen > 0, 95 % interval)"]
    assert not checks["distributed"] and not checks["jacobi"]
    assert checks["cooperative"] and checks["cooperative_jacobi"]


def test_no_gap_closure_where_centralized_is_not_measurably_better():
    cfg = CoupledStudyConfig(zones=(2,), kappas=(0.0,), seeds=3, methods=("arx",))
    J = {v: [1.0, 2.0, 3.0] for v in (*VARIANTS, "oracle")}
    J["centralized"] = [1.01, 1.98, 3.0]  # differences of both signs: the interval holds 0
    res = summarise(_records(cfg, J), cfg)
    assert all(p["gc"] != p["gc"] for p in res["pairs"])  # NaN: n/a
    assert res["checks"][0]["statement"].startswith("at kappa = 0")
    assert res["checks"][0]["holds"]


def test_study_command_writes_its_report(tmp_path):
    out = tmp_path / "coupled"
    code = main(["study", "--coupled", "--coupled-zones", "2", "--coupled-kappas", "0,1",
                 "--coupled-seeds", "2", "--coupled-days", "0.15", "--methods", "arx",
                 "--ident-steps", "400", "--coupled-rounds", "3", "--coupled-workers", "1",
                 "--quiet", "--out", str(out)])
    assert code == 0
    kpi = json.loads((out / "kpi.json").read_text())
    assert {r["variant"] for r in kpi["records"]} == {*VARIANTS, "oracle"}
    assert len(kpi["records"]) == 2 * 2 * (len(VARIANTS) + 1)
    report = (out / "report.md").read_text()
    assert kpi["command"] in report and "--coupled-zones 2 --coupled-kappas 0,1" in report
    assert (out / "fig_coupled_J.png").stat().st_size > 0


@pytest.mark.parametrize("argv,match", [
    (["--coupled-zones", "1"], "zones=1 for a chain: expected 2..16"),
    (["--coupled-kappas", "0,-1"], "kappa=-1.0: expected a finite coupling >= 0"),
    (["--coupled-kappas", "0,x"], "--coupled-kappas '0,x': expected comma-separated numbers"),
    (["--coupled-seeds", "1"], "seeds=1: expected a whole number >= 2"),
])
def test_bad_study_options_are_refused_by_name(tmp_path, capsys, argv, match):
    code = main(["study", "--coupled", *argv, "--out", str(tmp_path / "o")])
    assert code == 2
    assert match in capsys.readouterr().err
    with pytest.raises(ConfigError):
        CoupledStudyConfig(zones=(2,), kappas=(float("nan"),))
