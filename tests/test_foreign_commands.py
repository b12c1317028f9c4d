# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Foreign commands on the loop's domain never reach the building, and the lockstep pairing holds.

Three foreign publishers flood ``/heating_power`` while a lockstep loop runs: a node named
``controller`` in another namespace and a node ``intruder`` that send, for the previous, the
current and the next step, commands with correct stamps and powers of 1e6, -1e6, 700, 1e308 W and
in-range values (only the publisher's identity tells those apart), and a node that sends bare
std_msgs/Float64 values (the previous interface; a different type never matches). The plant must
apply exactly its controller's commands: the recorded true temperature and the controller's
inputs equal the undisturbed in-process loop to 1e-9, no step is held, and every foreign command
that reached the plant is counted as rejected, by reason.
"""
from __future__ import annotations

import re
import signal
import sys
from pathlib import Path

import numpy as np
from lockstep import CONFIG, controller_args, plant_args, wait_exit
from rosutil import NodeProcess, Process, fresh_domain_id, ros_env, start_recorder

from deepc_ros.bags.bagfile import BagReader
from deepc_ros.config import PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.ros import wire
from deepc_ros.sim.loop import run_closed_loop

IDENT, CONTROL = 240, 72  # identification, then half a day of closed loop with OP
INTRUDER = Path(__file__).with_name("intruder.py")


def test_foreign_commands_are_rejected_and_the_loop_equals_the_undisturbed_one(
        tmp_path: Path) -> None:
    env = ros_env(fresh_domain_id())
    n = IDENT + CONTROL
    bag = tmp_path / "bag"
    intruders = [("intruder", "/", "typed"), ("controller", "/elsewhere", "typed"),
                 ("legacy", "/", "float64")]
    procs = [Process([sys.executable, str(INTRUDER), *spec], env=env, name=f"intruder{i}",
                     log_dir=tmp_path, budget_s=120.0) for i, spec in enumerate(intruders)]
    try:
        with start_recorder(bag, ["/zone_temperature_true", "/status", "/heating_power"], env,
                            tmp_path, ["--params-file",
                                       str(CONFIG / "recorder.yaml")]) as recorder, \
                NodeProcess("deepc_ros.nodes.controller_node",
                            controller_args("-p", f"ident_steps:={IDENT}", "-p", "method:=op"),
                            env, tmp_path, timeout=120.0) as controller, \
                NodeProcess("deepc_ros.nodes.plant_node",
                            plant_args("-p", f"n_steps:={n}", "-p", "wait_for_nodes:=[recorder]"),
                            env, tmp_path, timeout=120.0) as plant:
            assert wait_exit(plant, 120.0) == 0, plant.stderr
            assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
            assert recorder.stop(signal.SIGINT, timeout=30) == 0, recorder.stderr
            plant_out, plant_err = plant.stdout_path.read_text(), plant.stderr
    finally:
        sent = []
        for p in procs:
            p.stop(signal.SIGINT, timeout=10)
            sent.append(int(re.search(r"sent (\d+)", p.stdout_path.read_text()).group(1)))
    assert min(sent) > 0, sent  # every intruder really sent while the loop ran

    ref, _ = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=IDENT, method="op"),
                             CONTROL)
    with BagReader(bag) as reader:
        y_true = {wire.step_of_stamp(m.header.stamp.sec, m.header.stamp.nanosec): m.temperature
                  for _, m in reader.iter_decoded(["/zone_temperature_true"])}
        status = [wire.status_dict(m) for _, m in reader.iter_decoded(["/status"])]
        commands = [m for _, m in reader.iter_decoded(["/heating_power"])]
    assert sorted(y_true) == list(range(n))
    np.testing.assert_allclose([y_true[k] for k in range(n)], ref.y_true, rtol=0, atol=1e-9)
    assert [s["k"] for s in status] == list(range(n))
    np.testing.assert_allclose([s["u"] for s in status], ref.u, rtol=0, atol=1e-9)
    # The recorder saw the typed floods too (the plant got them): the bag is no proof of calm.
    assert len(commands) > n

    m = re.search(r"held (\d+), stale commands (\d+), invalid commands (\d+) \(by "
                  r"reason: ([^)]*)\), "
                  r"other publishers (\d+)", plant_out)
    assert m, plant_out
    held, stale, invalid, reasons, others = m.groups()
    by_reason = {k: int(v) for k, v in (item.rsplit(" ", 1) for item in reasons.split(", "))}
    assert int(held) == 0
    # All three are reported by name, the Float64 one too (the graph lists every type on the
    # topic name; its messages never match the plant's typed subscription).
    assert int(others) == 3
    for name in ("/elsewhere/controller", "/intruder", "/legacy"):
        assert f"node {name};" in plant_err, plant_err
    # Every rejected command came from an intruder (each typed one sends 18 per /clock tick).
    assert by_reason["foreign"] > 0
    assert sum(by_reason.values()) == int(stale) + int(invalid)
    assert by_reason["foreign"] == sum(by_reason.values()), by_reason
