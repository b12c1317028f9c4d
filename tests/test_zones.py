# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Many zones: namespaces, seeds and methods per zone; zones do not interfere.

* the per-zone rule and its params file (no ROS);
* ``scripts/run_demo.sh --zones 4 --days 1`` (separate processes, the acceptance command): the KPI
  table has a row per zone and the total, and every zone's recorded trajectory equals its own
  single-zone run with the same seeds (``run_closed_loop``, the in-process loop that the
  single-zone ROS run equals to 1e-9 in test_nodes.py), to 1e-9;
* ``zones_node`` (two zones composed in one process, one executor): the same equality, with the
  method of one zone swapped at run time through its parameter service while the other runs on
  untouched.
"""
from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path
from typing import Callable, Dict, Optional

import numpy as np
import pytest
import yaml
from rosutil import fresh_domain_id, ros_context, ros_env, start_recorder

from deepc_ros.bags.bagfile import BagReader
from deepc_ros.bags.kpi import bag_kpis, bag_namespaces, zones_kpis
from deepc_ros.bags.recorded import read_run
from deepc_ros.config import STEPS_PER_DAY, ConfigError, PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.ros.zones import ZoneSpec, zone_specs, zones_params
from deepc_ros.sim.loop import run_closed_loop

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
ZONE_TOPICS = ("clock", "disturbance", "forecast", "zone_temperature", "zone_temperature_true",
               "heating_power", "reference", "planned_output", "planned_input", "status")


# --------------------------------------------------------------------------------------------
# The rule (no ROS)
# --------------------------------------------------------------------------------------------

def test_zone_specs_rule_and_params_file() -> None:
    specs = zone_specs(5)
    assert [z.namespace for z in specs] == [f"/zone_0{i}" for i in range(1, 6)]
    assert [z.seed for z in specs] == [0, 1, 2, 3, 4]
    assert [z.excitation_seed for z in specs] == [1, 2, 3, 4, 5]
    # The default schedule rotated: on each day the four methods run side by side.
    assert specs[0].schedule == ("arx", "op", "bl", "iv")
    assert specs[1].schedule == ("op", "bl", "iv", "arx")
    assert specs[4].schedule == specs[0].schedule
    assert [z.method for z in specs[:4]] == ["arx", "op", "bl", "iv"]
    assert specs[2].remaps() == ["-r", "__ns:=/zone_03", "-r", "/clock:=/zone_03/clock"]
    fixed = zone_specs(3, zone_methods=["bl", "iv"], seed=10, excitation_seed=20)
    assert [(z.method, z.schedule, z.seed, z.excitation_seed) for z in fixed] == [
        ("bl", (), 10, 20), ("iv", (), 11, 21), ("bl", (), 12, 22)]
    doc = zones_params(specs[:2])
    assert doc["/zone_02/plant"]["ros__parameters"] == {"seed": 1, "zone": "zone_02", "size": 1.0}
    sized = zone_specs(3, zone_sizes=[1.0, 0.8])
    assert [z.size for z in sized] == [1.0, 0.8, 1.0]
    assert zones_params(sized)["/zone_02/plant"]["ros__parameters"]["size"] == 0.8
    assert doc["/zone_02/controller"]["ros__parameters"] == {
        "excitation_seed": 2, "method": "op", "schedule": "op,bl,iv,arx"}


@pytest.mark.parametrize("kwargs, message", [
    ({"n": 0}, "zones=0: expected a whole number in 1..99"),
    ({"n": 100}, "zones=100"),
    ({"n": 2, "method": "mpc"}, "unknown method 'mpc'"),
    ({"n": 2, "zone_methods": ["arx", "xx"]}, "unknown method 'xx'"),
    ({"n": 2, "method": "op", "zone_methods": ["arx"]}, "not both"),
    ({"n": 2, "zone_sizes": [1.0, 0.0]}, "zone size 0: expected a factor in [0.1, 10]"),
])
def test_zone_specs_reject_bad_input(kwargs: dict, message: str) -> None:
    n = kwargs.pop("n")
    with pytest.raises(ConfigError, match=re.escape(message)):
        zone_specs(n, **kwargs)


@pytest.mark.parametrize("key, node, matches", [
    ("/**", "/plant", True), ("/**", "/zone_01/plant", True),
    ("/zone_01/plant", "/zone_01/plant", True), ("/zone_01/plant", "/zone_02/plant", False),
    ("/*/plant", "/zone_01/plant", True), ("/*/plant", "/plant", False),
    ("plant", "/plant", True), ("plant", "/zone_01/plant", False),
    ("/zone_*/plant", "/zone_07/plant", True), ("/**/plant", "/a/b/plant", True),
    ("/**/plant", "/a/controller", False),
])
def test_params_file_sections_select_nodes_like_rcl(key: str, node: str, matches: bool) -> None:
    from deepc_ros.ros.params import node_key_matches

    assert node_key_matches(key, node) is matches


def test_zones_cli_writes_the_params_file(tmp_path: Path) -> None:
    out = tmp_path / "zones.yaml"
    proc = subprocess.run([str(ROOT / ".venv" / "bin" / "deepc-ros"), "zones", "3", "--out",
                           str(out), "--zone-methods", "iv"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert yaml.safe_load(out.read_text()) == zones_params(zone_specs(3, zone_methods=["iv"]))
    assert re.search(r"^zone_03\s+2\s+3\s+1\s+iv$", proc.stdout, re.M), proc.stdout
    bad = subprocess.run([str(ROOT / ".venv" / "bin" / "deepc-ros"), "zones", "0", "--out",
                          str(tmp_path / "x.yaml")], capture_output=True, text=True)
    assert bad.returncode == 2 and "zones=0: expected a whole number" in bad.stderr


def test_scaled_zone_is_the_building_with_heating_power_divided_by_its_size() -> None:
    from deepc_ros.sim.building import BuildingPlant

    size = 2.5
    big = BuildingPlant(PlantConfig(size=size, initial_input=300.0 * size), 50)
    ref = BuildingPlant(PlantConfig(), 50)
    u = np.random.default_rng(3).uniform(0, 600, 50)
    for k in range(50):
        assert abs(big.observe().y_true - ref.observe().y_true) < 1e-9
        big.step(u[k] * size)
        ref.step(u[k])
    # ... and the same power heats the bigger zone less (it is not the same plant).
    a, b = BuildingPlant(PlantConfig(size=size), 50), BuildingPlant(PlantConfig(), 50)
    for _ in range(30):
        a.step(600.0), b.step(600.0)
    assert b.y_true - a.y_true > 1.0
    with pytest.raises(ConfigError, match=r"size=0: expected a zone size factor in \[0.1, 10\]"):
        PlantConfig(size=0)


# --------------------------------------------------------------------------------------------
# The reference: one zone alone, in process
# --------------------------------------------------------------------------------------------

def single_zone_run(spec: ZoneSpec, ident: int, control_steps: int,
                    schedule: Optional[Callable[[int], Optional[str]]] = None):
    """The zone's own single-zone run: its seeds, its first method and its schedule."""
    plant = PlantConfig(seed=spec.seed, zone=spec.name, size=spec.size)
    ctrl = ControllerConfig(ident_steps=ident, excitation_seed=spec.excitation_seed,
                            method=spec.method)
    if schedule is None and spec.schedule:
        def schedule(k: int) -> Optional[str]:
            if k < ident:
                return None
            return spec.schedule[((k - ident) // STEPS_PER_DAY) % len(spec.schedule)]
    ref, _ = run_closed_loop(plant, ctrl, control_steps, schedule=schedule)
    return ref


def assert_zone_equals(bag: Path, spec: ZoneSpec, ref, n_steps: int) -> None:
    run = read_run(bag, namespace=spec.namespace)
    assert list(run.k) == list(range(n_steps)), f"{spec.name}: steps {run.k[:3]}..{run.k[-3:]}"
    np.testing.assert_allclose(run.series(run.y_true), ref.y_true, rtol=0, atol=1e-9,
                               err_msg=f"{spec.name}: true zone temperature")
    np.testing.assert_allclose(run.u, ref.u, rtol=0, atol=1e-9, err_msg=f"{spec.name}: input")
    assert run.method == list(ref.method), spec.name
    assert not any(run.held.values()), f"{spec.name}: held steps"


# --------------------------------------------------------------------------------------------
# The acceptance command: four zones as separate processes
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def four_zones(tmp_path_factory: pytest.TempPathFactory):
    """``scripts/run_demo.sh --zones 4 --days 1``, run once for the tests of this module."""
    tmp = tmp_path_factory.mktemp("four_zones")
    out = tmp / "demo"
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_demo.sh"), "--zones", "4",
                           "--days", "1", "--out", str(out)],
                          env=ros_env(fresh_domain_id()), cwd=tmp, capture_output=True,
                          text=True, timeout=240)
    return proc, out


def test_run_demo_four_zones_each_equals_its_single_zone_run(four_zones) -> None:
    ident, days, zones = 720, 1, 4
    proc, out = four_zones
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # The KPI table: one row per zone with its first method, then the total.
    specs = zone_specs(zones)
    for z in specs:
        assert re.search(rf"^{z.namespace}\s+{z.method}\s+144\s+126\s", proc.stdout, re.M), \
            proc.stdout
    assert re.search(r"^total \(4 zones\)\s+576\s+504\s", proc.stdout, re.M), proc.stdout
    ps = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True).stdout
    assert str(out) not in ps  # no node left running

    bag = out / "bag"
    reader = BagReader(bag)
    for z in specs:
        for topic in ZONE_TOPICS:
            assert f"{z.namespace}/{topic}" in reader.topics, (z.name, topic)
    assert "/clock" not in reader.topics  # every zone on its own clock
    assert bag_namespaces(bag) == [z.namespace for z in specs]

    n_steps = ident + days * STEPS_PER_DAY
    refs = {}
    for z in specs:
        refs[z.name] = single_zone_run(z, ident, days * STEPS_PER_DAY)
        assert_zone_equals(bag, z, refs[z.name], n_steps)
    # The zones really differ (their own seeds and methods), so equality is not trivial.
    a, b = refs["zone_01"], refs["zone_02"]
    assert np.max(np.abs(a.y_true - b.y_true)) > 0.05 and np.max(np.abs(a.u - b.u)) > 10

    # The total row pools the zones' evaluated samples: recompute it independently.
    runs = {z.namespace: read_run(bag, namespace=z.namespace) for z in specs}
    total = zones_kpis(runs)["total"]
    errors = []
    for z in specs:
        ref = refs[z.name]
        sl = slice(ident + 18, None)  # the first 3 h after identification are not evaluated
        errors.append(ref.y_true[sl] - ref.reference[sl])
    pooled = np.concatenate(errors)
    assert total["evaluated_steps"] == pooled.size == 4 * 126
    assert abs(total["rmse"] - float(np.sqrt(np.mean(pooled ** 2)))) < 1e-12
    per_zone = [bag_kpis(runs[z.namespace])["closed_loop"]["smoothness"] for z in specs]
    assert abs(total["smoothness"] - float(np.mean(per_zone))) < 1e-12


def test_controller_in_a_zone_identifies_from_its_own_run_of_a_multizone_bag(four_zones) -> None:
    from rclpy.parameter import Parameter

    from deepc_ros.nodes.controller_node import ControllerNode

    proc, out = four_zones
    assert proc.returncode == 0, proc.stdout + proc.stderr
    bag = out / "bag"
    spec = zone_specs(4)[2]
    _, online = run_closed_loop(PlantConfig(seed=spec.seed, zone=spec.name),
                                ControllerConfig(excitation_seed=spec.excitation_seed), 1)
    with ros_context(fresh_domain_id()) as context:
        node = ControllerNode(context=context, namespace=spec.namespace,
                              parameter_overrides=[Parameter("ident_bag", value=str(bag))])
        try:
            assert node.ctrl.model.blocks.digest() == online.model.blocks.digest()
            assert node.ctrl.model.data.T == 720
        finally:
            node.destroy_node()
        for namespace in ("/zone_07", "/"):
            with pytest.raises(ConfigError, match=re.escape(
                    f"no run of namespace {namespace} in it (it holds /zone_01, /zone_02, "
                    "/zone_03, /zone_04)")):
                ControllerNode(context=context, namespace=namespace,
                               parameter_overrides=[Parameter("ident_bag", value=str(bag))])


# --------------------------------------------------------------------------------------------
# Composed: two zones in one process, one zone's method swapped at run time
# --------------------------------------------------------------------------------------------

def test_composed_zones_equal_single_zone_runs_with_a_runtime_swap_in_one_zone(
        tmp_path: Path) -> None:
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from deepc_ros_interfaces.msg import ControllerStatus

    ident, days = 221, 2
    n_steps = ident + days * STEPS_PER_DAY
    specs = zone_specs(2, zone_methods=["arx", "op"], zone_sizes=[1.0, 0.8])  # zone_02 smaller
    zones_file = tmp_path / "zones.yaml"
    zones_file.write_text(yaml.safe_dump(zones_params(specs)))
    domain = fresh_domain_id()
    env = ros_env(domain)
    logs = tmp_path / "logs"
    logs.mkdir()
    bag = tmp_path / "bag"
    recorder = start_recorder(bag, None, env, logs)
    composed = subprocess.Popen(
        [str(ROOT / ".venv" / "bin" / "zones_node"), "--zones", "2",
         "--plant-params", str(CONFIG / "plant.yaml"),
         "--controller-params", str(CONFIG / "controller.yaml"), "--zones-params", str(zones_file),
         "--plant-set", f"n_steps:={n_steps}", "--plant-set", "wait_for_nodes:=[recorder]",
         "--plant-set", "startup_timeout:=60.0", "--plant-set", "command_timeout:=30.0",
         "--controller-set", f"ident_steps:={ident}"],
        env=env, stdout=open(logs / "zones.out", "w"), stderr=open(logs / "zones.err", "w"))
    try:
        with ros_context(domain) as context:
            node = rclpy.create_node("swapper", context=context)
            executor = rclpy.executors.SingleThreadedExecutor(context=context)
            executor.add_node(node)
            seen: Dict[str, int] = {"k": -1}
            node.create_subscription(ControllerStatus, "/zone_02/status",
                                     lambda m: seen.__setitem__("k", m.step), 100)
            client = AsyncParameterClient(node, "/zone_02/controller")
            deadline = time.monotonic() + 90
            while not client.services_are_ready() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            assert client.services_are_ready(), "zone_02 controller's parameter services"
            # Swap zone_02 to BL a little into its closed loop (after its QPs are built).
            while seen["k"] < ident + 20 and composed.poll() is None:
                assert time.monotonic() < deadline, f"zone_02 at step {seen['k']}"
                executor.spin_once(timeout_sec=0.05)
            # A service's reply can be lost while its writer has not yet matched this client's
            # reader (ready means the request side): asked again, the same value is no change.
            for _ in range(3):
                future = client.set_parameters([Parameter("method", Parameter.Type.STRING,
                                                          "bl")])
                executor.spin_until_future_complete(future, timeout_sec=10)
                if future.done():
                    break
            assert future.done() and future.result().results[0].successful
            node.destroy_node()
        assert composed.wait(timeout=120) == 0, (logs / "zones.err").read_text()
    finally:
        if composed.poll() is None:
            composed.kill()
        recorder.stop()
    out = (logs / "zones.out").read_text()
    assert "zones_node: 2 plants and 2 controllers" in out
    assert re.search(rf"^zone_02/plant: finished {n_steps} of {n_steps} steps \(lockstep\), "
                     r"held 0", out, re.M), out

    # zone_01 ran untouched; zone_02 switched at the step the bag shows, and nowhere else.
    assert_zone_equals(bag, specs[0], single_zone_run(specs[0], ident, days * STEPS_PER_DAY),
                       n_steps)
    run2 = read_run(bag, namespace="/zone_02")
    methods = run2.method
    k_swap = methods.index("bl")
    assert ident + 20 <= k_swap < n_steps - 10, k_swap  # during the closed loop, not at its end
    assert set(methods[ident:k_swap]) == {"op"} and set(methods[k_swap:]) == {"bl"}
    ref2 = single_zone_run(specs[1], ident, days * STEPS_PER_DAY,
                           schedule=lambda k: "bl" if k >= k_swap else None)
    assert_zone_equals(bag, specs[1], ref2, n_steps)


def test_zones_node_refuses_bad_options_naming_them(tmp_path: Path) -> None:
    exe = str(ROOT / ".venv" / "bin" / "zones_node")
    env = ros_env(fresh_domain_id())
    cases = [
        (["--zones", "0"], "--zones 0 --first-zone 1: expected zones 1..99"),
        (["--zones", "2", "--zones-params", str(tmp_path / "missing.yaml")],
         f"params file '{tmp_path / 'missing.yaml'}' not found"),
        (["--zones", "2", "--plant-set", "n_steps=5"], "'n_steps=5': expected KEY:=VALUE"),
        (["--zones", "1", "--ros-args", "-p", "seed:=3"], "-p after --ros-args would reach"),
        (["--zones", "2", "--plant-params", str(CONFIG / "plant.yaml"), "--plant-set",
          "n_stepz:=5"], "/zone_01/plant: the command line: unknown key 'n_stepz' for node "
                         "plant; did you mean 'n_steps'?"),
    ]
    # A bad value in one zone's section is that zone's, never another zone's (nor hidden by it).
    bad = tmp_path / "zones.yaml"
    for zone in (1, 2):
        cases.append((["--zones", "2", "--plant-params", str(CONFIG / "plant.yaml"),
                       "--zones-params", str(bad)],
                      f"/zone_0{zone}/plant: params file '{bad}': key 'size' has 'big' of type "
                      "str; expected float"))
    for args, message in cases:
        if args[-1] == str(bad):  # that zone's section holds the bad value, the other is fine
            zone = int(re.search(r"/zone_0(\d)/plant", message).group(1))
            doc = zones_params(zone_specs(2))
            doc[f"/zone_0{zone}/plant"]["ros__parameters"]["size"] = "big"
            bad.write_text(yaml.safe_dump(doc))
        proc = subprocess.run([exe, *args], env=env, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        assert message in proc.stderr, (args, proc.stderr)
