# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The coupled building through ROS 2: building_node and one zone_controller_node per zone.

* the lockstep run (4 zones in a chain, kappa 0.3, a short identification and 12 h of closed
  loop), recorded, equals the offline coupled closed loop of the distributed architecture
  (:func:`deepc_ros.sim.coupled_loop.run_controller`, same seeds) to 1e-9: true temperatures
  and commands of every zone, read from the bag; ``deepc-ros kpi`` reports every zone and the
  total;
* a foreign node's plans on a zone's ``planned_output`` are counted by its neighbours and
  change nothing; a zone whose neighbour's plans never pass its source check runs every step
  at ``plan_timeout`` with the older plan (counted late), never stalls; a method swapped at
  run time in one zone through its parameter service takes effect at the step the bag shows:
  the run equals the zones' core fed the same (test_distributed_zone.py's harness);
* bad input at start (a topology naming a missing zone, a negative or non-finite coupling, a
  zone number that is not the node's namespace): exit 2 with the value named.
"""
from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List

import numpy as np
import pytest
from rosutil import fresh_domain_id, ros_context, ros_env, start_recorder
from test_distributed_zone import run_zones

from deepc_ros.bags.kpi import bag_namespaces, zones_kpis
from deepc_ros.bags.recorded import read_run
from deepc_ros.control.multizone import ArchitectureConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.ros.zones import write_coupled_zones_params
from deepc_ros.sim.coupled import CoupledConfig
from deepc_ros.sim.coupled_loop import identify, run_controller

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
BIN = ROOT / ".venv" / "bin"
ZONES, IDENT, STEPS, TINI, TF = 4, 200, 72, 4, 12
CTRL = ControllerConfig(ident_steps=IDENT, tini=TINI, tf=TF, method="arx")


def run_coupled(tmp: Path, domain: int, extra: Dict[int, List[str]] = None, during=None):
    """Recorder, the zones' controllers and the building; ``during(context)`` while it runs."""
    env = ros_env(domain)
    logs = tmp / "logs"
    logs.mkdir()
    zfile = write_coupled_zones_params(tmp / "zones.yaml", ZONES, kappa=0.3)
    bag = tmp / "bag"
    recorder = start_recorder(bag, None, env, logs)
    ctrls = []
    for z in range(1, ZONES + 1):
        ns = f"/zone_{z:02d}"
        args = ["--ros-args", "--params-file", str(CONFIG / "zone_controller.yaml"),
                "--params-file", str(zfile), "-r", f"__ns:={ns}", "-r", f"/clock:={ns}/clock",
                "-p", f"ident_steps:={IDENT}", "-p", f"tini:={TINI}", "-p", f"tf:={TF}",
                # (a loaded machine must not make a plan late: the equality needs every one)
                "-p", "plan_timeout:=30.0", *(extra or {}).get(z, [])]
        ctrls.append(subprocess.Popen([str(BIN / "zone_controller_node"), *args], env=env,
                                      stdout=open(logs / f"c{z}.out", "w"),
                                      stderr=open(logs / f"c{z}.err", "w")))
    building = subprocess.Popen(
        [str(BIN / "building_node"), "--ros-args", "--params-file",
         str(CONFIG / "coupled_building.yaml"), "--params-file", str(zfile),
         "-p", f"n_steps:={IDENT + STEPS}", "-p", f"horizon:={TF}",
         "-p", "wait_for_nodes:=[recorder]", "-p", "command_timeout:=60.0"],
        env=env, stdout=open(logs / "b.out", "w"), stderr=open(logs / "b.err", "w"))
    try:
        if during is not None:
            with ros_context(domain) as context:
                during(context, building)
        assert building.wait(timeout=300) == 0, (logs / "b.err").read_text()
    finally:
        for p in [building, *ctrls]:
            if p.poll() is None:
                p.send_signal(2)
        for p in ctrls:
            p.wait(timeout=60)
        recorder.stop()
    summaries = [(logs / f"c{z}.out").read_text() for z in range(1, ZONES + 1)]
    return bag, (logs / "b.out").read_text(), summaries


def bag_zones(bag: Path):
    runs = [read_run(bag, namespace=f"/zone_{z:02d}") for z in range(1, ZONES + 1)]
    for r in runs:
        assert list(r.k) == list(range(IDENT + STEPS))
        assert not any(r.held.values())
    u = np.column_stack([r.u for r in runs])
    y = np.column_stack([r.series(r.y_true) for r in runs])
    return runs, u, y


def test_ros_coupled_run_equals_the_offline_distributed_loop(tmp_path: Path) -> None:
    bag, building, summaries = run_coupled(tmp_path, fresh_domain_id())
    assert re.search(rf"^building: finished {IDENT + STEPS} of {IDENT + STEPS} steps \(lockstep, "
                     rf"{ZONES} zones, kappa 0.3\), held 0, rejected commands 0", building,
                     re.M), building
    for z, text in enumerate(summaries, 1):
        assert re.search(rf"^zone_{z:02d}/controller: {IDENT + STEPS} steps .* plans late 0 .* "
                         r"plans rejected 0 ", text, re.M), text
    cfg = CoupledConfig(zones=ZONES, kappa=0.3)
    exp = identify(cfg, CTRL, STEPS)
    tr = run_controller(exp, "arx", ArchitectureConfig("distributed"), CTRL, STEPS)
    _, u, y = bag_zones(bag)
    np.testing.assert_allclose(u[:IDENT], exp.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u[IDENT:], tr.u, rtol=0, atol=1e-9, err_msg="commands")
    np.testing.assert_allclose(y[:IDENT], exp.y_true[:IDENT], rtol=0, atol=1e-9)
    np.testing.assert_allclose(y[IDENT:], tr.y_true, rtol=0, atol=1e-9, err_msg="temperatures")
    # deepc-ros kpi: a row per zone and the total over the zones
    assert bag_namespaces(bag) == [f"/zone_{z:02d}" for z in range(1, ZONES + 1)]
    out = subprocess.run([sys.executable, "-m", "deepc_ros.cli", "kpi", str(bag)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "warning" not in out.stderr, out.stderr
    for z in range(1, ZONES + 1):
        assert re.search(rf"^/zone_{z:02d}\s+arx\s+{STEPS}\s", out.stdout, re.M), out.stdout
    assert re.search(rf"^total \({ZONES} zones\)\s+{ZONES * STEPS}\s", out.stdout, re.M)
    kp = zones_kpis({f"/zone_{z:02d}": r for z, r in
                     zip(range(1, ZONES + 1), bag_zones(bag)[0])})
    assert kp["total"]["zones"] == ZONES


def test_foreign_and_missing_plans_are_counted_and_a_swap_takes_effect(tmp_path: Path) -> None:
    import rclpy
    from deepc_ros_interfaces.msg import ControllerStatus, Plan
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    intruded = {"n": 0}

    def during(context, building) -> None:
        node = rclpy.create_node("intruder", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        pub = node.create_publisher(Plan, "/zone_02/planned_output", 100)
        seen = {"k": -1}

        def on_status(m) -> None:  # a bogus plan of zone 2 for every step zone 2 ran
            seen["k"] = m.step
            if m.step >= IDENT:
                bogus = Plan(first_step=int(m.step) + 1, step_s=600.0,
                             values=np.full(TF, 35.0))
                bogus.header.stamp.sec = int(m.step) * 600
                pub.publish(bogus)
                intruded["n"] += 1
        node.create_subscription(ControllerStatus, "/zone_02/status", on_status, 100)
        client = AsyncParameterClient(node, "/zone_02/controller")
        deadline = time.monotonic() + 240
        while not client.services_are_ready() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert client.services_are_ready()
        while seen["k"] < IDENT + 10 and building.poll() is None:
            assert time.monotonic() < deadline, f"zone_02 at step {seen['k']}"
            executor.spin_once(timeout_sec=0.01)
        for _ in range(3):  # a lost reply: asked again, the same value is no change
            future = client.set_parameters([Parameter("method", Parameter.Type.STRING, "iv")])
            executor.spin_until_future_complete(future, timeout_sec=10)
            if future.done():
                break
        assert future.done() and future.result().results[0].successful
        bad = client.set_parameters([Parameter("method", Parameter.Type.STRING, "no_such")])
        executor.spin_until_future_complete(bad, timeout_sec=10)
        assert bad.done() and not bad.result().results[0].successful
        assert "no_such" in bad.result().results[0].reason
        while building.poll() is None and time.monotonic() < deadline + 60:
            executor.spin_once(timeout_sec=0.05)
        node.destroy_node()

    # zone 4 takes zone 3's plans only from a node that does not exist: none ever passes
    bag, building, summaries = run_coupled(
        tmp_path, fresh_domain_id(), during=during,
        extra={4: ["-p", "neighbour_controller:=nobody", "-p", "plan_timeout:=0.05"]})
    runs, u, y = bag_zones(bag)
    k_swap = runs[1].method.index("iv")
    assert IDENT + 10 < k_swap < IDENT + STEPS, k_swap
    assert set(runs[1].method[:k_swap]) == {"arx"} and set(runs[1].method[k_swap:]) == {"iv"}
    assert all(set(runs[z].method) == {"arx"} for z in (0, 2, 3))
    cfg = CoupledConfig(zones=ZONES, kappa=0.3)
    ref_u, ref_y, zs = run_zones(cfg, CTRL, STEPS, drop=lambda k, s, r: (s, r) == (2, 3),
                                 swap=(k_swap, 1, "iv"))
    np.testing.assert_allclose(u[IDENT:], ref_u, rtol=0, atol=1e-9, err_msg="commands")
    np.testing.assert_allclose(y[IDENT:], ref_y, rtol=0, atol=1e-9, err_msg="temperatures")
    # the counts: zone 2's neighbours (1 and 3) rejected the intruder's plans as foreign,
    # zone 4 every plan of zone 3 (the identification's empty ones too) and ran each
    # closed-loop step but the first (no plans yet) at plan_timeout without it
    assert intruded["n"] > 0
    for z in (1, 3):
        m = re.search(r"plans rejected (\d+) \(foreign (\d+),", summaries[z - 1])
        # (the intruder's last plans may still be on the wire when the controllers stop)
        assert m and intruded["n"] - 2 <= int(m.group(2)) <= intruded["n"], summaries[z - 1]
        assert "plans late 0 " in summaries[z - 1]
    assert zs[3].late == STEPS - 1
    n = IDENT + STEPS
    assert re.search(rf"plans late {STEPS - 1} \(steps run at plan_timeout {STEPS - 1}\), "
                     rf"plans rejected {n} \(foreign {n},", summaries[3]), summaries[3]
    assert "held 0, rejected commands 0" in building
    # ... and the status messages in the bag carry the same counts (running totals; zone 3's
    # plans of the last two steps may come after zone 4's last status)
    last = runs[3].status[-1]
    assert last["timed_out"] == STEPS - 1 and n - 2 <= last["foreign"] <= n, last
    assert runs[1].status[-1]["foreign"] == 0 and runs[1].status[-1]["timed_out"] == 0


@pytest.mark.parametrize("node,args,message", [
    ("building_node", ["-p", "partitions:=1-2,2-5"],
     "partition (2, 5) names zone 5, which does not exist: expected zones 1..4"),
    ("building_node", ["-p", "kappa:=-0.5"], "kappa=-0.5: expected a finite coupling >= 0"),
    ("building_node", ["-p", "kappa:=.nan"], "kappa=nan: expected a finite coupling >= 0"),
    ("zone_controller_node", ["-r", "__ns:=/zone_02", "-p", "zone:=3"],
     "zone=3 in namespace /zone_02: expected the namespace /zone_03"),
    ("zone_controller_node", ["-r", "__ns:=/zone_09", "-p", "zone:=9"],
     "zone=9: expected a zone of the building, 1..4"),
])
def test_bad_input_is_refused_at_start_by_name(node, args, message) -> None:
    params = CONFIG / ("coupled_building.yaml" if node == "building_node"
                       else "zone_controller.yaml")
    p = subprocess.run([str(BIN / node), "--ros-args", "--params-file", str(params), *args],
                       env=ros_env(fresh_domain_id()), capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    assert message in p.stderr, p.stderr


@pytest.mark.parametrize("args,message", [
    (["--zones", "4", "--architecture", "centralized"], "--architecture centralized: expected "
     "distributed"),
    (["--zones", "4", "--architecture", "distributed", "--coupling", "-1"],
     "kappa=-1.0: expected a finite coupling >= 0"),
    (["--zones", "4", "--architecture", "distributed", "--coupling", "nan"],
     "kappa=nan: expected a finite coupling >= 0"),
    (["--zones", "3", "--architecture", "distributed", "--topology", "four_room"],
     "zones=3 for four_room: the layout has exactly 4 rooms"),
    (["--zones", "4", "--coupling", "0.3"], "--coupling and --topology need --architecture"),
])
def test_run_demo_refuses_bad_coupled_options_by_name(tmp_path: Path, args, message) -> None:
    p = subprocess.run(["bash", str(ROOT / "scripts" / "run_demo.sh"), *args, "--out",
                        str(tmp_path / "demo")], env=ros_env(fresh_domain_id()),
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    assert message in p.stderr, p.stderr
    assert not (tmp_path / "demo" / "bag").exists()


@pytest.mark.extended
def test_run_demo_distributed_four_zones_equals_the_offline_loop(tmp_path: Path) -> None:
    """The acceptance command (about 40 s): 720 identification steps and one day, tf 48."""
    out = tmp_path / "demo"
    p = subprocess.run(["bash", str(ROOT / "scripts" / "run_demo.sh"), "--zones", "4",
                        "--coupling", "0.3", "--architecture", "distributed", "--days", "1",
                        "--out", str(out)], env=ros_env(fresh_domain_id()), cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    ident, steps = 720, 144
    assert re.search(rf"^building: finished {ident + steps} of {ident + steps} steps "
                     r"\(lockstep, 4 zones, kappa 0.3\), held 0", p.stdout, re.M), p.stdout
    for z in range(1, 5):
        assert re.search(rf"^/zone_{z:02d}\s+arx\s+{steps}\s", p.stdout, re.M), p.stdout
    assert re.search(rf"^total \(4 zones\)\s+{4 * steps}\s", p.stdout, re.M), p.stdout
    ctrl = ControllerConfig(ident_steps=ident, method="arx")
    exp = identify(CoupledConfig(zones=4, kappa=0.3), ctrl, steps)
    tr = run_controller(exp, "arx", ArchitectureConfig("distributed"), ctrl, steps)
    for z in range(4):
        run = read_run(out / "bag", namespace=f"/zone_{z + 1:02d}")
        np.testing.assert_allclose(run.u[ident:], tr.u[:, z], rtol=0, atol=1e-9)
        np.testing.assert_allclose(run.series(run.y_true)[ident:], tr.y_true[:, z], rtol=0,
                                   atol=1e-9)
