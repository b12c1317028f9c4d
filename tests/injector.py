# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A foreign node that sends messages that do not belong to the loop (tests/test_bag_injections.py).

It sends them after each real loop message.

``python tests/injector.py TF``: once per step, when the controller's status of step k has come
(so the controller has run step k - 1 and more: it ignores anything for that step, whatever the
middleware's delivery order; a valid copy delivered before the real message, e.g. after a
retransmission on a loaded machine, would be taken, and a NaN one before it would make the
controller substitute a measurement), it publishes for step j = k - 1, from that step's real
messages:

* ``/zone_temperature``: a NaN copy, a copy with another value (+5 K), one outside the physical
  range (1000 degC) and one stamped 1000 steps ahead. (No temperature stamped off the 600 s
  grid: the controller counts such a message for the next step still waiting, as a rejected
  sample, and the plant publishes a step's forecast before its temperature, so that step would
  run with a substituted measurement: the controller would be affected. The status' off-grid
  stamp is injected instead; tests/test_bag_injections.py writes off-grid temperatures
  into a copy of a bag.)
* ``/forecast``: one of tf - 1 rows, a NaN copy, a copy with other values (+3), one 1000 steps
  ahead;
* ``/status``: a copy with another u (+50 W), one with u NaN, one whose stamp is not its step,
  one 1000 steps ahead;
* ``/heating_power``: HeatingCommands for step j with another power (+77 W) and NaN (the plant's
  command gate rejects them: another publisher).

Only the next step's real message is kept (its own copies and the far-ahead ones never are).
Runs until SIGINT/SIGTERM and prints ``sent N``.
"""
from __future__ import annotations

import copy
import sys

import rclpy
from deepc_ros_interfaces.msg import ControllerStatus, Forecast, HeatingCommand
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosutil import spin_until_signalled, subscribe_loop_topics
from sensor_msgs.msg import Temperature

from deepc_ros.ros import wire

STEP_S = 600
AHEAD = 1000


def main() -> int:
    tf = int(sys.argv[1])
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node("injector")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    sent = [0]
    last = {"t": -1, "f": -1, "s": -1, "u": -1}
    pubs = {
        "t": node.create_publisher(Temperature, "/zone_temperature", qos),
        "f": node.create_publisher(Forecast, "/forecast", qos),
        "s": node.create_publisher(ControllerStatus, "/status", qos),
        "u": node.create_publisher(HeatingCommand, "/heating_power", qos),
    }

    real = {"t": {}, "f": {}, "s": {}, "u": {}}  # kind -> step -> the loop's own message

    def new_step(kind: str, k: int, msg) -> bool:
        # The first of a kind starts the count (it may come after step 0: the plant starts once
        # this node is in the graph, not once every writer has matched it); then one at a time.
        if last[kind] >= 0 and k != last[kind] + 1:  # a copy of ours, or one far ahead
            return False
        last[kind] = k
        real[kind][k] = copy.deepcopy(msg)
        return True

    def send(kind: str, msg) -> None:
        pubs[kind].publish(msg)
        sent[0] += 1

    def on_temperature(msg: Temperature) -> None:
        ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        k, rest = divmod(ns, STEP_S * 10**9)
        if not rest and msg.temperature == msg.temperature:
            new_step("t", k, msg)

    def inject_temperature(msg: Temperature, k: int) -> None:
        for value in (float("nan"), msg.temperature + 5.0, 1000.0):
            m = copy.deepcopy(msg)
            m.temperature = value
            send("t", m)
        m = copy.deepcopy(msg)
        m.header.stamp.sec = (k + AHEAD) * STEP_S
        send("t", m)

    def on_forecast(msg: Forecast) -> None:
        if len(msg.ambient_degc) == tf:
            new_step("f", int(msg.first_step), msg)

    def inject_forecast(msg: Forecast, k: int) -> None:
        m = copy.deepcopy(msg)
        m.ambient_degc, m.solar_w_m2 = list(msg.ambient_degc)[:-1], list(msg.solar_w_m2)[:-1]
        send("f", m)
        m = copy.deepcopy(msg)
        m.ambient_degc = [float("nan")] * tf
        send("f", m)
        m = copy.deepcopy(msg)
        m.ambient_degc = [a + 3.0 for a in msg.ambient_degc]
        send("f", m)
        m = copy.deepcopy(msg)
        m.first_step = k + AHEAD
        m.header.stamp.sec = (k + AHEAD) * STEP_S
        send("f", m)

    def on_status(msg: ControllerStatus) -> None:
        k = int(msg.step)
        if not new_step("s", k, msg):
            return
        j = k - 1
        for kind, inject in (("t", inject_temperature), ("f", inject_forecast),
                             ("s", inject_status), ("u", inject_command)):
            if j in real[kind]:
                inject(real[kind].pop(j), j)

    def inject_status(msg: ControllerStatus, k: int) -> None:
        for u in (msg.u_w + 50.0, float("nan")):
            m = copy.deepcopy(msg)
            m.u_w = u
            send("s", m)
        m = copy.deepcopy(msg)
        m.header.stamp.sec = (k + 1) * STEP_S  # not its step's stamp
        send("s", m)
        m = copy.deepcopy(msg)
        m.step = k + AHEAD
        m.header.stamp.sec = (k + AHEAD) * STEP_S
        send("s", m)

    def on_command(msg: HeatingCommand) -> None:
        new_step("u", int(msg.step), msg)

    def inject_command(msg: HeatingCommand, k: int) -> None:
        for power in (msg.power_w + 77.0, float("nan")):
            m = copy.deepcopy(msg)
            m.power_w = power
            send("u", m)

    driving = [node.create_subscription(Temperature, "/zone_temperature", on_temperature, qos),
               node.create_subscription(Forecast, "/forecast", on_forecast, qos),
               node.create_subscription(ControllerStatus, "/status", on_status, qos)]
    node.create_subscription(HeatingCommand, "/heating_power", on_command, qos)

    # The plant waits (wait_for_nodes) until this node is on every loop topic: the rest of them
    # only once the readers this node is driven by have matched their publishers (the plant's
    # and the controller's), so that the plant cannot run its loop before this node sees it.
    def when_matched() -> None:
        # (each also matches this node's own publisher on its topic)
        if all(sub.get_publisher_count() > 1 for sub in driving):
            node.destroy_timer(timer)
            subscribe_loop_topics(node, qos, skip=(wire.ZONE_TEMPERATURE, wire.FORECAST,
                                                   wire.STATUS, wire.HEATING_POWER))

    timer = node.create_timer(0.05, when_matched)
    executor = spin_until_signalled(node)
    print(f"injector: sent {sent[0]}", flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
