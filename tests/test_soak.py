# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The soak test, shortened to 2.5 closed-loop days; ``scripts/soak.sh`` runs the full 30 days.

Seeded faults: bad and delayed messages, duplicates, dropped commands, one controller SIGKILL +
restart, one recorder SIGTERM + restart into a new bag; the driver's own checks must all pass, and
the accounting they rest on is asserted here once more.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from rosutil import fresh_domain_id, ros_env


def test_short_soak_two_days_with_faults(tmp_path: Path) -> None:
    out = tmp_path / "soak"
    for _ in range(3):  # exit code 3: another run uses the domain; nothing started, try another
        proc = subprocess.run(
            [sys.executable, str(Path(__file__).with_name("soak.py")), "--days", "2.5",
             "--ident-steps",
             "221", "--seed", "1", "--bad-rate", "0.05", "--drop-rate", "0.006", "--out",
             str(out), "--quiet", "--timeout", "240"],
            env=ros_env(fresh_domain_id()), capture_output=True, text=True, timeout=300)
        if proc.returncode != 3:
            break
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "soak: all checks passed" in proc.stdout
    r = json.loads((out / "soak.json").read_text())
    assert r["ok"] and not r["problems"]
    assert r["steps_simulated"] == 221 + 360
    assert r["restarted_controller_last_phase"] == "control"
    # every kind of process fault happened, each process ended as intended
    procs = r["processes"]
    assert procs["controller_0"]["exit_code"] == -9 and procs["controller_1"]["exit_code"] == 0
    assert procs["recorder_0"]["exit_code"] == 0 and procs["recorder_1"]["exit_code"] == 0
    assert procs["plant"]["exit_code"] == 0
    f = r["faults"]
    assert f["injected_total"] >= 10 and f["dropped_commands"] >= 1
    kinds = set(f["injected"])
    assert kinds & {"nan", "inf", "too_hot", "too_cold", "off_grid"}
    assert kinds & {"short", "nan_entries", "uneven"}
    # the controllers counted exactly what was injected
    counted = f["counted_by_controllers"]
    for key in ("rejected_temperatures", "rejected_forecasts", "duplicates", "skipped_steps",
                "substituted_temperatures", "substituted_forecasts"):
        assert sum(c[key] for c in counted.values()) == f["expected_counts"][key], key
    # two complete bags, together every step but the documented gap
    assert len(r["bags"]) == 2
    for bag in r["bags"]:
        assert bag["metadata_equals_file"] and bag["metadata_equals_written"]
    gap = r["gaps"]["recorder_restart"]
    assert r["steps_recorded"] == r["steps_simulated"] - gap["count"]
    if gap["count"]:  # the steps published while no recorder was subscribed
        assert (gap["sigterm_at_step"] <= gap["first"] <= gap["last"]
                <= gap["new_recorder_at_step"] + 1)
    assert r["commands"]["all_finite_and_in_bounds"] and r["commands"]["recorded"] > 700
    assert r["plant"]["held"] == r["plant"]["steps_without_command"] >= f["dropped_commands"]
