# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Two loops on one ROS domain: a node that finds another node of its own name serving its topics
stops (or refuses to start) with exit code :data:`COLLISION_EXIT`, naming the other node.

Two demos started with the same ``ROS_DOMAIN_ID`` (and the same, default, namespace) would
otherwise cross their messages without a word: each controller sees both plants' steps as time
jumps and restarts its history, each plant takes whichever command comes, and both runs "finish".

* Plant and controller watch their own output (``zone_temperature_true``, ``reference``: topics
  nobody else publishes and whose subscribers nobody counts): a message on it from a publisher
  that is not this node but has this node's fully qualified name is another live loop. Traffic,
  not the graph, decides: a node that was SIGKILLed stays in the graph until its lease expires
  (~20 s with Fast DDS), and a restarted controller must not refuse to start because of it.
  A publisher of another name (a replay, a test's injector) is not a collision; the loop's own
  checks (command gate, fault handling) deal with its data.
* The recorder publishes nothing: it waits ``collision_check`` s for discovery before it creates
  its bag and refuses to start if the graph already holds a node of its fully qualified name.
  Two recorders of different names recording one loop are legitimate.
"""
from __future__ import annotations

import os
import time
from typing import Any, Callable, Dict, Optional, Set

from rclpy.node import Node

__all__ = ["COLLISION_EXIT", "Collision", "CollisionWatch", "publisher_gids", "same_name_nodes"]

#: Exit code of a node that stopped (or did not start) because of another node of its name
#: (tests/soak.py uses the same code for "the domain is in use").
COLLISION_EXIT = 3


class Collision(RuntimeError):
    """Another node of this node's fully qualified name is on the graph."""


def publisher_gids(node: Node, topic: str) -> Set[bytes]:
    """Endpoint ids of every publisher of the resolved ``topic`` that the graph knows."""
    return {bytes(p.endpoint_gid) for p in node.get_publishers_info_by_topic(topic)}


def same_name_nodes(node: Node) -> int:
    """How many other nodes of the graph have this node's name and namespace."""
    me = (node.get_name(), node.get_namespace())
    return sum(1 for entry in node.get_node_names_and_namespaces() if tuple(entry) == me) - 1


def _domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID", "0")


def check_names(node: Node, wait_s: float) -> None:
    """Wait ``wait_s`` s for discovery, then raise :class:`Collision` if another node has this
    node's fully qualified name.

    Parameters
    ----------
    node : Node
        The node (its graph is discovered in the background; no spinning needed).
    wait_s : float
        Seconds to wait; 0 checks nothing.

    Raises
    ------
    Collision
        Naming the node and the domain.
    """
    if wait_s <= 0:
        return
    time.sleep(wait_s)
    if same_name_nodes(node) > 0:
        raise Collision(
            f"another node {node.get_fully_qualified_name()} is already on ROS_DOMAIN_ID "
            f"{_domain()} (another run on this domain?); nothing was started: pick another "
            "ROS_DOMAIN_ID, namespace or node name")


class CollisionWatch:
    """Watches one of the node's own output topics for messages of another node of its name.

    Parameters
    ----------
    node : Node
        The node.
    role : str
        ``plant`` or ``controller`` (for the message).
    """

    def __init__(self, node: Node, role: str) -> None:
        self.node = node
        self.role = role
        self.collision: Optional[str] = None
        #: Called once with the message when a collision is found (run_node: stop the node).
        self.on_collision: Optional[Callable[[str], None]] = None
        self._own: Dict[str, Set[bytes]] = {}
        self._foreign: Set[bytes] = set()

    def own_publisher(self, create: Callable[[], Any], topic: str) -> Any:
        """Create the node's publisher of ``topic`` with ``create()`` and remember its endpoint id
        (the graph's publishers before and after: a node's own endpoints are known at once).

        Parameters
        ----------
        create : callable
            Creates and returns the publisher.
        topic : str
            Its (relative) topic name.

        Returns
        -------
        rclpy.publisher.Publisher
            What ``create()`` returned.
        """
        resolved = self.node.resolve_topic_name(topic)
        before = publisher_gids(self.node, resolved)
        pub = create()
        self._own[resolved] = publisher_gids(self.node, resolved) - before
        return pub

    def watch(self, msg_type: type, topic: str, qos: Any) -> bool:
        """Subscribe (raw, nothing decoded) to the node's own ``topic`` to see who else publishes it.

        Parameters
        ----------
        msg_type : type
            The topic's message class.
        topic : str
            A topic created with :meth:`own_publisher`.
        qos : QoSProfile
            The subscription's QoS.

        Returns
        -------
        bool
            False (and nothing watched) if the node's own endpoint id could not be told apart.
        """
        resolved = self.node.resolve_topic_name(topic)
        if len(self._own.get(resolved, ())) != 1:
            self.node.get_logger().warning(
                f"collision check off for {resolved}: this node's own publisher could not be "
                "told apart in the graph")
            return False
        self.node.create_subscription(msg_type, resolved,
                                      lambda _data, info: self._on_message(resolved, info),
                                      qos, raw=True)
        return True

    def _on_message(self, topic: str, info: Dict[str, Any]) -> None:
        gid_info = (info or {}).get("publisher_gid")
        if not gid_info or self.collision is not None:
            return
        gid = bytes(gid_info["data"])
        if gid in self._own.get(topic, ()) or gid in self._foreign:
            return
        name, namespace = self.node.get_name(), self.node.get_namespace()
        for pub in self.node.get_publishers_info_by_topic(topic):
            if bytes(pub.endpoint_gid) != gid:
                continue
            if pub.node_name == name and pub.node_namespace == namespace:
                self.report(
                    f"another {self.role} node {self.node.get_fully_qualified_name()} (endpoint "
                    f"{gid.hex()[:24]}) publishes {topic} on ROS_DOMAIN_ID {_domain()}: two loops "
                    "share this domain and namespace; stopping (run each loop on its own "
                    "ROS_DOMAIN_ID or namespace)")
            else:
                self._foreign.add(gid)  # another name: not a second loop (its data are checked)
            return
        # Not in the graph yet: looked up again at its next message.

    def report(self, text: str) -> None:
        """Record the collision (the first one), log it and call :attr:`on_collision`."""
        if self.collision is not None:
            return
        self.collision = text
        self.node.get_logger().error(text)
        if self.on_collision is not None:
            self.on_collision(text)
