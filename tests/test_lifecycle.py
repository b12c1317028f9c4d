# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The controller as a managed (lifecycle) node.

In this process: autostart (the default) gives an active node; a managed one waits
unconfigured; a bad value fails configure with a reason naming it; steps taken in while
inactive are recorded with the held input, so that control resumes exactly as a core
controller told the same samples.

With processes: every transition while a lockstep plant runs, through the standard lifecycle
services (``deepc-ros lifecycle`` and its client), and an invalid transition refused with a
reason.
"""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any, Dict, Iterator, List, Tuple

import pytest
from lockstep import ROOT, controller_args, plant_args, wait_exit
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosutil import (NodeProcess, capture_status, forecast_msg, fresh_domain_id, ros_context,
                     ros_env, subscribe_loop_topics, wait_for)
from sensor_msgs.msg import Temperature

from deepc_ros.config import STEPS_PER_DAY, PlantConfig
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.nodes.common import loop_qos
from deepc_ros.nodes.controller_node import ControllerNode
from deepc_ros.nodes.lifecycle import LifecycleClient
from deepc_ros.ros import wire
from deepc_ros.sim.building import BuildingPlant

IDENT = 221  # the shortest identification for tini 6, tf 48
SUCCESS = TransitionCallbackReturn.SUCCESS


# -- in this process ---------------------------------------------------------------------------

@pytest.fixture
def context() -> Iterator[Any]:
    with ros_context(fresh_domain_id()) as ctx:
        yield ctx


def managed(context: Any, *overrides: Parameter) -> ControllerNode:
    return ControllerNode(context=context, parameter_overrides=[
        Parameter("autostart", value=False), Parameter("ident_steps", value=IDENT),
        Parameter("method", value="op"), *overrides])


def temperature(k: int, y: float) -> Temperature:
    msg = Temperature()
    msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)
    msg.header.frame_id = "zone"
    msg.temperature = y
    return msg


def test_autostart_is_active_and_a_managed_node_waits_unconfigured(context: Any) -> None:
    auto = ControllerNode(context=context, parameter_overrides=[
        Parameter("ident_steps", value=IDENT)])
    try:
        assert auto.lifecycle_state == "active" and auto.ctrl is not None
        assert len(auto.publishers()) == 5
        assert all(p.is_activated for p in auto.publishers())
    finally:
        auto.destroy_node()
    node = managed(context, Parameter("collision_check", value=False))
    try:
        assert node.lifecycle_state == "unconfigured"
        assert node.ctrl is None and node.config is None and node.publishers() == ()
        assert node.summary() == "controller: not configured (state unconfigured)"
        report = node.diagnostic_report()
        assert ("lifecycle_state", "unconfigured") in report.values
        # A runtime parameter set while unconfigured is what the next configure reads.
        assert node.set_parameters([Parameter("method", value="iv")])[0].successful
        assert not node.set_parameters([Parameter("method", value="mpc")])[0].successful
        assert node.trigger_configure() == SUCCESS and node.lifecycle_state == "inactive"
        assert node.ctrl.method == "iv" and node.ctrl.model is None  # identification set up
        assert len(node.publishers()) == 5 and not any(p.is_activated for p in node.publishers())
        assert node.trigger_cleanup() == SUCCESS and node.lifecycle_state == "unconfigured"
        assert node.ctrl is None and node.publishers() == ()
        assert node.trigger_shutdown() == SUCCESS and node.finalized
    finally:
        node.destroy_node()


def test_a_failed_configure_names_the_bad_value_and_stays_unconfigured(
        context: Any, tmp_path: Path) -> None:
    missing = tmp_path / "no_bag"
    node = managed(context, Parameter("ident_bag", value=str(missing)))
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert node.lifecycle_state == "unconfigured" and node.ctrl is None
        assert node.transition_error == f"configure failed: {missing}: no such file or directory"
        # Not a transition of state unconfigured: refused by the state machine.
        assert node.trigger_activate() != SUCCESS and node.lifecycle_state == "unconfigured"
    finally:
        node.destroy_node()
    node = managed(context, Parameter("schedule", value="arx,mpc"))
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert "unknown method 'mpc': expected one of arx, op, bl, iv" in node.transition_error
    finally:
        node.destroy_node()


def test_steps_taken_in_while_inactive_keep_the_history(context: Any) -> None:
    """Deactivated during identification and again in closed loop: the history is kept.

    Nothing is published while inactive, the identification goes on (no restart) and, once
    active again, every command equals that of a core controller told the same samples with the
    held input.
    """
    node = managed(context)
    sent: List[dict] = []
    assert node.trigger_configure() == SUCCESS
    capture_status(node, sent)
    assert node.trigger_activate() == SUCCESS
    core = ClosedLoopController(ControllerConfig(ident_steps=IDENT, method="op"))
    plant = BuildingPlant(PlantConfig(), IDENT + 60, horizon=48)
    inactive = set(range(100, 110)) | set(range(IDENT + 20, IDENT + 26))
    u_held = None
    try:
        for k in range(IDENT + 60):
            if k in inactive and node.lifecycle_state == "active":
                assert node.trigger_deactivate() == SUCCESS
            elif k not in inactive and node.lifecycle_state == "inactive":
                assert node.trigger_activate() == SUCCESS
            obs = plant.observe()
            before = len(sent)
            node._on_forecast(forecast_msg(k, obs.forecast))
            node._on_temperature(temperature(k, obs.y_measured))
            if k in inactive:
                assert len(sent) == before  # no command, status or plan
                core.absorb(u_held, obs.forecast[0], obs.y_measured)
            else:
                u_held = core.step(k, obs.y_measured, obs.forecast)
                assert sent[-1]["k"] == k and sent[-1]["u"] == u_held
            plant.step(u_held)
        assert node.inactive_steps == len(inactive)
        assert node.ctrl.model.data.T == IDENT  # one experiment, held steps included
        assert node.guard.counts.history_restarts == 0
        assert [s["phase"] for s in sent if s["k"] >= IDENT] == ["control"] * (
            60 - len(inactive & set(range(IDENT, IDENT + 60))))
        assert sent[-1]["history_restarts"] == 0 and sent[-1]["filled_steps"] == 0
    finally:
        node.destroy_node()


# -- with a lockstep plant -----------------------------------------------------------------------

N_STEPS = IDENT + 4 * STEPS_PER_DAY  # the plant is stopped long before
COMMAND_TIMEOUT = 1.5  # s: far above a step (~1 ms; the model and QPs ~0.1 s), each held step
TEST_NODE = "lifecycle_test"


class Loop:
    """A node in this process spun by a thread, subscribed to every loop topic.

    The plant waits for it. It keeps the steps of the commands, the statuses and the plant's
    diagnostics.
    """

    def __init__(self, context: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.node = Node(TEST_NODE, context=context)
        self.commands: List[int] = []
        self.status: List[Dict[str, Any]] = []
        self.plant_diag: Dict[str, str] = {}
        self._lock = threading.Lock()
        qos = loop_qos(wire.LOOP_QOS_DEPTH)
        subscribe_loop_topics(self.node, qos, callbacks={wire.HEATING_POWER: self._on_command,
                                                         wire.STATUS: self._on_status})
        self.node.create_subscription(DiagnosticArray, wire.DIAGNOSTICS, self._on_diag, 100)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def _on_command(self, msg: Any) -> None:
        with self._lock:
            self.commands.append(int(msg.step))

    def _on_status(self, msg: Any) -> None:
        with self._lock:
            self.status.append(wire.status_dict(msg))

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            if st.name == "/plant":
                with self._lock:
                    self.plant_diag = {kv.key: kv.value for kv in st.values}

    def held(self) -> int:
        with self._lock:
            return int(self.plant_diag.get("held", "-1"))

    def last_status(self) -> Dict[str, Any]:
        with self._lock:
            return dict(self.status[-1]) if self.status else {}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def runs(steps: List[int]) -> List[Tuple[int, int]]:
    """Split sorted steps into contiguous runs, each as (first, last)."""
    out: List[Tuple[int, int]] = []
    for k in steps:
        if out and k == out[-1][1] + 1:
            out[-1] = (out[-1][0], k)
        else:
            out.append((k, k))
    return out


def cli(env: Dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "deepc_ros.cli", "lifecycle", *args],
                          env=env, cwd=ROOT, capture_output=True, text=True, timeout=60)


def test_every_transition_while_a_lockstep_loop_runs(tmp_path: Path) -> None:
    domain = fresh_domain_id()
    env = ros_env(domain)
    with NodeProcess("deepc_ros.nodes.controller_node",
                     controller_args("-p", "autostart:=false", "-p", f"ident_steps:={IDENT}",
                                     "-p", "method:=op"),
                     env, tmp_path, timeout=120) as controller:
        # The command line: the state, then a transition the state does not offer.
        out = cli(env, "/controller", "get", "activate", "--timeout", "30")
        assert out.returncode == 1, out.stdout + out.stderr
        assert out.stdout == "/controller: unconfigured [1]\n"
        assert ("refused activate in state unconfigured: activate is not a transition from "
                "state unconfigured (available: configure, shutdown)") in out.stderr
        out = cli(env, "/controller", "configure", "list")
        assert out.returncode == 0, out.stdout + out.stderr
        assert out.stdout.splitlines()[0] == "/controller: configure: unconfigured -> inactive"
        assert {line.split(" [")[0] for line in out.stdout.splitlines()[1:]} == {
            "/controller: activate", "/controller: cleanup", "/controller: shutdown"}

        with ros_context(domain) as context:
            loop = Loop(context)
            client = LifecycleClient(loop.node, "/controller")
            try:
                assert client.wait_for_services(30)
                step(client, "activate", "inactive", "active")
                with NodeProcess("deepc_ros.nodes.plant_node",
                                 plant_args("-p", f"n_steps:={N_STEPS}",
                                            "-p", f"command_timeout:={COMMAND_TIMEOUT}",
                                            "-p", f"wait_for_nodes:=[{TEST_NODE}]"),
                                 env, tmp_path, timeout=120) as plant:
                    # Commands flow; deactivated (while identifying, as a rule): the plant
                    # holds, step after step (nothing was held before).
                    wait_for(lambda: loop.last_status().get("k", -1) >= 10, 60, "step 10",
                             interval=0.005)
                    step(client, "deactivate", "active", "inactive")
                    wait_for(lambda: loop.held() >= 2, 30, "two held steps")
                    # Active again: the identification goes on, into closed-loop control.
                    step(client, "activate", "inactive", "active")
                    wait_for(lambda: loop.last_status().get("k", -1) >= IDENT + 5, 60,
                             "closed-loop control")
                    step(client, "deactivate", "active", "inactive")
                    step(client, "cleanup", "inactive", "unconfigured")
                    step(client, "shutdown", "unconfigured", "finalized")
                    assert wait_exit(controller, 60) == 0, controller.stderr
                    assert plant.stop(signal.SIGINT, timeout=60) == 1  # stopped early
                    plant_out = plant.stdout_path.read_text()
                commands, status = sorted(loop.commands), list(loop.status)
            finally:
                client.destroy()
                loop.close()
    log = controller.stderr
    m = re.search(r"plant: stopped after (\d+) of \d+ steps \(lockstep\), held (\d+), stale "
                  r"commands (\d+), invalid commands (\d+)", plant_out)
    assert m, plant_out
    k_end, held_total, stale, invalid = map(int, m.groups())
    # Every step either got its command or was held, and no command came for a held step.
    assert (stale, invalid) == (0, 0), plant_out
    assert len(commands) == len(set(commands)) and set(commands) <= set(range(k_end))
    missing = sorted(set(range(k_end)) - set(commands))
    assert held_total == len(missing)
    gaps = runs(missing)
    # The first deactivation and, at most, the tail from the second one.
    assert gaps[0][0] >= 10 and gaps[0][1] - gaps[0][0] + 1 >= 2, gaps
    assert len(gaps) == 1 or (len(gaps) == 2 and gaps[1][1] == k_end - 1), gaps
    assert commands[-1] >= IDENT + 5
    # One identification experiment (its held steps included): no restart.
    assert re.findall(r"identification data: (\d+) samples", log) == [str(IDENT)], log
    assert all(s["history_restarts"] == 0 for s in status)
    assert [s["phase"] for s in status] == ["identification" if s["k"] < IDENT else "control"
                                            for s in status]
    assert "cleanup: controller: " in log and "shutdown from state unconfigured" in log
    assert "state finalized" in log
    assert controller.stdout_path.read_text().strip() == \
        "controller: not configured (state finalized)"


def step(client: LifecycleClient, transition: str, before: str, after: str) -> None:
    result = client.change_state(transition, timeout=30)
    assert (result.success, result.before, result.after) == (True, before, after), result
