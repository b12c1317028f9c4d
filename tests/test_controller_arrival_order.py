# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The controller process answers each step whatever order /clock, forecast and measurement come in.

It wakes up for the measurement and takes /clock and forecast from their queues then (the plant
publishes the measurement last); what comes after the measurement is taken by its poll timer.
A test node plays the plant: per step /clock, forecast and measurement in a given order, with
pauses, and waits for the controller's command of that step before the next one.
"""
from __future__ import annotations

import time
from typing import Dict, List

import numpy as np
from deepc_ros_interfaces.msg import Forecast, HeatingCommand
from lockstep import controller_args
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from rosutil import NodeProcess, forecast_msg, fresh_domain_id, ros_context, ros_env, wait_for
from sensor_msgs.msg import Temperature

from deepc_ros.nodes import common as c
from deepc_ros.ros import wire

#: Per step: what is published, in order, and the pause [s] before each.
ORDERS: Dict[str, List[tuple]] = {
    "as the plant publishes": [("clock", 0.0), ("forecast", 0.0), ("temperature", 0.0)],
    "forecast 30 ms after the measurement": [("clock", 0.0), ("temperature", 0.0),
                                             ("forecast", 0.03)],
    "forecast 0.3 s after the measurement": [("clock", 0.0), ("temperature", 0.0),
                                             ("forecast", 0.3)],
    "/clock 30 ms after the measurement": [("forecast", 0.0), ("temperature", 0.0),
                                           ("clock", 0.03)],
}
STEPS = 6


def test_every_step_is_answered_in_any_arrival_order(tmp_path) -> None:
    domain = fresh_domain_id()
    forecast = np.column_stack([np.full(48, 5.0), np.zeros(48)])
    with ros_context(domain) as context, \
            NodeProcess("deepc_ros.nodes.controller_node",
                        controller_args("-p", "ident_steps:=221", "-p",
                                        "collision_check:=false"),
                        ros_env(domain), tmp_path, timeout=120) as controller:
        node = Node("plant", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        qos = c.loop_qos(wire.LOOP_QOS_DEPTH)
        pubs = {"clock": node.create_publisher(Clock, wire.CLOCK, qos),
                "forecast": node.create_publisher(Forecast, wire.FORECAST, qos),
                "temperature": node.create_publisher(Temperature, wire.ZONE_TEMPERATURE, qos)}
        answered: List[int] = []
        node.create_subscription(HeatingCommand, wire.HEATING_POWER,
                                 lambda m: answered.append(int(m.step)), qos)

        def spin(seconds: float) -> None:
            end = time.monotonic() + seconds
            while True:
                executor.spin_once(timeout_sec=max(0.0, min(0.005, end - time.monotonic())))
                if time.monotonic() >= end:
                    return

        def matched() -> bool:
            spin(0.05)
            return (all(p.get_subscription_count() > 0 for p in pubs.values())
                    and node.count_publishers(wire.HEATING_POWER) > 0)

        try:
            wait_for(lambda: matched() or not controller.alive(), 60.0, "the controller")
            assert controller.alive(), controller.stderr
            spin(0.5)
            k = 0
            for name, order in ORDERS.items():
                for _ in range(STEPS):
                    sec, nanosec = wire.step_stamp(k)
                    msgs = {"clock": Clock(), "forecast": forecast_msg(k, forecast),
                            "temperature": Temperature()}
                    msgs["clock"].clock.sec, msgs["clock"].clock.nanosec = sec, nanosec
                    t = msgs["temperature"]
                    t.header.stamp.sec, t.header.stamp.nanosec = sec, nanosec
                    t.header.frame_id, t.temperature = "zone", 20.0
                    for what, pause in order:
                        spin(pause)
                        pubs[what].publish(msgs[what])
                    step = k
                    wait_for(lambda: (spin(0.005) or step in answered)
                             or not controller.alive(), 10.0,
                             f"the command of step {step} ({name})")
                    assert controller.alive(), controller.stderr
                    k += 1
            spin(0.3)
        finally:
            executor.shutdown()
            node.destroy_node()
        assert answered == list(range(k)), answered
        err = controller.stderr
    # nothing was taken for a fault: no step skipped, no message ignored
    for word in ("skipped", "ignored", "rejected", "jumped back"):
        assert word not in err, err[-3000:]
