# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Weather from a TMY3 or EPW file (deepc_ros/sim/weather.py): reading, resampling, bad files.

Expected values are derived by hand from the file's rows (the resampling rule of the module
docstring: temperature interpolated linearly between hour-ending stamps, GHI held over its hour),
and the sample file's January figures (Greensboro NC TMY3, shipped with pvlib) are checked
against the raw CSV read with the standard library's csv module, not with the code under test.
"""
from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pvlib  # a runtime dependency (requirements.txt): missing, the module fails
import pytest

from deepc_ros.config import ConfigError, PlantConfig, WeatherConfig
from deepc_ros.sim.building import BuildingPlant, disturbance_profile
from deepc_ros.sim.weather import file_disturbances, read_weather, start_step

TMY3 = Path(pvlib.__file__).parent / "data" / "723170TYA.CSV"
GHI_COL, TEMP_COL = 4, 31  # 0-based columns of "GHI (W/m^2)" and "Dry-bulb (C)" in a TMY3 file


def _rows() -> list[list[str]]:
    with open(TMY3, newline="") as fh:
        return list(csv.reader(fh))


def _write(path: Path, rows: list[list[str]]) -> Path:
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return path


def _synthetic(tmp_path: Path) -> Path:
    """The sample file with temperature = row index / 100 and GHI = 10 * (row index % 24)."""
    rows = _rows()
    for i, row in enumerate(rows[2:]):
        row[TEMP_COL] = f"{i / 100:.2f}"
        row[GHI_COL] = str(10 * (i % 24))
    return _write(tmp_path / "synthetic.csv", rows)


def test_resampling_rule_by_hand(tmp_path: Path) -> None:
    f = _synthetic(tmp_path)
    w = file_disturbances(f, "01-01", 12, WeatherConfig())
    # Step 0 = 1 January 00:00 = the stamp of the last row (31 December 24:00): T = 8759 / 100.
    assert w[0, 0] == pytest.approx(87.59, abs=1e-12)
    # Step 3 = 00:30, halfway between that stamp and row 0's (01:00, T = 0): (87.59 + 0) / 2.
    assert w[3, 0] == pytest.approx(43.795, abs=1e-12)
    # Step 6 = 01:00 = row 0's stamp: 0; step 9 = 01:30, halfway to row 1 (0.01): 0.005.
    assert w[6, 0] == pytest.approx(0.0, abs=1e-12)
    assert w[9, 0] == pytest.approx(0.005, abs=1e-12)
    # GHI of the hour ending 01:00 (row 0: 0) held over steps 0-5, row 1 (10 W/m2) over 6-11.
    assert list(w[:, 1]) == [0.0] * 6 + [10.0] * 6
    # Internal gains: the office schedule of the generated profiles (Monday 00:00 at step 0).
    assert np.array_equal(w[:, 2], disturbance_profile(12, WeatherConfig(), 0)[:, 2])
    assert np.all(file_disturbances(f, "01-01", 12, WeatherConfig(), with_gains=False)[:, 2] == 0.0)


def test_start_day_and_the_year_wraps(tmp_path: Path) -> None:
    f = _synthetic(tmp_path)
    assert start_step("01-02") == 144 and start_step("2026-02-01") == 31 * 144
    w = file_disturbances(f, "12-31", 2 * 144, WeatherConfig())
    # 31 December 01:00 is row 364 * 24 = 8736; 1 January 01:00 is row 0 again.
    assert w[6, 0] == pytest.approx(87.36, abs=1e-12)
    assert w[144 + 6, 0] == pytest.approx(0.0, abs=1e-12)
    assert w[144 + 12, 1] == 20.0  # 1 January 02:00-03:00 is row 2: 10 * 2


def test_the_sample_files_january_as_the_raw_csv_says() -> None:
    rows = _rows()[2:2 + 31 * 24]
    temp = [float(r[TEMP_COL]) for r in rows]
    ghi = [float(r[GHI_COL]) for r in rows]
    w = file_disturbances(TMY3, "01-01", 31 * 144, WeatherConfig())
    # Interpolation between stamps keeps the extremes at stamps: January's min and max.
    assert (w[:, 0].min(), w[:, 0].max()) == (min(temp), max(temp)) == (-12.8, 18.3)
    assert w[:, 1].max() == max(ghi) == 628.0
    # Holding each hourly mean keeps the solar energy: Wh/m2 over January.
    assert np.sum(w[:, 1]) / 6.0 == pytest.approx(sum(ghi), rel=1e-12)
    assert read_weather(TMY3).site == "GREENSBORO PIEDMONT TRIAD INT"


def test_epw_rows_are_hour_ending_too(tmp_path: Path) -> None:
    """An EPW file with the synthetic values gives the same 10-minute series as the TMY3."""
    head = ["LOCATION,Synthetic,NC,USA,TMY3,723170,36.10,-79.95,-5.0,273.0"] + [f"HEADER{i}"
                                                                                for i in range(7)]
    lines = []
    for i in range(8760):
        day = np.datetime64("2001-01-01") + np.timedelta64(i // 24, "D")
        _, m, d = str(day).split("-")
        fields = ["2001", str(int(m)), str(int(d)), str(i % 24 + 1), "60", "?", f"{i / 100:.2f}"]
        fields += ["0"] * 6 + [str(10 * (i % 24))] + ["0"] * 21
        lines.append(",".join(fields))
    epw = tmp_path / "synthetic.epw"
    epw.write_text("\n".join(head + lines) + "\n")
    got = file_disturbances(epw, "03-01", 300, WeatherConfig())
    want = file_disturbances(_synthetic(tmp_path), "03-01", 300, WeatherConfig())
    assert np.array_equal(got, want)


@pytest.mark.parametrize("edit, match", [
    (lambda rows: rows[1].__setitem__(GHI_COL, "Global (W/m^2)"), r"missing column\(s\) ghi"),
    (lambda rows: rows.pop(2 + 99), r"data row 100 \(line 102\) is 2 h after"),
    (lambda rows: rows[2 + 9].__setitem__(1, "09:00"), r"data row 10 \(line 12\) is 0 h after"),
    (lambda rows: rows[2 + 41].__setitem__(TEMP_COL,
                                           "nan"), r"data row 42 \(line 44\): temp_air = nan"),
    (lambda rows: rows[2 + 12].__setitem__(GHI_COL, "-5"), r"data row 13 \(line 15\): ghi = -5.0;"),
])
def test_a_bad_file_is_named_with_its_row(tmp_path: Path, edit, match: str) -> None:
    rows = _rows()
    edit(rows)
    f = _write(tmp_path / "bad.csv", rows)
    with pytest.raises(ConfigError, match=match) as err:
        read_weather(f)
    assert str(f) in str(err.value)


def test_bad_settings_fail_at_configuration(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="weather_file='/nonexistent.csv' does not exist"):
        PlantConfig(weather_file="/nonexistent.csv")
    for bad in ("1-15", "02-29", "13-01", "2026/11/01", "Nov 1"):
        with pytest.raises(ConfigError, match="weather_start"):
            PlantConfig(weather_start=bad)
    short = _write(tmp_path / "short.csv", _rows()[:2 + 48])
    with pytest.raises(ConfigError, match="48 hourly rows; expected one typical year of 8760"):
        read_weather(short)
    with pytest.raises(ConfigError, match="unknown format '.txt'"):
        read_weather(_write(tmp_path / "w.txt", _rows()))


def test_the_plant_runs_on_the_file_and_the_default_is_untouched() -> None:
    cfg = PlantConfig(weather_file=str(TMY3), weather_start="11-01")
    plant = BuildingPlant(cfg, 200)
    want = file_disturbances(TMY3, "11-01", 200 + 48 + 1, WeatherConfig())
    assert np.array_equal(plant.w, want)
    obs = plant.observe()
    assert np.array_equal(obs.forecast, want[:48, :2])  # the forecast comes from the same file
    default = BuildingPlant(replace(cfg, weather_file=""), 200)
    assert np.array_equal(default.w, disturbance_profile(249, WeatherConfig(), 0))
