# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""KPIs of a recorded bag, replay, counterfactual evaluation, identification from a bag.

Most tests read the session's lockstep bag (tests/lockstep.py: 300 identification steps + one
day of OP, plus a copy of the run whose recorder was SIGKILLed). None may change it: every test
that reads it checks that its files are byte-identical afterwards.
"""
from __future__ import annotations

import hashlib
import json
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import pytest
from lockstep import (CONFIG, DAYS, IDENT, METHOD, N_STEPS, LockstepRun, controller_args,
                      plant_args, wait_exit)
from rosutil import (NodeProcess, fresh_domain_id, metadata_counts, ros_env, start_recorder,
                     wait_for)

from deepc_ros.bags import evaluate
from deepc_ros.bags import kpi as bag_kpi
from deepc_ros.bags import recorded
from deepc_ros.bags.bagfile import BagError, BagReader, BagTruncatedWarning, BagWriter
from deepc_ros.bags.recorded import RecordedRun, identification_from_bag, read_run
from deepc_ros.bags.replay import ReplayQos, plan_replay, replay_qos
from deepc_ros.config import STEPS_PER_DAY, PlantConfig
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.model import DataModel
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.metrics import settle_steps, summarize
from deepc_ros.ros import wire
from deepc_ros.sim.loop import Trajectory, run_closed_loop
from deepc_ros.studies.settings import StudyConfig

SETTLE = settle_steps(3.0)


# --------------------------------------------------------------------------------------------
# Helpers and fixtures
# --------------------------------------------------------------------------------------------

def snapshot(folder: Path) -> Dict[str, str]:
    """sha256 of every file under ``folder`` (new or changed files show up as a difference)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def pristine(lockstep_run: LockstepRun) -> Dict[str, Dict[str, str]]:
    return {"bag": snapshot(lockstep_run.bag), "killed": snapshot(lockstep_run.killed_bag)}


def assert_untouched(run: LockstepRun, pristine: Dict[str, Dict[str, str]]) -> None:
    assert snapshot(run.bag) == pristine["bag"], "the input bag was modified"
    assert snapshot(run.killed_bag) == pristine["killed"], "the killed bag was modified"


@pytest.fixture(scope="module")
def reference() -> Tuple[Trajectory, ClosedLoopController]:
    """The same run in process (tests/test_nodes.py shows the bag holds it to the last bit)."""
    return run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=IDENT, method=METHOD),
                           DAYS * STEPS_PER_DAY)


def run_player(bag: Path, env: Dict[str, str], *args: str, module: bool = False,
               timeout: float = 40.0) -> subprocess.CompletedProcess:
    """The replay as its own process: ``deepc-ros replay`` or ``python -m ...replay_node``."""
    cmd = ([sys.executable, "-m", "deepc_ros.nodes.replay_node"] if module
           else [sys.executable, "-m", "deepc_ros.cli", "replay"])
    proc = subprocess.run(cmd + [str(bag), *args], env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def replay_into_recorder(bag: Path, out: Path, tmp: Path, *args: str, module: bool = False,
                         expect: Optional[Dict[str, int]] = None
                         ) -> Tuple[subprocess.CompletedProcess, str]:
    """Replay ``bag`` into a fresh recorder; returns the player's result and recorder stderr.

    Stops the recorder once its metadata.yaml counts ``expect`` (default: every topic of the
    bag, complete); it drains what already arrived before it closes the bag.
    """
    env = ros_env(fresh_domain_id())
    if expect is None:
        expect = {t: info.message_count for t, info in BagReader(bag).topics.items()}
    with start_recorder(out, None, env, tmp) as recorder:
        proc = run_player(bag, env, *args, "--wait-for", "recorder", module=module)
        wait_for(lambda: all((metadata_counts(out) or {}).get(t) == n
                             for t, n in expect.items()),
                 15.0, "the recorder to write every replayed message")
        assert recorder.stop(signal.SIGINT, timeout=15) == 0, recorder.stderr
        return proc, recorder.stderr


def mcap_file(folder: Path) -> Path:
    files = sorted(folder.glob("*.mcap"))
    assert len(files) == 1
    return files[0]


# --------------------------------------------------------------------------------------------
# Architecture
# --------------------------------------------------------------------------------------------

def test_bag_evaluation_runs_without_rclpy(lockstep_run: LockstepRun, tmp_path: Path,
                                           pristine: Dict[str, Dict[str, str]]) -> None:
    bag = str(lockstep_run.bag)
    code = f"""
import sys
from deepc_ros.bags import kpi as bag_kpi
from deepc_ros import cli
from deepc_ros.bags import evaluate
from deepc_ros.bags import recorded
from deepc_ros.bags import replay
from deepc_ros.studies import study
assert bag_kpi.main([{bag!r}, "--json", {str(tmp_path / 'k.json')!r}]) == 0
assert evaluate.main([{bag!r}, "--method", "arx"]) == 0
recorded.identification_from_bag({bag!r})
loaded = sorted(m for m in sys.modules if m.split(".")[0] == "rclpy")
assert not loaded, loaded
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert_untouched(lockstep_run, pristine)


def test_recorded_topics_and_types_are_the_wire_table(lockstep_run: LockstepRun) -> None:
    """What the nodes published (and the recorder stored) is deepc_ros.ros.wire's table."""
    recorded_types = {t: i.type for t, i in BagReader(lockstep_run.bag).topics.items()}
    assert recorded_types == {wire.zone_topic(t): wire.TOPIC_TYPES[t] for t in wire.LOOP_TOPICS}


# --------------------------------------------------------------------------------------------
# deepc-ros kpi
# --------------------------------------------------------------------------------------------

def test_kpi_of_a_lockstep_bag_equals_the_in_process_kpi_functions(
        lockstep_run: LockstepRun, reference, tmp_path: Path, capsys: pytest.CaptureFixture,
        pristine: Dict[str, Dict[str, str]]) -> None:
    traj, _ = reference
    mask = traj.control_mask()
    want = summarize(traj.y_true[mask], traj.y_measured[mask], traj.u[mask],
                     traj.reference[mask], traj.solve_ms[mask], traj.fallback[mask], SETTLE)
    started = time.perf_counter()
    assert bag_kpi.main([str(lockstep_run.bag), "--json", str(tmp_path / "kpi.json"),
                         "--plots", str(tmp_path / "plots")]) == 0
    seconds = time.perf_counter() - started
    out = capsys.readouterr().out
    doc = json.loads((tmp_path / "kpi.json").read_text())
    got = doc["closed_loop"]
    for key in ("rmse", "rmse_measured", "smoothness"):
        assert abs(got[key] - want[key]) <= 1e-12, (key, got[key], want[key])
    assert (got["steps"], got["evaluated_steps"]) == (DAYS * STEPS_PER_DAY,
                                                      DAYS * STEPS_PER_DAY - SETTLE)
    assert got["fallbacks"] == 0 and got["held"] == 0 and doc["steps"]["held"] == 0
    assert doc["steps"] == {"recorded": N_STEPS, "complete": N_STEPS, "identification": IDENT,
                            "warmup": 0, "control": DAYS * STEPS_PER_DAY, "plant": N_STEPS,
                            "held": 0}
    # The solve times are the recorded ones (the node's, not the in-process run's).
    statuses = [s for s in read_run(lockstep_run.bag).status if s["phase"] == "control"]
    solve = np.array([s["solve_ms"] for s in statuses])
    assert got["solve_ms_median"] == float(np.median(solve))
    assert got["solve_ms_p95"] == float(np.percentile(solve, 95))
    assert got["solve_ms_max"] == float(np.max(solve))
    assert [(s["method"], s["k_first"], s["k_last"]) for s in doc["segments"]] == \
        [(METHOD, IDENT, N_STEPS - 1)]
    assert re.search(rf"^closed loop\s+{DAYS * STEPS_PER_DAY}\s+{DAYS * STEPS_PER_DAY - SETTLE}\s",
                     out, re.M), out
    assert f"#1 {METHOD} k {IDENT}-{N_STEPS - 1}" in out
    for name in ("temperature", "heating_power", "solve_times"):
        png = tmp_path / "plots" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    print(f"kpi of a {N_STEPS}-step bag with JSON and figures: {seconds:.2f} s")
    assert_untouched(lockstep_run, pristine)


def _status_rows(traj: Trajectory) -> List[dict]:
    return [{"k": int(k), "phase": p, "method": m, "u": float(u), "reference": float(r),
             "solve_ms": float(s), "fallback": bool(f)}
            for k, p, m, u, r, s, f in zip(traj.k, traj.phase, traj.method, traj.u,
                                           traj.reference, traj.solve_ms, traj.fallback)]


def test_kpi_finds_method_segments_and_their_held_steps() -> None:
    """Segments from the status topic: a run swapping arx -> iv -> arx every 30 steps."""
    ident, n_ctrl = 221, 90
    swaps = {ident: "arx", ident + 30: "iv", ident + 60: "arx"}
    traj, _ = run_closed_loop(PlantConfig(), ControllerConfig(ident_steps=ident), n_ctrl,
                              schedule=swaps.get)
    rows = _status_rows(traj)
    hole = ident + 40  # a step the controller never answered: the plant held it
    run = RecordedRun(path=Path("mem"), truncated=False, message_count=0, topics={},
                      k=np.array([r["k"] for r in rows if r["k"] != hole]),
                      status=[r for r in rows if r["k"] != hole],
                      y_true={int(k): float(y) for k, y in zip(traj.k, traj.y_true)},
                      y_measured={int(k): float(y) for k, y in zip(traj.k, traj.y_measured)},
                      held={hole: True})
    k = bag_kpi.bag_kpis(run, settle_hours=3.0)  # 18 steps settle: all inside segment 1
    assert [(s["method"], s["k_first"], s["k_last"]) for s in k["segments"]] == [
        ("arx", ident, ident + 29), ("iv", ident + 30, ident + 59), ("arx", ident + 60, ident + 89)]
    assert [s["held"] for s in k["segments"]] == [0, 1, 0] and k["closed_loop"]["held"] == 1
    assert k["methods"]["arx"]["segments"] == 2 and k["methods"]["arx"]["steps"] == 60
    for seg, (a, b, excluded) in zip(k["segments"], [(ident, ident + 30, SETTLE),
                                                     (ident + 30, ident + 60, 0),
                                                     (ident + 60, ident + 90, 0)]):
        keep = np.array([i for i in range(a, b) if i != hole])
        want = summarize(traj.y_true[keep], traj.y_measured[keep], traj.u[keep],
                         traj.reference[keep], traj.solve_ms[keep], traj.fallback[keep], excluded)
        for key in ("rmse", "rmse_measured", "smoothness", "solve_ms_median"):
            assert abs(seg[key] - want[key]) <= 1e-12, (seg["method"], key)
    table = bag_kpi.format_table(k)
    assert "#2 iv k 251-280" in table and "arx (all segments)" in table


def test_held_steps_from_publish_times() -> None:
    ms = 1_000_000
    meas = {k: 10 * k * ms for k in range(6)}  # the plant publishes step k at 10k ms
    status = {0: 2 * ms, 1: 12 * ms, 2: 33 * ms, 4: 42 * ms, 5: 52 * ms}
    commands = [1 * ms, 11 * ms, 32 * ms, 41 * ms, 51 * ms]  # step 2 answered after step 3 came
    held = recorded._held_steps(meas, status, commands, have_commands=True, truncated=False)
    assert held == {0: False, 1: False, 2: True, 3: True, 4: False, 5: False}
    # A truncated file: a missing answer after the last recovered one is not called held.
    meas[6] = 60 * ms
    held = recorded._held_steps(meas, status, commands, have_commands=True, truncated=True)
    assert held[3] is True and 6 not in held


def test_kpi_compares_two_bags_side_by_side(lockstep_run: LockstepRun, tmp_path: Path,
                                            capsys: pytest.CaptureFixture,
                                            pristine: Dict[str, Dict[str, str]]) -> None:
    assert bag_kpi.main([str(lockstep_run.bag), str(lockstep_run.killed_bag),
                         "--json", str(tmp_path / "ab.json"), "--plots", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert f"A = {lockstep_run.bag}: {N_STEPS} steps" in captured.out
    assert f"B = {lockstep_run.killed_bag}:" in captured.out
    assert "method op" in captured.out and re.search(r"RMSE true \[K\]\s+\d\.\d{4}\s+\d\.\d{4}\s+"
                                                     r"[+-]\d\.\d{4}", captured.out)
    assert "file ends early" in captured.err
    doc = json.loads((tmp_path / "ab.json").read_text())
    assert [b["bag"] for b in doc["bags"]] == [str(lockstep_run.bag),
                                               str(lockstep_run.killed_bag)]
    assert (tmp_path / "a_temperature.png").is_file() and (tmp_path / "b_solve_times.png").is_file()
    assert_untouched(lockstep_run, pristine)


# --------------------------------------------------------------------------------------------
# Replay
# --------------------------------------------------------------------------------------------

def test_replay_rate_0_into_a_fresh_recorder_gives_the_same_messages(
        lockstep_run: LockstepRun, tmp_path: Path, pristine: Dict[str, Dict[str, str]]) -> None:
    out = tmp_path / "replayed"
    proc, recorder_err = replay_into_recorder(lockstep_run.bag, out, tmp_path, "--rate", "0")
    n_topics = len(wire.LOOP_TOPICS)
    assert f"replay: {N_STEPS * n_topics} messages on {n_topics} topics" in proc.stdout
    original, again = BagReader(lockstep_run.bag), BagReader(out)
    assert {t: i.type for t, i in again.topics.items()} == \
        {t: i.type for t, i in original.topics.items()}
    for topic, info in again.topics.items():
        offered = info.qos_profiles()[0]
        stored = original.topics[topic].qos_profiles()[0]
        assert (offered["reliability"], offered["durability"]) == \
            (stored["reliability"], stored["durability"])
        assert info.type_description_hash == original.topics[topic].type_description_hash
    before = list(original.messages())
    after = list(again.messages())
    # Byte-equal CDR payloads, per topic in the same order ...
    for topic in original.topics:
        assert [m.data for m in after if m.topic == topic] == \
            [m.data for m in before if m.topic == topic], topic
    # ... and across topics in the order they were published (DDS source timestamps), which is
    # the recorded order. (The recorder's own receive order may interleave simultaneous topics.)
    replayed = sorted(after, key=lambda m: m.publish_time_ns)
    assert [(m.topic, m.data) for m in replayed] == [(m.topic, m.data) for m in before]
    total = N_STEPS * n_topics
    assert f"total: received {total}, written {total}" in recorder_err
    assert_untouched(lockstep_run, pristine)


def retimed_bag(source: Path, folder: Path, first_step: int, steps: int,
                period_s: float) -> BagWriter:
    """The messages of ``steps`` steps of ``source`` as if recorded in realtime.

    One step per ``period_s`` s with up to 30 % jitter (the lockstep bag is too fast to replay at
    rate 10: ~2 ms per step). Payloads, topics and QoS are the source's.
    """
    reader = BagReader(source)
    rng = np.random.default_rng(4)
    writer = BagWriter(folder)
    for topic, info in reader.topics.items():
        writer.add_topic(topic, info.type, info.offered_qos_profiles, info.type_description_hash)
    step, t_step, base, step_start = -1, 0, 1_800_000_000 * 10**9, 0
    for m in reader.messages():
        if m.topic == "/clock":  # the plant's first message of each step
            step += 1
            step_start = m.log_time_ns
            t_step = base + int((step - first_step) * period_s * 1e9
                                + rng.uniform(0, 0.3 * period_s) * 1e9)
        if first_step <= step < first_step + steps:
            t = t_step + (m.log_time_ns - step_start)
            writer.write(m.topic, m.data, t, t)
    writer.close()
    return writer


def timing_errors(source: Path, replayed: Path, rate: float, field: str) -> np.ndarray:
    """Per message.

    Replayed relative time minus recorded relative time / rate, in s, matching messages per topic in
    order (payloads checked equal). ``field``: ``publish_time_ns`` (the DDS source timestamp: when
    the replay published) or ``log_time_ns`` (when the recorder got it).
    """
    src = list(BagReader(source).messages())
    new = list(BagReader(replayed).messages())
    pairs = []
    for topic in {m.topic for m in src}:
        a = [m for m in src if m.topic == topic]
        b = [m for m in new if m.topic == topic]
        assert [m.data for m in a] == [m.data for m in b], topic
        pairs += list(zip(a, b))
    pairs.sort(key=lambda p: p[0].log_time_ns)
    s0, n0 = pairs[0][0].log_time_ns, getattr(pairs[0][1], field)
    return np.array([((getattr(b, field) - n0) - (a.log_time_ns - s0) / rate) / 1e9
                     for a, b in pairs])


class _VirtualTime:
    """``time`` for the replay loop.

    Sleep advances a virtual clock, so the schedule the loop follows is observable exactly, whatever
    the machine's load.
    """

    def __init__(self) -> None:
        self.now = 1000.0

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += max(seconds, 0.0)


class _RecordingNode:
    """A stand-in for the rclpy node: its publishers record (virtual time, message)."""

    def __init__(self, clock: _VirtualTime) -> None:
        self.clock = clock
        self.published: List[Tuple[str, float, object]] = []

    def create_publisher(self, msg_type, topic, qos):
        node = self

        class Pub:

            def publish(self, msg) -> None:
                if topic == "/clock":
                    msg = msg.clock.sec * 10**9 + msg.clock.nanosec
                node.published.append((topic, node.clock.now, msg))
        return Pub()


def test_replay_loop_publishes_on_the_planned_schedule_and_clock(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The replay node's loop (Player) under a virtual clock.

    Every message at (log time - window start) / rate, /clock = the recorded time at that instant.
    """
    from deepc_ros.nodes import replay_node

    folder = tmp_path / "bag"
    t0 = 1_800_000_000 * 10**9
    offsets_s = [0.0, 1.0, 1.5, 4.0, 4.0, 7.25]
    with BagWriter(folder) as w:
        w.add_topic("/a", "std_msgs/msg/Float64", "")
        for i, off in enumerate(offsets_s):
            t = t0 + int(off * 1e9)
            w.write("/a", b"\x00\x01\x00\x00" + np.float64(i).tobytes(), t, t)
    plan = plan_replay(BagReader(folder))
    assert plan.publish_clock  # no recorded /clock: the replay publishes the log times
    clock = _VirtualTime()
    monkeypatch.setattr(replay_node, "time", clock)
    node = _RecordingNode(clock)
    rate = 2.0
    player = replay_node.Player(node, plan, depth=10, clock_hz=4.0, rate=rate)
    start = clock.now
    assert player.play_once(rate, lambda: False)
    sent = [(t - start, data) for topic, t, data in node.published if topic == "/a"]
    # due = offset / rate: [0, 0.5, 0.75, 2.0, 2.0, 3.625] s, in recorded order
    assert [t for t, _ in sent] == pytest.approx([0.0, 0.5, 0.75, 2.0, 2.0, 3.625], abs=1e-9)
    assert [d for _, d in sent] == [m.data for m in plan.messages]
    ticks = [(t - start, ns) for topic, t, ns in node.published if topic == "/clock"]
    # the clock never runs backwards, ticks between messages (4 Hz over 3.6 s: > 10 ticks)
    # and always shows the recorded time of the instant: t0 + elapsed * rate
    assert [ns for _, ns in ticks] == sorted({ns for _, ns in ticks}) and len(ticks) > 10
    for elapsed, ns in ticks:
        assert ns == pytest.approx(t0 + elapsed * rate * 1e9, abs=1e3), elapsed
    # each message is preceded by the clock at its own log time
    order = [(topic, data) for topic, _, data in node.published]
    for m, (_, data) in zip(plan.messages, sent):
        i = order.index(("/a", data))
        assert max(ns for topic, ns in order[:i] if topic == "/clock") == m.log_time_ns
    assert player.lateness_s == pytest.approx([0.0] * len(offsets_s), abs=1e-9)


def test_replay_rate_10_keeps_the_recorded_order_payloads_and_clock(
        lockstep_run: LockstepRun, tmp_path: Path, pristine: Dict[str, Dict[str, str]]) -> None:
    """The real node at rate 10.

    Its schedule is tested under a virtual clock above; the wall-clock timing error is a
    measurement, printed here, not asserted.
    """
    source = tmp_path / "realtime"
    retimed_bag(lockstep_run.bag, source, IDENT - 30, 60, period_s=0.2)  # 12 s -> 1.2 s
    out = tmp_path / "replayed"
    proc, _ = replay_into_recorder(source, out, tmp_path, "--rate", "10", module=True)
    sent = timing_errors(source, out, 10.0, "publish_time_ns")  # (checks payloads per topic)
    received = timing_errors(source, out, 10.0, "log_time_ns")
    assert sent.size == BagReader(source).message_count > 550  # all, payloads equal
    print(f"rate 10: timing error per message max {1e3 * np.max(np.abs(sent)):.2f} ms as "
          f"published, {1e3 * np.max(np.abs(received)):.2f} ms as received; "
          f"{proc.stdout.strip()}")
    # published (DDS source timestamps) in the recorded order, across topics
    src = [(m.topic, m.data) for m in BagReader(source).messages()]
    replayed = sorted(BagReader(out).messages(), key=lambda m: m.publish_time_ns)
    assert [(m.topic, m.data) for m in replayed] == src
    # /clock is the recorded one (the plant's simulation time), on the recorded schedule.
    clock = [BagReader(out).decode(m) for m in BagReader(out).messages(["/clock"])]
    assert [c.clock.sec for c in clock] == [600 * k for k in range(IDENT - 30, IDENT + 30)]
    assert_untouched(lockstep_run, pristine)


def test_replay_publishes_clock_from_the_log_times(lockstep_run: LockstepRun,
                                                   tmp_path: Path) -> None:
    source = tmp_path / "realtime"
    retimed_bag(lockstep_run.bag, source, IDENT - 5, 10, period_s=0.5)  # 5 s -> 0.5 s
    replayed = list(BagReader(source).messages(["/status", "/zone_temperature"]))
    expect = {t: sum(m.topic == t for m in replayed) for t in ("/status", "/zone_temperature")}
    out = tmp_path / "replayed"
    replay_into_recorder(source, out, tmp_path, "--rate", "10", "--clock", "log",
                         "--topics", "/status", "/zone_temperature", "/clock", expect=expect)
    reader = BagReader(out)
    assert set(reader.topics) == {"/status", "/zone_temperature", "/clock"}
    clocks = sorted(((m, reader.decode(m)) for m in reader.messages(["/clock"])),
                    key=lambda mc: mc[0].publish_time_ns)  # in publication order
    values = [c.clock.sec * 10**9 + c.clock.nanosec for _, c in clocks]
    assert values == sorted(values) and len(values) > 20  # ticks between the messages too
    # Every replayed message was preceded by the clock at its recorded log time (the clock's
    # pace is tested under a virtual clock above).
    assert {m.log_time_ns for m in replayed} <= set(values)
    # ... published before that message (by the DDS source timestamps).
    clock_pub = {v: m.publish_time_ns for (m, _), v in zip(clocks, values)}
    for mine, m in zip(sorted(reader.messages(["/status", "/zone_temperature"]),
                              key=lambda x: x.publish_time_ns), replayed):
        assert mine.data == m.data
        assert clock_pub[m.log_time_ns] <= mine.publish_time_ns


def test_replay_plan_windows_topics_and_qos(tmp_path: Path) -> None:
    folder = tmp_path / "bag"
    with BagWriter(folder) as w:
        w.add_topic("/a", "std_msgs/msg/Float64", "")
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", "")
        for i in range(10):
            w.write("/a", b"\x00\x01\x00\x00" + bytes(8), 10**9 * i, 10**9 * i)
            w.write("/clock", b"\x00\x01\x00\x00" + bytes(8), 10**9 * i + 1, 10**9 * i + 1)
    reader = BagReader(folder)
    plan = plan_replay(reader, ["/a"], start_s=2.0, duration_s=3.0)
    assert [m.log_time_ns for m in plan.messages] == [10**9 * i for i in (2, 3, 4, 5)]
    assert plan.publish_clock and plan.due_s(plan.messages[1], 2.0) == 0.5
    assert plan.due_s(plan.messages[1], 0.0) == 0.0
    assert plan.clock_ns(1.0, 2.0) == 4 * 10**9 and plan.clock_ns(100.0, 1.0) == 5 * 10**9
    assert not plan_replay(reader).publish_clock  # the recorded /clock is replayed instead
    assert "/clock" not in plan_replay(reader, clock="log").topics
    with pytest.raises(BagError,
                       match=rf"{folder}: no topic /b in the bag \(it holds /a, /clock\)"):
        plan_replay(reader, ["/b"])
    assert replay_qos([], 1000) == ReplayQos(depth=1000)
    mixed = [{"history": "unknown", "depth": 0, "reliability": "reliable",
              "durability": "transient_local", "deadline": {"sec": 1, "nsec": 0}},
             {"history": "keep_last", "depth": 5, "reliability": "best_effort",
              "durability": "transient_local", "deadline": {"sec": 1, "nsec": 0}}]
    q = replay_qos(mixed, 1000)
    assert (q.reliability, q.durability, q.depth, q.deadline_ns) == \
        ("best_effort", "transient_local", 5, 10**9)


# --------------------------------------------------------------------------------------------
# Counterfactual evaluation and the controller's preloaded history
# --------------------------------------------------------------------------------------------

def test_preload_history_reproduces_the_online_controller() -> None:
    cfg = ControllerConfig(ident_steps=221, method="bl")
    traj, online = run_closed_loop(PlantConfig(), cfg, 30)
    from deepc_ros.sim.building import BuildingPlant
    w = BuildingPlant(PlantConfig(), 251, horizon=cfg.tf).w[:, :2]
    offline = ClosedLoopController(cfg, ident=online.model.data)
    with pytest.raises(ValueError, match=r"expected u\(6,\), w\(6, 2\), y\(6,\)"):
        offline.preload_history(np.zeros(5), np.zeros((6, 2)), np.zeros(6))
    for k in range(221, 251):
        offline.preload_history(traj.u[k - 6:k], w[k - 6:k], traj.y_measured[k - 6:k])
        assert offline.step(k, traj.y_measured[k], w[k:k + cfg.tf]) == traj.u[k]
        assert offline.last.phase == "control"
    with pytest.raises(RuntimeError, match="identified"):
        ClosedLoopController(cfg).preload_history(np.zeros(6), np.zeros((6, 2)), np.zeros(6))


def test_evaluate_reads_the_controller_parameters_like_the_node(tmp_path: Path) -> None:
    from deepc_ros.config import ConfigError

    assert evaluate.load_controller_config(str(CONFIG / "controller.yaml")) == ControllerConfig()
    params = tmp_path / "controller.yaml"
    params.write_text("/**:\n  ros__parameters:\n    tini: 5\n    reference.day_setpoint: 20.5\n"
                      "    osqp:\n      max_iter: 100\n    schedule: arx,op\n    qos_depth: 10\n")
    cfg = evaluate.load_controller_config(str(params), ["lam:=1000", "osqp.eps_abs:=1e-5"])
    assert (cfg.tini, cfg.reference.day_setpoint, cfg.osqp.max_iter, cfg.lam,
            cfg.osqp.eps_abs) == (5, 20.5, 100, 1000.0, 1e-5)
    with pytest.raises(ConfigError, match="unknown key 'lamda'"):
        evaluate.load_controller_config(None, ["lamda:=3"])
    with pytest.raises(ConfigError, match="not found"):
        evaluate.load_controller_config(str(tmp_path / "none.yaml"))


def test_evaluate_with_the_recorded_method_reproduces_the_recorded_inputs(
        lockstep_run: LockstepRun, tmp_path: Path, capsys: pytest.CaptureFixture,
        pristine: Dict[str, Dict[str, str]]) -> None:
    run = read_run(lockstep_run.bag, need=("status", "zone_temperature"), forecasts=True)
    result = evaluate.evaluate_run(run, METHOD, ControllerConfig(),
                                   recorded.identification_from_run(run))
    s = result["summary"]
    assert s["steps"] == DAYS * STEPS_PER_DAY and s["skipped_steps"] == []
    assert s["u_max_abs_diff_W"] <= 1e-6, s["u_max_abs_diff_W"]
    assert s["recorded_methods"] == {METHOD: DAYS * STEPS_PER_DAY}
    # The command line, another method: what IV would have done here.
    assert evaluate.main([str(lockstep_run.bag), "--method", "iv", "--params-file",
                          str(CONFIG / "controller.yaml"), "--json", str(tmp_path / "e.json"),
                          "--csv", str(tmp_path / "e.csv"), "--steps"]) == 0
    out = capsys.readouterr().out
    assert f"method iv over {DAYS * STEPS_PER_DAY} recorded closed-loop steps" in out
    assert "predicted tracking" in out and re.search(r"^\s*300\s+op\s", out, re.M)
    doc = json.loads((tmp_path / "e.json").read_text())
    u_iv = np.array([r["u_evaluated"] for r in doc["steps"]])
    assert u_iv.size == DAYS * STEPS_PER_DAY and np.all((0 <= u_iv) & (u_iv <= 600))
    assert len((tmp_path / "e.csv").read_text().splitlines()) == DAYS * STEPS_PER_DAY + 1
    # Parameters that do not fit the recording are named.
    assert evaluate.main([str(lockstep_run.bag), "--method", "op",
                          "-p", "reference.day_setpoint:=20.0"]) == 2
    err = capsys.readouterr().err
    assert f"{lockstep_run.bag}: recorded reference at step" in err and "20" in err
    assert_untouched(lockstep_run, pristine)


# --------------------------------------------------------------------------------------------
# Identification from a bag
# --------------------------------------------------------------------------------------------

BLOCKS = ("Up", "Wp", "Yp", "Uf", "Wf", "Yf")


def test_ident_bag_hankel_matrices_equal_the_online_ones(
        lockstep_run: LockstepRun, reference, pristine: Dict[str, Dict[str, str]]) -> None:
    _, online = reference
    ident = identification_from_bag(lockstep_run.bag)
    model = DataModel(ident, ControllerConfig(ident_steps=ident.T))
    assert ident.T == IDENT
    for name in ("u", "w", "y"):
        assert np.array_equal(getattr(ident, name), getattr(online.model.data, name)), name
    for name in BLOCKS:
        assert np.array_equal(getattr(model.blocks, name), getattr(online.model.blocks, name))
    # ... and equal to the ones the controller node built online in that run (its log).
    logged = re.findall(r"Hankel sha256 ([0-9a-f]{64})", lockstep_run.controller_err)
    assert logged == [model.blocks.digest()], lockstep_run.controller_err[-2000:]
    assert_untouched(lockstep_run, pristine)


def test_controller_node_from_ident_bag_warms_up_and_controls(
        lockstep_run: LockstepRun, tmp_path: Path, pristine: Dict[str, Dict[str, str]]) -> None:
    env = ros_env(fresh_domain_id())
    n = 20
    with NodeProcess("deepc_ros.nodes.controller_node",
                     controller_args("-p", f"ident_bag:={lockstep_run.bag}",
                                     "-p", "method:=iv", "-p", "schedule:=iv,op"),
                     env, tmp_path, timeout=40) as controller, \
            NodeProcess("deepc_ros.nodes.plant_node", plant_args("-p", f"n_steps:={n}"),
                        env, tmp_path, timeout=40) as plant:
        assert wait_exit(plant, 40) == 0, plant.stderr
        assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
        log, out = controller.stderr, controller.stdout_path.read_text()
    assert f"finished {n} of {n} steps (lockstep), held 0" in plant.stdout_path.read_text()
    assert f"{n} steps (last k={n - 1}, phase control, method iv)" in out
    assert f"{IDENT} samples from bag {lockstep_run.bag}" in log
    online = re.findall(r"Hankel sha256 ([0-9a-f]{64})", lockstep_run.controller_err)
    assert re.findall(r"Hankel sha256 ([0-9a-f]{64})", log) == online
    assert_untouched(lockstep_run, pristine)


def test_controller_node_rejects_a_bad_ident_bag(tmp_path: Path) -> None:
    from rclpy.parameter import Parameter
    from rosutil import ros_context

    from deepc_ros.nodes.controller_node import ControllerNode

    missing = tmp_path / "no_bag"
    with ros_context(fresh_domain_id()) as context:
        with pytest.raises(BagError, match=f"{missing}: no such file or directory"):
            ControllerNode(context=context,
                           parameter_overrides=[Parameter("ident_bag", value=str(missing))])


def test_study_with_ident_bag(lockstep_run: LockstepRun, monkeypatch: pytest.MonkeyPatch,
                              capsys: pytest.CaptureFixture,
                              pristine: Dict[str, Dict[str, str]]) -> None:
    from deepc_ros import cli
    from deepc_ros.studies import study

    ident = identification_from_bag(lockstep_run.bag)
    cfg = StudyConfig(days=0.25, methods=("op",), scenarios=("with_gains",))
    traj, k = study.run_one(cfg, "with_gains", "op", ident)
    assert traj.phase[:6] == ["warmup"] * 6 and "identification" not in traj.phase
    assert traj.phase.count("control") == cfg.control_steps and k["steps"] == cfg.control_steps
    # The command line hands the bag's identification data to the study.
    seen = {}

    def fake_run_study(c, out, progress=True, ident=None, executor=None):
        seen.update(cfg=c, ident=ident)
        return {"scenarios": {}, "findings": [], "wall_s": 0.0}

    monkeypatch.setattr(study, "run_study", fake_run_study)
    assert cli.main(["study", "--ident-bag", str(lockstep_run.bag), "--quiet"]) == 0
    assert seen["ident"].T == IDENT and seen["cfg"].controller.ident_steps == IDENT
    assert np.array_equal(seen["ident"].u, ident.u)
    assert cli.main(["study", "--ident-bag", str(lockstep_run.bag / "nope")]) == 2
    assert f"{lockstep_run.bag / 'nope'}: no such file or directory" in capsys.readouterr().err
    assert_untouched(lockstep_run, pristine)


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------

def run_tools(path: Path, capsys: pytest.CaptureFixture,
              replay: bool = True) -> List[Tuple[int, str]]:
    """kpi, evaluate and (unless not ``replay``) replay on ``path``.

    Replay fails before rclpy starts on what is not a bag; a valid bag of other topics it
    would replay.
    """
    from deepc_ros.nodes import replay_node

    results = []
    calls = [lambda: bag_kpi.main([str(path)]),
             lambda: evaluate.main([str(path), "--method", "op"])]
    if replay:
        calls.append(lambda: replay_node.main([str(path)]))
    for call in calls:
        rc = call()
        results.append((rc, capsys.readouterr().err))
    return results


def test_bad_input_missing_path(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    missing = tmp_path / "nowhere" / "bag"
    for rc, err in run_tools(missing, capsys):
        assert rc == 2 and f"{missing}: no such file or directory" in err, err
    with pytest.raises(BagError, match=f"{missing}: no such file or directory"):
        identification_from_bag(missing)


def test_bad_input_folder_that_is_not_a_bag(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    folder = tmp_path / "notes"
    folder.mkdir()
    (folder / "readme.txt").write_text("not a bag\n")
    for rc, err in run_tools(folder, capsys):
        assert rc == 2 and f"{folder}: not a bag folder" in err, err
    assert snapshot(folder) == {"readme.txt": hashlib.sha256(b"not a bag\n").hexdigest()}


def test_bad_input_mcap_with_other_topics(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    folder = tmp_path / "other"
    with BagWriter(folder) as w:
        w.add_topic("/foo", "std_msgs/msg/Float64")
        w.add_topic("/bar/temperature", "sensor_msgs/msg/Temperature")
        w.write("/foo", b"\x00\x01\x00\x00" + bytes(8), 1, 1)
    before = snapshot(folder)
    for path in (folder, mcap_file(folder)):  # the folder and the bare .mcap file
        results = run_tools(path, capsys, replay=False)  # replay plays any bag
        for rc, err in results:
            assert rc == 2, err
            assert f"{path}: not a deepc_ros closed-loop bag: no " in err
            assert "status" in err and "(it holds /bar/temperature, /foo)" in err
    with pytest.raises(BagError, match="no status / zone_temperature / forecast topic"):
        identification_from_bag(folder)
    assert snapshot(folder) == before


def recovered_steps_independently(path: Path) -> int:
    """Complete steps (status and both temperatures) in the complete chunks of a cut file.

    Read with the mcap library's stream reader alone (not deepc_ros.bags.bagfile).
    """
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    schemas, channels, steps = {}, {}, {"/status": set(), "/zone_temperature": set(),
                                        "/zone_temperature_true": set()}
    decoders = {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels[record.channel_id]
                    if ch.topic not in steps:
                        continue
                    dec = decoders.setdefault(ch.topic, DecoderFactory().decoder_for(
                        ch.message_encoding, schemas[ch.schema_id]))
                    msg = dec(record.data)
                    if ch.topic == "/status":
                        steps[ch.topic].add(msg.step)
                    else:
                        steps[ch.topic].add(msg.header.stamp.sec // 600)
        except Exception:  # the cut: the last chunk is incomplete
            pass
    return len(set.intersection(*steps.values()))


def test_bad_input_truncated_file_of_a_killed_recorder(
        lockstep_run: LockstepRun, reference, tmp_path: Path, capsys: pytest.CaptureFixture,
        pristine: Dict[str, Dict[str, str]]) -> None:
    killed = lockstep_run.killed_bag
    n = recovered_steps_independently(mcap_file(killed))
    # The killed recorder lost its unfinished chunk (almost surely some closed-loop steps).
    assert IDENT < n <= N_STEPS, n
    with pytest.warns(BagTruncatedWarning):
        assert read_run(killed).truncated
    assert bag_kpi.main([str(killed), "--json", str(tmp_path / "k.json")]) == 0
    err = capsys.readouterr().err
    assert f"deepc-ros kpi: warning: {mcap_file(killed)}: file ends early" in err
    assert f"recovered {n} complete steps (k 0..{n - 1})" in err
    doc = json.loads((tmp_path / "k.json").read_text())
    assert doc["truncated"] and doc["steps"]["complete"] == n
    # The KPIs of what is readable: the in-process ones over the same steps.
    traj, _ = reference
    sl = slice(IDENT, n)
    want = summarize(traj.y_true[sl], traj.y_measured[sl], traj.u[sl], traj.reference[sl],
                     traj.solve_ms[sl], traj.fallback[sl], SETTLE)
    for key in ("rmse", "rmse_measured", "smoothness"):
        assert abs(doc["closed_loop"][key] - want[key]) <= 1e-12, key
    assert doc["closed_loop"]["steps"] == n - IDENT and doc["closed_loop"]["held"] == 0
    with pytest.warns(BagTruncatedWarning, match=f"recovered {n} complete steps"):
        assert identification_from_bag(killed).T == IDENT
    assert evaluate.main([str(killed), "--method", METHOD]) == 0
    assert "file ends early" in capsys.readouterr().err
    # The replay publishes what was recovered, and says so.
    proc = run_player(killed, ros_env(fresh_domain_id()), "--rate", "0", "--no-wait",
                      "--topics", "/status", module=True)
    assert "file ends early" in proc.stderr and re.search(r"recovered \d+ messages", proc.stderr)
    assert f"replay: {BagReader(killed, warn=False).topics['/status'].message_count} messages" \
        in proc.stdout
    assert_untouched(lockstep_run, pristine)


def test_bad_input_corrupted_chunk(lockstep_run: LockstepRun, tmp_path: Path,
                                   capsys: pytest.CaptureFixture) -> None:
    from mcap.reader import make_reader

    folder = tmp_path / "bag"
    shutil.copytree(lockstep_run.bag, folder)
    path = mcap_file(folder)
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    chunk = max(chunks, key=lambda c: c.chunk_length)  # a full one: every topic has messages in it
    data = bytearray(path.read_bytes())
    end = chunk.chunk_start_offset + chunk.chunk_length
    for i in range(end - 200, end - 190):  # inside the chunk's records, covered by its CRC
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    before = snapshot(folder)
    for rc, err in run_tools(folder, capsys):
        assert rc == 2 and f"{path}: corrupted chunk" in err, err
    assert snapshot(folder) == before


def test_outputs_are_never_written_into_the_input_bag(
        lockstep_run: LockstepRun, capsys: pytest.CaptureFixture,
        pristine: Dict[str, Dict[str, str]]) -> None:
    bag = lockstep_run.bag
    calls = [lambda: bag_kpi.main([str(bag), "--json", str(bag / "kpi.json")]),
             lambda: bag_kpi.main([str(bag), "--plots", str(bag)]),
             lambda: bag_kpi.main([str(mcap_file(bag)), "--plots", str(bag / "figs")]),
             lambda: evaluate.main([str(bag), "--method", "op", "--csv", str(bag / "e.csv")])]
    for call in calls:
        assert call() == 2
        assert "would be written into the input bag" in capsys.readouterr().err
    assert_untouched(lockstep_run, pristine)
