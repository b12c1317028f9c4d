# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The plant node alone: lockstep timeouts hold the input, signals stop nodes cleanly."""
from __future__ import annotations

import signal
from pathlib import Path

from rosutil import NodeProcess, fresh_domain_id, ros_env, wait_for

from deepc_ros.nodes.plant_node import PlantNode


def test_lockstep_without_controller_holds_and_counts(tmp_path: Path) -> None:
    env = ros_env(fresh_domain_id())
    with NodeProcess("deepc_ros.nodes.plant_node",
                     ["-p", "n_steps:=3", "-p", "wait_for_controller:=false",
                      "-p", "command_timeout:=0.1", "-p", "startup_delay:=0.0"],
                     env, tmp_path, timeout=30) as plant:
        wait_for(lambda: not plant.alive(), 25, "the plant to finish")
        assert plant.proc.returncode == 0, plant.stderr
        out, err = plant.stdout_path.read_text(), plant.stderr
    assert "plant: finished 3 of 3 steps (lockstep), held 3" in out
    assert "no heating_power for step 0 within 0.1 s: holding 300 W" in err


def test_sigterm_stops_plant_and_controller_cleanly(tmp_path: Path) -> None:
    from rclpy.node import Node as rclpy_node
    from rosutil import ros_context

    domain = fresh_domain_id()
    env = ros_env(domain)
    with NodeProcess("deepc_ros.nodes.plant_node",
                     ["-p", "n_steps:=100000", "-p", "wait_for_controller:=false",
                      "-p", "command_timeout:=0.05", "-p", "startup_delay:=0.0"],
                     env, tmp_path, timeout=30) as plant, \
            NodeProcess("deepc_ros.nodes.controller_node", ["-p", "ident_steps:=221"],
                        env, tmp_path, timeout=30) as controller:
        # Started without waiting for the controller: its steps either time out or get answers.
        wait_for(lambda: plant.stderr.count("holding") >= 1 or not plant.alive(), 20,
                 "the plant to run")
        # and the controller in its loop (the signal then stops it, not its start-up): a
        # status of its comes in
        with ros_context(domain) as context:
            from deepc_ros_interfaces.msg import ControllerStatus
            from rclpy.executors import SingleThreadedExecutor

            from deepc_ros.ros import wire
            from deepc_ros.nodes.common import loop_qos

            listener = rclpy_node("plant_test_listener", context=context)
            statuses = []
            listener.create_subscription(ControllerStatus, wire.STATUS, statuses.append,
                                         loop_qos(wire.LOOP_QOS_DEPTH))
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(listener)
            try:
                wait_for(lambda: executor.spin_once(timeout_sec=0.05) or statuses
                         or not controller.alive(), 60, "a status of the controller")
            finally:
                executor.shutdown()
                listener.destroy_node()
        assert controller.alive(), controller.stderr
        assert plant.stop(signal.SIGTERM) == 1  # stopped before its last step
        assert controller.stop(signal.SIGTERM) == 0
        plant_out = plant.stdout_path.read_text()
        controller_out = controller.stdout_path.read_text()
        errors = plant.stderr + controller.stderr
    assert "plant: stopped after" in plant_out and "of 100000 steps (lockstep)" in plant_out
    assert controller_out.startswith("controller: ")
    assert "terminate called" not in errors and "Traceback" not in errors


def test_bad_plant_parameter_is_reported_by_name() -> None:
    import pytest
    from rclpy.parameter import Parameter
    from rosutil import ros_context

    from deepc_ros.config import ConfigError

    with ros_context(fresh_domain_id()) as context:
        with pytest.raises(ConfigError, match="timing='fast': expected one of lockstep, realtime"):
            PlantNode(context=context, parameter_overrides=[Parameter("timing", value="fast")])
        with pytest.raises(ConfigError, match="unknown scenario 'sunny'"):
            PlantNode(context=context, parameter_overrides=[Parameter("scenario", value="sunny")])


def test_command_deadline_is_checked_against_the_step() -> None:
    import pytest

    from deepc_ros.config import ConfigError
    from deepc_ros.ros.node_params import PlantNodeParams

    assert PlantNodeParams().command_deadline == 0.0  # the whole step, as before
    assert PlantNodeParams(timing="realtime", seconds_per_step=0.5,
                           command_deadline=0.5).command_deadline == 0.5
    with pytest.raises(ConfigError, match=r"command_deadline=0.6 s: expected at most "
                                          r"seconds_per_step=0.5 s"):
        PlantNodeParams(timing="realtime", seconds_per_step=0.5, command_deadline=0.6)
    with pytest.raises(ConfigError, match="command_deadline=-1"):
        PlantNodeParams(command_deadline=-1.0)


def test_a_publisher_whose_node_name_has_not_come_is_asked_again() -> None:
    """An endpoint the graph knows before its node's name is rejected, not cached as foreign.

    The graph is replaced by a list the test changes: the command publisher first under rmw's
    placeholder name, then under the controller's name; another node's stays foreign.
    """
    from types import SimpleNamespace

    from rosutil import ros_context

    from deepc_ros.ros import wire

    def endpoint(gid: int, name: str) -> SimpleNamespace:
        return SimpleNamespace(endpoint_gid=bytes([gid] * 16), node_name=name,
                               node_namespace="/")

    def info(gid: int) -> dict:
        return {"publisher_gid": {"data": [gid] * 16}}

    with ros_context(fresh_domain_id()) as context:
        node = PlantNode(context=context)
        try:
            graph = [endpoint(1, wire.NODE_NAME_UNKNOWN), endpoint(2, "intruder")]
            node.get_publishers_info_by_topic = lambda _topic: list(graph)
            assert not node.controller_ready()  # (no subscribers either)
            assert node._is_foreign(info(1))  # not known to be the controller: rejected ...
            assert node._is_foreign(info(2))
            assert node._foreign_seen == {bytes([2] * 16)}  # ... but only 2 is judged for good
            graph[0] = endpoint(1, "controller")  # the name has come
            assert not node._is_foreign(info(1))
            assert node._is_foreign(info(2)) and not node._is_foreign(info(1))
        finally:
            node.destroy_node()


def test_realtime_reasons_for_a_held_step_follow_the_deadline_and_the_tick(
        monkeypatch) -> None:
    """Realtime, with the plant's clock in the test's hand: why a step was held.

    Each step is published, a command (or none) comes at a chosen time after it, then the tick
    runs: a command within ``command_deadline`` is applied; the step's own command after the
    deadline (before the tick) holds the step as ``past_deadline``; no command by the tick holds
    it as ``no_command``. The process test with a relay (tests/test_applied_input.py) shows the
    same records on ROS, whichever of the two its load gives a late command.
    """
    from types import SimpleNamespace

    from deepc_ros_interfaces.msg import HeatingCommand
    from rclpy.parameter import Parameter
    from rosutil import ros_context

    from deepc_ros.ros import wire
    from deepc_ros.nodes import plant_node

    now = [1000.0]
    monkeypatch.setattr(plant_node, "time", SimpleNamespace(monotonic=lambda: now[0]))
    with ros_context(fresh_domain_id()) as context:
        node = PlantNode(context=context, parameter_overrides=[
            Parameter("timing", value="realtime"), Parameter("seconds_per_step", value=0.3),
            Parameter("command_deadline", value=0.1), Parameter("controller_name", value=""),
            Parameter("n_steps", value=10)])
        try:
            records = []
            node.publish_applied = lambda k, p, reason: records.append((k, p, reason))

            def command(k: int, power: float) -> HeatingCommand:
                msg = HeatingCommand()
                msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)
                msg.step, msg.power_w = k, power
                return msg

            node.publish_next()  # step 0 out at t = 1000.0
            for k, (after_s, power) in enumerate([(0.05, 100.0), (0.2, 200.0), (None, 0.0),
                                                  (0.099, 400.0), (0.101, 500.0)]):
                start = now[0]
                if after_s is not None:
                    now[0] = start + after_s
                    node._on_command(command(k, power), {})
                now[0] = start + 0.3
                node._tick()  # applies step k, publishes step k + 1
            assert [r[0] for r in records] == [0, 1, 2, 3, 4]
            assert records[0][2] == wire.APPLIED_COMMAND and records[0][1] == 100.0
            assert records[1][2] == wire.HELD_PAST_DEADLINE and records[1][1] == 100.0
            assert records[2][2] == wire.HELD_NO_COMMAND and records[2][1] == 100.0
            assert records[3][2] == wire.APPLIED_COMMAND and records[3][1] == 400.0
            assert records[4][2] == wire.HELD_PAST_DEADLINE and records[4][1] == 400.0
            assert node.held == 3 and node.gate.rejected["late"] == 2
        finally:
            node.destroy_node()
