# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The controller node's fault handling, its callbacks called in this process (no other node).

What each bad message does to the published command and status, runtime parameters rejected with a
reason, a plant restart seen on /clock; and every node refusing a bad params file.
"""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Iterator, List

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from rosutil import capture_status, forecast_msg, fresh_domain_id, ros_context, ros_env
from sensor_msgs.msg import Temperature

from deepc_ros.config import PlantConfig
from deepc_ros.nodes.controller_node import ControllerNode
from deepc_ros.ros import wire
from deepc_ros.sim.building import BuildingPlant

IDENT = 221
ROOT = Path(__file__).resolve().parents[1]


PLANT_GIDS = {wire.CLOCK: bytes(16 * [1]), wire.FORECAST: bytes(16 * [2]),
              wire.ZONE_TEMPERATURE: bytes(16 * [3])}


class Harness:
    """A controller node fed from a simulated plant through its message callbacks."""

    def __init__(self, node: ControllerNode, seed: int = 0) -> None:
        self.node = node
        self.plant = BuildingPlant(PlantConfig(seed=seed), IDENT + 400, horizon=48)
        self.commands: List[float] = []
        self.status: List[dict] = []
        node._pub_u.publish = lambda msg: self.commands.append(msg.power_w)  # type: ignore
        capture_status(node, self.status)
        # The messages come from the paired plant's publishers (one endpoint id per topic, as
        # the middleware gives them), with their sequence numbers.
        node._paired.update(PLANT_GIDS.values())
        self._sequence = dict.fromkeys(PLANT_GIDS, 0)

    def info(self, topic: str) -> dict:
        """The message info of the plant's next message on ``topic``."""
        self._sequence[topic] += 1
        return {"publisher_gid": {"data": PLANT_GIDS[topic]},
                "publication_sequence_number": self._sequence[topic]}

    def clock(self, k: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = wire.step_stamp(k)
        self.node._on_clock(msg, self.info(wire.CLOCK))

    def step(self, temperature=None, forecast=None, advance: bool = True) -> int:
        """Publish the plant's step, with the given replacements; apply what came back."""
        obs = self.plant.observe()
        n = len(self.commands)
        self.clock(obs.k)
        self.node._on_forecast(forecast if forecast is not None
                               else forecast_msg(obs.k, obs.forecast), self.info(wire.FORECAST))
        self.node._on_temperature(temperature if temperature is not None
                                  else temperature_msg(obs.k, obs.y_measured),
                                  self.info(wire.ZONE_TEMPERATURE))
        answered = len(self.commands) - n
        if advance:
            self.plant.step(self.commands[-1] if answered else self.plant_u())
        return answered

    def plant_u(self) -> float:
        return self.commands[-1] if self.commands else 300.0

    def run(self, steps: int) -> None:
        for _ in range(steps):
            assert self.step() == 1

    @property
    def k(self) -> int:
        return self.plant.k


def temperature_msg(k: int, y: float, nanosec_offset: int = 0) -> Temperature:
    msg = Temperature()
    msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)
    msg.header.stamp.nanosec += nanosec_offset
    msg.header.frame_id = "zone"
    msg.temperature = y
    return msg


@pytest.fixture
def harness() -> Iterator[Harness]:
    with ros_context(fresh_domain_id()) as context:
        node = ControllerNode(context=context, parameter_overrides=[
            Parameter("ident_steps", value=IDENT), Parameter("method", value="arx")])
        try:
            yield Harness(node)
        finally:
            node.destroy_node()


def assert_commands_ok(h: Harness) -> None:
    assert all(math.isfinite(u) and 0.0 <= u <= 600.0 for u in h.commands)


def test_bad_temperatures_are_rejected_counted_and_substituted(harness: Harness) -> None:
    h = harness
    h.run(IDENT + 10)
    k0 = h.k
    for bad in (float("nan"), float("inf"), 95.0, -60.0):
        assert h.step(temperature=temperature_msg(h.k, bad)) == 1  # the step still runs
        s = h.status[-1]
        assert s["substituted"] and s["phase"] == "control" and s["k"] == h.k - 1
    obs_k = h.k
    assert h.step(temperature=temperature_msg(obs_k, 20.0, nanosec_offset=5)) == 1  # off grid
    s = h.status[-1]
    assert s["k"] == obs_k and s["substituted"]
    assert s["rejected_temperatures"] == 5 and s["substituted_temperatures"] == 5
    assert s["bad_messages"] == 5 and s["failed_steps"] == 0
    h.run(5)
    assert not h.status[-1]["substituted"] and h.status[-1]["k"] == k0 + 9
    assert_commands_ok(h)


def test_bad_forecasts_are_rejected_counted_and_replaced_by_the_last_one_shifted(
        harness: Harness) -> None:
    h = harness
    h.run(IDENT + 10)
    good = lambda: h.plant.observe().forecast  # noqa: E731
    short = forecast_msg(h.k, good()[:47])
    assert h.step(forecast=short) == 1
    uneven = forecast_msg(h.k, good())
    uneven.ambient_degc = uneven.ambient_degc[:47]
    assert h.step(forecast=uneven) == 1
    hourly = forecast_msg(h.k, good(), step_s=3600.0)  # not one value per step
    assert h.step(forecast=hourly) == 1
    nan = good()
    nan[10, 1] = np.nan
    assert h.step(forecast=forecast_msg(h.k, nan)) == 1
    empty = forecast_msg(h.k, np.zeros((0, 2)))
    assert h.step(forecast=empty) == 1
    s = h.status[-1]
    assert s["forecast_substituted"] and s["rejected_forecasts"] == 5
    assert s["substituted_forecasts"] == 5 and s["phase"] == "control"
    h.run(3)
    assert not h.status[-1]["forecast_substituted"]
    assert_commands_ok(h)


def test_duplicates_out_of_order_and_stale_messages_are_ignored(harness: Harness) -> None:
    h = harness
    h.run(IDENT + 10)
    k = h.k - 1
    obs = h.plant.observe()
    n = len(h.commands)
    h.node._on_temperature(temperature_msg(k, 21.0))  # a second message for a step run
    h.node._on_forecast(forecast_msg(k - 3, obs.forecast))  # again, for an earlier one
    assert len(h.commands) == n
    s_before = h.status[-1]
    h.run(1)
    s = h.status[-1]
    assert s["duplicates"] == s_before["duplicates"] + 2 and s["out_of_order"] == 0
    assert s["k"] == k + 1 and s["skipped"] == 0
    # a step whose measurement never comes: the plant holds (no command), then the next step
    obs = h.plant.observe()
    h.clock(obs.k)
    h.node._on_forecast(forecast_msg(obs.k, obs.forecast))
    held = h.commands[-1]
    h.plant.step(held)
    h.run(1)
    s = h.status[-1]
    assert s["skipped"] == 1 and s["filled"] == 1 and s["skipped_steps"] == 1
    assert s["phase"] == "control" and not s["restarted"]
    # its late measurement is out of order now: never used
    n = len(h.commands)
    h.node._on_temperature(temperature_msg(obs.k, 20.0))
    assert h.node.sync.counts.out_of_order == 1 and len(h.commands) == n
    assert abs(h.commands[-1] - held) < 150.0  # resynchronised, no jump to a bound
    assert_commands_ok(h)


def test_plant_restart_seen_on_clock_restarts_the_history(harness: Harness) -> None:
    h = harness
    h.run(IDENT + 10)
    model = h.node.ctrl.model
    h.plant = BuildingPlant(PlantConfig(seed=7), 200, horizon=48)  # a new plant from step 0
    before = len(h.status)
    h.run(20)
    s = h.status[before:]
    assert [st["k"] for st in s] == list(range(20))
    assert s[0]["restarted"] and s[-1]["time_jumps"] == 1 and s[-1]["history_restarts"] == 1
    assert [st["phase"] for st in s[:6]] == ["warmup"] * 6
    assert {st["phase"] for st in s[6:]} == {"control"}
    assert h.node.ctrl.model is model  # not identified again
    assert np.all(np.isfinite(s[-1]["u_plan"] + s[-1]["y_plan"]))  # no NaN
    assert_commands_ok(h)


def test_runtime_parameters_rejected_with_value_and_range(harness: Harness) -> None:
    h = harness
    node = h.node
    h.run(IDENT + 8)

    def reject(name: str, value, *fragments: str) -> None:
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, (name, value)
        for fragment in fragments:
            assert fragment in result.reason, result.reason

    reject("method", "mpc", "unknown method 'mpc'", "expected one of arx, op, bl, iv")
    reject("u_min", 700.0, "u_min=700.0, u_max=600.0 reversed", "expected u_min < u_max")
    reject("u_max", 900.0, "[0.0, 900.0] W outside the hardware range [0, 600.0] W")
    reject("u_min", -5.0, "[-5.0, 600.0] W outside the hardware range")
    reject("u_max", float("nan"), "u_max=nan", "finite number of W in [0, 600]")
    reject("u_max", "high", "u_max='high'", "in [0, 600]")
    reject("tf", 24, "tf=24 rejected", "read-only while the controller runs", "tini=6, tf=48")
    reject("tini", 3, "tini=3 rejected")
    reject("lam", 5.0, "read-only")
    assert (node.ctrl.u_min, node.ctrl.u_max, node.ctrl.method) == (0.0, 600.0, "arx")
    assert node.get_parameter("tf").value == 48 and node.get_parameter("u_max").value == 600.0
    # a valid change holds from the next step
    assert node.set_parameters([Parameter("u_max", value=120.0)])[0].successful
    h.run(3)
    assert all(u <= 120.0 for u in h.commands[-3:])
    assert all(max(st["u_plan"]) <= 120.0 for st in h.status[-3:])


# --------------------------------------------------------------------------------------------
# Row 12: config YAML with an unknown key, a wrong type, or a missing file
# --------------------------------------------------------------------------------------------

NODES = {"controller": "deepc_ros.nodes.controller_node", "plant": "deepc_ros.nodes.plant_node",
         "recorder": "deepc_ros.nodes.recorder_node"}


def write_params(path: Path, body: str) -> Path:
    path.write_text("/**:\n  ros__parameters:\n" + body)
    return path


def test_every_node_refuses_a_bad_params_file_naming_key_type_and_file(tmp_path: Path) -> None:
    env = ros_env(fresh_domain_id())
    cases = []  # (node, args, fragments expected in stderr)
    missing = tmp_path / "nope.yaml"
    for name in NODES:
        cases.append((name, ["--params-file", str(missing)],
                      [f"{name}: params file '{missing}' not found"]))
    unknown = write_params(tmp_path / "unknown.yaml", "    tinni: 3\n")
    cases.append(("controller", ["--params-file", str(ROOT / "config/controller.yaml"),
                                 "--params-file", str(unknown)],
                  [f"params file '{unknown}'", "unknown key 'tinni'", "did you mean 'tini'?"]))
    plant_unknown = write_params(tmp_path / "plant_unknown.yaml", "    n_step: 10\n")
    cases.append(("plant", ["--params-file", str(plant_unknown)],
                  [f"params file '{plant_unknown}'", "unknown key 'n_step'", "'n_steps'"]))
    rec_unknown = write_params(tmp_path / "rec_unknown.yaml",
                               f"    out: {tmp_path / 'never'}\n    flush_intervall: 1.0\n")
    cases.append(("recorder", ["--params-file", str(rec_unknown)],
                  [f"params file '{rec_unknown}'", "unknown key 'flush_intervall'"]))
    wrong = write_params(tmp_path / "wrong.yaml", "    tini: six\n")
    cases.append(("controller", ["--params-file", str(wrong)],
                  [f"params file '{wrong}'", "key 'tini' has 'six' of type str; expected int"]))
    wrong_float = write_params(tmp_path / "wrong_float.yaml", "    lam: big\n")
    cases.append(("controller", ["--params-file", str(ROOT / "config/controller.yaml"),
                                 "--params-file", str(wrong_float)],
                  [f"params file '{wrong_float}'",
                   "key 'lam' has 'big' of type str; expected float"]))
    plant_wrong = write_params(tmp_path / "plant_wrong.yaml", "    n_steps: many\n")
    cases.append(("plant", ["--params-file", str(plant_wrong)],
                  [f"params file '{plant_wrong}'",
                   "key 'n_steps' has 'many' of type str; expected int"]))
    rec_wrong = write_params(tmp_path / "rec_wrong.yaml",
                             f"    out: {tmp_path / 'never2'}\n    chunk_size: large\n")
    cases.append(("recorder", ["--params-file", str(rec_wrong)],
                  [f"params file '{rec_wrong}'",
                   "key 'chunk_size' has 'large' of type str; expected int"]))
    cli = ("controller", ["-p", "u_maxx:=3.0"], ["the command line", "unknown key 'u_maxx'"])
    cases.append(cli)
    procs = [(name, fragments, subprocess.Popen(
        [sys.executable, "-m", NODES[name], "--ros-args", *args], env=env, cwd=tmp_path,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
             for name, args, fragments in cases]
    for name, fragments, proc in procs:
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 2, (name, fragments, out, err)
        for fragment in fragments:
            assert fragment in err, (fragment, err)
        assert "Traceback" not in err, err
    assert not (tmp_path / "never").exists() and not (tmp_path / "never2").exists()
