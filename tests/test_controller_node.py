# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The controller node in this process, its callbacks called directly.

Pairing, bad messages, runtime parameters. No other process; the node's publishers simply have no
subscriber.
"""
from __future__ import annotations

from typing import Iterator, List

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosutil import capture_status, forecast_msg, fresh_domain_id, ros_context
from sensor_msgs.msg import Temperature

from deepc_ros.config import ConfigError, PlantConfig
from deepc_ros.control import methods
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.nodes.controller_node import ControllerNode, parse_schedule, scheduled_method
from deepc_ros.ros import wire
from deepc_ros.sim.building import BuildingPlant

IDENT = 221


@pytest.fixture
def node() -> Iterator[ControllerNode]:
    with ros_context(fresh_domain_id()) as context:
        n = ControllerNode(context=context, parameter_overrides=[
            Parameter("ident_steps", value=IDENT), Parameter("method", value="bl")])
        sent: List[dict] = []
        capture_status(n, sent)
        n.sent = sent  # type: ignore[attr-defined]
        try:
            yield n
        finally:
            n.destroy_node()


def temperature(k: int, y: float) -> Temperature:
    msg = Temperature()
    msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)
    msg.header.frame_id = "zone"
    msg.temperature = y
    return msg


forecast = forecast_msg


def test_pairs_by_step_in_either_order_and_matches_the_core(node: ControllerNode) -> None:
    plant = BuildingPlant(PlantConfig(), IDENT + 20, horizon=48)
    core = ClosedLoopController(ControllerConfig(ident_steps=IDENT, method="bl"))
    for k in range(IDENT + 20):
        obs = plant.observe()
        if k % 2:  # forecast first on odd steps, temperature first on even ones
            node._on_forecast(forecast(k, obs.forecast))
            node._on_temperature(temperature(k, obs.y_measured))
        else:
            node._on_temperature(temperature(k, obs.y_measured))
            node._on_forecast(forecast(k, obs.forecast))
        u = core.step(k, obs.y_measured, obs.forecast)
        assert node.sent[-1]["k"] == k
        assert node.sent[-1]["u"] == u
        plant.step(u)
    assert node.bad_messages == 0 and node.ctrl.model is not None
    assert node._prepared and set(node.ctrl._qps) == set(methods.names())
    assert node.sent[-1]["phase"] == "control" and node.sent[-1]["method"] == "bl"
    assert len(node.sent[-1]["y_plan"]) == 48


def test_bad_messages_are_counted_and_skipped(node: ControllerNode) -> None:
    good = np.zeros((48, 2))
    node._on_temperature(temperature(0, float("nan")))
    off_grid = temperature(0, 20.0)
    off_grid.header.stamp.nanosec = 1
    node._on_temperature(off_grid)
    node._on_forecast(forecast(0, np.zeros((47, 2))))
    bad = forecast(0, good.copy())
    bad.solar_w_m2[3] = float("inf")
    node._on_forecast(bad)
    uneven = forecast(0, good)
    uneven.solar_w_m2 = uneven.solar_w_m2[:47]
    node._on_forecast(uneven)
    assert node.bad_messages == 5 and node.sent == []
    node._on_temperature(temperature(0, 20.0))
    node._on_forecast(forecast(0, good))
    assert [s["k"] for s in node.sent] == [0]
    node._on_temperature(temperature(0, 20.0))  # a step already done
    assert node.bad_messages == 6 and len(node.sent) == 1
    assert node.sent[-1]["bad_messages"] == 5


def test_runtime_parameters_validated_and_applied(node: ControllerNode) -> None:
    result = node.set_parameters([Parameter("method", value="mpc")])[0]
    assert not result.successful
    assert result.reason == ("unknown method 'mpc': expected one of "
                             f"{', '.join(methods.names())}")
    assert node.ctrl.method == "bl" and node.get_parameter("method").value == "bl"
    assert node.set_parameters([Parameter("method", value="iv")])[0].successful
    assert node.ctrl.method == "iv"
    result = node.set_parameters([Parameter("u_min", value=700.0)])[0]
    assert not result.successful and "reversed" in result.reason
    assert (node.ctrl.u_min, node.ctrl.u_max) == (0.0, 600.0)
    assert node.set_parameters([Parameter("u_max", value=500)])[0].successful  # an int is fine
    assert node.ctrl.u_max == 500.0
    result = node.set_parameters([Parameter("tini", value=3)])[0]
    assert not result.successful and "read-only" in result.reason
    result = node.set_parameters([Parameter("method", value=3)])[0]
    assert not result.successful


def test_schedule_switches_on_closed_loop_day_boundaries() -> None:
    schedule = parse_schedule("arx, op,bl,iv")
    assert [scheduled_method(schedule, 300, k) for k in (0, 299)] == [None, None]
    assert [scheduled_method(schedule, 300, 300 + 144 * d) for d in range(5)] == \
        ["arx", "op", "bl", "iv", "arx"]
    assert scheduled_method(schedule, 300, 300 + 143) == "arx"
    assert scheduled_method([], 300, 1000) is None
    with pytest.raises(ConfigError, match="expected one of arx, op, bl, iv"):
        parse_schedule("arx,mpc")


def test_step_stamp_round_trips() -> None:
    for k in (0, 1, 143, 10**6):
        assert wire.step_of_stamp(*wire.step_stamp(k)) == k
    assert wire.step_of_stamp(0, 1) is None


def test_published_messages_carry_step_stamp_and_zone(node: ControllerNode) -> None:
    """Each typed message of a step names that step, its simulated time and the zone."""
    sent = {}
    for name in ("_pub_u", "_pub_ref", "_pub_y_plan", "_pub_u_plan"):
        getattr(node, name).publish = (lambda n: lambda m: sent.__setitem__(n, m))(name)
    plant = BuildingPlant(PlantConfig(), 3, horizon=48)
    for _ in range(3):
        obs = plant.observe()
        node._on_temperature(temperature(obs.k, obs.y_measured))
        node._on_forecast(forecast(obs.k, obs.forecast))
        plant.step(sent["_pub_u"].power_w)
    k = 2
    stamp = wire.step_stamp(k)
    for name, m in sent.items():
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == stamp, name
        assert m.header.frame_id == "zone", name
    assert sent["_pub_u"].step == k and sent["_pub_u"].power_w == node.sent[-1]["u"]
    assert (sent["_pub_y_plan"].first_step, sent["_pub_u_plan"].first_step) == (k + 1, k)
    assert sent["_pub_y_plan"].step_s == 600.0 and len(sent["_pub_u_plan"].values) == 0
    assert node.sent[-1]["k"] == k and node.sent[-1]["phase"] == "identification"


def test_method_weights_at_run_time_are_validated_and_keep_the_method(node: ControllerNode) -> None:
    default = ControllerConfig()
    for name, value, rng in (("reg_lam", -1.0, "(0, inf)"), ("reg_lam", 0.0, "(0, inf)"),
                             ("reg_lam", float("nan"), "(0, inf)"),
                             ("gddpc_beta2", -0.5, "[0, inf)"), ("gddpc_beta3", 0.0, "(0, inf)")):
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful
        assert f"{name}={value!r}" in result.reason and f"expected {rng}" in result.reason
        assert node.ctrl.method == "bl"
        assert getattr(node.ctrl.cfg, name) == getattr(default, name)
    # a bad weight beside a good bound change in one request: nothing changes
    result = node.set_parameters_atomically([Parameter("u_max", value=400.0),
                                             Parameter("reg_lam", value=-2.0)])
    assert not result.successful and node.ctrl.u_max == 600.0
    assert node.set_parameters([Parameter("reg_lam", value=250.0)])[0].successful
    assert node.ctrl.cfg.reg_lam == 250.0 and node.ctrl.method == "bl"
    assert node.set_parameters([Parameter("gddpc_beta3", value=0.5)])[0].successful
    assert node.ctrl.cfg.gddpc_beta3 == 0.5
