# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The heating-season study on a short window of pvlib's TMY3 file, against numbers by hand.

``deepc-ros study --season`` with a two-day identification and one or two closed-loop days
(ARX, one seed, one scenario), the plant and the controller watched while the study runs them:

* the ambient temperature the plant takes at a 10-minute stamp is the linear interpolation of
  the file's two hourly dry-bulb readings around it, and the solar radiation is the GHI of the
  hour the step lies in, both read here from the file's rows by their date and time (csv
  module, not pvlib);
* the month's heating energy the study reports is the sum of the inputs the plant applied over
  that month's evaluated steps times 600 s;
* ``--reidentify-days 1`` rebuilds the model once a day from the most recent ``ident_steps``
  closed-loop samples, the ones the plant saw.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pytest

from deepc_ros.cli import main
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.studies import season
from deepc_ros.studies.season import default_weather_file

IDENT = 288  # two days of identification: from 30 October 00:00 to 1 November 00:00
LEAD = 288  # the steps before 1 November 00:00 (whole days of identification)
STEP_KWH = 600.0 / 3.6e6  # kWh per W held over one step
REL = 1e-12


def _file_rows(path: str) -> Dict[Tuple[str, str], Tuple[float, float]]:
    """(MM/DD, HH:MM) -> (dry-bulb degC, GHI W/m2) from a TMY3 file's rows (hour ending)."""
    with open(path, newline="") as fh:
        next(fh)  # the station line
        rows = {}
        for row in csv.DictReader(fh):
            rows[(row["Date (MM/DD/YYYY)"][:5], row["Time (HH:MM)"])] = (
                float(row["Dry-bulb (C)"]), float(row["GHI (W/m^2)"]))
    return rows


class _Watch:
    """The plants and controllers the study builds, with what the plants were given."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.plants: List = []
        self.inputs: List[List[float]] = []
        self.rebuilt: List[Tuple[int, object]] = []  # (plant step, IdentificationData)
        watch = self
        base = season.BuildingPlant

        class WatchedPlant(base):

            def __init__(self, *args, **kwargs) -> None:
                super().__init__(*args, **kwargs)
                watch.plants.append(self)
                watch.inputs.append([])

            def step(self, u: float) -> None:
                watch.inputs[watch.plants.index(self)].append(float(u))
                super().step(u)

        build = ClosedLoopController.build_model

        def build_model(ctrl, data):
            watch.rebuilt.append((watch.plants[-1].k, data))
            return build(ctrl, data)

        monkeypatch.setattr(season, "BuildingPlant", WatchedPlant)
        monkeypatch.setattr(ClosedLoopController, "build_model", build_model)


def _study(tmp_path: Path, days: int, *extra: str) -> dict:
    out = tmp_path / "season"
    argv = ["study", "--season", "--season-days", str(days), "--season-seeds", "1",
            "--season-workers", "1", "--methods", "arx", "--scenarios", "with_gains",
            "--ident-steps", str(IDENT), "--weather", default_weather_file(), "--out", str(out),
            "--quiet", *extra]
    assert main(argv) == 0
    return json.loads((out / "kpi.json").read_text())


def test_season_weather_and_energy_by_hand(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    watch = _Watch(monkeypatch)
    result = _study(tmp_path, 1)
    (run,) = result["runs"]
    assert (run["method"], run["scenario"], run["reidentified"]) == ("arx", "with_gains", 0)
    (plant,) = watch.plants
    u = np.array(watch.inputs[0])
    assert u.size == LEAD + 144  # the identification days, then 1 November

    rows = _file_rows(default_weather_file())
    # 1 November 13:20 (step LEAD + 13 * 6 + 2): between the readings of 13:00 and 14:00, a third
    # of the way; its GHI is the mean of the hour ending 14:00
    t13, _ = rows[("11/01", "13:00")]
    t14, ghi14 = rows[("11/01", "14:00")]
    k = LEAD + 13 * 6 + 2
    assert plant.w[k, 0] == pytest.approx(t13 + (t14 - t13) / 3.0, rel=REL, abs=1e-12)
    assert plant.w[k, 1] == ghi14
    # the first step of the window, 30 October 00:00: the reading of the hour ending there,
    # which the file labels 29 October 24:00; 00:10 is a sixth of the way to 01:00
    t0, _ = rows[("10/29", "24:00")]
    t1, ghi1 = rows[("10/30", "01:00")]
    assert plant.w[0, 0] == t0
    assert plant.w[1, 0] == pytest.approx(t0 + (t1 - t0) / 6.0, rel=REL, abs=1e-12)
    assert plant.w[1, 1] == ghi1

    # November's energy: the inputs the plant applied over the evaluated steps (the first
    # settle_hours = 3 h = 18 steps of the closed loop left out) times 600 s
    nov = run["months"]["Nov"]
    applied = u[LEAD + 18:LEAD + 144]
    assert nov["evaluated_steps"] == applied.size == 126
    assert nov["energy_kwh"] == pytest.approx(applied.sum() * STEP_KWH, rel=REL)
    assert nov["peak_w"] == applied.max()
    assert run["kpi"]["energy_kwh"] == pytest.approx(applied.sum() * STEP_KWH, rel=REL)
    # the identification: the plant was given the excitation and the model built from it once
    assert len(watch.rebuilt) == 1 and watch.rebuilt[0][0] == IDENT
    np.testing.assert_array_equal(watch.rebuilt[0][1].u, u[:IDENT])
    # and the report says where the weather came from
    report = (tmp_path / "season" / "report.md").read_text()
    assert "GREENSBORO" in report.upper()


def test_season_reidentifies_once_a_day_from_the_latest_samples(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    watch = _Watch(monkeypatch)
    result = _study(tmp_path, 2, "--reidentify-days", "1")
    (run,) = result["runs"]
    assert result["reidentify_days"] == 1
    # two closed-loop days, rebuilt every day: once, at the start of day 2 (step LEAD + 144);
    # day 1's start is the end of the identification, not a rebuild
    assert run["reidentified"] + run["reidentify_failed"] == 1
    u = np.array(watch.inputs[0])
    (plant,) = watch.plants
    rebuilds = watch.rebuilt[1:]
    assert [k for k, _ in rebuilds] == [LEAD + 144]
    k, data = rebuilds[0]
    # the most recent IDENT samples before step k: the inputs the plant was given, the weather
    # it took, and the measurements up to step k's
    np.testing.assert_array_equal(data.u, u[k - IDENT:k])
    np.testing.assert_array_equal(data.w, plant.w[k - IDENT:k, :2])
    assert data.y.size == IDENT + 1
    assert run["reidentified"] == 1, "closed-loop data of ARX did not identify"


def test_season_with_the_oracle(tmp_path: Path) -> None:
    result = _study(tmp_path, 2, "--oracle")
    assert sorted(r["method"] for r in result["runs"]) == ["arx", "oracle"]
    by = result["summary"]["with_gains"]
    assert set(by) == {"arx", "oracle"}
    # the oracle minimises the same tracking cost as the methods, not the season's discomfort,
    # so it is no bound on a season's KPIs run by run (the noise-free bound is test_oracle's);
    # here: it ran after the same experiment, within the bounds, without a fallback
    arx, oracle = (next(r for r in result["runs"] if r["method"] == m) for m in ("arx", "oracle"))
    assert oracle["kpi"]["fallbacks"] == 0 and oracle["reidentified"] == 0
    assert 0.0 <= oracle["kpi"]["peak_w"] <= 600.0
    assert oracle["kpi"]["evaluated_steps"] == arx["kpi"]["evaluated_steps"]
    assert all("oracle" not in str(f["values"]) for f in result["findings"])
    report = (tmp_path / "season" / "report.md").read_text()
    assert "the oracle" in report and "--oracle" in result["command"]
