# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The bag tools skip what does not belong to the loop, by the controller's own rules.

A lockstep run of tests/lockstep.py (same parameters and seeds) is recorded while a foreign node
(tests/injector.py) sends, for every step the controller has answered, messages that do not
belong: off-grid (status) and far-ahead stamps, a forecast of the wrong length, NaN copies,
duplicates with other values, values outside the physical range, foreign statuses and
HeatingCommands. The controller ignores anything for a step it has run, so it is unaffected
(its inputs equal the in-process loop);
the bag tools read the same steps from the injected bag as from the clean one (the session's
lockstep run): ``deepc-ros kpi --json`` gives the same figures, ``evaluate`` replays the same
inputs, and every injected reason is counted in the skipped messages.
"""
from __future__ import annotations

import json
import re
import signal
import sys
from pathlib import Path
from typing import Any, Dict

import numpy as np
import pytest
from lockstep import IDENT, METHOD, N_STEPS, LockstepRun, controller_args, plant_args, wait_exit
from rosutil import NodeProcess, Process, fresh_domain_id, ros_env, start_recorder

from deepc_ros.bags import evaluate
from deepc_ros.bags import kpi as bag_kpi
from deepc_ros.bags import recorded
from deepc_ros.bags.bagfile import BagReader, BagWriter
from deepc_ros.bags.replay import plan_replay
from deepc_ros.config import PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.loop import run_closed_loop

INJECTOR = Path(__file__).with_name("injector.py")
# kpi keys that are timings of this machine, not figures of the run
TIMINGS = ("solve_ms_median", "solve_ms_p95", "solve_ms_max", "time_ratio")


@pytest.fixture(scope="module")
def injected(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("injected")
    env = ros_env(fresh_domain_id())
    bag = tmp / "bag"
    injector = Process([sys.executable, str(INJECTOR), str(ControllerConfig().tf)], env=env,
                       name="injector", log_dir=tmp, budget_s=180.0)
    try:
        with start_recorder(bag, None, env, tmp, ["--params-file", str(
                Path(__file__).resolve().parents[1] / "config" / "recorder.yaml")]) as recorder, \
                NodeProcess("deepc_ros.nodes.controller_node",
                            # the injector's traffic makes the recorder lag: the controller
                            # waits until it has acknowledged the last steps
                            controller_args("-p", f"ident_steps:={IDENT}", "-p",
                                            f"method:={METHOD}",
                                            "-p", "ack_timeout:=120.0"),
                            env, tmp, timeout=180.0) as controller, \
                NodeProcess("deepc_ros.nodes.plant_node",
                            plant_args("-p", f"n_steps:={N_STEPS}",
                                       "-p", "wait_for_nodes:=[recorder,injector]"),
                            env, tmp, timeout=180.0) as plant:
            assert wait_exit(plant, 180.0) == 0, plant.stderr
            assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
            assert recorder.stop(signal.SIGINT, timeout=60) == 0, recorder.stderr
    finally:
        injector.stop(signal.SIGINT, timeout=10)
    sent = int(re.search(r"sent (\d+)", injector.stdout_path.read_text()).group(1))
    assert sent > 10 * N_STEPS, sent  # it really sent, every step
    return bag


def _figures(doc: Dict[str, Any]) -> Dict[str, Any]:
    """The kpi JSON without the machine's timings, the bag's path and the skipped counts."""
    def strip(d: Any) -> Any:
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items()
                    if k not in TIMINGS and k not in ("bag", "skipped")}
        if isinstance(d, list):
            return [strip(v) for v in d]
        return d
    return strip(doc)


def test_injected_messages_change_no_figure_and_are_counted(
        injected: Path, lockstep_run: LockstepRun, tmp_path: Path,
        capsys: pytest.CaptureFixture) -> None:
    # The controller itself was unaffected: its recorded inputs (read from the injected bag)
    # and the plant's true temperature equal the undisturbed in-process loop.
    ref, _ = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=IDENT, method=METHOD),
                             N_STEPS - IDENT)
    run = recorded.read_run(injected, forecasts=True, plans=True)
    assert run.k.tolist() == list(range(N_STEPS))
    np.testing.assert_allclose(run.u, ref.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.series(run.y_true), ref.y_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.series(run.y_measured), ref.y_measured, rtol=0, atol=1e-9)
    # The raw bag does hold the injected messages (several per topic and step).
    with BagReader(injected) as reader:
        counts = {t: reader.topics[t].message_count for t in
                  ("/zone_temperature", "/forecast", "/status", "/heating_power")}
    assert all(n > 2 * N_STEPS for n in counts.values()), counts

    # The recorder named the injector as their publisher: the reader skips them all as
    # foreign, whatever they hold ...
    sk = run.skipped
    for topic in ("/zone_temperature", "/forecast", "/status", "/heating_power"):
        assert set(sk.get(topic, {})) == {"foreign"}, (topic, sk)
    # ... and without the publisher check (a bag of an older recorder, other node names) the
    # controller's own rules still skip every one, each counted by its reason, on its topic.
    unchecked = recorded.read_run(injected, forecasts=True, plans=True, plant_name="",
                                  controller_name="")
    np.testing.assert_allclose(unchecked.u, ref.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(unchecked.series(unchecked.y_true), ref.y_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(unchecked.series(unchecked.y_measured), ref.y_measured, rtol=0,
                               atol=1e-9)
    for topic, reasons in {
            "/zone_temperature": ("not_finite", "duplicate", "out_of_range", "ahead"),
            "/forecast": ("wrong_shape", "not_finite", "duplicate", "ahead"),
            "/status": ("duplicate", "not_finite", "off_grid", "ahead"),
            "/heating_power": ("foreign", "not_finite")}.items():
        for reason in reasons:
            assert unchecked.skipped.get(topic, {}).get(reason, 0) > 0, (topic, reason,
                                                                         unchecked.skipped)
    # (The clean bag is not asserted to skip nothing: a test of another loop sharing its
    # domain may have published into it; its figures are compared below.)
    clean = recorded.read_run(lockstep_run.bag, forecasts=True, plans=True)

    # deepc-ros kpi --json: the same figures as the clean run's; the skipped line and key.
    docs = {}
    for name, bag in (("clean", lockstep_run.bag), ("injected", injected)):
        assert bag_kpi.main([str(bag), "--json", str(tmp_path / f"{name}.json")]) == 0
        out = capsys.readouterr().out
        docs[name] = json.loads((tmp_path / f"{name}.json").read_text())
        line = re.search(r"^skipped messages: (.*)$", out, re.M)
        assert line, out
        assert (line.group(1) == "none") == (docs[name]["skipped"] == {}), line.group(1)
    assert _figures(docs["injected"]) == _figures(docs["clean"])
    assert docs["injected"]["closed_loop"]["held"] == 0
    # (kpi reads no forecasts: their skipped counts are evaluate's, below)
    assert docs["injected"]["skipped"] == {t: r for t, r in sk.items() if t != "/forecast"}

    # evaluate (the recorded method): the same replayed inputs and evaluation as the clean run.
    results = {}
    for name, r in (("clean", clean), ("injected", run)):
        results[name] = evaluate.evaluate_run(r, METHOD, ControllerConfig(),
                                              recorded.identification_from_run(r))
    a, b = results["clean"], results["injected"]
    assert [row["k"] for row in a["steps"]] == [row["k"] for row in b["steps"]]
    assert len(b["steps"]) == N_STEPS - IDENT and b["summary"]["skipped_steps"] == []
    for key in ("u_recorded", "u_evaluated", "planned_rmse_recorded"):
        np.testing.assert_array_equal([row[key] for row in b["steps"]],
                                      [row[key] for row in a["steps"]], err_msg=key)
    assert b["summary"]["fallbacks"] == a["summary"]["fallbacks"] == 0
    assert b["summary"]["u_max_abs_diff_W"] <= 1e-6
    assert b["summary"]["skipped_messages"] == sk
    # The command line says what it skipped.
    assert evaluate.main([str(injected), "--method", METHOD]) == 0
    assert re.search(r"skipped messages: .*/forecast: foreign \d+", capsys.readouterr().out)
    # ... and by reason when told the loop's nodes are not named (no publisher check).
    assert evaluate.main([str(injected), "--method", METHOD, "--plant-name", "",
                          "--controller-name", ""]) == 0
    assert re.search(r"skipped messages: .*/forecast: .*wrong_shape", capsys.readouterr().out)

    # ident_bag: the same identification data.
    ia = recorded.identification_from_bag(lockstep_run.bag)
    ib = recorded.identification_from_bag(injected)
    for field in ("u", "w", "y"):
        np.testing.assert_array_equal(getattr(ib, field), getattr(ia, field), err_msg=field)

    # replay plays the bag as recorded (ros2 bag play), bad messages included: it refuses nothing.
    with BagReader(injected) as reader:
        plan = plan_replay(reader, ["/zone_temperature", "/forecast", "/status", "/heating_power"])
    assert len(plan.messages) == sum(counts.values())


def test_off_grid_temperatures_written_into_a_bag_change_no_figure(
        lockstep_run: LockstepRun, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """After every recorded temperature, a copy stamped 1 ns off the grid.

    CDR: the header's nanosec after the 4-byte encapsulation and the int32 sec.
    """
    reader = BagReader(lockstep_run.bag)
    writer = BagWriter(tmp_path / "bag")
    for topic, info in reader.topics.items():
        writer.add_topic(topic, info.type, info.offered_qos_profiles, info.type_description_hash)
    for m in reader.messages():
        writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
        if m.topic == "/zone_temperature":
            data = bytearray(m.data)
            data[8:12] = (1).to_bytes(4, "little" if data[1] == 1 else "big")
            writer.write(m.topic, bytes(data), m.log_time_ns + 1, m.publish_time_ns + 1)
    writer.close()
    run = recorded.read_run(tmp_path / "bag")
    assert run.skipped == {"/zone_temperature": {"off_grid": N_STEPS}}, run.skipped
    docs = []
    for bag in (lockstep_run.bag, tmp_path / "bag"):
        assert bag_kpi.main([str(bag), "--json", str(tmp_path / "k.json")]) == 0
        docs.append(json.loads((tmp_path / "k.json").read_text()))
    assert "skipped messages: /zone_temperature: off_grid" in capsys.readouterr().out
    assert _figures(docs[1]) == _figures(docs[0])
