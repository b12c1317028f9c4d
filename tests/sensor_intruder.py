# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A foreign node on the loop's ROS domain that publishes on the plant's topics.

Used by tests/test_foreign_sources.py.

``python tests/sensor_intruder.py MODE``: on each ``/disturbance`` of the plant's step k (a topic
only the plant publishes, right after its /clock and before its forecast and measurement), for
steps k and k + 1 (k + 1 arrives before the plant's own messages of that step, whatever the
delivery order), with stamps exactly on those steps:

* ``plausible``: ``/zone_temperature`` and ``/zone_temperature_true`` of 30 degC (a second,
  misconfigured sensor, or a bag replayed on the same domain);
* ``nan``: ``/zone_temperature`` of NaN;
* ``forecast_clock``: ``/forecast`` of plausible but wrong weather (15 degC, 800 W/m2, the
  plant's horizon) and ``/clock`` of step k + 1 and of step k - 5 (a second simulation);
* ``burst``: once, at the first step >= ``BURST_STEP`` (argv[2]), 20,000 plausible
  ``/zone_temperature`` messages of that step as fast as it can publish.

Prints ``ready`` once its publishers exist and ``matched`` once they reach the recorder and the
controller (then it subscribes, which the plant's ``wait_for_nodes`` waits for). Runs until
SIGINT/SIGTERM and prints ``sent N``.
"""
from __future__ import annotations

import math
import sys

import rclpy
from deepc_ros_interfaces.msg import Disturbance, Forecast
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rosutil import spin_until_signalled
from sensor_msgs.msg import Temperature

from deepc_ros.ros import wire

STEP_S = 600
TF = 48
BURST = 20_000


def main() -> int:
    mode = sys.argv[1]
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node(f"sensor_{mode}")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    sent = [0]
    meas = node.create_publisher(Temperature, "/zone_temperature", qos)
    true = node.create_publisher(Temperature, "/zone_temperature_true", qos)
    forecast = node.create_publisher(Forecast, "/forecast", qos)
    clock = node.create_publisher(Clock, "/clock", qos)

    def temperature(step: int, value: float) -> Temperature:
        msg = Temperature(temperature=value, variance=0.0)
        msg.header.stamp.sec, msg.header.frame_id = step * STEP_S, "zone"
        return msg

    burst_at = int(sys.argv[2]) if mode == "burst" else -1

    def on_disturbance(msg: Disturbance) -> None:
        nonlocal burst_at
        k = msg.header.stamp.sec // STEP_S
        if mode == "burst":
            if 0 <= burst_at <= k:
                burst_at = -1
                one = temperature(k, 21.0)
                for _ in range(BURST):
                    meas.publish(one)
                sent[0] += BURST
            return
        for step in (k, k + 1):
            if mode == "plausible":
                meas.publish(temperature(step, 30.0))
                true.publish(temperature(step, 30.0))
                sent[0] += 2
            elif mode == "nan":
                meas.publish(temperature(step, math.nan))
                sent[0] += 1
            else:
                fc = Forecast(first_step=step, step_s=float(STEP_S), ambient_degc=[15.0] * TF,
                              solar_w_m2=[800.0] * TF)
                fc.header.stamp.sec, fc.header.frame_id = step * STEP_S, "zone"
                forecast.publish(fc)
                sent[0] += 1
        if mode == "forecast_clock":
            for step in (k + 1, max(k - 5, 0)):
                tick = Clock()
                tick.clock.sec = step * STEP_S
                clock.publish(tick)
                sent[0] += 1

    # Subscribed to every loop topic, so that the plant's wait_for_nodes can wait for it; only
    # the plant's /disturbance starts anything. The subscriptions come once every publisher here
    # has matched the recorder's and every other subscription the graph lists on its topic: the
    # plant then starts only when this node's samples reach everyone from the first step (a
    # writer matched late drops what was sent before, and the discovery's resend can take
    # seconds, as long as a lockstep run).
    publishers = {"/zone_temperature": meas, "/zone_temperature_true": true,
                  "/forecast": forecast, "/clock": clock}

    def matched() -> bool:
        for topic, pub in publishers.items():
            subs = node.get_subscriptions_info_by_topic(topic)
            if (not any(s.node_name == "recorder" for s in subs)
                    or pub.get_subscription_count() < len(subs)):
                return False
        return any(s.node_name == "controller"
                   for s in node.get_subscriptions_info_by_topic("/zone_temperature"))

    def gate() -> None:
        if not matched():
            return
        timer.cancel()
        for topic in wire.LOOP_TOPICS:
            node.create_subscription(
                wire.message_type(wire.TOPIC_TYPES[topic]), topic,
                on_disturbance if topic == wire.DISTURBANCE else lambda _: None, qos)
        print(f"sensor_{mode}: matched", flush=True)

    timer = node.create_timer(0.02, gate)
    print(f"sensor_{mode}: ready", flush=True)
    executor = spin_until_signalled(node)
    print(f"sensor_{mode}: sent {sent[0]}", flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
