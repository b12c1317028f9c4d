# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Recorder node: writes topics into a rosbag2 bag folder with MCAP storage.

A small stand-in for ``ros2 bag record -s mcap`` where rosbag2 is not installed (pip wheels).
Messages are taken serialized (``raw=True``) and stored as they came, so the node needs no
knowledge of the types beyond their importability.

Parameters (the fields of :class:`deepc_ros.ros.node_params.RecorderNodeParams`, declared from them;
``config/recorder.yaml`` is generated from the same fields):

``out`` (string)
    Bag folder to create; default ``rosbag2_YYYY_MM_DD-HH_MM_SS`` in the working directory.
``topics`` (string array)
    Topics to record; empty (default) records every topic except ``/rosout``,
    ``/parameter_events``, ``/diagnostics``, lifecycle events (``<node>/transition_event``)
    and hidden topics. Each topic's type is discovered from the graph and
    the topic is subscribed as soon as a publisher shows up.
``discovery_period`` (double, s)
    How often the graph is polled for new topics and publishers (default 0.2).
``qos_depth`` (int)
    History depth of the recording subscriptions (default 10000 per topic): a reliable
    reader acknowledges a sample once it is in this queue, so the recorder loses the oldest
    samples of a topic only when it falls more than ``qos_depth`` messages of that topic behind
    (on a saturated machine, N zones, or a replay at full speed: depth 1000 lost messages there);
    never blocking the publishers (no KEEP_ALL back-pressure on a control loop). The queues
    grow only as far as the recorder lags (a few hundred bytes per message).
``poll_period`` (double, s)
    Every topic's queue is read in batches this often (default 0.02) by a timer: the
    subscriptions sit in a callback group no executor waits on, which saves rclpy's wake-up and
    wait-set rebuild per message, most of what a message cost the recorder; the log time is the
    middleware's receive time (never before the topic's previous message's: a sample repaired
    by a retransmission arrives after later ones but is delivered first). While nothing
    arrives the period doubles per empty poll, up to 8 x ``poll_period``, and returns to
    ``poll_period`` at the first message. 0: a callback per message.
``chunk_size`` (int, bytes), ``flush_interval`` (double, s), ``metadata_interval`` (double, s)
    Passed to :class:`deepc_ros.bags.bagfile.BagWriter`; a SIGKILL loses about ``flush_interval``.

Who sent each message: every message goes into the MCAP channel of its publisher (one channel
per topic and publishing node, :meth:`deepc_ros.bags.bagfile.BagWriter.add_publisher`; the
channel's metadata ``publisher`` is the node's fully qualified name, ``publisher_gid`` its
endpoint id), so the bag keeps everything on the wire and the bag tools can tell the loop's own
messages from anyone else's (:attr:`deepc_ros.bags.bagfile.BagMessage.publisher`). A publisher
whose node name the graph does not know yet is asked again (at most every ``NAME_RETRY_S``);
its messages wait meanwhile, at most ``NAME_WAIT_S`` (then, and at the stop, they are written
on a channel with an empty ``publisher``). A message without a publisher id goes to the topic's
first channel (no ``publisher``). ``metadata.yaml`` lists each topic once.

Stop with SIGINT or SIGTERM: every queue is drained of what had arrived before the signal
(``drain_timeout``; a loop that goes on publishing does not keep the recorder), the bag is finished
(MCAP summary, final ``metadata.yaml``) and ``received N, written N, lost L`` is printed per
topic (with its publishers' ranges of sequence numbers) and in total to stderr; the exit code is
0. ``received`` and ``written`` are what is in the bag; ``lost`` is what gaps in the publishers'
sequence numbers show was dropped before the callback ran (a queue that overflowed).

Health: a ``DiagnosticArray`` on ``/diagnostics`` every second of wall-clock time (received,
written, lost, lag; levels in :mod:`deepc_ros.ros.diagnostics`). ``/diagnostics`` itself is not
recorded unless named in ``topics``.

Failures: an output folder that cannot be written (or no space at all) stops the node at start
with a message naming the folder (exit code 2, like a bad parameter: unknown key, wrong type or
missing params file). A write error while recording (disk full) is reported with the number of
messages kept, the node stops recording and exits with code 1; the bag keeps everything up to
its last flush (about ``flush_interval``), readable (as a truncated file) and counted in
``metadata.yaml``.

Run every process that starts rclpy with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (or a
deliberate ``SUBNET``/Fast DDS profile on multi-host deployments) and an explicit
``ROS_DOMAIN_ID``.
"""
from __future__ import annotations

import sys
import time
from datetime import datetime
from typing import Any, Dict, List, Optional, Sequence, Tuple

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from deepc_ros.bags.bagfile import BagError, BagWriter, qos_profiles_yaml
from deepc_ros.nodes import common as c
from deepc_ros.nodes.collision import check_names
from deepc_ros.nodes.polled import PolledGroup, subscribe, take
from deepc_ros.ros import diagnostics, wire
from deepc_ros.ros.diagnostics import SequenceGaps, publisher_of
from deepc_ros.ros.node_params import RecorderNodeParams

NODE_NAME = "recorder"
# /diagnostics is wall-clock timed, not per step: recording it by default would make the bags
# of two equal runs differ. Name it in ``topics`` to record it.
EXCLUDED_BY_DEFAULT = frozenset({"/rosout", "/parameter_events", wire.DIAGNOSTICS})
# A managed node's lifecycle events (``<node>/transition_event``), like /parameter_events: when
# they come depends on who drives the node and when, not on the steps.
EXCLUDED_SUFFIX = "/transition_event"
#: Messages taken per topic in one poll (poll_period): at 1000 lockstep steps/s a topic gets
#: ~20 in a 20 ms poll; a backlog is worked off over the following polls.
POLL_BATCH = 1000
#: An idle recorder polls at most this many times less often than ``poll_period``.
POLL_IDLE_FACTOR = 8
#: The drain ends after at least this long [s] (and three spins) with nothing that had arrived
#: before the stop.
DRAIN_QUIET_S = 0.06
#: A publisher the graph has not named yet is looked up again at most this often [s] ...
NAME_RETRY_S = 0.05
#: ... and its messages wait at most this long [s] for its name (then: written unnamed).
NAME_WAIT_S = 2.0


def _qos_as_dict(qos: QoSProfile) -> Dict[str, Any]:
    return {
        "history": int(qos.history),
        "depth": int(qos.depth),
        "reliability": int(qos.reliability),
        "durability": int(qos.durability),
        "deadline": qos.deadline.nanoseconds,
        "lifespan": qos.lifespan.nanoseconds,
        "liveliness": int(qos.liveliness),
        "liveliness_lease_duration": qos.liveliness_lease_duration.nanoseconds,
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def request_qos(publishers: Sequence[TopicEndpointInfo], depth: int) -> QoSProfile:
    """A subscription QoS that matches every current publisher (rosbag2's adaptation rule).

    Reliable only if all publishers are, transient-local only if all publishers are.
    """
    profiles = [p.qos_profile for p in publishers]
    reliable = bool(profiles) and all(
        p.reliability == QoSReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(
        p.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=QoSHistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=QoSReliabilityPolicy.RELIABLE if reliable else QoSReliabilityPolicy.BEST_EFFORT,
        durability=(QoSDurabilityPolicy.TRANSIENT_LOCAL if latched
                    else QoSDurabilityPolicy.VOLATILE),
    )


class RecorderNode(Node):
    """Subscribes (raw) to the configured topics as they appear and writes them to a bag."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        files = c.node_params_files(kwargs.get("cli_args"))
        specs = c.declare_params(self, RecorderNodeParams, files)
        c.check_overrides(self, files)  # before the bag folder is created
        #: Every parameter, validated once (deepc_ros/ros/node_params.py).
        self.params: RecorderNodeParams = c.params_from_node(self, RecorderNodeParams, specs)
        p = self.params
        out = p.out or datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        topics, period, self._depth = p.topics, p.discovery_period, p.qos_depth
        chunk_size, flush_interval = p.chunk_size, p.flush_interval
        metadata_interval = p.metadata_interval

        self._wanted = [self.resolve_topic_name(t) for t in topics if t]
        # Another recorder of this name (a second run on this domain): refuse before the bag.
        check_names(self, p.collision_check)
        self._bag = BagWriter(out, chunk_size=chunk_size, flush_interval=flush_interval,
                              metadata_interval=metadata_interval)
        self._received: Dict[str, int] = {}
        self._last_log_ns: Dict[str, int] = {}  # per topic: the last message's log time
        #: Messages lost before the callback ran, per topic (publishers' sequence gaps).
        self.gaps = SequenceGaps()
        self._latched: set = set()  # transient-local topics: no lag (their sample may be old)
        self._lag_ns = 0  # the largest lag since the last report
        self._stop_ns: Optional[int] = None  # wall time of the stop request, while draining
        self._taken_before_stop = 0  # messages received before it, taken while draining
        self._diag_timer = c.diagnostics_timer(self, self.diagnostic_report,
                                               lambda: self.get_namespace().strip("/") or "all")
        self._skipped: set = set()  # topics that cannot be recorded (warned once)
        self._recorded_subs: Dict[str, Any] = {}
        # (topic, publisher gid) -> its channel; publishers not named yet -> their messages
        self._channels: Dict[Tuple[str, bytes], int] = {}
        self._unnamed: Dict[Tuple[str, bytes], List[Tuple[bytes, int, int, int]]] = {}
        self._unnamed_since: Dict[Tuple[str, bytes], float] = {}
        self._asked: Dict[Tuple[str, bytes], float] = {}
        # Read in batches by a timer (no executor wake-up per message), or a callback each.
        self._polled = PolledGroup() if p.poll_period > 0 else None
        self._poll_timer = None
        if self._polled is not None:
            self._poll_timer = self.create_timer(p.poll_period, self._poll_tick)
        self.get_logger().info(
            f"recording {', '.join(self._wanted) if self._wanted else 'all topics'} "
            f"into {self._bag.folder}")
        self.create_timer(period, self._discover)
        # Flush on a timer too, so that a message followed by silence is on disk within ~1 s.
        self.create_timer(min(0.2, flush_interval / 2), self._bag.maybe_flush)
        self._discover()

    @property
    def bag(self) -> BagWriter:
        return self._bag

    @property
    def total_received(self) -> int:
        return sum(self._received.values())

    def _is_wanted(self, topic: str) -> bool:
        if self._wanted:
            return topic in self._wanted
        return (topic not in EXCLUDED_BY_DEFAULT and not topic.endswith(EXCLUDED_SUFFIX)
                and not topic_or_service_is_hidden(topic))

    def _discover(self) -> None:
        if self._bag.failed:
            return  # the bag stopped on a write error; main() reports it and exits
        if self._unnamed:
            self._write_unnamed()
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded_subs or topic in self._skipped:
                continue
            if not self._is_wanted(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # QoS and type are taken from publishers: wait for one
            type_name = types[0] if len(types) == 1 else self._loop_type(topic, types)
            if type_name is None:
                self.get_logger().warning(f"{topic} has several types {types}; not recorded")
                self._skipped.add(topic)
                continue
            if len(types) > 1:
                # A foreign publisher of another type must not cost the loop's record.
                self.get_logger().warning(
                    f"{topic} has several types {types}: recording the loop's {type_name}; "
                    "the others' publishers never match it")
            self._subscribe(topic, type_name, [pub for pub in publishers
                                               if pub.topic_type == type_name] or publishers)

    @staticmethod
    def _loop_type(topic: str, types: Sequence[str]) -> Optional[str]:
        """The loop's own type of a loop topic (``wire.TOPIC_TYPES``) if it is among ``types``."""
        want = wire.TOPIC_TYPES.get(wire.base_name(topic) if topic != wire.CLOCK else topic)
        return want if want in types else None

    def _subscribe(self, topic: str, type_name: str,
                   publishers: List[TopicEndpointInfo]) -> None:
        try:
            msg_type = wire.message_type(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            self.get_logger().warning(f"{topic}: type {type_name} is not installed ({exc}); "
                                      "not recorded")
            self._skipped.add(topic)
            return
        hashes = [str(p.topic_type_hash) for p in publishers]
        type_hash = next((h for h in hashes if h.startswith("RIHS")), "")
        offered = qos_profiles_yaml([_qos_as_dict(p.qos_profile) for p in publishers])
        try:
            self._bag.add_topic(topic, type_name, offered, type_hash)
        except BagError:
            if self._bag.failed:
                return  # a write error (disk full): main() reports it and exits
            raise
        qos = request_qos(publishers, self._depth)
        self._received[topic] = 0
        if qos.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL:
            self._latched.add(topic)

        def on_message(data: bytes, info: Dict[str, Any]) -> None:
            self._on_message(topic, data, info)

        if self._polled is None:
            sub = self.create_subscription(msg_type, topic, on_message, qos, raw=True)
        else:
            sub, polled = subscribe(self, msg_type, topic, on_message, qos, self._polled,
                                    raw=True)
            if not polled:  # this rclpy cannot take: callbacks from now on
                self._polled = None
        self._recorded_subs[topic] = sub
        self.get_logger().info(
            f"subscribed to {topic} [{type_name}] "
            f"({qos.reliability.name.lower()}, {qos.durability.name.lower()})")

    def _poll_tick(self) -> None:
        """The poll timer: back off while nothing comes, back to ``poll_period`` once it does.

        Each wake-up of rclpy's executor costs about a millisecond of CPU here, so polling an
        idle loop every 20 ms alone took ~5 % of a core. The period doubles after each empty
        poll, up to :data:`POLL_IDLE_FACTOR` x ``poll_period``; what arrives meanwhile waits
        in its queue (``qos_depth``), its log time the middleware's receive time.
        """
        base = int(self.params.poll_period * 1e9)
        timer = self._poll_timer
        period = base if self.poll() else min(timer.timer_period_ns * 2, base * POLL_IDLE_FACTOR)
        if period != timer.timer_period_ns:
            timer.timer_period_ns = period
            timer.reset()  # the next poll one new period from now

    def poll(self) -> int:
        """Write what waits in every recorded topic's queue; returns how many messages.

        At most :data:`POLL_BATCH` per topic and call, so that one flooded topic cannot hold the
        others (and the flush timer) up; the next poll takes the rest.
        """
        if self._unnamed:
            self._write_unnamed()
        if self._polled is None:
            return 0
        taken = 0
        for topic, sub in list(self._recorded_subs.items()):
            if sub.callback_group is not self._polled:
                continue  # subscribed with a callback (this rclpy cannot take)
            for _ in range(POLL_BATCH):
                got = take(sub)
                if got is None:
                    break
                self._on_message(topic, got[0], got[1])
                taken += 1
        return taken

    def _on_message(self, topic: str, data: bytes, info: Dict[str, Any]) -> None:
        now_ns = time.time_ns()
        # The middleware's time of arrival (a batch is taken after it), else now.
        received_ns = int(info.get("received_timestamp") or 0) or now_ns
        # A sample repaired by a reliable retransmission is received after the ones behind it
        # yet delivered before them: the log time never goes back within a topic, so that the
        # bag, read in log-time order, keeps each topic's delivery (= publication) order.
        received_ns = max(received_ns, self._last_log_ns.get(topic, 0))
        self._last_log_ns[topic] = received_ns
        self._received[topic] += 1
        source_ns = int(info.get("source_timestamp") or 0)
        gid, full_sequence = publisher_of(info)
        self.gaps.observe(topic, gid, full_sequence)
        sequence = (full_sequence or 0) & 0xFFFFFFFF
        if source_ns > 0 and topic not in self._latched:
            self._lag_ns = max(self._lag_ns, now_ns - source_ns)  # until written
        if self._stop_ns is not None and received_ns <= self._stop_ns:
            self._taken_before_stop += 1
        record = (data, received_ns, source_ns if source_ns > 0 else received_ns, sequence)
        if gid is None:  # no publisher id from the middleware: the topic's channel
            self._bag.write(topic, *record)
            return
        key = (topic, gid)
        channel = self._channels.get(key)
        if channel is None and key not in self._unnamed:
            channel = self._channel_of(key)
        if channel is None:  # its node has no name in the graph yet: the message waits
            self._unnamed.setdefault(key, []).append(record)
            self._unnamed_since.setdefault(key, time.monotonic())
            return
        self._bag.write(channel, *record)

    def _channel_of(self, key: Tuple[str, bytes], final: bool = False) -> Optional[int]:
        """The channel of a publisher (registered once its node is named), or None: not yet.

        The graph is asked at most every NAME_RETRY_S per publisher; after NAME_WAIT_S, or with
        ``final``, a publisher still unnamed gets a channel with an empty name.
        """
        topic, gid = key
        now = time.monotonic()
        name: Optional[str] = None
        if final or now - self._asked.get(key, -NAME_RETRY_S) >= NAME_RETRY_S:
            self._asked[key] = now
            for pub in self.get_publishers_info_by_topic(topic):
                if bytes(pub.endpoint_gid) == gid and pub.node_name != wire.NODE_NAME_UNKNOWN:
                    name = f"{pub.node_namespace.rstrip('/')}/{pub.node_name}"
                    break
        if name is None:
            if not final and now - self._unnamed_since.get(key, now) < NAME_WAIT_S:
                return None
            name = ""
        try:
            channel = self._bag.add_publisher(topic, name, gid.hex())
        except BagError:
            if self._bag.failed:
                return None  # a write error (disk full): main() reports it and exits
            raise
        self._channels[key] = channel
        self._asked.pop(key, None)
        return channel

    def _write_unnamed(self, final: bool = False) -> None:
        """Write the waiting messages of every publisher that has a name now (all, ``final``)."""
        for key in list(self._unnamed):
            channel = self._channel_of(key, final)
            if channel is None:
                continue
            for record in self._unnamed.pop(key):
                self._bag.write(channel, *record)
            self._unnamed_since.pop(key, None)

    def diagnostic_report(self) -> diagnostics.Report:
        """This period's health (levels: :mod:`deepc_ros.ros.diagnostics`); resets the lag."""
        counts = self._bag.counts
        report = diagnostics.recorder_report(
            {"topics": len(self._received), "received": self.total_received,
             "written": sum(t.written for t in counts.values()), "lost": self.gaps.total,
             **{f"lost {t}": n for t, n in self.gaps.lost.items() if n}},
            lag_s=max(0, self._lag_ns) / 1e9,
            write_error=None if self._bag.error is None else str(self._bag.error))
        self._lag_ns = 0
        return report

    def drain(self, executor: SingleThreadedExecutor, max_seconds: Optional[float] = None,
              stop_ns: Optional[int] = None) -> bool:
        """Take every message that had reached this node when the stop was requested.

        DDS acknowledges a sample when it reaches this node's queue, so publishers that waited
        for their acknowledgements may be gone while a lagging recorder still holds thousands of
        their samples. A message had arrived before the stop if the middleware received it
        (its receive time, this host's clock; the time it is taken if the middleware gives
        none) no later than the stop request. Draining ends once no such message came for three
        spins in a row and 60 ms: what a loop that goes on running publishes after the stop is
        written while the queues are emptied, but does not keep the recorder alive. Bounded by
        ``max_seconds`` (default: the ``drain_timeout`` parameter).

        Parameters
        ----------
        executor : SingleThreadedExecutor
            The executor that spins this node.
        max_seconds : float, optional
            Upper bound of the drain; None takes ``drain_timeout``.
        stop_ns : int, optional
            Wall time [ns] of the stop request (the signal's); None: now.

        Returns
        -------
        bool
            True if every message that had arrived before the stop was taken, False if the
            bound was reached first.
        """
        limit = self.params.drain_timeout if max_seconds is None else max_seconds
        deadline = time.monotonic() + limit
        self._stop_ns = time.time_ns() if stop_ns is None else int(stop_ns)
        idle, quiet_since = 0, time.monotonic()
        while idle < 3 or time.monotonic() - quiet_since < DRAIN_QUIET_S:
            if time.monotonic() >= deadline:
                self.get_logger().error(
                    f"drain_timeout ({limit:g} s) reached with messages still queued: the bag "
                    f"lacks what had arrived but was not yet taken (received and written: "
                    f"{self.total_received})")
                return False
            before = self._taken_before_stop
            executor.spin_once(timeout_sec=0.02)
            self.poll()
            if self._taken_before_stop == before:
                idle += 1
            else:  # (a spin runs one callback: a round over many topics takes several spins)
                idle, quiet_since = 0, time.monotonic()
        return True

    def write_error(self) -> Optional[str]:
        """The run-time write error that stopped the bag, as a line for the user (None if none)."""
        err = self._bag.error
        if err is None:
            return None
        kept = sum(t.written for t in self._bag.counts.values())
        return (f"write error on {self._bag.mcap_path}: {err.strerror or err}; recording stopped."
                f" The bag keeps the {kept} messages complete at its last flush (readable, "
                f"counted in {self._bag.metadata_path.name})")

    def finish(self) -> List[str]:
        """Close the bag and return the summary lines (per topic, then the total)."""
        if self._unnamed and not self._bag.failed:
            try:
                self._write_unnamed(final=True)
            except BagError:
                pass  # a write error: reported by write_error() like any other
        self._bag.close()
        counts = self._bag.counts
        lines = []
        for topic, received in self._received.items():
            # received/written: what is in the bag; lost: what the publishers' sequence numbers
            # show was sent to this recorder and never reached its callback.
            pubs = self.gaps.publishers(topic)
            last = ", ".join(f"{first}..{seq}" for first, seq in sorted(pubs.values()))
            lines.append(f"{topic}: received {received}, written {counts[topic].written}, "
                         f"lost {self.gaps.lost.get(topic, 0)} (publishers {len(pubs)}"
                         + (f", sequence numbers {last})" if pubs else ")"))
        for topic in self._wanted:
            if topic not in self._received:
                lines.append(f"{topic}: received 0, written 0 (no publisher seen)")
        total_written = sum(c.written for c in counts.values())
        lines.append(f"total: received {self.total_received}, written {total_written}, "
                     f"lost {self.gaps.total}")
        return lines


def _run(node: RecorderNode, executor: SingleThreadedExecutor, stop: c.StopFlag) -> int:
    while not stop.is_set() and rclpy.ok() and not node.bag.failed:
        executor.spin_once(timeout_sec=0.1)
    if not node.bag.failed and not node.drain(executor, stop_ns=stop.at_ns):
        return 1
    return 0


def _finish(node: RecorderNode) -> Optional[int]:
    """Close the bag (also after an exception) and print the counts; 1 after a write error."""
    lines = node.finish()
    print(f"{NODE_NAME}: bag {node.bag.folder}", file=sys.stderr)
    for line in lines:
        print(f"{NODE_NAME}: {line}", file=sys.stderr)
    error = node.write_error()
    if error is not None:
        print(f"{NODE_NAME}: error: {error}", file=sys.stderr)
        return 1
    return None


def main(args: Optional[List[str]] = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; returns the process exit code."""
    # SIGINT/SIGTERM leave the spin loop, drain, close the bag, then shut rclpy down.
    return c.run_node(NODE_NAME, args, RecorderNode, _run, start_errors=(BagError, OSError),
                      finish=_finish)


if __name__ == "__main__":
    sys.exit(main())
