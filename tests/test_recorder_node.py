# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The recorder node, run as a subprocess against publishers in this test process.

Publishers are created before the recorder starts: a late-joining subscriber discovers them
within a few hundred milliseconds, whereas a publisher joining later can take ~3 s to show up.
"""
from __future__ import annotations

import contextlib
import signal
import time
from pathlib import Path
from typing import Iterator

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


def wait_matched(publishers, recorder) -> None:
    wait_for(lambda: not recorder.alive()
             or all(p.get_subscription_count() > 0 for p in publishers),
             MATCH_TIMEOUT, "the recorder to subscribe")
    assert recorder.alive(), recorder.stderr


@contextlib.contextmanager
def float64_into_recorder(tmp_path: Path, out: Path, topic: str) -> Iterator[tuple]:
    """A Float64 publisher on ``topic`` (depth 1000) and a recorder of it into ``out``, matched."""
    domain = fresh_domain_id()
    with ros_context(domain) as context:
        node = Node("recorder_test_publisher", context=context)
        try:
            pub = node.create_publisher(Float64, topic, QoSProfile(depth=1000))
            with start_recorder(out, [topic], ros_env(domain), tmp_path) as recorder:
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
                for i in range(N):
                    for name, (_, make) in topics.items():
                        pubs[name].publish(make(i))
                    if i % 30 == 29:
                        time.sleep(0.01)
                # metadata.yaml is refreshed while recording, from what has been flushed
                wait_for(lambda: metadata_counts(out) == {name: N for name in topics}, 10.0,
                         "metadata.yaml to count every message")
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
    for message, _ in decoded:
        # log time is the receive time, publish time the DDS source timestamp
        assert 0 <= message.log_time_ns - message.publish_time_ns < 5_000_000_000


def test_sigterm_while_the_publisher_goes_on_stops_with_what_came_before(tmp_path: Path) -> None:
    """A loop that keeps publishing does not keep a stopped recorder alive (drain_timeout 60 s).

    The bag holds one run of values from the first: every message published before the
    signal, and what came after it while the queues were emptied.
    """
    out = tmp_path / "bag"
    name = "/deepc_test/u"
    with float64_into_recorder(tmp_path, out, name) as (pub, recorder):
        i = 0
        for _ in range(100):  # ~0.5 s before the signal
            pub.publish(Float64(data=float(i)))
            i += 1
            time.sleep(0.005)
        before_signal = i
        recorder.signal(signal.SIGTERM)
        # (the drain ends ~0.1 s after the signal here; drain_timeout is 60 s)
        end = time.monotonic() + 5.0
        while recorder.proc.poll() is None and time.monotonic() < end:
            pub.publish(Float64(data=float(i)))  # ~500/s: never 60 ms without one
            i += 1
            time.sleep(0.002)
        assert recorder.proc.poll() is not None, (
            f"the recorder still ran 5 s after SIGTERM while {i} messages were "
            f"published: {recorder.stderr[-2000:]}")
        assert recorder.wait(5.0) == 0, recorder.stderr
        stderr = recorder.stderr
    values = [d.data for _, d in BagReader(out).iter_decoded()]
    assert values == list(map(float, range(len(values))))
    assert before_signal <= len(values) < i, (before_signal, len(values), i)
    n = len(values)
    assert f"recorder: {name}: received {n}, written {n}, lost 0" in stderr


def test_sigkill_leaves_a_bag_missing_at_most_the_last_second(tmp_path: Path) -> None:
    out = tmp_path / "killed"
    topic = "/deepc_test/fast"
    with float64_into_recorder(tmp_path, out, topic) as (pub, recorder):
        sent_at = []
        stop_at = time.monotonic() + 3.0
        while time.monotonic() < stop_at:
            pub.publish(Float64(data=float(len(sent_at))))
            sent_at.append(time.monotonic())
            time.sleep(0.005)
        killed_at = time.monotonic()
        recorder.proc.kill()
        recorder.proc.wait(timeout=10)

    with pytest.warns(BagTruncatedWarning, match="file ends early"):
        reader = BagReader(out)
    assert reader.truncated
    values = [reader.decode(m).data for m in reader.messages()]
    assert values == [float(i) for i in range(len(values))]  # an in-order prefix, no gaps
    assert reader.recovered == {topic: len(values)}
    must_have = sum(1 for t in sent_at if t < killed_at - 1.5)
    assert must_have > 100
    assert len(values) >= must_have, (len(values), must_have, len(sent_at))
    # metadata.yaml was left behind, counting no more than the file holds
    counts = metadata_counts(out)
    assert counts is not None and 0 < counts[topic] <= len(values)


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
                    time.sleep(0.002)
                wait_for(lambda: (metadata_counts(out) or {}).get("/deepc_test/a") == n, 10.0,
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
