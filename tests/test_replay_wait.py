# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The replay waits for matched subscribers before its first message.

Like a ``ros2 bag play`` that is started after its subscribers (deepc_ros/nodes/replay_node.py).

The bag is the session's lockstep bag (tests/lockstep.py); it is only read. The subscriber is
an rclpy node in this process, on the replay's domain, subscribing to one recorded topic with
the QoS the bag stores and keeping the serialized bytes it receives.
"""
from __future__ import annotations

import subprocess
import sys
import threading
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Dict, Iterator, List

import pytest
from lockstep import LockstepRun
from rosutil import fresh_domain_id, ros_context, ros_env, wait_for

from deepc_ros.bags.bagfile import BagReader
from deepc_ros.bags.replay import topic_qos, unmatched_topics


def run_replay(bag: Path, env: Dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "deepc_ros.cli", "replay", str(bag), *args],
                          env=env, capture_output=True, text=True, timeout=60)


@contextmanager
def counting_subscriber(domain_id: int, bag: Path, topic: str) -> Iterator[List[bytes]]:
    """A node subscribed to ``topic`` with the bag's recorded QoS.

    Yields the list of the serialized messages it received, in arrival order.
    """
    from rclpy.executors import SingleThreadedExecutor

    from deepc_ros.ros import wire
    from deepc_ros.nodes.replay_node import _qos_profile

    info = BagReader(bag).topics[topic]
    qos = topic_qos(info, 1000)
    # The queue holds the whole pass: the test is about the start of the replay, not about a
    # reader that falls behind at --rate 0 (docs/ros_nodes.md: the recorder's qos_depth).
    qos = replace(qos, depth=max(qos.depth, info.message_count))
    received: List[bytes] = []
    with ros_context(domain_id) as context:
        import rclpy

        node = rclpy.create_node("replay_counter", context=context)
        node.create_subscription(wire.message_type(info.type), topic, received.append,
                                 _qos_profile(qos), raw=True)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        done = threading.Event()

        def spin() -> None:
            while not done.is_set() and context.ok():
                executor.spin_once(timeout_sec=0.05)

        thread = threading.Thread(target=spin, daemon=True)
        thread.start()
        try:
            yield received
        finally:
            done.set()
            thread.join(timeout=5)
            executor.shutdown()
            node.destroy_node()


def busiest_topic(bag: Path) -> str:
    topics = BagReader(bag).topics
    return max(sorted(topics), key=lambda t: topics[t].message_count)


def test_replay_started_after_its_subscriber_delivers_every_message(
        lockstep_run: LockstepRun) -> None:
    bag = lockstep_run.bag
    topic = busiest_topic(bag)
    recorded = [m.data for m in BagReader(bag).messages([topic])]
    assert len(recorded) == BagReader(bag).topics[topic].message_count > 1
    domain = fresh_domain_id()
    env = ros_env(domain)
    with counting_subscriber(domain, bag, topic) as received:
        # More subscribers asked for than there are: it gives up, naming the topic, and
        # publishes nothing.
        proc = run_replay(bag, env, "--topics", topic, "--rate", "0",
                          "--wait-subscribers", "2", "--wait-timeout", "1")
        assert proc.returncode == 1, proc.stdout + proc.stderr
        assert f"without 2 matched subscribers: {topic} (" in proc.stderr, proc.stderr
        assert "of 2 matched" in proc.stderr and "Nothing was published" in proc.stderr
        assert received == []
        # The default: wait for one matched subscriber per topic, then the pass at full speed.
        proc = run_replay(bag, env, "--topics", topic, "--rate", "0", "--delay", "0.2")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert f"replay: {len(recorded)} messages on 1 topics" in proc.stdout, proc.stdout
        wait_for(lambda: len(received) >= len(recorded), 15.0,
                 f"{len(recorded)} messages on {topic} (got {len(received)})")
        assert received == recorded  # every message, in order, byte for byte


def test_replay_of_every_topic_plays_to_a_subscriber_of_one(lockstep_run: LockstepRun) -> None:
    # The usual case: one node (or a Foxglove panel) listens to a few topics of the bag.
    bag = lockstep_run.bag
    topic = busiest_topic(bag)
    reader = BagReader(bag)
    recorded = [m.data for m in reader.messages([topic])]
    domain = fresh_domain_id()
    env = ros_env(domain)
    with counting_subscriber(domain, bag, topic) as received:
        # The strict wait (every replayed topic matched) gives up and publishes nothing ...
        proc = run_replay(bag, env, "--rate", "0", "--wait-all", "--wait-timeout", "1")
        assert proc.returncode == 1, proc.stdout + proc.stderr
        assert "(--wait-all)" in proc.stderr and "Nothing was published" in proc.stderr
        assert received == []
        # ... the default plays every topic once one has its subscriber.
        proc = run_replay(bag, env, "--rate", "0", "--delay", "0.2")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert (f"replay: {reader.message_count} messages on {len(reader.topics)} topics"
                in proc.stdout), proc.stdout
        wait_for(lambda: len(received) >= len(recorded), 15.0,
                 f"{len(recorded)} messages on {topic} (got {len(received)})")
        assert received == recorded


def test_replay_without_subscribers_times_out_naming_the_topics(
        lockstep_run: LockstepRun) -> None:
    bag = lockstep_run.bag
    topics = sorted(BagReader(bag).topics)
    proc = run_replay(bag, ros_env(fresh_domain_id()), "--rate", "0", "--wait-timeout", "1")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert f"{len(topics)} of {len(topics)} replayed topics without 1 matched subscriber" \
        in proc.stderr, proc.stderr
    for topic in topics:
        assert f"{topic} (0 of 1 matched)" in proc.stderr, (topic, proc.stderr)
    assert "replay: " not in proc.stdout  # no pass


def test_replay_no_wait_publishes_without_subscribers(lockstep_run: LockstepRun) -> None:
    bag = lockstep_run.bag
    topic = busiest_topic(bag)
    proc = run_replay(bag, ros_env(fresh_domain_id()), "--topics", topic, "--rate", "0",
                      "--no-wait")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"replay: {BagReader(bag).topics[topic].message_count} messages" in proc.stdout


def test_unmatched_topics_names_each_topic_below_the_count() -> None:
    matched = {"/a": 0, "/b": 1, "/c": 2, "/d": 1}
    assert unmatched_topics(matched, {"/d": 2}, 1) == ["/a (0 of 1 matched)"]
    assert unmatched_topics(matched, {"/b": 1, "/d": 2}, 2) == [
        "/a (0 of 2 matched)", "/b (1 of 2 matched)",
        "/d (1 of 2 matched; 2 in the graph: incompatible QoS?)"]
    assert unmatched_topics(matched, {}, 3) == [f"{t} ({n} of 3 matched)"
                                                for t, n in matched.items()]
    with pytest.raises(ValueError, match="wanted 0 subscribers per topic: expected >= 1"):
        unmatched_topics(matched, {}, 0)


@pytest.mark.parametrize("argv, message", [
    (["--no-wait", "--wait-subscribers", "2"], "--no-wait and --wait-subscribers contradict"),
    (["--wait-subscribers", "0"], "--wait-subscribers 0: expected >= 1"),
    (["--delay", "-1"], "--delay -1: expected a timeout > 0 and a delay >= 0"),
    (["--wait-timeout", "0"], "--wait-timeout 0, --delay 0: expected a timeout > 0"),
])
def test_replay_wait_options_reject_bad_values(argv: List[str], message: str,
                                               capsys: pytest.CaptureFixture) -> None:
    from deepc_ros.nodes.replay_node import parse_args

    with pytest.raises(SystemExit) as exc:
        parse_args(["bag", *argv])
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_replay_wait_defaults() -> None:
    from deepc_ros.nodes.replay_node import parse_args

    args = parse_args(["bag"])
    assert (args.wait_subscribers, args.no_wait, args.wait_timeout, args.delay) == \
        (1, False, 10.0, 0.0)
    assert parse_args(["bag", "--no-wait"]).wait_subscribers == 0
