# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``deepc-ros live``: the running loop's topics, served to Foxglove over its WebSocket protocol.

``deepc-ros live [--port 8765] [--namespace NS ...] [--discovery-period S] [--ros-args ...]``
subscribes to the loop's topics as they appear in the ROS graph and serves each of them as a
channel of a Foxglove WebSocket server (the ``foxglove-sdk`` package) on ``127.0.0.1`` only: in
Foxglove, *Open connection* -> *Foxglove WebSocket* -> ``ws://127.0.0.1:8765``, then import the
layout ``config/foxglove/deepc_ros.json`` (docs/ros_nodes.md, "Foxglove").

Which topics
    Without ``--namespace``: every topic of the graph whose last token is one of the loop's
    (:data:`deepc_ros.ros.wire.TOPIC_TYPES`: ``zone_temperature`` ... ``status``, ``clock``,
    ``weather_source``) under any namespace, so every zone of a multi-zone run is served
    (``/zone_02/status``), and ``diagnostics``. With ``--namespace NS`` (repeatable): only
    ``NS/<loop topic>`` (``wire.zone_topic``, the zone's clock included) and ``NS/diagnostics``, the
    global ``/clock`` and ``/diagnostics``. A loop topic is served with the loop's own type when a
    foreign publisher adds another type, as the recorder does.
What a client receives
    One channel per topic, with the ROS type name as schema name (``pkg/msg/Type``), schema
    encoding ``ros2msg`` and the same definition text the recorder embeds in its MCAP bags (the
    ``.msg`` with every nested type appended: :func:`deepc_ros.bags.bagfile.message_definition`),
    and ``cdr`` message encoding: the serialized messages as rclpy received them (``raw=True``),
    so Foxglove decodes the package's own messages without ``deepc_ros_interfaces`` installed.
    A message's log time is the wall-clock time it was received, like the recorder's log time,
    so the layout's plots (``timestampMethod: receiveTime``) read a bag and the live view alike.

The server binds ``127.0.0.1`` only (no option to change that: the protocol has neither
authentication nor encryption); ``--port 0`` takes a free port. The bound port is printed
(``live: serving ws://127.0.0.1:PORT``). Stop with SIGINT or SIGTERM (exit 0); a port already
in use exits 2 naming it. Run it with the loop's ``ROS_DOMAIN_ID`` and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any, Dict, List, Optional, Sequence

from deepc_ros.ros import wire

NODE_NAME = "live"
#: The only address the server binds.
HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: The diagnostics topic (``diagnostic_msgs/msg/DiagnosticArray``), served when it exists.
DIAGNOSTICS = "diagnostics"
#: History depth of the live view's subscriptions: a viewer may drop, never hold up the loop.
QOS_DEPTH = 100


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """The command line of ``deepc-ros live`` (without its ``--ros-args``).

    Parameters
    ----------
    argv : sequence of str
        The arguments after ``live``.

    Returns
    -------
    argparse.Namespace
        ``port``, ``namespace`` (list of absolute namespaces; empty: discover every zone) and
        ``discovery_period``.
    """
    p = argparse.ArgumentParser(
        prog="deepc-ros live", description="Serve the running loop's topics to Foxglove over "
        f"its WebSocket protocol on {HOST} (Foxglove: Open connection -> Foxglove WebSocket).")
    p.add_argument("--port", type=_port, default=DEFAULT_PORT,
                   help=f"TCP port on {HOST} (default {DEFAULT_PORT}; 0 takes a free one)")
    p.add_argument("--namespace", action="append", default=[], type=_namespace, metavar="NS",
                   help="serve only this zone's loop topics (repeatable); default: every loop "
                   "topic found in the graph, under any namespace")
    p.add_argument("--discovery-period", type=_positive, default=0.2, metavar="S",
                   help="how often the graph is polled for new topics, s (default 0.2)")
    return p.parse_args(list(argv))


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a TCP port 0..65535 (0: a free one)")
    return value


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a positive number of seconds")
    return value


def _namespace(text: str) -> str:
    name = "/" + text.strip("/")
    tokens = name[1:].split("/")
    if not all(t and (t[0].isalpha() or t[0] == "_") and all(ch.isalnum() or ch == "_" for ch in t)
               for t in tokens):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a ROS namespace such as /zone_02 (tokens of letters, digits "
            "and _, not starting with a digit)")
    return name


def wanted_type(topic: str, types: Sequence[str], namespaces: Sequence[str] = ()) -> Optional[str]:
    """The type to serve a graph topic with, or None if it is not one of the loop's.

    Parameters
    ----------
    topic : str
        A fully qualified topic name from the graph.
    types : sequence of str
        Its types in the graph (``pkg/msg/Type``).
    namespaces : sequence of str
        The zones to serve (absolute namespaces); empty: every namespace.

    Returns
    -------
    str or None
        The loop's type for a loop topic (when several types share the topic, the loop's
        own one, else None), the single type of a diagnostics topic, or None.
    """
    base = wire.base_name(topic)
    relative = wire.CLOCK if base == "clock" else base
    if relative not in wire.TOPIC_TYPES and base != DIAGNOSTICS:
        return None
    if namespaces:
        allowed = {wire.zone_topic(relative, ns) for ns in namespaces} | {wire.CLOCK,
                                                                          "/" + DIAGNOSTICS}
        if topic not in allowed:
            return None
    if base == DIAGNOSTICS:
        return types[0] if len(types) == 1 else None
    want = wire.TOPIC_TYPES[relative]
    return want if want in types else None


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Serve the loop's topics until SIGINT/SIGTERM; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # Discovery stays on this host unless the caller chose otherwise (docs/ros2_from_pip.md).
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    args = parse_args(argv[:len(argv) - len(ros_args)])

    import foxglove
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from deepc_ros.nodes.common import StopFlag, shutdown

    context = foxglove.Context()  # this server's channels only, not the SDK's global ones
    try:
        server = foxglove.start_server(name="deepc_ros", host=HOST, port=args.port,
                                       context=context)
    except RuntimeError as exc:  # the SDK reports a bind failure as RuntimeError
        print(f"deepc-ros live: error: cannot serve on {HOST}:{args.port}: {exc}",
              file=sys.stderr)
        return 2
    stop = StopFlag()
    node = None
    executor = None
    try:
        rclpy.init(args=[NODE_NAME, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(NODE_NAME)
        live = LiveView(node, context, args.namespace)
        node.create_timer(args.discovery_period, live.discover)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        print(f"{NODE_NAME}: serving ws://{HOST}:{server.port} "
              f"({'namespaces ' + ', '.join(args.namespace) if args.namespace else 'every zone'}"
              "; Foxglove: Open connection -> Foxglove WebSocket)", flush=True)
        live.discover()
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        print(f"{NODE_NAME}: {live.received} messages on {len(live.channels)} channels",
              flush=True)
        return 0
    finally:
        server.stop()
        shutdown(executor, node, stop)


class LiveView:
    """Subscribes (raw) to the loop's topics as they appear, logging each message to Foxglove.

    Each message goes to the Foxglove channel of its topic.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that subscribes.
    context : foxglove.Context
        The Foxglove context of the server the channels are served by.
    namespaces : sequence of str
        The zones to serve (:func:`wanted_type`); empty: every zone found.
    """

    def __init__(self, node: Any, context: Any, namespaces: Sequence[str] = ()) -> None:
        self._node = node
        self._context = context
        self._namespaces = list(namespaces)
        #: Topic -> its Foxglove channel.
        self.channels: Dict[str, Any] = {}
        self._subscriptions: Dict[str, Any] = {}
        self._skipped: set = set()
        #: Messages logged to the channels, all topics.
        self.received = 0

    def discover(self) -> None:
        """Subscribe to every wanted topic of the graph not yet served that has a publisher."""
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self._skipped:
                continue
            type_name = wanted_type(topic, types, self._namespaces)
            if type_name is None:
                continue
            publishers = [p for p in self._node.get_publishers_info_by_topic(topic)
                          if p.topic_type == type_name]
            if publishers:  # the QoS is adapted to the publishers: wait for one
                self._serve(topic, type_name, publishers)

    def _serve(self, topic: str, type_name: str, publishers: List[Any]) -> None:
        import foxglove

        from deepc_ros.bags.bagfile import message_definition
        from deepc_ros.nodes.recorder_node import request_qos

        encoding, text = message_definition(type_name)
        try:  # rclpy needs the class even for raw subscriptions
            msg_type = wire.message_type(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            encoding, text = "", f"{exc}"
        if encoding != "ros2msg":
            self._node.get_logger().warning(
                f"{topic}: no installed definition of {type_name} ({text or 'not found'}); "
                "not served")
            self._skipped.add(topic)
            return
        channel = foxglove.Channel(
            topic, schema=foxglove.Schema(name=type_name, encoding=encoding,
                                          data=text.encode("utf-8")),
            message_encoding="cdr", context=self._context)
        self.channels[topic] = channel

        def on_message(data: bytes) -> None:
            channel.log(data, log_time=time.time_ns())
            self.received += 1

        self._subscriptions[topic] = self._node.create_subscription(
            msg_type, topic, on_message, request_qos(publishers, QOS_DEPTH), raw=True)
        self._node.get_logger().info(f"serving {topic} [{type_name}]")


if __name__ == "__main__":
    sys.exit(main())
