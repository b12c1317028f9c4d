# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The nodes' ``/diagnostics`` timer and quiet publisher events."""
from __future__ import annotations

from typing import Any, Callable, Optional

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

from deepc_ros.ros import wire


__all__ = ["diagnostics_timer", "quiet_events"]


def diagnostics_timer(node: Node, report: Callable[[], Any], hardware_id: Callable[[], str],
                      period_s: Optional[float] = None) -> Any:
    """Publish ``report()`` on ``/diagnostics`` every ``period_s`` s of wall-clock time.

    ``report()`` gives a :class:`deepc_ros.ros.diagnostics.Report`, published as a
    ``DiagnosticArray`` of one status (name: the node's fully qualified name).

    Parameters
    ----------
    node : Node
        The node.
    report : callable
        Builds the node's report (its rules: :mod:`deepc_ros.ros.diagnostics`).
    hardware_id : callable
        The zone, at the time of the report.
    period_s : float, optional
        Default :data:`deepc_ros.ros.diagnostics.PERIOD_S`.

    Returns
    -------
    rclpy.timer.Timer
        The timer (on the steady clock: the nodes use sim time, whose /clock jumps 600 s per
        lockstep step and stops between runs).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.clock import Clock, ClockType

    from deepc_ros.ros import diagnostics

    qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10,
                     reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.VOLATILE)
    pub = node.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, qos,
                                event_callbacks=quiet_events())
    name = node.get_fully_qualified_name()

    def publish() -> None:
        r = report()
        msg = DiagnosticArray()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(level=bytes([r.level]), name=name, message=r.message,
                                       hardware_id=hardware_id(),
                                       values=[KeyValue(key=k, value=v) for k, v in r.values])]
        pub.publish(msg)

    return node.create_timer(diagnostics.PERIOD_S if period_s is None else period_s, publish,
                             clock=Clock(clock_type=ClockType.STEADY_TIME))


def quiet_events() -> PublisherEventCallbacks:
    """Event callbacks for a loop publisher: none (no QoS event handler waitables).

    rclpy gives every publisher default handlers (incompatible QoS, incompatible type), each a
    waitable that the executor adds to its wait set at every wake-up: with the loop's five or six
    publishers they were half of what a ``spin_once`` cost (385 vs 194 us measured here). The
    subscribing side keeps its default handlers, so an incompatible pair is still reported there.
    """
    return PublisherEventCallbacks(use_default_callbacks=False)
