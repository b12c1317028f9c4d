# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A foreign node that floods the loop with messages that do not belong, at a set rate.

Used by tests/test_flood.py. ``python tests/flooder.py RATE TOPIC [TOPIC ...]``: RATE messages
per second in all, in bursts every 10 ms, spread over the topics named:

* ``heating_power``: HeatingCommands for the step the plant's /clock shows, stamped right, with
  an in-range power (300 W): only the publisher's identity tells them from the controller's;
* ``zone_temperature``: temperatures stamped on that step, NaN (the controller rejects them).

Publishes from the first /clock on, until SIGINT/SIGTERM; prints ``flooder: sent N in T s
(R msg/s; <topic> n, ...)``.
"""
from __future__ import annotations

import signal
import sys
import time
from typing import Any, Dict, List, Tuple

import rclpy
from deepc_ros_interfaces.msg import HeatingCommand
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rosutil import subscribe_loop_topics
from sensor_msgs.msg import Temperature

from deepc_ros.ros import wire

BURST_S = 0.01


def main() -> int:
    rate, topics = float(sys.argv[1]), sys.argv[2:]
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node("flooder")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    kinds = {wire.HEATING_POWER: HeatingCommand, wire.ZONE_TEMPERATURE: Temperature}
    pubs: List[Tuple[str, Any]] = [(t, node.create_publisher(kinds[t], t, qos)) for t in topics]
    sent: Dict[str, int] = dict.fromkeys(topics, 0)
    step = [-1]

    def on_clock(msg: Clock) -> None:
        step[0] = wire.step_of_stamp(msg.clock.sec, msg.clock.nanosec) or 0

    clock_sub = node.create_subscription(Clock, wire.CLOCK, on_clock, qos)
    # On every loop topic, so that a plant can wait for this node (wait_for_nodes) and its
    # commands reach the plant from the first step on: only once its /clock reader and its
    # writers have matched the loop's (the plant starts when this node is on every topic).
    subscribed = [False]

    def when_matched() -> None:
        if not subscribed[0] and clock_sub.get_publisher_count() > 0 and all(
                pub.get_subscription_count() > 0 for _, pub in pubs):
            subscribed[0] = True
            subscribe_loop_topics(node, qos, skip=(wire.CLOCK,))

    stop = [False]
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    per_burst = max(1, round(rate * BURST_S / max(1, len(pubs))))
    next_burst = time.monotonic()
    first = None
    while not stop[0]:
        rclpy.spin_once(node, timeout_sec=0.0)
        when_matched()
        now = time.monotonic()
        if now < next_burst:
            time.sleep(min(next_burst - now, 0.002))
            continue
        next_burst += BURST_S
        if step[0] < 0:
            continue
        k = step[0]
        first = now if first is None else first
        sec, nanosec = wire.step_stamp(k)
        for topic, pub in pubs:
            msg = (HeatingCommand(step=k, power_w=300.0) if topic == wire.HEATING_POWER
                   else Temperature(temperature=float("nan")))
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.header.frame_id = "zone"
            for _ in range(per_burst):
                pub.publish(msg)
            sent[topic] += per_burst
    total = sum(sent.values())
    span = time.monotonic() - first if first is not None else 0.0
    print(f"flooder: sent {total} in {span:.1f} s ({total / span if span else 0:.0f} msg/s; "
          + ", ".join(f"{t} {n}" for t, n in sent.items()) + ")", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
