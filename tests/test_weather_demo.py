# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The demo on measured weather: ``scripts/run_demo.sh --weather FILE --start DATE --days 1``.

The plant node reads pvlib's Greensboro TMY3 file, publishes its provenance once on the latched
``weather_source`` topic, the recorder records it, and ``deepc-ros kpi`` / ``deepc-ros evaluate``
name it from the bag alone. The recorded loop is the in-process one on the same PlantConfig.
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pvlib  # noqa: F401 - a runtime dependency (requirements.txt): missing, the module fails
from lockstep import ROOT
from rosutil import fresh_domain_id, ros_env

from deepc_ros.config import STEPS_PER_DAY, PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.loop import run_closed_loop
from deepc_ros.sim.weather import file_sha256
from deepc_ros.studies.season import default_weather_file

IDENT = 221  # a short identification: the test is about the weather, not the model
START = "11-01"


def test_run_demo_on_a_weather_file_records_and_reports_it(tmp_path: Path) -> None:
    weather = default_weather_file()
    out = tmp_path / "demo"
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_demo.sh"), "--weather", weather,
                           "--start", START, "--days", "1", "--ident-steps", str(IDENT), "--out",
                           str(out)],
                          env=ros_env(fresh_domain_id()), cwd=tmp_path, capture_output=True,
                          text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    sha = file_sha256(weather)
    # the kpi table names the weather from the bag and shows the field's KPIs
    assert (f"weather: {Path(weather).name} from {START} (with_gains, step 600 s, "
            f"sha256 {sha[:12]})" in proc.stdout), proc.stdout
    assert re.search(r"^segment\s+discomfort Kh\s+energy kWh\s+peak W\s+sat\. h\s+at max "
                     r"h\s+time ratio$",
                     proc.stdout, re.M), proc.stdout
    assert re.search(r"^closed loop(\s+\d+\.\d+){5}\s+\d\.\d+e[-+]\d+$", proc.stdout,
                     re.M), proc.stdout

    from deepc_ros.bags.kpi import bag_kpis
    from deepc_ros.bags.recorded import read_run

    rec = read_run(out / "bag")
    assert rec.weather_source == {"file": Path(weather).name, "sha256": sha, "start": START,
                                  "scenario": "with_gains", "step_s": 600.0}
    assert bag_kpis(rec)["weather_source"] == rec.weather_source

    # the same PlantConfig in process: the recorded true temperature to 1e-9
    ref, _ = run_closed_loop(PlantConfig(weather_file=weather, weather_start=START),
                             ControllerConfig(ident_steps=IDENT), STEPS_PER_DAY)
    assert list(rec.k) == list(range(IDENT + STEPS_PER_DAY))
    np.testing.assert_allclose(rec.series(rec.y_true), ref.y_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.u, ref.u, rtol=0, atol=1e-9)
    # ... and it is not the generated weather's loop
    gen, _ = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=IDENT), STEPS_PER_DAY)
    assert np.max(np.abs(gen.y_true - ref.y_true)) > 0.1

    # evaluate reports the weather from the bag (its replay needs no weather file)
    ev = subprocess.run([sys.executable, "-m", "deepc_ros.cli", "evaluate", str(out / "bag"),
                         "--method", "arx"],
                        capture_output=True, text=True, timeout=120)
    assert ev.returncode == 0, ev.stdout + ev.stderr
    assert f"weather: {Path(weather).name} from {START}" in ev.stdout, ev.stdout
