# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The three nodes as separate processes: the distributed loop is the in-process study loop.

One lockstep run (recorder, controller, plant; 300 identification steps + one day with OP) is
shared by the tests (the session fixture ``lockstep_run``, tests/lockstep.py): its recorded
trajectories must equal ``run_closed_loop`` to 1e-9, and its bag must hold every topic with its
schema and one message per step.
"""
from __future__ import annotations

import re
import signal
from pathlib import Path
from typing import Dict, List

import numpy as np
import pytest
import yaml
from lockstep import (CONFIG, DAYS, IDENT, METHOD, N_STEPS, ROOT, RUN_BUDGET_S, LockstepRun,
                      controller_args, plant_args, wait_exit)
from mcap.reader import make_reader
from rosutil import NodeProcess, fresh_domain_id, ros_env, start_recorder

from deepc_ros.bags.bagfile import BagReader
from deepc_ros.config import STEPS_PER_DAY, PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.nodes import common
from deepc_ros.ros import wire
from deepc_ros.sim.loop import run_closed_loop

EXPECTED_TYPES = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/disturbance": "deepc_ros_interfaces/msg/Disturbance",
    "/forecast": "deepc_ros_interfaces/msg/Forecast",
    "/zone_temperature": "sensor_msgs/msg/Temperature",
    "/zone_temperature_true": "sensor_msgs/msg/Temperature",
    "/heating_power": "deepc_ros_interfaces/msg/HeatingCommand",
    "/reference": "sensor_msgs/msg/Temperature",
    "/planned_output": "deepc_ros_interfaces/msg/Plan",
    "/planned_input": "deepc_ros_interfaces/msg/Plan",
    "/status": "deepc_ros_interfaces/msg/ControllerStatus",
    "/applied_input": "deepc_ros_interfaces/msg/AppliedInput",
}


def by_step(reader: BagReader, topic: str) -> Dict[int, object]:
    out = {}
    for _, msg in reader.iter_decoded([topic]):
        k = wire.step_of_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)
        assert k is not None and k not in out
        out[k] = msg
    return out


def test_distributed_lockstep_loop_equals_run_closed_loop(lockstep_run: LockstepRun) -> None:
    assert f"finished {N_STEPS} of {N_STEPS} steps (lockstep), held 0" in lockstep_run.plant_out
    ref, _ = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=IDENT, method=METHOD),
                             DAYS * STEPS_PER_DAY)
    with BagReader(lockstep_run.bag) as reader:
        y_true = by_step(reader, "/zone_temperature_true")
        y_meas = by_step(reader, "/zone_temperature")
        commands = by_step(reader, "/heating_power")
        status = [wire.status_dict(m) for _, m in reader.iter_decoded(["/status"])]
        forecasts = by_step(reader, "/forecast")
        disturbances = by_step(reader, "/disturbance")
        y_plans = by_step(reader, "/planned_output")
        u_plans = by_step(reader, "/planned_input")
    assert sorted(y_true) == list(range(N_STEPS))
    np.testing.assert_allclose([y_true[k].temperature for k in range(N_STEPS)], ref.y_true,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose([y_meas[k].temperature for k in range(N_STEPS)], ref.y_measured,
                               rtol=0, atol=1e-9)
    assert sorted(commands) == list(range(N_STEPS))
    assert all(commands[k].step == k and commands[k].header.frame_id == "zone" for k in commands)
    np.testing.assert_allclose([commands[k].power_w for k in range(N_STEPS)], ref.u, rtol=0,
                               atol=1e-9)
    assert [s["k"] for s in status] == list(range(N_STEPS))
    assert [s["phase"] for s in status] == ref.phase
    assert {s["method"] for s in status} == {METHOD}
    np.testing.assert_allclose([s["reference"] for s in status], ref.reference, rtol=0, atol=0)
    # The measurement carries the zone and the noise variance; the others their step too.
    assert y_meas[0].header.frame_id == "zone"
    assert y_meas[0].variance == pytest.approx(PlantConfig().noise_variance, rel=1e-12)
    assert sorted(forecasts) == sorted(disturbances) == list(range(N_STEPS))
    assert all(forecasts[k].first_step == k == disturbances[k].step for k in forecasts)
    assert len(forecasts[0].ambient_degc) == len(forecasts[0].solar_w_m2) == 48
    assert forecasts[0].step_s == 600.0 and disturbances[0].header.frame_id == "zone"
    assert disturbances[5].ambient_degc == forecasts[5].ambient_degc[0]
    assert sorted(y_plans) == sorted(u_plans) == list(range(N_STEPS))
    last = N_STEPS - 1
    assert (y_plans[last].first_step, u_plans[last].first_step) == (last + 1, last)
    assert len(y_plans[last].values) == len(u_plans[last].values) == 48
    assert len(y_plans[IDENT - 1].values) == 0  # no plan during identification
    assert not status[-1]["fallback"] and status[-1]["bad_messages"] == 0


def test_bag_has_every_topic_with_schema_and_one_message_per_step(
        lockstep_run: LockstepRun) -> None:
    mcap_files = sorted(lockstep_run.bag.glob("*.mcap"))
    assert len(mcap_files) == 1
    with open(mcap_files[0], "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        # A channel per topic (registered when the topic is found) and one per publisher of
        # it (its messages, with the publishing node in the metadata).
        channels = {ch.topic: ch for ch in summary.channels.values()}
        assert set(channels) == set(EXPECTED_TYPES)
        for ch in summary.channels.values():
            topic = ch.topic
            schema = summary.schemas[ch.schema_id]
            assert schema.name == EXPECTED_TYPES[topic] and schema.encoding == "ros2msg"
            assert schema.data, topic
            assert ch.message_encoding == "cdr"
            assert "reliability: reliable" in ch.metadata["offered_qos_profiles"]
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        counts: Dict[str, int] = {}
        for cid, ch in summary.channels.items():
            counts[ch.topic] = (counts.get(ch.topic, 0)
                                + summary.statistics.channel_message_counts.get(cid, 0))
            if summary.statistics.channel_message_counts.get(cid, 0):
                # Every message is on the channel of the node that published it.
                assert ch.metadata["publisher"] == (
                    "/controller" if ch.topic[1:] in wire.CONTROLLER_TOPICS else "/plant"), ch
        assert counts == {t: N_STEPS for t in EXPECTED_TYPES}
        seen: Dict[str, int] = {}
        for _, channel, _ in reader.iter_messages():
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
        assert seen == counts
    info = yaml.safe_load((lockstep_run.bag / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap"
    assert info["message_count"] == N_STEPS * len(EXPECTED_TYPES)
    listed = {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
              for t in info["topics_with_message_count"]}
    assert listed == {t: (ty, N_STEPS) for t, ty in EXPECTED_TYPES.items()}
    total = N_STEPS * len(EXPECTED_TYPES)
    assert f"total: received {total}, written {total}" in lockstep_run.recorder_err
    assert "bad messages 0, failed steps 0" in lockstep_run.controller_out


# --------------------------------------------------------------------------------------------
# Runtime method swap through the parameter service
# --------------------------------------------------------------------------------------------

SWAP_IDENT = 240
SWAP_STEPS = SWAP_IDENT + 3 * STEPS_PER_DAY


def test_runtime_method_swap_through_the_parameter_service(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """A realtime loop (20 ms per step) so that the swap lands mid-run from another client."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosutil import ros_context, wait_for

    from deepc_ros.nodes import set_method
    from deepc_ros_interfaces.msg import ControllerStatus

    domain = fresh_domain_id()
    env = ros_env(domain)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    bag = tmp_path / "bag"
    live: List[dict] = []
    with ros_context(domain) as context:
        node = Node("swap_test_listener", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        node.create_subscription(ControllerStatus, "/status",
                                 lambda m: live.append(wire.status_dict(m)), common.loop_qos(1000))

        def spin_until(predicate, timeout: float, what: str) -> None:
            def step():
                executor.spin_once(timeout_sec=0.02)
                return predicate()
            wait_for(step, timeout, what, interval=0.0)

        try:
            with start_recorder(bag, None, env, tmp_path,
                                ["--params-file", str(CONFIG / "recorder.yaml")]) as recorder, \
                    NodeProcess("deepc_ros.nodes.controller_node",
                                controller_args("-p", f"ident_steps:={SWAP_IDENT}"),
                                env, tmp_path, timeout=RUN_BUDGET_S) as controller, \
                    NodeProcess("deepc_ros.nodes.plant_node",
                                plant_args("-p", f"n_steps:={SWAP_STEPS}", "-p", "timing:=realtime",
                                           "-p", "seconds_per_step:=0.02",
                                           "-p", "wait_for_nodes:=[recorder]"),
                                env, tmp_path, timeout=RUN_BUDGET_S) as plant:
                spin_until(lambda: live and live[-1]["phase"] == "control"
                           and live[-1]["k"] >= SWAP_IDENT + 20, 40.0, "closed-loop control")
                assert set_method.main(["op", "--timeout", "20"]) == 0
                assert "/controller: method = op" in capsys.readouterr().out
                k_at_swap = live[-1]["k"]
                assert set_method.main(["lqr", "--timeout", "20"]) == 1
                err = capsys.readouterr().err
                assert "rejected method 'lqr'" in err and "expected one of arx, op, bl, iv" in err
                k_at_reject = live[-1]["k"]
                assert wait_exit(plant, RUN_BUDGET_S) == 0, plant.stderr
                spin_until(lambda: live and live[-1]["k"] == SWAP_STEPS - 1, 10.0, "last status")
                assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
                assert recorder.stop(signal.SIGINT, timeout=15) == 0, recorder.stderr
                controller_log = controller.stderr
        finally:
            executor.shutdown()
            node.destroy_node()

    # The node logs the step from which the new method holds: the one after the last it ran.
    match = re.findall(r"method op from step (\d+)", controller_log)
    assert len(match) == 1, controller_log
    k_swap = int(match[0])
    assert k_swap > k_at_swap  # the listener saw step k_at_swap before the request went out
    with BagReader(bag) as reader:
        recorded = [wire.status_dict(m) for _, m in reader.iter_decoded(["/status"])]
    for statuses in (live, recorded):
        by_k = {s["k"]: s for s in statuses}
        assert all(by_k[k]["method"] == "arx" for k in by_k if k < k_swap)
        assert all(by_k[k]["method"] == "op" for k in by_k if k >= k_swap)
        # k_swap is the step after the last one run before the swap; a realtime loop on a
        # loaded machine may skip it (the plant moved on): the first step run from it on is op
        # (above) and in closed loop.
        after = [k for k in by_k if k >= k_swap]
        assert after and by_k[min(after)]["phase"] == "control", (k_swap, sorted(by_k)[-5:])
        # Identified once: after the first closed-loop step there is no identification again.
        phases = [by_k[k]["phase"] for k in sorted(by_k)]
        first_control = phases.index("control")
        assert "identification" not in phases[first_control:]
        # The rejected name changed nothing: op ran on to the end.
        assert by_k[max(by_k)]["method"] == "op" and max(by_k) > k_at_reject


# --------------------------------------------------------------------------------------------
# The demo script: the README's main job, with the per-day schedule
# --------------------------------------------------------------------------------------------

def test_run_demo_switches_per_day_and_equals_run_closed_loop(tmp_path: Path) -> None:
    import os
    import subprocess

    from deepc_ros.nodes.controller_node import parse_schedule, scheduled_method

    ident, days = 221, 2
    env = ros_env(fresh_domain_id())
    out = tmp_path / "demo"
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_demo.sh"), "--days", str(days),
                           "--ident-steps", str(ident), "--out", str(out)],
                          env=env, cwd=tmp_path, capture_output=True, text=True, timeout=55)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"run_demo: bag {out / 'bag'}" in proc.stdout
    # It ends with the `deepc-ros kpi` table: closed loop, then one row per method segment
    # (steps, evaluated steps: the first 3 h after identification are left out).
    assert re.search(r"^closed loop\s+288\s+270\s", proc.stdout, re.M), proc.stdout
    assert re.search(r"^#1 arx k 221-364\s+144\s+126\s", proc.stdout, re.M), proc.stdout
    assert re.search(r"^#2 op k 365-508\s+144\s+144\s", proc.stdout, re.M), proc.stdout
    assert "rejected as expected" in proc.stdout
    # No node left running from this demo (its logs name the domain it used).
    ps = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True).stdout
    assert str(out) not in ps

    schedule = parse_schedule("arx,op,bl,iv")
    ref, _ = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=ident),
                             days * STEPS_PER_DAY,
                             schedule=lambda k: scheduled_method(schedule, ident, k))
    from deepc_ros.bags.recorded import read_run

    rec = read_run(out / "bag")
    assert list(rec.k) == list(range(ident + days * STEPS_PER_DAY))
    np.testing.assert_allclose(rec.series(rec.y_true), ref.y_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.u, ref.u, rtol=0, atol=1e-9)
    assert rec.method[ident:] == list(ref.method[ident:])
    assert ref.method[ident] == "arx" and ref.method[ident + STEPS_PER_DAY] == "op"
    assert os.path.isfile(out / "logs" / "plant.log")

    # The per-method segments of this swapping run, found from the status
    # topic, have the KPIs of the in-process functions on the same trajectories (1e-12).
    from deepc_ros.bags.kpi import bag_kpis
    from deepc_ros.metrics import settle_steps, summarize

    kpis = bag_kpis(read_run(out / "bag"))
    settle = settle_steps(3.0)
    segments = [(ident, ident + STEPS_PER_DAY, "arx", settle),
                (ident + STEPS_PER_DAY, None, "op", 0)]
    assert [(s["method"], s["k_first"]) for s in kpis["segments"]] == [(m, a)
                                                                       for a, _, m, _ in segments]
    for got, (a, b, _, excluded) in zip(kpis["segments"], segments):
        sl = slice(a, b)
        want = summarize(ref.y_true[sl], ref.y_measured[sl], ref.u[sl], ref.reference[sl],
                         ref.solve_ms[sl], ref.fallback[sl], excluded)
        for key in ("rmse", "rmse_measured", "smoothness"):
            assert abs(got[key] - want[key]) <= 1e-12, (key, got[key], want[key])
        assert got["evaluated_steps"] == want["evaluated_steps"] and got["held"] == 0
