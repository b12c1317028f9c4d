# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Replay node ``replay``: publishes a recorded bag again, like ``ros2 bag play``.

    replay_node BAG [--rate R] [--topics T ...] [--loop] [--start S] [--duration D]
                    [--clock auto|log|off] [--wait-subscribers N | --no-wait] [--wait-all]
                    [--wait-for NODE ...] [--wait-timeout S] [--delay S] [--qos-depth N]
                    [--ros-args ...]

(also ``deepc-ros replay ...``). The recorded messages (CDR bytes, unchanged) go out on their
topics in recorded order, with the recorded relative timing divided by ``--rate`` (default 1;
0 = as fast as possible; the publishers then keep the whole pass, so a reliable subscriber
gets every message as long as its own queue does not overflow), with the QoS profiles stored
in the bag (:mod:`deepc_ros.bags.replay`). ``/clock``: a recorded ``/clock`` topic (the plant's
simulation time) is replayed as it is; without one, or with ``--clock log``, the node
publishes ``/clock`` from the recorded log times, before every message and at ``--clock-hz``
while it waits, so that ``use_sim_time`` nodes follow the recording.

Before the first message the node waits until the writer of at least one replayed topic (of
the ``--topics`` named, if given: only those are replayed) has matched ``--wait-subscribers``
subscribers (default 1; the publisher's matched count, not the graph: what a writer publishes
before it matched a volatile reader never reaches that reader), then plays every replayed
topic, those without a subscriber too, as ``ros2 bag play`` plays to whoever listens; with
``--wait-all``, until every replayed topic has (the strict wait: a subscriber of a few topics
only keeps it waiting). With ``--wait-for recorder`` it also waits until that node subscribes
to every replayed topic; then ``WAIT_SETTLE_S`` for the reader's side of the match, then
``--delay`` seconds (before every pass, as ``ros2 bag play --delay``). The log-time ``/clock``
is not waited for. After ``--wait-timeout`` seconds (default 10) without the match it exits 1
with a message naming the topics and publishes nothing; ``--no-wait`` publishes at once (the
first messages may then reach nobody).

The window (``--start``, ``--duration`` in recorded seconds from the bag's first message) is
read into memory before rclpy starts, so a bad bag fails before anything is published: exit 2
with a message naming the file. A truncated bag is replayed as far as it was recovered, with a
warning. At the end it waits (5 s at most) until subscribers acknowledged everything, prints
``replay: N messages ...`` with the timing error, and exits 0 (also on SIGINT/SIGTERM).
"""
from __future__ import annotations

import argparse
import gc
import os
import sys
import time
import warnings
from collections import Counter
from dataclasses import replace
from typing import Any, Dict, List, Optional, Sequence

from deepc_ros.bags.bagfile import BagError, BagReader, BagTruncatedWarning
from deepc_ros.bags.replay import (CLOCK_MODES, ReplayPlan, ReplayQos, plan_replay, topic_qos,
                                   unmatched_topics)
from deepc_ros.ros import wire

NODE_NAME = "replay"
WAIT_SETTLE_S = 0.5  # after the match: the remote end of discovery (as the plant's startup_delay)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="replay_node", description="Publish a recorded bag again "
                                "(like `ros2 bag play`), with its timing, QoS and /clock.")
    p.add_argument("bag", metavar="BAG", help="bag folder or .mcap file")
    p.add_argument("--rate", type=float, default=1.0,
                   help="speed factor of the recorded timing (default 1; 0 = as fast as possible)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    p.add_argument("--loop", action="store_true", help="start over at the end, until stopped")
    p.add_argument("--start", type=float, default=0.0, metavar="S",
                   help="skip the first S recorded seconds")
    p.add_argument("--duration", type=float, default=None, metavar="D",
                   help="replay D recorded seconds from --start")
    p.add_argument("--clock", choices=CLOCK_MODES, default="auto",
                   help="auto (default): the recorded /clock, else /clock from the log times; "
                        "log: always from the log times; off: no clock of our own")
    p.add_argument("--clock-hz", type=float, default=40.0,
                   help="/clock rate while waiting between messages (default 40)")
    p.add_argument("--wait-for", nargs="+", default=[], metavar="NODE",
                   help="also wait until these nodes subscribe to every replayed topic")
    p.add_argument("--wait-subscribers", type=int, default=None, metavar="N",
                   help="before the first message, wait until a replayed topic (with "
                        "--wait-all: every one) has N matched subscribers (default 1)")
    p.add_argument("--wait-all", action="store_true",
                   help="wait until every replayed topic has its matched subscribers, not one")
    p.add_argument("--no-wait", action="store_true",
                   help="publish at once, matched or not (subscribers may miss the start)")
    p.add_argument("--wait-timeout", type=float, default=10.0, metavar="S",
                   help="give up waiting after S seconds, exit 1 (default 10)")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="sleep S seconds before each pass, after the wait (as ros2 bag play)")
    p.add_argument("--qos-depth", type=int, default=wire.LOOP_QOS_DEPTH,
                   help="keep-last depth where the bag does not say (default 1000)")
    args = p.parse_args(list(argv))
    if not args.rate >= 0:
        p.error(f"--rate {args.rate}: expected >= 0")
    if args.start < 0 or (args.duration is not None and not args.duration > 0):
        p.error("--start must be >= 0 and --duration > 0")
    if args.qos_depth < 1 or not args.clock_hz > 0:
        p.error("--qos-depth must be >= 1 and --clock-hz > 0")
    if args.no_wait and args.wait_subscribers is not None:
        p.error("--no-wait and --wait-subscribers contradict each other: give one of them")
    if args.no_wait and args.wait_all:
        p.error("--no-wait and --wait-all contradict each other: give one of them")
    if args.wait_subscribers is None:
        args.wait_subscribers = 0 if args.no_wait else 1
    elif args.wait_subscribers < 1:
        p.error(f"--wait-subscribers {args.wait_subscribers}: expected >= 1 (--no-wait: none)")
    if not args.wait_timeout > 0 or not args.delay >= 0:
        p.error(f"--wait-timeout {args.wait_timeout:g}, --delay {args.delay:g}: expected a "
                "timeout > 0 and a delay >= 0")
    return args


def _qos_profile(q: ReplayQos) -> Any:
    from rclpy.duration import Duration
    from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSLivelinessPolicy, QoSProfile,
                           QoSReliabilityPolicy)

    profile = QoSProfile(
        history=(QoSHistoryPolicy.KEEP_ALL if q.history == "keep_all"
                 else QoSHistoryPolicy.KEEP_LAST),
        depth=q.depth,
        reliability=(QoSReliabilityPolicy.RELIABLE if q.reliability == "reliable"
                     else QoSReliabilityPolicy.BEST_EFFORT),
        durability=(QoSDurabilityPolicy.TRANSIENT_LOCAL if q.durability == "transient_local"
                    else QoSDurabilityPolicy.VOLATILE),
        liveliness={"automatic": QoSLivelinessPolicy.AUTOMATIC,
                    "manual_by_topic": QoSLivelinessPolicy.MANUAL_BY_TOPIC}.get(
                        q.liveliness, QoSLivelinessPolicy.SYSTEM_DEFAULT))
    for name in ("deadline", "lifespan", "liveliness_lease_duration"):
        ns = getattr(q, f"{name}_ns")
        if ns is not None:
            setattr(profile, name, Duration(nanoseconds=ns))
    return profile


class Player:
    """Publishers for a plan and the timed loop that feeds them."""

    def __init__(self, node: Any, plan: ReplayPlan, depth: int, clock_hz: float,
                 rate: float) -> None:
        self.node = node
        self.plan = plan
        self.clock_period = 1.0 / clock_hz
        self.publishers: Dict[str, Any] = {}
        counts = Counter(m.topic for m in plan.messages)
        for topic, info in plan.topics.items():
            try:
                msg_type = wire.message_type(info.type)
            except (ImportError, AttributeError, ValueError) as exc:
                raise BagError(f"{plan.bag}: topic {topic} has type {info.type!r}, which is not "
                               f"installed here ({exc})") from None
            qos = topic_qos(info, depth)
            if rate == 0 and qos.history == "keep_last":
                # As fast as possible: the writer keeps the whole pass, so that a reliable
                # reader that lags behind still gets every message (no ack round trips, which
                # Fast DDS answers only at its heartbeat period).
                qos = replace(qos, depth=max(qos.depth, counts[topic]))
            self.publishers[topic] = node.create_publisher(msg_type, topic, _qos_profile(qos))
        self.clock_pub = None
        if plan.publish_clock:
            from rosgraph_msgs.msg import Clock

            self._clock_msg = Clock()
            qos = _qos_profile(topic_qos(plan.topics[wire.CLOCK], depth)
                               if wire.CLOCK in plan.topics else ReplayQos(depth=depth))
            self.clock_pub = node.create_publisher(Clock, wire.CLOCK, qos)
        self.lateness_s: List[float] = []
        self.published = 0
        self._last_clock = -1

    def all_publishers(self) -> List[Any]:
        return list(self.publishers.values()) + ([self.clock_pub] if self.clock_pub else [])

    def unmatched(self, wanted: int) -> List[str]:
        """The replayed topics with fewer than ``wanted`` matched subscribers.

        A recorded /clock is included, the log-time /clock not: it is the replay's own time
        source.
        """
        matched = {t: pub.get_subscription_count() for t, pub in self.publishers.items()}
        discovered = {t: len(self.node.get_subscriptions_info_by_topic(t))
                      for t, n in matched.items() if n < wanted}
        return unmatched_topics(matched, discovered, wanted)

    def any_matched(self, wanted: int) -> bool:
        """Whether at least one replayed topic has ``wanted`` matched subscribers."""
        return any(pub.get_subscription_count() >= wanted for pub in self.publishers.values())

    def missing(self, nodes: Sequence[str]) -> List[str]:
        """``node: topic`` for every awaited node that does not yet subscribe to a topic."""
        out = []
        topics = list(self.publishers) + ([wire.CLOCK] if self.clock_pub else [])
        for wanted in nodes:
            for topic in topics:
                subs = self.node.get_subscriptions_info_by_topic(topic)
                if not any(s.node_name == wanted.rsplit("/", 1)[-1] for s in subs):
                    out.append(f"{wanted}: {topic}")
        return out

    def _publish_clock(self, ns: int) -> None:
        if self.clock_pub is None or ns <= self._last_clock:
            return
        self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(ns, 1_000_000_000)
        self.clock_pub.publish(self._clock_msg)
        self._last_clock = ns

    def play_once(self, rate: float, stopped: Any) -> bool:
        """One pass over the plan; False if stopped on the way."""
        # A full garbage collection pauses ~10 ms: collect and freeze the heap before the pass,
        # and keep the collector off during it (the loop creates no reference cycles).
        gc.collect()
        gc.freeze()
        enabled = gc.isenabled()
        gc.disable()
        try:
            return self._play(rate, stopped)
        finally:
            if enabled:
                gc.enable()

    def _play(self, rate: float, stopped: Any) -> bool:
        t0 = time.monotonic()
        self._last_clock = -1
        for message in self.plan.messages:
            due = t0 + self.plan.due_s(message, rate)
            while True:  # sleep in slices: stay responsive to a stop, tick the clock
                now = time.monotonic()
                if stopped():
                    return False
                if now >= due:
                    break
                if self.clock_pub is not None:
                    self._publish_clock(min(self.plan.clock_ns(now - t0, rate),
                                            message.log_time_ns))
                time.sleep(min(due - now, self.clock_period if self.clock_pub else 0.1))
            self._publish_clock(message.log_time_ns)
            self.publishers[message.topic].publish(message.data)  # the recorded CDR bytes
            if rate > 0:
                self.lateness_s.append(time.monotonic() - due)
            self.published += 1
        return True


def _percentile(values: List[float], q: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100.0 * (len(s) - 1))))]


def _sleep_delay(executor: Any, delay_s: float, stop: Any) -> bool:
    """``--delay``: spin (graph and matched events keep flowing) for ``delay_s`` seconds.

    False if stopped meanwhile.
    """
    if delay_s > 0:
        from deepc_ros.nodes.common import wait_until

        wait_until(executor, lambda: stop.is_set(), delay_s, stop)
    return not stop.is_set()


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Replay a bag; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # Discovery stays on this host unless the caller chose otherwise (docs/ros2_from_pip.md).
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    args = parse_args(remove_ros_args(argv))
    try:  # everything about the bag before any DDS traffic
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", BagTruncatedWarning)
            reader = BagReader(args.bag)
        for w in caught:
            print(f"{NODE_NAME}: warning: {w.message}", file=sys.stderr)
        plan = plan_replay(reader, args.topics, args.start, args.duration, args.clock)
    except (BagError, ValueError) as exc:
        print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
        return 2
    if not plan.messages:
        print(f"{NODE_NAME}: {args.bag}: no messages in the chosen topics and window",
              file=sys.stderr)
        return 2

    from deepc_ros.nodes.common import (StopFlag, shutdown, use_dds_profile, wait_all_acked,
                                        wait_until)

    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    use_dds_profile()
    rclpy.init(args=["replay_node", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    node = None
    executor = None
    try:
        node = rclpy.create_node(NODE_NAME)
        try:
            player = Player(node, plan, args.qos_depth, args.clock_hz, args.rate)
        except BagError as exc:
            print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if args.wait_subscribers or args.wait_for:
            # One timeout for both waits. The writers' matched counts are what decides: a
            # node in the graph is not yet a matched reader, and what a writer publishes
            # before it matched a volatile reader never reaches that reader.
            def matched() -> bool:
                if not args.wait_subscribers:
                    return True
                if args.wait_all:
                    return not player.unmatched(args.wait_subscribers)
                return player.any_matched(args.wait_subscribers)

            def ready() -> bool:
                return matched() and not (args.wait_for and player.missing(args.wait_for))

            if not wait_until(executor, ready, args.wait_timeout, stop):
                if not stop.is_set():
                    unmatched = (player.unmatched(args.wait_subscribers)
                                 if not matched() else [])
                    missing = player.missing(args.wait_for) if args.wait_for else []
                    what = ([f"{len(unmatched)} of {len(player.publishers)} replayed topics "
                             f"without {args.wait_subscribers} matched subscriber"
                             f"{'s' if args.wait_subscribers > 1 else ''}"
                             f"{' (--wait-all)' if args.wait_all else ''}: "
                             f"{', '.join(unmatched)}"] if unmatched else [])
                    what += [f"not subscribed by --wait-for: {', '.join(missing)}"] \
                        if missing else []
                    print(f"{NODE_NAME}: error: after {args.wait_timeout:g} s "
                          f"(--wait-timeout): {'; '.join(what)}. Nothing was published "
                          "(--no-wait publishes anyway)", file=sys.stderr)
                return 1
            # The writer has matched; the reader's side of the match may come a moment later.
            # Reliable writers keep their history (at rate 0 the whole pass), so a reliable
            # reader asks for what it missed on the writer's next heartbeat; the settle is for
            # best-effort readers.
            wait_until(executor, lambda: False, WAIT_SETTLE_S, stop)
        started = time.monotonic()
        passes = 0
        while (not stop.is_set() and _sleep_delay(executor, args.delay, stop)
               and player.play_once(args.rate, stop.is_set)):
            passes += 1
            if not args.loop:
                break
        wall = time.monotonic() - started
        if not wait_all_acked(player.all_publishers(), 5.0):
            print(f"{NODE_NAME}: warning: not every subscriber acknowledged within 5 s",
                  file=sys.stderr)
        late = [1e3 * x for x in player.lateness_s]
        timing = (f"lateness median {_percentile(late, 50):.3f} ms, p99 "
                  f"{_percentile(late, 99):.3f} ms, max {max(late):.3f} ms" if late
                  else "no timing (as fast as possible)")
        print(f"{NODE_NAME}: {player.published} messages on {len(plan.topics)} topics from "
              f"{args.bag} in {wall:.3f} s ({passes} pass{'es' if passes != 1 else ''}, rate "
              f"{args.rate:g}{', stopped' if stop.is_set() else ''}); {timing}", flush=True)
        return 0
    finally:
        shutdown(executor, node, stop)


if __name__ == "__main__":
    sys.exit(main())
