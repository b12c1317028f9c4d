# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What a replay publishes and when, without rclpy (the node, nodes/replay_node.py, is thin).

A replay takes the messages of a time window of a bag, in recorded (log-time) order, and
schedules each at ``(log_time - window_start) / rate`` seconds after the start of the replay
(``rate`` 0: as fast as possible). Topics keep the QoS their publishers offered when recorded
(as stored in the bag); what discovery cannot report (history and depth) takes the replay's
depth. This is the behaviour of ``ros2 bag play`` for the parts used here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence

from deepc_ros.bags.bagfile import DURATION_INFINITE_NS, BagError, BagMessage, BagReader, TopicInfo
from deepc_ros.ros.wire import CLOCK, LOOP_QOS_DEPTH

__all__ = [
    "CLOCK_MODES", "ReplayQos", "replay_qos", "topic_qos", "ReplayPlan", "plan_replay",
    "unmatched_topics",
]

CLOCK_MODES = ("auto", "log", "off")


@dataclass(frozen=True)
class ReplayQos:
    """A publisher QoS in rmw's short names; durations in ns, None = rmw's default.

    Attributes
    ----------
    history : str
        "keep_last" or "keep_all".
    depth : int
        History depth.
    reliability : str
        "reliable" or "best_effort".
    durability : str
        "volatile" or "transient_local".
    liveliness : str
        "system_default", "automatic" or "manual_by_topic".
    deadline_ns, lifespan_ns, liveliness_lease_duration_ns : int or None
        Timing policies [ns]; None: rmw's default.
    """

    history: str = "keep_last"
    depth: int = LOOP_QOS_DEPTH
    reliability: str = "reliable"
    durability: str = "volatile"
    liveliness: str = "system_default"
    deadline_ns: Optional[int] = None
    lifespan_ns: Optional[int] = None
    liveliness_lease_duration_ns: Optional[int] = None


def _duration_ns(value: Any) -> Optional[int]:
    """Stored ``{sec, nsec}`` -> ns; unspecified (0) and infinite map to rmw's default."""
    if not isinstance(value, Mapping):
        return None
    ns = int(value.get("sec", 0)) * 1_000_000_000 + int(value.get("nsec", 0))
    return None if ns <= 0 or ns >= DURATION_INFINITE_NS else ns


def replay_qos(profiles: Sequence[Mapping[str, Any]], depth: int) -> ReplayQos:
    """One offer for all recorded publishers of a topic (rosbag2's rule for several offers).

    Reliable only if every recorded publisher was, transient-local likewise; the timing
    policies are taken when all publishers agree.

    Parameters
    ----------
    profiles : sequence of mapping
        The offered profiles stored in the bag.
    depth : int
        Depth when the profiles do not report one.

    Returns
    -------
    ReplayQos
        The replay publisher's QoS.
    """
    if not profiles:
        return ReplayQos(depth=depth)
    rel = {str(p.get("reliability", "")) for p in profiles}
    dur = {str(p.get("durability", "")) for p in profiles}
    live = {str(p.get("liveliness", "")) for p in profiles}
    hist = {str(p.get("history", "")) for p in profiles}
    depths = [int(p.get("depth", 0) or 0) for p in profiles]

    def agreed(key: str) -> Optional[int]:
        values = {_duration_ns(p.get(key)) for p in profiles}
        return values.pop() if len(values) == 1 else None

    return ReplayQos(
        history="keep_all" if hist == {"keep_all"} else "keep_last",
        depth=max(depths) if max(depths) > 0 else depth,  # 0 = not reported by discovery
        reliability="reliable" if rel == {"reliable"} else "best_effort",
        durability="transient_local" if dur == {"transient_local"} else "volatile",
        liveliness=live.pop() if len(live) == 1 and live <= {"automatic", "manual_by_topic"}
        else "system_default",
        deadline_ns=agreed("deadline"),
        lifespan_ns=agreed("lifespan"),
        liveliness_lease_duration_ns=agreed("liveliness_lease_duration"),
    )


def topic_qos(info: TopicInfo, depth: int) -> ReplayQos:
    """The replay QoS of a topic of a bag (the defaults if its stored QoS cannot be read).

    Parameters
    ----------
    info : TopicInfo
        The topic.
    depth : int
        Depth when the profiles do not report one.

    Returns
    -------
    ReplayQos
        As :func:`replay_qos` of its offered profiles.
    """
    try:
        profiles = info.qos_profiles()
    except Exception:  # unreadable QoS YAML: replay with the defaults rather than not at all
        profiles = []
    return replay_qos([p for p in profiles if isinstance(p, Mapping)], depth)


@dataclass
class ReplayPlan:
    """The messages of one pass, their topics and the recorded time the pass starts at.

    Attributes
    ----------
    bag : str
        Path of the bag.
    topics : dict of str to TopicInfo
        The replayed topics.
    messages : list of BagMessage
        The messages of the window, in log-time order.
    window_start_ns : int
        Recorded time at which the pass starts [ns].
    window_end_ns : int or None
        Recorded time at which it ends [ns]; None: the end of the bag.
    publish_clock : bool
        The replay publishes /clock from the recorded log times.
    """

    bag: str
    topics: Dict[str, TopicInfo]
    messages: List[BagMessage]
    window_start_ns: int
    window_end_ns: Optional[int]
    publish_clock: bool  # the replay publishes /clock from the recorded log times

    def due_s(self, message: BagMessage, rate: float) -> float:
        """When ``message`` is published.

        Parameters
        ----------
        message : BagMessage
            A message of the plan.
        rate : float
            Replay rate (0: as fast as possible).

        Returns
        -------
        float
            Seconds after the start of the pass.
        """
        if rate == 0:
            return 0.0
        return (message.log_time_ns - self.window_start_ns) / 1e9 / rate

    def clock_ns(self, elapsed_s: float, rate: float) -> int:
        """The recorded time ``elapsed_s`` wall seconds into the pass (for /clock).

        Parameters
        ----------
        elapsed_s : float
            Wall seconds since the start of the pass.
        rate : float
            Replay rate.

        Returns
        -------
        int
            Recorded time [ns], at most ``window_end_ns``.
        """
        t = self.window_start_ns + int(round(elapsed_s * rate * 1e9))
        return t if self.window_end_ns is None else min(t, self.window_end_ns)


def plan_replay(reader: BagReader, topics: Optional[Sequence[str]] = None, start_s: float = 0.0,
                duration_s: Optional[float] = None, clock: str = "auto") -> ReplayPlan:
    """Select topics and the window [bag start + start_s, + duration_s] of a bag.

    ``clock``: ``auto`` replays a recorded /clock topic as it is (the recorded simulation
    time) and otherwise publishes /clock from the recorded log times; ``log`` always publishes
    the log times (and leaves a recorded /clock out, so that there is one clock); ``off``
    publishes no clock of its own.

    Parameters
    ----------
    reader : BagReader
        The bag.
    topics : sequence of str or None, optional
        Topics to replay; None or empty: all.
    start_s : float, optional
        Start of the window after the bag's first message [s].
    duration_s : float or None, optional
        Length of the window [s]; None: to the end.
    clock : str, optional
        "auto", "log" or "off" (see above).

    Returns
    -------
    ReplayPlan
        The pass.

    Raises
    ------
    ValueError
        For an unknown clock mode, a negative start or a non-positive duration.
    BagError
        For a topic that is not in the bag, or a bag without messages.
    """
    if clock not in CLOCK_MODES:
        raise ValueError(f"clock {clock!r}: expected one of {', '.join(CLOCK_MODES)}")
    if start_s < 0 or (duration_s is not None and duration_s <= 0):
        raise ValueError(f"start {start_s} s, duration {duration_s} s: expected start >= 0 and "
                         "duration > 0")
    available = reader.topics
    if topics:
        unknown = [t for t in topics if t not in available]
        if unknown:
            raise BagError(f"{reader.path}: no topic {', '.join(unknown)} in the bag (it holds "
                           f"{', '.join(sorted(available)) or 'no topics'})")
        chosen = list(dict.fromkeys(topics))
    else:
        chosen = sorted(available)
    if clock == "log":
        chosen = [t for t in chosen if t != CLOCK]
    publish_clock = clock == "log" or (clock == "auto" and CLOCK not in chosen)
    first = next(iter(reader.messages()), None)  # the bag's start, over all its topics
    if first is None:
        raise BagError(f"{reader.path}: the bag holds no messages")
    start_ns = first.log_time_ns + int(round(start_s * 1e9))
    end_ns = None if duration_s is None else start_ns + int(round(duration_s * 1e9))
    messages = [m for m in reader.messages(chosen)
                if m.log_time_ns >= start_ns and (end_ns is None or m.log_time_ns <= end_ns)]
    return ReplayPlan(str(reader.path), {t: available[t] for t in chosen}, messages, start_ns,
                      end_ns, publish_clock)


def unmatched_topics(matched: Mapping[str, int], discovered: Mapping[str, int],
                     wanted: int) -> List[str]:
    """The topics that still lack matched subscribers, each with what is known of it.

    ``matched`` is what each replay publisher's writer has matched (its
    ``get_subscription_count()``, the rmw matched status); ``discovered`` what the ROS graph
    lists as subscriptions of the topic. A subscription that the graph lists but that never
    matches usually asks for a QoS the recorded offer does not give (say, reliable from a
    best-effort recording).

    Parameters
    ----------
    matched : mapping of str to int
        Matched subscriptions per replayed topic.
    discovered : mapping of str to int
        Subscriptions per topic in the graph (a topic missing here counts 0).
    wanted : int
        Matched subscriptions needed per topic (>= 1).

    Returns
    -------
    list of str
        ``"<topic> (<m> of <wanted> matched)"``, with the discovered count where it exceeds
        the matched one, for every topic below ``wanted``, in the order of ``matched``.

    Raises
    ------
    ValueError
        If ``wanted`` is below 1.
    """
    if wanted < 1:
        raise ValueError(f"wanted {wanted} subscribers per topic: expected >= 1")
    out = []
    for topic, n in matched.items():
        if n >= wanted:
            continue
        seen = discovered.get(topic, 0)
        extra = (f"; {seen} in the graph: incompatible QoS?" if seen > n else "")
        out.append(f"{topic} ({n} of {wanted} matched{extra})")
    return out
