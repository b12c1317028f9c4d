# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Node faults with real processes.

A controller killed and restarted, a plant restarted, a recorder killed, an output folder that
cannot be written, a disk that fills up while recording.

Written to hold on a loaded machine: nothing here assumes how many steps or messages go by in
some wall-clock time. Every wait is on an observable event (a status message, a process exit, what
the bag on disk holds, the recorder's file growing) with a generous timeout that only a failure
ever uses up, and the expected counts are derived from what actually happened (the steps the
plant logged as held, the step the controller was killed at).
"""
from __future__ import annotations

import math
import os
import re
import resource
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Callable, Dict, List, Optional, TypeVar

import pytest
from deepc_ros_interfaces.msg import ControllerStatus, HeatingCommand, Plan
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rosutil import (NodeProcess, fresh_domain_id, metadata_counts, ros_context, ros_env,
                     start_recorder, wait_for)
from std_msgs.msg import String

from deepc_ros.bags.bagfile import BagError, BagReader, BagTruncatedWarning
from deepc_ros.bags.recorded import identification_from_bag
from deepc_ros.nodes import common
from deepc_ros.ros import wire

T = TypeVar("T")

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
IDENT = 221
TINI = 6  # config/controller.yaml
# Waits end on their event; these bounds are only ever used up by a failure.
WAIT_S = 120.0
PROCESS_BUDGET_S = 180.0  # a whole plant run, held steps included
BAG_POLL_S = 0.5  # reading the bag that is being written is not free: not more often


def controller_args(*extra: str) -> List[str]:
    return ["--params-file", str(CONFIG / "controller.yaml"), "-p", f"ident_steps:={IDENT}",
            "-p", "method:=arx", *extra]


def plant_args(*extra: str) -> List[str]:
    # startup_delay: after the plant has matched its subscribers, for their side of discovery
    # (volatile topics: a subscriber that matches late misses step 0).
    return ["--params-file", str(CONFIG / "plant.yaml"), "-p", f"startup_timeout:={WAIT_S}",
            "-p", "startup_delay:=1.0", *extra]


def every(period_s: float, predicate: Callable[[], T]) -> Callable[[], Optional[T]]:
    """``predicate``, evaluated at most once per ``period_s`` (the last value in between)."""
    state = {"due": 0.0, "value": None}

    def check() -> Optional[T]:
        if time.monotonic() >= state["due"]:
            state["value"] = predicate()
            state["due"] = time.monotonic() + period_s
        return state["value"]
    return check


def steps_of(reader: BagReader, topic: str) -> List[int]:
    out = []
    for _, msg in reader.iter_decoded([topic]):
        out.append(wire.step_of_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec))
    return out


def status_steps(reader: BagReader) -> List[int]:
    return [m.step for _, m in reader.iter_decoded(["/status"])]


def bag_on_disk(bag: Path) -> Optional[BagReader]:
    """The bag that a recorder is writing, as far as it is on disk now (None: not readable yet).

    Its last chunk may be cut: that is a truncated file, read up to there.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagTruncatedWarning)
        try:
            return BagReader(bag)
        except (BagError, OSError):
            return None


def bag_identification_steps(bag: Path) -> int:
    """T of the identification phase the bag on disk holds now (0 if none yet).

    What a controller started with ``ident_bag`` would build its Hankel matrices from.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagTruncatedWarning)
        try:
            return identification_from_bag(bag).T
        except (BagError, OSError):
            return 0


def bag_holds_last_step(bag: Path, last: int) -> bool:
    """The bag on disk holds the plant's step ``last`` and the controller's status for it."""
    reader = bag_on_disk(bag)
    if reader is None or not {"/zone_temperature_true", "/status"} <= set(reader.topics):
        return False
    try:
        steps, ks = steps_of(reader, "/zone_temperature_true"), status_steps(reader)
    except BagError:
        return False
    return bool(steps) and steps[-1] == last and bool(ks) and ks[-1] == last


def test_controller_killed_and_restarted_then_plant_restarted_recorder_killed(
        tmp_path: Path) -> None:
    """One lockstep run through three faults.

    The controller is SIGKILLed in closed loop and started again from ``ident_bag`` (the bag being
    recorded); after the plant's last step the recorder is SIGKILLed (its bag is evaluated below)
    and a new plant starts at step 0.
    """
    from rclpy.executors import SingleThreadedExecutor

    domain = fresh_domain_id()  # this suite's own ids (DEEPC_ROS_TEST_DOMAINS), unused lately
    env = ros_env(domain)
    # Long enough after the restart that the listener and the recorder, which discover the new
    # controller while the loop runs at full speed, see its last steps.
    n_steps = IDENT + 500
    k_kill = IDENT + 25  # the controller is killed once its status for this step is seen
    # Plant 1 holds a step after this long without a command. Each step without a controller
    # costs it, and it bounds how late the restarted controller's first answer may come (a
    # later one would be taken for the next step): generous against retransmission delays.
    hold_s = 5.0
    bag = tmp_path / "bag"
    logs = {name: tmp_path / name for name in ("c1", "c2", "p1", "p2", "rec")}
    for d in logs.values():
        d.mkdir()
    live: List[dict] = []
    commands: List[float] = []
    with ros_context(domain) as context:
        # Only what it checks: on a busy machine a listener that also took every plant topic
        # fell behind the loop (the kill came hundreds of steps after k_kill).
        listener = Node("fault_test_listener", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        qos = common.loop_qos(1000)
        status_sub = listener.create_subscription(
            ControllerStatus, "/status", lambda m: live.append(wire.status_dict(m)), qos)
        command_sub = listener.create_subscription(
            HeatingCommand, "/heating_power", lambda m: commands.append(m.power_w), qos)
        # The plans of each step, the last received for it (a restarted plant repeats steps).
        plans: Dict[str, Dict[int, List[float]]] = {"/planned_output": {}, "/planned_input": {}}
        for topic, by in plans.items():
            listener.create_subscription(Plan, topic, lambda m, by=by: by.__setitem__(
                wire.step_of_stamp(m.header.stamp.sec, m.header.stamp.nanosec), list(m.values)),
                qos)

        def spin_until(predicate: Callable[[], object], timeout: float, what: str) -> None:
            """Wait for ``predicate`` while taking the listener's messages."""
            def step() -> object:
                executor.spin_once(timeout_sec=0.02)
                return predicate()
            wait_for(step, timeout, what, interval=0.0)

        def wait_exit(proc: NodeProcess, what: str) -> int:
            spin_until(lambda: proc.proc.poll() is not None, PROCESS_BUDGET_S, what)
            return proc.proc.returncode

        try:
            with start_recorder(bag, None, env, logs["rec"],
                                ["--params-file", str(CONFIG / "recorder.yaml")]) as recorder, \
                    NodeProcess("deepc_ros.nodes.controller_node", controller_args(), env,
                                logs["c1"], timeout=PROCESS_BUDGET_S) as ctrl1:
                # the loop runs at full speed: see the controller's status from its first step
                spin_until(lambda: ctrl1.proc.poll() is not None or (
                    status_sub.get_publisher_count() > 0
                    and command_sub.get_publisher_count() > 0), WAIT_S, "the controller")
                assert ctrl1.proc.poll() is None, ctrl1.stderr
                plant = NodeProcess(
                    "deepc_ros.nodes.plant_node",
                    plant_args("-p", f"n_steps:={n_steps}", "-p", f"command_timeout:={hold_s}",
                               "-p", "wait_for_nodes:=[recorder]"),
                    env, logs["p1"], timeout=PROCESS_BUDGET_S)
                with plant:  # killed on the way out whatever happens
                    spin_until(lambda: plant.proc.poll() is not None
                               or (live and live[-1]["k"] >= k_kill), WAIT_S, "closed loop")
                    assert live and live[-1]["k"] >= k_kill, plant.stderr
                    assert live[-1]["phase"] == "control"
                    ctrl1.proc.kill()  # SIGKILL: no summary, no goodbye
                    ctrl1.proc.wait(timeout=10)
                    # The new controller reads the bag being recorded: only once the recorder
                    # has flushed the whole identification phase can it rebuild the same model
                    # (on a busy machine the recorder lags the loop by seconds).
                    spin_until(every(BAG_POLL_S, lambda: bag_identification_steps(bag) == IDENT),
                               WAIT_S, f"the bag to hold the {IDENT} identification steps")
                    with NodeProcess("deepc_ros.nodes.controller_node",
                                     controller_args("-p", f"ident_bag:={bag}"), env, logs["c2"],
                                     timeout=PROCESS_BUDGET_S) as ctrl2:
                        assert wait_exit(plant, "plant 1 to finish") == 0, plant.stderr
                        plant_out, plant_err = plant.stdout_path.read_text(), plant.stderr
                        spin_until(lambda: live[-1]["k"] == n_steps - 1, WAIT_S,
                                   "the last status")
                        first_run = list(live)
                        # SIGKILL the recorder once its file holds the last step: what the kill
                        # must not take away is there (the recorder flushes every second, but
                        # may be seconds behind the loop).
                        spin_until(every(BAG_POLL_S, lambda: bag_holds_last_step(bag, n_steps - 1)),
                                   WAIT_S, f"the bag to hold step {n_steps - 1}")
                        assert recorder.proc.poll() is None, recorder.stderr
                        recorder.proc.kill()  # SIGKILL
                        recorder.proc.wait(timeout=10)
                        # The plant restarts: a new one, from step 0 (no recorder this time). No
                        # step may be held here: a long command_timeout costs nothing.
                        with NodeProcess("deepc_ros.nodes.plant_node",
                                         plant_args("-p", "n_steps:=30", "-p", "seed:=3",
                                                    "-p", "command_timeout:=30.0"),
                                         env, logs["p2"], timeout=PROCESS_BUDGET_S) as plant2:
                            assert wait_exit(plant2, "plant 2 to finish") == 0, plant2.stderr
                            plant2_out = plant2.stdout_path.read_text()
                        spin_until(lambda: live[-1]["k"] == 29, WAIT_S,
                                   "the restarted plant's end")
                        assert ctrl2.stop(signal.SIGINT, timeout=WAIT_S) == 0, ctrl2.stderr
                        ctrl2_out = ctrl2.stdout_path.read_text()
                        ctrl2_err = ctrl2.stderr
                    ctrl1_err = ctrl1.stderr
        finally:
            executor.shutdown()
            listener.destroy_node()

    # -- the controller restart: the plant held and counted, the gap is in the bag ---------------
    match = re.search(rf"finished {n_steps} of {n_steps} steps \(lockstep\), held (\d+), "
                      r"stale commands (\d+)", plant_out)
    assert match, plant_out
    held, stale = int(match.group(1)), int(match.group(2))
    held_steps = [int(k) for k in re.findall(
        rf"no heating_power for step (\d+) within {hold_s:g} s: holding", plant_err)]
    # (a restarted controller answering later than hold_s would have its answer taken for the
    # next step: the held step would have a status, caught below, or a command be stale)
    assert held >= 1 and stale == 0 and len(held_steps) == held, (plant_out, plant_err)
    assert held_steps == list(range(held_steps[0], held_steps[0] + held))  # one gap...
    killed_after = held_steps[0] - 1  # the last step the killed controller answered
    first_answer = held_steps[-1] + 1  # the new controller's first step
    assert killed_after >= k_kill
    # (the listener, however late it saw k_kill, saw it before the plant's last step)
    assert first_answer + TINI < n_steps - 1, "the restarted controller never got to control"
    ks = [s["k"] for s in first_run]
    assert not set(held_steps) & set(ks)  # no status for a held step
    # every status of the killed controller (its last may die in flight with it)
    assert ks[:killed_after] == list(range(killed_after))
    restarted = [s for s in first_run if s["k"] >= first_answer]  # (the listener may miss the
    assert restarted and restarted[-1]["k"] == n_steps - 1  # first ones: it discovers late)
    assert [s["k"] for s in restarted] == list(range(restarted[0]["k"], n_steps))
    for s in restarted:
        assert s["phase"] == ("warmup" if s["k"] < first_answer + TINI else "control"), s["k"]
    assert restarted[-1]["fallbacks"] == 0 and restarted[-1]["bad_messages"] == 0
    assert restarted[-1]["failed_steps"] == 0
    # rebuilt from ident_bag: the same Hankel matrices as the identification it replaced
    digests = [re.findall(r"Hankel sha256 ([0-9a-f]{64})", err) for err in (ctrl1_err, ctrl2_err)]
    assert len(digests[0]) == 1 and digests[0] == digests[1], digests
    assert f"identification data: {IDENT} samples from bag" in ctrl2_err
    # the new controller answered every step from first_answer on, then the 30 of plant 2
    steps_run = re.search(r"controller: (\d+) steps \(last k=29, phase control", ctrl2_out)
    assert steps_run, ctrl2_out
    assert int(steps_run.group(1)) == (n_steps - first_answer) + 30, (first_answer, ctrl2_out)

    # -- the plant restart: seen on /clock, history restarted, no NaN -----------------------------
    assert "finished 30 of 30 steps (lockstep), held 0" in plant2_out
    second = live[len(first_run):]
    assert [s["k"] for s in second] == list(range(30))
    assert second[0]["restarted"] and second[-1]["time_jumps"] == 1
    assert [s["phase"] for s in second[:TINI]] == ["warmup"] * TINI
    assert {s["phase"] for s in second[TINI:]} == {"control"}
    for s in second[TINI:]:  # no NaN in the plans of the restarted history
        for by in plans.values():
            assert len(by[s["k"]]) == 48 and all(map(math.isfinite, by[s["k"]])), s["k"]
    assert "time jumps 1" in ctrl2_out and "jumped back from step" in ctrl2_err
    assert commands and all(math.isfinite(u) and 0.0 <= u <= 600.0 for u in commands)

    # -- the recorder SIGKILL: readable up to its last flush; `deepc-ros kpi` works, warns --------
    with pytest.warns(BagTruncatedWarning, match="file ends early"):
        reader = BagReader(bag)
    assert reader.truncated
    assert steps_of(reader, "/zone_temperature_true") == list(range(n_steps))
    recorded_status = [wire.status_dict(m) for _, m in reader.iter_decoded(["/status"])]
    recorded = [s["k"] for s in recorded_status]
    # (the last status before the SIGKILL may die in flight with its publisher)
    assert recorded[:killed_after] == list(range(killed_after))
    assert not set(held_steps) & set(recorded) and recorded[-1] == n_steps - 1  # the gap
    # the restarted controller as recorded (the recorder, too, may miss its first statuses)
    in_bag = [s for s in recorded_status if s["k"] >= first_answer]
    assert [s["k"] for s in in_bag] == list(range(in_bag[0]["k"], n_steps))
    for s in in_bag:
        assert s["phase"] == ("warmup" if s["k"] < first_answer + TINI else "control"), s["k"]
    recorded_commands = [m for _, m in reader.iter_decoded(["/heating_power"])]
    bag_commands = [m.power_w for m in recorded_commands]
    command_steps = [int(m.step) for m in recorded_commands]
    assert len(set(command_steps)) == len(command_steps)  # one command per step
    # None for the held steps, but for the first: the SIGKILL may cut the killed controller's
    # last command off between its delivery to the recorder and to the plant (the command is
    # published first, its status after it, so that step has no status).
    assert set(command_steps) & set(held_steps) <= {held_steps[0]}, (command_steps, held_steps)
    assert all(math.isfinite(u) and 0.0 <= u <= 600.0 for u in bag_commands)
    proc = subprocess.run([sys.executable, "-m", "deepc_ros.cli", "kpi", str(bag)],
                          capture_output=True, text=True, timeout=WAIT_S, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "warning" in proc.stderr and "RMSE" in proc.stdout, proc.stderr


# --------------------------------------------------------------------------------------------
# Row 11: output folder not writable at start; disk full while recording
# --------------------------------------------------------------------------------------------

def _tmpfs_unavailable(path: Path, options: str) -> Optional[str]:
    """Mount a tmpfs at ``path``; None when mounted, else why not (the reason of a skip)."""
    if os.geteuid() != 0:
        return "mounting a tmpfs needs root"
    path.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return f"mount -t tmpfs -o {options} failed: {proc.stderr.strip()}"
    return None


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_recorder_refuses_an_output_folder_it_cannot_write(tmp_path: Path) -> None:
    env = ros_env(fresh_domain_id())  # (the recorder stops before it meets anybody)
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    cases = [(blocker / "bag", "Not a directory")]
    if os.geteuid() != 0:  # (root writes into a mode-555 folder: see the read-only test)
        readonly = tmp_path / "ro"
        readonly.mkdir()
        readonly.chmod(0o555)
        cases.append((readonly / "bag", "Permission denied"))
    for out, reason in cases:
        _assert_recorder_refuses(out, reason, env)


def _assert_recorder_refuses(out: Path, reason: str, env: Dict[str, str]) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "deepc_ros.nodes.recorder_node", "--ros-args",
         "-p", f"out:={out}", "-p", "collision_check:=0.0"], env=env, capture_output=True,
        text=True, timeout=WAIT_S)
    assert proc.returncode == 2, proc.stderr
    assert f"recorder: {out}: cannot create the bag folder: {reason}" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_recorder_refuses_a_read_only_output_folder(tmp_path: Path) -> None:
    readonly = tmp_path / "ro"
    why_not = _tmpfs_unavailable(readonly, "ro,size=1m")
    if why_not:
        pytest.skip(f"read-only tmpfs: {why_not}")
    try:
        _assert_recorder_refuses(readonly / "bag", "Read-only file system",
                                 ros_env(fresh_domain_id()))
    finally:
        _umount(readonly)


@pytest.mark.parametrize("limit", ["tmpfs", "file_size"])
def test_recorder_disk_full_reports_exits_nonzero_and_leaves_a_readable_bag(
        tmp_path: Path, limit: str) -> None:
    """A full 1 MiB tmpfs (a real ENOSPC), and a 1 MiB file-size limit (EFBIG).

    The file-size limit is on the recorder process (the same write path). The tmpfs needs root
    and mount: where it cannot be mounted the case is skipped with the reason (a CI run fails on
    it, tests/conftest.py), never silently replaced by the file-size limit.
    """
    domain = fresh_domain_id()  # this suite's own ids (DEEPC_ROS_TEST_DOMAINS), unused lately
    env = ros_env(domain)
    disk = tmp_path / "disk"
    mounted = limit == "tmpfs"
    preexec: Optional[Callable[[], None]] = None
    if mounted:
        why_not = _tmpfs_unavailable(disk, "size=1m")
        if why_not:
            pytest.skip(f"tmpfs for a full disk: {why_not}")
    else:
        disk.mkdir()

        def file_size_limit() -> None:  # the file-size limit instead of a small disk
            resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))
        preexec = file_size_limit
    out = disk / "bag"
    topic = "/deepc_test/big"
    payload = "x" * 1000  # ~1 kB a message: about a thousand fill the disk, over several flushes
    # Flow control on what the recorder has flushed (what metadata.yaml counts): at most
    # in_flight_max (about 330 kB) beyond it, so the 1 MiB fill up over several flushes whatever
    # the machine's speed (the bag keeps what was complete at its last flush: one that filled
    # before its first flush would keep nothing), and the publisher's and the recorder's
    # histories (1000 messages) never overflow.
    in_flight_max = 300
    try:
        with ros_context(domain) as context:
            node = Node("disk_full_publisher", context=context)
            try:
                # Transient local: a recorder whose reader matches after the first messages
                # went out still gets them (its history holds every unflushed one), so the flow
                # control below never waits for a message that never reaches it.
                pub = node.create_publisher(String, topic, QoSProfile(
                    depth=1000, reliability=QoSReliabilityPolicy.RELIABLE,
                    durability=QoSDurabilityPolicy.TRANSIENT_LOCAL))
                log_out = open(tmp_path / "rec.out", "wb")
                log_err = open(tmp_path / "rec.err", "wb")
                rec = subprocess.Popen(
                    [sys.executable, "-m", "deepc_ros.nodes.recorder_node", "--ros-args",
                     "-p", f"out:={out}", "-p", f"topics:=[{topic}]", "-p", "chunk_size:=16384",
                     "-p", "collision_check:=0.0"],
                    env=env, stdout=log_out, stderr=log_err, preexec_fn=preexec)

                def flushed() -> int:
                    return (metadata_counts(out) or {}).get(topic, 0)
                try:
                    wait_for(lambda: rec.poll() is not None or pub.get_subscription_count() > 0,
                             WAIT_S, "the recorder to subscribe")
                    sent = 0
                    deadline = time.monotonic() + PROCESS_BUDGET_S
                    while rec.poll() is None:
                        assert time.monotonic() < deadline, "the recorder never hit the limit"
                        # the recorder flushes (or it stops) before more go out
                        wait_for(lambda: sent - flushed() < in_flight_max or rec.poll() is not None,
                                 WAIT_S, "the recorder to flush", interval=0.01)
                        if rec.poll() is None:
                            pub.publish(String(data=f"{sent:06d}{payload}"))
                            sent += 1
                    code = rec.wait(timeout=WAIT_S)
                finally:
                    if rec.poll() is None:
                        rec.kill()
                        rec.wait()
                    log_out.close()
                    log_err.close()
            finally:
                node.destroy_node()
        err = (tmp_path / "rec.err").read_text()
        assert code == 1, err
        match = re.search(r"recorder: error: write error on \S+: (.+); recording stopped\. "
                          r"The bag keeps the (\d+) messages", err)
        assert match, err
        assert ("No space left on device" if mounted else "File too large") in match.group(1)
        kept = int(match.group(2))
        assert 0 < kept < sent
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BagTruncatedWarning)
            reader = BagReader(out)
        values = [reader.decode(m).data[:6] for m in reader.messages()]
        assert values == [f"{i:06d}" for i in range(kept)]  # in order, nothing corrupted
        import yaml
        info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert 0 < info["message_count"] <= kept
        assert f"recorder: {topic}: received" in err and f"written {kept}" in err
    finally:
        if mounted:
            _umount(disk)
