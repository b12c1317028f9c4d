# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The recorder node, run as a subprocess against publishers in this test process.

Publishers are created before the recorder starts: a late-joining subscriber discovers them
within a few hundred milliseconds, whereas a publisher joining later can take ~3 s to show up.
Every wait is on an event (the recorder's subscription, what ``metadata.yaml`` counts, the
process' exit) with one generous timeout that only a hung recorder uses up; no outcome depends on
how fast this machine is.
"""
from __future__ import annotations

import contextlib
import signal
import time
from pathlib import Path
from typing import Dict, Iterator, List, Optional

import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from rosutil import (fresh_domain_id, metadata_counts, ros_context, ros_env, start_recorder,
                     wait_for)
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from deepc_ros.bags.bagfile import BagReader, BagTruncatedWarning, type_description_hash

N = 150
MATCH_TIMEOUT = 12.0
#: Bound of every other wait: only a hung recorder uses it up.
WAIT_S = 120.0
#: DDS source timestamps against this process' clock: rmw's conversion rounds to whole ns.
STAMP_ROUNDING_NS = 1000


def wait_matched(publishers, recorder) -> None:
    wait_for(lambda: not recorder.alive()
             or all(p.get_subscription_count() > 0 for p in publishers),
             MATCH_TIMEOUT, "the recorder to subscribe")
    assert recorder.alive(), recorder.stderr


@contextlib.contextmanager
def float64_into_recorder(tmp_path: Path, out: Path, topic: str,
                          extra: Optional[List[str]] = None) -> Iterator[tuple]:
    """A Float64 publisher on ``topic`` (depth 1000) and a recorder of it into ``out``, matched."""
    domain = fresh_domain_id()
    with ros_context(domain) as context:
        node = Node("recorder_test_publisher", context=context)
        try:
            pub = node.create_publisher(Float64, topic, QoSProfile(depth=1000))
            with start_recorder(out, [topic], ros_env(domain), tmp_path, extra) as recorder:
                wait_matched([pub], recorder)
                yield pub, recorder
        finally:
            node.destroy_node()


def temperature(i: int) -> Temperature:
    msg = Temperature()
    msg.header.stamp.sec = i
    msg.header.frame_id = "zone"
    msg.temperature = 20.0 + i / 10
    return msg


def clock(i: int) -> Clock:
    msg = Clock()
    msg.clock.sec = 1000 + i
    return msg


@pytest.mark.parametrize("poll_period", ["0.02", "0.0"])  # batches from a timer; callbacks
def test_sigint_bag_has_exactly_what_was_published(tmp_path: Path, poll_period: str) -> None:
    domain = fresh_domain_id()
    out = tmp_path / "bag"
    topics = {"/deepc_test/u": (Float64, lambda i: Float64(data=float(i))),
              "/deepc_test/zone_temperature": (Temperature, temperature),
              "/clock": (Clock, clock)}
    with ros_context(domain) as context:
        node = Node("recorder_test_publisher", context=context)
        try:
            # Depth N: a reliable writer never overwrites a sample the recorder has not acked.
            pubs = {name: node.create_publisher(cls, name, QoSProfile(depth=N))
                    for name, (cls, _) in topics.items()}
            hashes = {name: str(node.get_publishers_info_by_topic(name)[0].topic_type_hash)
                      for name in topics}
            with start_recorder(out, list(topics), ros_env(domain), tmp_path,
                                ["-p", f"poll_period:={poll_period}"]) as recorder:
                wait_matched(pubs.values(), recorder)
                # This host's wall clock around each publish: the DDS source timestamp is taken
                # inside it (the same clock).
                around: Dict[tuple, tuple] = {}
                for i in range(N):
                    for name, (_, make) in topics.items():
                        msg = make(i)
                        before = time.time_ns()
                        pubs[name].publish(msg)
                        around[name, i] = (before, time.time_ns())
                # metadata.yaml is refreshed while recording, from what has been flushed
                wait_for(lambda: metadata_counts(out) == {name: N for name in topics}, WAIT_S,
                         "metadata.yaml to count every message")
                all_received = time.time_ns()  # every message was in the bag's file by now
                assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
                stderr = recorder.stderr
        finally:
            node.destroy_node()

    for name in topics:
        assert f"recorder: {name}: received {N}, written {N}" in stderr
    assert f"recorder: total: received {3 * N}, written {3 * N}" in stderr

    reader = BagReader(out)
    assert not reader.truncated
    assert set(reader.topics) == set(topics)
    assert reader.recovered == {name: N for name in topics}
    assert metadata_counts(out) == {name: N for name in topics}
    for name, (cls, _) in topics.items():
        info = reader.topics[name]
        assert info.type == cls.__module__.split(".")[0] + "/msg/" + cls.__name__
        assert info.type_description_hash == hashes[name] == type_description_hash(info.type)
        offered = info.qos_profiles()
        assert len(offered) == 1 and offered[0]["reliability"] == "reliable"
        assert offered[0]["durability"] == "volatile"
    decoded = list(reader.iter_decoded())
    assert [d.data for m, d in decoded if m.topic == "/deepc_test/u"] == list(map(float, range(N)))
    assert [d.header.stamp.sec for m, d in decoded
            if m.topic == "/deepc_test/zone_temperature"] == list(range(N))
    assert [d.clock.sec for m, d in decoded if m.topic == "/clock"] == [1000 + i for i in range(N)]
    # Log time is the receive time, publish time the DDS source timestamp: the publication
    # happened inside its publish() call, and it was received after that and before the bag
    # had counted it.
    index = dict.fromkeys(topics, 0)
    for message, _ in decoded:
        i = index[message.topic]
        index[message.topic] += 1
        before, after = around[message.topic, i]
        assert before - STAMP_ROUNDING_NS <= message.publish_time_ns \
            <= after + STAMP_ROUNDING_NS, (message.topic, i, before, message.publish_time_ns, after)
        assert message.publish_time_ns <= message.log_time_ns <= all_received, (message.topic, i)


def test_sigterm_while_the_publisher_goes_on_stops_with_what_came_before(tmp_path: Path) -> None:
    """A loop that keeps publishing does not keep a stopped recorder alive.

    The recorder's drain ends once nothing that had arrived before the signal is left, however
    long the publisher goes on (``drain_timeout`` is beyond this test's wait, so only that rule
    can end it: a recorder kept alive by the publisher fails as hung). The bag holds one run of
    values from the first: every message published before the signal (counted by
    ``metadata.yaml`` before it was sent), and what came after it while the queues were emptied.
    """
    out = tmp_path / "bag"
    name = "/deepc_test/u"
    with float64_into_recorder(tmp_path, out, name,
                               ["-p", f"drain_timeout:={10 * WAIT_S}"]) as (pub, recorder):
        before_signal = 100
        for i in range(before_signal):
            pub.publish(Float64(data=float(i)))
        wait_for(lambda: (metadata_counts(out) or {}).get(name) == before_signal, WAIT_S,
                 "metadata.yaml to count the messages published before the signal")
        i = before_signal
        recorder.signal(signal.SIGTERM)
        end = time.monotonic() + WAIT_S
        while recorder.proc.poll() is None:
            assert time.monotonic() < end, (
                f"the recorder still ran {WAIT_S:g} s after SIGTERM while {i} messages were "
                f"published: {recorder.stderr[-2000:]}")
            pub.publish(Float64(data=float(i)))
            i += 1
            # The publisher's rate (~500/s: never the drain's 60 ms of quiet without a message,
            # never more than the recorder's queue of 1000 behind): a pace, not a wait.
            time.sleep(0.002)
        assert recorder.wait(WAIT_S) == 0, recorder.stderr
        stderr = recorder.stderr
    assert "drain_timeout" not in stderr, stderr
    values = [d.data for _, d in BagReader(out).iter_decoded()]
    assert values == list(map(float, range(len(values))))
    # (the recorder exited while messages were still being published: the loop above ended on
    # its exit alone)
    assert before_signal <= len(values) <= i, (before_signal, len(values), i)
    n = len(values)
    assert f"recorder: {name}: received {n}, written {n}, lost 0" in stderr


def test_sigkill_leaves_everything_flushed_before_it(tmp_path: Path) -> None:
    """A SIGKILLed recorder's bag holds every message ``metadata.yaml`` counted before the kill.

    ``metadata.yaml`` is refreshed from what has been flushed; the flush timer flushes a
    message followed by silence. What came after the last flush may be lost (about
    ``flush_interval``: a figure of the recorder's timing, not asserted here), never what is
    counted.
    """
    out = tmp_path / "killed"
    topic = "/deepc_test/fast"
    first, more = 300, 300
    with float64_into_recorder(tmp_path, out, topic) as (pub, recorder):
        for i in range(first):
            pub.publish(Float64(data=float(i)))
        # flushed by the timer with nothing published after them
        wait_for(lambda: (metadata_counts(out) or {}).get(topic) == first, WAIT_S,
                 "metadata.yaml to count the first messages")
        for i in range(first, first + more):
            pub.publish(Float64(data=float(i)))
        counted = metadata_counts(out)[topic]  # what the file holds, at the least, by now
        recorder.proc.kill()
        recorder.proc.wait(timeout=WAIT_S)

    with pytest.warns(BagTruncatedWarning, match="file ends early"):
        reader = BagReader(out)
    assert reader.truncated
    values = [reader.decode(m).data for m in reader.messages()]
    assert values == [float(i) for i in range(len(values))]  # an in-order prefix, no gaps
    assert reader.recovered == {topic: len(values)}
    assert first <= counted <= len(values) <= first + more, (counted, len(values))
    # metadata.yaml was left behind, counting no more than the file holds
    counts = metadata_counts(out)
    assert counts is not None and first <= counts[topic] <= len(values)


def test_sigterm_records_all_topics_and_adapts_to_best_effort(tmp_path: Path) -> None:
    domain = fresh_domain_id()
    out = tmp_path / "all"
    n = 50
    with ros_context(domain) as context:
        node = Node("recorder_all_publisher", context=context)
        try:
            reliable = node.create_publisher(Float64, "/deepc_test/a", QoSProfile(depth=n))
            sensor = node.create_publisher(Temperature, "/deepc_test/sensor",
                                           qos_profile_sensor_data)
            with start_recorder(out, None, ros_env(domain), tmp_path) as recorder:
                wait_matched([reliable, sensor], recorder)
                for i in range(n):
                    reliable.publish(Float64(data=float(i)))
                    sensor.publish(temperature(i))
                wait_for(lambda: (metadata_counts(out) or {}).get("/deepc_test/a") == n, WAIT_S,
                         "metadata.yaml to count the reliable topic")
                assert recorder.stop(signal.SIGTERM) == 0, recorder.stderr
                stderr = recorder.stderr
        finally:
            node.destroy_node()

    reader = BagReader(out)
    assert set(reader.topics) == {"/deepc_test/a", "/deepc_test/sensor"}  # no /rosout etc.
    assert reader.topics["/deepc_test/a"].message_count == n
    got = reader.topics["/deepc_test/sensor"].message_count
    assert got > 0
    assert reader.topics["/deepc_test/sensor"].qos_profiles()[0]["reliability"] == "best_effort"
    assert f"recorder: /deepc_test/sensor: received {got}, written {got}" in stderr
    assert f"recorder: total: received {n + got}, written {n + got}" in stderr
    assert "subscribed to /deepc_test/sensor [sensor_msgs/msg/Temperature] (best_effort" in stderr


def test_a_repaired_sample_received_late_keeps_its_topics_order(tmp_path: Path) -> None:
    """Log times never go back within a topic: the bag read in log-time order is taken order.

    A reliable reader delivers in publication order; a sample lost in transit and repaired
    arrives after the ones behind it, so its middleware receive time is later than theirs.
    Fed to the recorder directly (in process), three samples taken in order with receive times
    5, 3, 4 s and one of another topic at 3.5 s read back in the order they were taken.
    """
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from deepc_ros.nodes.recorder_node import RecorderNode

    with ros_context(fresh_domain_id()) as context:
        node = RecorderNode(context=context, parameter_overrides=[
            Parameter("out", value=str(tmp_path / "bag")),
            Parameter("collision_check", value=0.0)])
        try:
            for topic in ("/a", "/b"):
                node._bag.add_topic(topic, "std_msgs/msg/Float64")
                node._received[topic] = 0
            for topic, value, received_s in (("/a", 1.0, 5), ("/a", 2.0, 3), ("/b", 9.0, 3.5),
                                             ("/a", 3.0, 4)):
                node._on_message(topic, serialize_message(Float64(data=value)),
                                 {"received_timestamp": int(received_s * 1e9)})
            node.finish()
        finally:
            node.destroy_node()
    reader = BagReader(tmp_path / "bag")
    got = [(m.topic, m.log_time_ns) for m in reader.messages()]
    assert [t for t, _ in got if t == "/a"] == ["/a"] * 3
    a = [reader.decode(m).data for m in reader.messages() if m.topic == "/a"]
    assert a == [1.0, 2.0, 3.0]  # taken order, though received 5, 3, 4 s
    assert [ns for t, ns in got if t == "/a"] == [5_000_000_000] * 3
    assert [ns for t, ns in got if t == "/b"] == [3_500_000_000]  # its own receive time
