# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The offline study end to end (tables, figures, report) and its command line."""
from __future__ import annotations

import json

import pytest

from deepc_ros.cli import main

KEYS = {"rmse", "rmse_measured", "smoothness", "solve_ms_median", "solve_ms_p95", "fallbacks"}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    assert main(["study", "--days", "7", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "kpi.json").read_text())


def test_study_writes_every_entry_and_figure(study):
    out, kpi = study
    assert set(kpi["scenarios"]) == {"with_gains", "without_gains"}
    for sc in kpi["scenarios"].values():
        assert set(sc) == {"arx", "op", "bl", "iv"}
        for k in sc.values():
            assert KEYS <= set(k)
            assert k["fallbacks"] == 0
            assert 0.0 <= k["u_min"] and k["u_max"] <= 600.0
            assert 0 < k["rmse"] < 1.0 and 0 < k["smoothness"] < 1.0
    for name in ("fig1_identification", "fig2_tracking_with_gains", "fig3_inputs_with_gains",
                 "fig4_tracking_without_gains", "fig5_inputs_without_gains"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert kpi["config"]["controller"]["tini"] == 6 and kpi["config"]["days"] == 7.0


def test_op_and_iv_agree_within_one_percent(study):
    _, kpi = study
    for sc in kpi["scenarios"].values():
        assert abs(sc["op"]["rmse"] - sc["iv"]["rmse"]) <= 0.01 * sc["iv"]["rmse"]


def test_report_states_each_finding(study):
    out, kpi = study
    report = (out / "report.md").read_text()
    for finding in ("ARX-MPC has the smallest tracking RMSE", "ARX-MPC has the smoothest input",
                    "the DeePC variants perform similarly",
                    "OP and IV DeePC show a steady-state offset under internal gains"):
        assert finding in report
    assert all(isinstance(f["reproduced"], bool) for f in kpi["findings"])
    assert "0.2441" in report and "![" in report  # paper values beside ours, figures embedded


def test_cli_rejects_bad_values(capsys):
    assert main(["study", "--days", "0", "--out", "/nonexistent/x"]) == 2
    assert "days=0.0: expected > 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["study", "--methods", "arx,pid"])
    assert ("'arx,pid': expected a comma-separated list of arx, op, bl, iv"
            in capsys.readouterr().err)
    assert main(["study", "--ident-steps", "100", "--out", "/nonexistent/x"]) == 2
    assert "expected >= 221" in capsys.readouterr().err
