# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The controller believes only its own plant: foreign samples and /clock change nothing.

A foreign node (tests/sensor_intruder.py) publishes on the plant's topics during a lockstep run
(the run of tests/lockstep.py: 300 identification steps and a day of OP), stamped exactly on the
current and the next step: plausible temperatures (30 degC, on the measured and the true
topic), NaN copies, or plausible wrong forecasts with a /clock ahead and behind. The
controller uses only the paired plant's messages (``plant_name``), so the true temperature and
the commands equal the undisturbed in-process loop to 1e-9, no sample is substituted, the
foreign messages are counted; the recorder keeps them (a bag shows what was on the wire), and
``deepc-ros kpi`` on that bag reports the figures of the undisturbed run's bag, with the
foreign messages listed as skipped. A burst of 20,000 temperatures at one step does not make the
plant hold a step.
"""
from __future__ import annotations

import json
import re
import signal
import sys
import time
from pathlib import Path
from typing import Any, Dict

import numpy as np
import pytest
from lockstep import (CONFIG, IDENT, METHOD, N_STEPS, LockstepRun, controller_args, plant_args,
                      wait_exit)
from rosutil import NodeProcess, Process, fresh_domain_id, ros_env, start_recorder

from deepc_ros.bags import kpi
from deepc_ros.bags.bagfile import BagReader
from deepc_ros.bags.recorded import read_run
from deepc_ros.config import PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.ros import wire
from deepc_ros.sim.loop import run_closed_loop

INTRUDER = Path(__file__).with_name("sensor_intruder.py")
BUDGET_S = 120.0


@pytest.fixture(scope="module")
def undisturbed() -> Any:
    """The in-process loop the ROS run must equal (the lockstep run's configuration)."""
    ref, _ = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=IDENT, method=METHOD),
                             N_STEPS - IDENT)
    return ref


def run_with(tmp: Path, *intruder: str, command_timeout: float = 30.0) -> Dict[str, Any]:
    """One lockstep run with the intruder; what the nodes said and the bag."""
    env = ros_env(fresh_domain_id())
    bag = tmp / "bag"
    spy = Process([sys.executable, str(INTRUDER), *intruder], env=env, name="intruder",
                  log_dir=tmp, budget_s=BUDGET_S)
    try:
        deadline = time.monotonic() + BUDGET_S  # only fails a hung start
        while "ready" not in spy.stdout_path.read_text():
            assert spy.proc.poll() is None and time.monotonic() < deadline, spy.stderr
            time.sleep(0.05)
        with start_recorder(bag, None, env, tmp,
                            ["--params-file", str(CONFIG / "recorder.yaml")]) as recorder, \
                NodeProcess("deepc_ros.nodes.controller_node",
                            controller_args("-p", f"ident_steps:={IDENT}",
                                            "-p", f"method:={METHOD}"),
                            env, tmp, timeout=BUDGET_S) as controller, \
                NodeProcess("deepc_ros.nodes.plant_node",
                            plant_args("-p", f"n_steps:={N_STEPS}",
                                       "-p", f"command_timeout:={command_timeout}",
                                       "-p", f"wait_for_nodes:=[recorder,sensor_{intruder[0]}]"),
                            env, tmp, timeout=BUDGET_S) as plant:
            assert wait_exit(plant, BUDGET_S) == 0, plant.stderr
            assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
            assert recorder.stop(signal.SIGINT, timeout=30) == 0, recorder.stderr
            out = {"plant": plant.stdout_path.read_text(),
                   "controller": controller.stdout_path.read_text(),
                   "controller_err": controller.stderr, "bag": bag}
    finally:
        spy.stop(signal.SIGINT, timeout=10)
    out["sent"] = int(re.search(r"sent (\d+)", spy.stdout_path.read_text()).group(1))
    return out


def plant_series(bag: Path) -> Dict[str, Dict[int, float]]:
    """The plant's true temperature and the controller's inputs, from their own channels."""
    y_true: Dict[int, float] = {}
    u: Dict[int, float] = {}
    with BagReader(bag) as reader:
        for message in reader.messages(["/zone_temperature_true", "/status"]):
            msg = reader.decode(message)
            if message.topic == "/zone_temperature_true" and message.publisher == "/plant":
                y_true[wire.step_of_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)] = \
                    msg.temperature
            elif message.topic == "/status":
                u[int(msg.step)] = msg.u_w
    return {"y_true": y_true, "u": u}


def counts(summary: str) -> Dict[str, int]:
    """The controller's exit summary counts by name (``foreign 12`` -> {"foreign": 12})."""
    return {name.strip().replace(" ", "_"): int(n)
            for name, n in re.findall(r"(?:^|, |; )([a-z][a-z ]*?) (\d+)(?=,|;|$)", summary)}


def kpi_figures(bag: Path, tmp: Path, name: str) -> Dict[str, Any]:
    """``deepc-ros kpi BAG --json``: the figures and what it skipped.

    Not the bag's name and the timings (solve times and their ratio to the step differ between
    any two runs).
    """
    out = tmp / f"{name}.json"
    assert kpi.main([str(bag), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())

    def figures(d: Any) -> Any:
        if isinstance(d, dict):
            return {k: figures(v) for k, v in d.items()
                    if k not in ("bag", "skipped", "notes", "time_ratio")
                    and not k.startswith("solve_ms")}
        if isinstance(d, list):
            return [figures(v) for v in d]
        return d

    return {"figures": figures(doc), "skipped": doc["skipped"]}


@pytest.mark.parametrize("mode, topics", [
    ("plausible", ["/zone_temperature", "/zone_temperature_true"]),
    ("nan", ["/zone_temperature"]),
    ("forecast_clock", ["/forecast", "/clock"]),
])
def test_foreign_plant_messages_change_nothing(mode: str, topics: list, tmp_path: Path,
                                               undisturbed: Any,
                                               lockstep_run: LockstepRun) -> None:
    got = run_with(tmp_path, mode)
    assert got["sent"] > 0
    series = plant_series(got["bag"])
    assert sorted(series["y_true"]) == list(range(N_STEPS))
    np.testing.assert_allclose([series["y_true"][k] for k in range(N_STEPS)],
                               undisturbed.y_true, rtol=0, atol=1e-9)
    assert sorted(series["u"]) == list(range(N_STEPS))
    np.testing.assert_allclose([series["u"][k] for k in range(N_STEPS)], undisturbed.u,
                               rtol=0, atol=1e-9)
    c = counts(got["controller"])
    assert c["foreign"] > 0, got["controller"]
    for clean in ("substituted_temperatures", "substituted_forecasts", "skipped_steps",
                  "time_jumps", "timed_out", "history_restarts", "rejected_temperatures",
                  "rejected_forecasts"):
        assert c[clean] == 0, (clean, got["controller"])
    assert c["bad_messages"] == c["foreign"], got["controller"]
    assert "node /sensor_" in got["controller_err"]  # the other publisher, named once
    assert re.search(r"held 0,", got["plant"]), got["plant"]

    # The bag keeps the foreign messages; kpi uses the loop's and lists the others as skipped.
    with BagReader(got["bag"]) as reader:
        publishers = {(m.topic, m.publisher) for m in reader.messages(topics)}
    assert {(t, f"/sensor_{mode}") for t in topics} <= publishers, publishers
    disturbed = kpi_figures(got["bag"], tmp_path, "disturbed")
    clean_run = kpi_figures(lockstep_run.bag, tmp_path, "undisturbed")
    assert disturbed["figures"]["closed_loop"] is not None
    assert disturbed["figures"] == clean_run["figures"]
    # (kpi does not read forecasts; the bag reader, with them, skips the foreign ones too)
    skipped = read_run(got["bag"], forecasts=True).skipped
    for topic in topics:
        assert skipped[topic]["foreign"] > 0, skipped
        assert disturbed["skipped"].get(topic, {}) == (
            {} if topic == "/forecast" else skipped[topic]), disturbed["skipped"]
    assert not any("foreign" in r for r in clean_run["skipped"].values()), clean_run["skipped"]


def test_a_burst_of_foreign_temperatures_does_not_stall_the_loop(tmp_path: Path,
                                                                 undisturbed: Any) -> None:
    # The plant's command_timeout is 30 s: a controller that lost the plant's sample of the
    # burst's step and waited for it would make the plant hold that step.
    got = run_with(tmp_path, "burst", str(IDENT + 20))
    assert got["sent"] == 20_000
    assert re.search(r"held 0,", got["plant"]), got["plant"]
    c = counts(got["controller"])
    # The plant's measurement of a step the burst spans may be pushed out of the queue
    # (keep-last qos_depth): then the controller knows it lost (a sequence gap), substitutes it
    # and answers at once, without a timeout; else it used it. How many steps the burst spans
    # is the machine's pace (one when idle, two seen under load); each lost sample is one
    # substituted, nothing else is lost or substituted.
    assert c["foreign"] > 0, got["controller"]
    lost_temperatures = re.search(r"lost zone_temperature (\d+)", got["controller"])
    assert c["lost_messages"] == c["substituted_temperatures"] == (
        int(lost_temperatures.group(1)) if lost_temperatures else 0), got["controller"]
    assert c["timed_out"] == 0 and c["substituted_forecasts"] == 0, got["controller"]
    series = plant_series(got["bag"])
    assert sorted(series["u"]) == list(range(N_STEPS))
    lat = re.search(r"latency ms median ([\d.]+) p95 ([\d.]+) max ([\d.]+)", got["plant"])
    print(f"burst of 20,000: plant latency ms median {lat.group(1)} p95 {lat.group(2)} "
          f"max {lat.group(3)}; controller: {got['controller'].strip()}")
