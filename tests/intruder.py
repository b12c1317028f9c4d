# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A foreign node on the loop's ROS domain that floods the command topic.

Used by tests/test_foreign_commands.py.

``python tests/intruder.py NAME NAMESPACE MODE``; MODE ``typed``: on every /clock tick of step k,
HeatingCommands for steps k - 1, k and k + 1 with the right stamps and the powers of a hostile or
confused publisher (1e6, -1e6, 700, 1e308 W, and in-range values that only the publisher's
identity tells apart); MODE ``float64``: bare std_msgs/Float64 values on the same topic name, as a
node of the previous interface would send. Runs until SIGINT/SIGTERM and prints how many it sent.
"""
from __future__ import annotations

import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rosutil import spin_until_signalled

POWERS = (1e6, -1e6, 700.0, 1e308, 300.0, 123.0)


def main() -> int:
    name, namespace, mode = sys.argv[1:4]
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node(name, namespace=namespace)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    sent = [0]
    if mode == "typed":
        from deepc_ros_interfaces.msg import HeatingCommand
        pub = node.create_publisher(HeatingCommand, "/heating_power", qos)

        def on_clock(msg: Clock) -> None:
            k = (msg.clock.sec * 10**9 + msg.clock.nanosec) // (600 * 10**9)
            for step in (k - 1, k, k + 1):
                if step < 0:
                    continue
                for power in POWERS:
                    cmd = HeatingCommand(step=int(step), power_w=power)
                    cmd.header.stamp.sec, cmd.header.frame_id = int(step * 600), "zone"
                    pub.publish(cmd)
                    sent[0] += 1
    else:
        from std_msgs.msg import Float64
        pub = node.create_publisher(Float64, "/heating_power", qos)

        def on_clock(msg: Clock) -> None:
            for power in POWERS:
                pub.publish(Float64(data=power))
                sent[0] += 1

    node.create_subscription(Clock, "/clock", on_clock, qos)
    executor = spin_until_signalled(node)
    print(f"intruder {namespace.rstrip('/')}/{name} ({mode}): sent {sent[0]}", flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
