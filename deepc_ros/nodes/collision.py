# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Two loops on one ROS domain.

A node that finds another node of its own name serving its topics stops (or refuses to start) with
exit code :data:`COLLISION_EXIT`, naming the other node.

Two demos started with the same ``ROS_DOMAIN_ID`` (and the same, default, namespace) would
otherwise cross their messages without a word: each controller sees both plants' steps as time
jumps and restarts its history, each plant takes whichever command comes, and both runs "finish".

* Plant and controller watch their own output (``zone_temperature_true``, ``reference``: topics
  nobody else publishes and whose subscribers nobody counts): a message on it from a publisher
  that is not this node but has this node's fully qualified name is another live loop. Traffic,
  not the graph, decides: a node that was SIGKILLed stays in the graph until its lease expires
  (~20 s with Fast DDS), and a restarted controller must not refuse to start because of it.
  A publisher of another name (a replay, a test's injector) is not a collision; the loop's own
  checks (command gate, fault handling) deal with its data. The node's own samples are told by
  its participant's GUID prefix. The watch's subscription is in a callback group no executor
  waits on; a timer reads its latest samples twice a second, so the node's own messages cost
  no executor wake-up per step.
* The recorder publishes nothing: before it creates its bag it watches the graph for up to
  ``collision_check`` s and refuses to start as soon as a node of its fully qualified name shows
  up in it.
  Two recorders of different names recording one loop are legitimate.
"""
from __future__ import annotations

import os
import time
import uuid
from typing import Any, Callable, Dict, List, Optional, Set, Tuple

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from std_msgs.msg import Empty

from deepc_ros.nodes.polled import PolledGroup, subscribe, take

__all__ = ["COLLISION_EXIT", "Collision", "CollisionWatch", "own_gid_prefix", "same_name_nodes"]

#: Exit code of a node that stopped (or did not start) because of another node of its name
#: (tests/soak.py uses the same code for "the domain is in use").
COLLISION_EXIT = 3

#: An endpoint id (the RTPS GUID, as rmw_fastrtps copies it) starts with the 12-byte prefix of
#: its participant; every endpoint of a node (one participant per context) shares it. A node's
#: own samples are told by this prefix, not by endpoint ids learned from the graph: the graph can
#: hold an earlier instance of the same name (a restart) whose endpoints come and go meanwhile.
GID_PREFIX_BYTES = 12

#: The watch reads its topic this often (s of wall-clock time), up to POLL_DEPTH samples each
#: time: a second loop publishing at the same rate shows among them within a poll or two, and the
#: node's own samples cost nothing per step (no executor wake-up).
POLL_S = 0.5
POLL_DEPTH = 16


class Collision(RuntimeError):
    """Another node of this node's fully qualified name is on the graph."""


def same_name_nodes(node: Node) -> int:
    """How many other nodes of the graph have this node's name and namespace."""
    me = (node.get_name(), node.get_namespace())
    return sum(1 for entry in node.get_node_names_and_namespaces() if tuple(entry) == me) - 1


def own_gid_prefix(node: Node, timeout_s: float = 2.0) -> Optional[bytes]:
    """The participant prefix of ``node``'s endpoint ids.

    Learned from a publisher on a hidden topic of a unique name (so the only publisher of that
    topic is this node's own).

    Parameters
    ----------
    node : Node
        The node.
    timeout_s : float
        How long to wait for the node's own endpoint to appear in its graph (it is there at once
        with Fast DDS; the wait is a bound, not a delay).

    Returns
    -------
    bytes or None
        The first :data:`GID_PREFIX_BYTES` bytes, or None if the endpoint did not appear.
    """
    topic = f"/_deepc_ros/self_{uuid.uuid4().hex}"
    probe = node.create_publisher(Empty, topic, 1)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            found = node.get_publishers_info_by_topic(topic)
            if found:
                return bytes(found[0].endpoint_gid)[:GID_PREFIX_BYTES]
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.002)
    finally:
        node.destroy_publisher(probe)


def _domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID", "0")


#: s between two looks at the graph while :func:`check_names` waits for discovery.
CHECK_POLL_S = 0.05


def check_names(node: Node, wait_s: float) -> None:
    """Raise :class:`Collision` if another node has this node's fully qualified name.

    The graph is looked at every :data:`CHECK_POLL_S` s for up to ``wait_s`` s: another node of
    the name ends the wait as soon as it shows up; a node alone waits all of it. Discovery of a
    node's name on one host takes from a few tens of ms to more than 2 s (Fast DDS, localhost),
    so ``wait_s`` bounds how late another run may be seen (the recorder's default: 5 s).

    Parameters
    ----------
    node : Node
        The node (its graph is discovered in the background; no spinning needed).
    wait_s : float
        Seconds to wait at most; 0 checks nothing.

    Raises
    ------
    Collision
        Naming the node and the domain.
    """
    if wait_s <= 0:
        return
    end = time.monotonic() + wait_s
    while same_name_nodes(node) == 0:
        if time.monotonic() >= end:
            return
        time.sleep(min(CHECK_POLL_S, max(0.0, end - time.monotonic())))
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
        self._prefix: Optional[bytes] = None
        self._foreign: Set[bytes] = set()
        self._group = PolledGroup()
        self._watched: List[Tuple[str, Any]] = []
        self._timer: Any = None

    def watch(self, msg_type: type, topic: str, qos: Any) -> bool:
        """Subscribe (raw, nothing decoded) to the node's ``topic`` to see who else publishes it.

        Parameters
        ----------
        msg_type : type
            The topic's message class.
        topic : str
            A topic this node publishes and no other node of its name should.
        qos : QoSProfile
            The subscription's QoS.

        Returns
        -------
        bool
            False (and nothing watched) if the node's own endpoint prefix could not be learned.
        """
        resolved = self.node.resolve_topic_name(topic)
        if self._prefix is None:
            self._prefix = own_gid_prefix(self.node)
        if self._prefix is None:
            self.node.get_logger().warning(
                f"collision check off for {resolved}: this node's own endpoints did not appear "
                "in its graph")
            return False
        polled = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=POLL_DEPTH,
                            reliability=getattr(qos, "reliability", QoSReliabilityPolicy.RELIABLE),
                            durability=QoSDurabilityPolicy.VOLATILE)
        sub, taken = subscribe(self.node, msg_type, resolved,
                               lambda _data, info: self._on_message(resolved, info), polled,
                               self._group, raw=True, fallback_qos=qos)
        if not taken:  # an rclpy without take: a plain subscription
            return True
        self._watched.append((resolved, sub))
        if self._timer is None:
            self._timer = self.node.create_timer(POLL_S, self.poll,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))
        return True

    def poll(self) -> None:
        """Read what arrived on the watched topics since the last poll: the latest POLL_DEPTH."""
        for topic, sub in self._watched:
            for _ in range(POLL_DEPTH):
                if self.collision is not None:
                    return
                taken = take(sub)
                if taken is None:
                    break
                self._on_message(topic, taken[1])

    def _on_message(self, topic: str, info: Dict[str, Any]) -> None:
        gid_info = (info or {}).get("publisher_gid")
        if not gid_info or self.collision is not None:
            return
        gid = bytes(gid_info["data"])
        if gid[:GID_PREFIX_BYTES] == self._prefix or gid in self._foreign:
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
