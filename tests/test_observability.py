# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The nodes' observability on ROS.

/diagnostics of a lockstep run, lost messages counted from sequence gaps, a starved recorder that
loses nothing, and what a SIGKILL keeps. Every wait is on an event (a status, a step on /clock, a
process' state, what metadata.yaml counts) with one generous timeout that only a hang uses up.
"""
from __future__ import annotations

import re
import signal
import threading
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import pytest
from lockstep import CONFIG, controller_args, plant_args, wait_exit
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosutil import (NodeProcess, fresh_domain_id, metadata_counts, ros_context, ros_env,
                     start_recorder, wait_for)

from deepc_ros.bags.bagfile import BagReader, BagTruncatedWarning
from deepc_ros.ros import diagnostics, wire

#: (node name, level, values) of every DiagnosticStatus received.
Seen = List[Tuple[str, int, Dict[str, str]]]
#: Bound of the waits on a recorder's stop and restart: only a hang uses it up.
WAIT_S = 60.0
#: Messages published at a SIGSTOPped recorder: its queue of 10 cannot hold them.
FLOOD = 4000


def thread_states(pid: int) -> List[str]:
    """The state letter of every thread of process ``pid`` (``T``: stopped by a signal)."""
    states = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            states.append((task / "stat").read_text().rsplit(")", 1)[1].split()[0])
        except (OSError, IndexError):
            pass  # a thread that ended meanwhile
    return states


def stopped(proc: NodeProcess) -> bool:
    """Tell whether every thread of ``proc`` is stopped: SIGSTOP took effect, it takes nothing."""
    return all(state in "Tt" for state in thread_states(proc.proc.pid))


def running(proc: NodeProcess) -> bool:
    """Whether no thread of ``proc`` is stopped any more (SIGCONT took effect)."""
    return not any(state in "Tt" for state in thread_states(proc.proc.pid))


class Listener:
    """A node in this process spun by a thread: /diagnostics into ``seen``, the last /clock step."""

    def __init__(self, context: object) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Clock

        self.node = Node("observability_test", context=context)
        self.seen: Seen = []
        self.last_step = -1
        self._lock = threading.Lock()
        self.node.create_subscription(DiagnosticArray, wire.DIAGNOSTICS, self._on_diag,
                                      QoSProfile(depth=100))
        self.node.create_subscription(Clock, wire.CLOCK, self._on_clock, QoSProfile(depth=1000))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def _on_diag(self, msg: object) -> None:
        with self._lock:
            for st in msg.status:
                self.seen.append((st.name, st.level[0] if isinstance(st.level, bytes)
                                  else int(st.level), {kv.key: kv.value for kv in st.values}))

    def _on_clock(self, msg: object) -> None:
        self.last_step = (msg.clock.sec * 1_000_000_000 + msg.clock.nanosec) // wire.NS_PER_STEP

    def levels(self, name: str) -> List[int]:
        with self._lock:
            return [level for n, level, _ in self.seen if n == name]

    def last_values(self, name: str) -> Optional[Dict[str, str]]:
        with self._lock:
            got = [v for n, _, v in self.seen if n == name]
        return got[-1] if got else None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def summary_counts(stderr: str, topic: str) -> Tuple[int, int, int]:
    m = re.search(rf"^recorder: {re.escape(topic)}: received (\d+), written (\d+), lost (\d+)",
                  stderr, re.M)
    assert m, stderr
    return int(m.group(1)), int(m.group(2)), int(m.group(3))


def test_diagnostics_of_a_lockstep_run_ok_then_error_on_a_foreign_command(tmp_path: Path) -> None:
    from deepc_ros_interfaces.msg import HeatingCommand

    domain = fresh_domain_id()
    env = ros_env(domain)
    # Long enough (several seconds of loop at a few hundred steps/s) that the plant still runs
    # when its first OK report (1 Hz) has been seen and the intruder starts.
    n_steps = 1500
    with ros_context(domain) as context:
        listen = Listener(context)
        try:
            with start_recorder(tmp_path / "bag", None, env, tmp_path,
                                ["--params-file", str(CONFIG / "recorder.yaml")]) as recorder, \
                    NodeProcess("deepc_ros.nodes.controller_node",
                                controller_args("-p", "ident_steps:=300"), env, tmp_path,
                                timeout=90) as controller, \
                    NodeProcess("deepc_ros.nodes.plant_node",
                                plant_args("-p", f"n_steps:={n_steps}",
                                           "-p", "wait_for_nodes:=[recorder]"),
                                env, tmp_path, timeout=90) as plant:
                names = ("/plant", "/controller", "/recorder")
                try:
                    wait_for(lambda: all(diagnostics.OK in listen.levels(n) for n in names),
                             30.0, "an OK status of plant, controller and recorder")
                except AssertionError as exc:  # say what they reported instead
                    seen = {n: (listen.levels(n)[-5:], listen.last_values(n)) for n in names}
                    raise AssertionError(f"{exc}; seen: {seen}") from None
                # A command from another node: the plant rejects it and reports ERROR. (Its
                # publisher comes only now: a publisher on the command topic that is not the
                # controller is an ERROR of the plant as soon as the graph shows it.)
                intruder = listen.node.create_publisher(HeatingCommand, wire.HEATING_POWER,
                                                        QoSProfile(depth=10))
                cmd = HeatingCommand(step=0, power_w=100.0)

                def plant_error() -> bool:
                    intruder.publish(cmd)
                    values = listen.last_values("/plant") or {}
                    # ERROR for the rejected command itself, not only for the graph's publisher
                    return (diagnostics.ERROR in listen.levels("/plant")
                            and int(values.get("rejected_foreign", 0)) >= 1)

                wait_for(plant_error, 30.0, "the plant's ERROR status for a rejected foreign "
                         "command", interval=0.2)
                assert wait_exit(plant, 90) == 0, plant.stderr
                plant_values = listen.last_values("/plant")
                assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
                assert recorder.stop(signal.SIGINT, timeout=30) == 0, recorder.stderr
                rec_err = recorder.stderr
        finally:
            listen.close()
    assert int(plant_values["other_publishers"]) >= 1 and int(plant_values["rejected_foreign"]) >= 1
    assert "other publishers 1" in plant.stdout
    # Not in the default recording; every loop topic's message of every step is there, none
    # lost (heating_power also holds the intruder's commands).
    assert wire.DIAGNOSTICS not in BagReader(tmp_path / "bag").topics
    for t in wire.LOOP_TOPICS:
        received, written, lost = summary_counts(rec_err, wire.zone_topic(t))
        assert lost == 0 and received == written >= n_steps, (t, received, written, lost)


def test_flooded_recorder_received_plus_lost_is_what_was_sent(tmp_path: Path) -> None:
    from std_msgs.msg import Float64

    domain = fresh_domain_id()
    topic = "/deepc_test/flood"
    sent = 0
    with ros_context(domain) as context:
        listen = Listener(context)
        pub = listen.node.create_publisher(Float64, topic, QoSProfile(depth=10))
        try:
            with start_recorder(tmp_path / "bag", [topic], ros_env(domain), tmp_path,
                                ["-p", "qos_depth:=10"]) as recorder:
                wait_for(lambda: pub.get_subscription_count() > 0 or not recorder.alive(),
                         15.0, "the recorder to subscribe")
                assert recorder.alive(), recorder.stderr
                for _ in range(10):
                    sent += 1
                    pub.publish(Float64(data=float(sent)))
                wait_for(lambda: int((listen.last_values("/recorder") or {}).get("received", 0))
                         >= 10, 15.0, "the recorder to take the first messages")
                recorder.signal(signal.SIGSTOP)
                try:
                    wait_for(lambda: stopped(recorder), WAIT_S, "the recorder to stop (SIGSTOP)")
                    for _ in range(FLOOD):  # while it takes nothing at all
                        sent += 1
                        pub.publish(Float64(data=float(sent)))
                finally:
                    recorder.signal(signal.SIGCONT)
                wait_for(lambda: running(recorder), WAIT_S, "the recorder to go on (SIGCONT)")
                for _ in range(10):  # received: they show the gap before them
                    sent += 1
                    pub.publish(Float64(data=float(sent)))
                from rclpy.duration import Duration

                assert pub.wait_for_all_acked(Duration(seconds=15))
                wait_for(lambda: diagnostics.ERROR in listen.levels("/recorder"), 10.0,
                         "the recorder's ERROR status (lost messages)")
                assert recorder.stop(signal.SIGINT, timeout=30) == 0, recorder.stderr
                stderr = recorder.stderr
        finally:
            listen.close()
    received, written, lost = summary_counts(stderr, topic)
    assert lost > 0, stderr  # depth 10 cannot hold the flood sent while it was stopped
    assert received + lost == sent, (received, lost, sent)
    assert written == received
    assert sum(1 for _ in BagReader(tmp_path / "bag").messages([topic])) == received


def test_starved_recorder_has_every_message_in_the_bag(tmp_path: Path) -> None:
    domain = fresh_domain_id()
    env = ros_env(domain)
    n_steps = 340
    with ros_context(domain) as context:
        listen = Listener(context)
        try:
            with start_recorder(tmp_path / "bag", None, env, tmp_path,
                                ["--params-file", str(CONFIG / "recorder.yaml")]) as recorder, \
                    NodeProcess("deepc_ros.nodes.controller_node",
                                controller_args("-p", "ident_steps:=300"), env, tmp_path,
                                timeout=90) as controller, \
                    NodeProcess("deepc_ros.nodes.plant_node",
                                plant_args("-p", f"n_steps:={n_steps}",
                                           "-p", "wait_for_nodes:=[recorder]"),
                                env, tmp_path, timeout=90) as plant:
                wait_for(lambda: listen.last_step >= 5 or plant.proc.poll() is not None, 60.0,
                         "the loop to run")
                recorder.signal(signal.SIGSTOP)  # the loop goes on without it
                try:
                    wait_for(lambda: stopped(recorder), WAIT_S, "the recorder to stop (SIGSTOP)")
                    stopped_at = listen.last_step
                    # to its last step, with the recorder taking nothing
                    wait_for(lambda: listen.last_step == n_steps - 1
                             or plant.proc.poll() is not None, 90.0, "the loop's last step")
                finally:
                    recorder.signal(signal.SIGCONT)
                assert wait_exit(plant, 90) == 0, plant.stderr
                assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
                assert recorder.stop(signal.SIGINT, timeout=60) == 0, recorder.stderr
                rec_err = recorder.stderr
        finally:
            listen.close()
    assert f"finished {n_steps} of {n_steps} steps" in plant.stdout
    assert stopped_at < n_steps - 100, stopped_at  # most of the run went by without it
    counts: Dict[str, int] = {}
    for m in BagReader(tmp_path / "bag").messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts == {wire.zone_topic(t): n_steps for t in wire.LOOP_TOPICS}, counts
    for t in wire.LOOP_TOPICS:
        assert summary_counts(rec_err, wire.zone_topic(t)) == (n_steps, n_steps, 0)


def test_sigkilled_recorder_keeps_what_it_had_counted(tmp_path: Path) -> None:
    """A recorder SIGKILLed in a running loop keeps every message metadata.yaml counted.

    ``metadata.yaml`` is refreshed from what has been flushed (every ``flush_interval``, by a
    timer); the bag read after the kill holds at least that on every topic, each an unbroken run
    of steps from the first. What a kill loses is at most what came after the last flush: a
    figure of the recorder's timing (``flush_interval``), not asserted here.
    """
    domain = fresh_domain_id()
    env = ros_env(domain)
    step_s = 0.01  # 100 steps/s, 500 messages/s of the plant's five topics
    bag = tmp_path / "bag"
    clock = wire.CLOCK
    with start_recorder(bag, None, env, tmp_path,
                        ["--params-file", str(CONFIG / "recorder.yaml"), "-p",
                         "flush_interval:=1.0"]) as recorder, \
            NodeProcess("deepc_ros.nodes.plant_node",
                        ["--params-file", str(CONFIG / "plant.yaml"),
                         "-p", "timing:=realtime", "-p", f"seconds_per_step:={step_s}",
                         "-p", "n_steps:=100000", "-p", "wait_for_controller:=false",
                         "-p", "wait_for_nodes:=[recorder]",
                         "-p", "startup_timeout:=30.0", "-p", "ack_timeout:=1.0"],
                        env, tmp_path, timeout=90) as plant:
        # two refreshes of metadata.yaml with steps in them: the second of a running loop
        first = wait_for(lambda: (metadata_counts(bag) or {}).get(clock), 60.0,
                         "metadata.yaml to count /clock")
        wait_for(lambda: (metadata_counts(bag) or {}).get(clock, 0) > first, 60.0,
                 "metadata.yaml to count more steps")
        counted = metadata_counts(bag)
        recorder.signal(signal.SIGKILL)
        recorder.proc.wait(timeout=10)
        assert plant.proc.poll() is None, plant.stderr  # the loop still ran at the kill
        plant.stop(signal.SIGINT, timeout=15)
    with pytest.warns(BagTruncatedWarning, match="file ends early"):
        reader = BagReader(bag)
    assert reader.truncated
    stepped = {clock} | {wire.zone_topic(t) for t in wire.LOOP_TOPICS}
    got: Dict[str, List[int]] = {}
    for m in reader.messages():
        steps = got.setdefault(m.topic, [])
        if m.topic in stepped:
            msg = reader.decode(m)
            stamp = msg.clock if m.topic == clock else msg.header.stamp
            steps.append(wire.step_of_stamp(stamp.sec, stamp.nanosec))
        else:
            steps.append(-1)
    print(f"counted before the SIGKILL {counted}; in the bag "
          f"{ {t: len(k) for t, k in got.items()} }")
    assert set(counted) <= set(got), (counted, sorted(got))
    for topic, n in counted.items():
        assert len(got[topic]) >= n > 0, (topic, len(got[topic]), n)
        if topic in stepped:
            assert got[topic] == list(range(len(got[topic]))), topic  # from step 0, no gap
