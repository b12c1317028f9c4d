# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A command relay between controller and plant that delays or drops chosen steps' commands.

Used by tests/test_applied_input.py.

``python tests/relay.py EVERY MODE [DELAY_S]``: takes the controller's HeatingCommands on
``heating_power_raw`` (the controller remapped there) and publishes each unchanged on
``heating_power`` (the plant trusts this node: ``controller_name:=relay``), at once, except the
commands of the steps k with ``k % EVERY == EVERY - 1``: MODE ``delay`` sends those DELAY_S s
after they came, MODE ``drop`` never sends them. So those steps' commands reach the plant at
least DELAY_S s after it published the step, or never, whatever the machine's load. Its
``heating_power`` publisher, which the plant waits for, is created only once the controller's
publisher has been in the graph for SETTLE_S, so the controller's first command does not go out
before the controller's writer has matched the relay's reader (which only the controller could
tell). Runs until SIGINT/SIGTERM and prints ``relay: forwarded F, delayed D, dropped X``.
"""
from __future__ import annotations

import sys
import time
from typing import Any, List, Tuple

import rclpy
from deepc_ros_interfaces.msg import HeatingCommand
from rclpy.node import Node
from rosutil import spin_until_signalled

from deepc_ros.nodes.common import loop_qos
from deepc_ros.ros import wire

RAW = "heating_power_raw"
SETTLE_S = 1.0  # s between seeing the controller's publisher and offering heating_power


def main() -> int:
    every, mode = int(sys.argv[1]), sys.argv[2]
    delay_s = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = Node("relay")
    qos = loop_qos(wire.LOOP_QOS_DEPTH)
    pubs: List[Any] = []
    pending: List[Tuple[float, Any]] = []  # (monotonic due time, command), in arrival order
    counts = {"forwarded": 0, "delayed": 0, "dropped": 0}

    def on_command(msg: HeatingCommand) -> None:
        if int(msg.step) % every != every - 1:
            pubs[0].publish(msg)
            counts["forwarded"] += 1
        elif mode == "drop":
            counts["dropped"] += 1
        else:
            pending.append((time.monotonic() + delay_s, msg))

    seen_at: List[float] = []  # when the controller's publisher came into the graph

    def send_due() -> None:
        if not pubs:
            # The controller's writer learns of this reader about when this node learns of the
            # writer, not necessarily before: the plant waits for heating_power's publisher,
            # so create it a settle time later, or a loaded machine can lose step 0's command.
            if not seen_at and node.count_publishers(RAW) > 0:
                seen_at.append(time.monotonic())
            if seen_at and time.monotonic() - seen_at[0] >= SETTLE_S:
                pubs.append(node.create_publisher(HeatingCommand, wire.HEATING_POWER, qos))
            return
        now = time.monotonic()
        while pending and pending[0][0] <= now:
            pubs[0].publish(pending.pop(0)[1])
            counts["delayed"] += 1

    node.create_subscription(HeatingCommand, RAW, on_command, qos)
    node.create_timer(0.002, send_due)
    executor = spin_until_signalled(node)
    print(f"relay: forwarded {counts['forwarded']}, delayed {counts['delayed']}, "
          f"dropped {counts['dropped']}", flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
