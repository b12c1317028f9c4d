# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``deepc-ros lifecycle NODE[,NODE...] COMMAND [COMMAND ...]``: drive managed nodes' lifecycles.

What ``ros2 lifecycle get|list|set`` does, for machines where the ``ros2`` command line is not
installed: it calls the node's standard lifecycle services ``<node>/get_state``,
``<node>/get_available_transitions`` and ``<node>/change_state`` (lifecycle_msgs), so either
tool works on either machine. Commands, run in order, each for every node named (a
comma-separated list: ``/zone_01/controller,/zone_02/controller`` configures all, then
activates all); the first that fails ends the run:

``get``
    Print the node's state: ``/controller: inactive [2]``.
``list``
    Print the transitions available from that state:
    ``/controller: activate [3]: inactive -> activating``.
``configure``, ``activate``, ``deactivate``, ``cleanup``, ``shutdown``
    Request the transition and print ``/controller: configure: unconfigured -> inactive``.

A refused transition prints why, on stderr, and exits 1: one that is not a transition of the
node's state (``activate is not a transition from state unconfigured (available: configure,
shutdown)``), or one whose callback failed, with the reason the node logged for it (read from
``/rosout``, e.g. ``configure failed: ident_bag ...: no such file or directory``). Exit 2: the
node's services did not answer within ``--timeout`` s.

Run it with the same ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` as the
nodes. :class:`LifecycleClient` is the same client for use in a process that has a node.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import Any, List, Optional, Sequence, Tuple

#: The transitions by label: their lifecycle_msgs/Transition id (shutdown's depends on the
#: state it starts from) and the primary state they end in when they succeed.
TRANSITIONS = {"configure": (1, "inactive"), "cleanup": (2, "unconfigured"),
               "activate": (3, "active"), "deactivate": (4, "inactive"),
               "shutdown": (None, "finalized")}
COMMANDS = ("get", "list") + tuple(TRANSITIONS)
#: s to wait after a refusal for the node's own reason to arrive on /rosout.
REASON_WAIT_S = 1.0


@dataclass(frozen=True)
class TransitionResult:
    """What a transition request did.

    Attributes
    ----------
    transition : str
        Its label (``configure``, ...).
    success : bool
        The node made it.
    before : str
        The node's state before the request.
    after : str or None
        Its state afterwards (None: not known, the node did not answer).
    reason : str
        Why it was refused (empty on success).
    """

    transition: str
    success: bool
    before: str
    after: Optional[str]
    reason: str = ""


class NoAnswer(RuntimeError):
    """The node's lifecycle services did not answer in time."""


def logger_name(node: str) -> str:
    """The logger name (``/rosout``'s ``name``) of a node.

    Parameters
    ----------
    node : str
        Fully qualified node name, e.g. ``/zone_01/controller``.

    Returns
    -------
    str
        E.g. ``zone_01.controller``.
    """
    return node.strip("/").replace("/", ".")


class LifecycleClient:
    """Blocking client of one managed node's lifecycle services.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the clients (and a /rosout subscription for the reasons).
    target : str
        Fully qualified name of the managed node (``/controller``).
    executor : rclpy.executors.Executor, optional
        Spun while waiting for an answer; None: another thread spins ``node``.
    """

    def __init__(self, node: Any, target: str, executor: Any = None) -> None:
        from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
        from rcl_interfaces.msg import Log
        from rclpy.qos import qos_profile_rosout_default

        self.node = node
        self.target = "/" + target.strip("/")
        self.executor = executor
        self._change = node.create_client(ChangeState, f"{self.target}/change_state")
        self._get = node.create_client(GetState, f"{self.target}/get_state")
        self._list = node.create_client(GetAvailableTransitions,
                                        f"{self.target}/get_available_transitions")
        self._logger = logger_name(self.target)
        self._logged: List[Tuple[int, int, str]] = []  # (stamp ns, level, text) of the target
        self._rosout = node.create_subscription(Log, "/rosout", self._on_log,
                                                qos_profile_rosout_default)

    def _on_log(self, msg: Any) -> None:
        if msg.name == self._logger and msg.level >= msg.WARN:
            self._logged.append((msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec,
                                 msg.level, msg.msg))

    def _wait(self, done: Any, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                return False
            if self.executor is not None:
                self.executor.spin_once(timeout_sec=0.05)
            else:
                time.sleep(0.01)
        return True

    def wait_for_services(self, timeout: float) -> bool:
        """Wait until the node's three services are there.

        Parameters
        ----------
        timeout : float
            Seconds at most.

        Returns
        -------
        bool
            True when all three are ready.
        """
        clients = (self._change, self._get, self._list)
        return self._wait(lambda: all(c.service_is_ready() for c in clients), timeout)

    def _call(self, client: Any, request: Any, timeout: float) -> Any:
        if not self._wait(client.service_is_ready, timeout):
            raise NoAnswer(f"{self.target}: lifecycle services not available within {timeout:g} s "
                           "(is the node running, a managed node, on the same ROS_DOMAIN_ID?)")
        future = client.call_async(request)
        if not self._wait(future.done, timeout) or future.result() is None:
            raise NoAnswer(f"{self.target}: no answer from {client.srv_name} within {timeout:g} s")
        return future.result()

    def get_state(self, timeout: float = 10.0) -> Tuple[int, str]:
        """The node's current state.

        Parameters
        ----------
        timeout : float
            Seconds to wait for the answer.

        Returns
        -------
        tuple of (int, str)
            Its lifecycle_msgs/State id and label (``(2, "inactive")``).

        Raises
        ------
        NoAnswer
            If the service did not answer in time.
        """
        from lifecycle_msgs.srv import GetState

        state = self._call(self._get, GetState.Request(), timeout).current_state
        return int(state.id), str(state.label)

    def available_transitions(self, timeout: float = 10.0) -> List[Tuple[str, int, str, str]]:
        """The transitions the node offers from its current state.

        Parameters
        ----------
        timeout : float
            Seconds to wait for the answer.

        Returns
        -------
        list of (str, int, str, str)
            Label, id, start state and goal state (a transition state, ``configuring``) of each.

        Raises
        ------
        NoAnswer
            If the service did not answer in time.
        """
        from lifecycle_msgs.srv import GetAvailableTransitions

        answer = self._call(self._list, GetAvailableTransitions.Request(), timeout)
        return [(str(t.transition.label), int(t.transition.id), str(t.start_state.label),
                 str(t.goal_state.label)) for t in answer.available_transitions]

    def change_state(self, transition: str, timeout: float = 10.0) -> TransitionResult:
        """Request a transition and say what came of it.

        Parameters
        ----------
        transition : str
            ``configure``, ``activate``, ``deactivate``, ``cleanup`` or ``shutdown``.
        timeout : float
            Seconds to wait for each answer.

        Returns
        -------
        TransitionResult
            Success, the states before and after, and the reason of a refusal: not a
            transition of the state the node is in, or what the node logged when it failed.

        Raises
        ------
        ValueError
            If ``transition`` is not one of the five.
        NoAnswer
            If a service did not answer in time.
        """
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        if transition not in TRANSITIONS:
            raise ValueError(f"transition {transition!r}: expected one of {', '.join(TRANSITIONS)}")
        _, before = self.get_state(timeout)
        offered = self.available_transitions(timeout)
        ids = {label: tid for label, tid, _, _ in offered}
        standard, goal = TRANSITIONS[transition]
        # Not offered: asked anyway (by its standard id), so that the node itself refuses it.
        tid = ids.get(transition, standard if standard is not None else
                      Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
        sent_ns = time.time_ns()
        request = ChangeState.Request()
        request.transition.id = int(tid)
        success = bool(self._call(self._change, request, timeout).success)
        if success and transition == "shutdown":
            return TransitionResult(transition, True, before, goal)  # the node may be gone
        try:
            after: Optional[str] = self.get_state(timeout)[1]
        except NoAnswer:
            after = None
        if success:
            return TransitionResult(transition, True, before, after)
        if transition not in ids:
            reason = (f"{transition} is not a transition from state {before} (available: "
                      f"{', '.join(label for label, *_ in offered) or 'none'})")
        else:
            reason = self._reason_since(sent_ns) or "the node logged no reason (see its log)"
        return TransitionResult(transition, False, before, after, reason)

    def _reason_since(self, sent_ns: int) -> str:
        """The warnings and errors the node logged since ``sent_ns`` (wall clock, ns)."""
        def lines() -> List[str]:
            # rcutils stamps log lines with the system clock, whatever the node's ROS clock.
            return [text for stamp, _level, text in self._logged if stamp >= sent_ns - 1_000_000]
        self._wait(lambda: bool(lines()), REASON_WAIT_S)
        return "; ".join(lines())

    def destroy(self) -> None:
        """Destroy the clients and the subscription (the node stays)."""
        for client in (self._change, self._get, self._list):
            self.node.destroy_client(client)
        self.node.destroy_subscription(self._rosout)


def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="deepc-ros lifecycle",
        description="Drive a managed node through its lifecycle services (like `ros2 lifecycle "
                    "get|list|set`): print its state or the transitions it offers, or request "
                    "transitions in order. Exit 0 done, 1 a transition refused (the reason is "
                    "printed), 2 no answer.")
    parser.add_argument("node", help="fully qualified name of the managed node, e.g. "
                        "/controller; several, comma-separated, are driven command by command")
    parser.add_argument("commands", nargs="+", choices=COMMANDS, metavar="COMMAND",
                        help=f"one or more of {', '.join(COMMANDS)}, run in order")
    parser.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for each answer of the node (default 10)")
    return parser.parse_args(argv)


def _run_command(client: LifecycleClient, command: str, timeout: float, prog: str) -> bool:
    """One command for one node, printed; False if a transition was refused."""
    target = client.target
    if command == "get":
        sid, label = client.get_state(timeout)
        print(f"{target}: {label} [{sid}]", flush=True)
    elif command == "list":
        for label, tid, start, goal in client.available_transitions(timeout):
            print(f"{target}: {label} [{tid}]: {start} -> {goal}", flush=True)
    else:
        result = client.change_state(command, timeout)
        if not result.success:
            now = f"; it is {result.after}" if result.after not in (None, result.before) else ""
            print(f"{prog}: {target} refused {command} in state {result.before}: "
                  f"{result.reason}{now}", file=sys.stderr)
            return False
        print(f"{target}: {command}: {result.before} -> {result.after}", flush=True)
    return True


def main(argv: Optional[List[str]] = None) -> int:
    """Run ``deepc-ros lifecycle NODE[,NODE...] COMMAND ...``; returns the exit code."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from deepc_ros.nodes.common import client_node

    prog = "deepc-ros lifecycle"
    # Discovery stays on this host unless the caller chose otherwise (docs/ros2_from_pip.md).
    with client_node("lifecycle", enable_rosout=False) as (node, executor):
        clients = [LifecycleClient(node, name, executor)
                   for name in args.node.split(",") if name.strip()]
        try:
            for command in args.commands:
                for client in clients:
                    if not _run_command(client, command, args.timeout, prog):
                        return 1
        except NoAnswer as exc:
            print(f"{prog}: {exc}", file=sys.stderr)
            return 2
        return 0


if __name__ == "__main__":
    sys.exit(main())
