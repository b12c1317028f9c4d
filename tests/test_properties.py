# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Property test (hypothesis) of the controller node's message handlers.

Random floats (NaN, inf, huge, tiny), random lengths, steps and stamps, random /clock jumps and
runtime parameter changes, thousands of messages; every published command is finite and inside the
bounds in force, and no handler raises.
"""
from __future__ import annotations

import math
from typing import Iterator, List, Tuple

import numpy as np
import pytest
from deepc_ros_interfaces.msg import Forecast
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from rosutil import forecast_msg, fresh_domain_id, ros_context
from sensor_msgs.msg import Temperature

from deepc_ros.nodes.controller_node import ControllerNode
from deepc_ros.ros import wire

TINI, TF = 2, 8
IDENT = (1 + 2 + 1) * TINI + 3 * TF + TINI + TF - 1  # the shortest identification allowed
PREFIX = IDENT + TINI + 4  # clean steps first: every example reaches closed-loop control
INT32 = (-2**31, 2**31 - 1)

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
near_float = st.one_of(any_float, st.floats(-60.0, 80.0), st.sampled_from(
    [0.0, -0.0, 5e-324, -5e-324, 1e-308, 1.7976931348623157e308, -1.7976931348623157e308]))
stamp = st.tuples(st.integers(*INT32), st.integers(0, 999_999_999))


def stamp_of(k: int) -> Tuple[int, int]:
    return wire.step_stamp(k)


@st.composite
def step_ref(draw) -> Tuple[str, object]:
    """Which step a message claims: relative to the current one, or any stamp at all."""
    kind = draw(st.sampled_from(["now", "now", "now", "prev", "next", "far", "raw"]))
    if kind == "raw":
        return "raw", draw(stamp)
    offset = {"now": 0, "prev": -draw(st.integers(1, 5)), "next": draw(st.integers(1, 3)),
              "far": draw(st.integers(-10**6, 10**6))}[kind]
    return "rel", offset


@st.composite
def event(draw) -> tuple:
    what = draw(st.sampled_from(["step"] * 6 + ["temperature"] * 3 + ["forecast"] * 3
                                + ["clock", "param", "skip", "solver"]))
    if what == "step":  # a well-formed step
        return ("step", draw(st.booleans()), draw(st.floats(-1.0, 1.0)))
    if what == "skip":  # steps the controller never hears of (the plant moved on)
        return ("skip", draw(st.integers(1, 16)))
    if what == "solver":  # the next solves fail
        return ("solver", draw(st.integers(1, 10)))
    if what == "temperature":
        return ("temperature", draw(step_ref()), draw(near_float))
    if what == "forecast":
        n_amb = draw(st.sampled_from([TF, TF, TF, 0, 1, TF - 1, TF + 1, 2 * TF]))
        n_sol = draw(st.sampled_from([n_amb, n_amb, n_amb, 0, n_amb + 1]))
        ambient = draw(st.lists(near_float, min_size=n_amb, max_size=n_amb))
        solar = draw(st.lists(near_float, min_size=n_sol, max_size=n_sol))
        step_s = draw(st.sampled_from([600.0, 600.0, 600.0, 3600.0, 0.0, math.nan]))
        # first_step: the stamp's step, or one that contradicts it (any uint64)
        first = draw(st.one_of(st.just(None), st.just(None), st.integers(0, 2**64 - 1)))
        return ("forecast", draw(step_ref()), ambient, solar, step_s, first)
    if what == "clock":
        return ("clock", draw(st.one_of(step_ref(), st.just(("rel", -10**5)))))
    name = draw(st.sampled_from(["u_min", "u_max", "method", "tf", "tini"]))
    value = draw(st.one_of(near_float, st.integers(-10, 1000),
                           st.sampled_from(["arx", "op", "bl", "iv", "mpc", ""])))
    return ("param", name, value)


class Driver:

    def __init__(self, node: ControllerNode) -> None:
        self.node = node
        self.k = 0
        self.published: List[Tuple[float, float, float]] = []
        rng = np.random.default_rng(0)
        # Plausible weather (solar >= 0: a negative one is rejected as outside the physical range).
        self.forecast_rows = np.abs(5.0 + rng.normal(size=(4096, 2)) * [3.0, 100.0])
        node._pub_u.publish = lambda msg: self.published.append(  # type: ignore
            (msg.power_w, node.ctrl.u_min, node.ctrl.u_max))
        self.failing_solves = 0

    def break_solvers(self) -> None:
        """From now on ``failing_solves`` solves fail (a status other than solved, NaN x)."""
        from deepc_ros.control.qp import QPSolution

        for qp in self.node.ctrl._qps.values():
            real = qp.solve

            def solve(p, r, warm_u=None, real=real):
                if self.failing_solves > 0:
                    self.failing_solves -= 1
                    nan = np.full(len(r), np.nan)
                    return QPSolution(nan, nan, "primal infeasible", False, 1, 0.0)
                return real(p, r, warm_u)

            qp.solve = solve

    def resolve(self, ref: Tuple[str, object]) -> Tuple[int, int]:
        kind, value = ref
        if kind == "raw":
            return value  # type: ignore[return-value]
        k = max(0, self.k + int(value))  # type: ignore[arg-type]
        return stamp_of(k)

    def clock(self, sec: int, nanosec: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, nanosec
        self.node._on_clock(msg)

    def temperature(self, sec: int, nanosec: int, y: float) -> None:
        msg = Temperature()
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.temperature = y
        self.node._on_temperature(msg)

    def forecast(self, k: int, data: np.ndarray) -> Forecast:
        return forecast_msg(k, data)

    def good_step(self, y_offset: float = 0.0) -> None:
        k = self.k
        self.clock(*stamp_of(k))
        self.node._on_forecast(self.forecast(k, self.forecast_rows[k % 4000:k % 4000 + TF]))
        self.temperature(*stamp_of(k), 20.0 + 0.5 * math.sin(k / 20) + y_offset)
        self.k += 1

    def apply(self, ev: tuple) -> None:
        what = ev[0]
        if what == "step":
            self.good_step(ev[2])
        elif what == "skip":
            self.k += ev[1]
        elif what == "solver":
            self.failing_solves = ev[1]
        elif what == "temperature":
            self.temperature(*self.resolve(ev[1]), ev[2])
        elif what == "forecast":
            _, ref, ambient, solar, step_s, first = ev
            sec, nanosec = self.resolve(ref)
            k = wire.step_of_stamp(sec, nanosec)
            msg = Forecast(step_s=step_s, ambient_degc=[float(v) for v in ambient],
                           solar_w_m2=[float(v) for v in solar])
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.first_step = first if first is not None else (k if k is not None else 0)
            self.node._on_forecast(msg)
        elif what == "clock":
            self.clock(*self.resolve(ev[1]))
        else:
            _, name, value = ev
            self.node.set_parameters([Parameter(name, value=value)])


@pytest.fixture(scope="module")
def context() -> Iterator[object]:
    with ros_context(fresh_domain_id()) as ctx:
        yield ctx


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                 HealthCheck.data_too_large])
@given(events=st.lists(event(), min_size=100, max_size=200))
def test_message_handlers_never_raise_and_commands_stay_finite_and_in_bounds(
        context: object, events: List[tuple]) -> None:
    node = ControllerNode(context=context, parameter_overrides=[
        Parameter("ident_steps", value=IDENT), Parameter("tini", value=TINI),
        Parameter("tf", value=TF), Parameter("method", value="iv")])
    try:
        drv = Driver(node)
        for _ in range(PREFIX):
            drv.good_step()
        assert node.ctrl.phase == "control"
        drv.break_solvers()
        for ev in events:
            drv.apply(ev)  # must not raise
        before = len(drv.published)
        for _ in range(TINI + 2):  # and the loop is still alive afterwards
            drv.good_step()
        assert len(drv.published) > before, "the loop did not recover"
        assert node.errors == 0, "a step failed inside the node"
        assert drv.published, "no command at all"
        for u, lo, hi in drv.published:
            assert math.isfinite(u) and lo <= u <= hi, (u, lo, hi)
        assert node.last_k >= 0
    finally:
        node.destroy_node()
