# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Scaling: N zones in lockstep with the recorder, separate processes vs one composed one.

For N zones (namespaces /zone_01.., deepc_ros/ros/zones.py), three layouts:

``separate``
    N ``plant_node`` + N ``controller_node`` processes (``run_demo.sh --zones N``);
``composed``
    one ``zones_node --zones N`` process (all plants and controllers, one SingleThreadedExecutor;
    ``run_demo.sh --zones N --composed``);
``per-core``
    one ``zones_node`` process per CPU (at most N), each hosting a contiguous block of the
    zones (``--first-zone``): the zones spread over processes as the machine's cores allow;

each with one ``recorder_node`` process recording everything. Every rclpy process runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a fresh ROS_DOMAIN_ID per run (tools.process.ros_env).

Start-up: the controllers and plants (or the composed process) first, until every one is idle
(its CPU use has gone quiet: the plants wait for their counterparts); then the recorder, until it
has subscribed to every loop topic of every zone; then a start gate (:func:`gate_main`, a
benchmark-only node that the plants wait for with ``wait_for_nodes:=[recorder,bench_gate]``,
never sent a message): all plants start within a fraction of a second of each other, none runs
alone while the others are still importing rclpy. The plants run with ``startup_timeout`` 300 s
and ``command_timeout`` 60 s, so that nothing is held because of a slow start.

What is measured, per run (figures from outside the processes where possible):

* the loop window: from the earliest ``/zone_NN/clock`` message of step 0 to the latest
  ``/zone_NN/heating_power`` message, by their DDS source timestamps (the publishers' own
  clocks, stored as the MCAP publish_time by the recorder); aggregate steps/s = the plants'
  steps in all / that window. Also the plants' own ``S s loop`` (the longest), the spread of the
  start times, and the rate while all N zones run at once (steps of that overlap / its length);
* per-step latency (plant publish of step k to command k received, inside the plant's
  process) from each plant's summary line: median of the per-zone medians, max of the per-zone
  p95 (the product prints no raw latencies);
* peak RSS (VmHWM, polled) of every process; per zone = the layout's sum / N, with and without
  the recorder;
* messages: expected = 10 per step and zone, the recorder's received/written (its exit
  summary), the bag's count (metadata.yaml); lost = expected - min(written, in bag);
* held (and stale) steps from the plants' summaries; the topics the recorder got short;
  processes that did not exit 0 (and, for one still alive 20 s after its ``ack_timeout`` after
  SIGINT, its py-spy stack); the longest a (separate) plant waited at the end for the
  recorder's acknowledgements (``... s until acknowledged``);
* CPU: utime + stime of every process and of its main thread (/proc/<pid>/stat and
  /proc/<pid>/task/<pid>/stat, sampled every 50 ms, interpolated at the window's ends), as CPU
  seconds per second of the window (1.0 = one core busy), and the whole machine's busy CPUs
  (/proc/stat) over the same window (the machine is shared: anything above our processes is
  someone else's).

``BENCH_SCALING_RECORDER_NICE=-15`` (an experiment, not used by the figures of record) sets the
recorder's autogroup nice value (/proc/<pid>/autogroup): every node runs in a session of its own,
so Linux' autogroup scheduling shares the CPU between sessions, not by nice value.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from bisect import bisect_left
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np
import yaml

from deepc_ros.ros import wire
from tools.process import (CLK_TCK, ROOT, Process, executable, fresh_domain_id, proc_cpu_s,
                           ros_env)

from .common import over_runs
from .procs import LOOP_TOPICS, _REC_RE

_SUBSCRIBED = re.compile(r"subscribed to (\S+) \[")
_TOPIC_RE = re.compile(r"^recorder: (/\S+): received (\d+), written (\d+)", re.M)

# (zones_node does not offer rclpy's EventsExecutor: bench/README.md, "Scaling")
LAYOUTS = ("separate", "composed", "per-core")
LAYOUT_LABEL = {"separate": "separate processes", "composed": "composed (single executor)",
                "per-core": "composed, one process per CPU",
                "events": "composed (EventsExecutor)"}
SAMPLE_S = 0.05
START_DELAY_S = 2.0
ACK_TIMEOUT_S = 60.0  # the nodes' default ack_timeout (wait at the end for the recorder's acks)
ARM_S = 1.0  # the gate's pause between its first subscriptions and the burst (+ 0.25 s per zone)
RECORDER_WAIT_S = 120.0
_PLANT_LINE = re.compile(
    r"^(?P<zone>zone_\d+)/plant: (?P<state>finished|stopped after) (?P<done>\d+) of (?P<total>\d+) "
    r"steps \((?P<timing>\w+)\), held (?P<held>\d+), stale commands (?P<stale>\d+), invalid "
    r"commands (?P<invalid>\d+)(?: \(by reason: [^)]*\))?(?:, other publishers \d+)?, latency ms "
    r"median (?P<med>[\d.naif]+) p95 (?P<p95>[\d.naif]+) "
    r"max (?P<max>[\d.naif]+), (?P<loop>[\d.]+) s loop(?:, (?P<ack>[\d.]+) s until acknowledged)?",
    re.M)
_ZONES_LINE = re.compile(r"^zones_node: (\d+) plants, (\d+) steps in ([\d.]+) s", re.M)


# --------------------------------------------------------------------------------------------
# Processes and their CPU over time
# --------------------------------------------------------------------------------------------

def _cpu_pair(pid: int) -> Tuple[float, float]:
    """(process, main thread) utime + stime, s."""
    return proc_cpu_s(pid), proc_cpu_s(pid, pid)


def _machine_busy() -> Tuple[float, float]:
    """(busy, total) CPU seconds of the whole machine since boot, from /proc/stat."""
    with open("/proc/stat") as f:
        parts = f.readline().split()[1:]
    v = [int(x) for x in parts[:8]]
    idle = v[3] + v[4]  # idle + iowait
    return (sum(v) - idle) / CLK_TCK, sum(v) / CLK_TCK


class Proc(Process):
    """One started process of a run (own session, logs in a folder), its role and its CPU.

    Its CPU over time is sampled by :class:`Sampler`.
    """

    def __init__(self, name: str, role: str, argv: List[str], env: Dict[str, str],
                 logs: Path) -> None:
        super().__init__(argv, env=env, name=name, log_dir=logs, cwd=ROOT)
        self.role = role
        self.samples: List[Tuple[float, float, float]] = []  # (time.time(), cpu, main-thread cpu)
        # Start-up is over below this CPU use (cores). An idle node still works a little: the
        # plant waiting for its gate polls the ROS graph (~0.05 cores measured), every node runs
        # its 1 Hz diagnostics; start-up itself (imports, QP builds) takes a whole core.
        self.idle_cpus = 0.15

    def sample(self, now: float, hwm: bool) -> None:
        if self.returncode is not None:
            return
        try:
            cpu, main = _cpu_pair(self.pid)
            self.samples.append((now, cpu, main))
            if hwm:
                self.sample_memory()
        except (OSError, ValueError, IndexError):
            pass

    def signal(self, sig: int) -> bool:
        self.sample(time.time(), True)  # the last figures before it winds down
        return super().signal(sig)

    def cpu_at(self, t: float, main: bool = False) -> float:
        """Cumulative CPU s at wall time t, linearly interpolated between samples."""
        col = 2 if main else 1
        s = self.samples
        if not s:
            return float("nan")
        times = [x[0] for x in s]
        i = bisect_left(times, t)
        if i <= 0:
            return s[0][col]
        if i >= len(s):
            if main:
                return s[-1][col]
            # after the last sample: the process has exited (its final CPU from rusage)
            return self.cpu_s_total if self.returncode is not None \
                and self.cpu_s_total == self.cpu_s_total else s[-1][col]
        (t0, *a), (t1, *b) = s[i - 1], s[i]
        f = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
        return a[col - 1] + f * (b[col - 1] - a[col - 1])


class Sampler(threading.Thread):
    """Samples every process's CPU every SAMPLE_S (VmHWM every 5th time) and the machine's."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.procs: List[Proc] = []
        self.machine: List[Tuple[float, float, float]] = []
        self.own: List[Tuple[float, float]] = []  # this (the observing) process's CPU
        self._lock = threading.Lock()
        self._halt = threading.Event()

    def add(self, p: Proc) -> Proc:
        with self._lock:
            self.procs.append(p)
        return p

    def run(self) -> None:
        i = 0
        while not self._halt.is_set():
            now = time.time()
            with self._lock:
                procs = list(self.procs)
            for p in procs:
                if p.alive():
                    p.sample(now, hwm=(i % 5 == 0))
            try:
                self.machine.append((now, *_machine_busy()))
                self.own.append((now, _cpu_pair(os.getpid())[0]))
            except (OSError, ValueError):
                pass
            i += 1
            self._halt.wait(SAMPLE_S)

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=2.0)

    def own_cpus(self, t0: float, t1: float) -> float:
        """The CPUs used by the benchmark process itself (sampling, polling) over [t0, t1]."""
        times = [x[0] for x in self.own]
        if len(times) < 2 or t1 <= t0:
            return float("nan")
        vals = [x[1] for x in self.own]
        return (float(np.interp(t1, times, vals)) - float(np.interp(t0, times, vals))) / (t1 - t0)

    def machine_cpus(self, t0: float, t1: float) -> float:
        """Busy CPUs of the whole machine (all processes) on average over [t0, t1]."""
        def at(t: float) -> Tuple[float, float]:
            s = self.machine
            times = [x[0] for x in s]
            i = min(max(bisect_left(times, t), 1), len(s) - 1)
            (ta, ba, ca), (tb, bb, cb) = s[i - 1], s[i]
            f = (t - ta) / (tb - ta) if tb > ta else 1.0
            return ba + f * (bb - ba), ca + f * (cb - ca)
        if len(self.machine) < 2 or t1 <= t0:
            return float("nan")
        (b0, c0), (b1, c1) = at(t0), at(t1)
        ncpu = os.cpu_count() or 1
        return (b1 - b0) / (c1 - c0) * ncpu if c1 > c0 else float("nan")


def _tail(text: str, n: int = 1500) -> str:
    """The end of a log without the gate's incompatible-QoS warnings."""
    keep = [ln for ln in text.splitlines() if "incompatible QoS" not in ln]
    return "\n".join(keep)[-n:]


def _py_spy(pid: int, path: Path) -> str:
    """The Python stack of a live process (py-spy dump, from requirements-bench.txt), condensed."""
    exe = executable("py-spy")
    try:
        out = subprocess.run([exe, "dump", "--pid", str(pid)], capture_output=True, text=True,
                             timeout=20).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        return f"py-spy failed: {exc}"
    path.write_text(out)
    frames = [ln.strip() for ln in out.splitlines() if ln.startswith("    ")]
    return " <- ".join(frames[:4]) or out[-300:]


def _settle_all(procs: Sequence[Proc], timeout: float, quiet_s: float = 0.5) -> float:
    """Wait until every process uses less than its ``idle_cpus`` over ``quiet_s`` (start-up over).

    Returns the seconds waited; raises if a process died.
    """
    t0 = time.monotonic()
    deadline = t0 + timeout

    def cpus() -> List[float]:
        out = []
        for p in procs:
            if not p.alive():
                raise RuntimeError(f"{p.name} exited during start-up (code "
                                   f"{p.reap(1)}): {_tail(p.stderr)}")
            out.append(_cpu_pair(p.pid)[0])
        return out

    last = cpus()
    while time.monotonic() < deadline:
        time.sleep(quiet_s)
        now = cpus()
        if all(b - a < p.idle_cpus * quiet_s for a, b, p in zip(last, now, procs)):
            return time.monotonic() - t0
        last = now
    raise RuntimeError(f"start-up did not settle within {timeout:g} s")


# --------------------------------------------------------------------------------------------
# One run
# --------------------------------------------------------------------------------------------

def _bag_window(bag: Path, zones: Sequence[str]) -> Dict[str, Any]:
    """Loop window from the source timestamps of each zone's clock and heating_power messages."""
    from deepc_ros.bags.bagfile import BagReader

    topics = [wire.zone_topic(t, z) for t in (wire.CLOCK, wire.HEATING_POWER) for z in zones]
    first: Dict[str, int] = {}
    last: Dict[str, int] = {}
    clocks: List[int] = []
    lag: List[int] = []
    for m in BagReader(bag, warn=False).messages(topics):
        zone = m.topic.split("/")[1]
        lag.append(m.log_time_ns - m.publish_time_ns)
        if wire.base_name(m.topic) == wire.base_name(wire.CLOCK):
            clocks.append(m.publish_time_ns)
            first[zone] = min(first.get(zone, m.publish_time_ns), m.publish_time_ns)
        else:
            last[zone] = max(last.get(zone, m.publish_time_ns), m.publish_time_ns)
    # A zone whose clock (or commands) never reached the recorder (see "lost") is left out of
    # the window; the window is still that of the other zones (counted in zones_not_in_window).
    missing = sorted(set(zones) - (set(first) & set(last)))
    if len(missing) == len(zones):
        raise RuntimeError("the bag has no clock and heating_power messages of any zone")
    first = {z: v for z, v in first.items() if z not in missing}
    last = {z: v for z, v in last.items() if z not in missing}
    t0, t1 = min(first.values()), max(last.values())
    all_start, all_end = max(first.values()), min(last.values())
    c = np.asarray(clocks)
    overlap_s = (all_end - all_start) / 1e9
    overlap_steps = int(((c >= all_start) & (c <= all_end)).sum())
    lag_ms = np.asarray(lag, dtype=float) / 1e6
    return {"t0": t0 / 1e9, "t1": t1 / 1e9, "window_s": (t1 - t0) / 1e9,
            "start_spread_s": (all_start - t0) / 1e9, "end_spread_s": (t1 - all_end) / 1e9,
            "overlap_s": overlap_s,
            # 0 when the zones never all ran at once
            "overlap_steps_per_s": overlap_steps / overlap_s if overlap_s > 0.05 else 0.0,
            "recorder_lag_ms_p95": float(np.percentile(lag_ms, 95)),
            "recorder_lag_ms_max": float(lag_ms.max()), "zones_not_in_window": len(missing)}


def zone_blocks(n: int, layout: str) -> List[Tuple[int, int]]:
    """(first zone, count) of each zones_node process of a composed layout.

    ``composed``: one process; ``per-core``: one per CPU (at most N), the zones split into
    contiguous blocks whose sizes differ by at most one.
    """
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    k = 1 if layout == "composed" else max(1, min(n, cpus or 1))
    sizes = [n // k + (1 if i < n % k else 0) for i in range(k)]
    firsts = [1 + sum(sizes[:i]) for i in range(k)]
    return list(zip(firsts, sizes))


def scaling_once(n: int, layout: str, ident: int, closed_steps: int, tmp: Path,
                 log=print) -> Dict[str, Any]:
    """N zones in one layout, recorder on; the figures of one run (see the module docstring)."""
    from deepc_ros.ros.zones import write_zones_params, zone_name, zone_specs

    n_steps = ident + closed_steps
    env = ros_env(fresh_domain_id())
    cfg = ROOT / "config"
    bag = tmp / "bag"
    zones_yaml = write_zones_params(tmp / "zones.yaml", zone_specs(n))
    names = [zone_name(i) for i in range(1, n + 1)]
    # startup_delay 2 s: every plant sees the gate open (while the machine is idle) before the
    # first one starts and loads it.
    plant_sets = [f"n_steps:={n_steps}", f"wait_for_nodes:=[recorder,{GATE_NODE}]",
                  "startup_timeout:=300.0", f"startup_delay:={START_DELAY_S}",
                  "command_timeout:=60.0"]
    ctrl_sets = [f"ident_steps:={ident}"]
    wanted = {wire.zone_topic(t, z) for z in names for t in wire.LOOP_TOPICS}
    sampler = Sampler()
    sampler.start()
    procs: List[Proc] = []
    t_start = time.perf_counter()
    try:
        if layout == "separate":
            for i, z in enumerate(names, 1):
                ns = ["-r", f"__ns:=/{z}", "-r", f"/clock:=/{z}/clock"]
                procs.append(sampler.add(Proc(f"controller_{i}", "controller", [
                    executable("controller_node"), "--ros-args", "--params-file",
                    str(cfg / "controller.yaml"),
                    "--params-file", str(zones_yaml), *ns,
                    *[a for s in ctrl_sets for a in ("-p", s)]], env, tmp)))
            for i, z in enumerate(names, 1):
                ns = ["-r", f"__ns:=/{z}", "-r", f"/clock:=/{z}/clock"]
                procs.append(sampler.add(Proc(f"plant_{i}", "plant", [
                    executable("plant_node"), "--ros-args", "--params-file",
                    str(cfg / "plant.yaml"),
                    "--params-file", str(zones_yaml), *ns,
                    *[a for s in plant_sets for a in ("-p", s)]], env, tmp)))
        else:
            for i, (first, count) in enumerate(zone_blocks(n, layout)):
                argv = [executable("zones_node"), "--zones", str(count), "--first-zone",
                        str(first), "--plant-params", str(cfg / "plant.yaml"),
                        "--controller-params", str(cfg / "controller.yaml"), "--zones-params",
                        str(zones_yaml)]
                for s in plant_sets:
                    argv += ["--plant-set", s]
                for s in ctrl_sets:
                    argv += ["--controller-set", s]
                zp = sampler.add(Proc(f"zones_{i + 1}", "zones_node", argv, env, tmp))
                # Waiting, one executor over 2N nodes polls the graph: ~1 % of a core per node.
                zp.idle_cpus = 0.15 * max(1.0, count / 2)
                procs.append(zp)
            deadline = time.monotonic() + 300.0
            for zp in [p for p in procs if p.role == "zones_node"]:
                while "executor" not in zp.stdout and time.monotonic() < deadline and zp.alive():
                    time.sleep(0.2)
        # Start-up: every node up and idle; then the recorder, until it has subscribed to every
        # loop topic (started last: see the module docstring); then the gate.
        _settle_all(procs, timeout=300.0)
        # (the bench's own domain: the recorder's name check, up to 5 s alone, is off)
        recorder = sampler.add(Proc("recorder", "recorder", [
            executable("recorder_node"), "--ros-args", "--params-file", str(cfg / "recorder.yaml"),
            "-p", f"out:={bag}", "-p", "collision_check:=0.0"], env, tmp))
        procs.append(recorder)
        if os.environ.get("BENCH_SCALING_RECORDER_NICE"):  # an experiment: favour the recorder
            with open(f"/proc/{recorder.pid}/autogroup", "w") as f:  # its session's CPU weight
                f.write(os.environ["BENCH_SCALING_RECORDER_NICE"])
        deadline = time.monotonic() + RECORDER_WAIT_S
        while not wanted <= set(_SUBSCRIBED.findall(recorder.stderr)):
            dead = [p for p in procs if not p.alive()]
            if dead or time.monotonic() > deadline:
                raise RuntimeError("start-up failed: " + "; ".join(
                    f"{p.name} exited {p.reap(1)}: {_tail(p.stderr)}" for p in dead)
                    if dead else "the recorder did not subscribe to every topic within "
                                 f"{RECORDER_WAIT_S:g} s "
                    f"(DDS discovery): missing "
                    f"{sorted(wanted - set(_SUBSCRIBED.findall(recorder.stderr)))}")
            time.sleep(0.2)
        settle_s = _settle_all(procs, timeout=300.0)
        startup_s = time.perf_counter() - t_start
        # The start gate (gate_main): all plants start together.
        gate = Proc("gate", "gate", [sys.executable, "-m", "bench.scaling", "gate", str(n)], env,
                    tmp)
        procs.append(gate)
        ends = [p for p in procs if p.role in ("plant", "zones_node")]
        loop_deadline = time.monotonic() + 300.0 + 60.0 + n_steps * n * 0.05
        for p in ends:
            code = p.reap(max(1.0, loop_deadline - time.monotonic()))
            if code != 0:
                raise RuntimeError(f"{p.name} exited {code}: {_tail(p.stderr)}")
        # Then every controller at once (SIGINT; each waits for its last acknowledgements),
        # the recorder (drains, closes the bag), the gate.
        ctrls = [p for p in procs if p.role == "controller"]
        for p in ctrls:
            p.signal(signal.SIGINT)
        hangs = []
        # each may wait up to its ack_timeout (60 s) for the recorder's acknowledgements
        deadline = time.monotonic() + ACK_TIMEOUT_S + 20.0
        for p in ctrls:
            while p.alive() and time.monotonic() < deadline:
                time.sleep(0.05)
            if p.alive():  # still there 20 s after its ack_timeout: where does it hang?
                hangs.append(f"{p.name}: {_py_spy(p.pid, tmp / (p.name + '.py-spy.txt'))}")
        for p in ctrls:
            p.reap(60)
        recorder.stop(signal.SIGINT, 60)
        gate.stop(signal.SIGINT, 10)
        if recorder.returncode != 0:
            raise RuntimeError(f"recorder exited {recorder.returncode}: {_tail(recorder.stderr)}")
        bad_exits = {p.name: p.returncode for p in procs if p.returncode != 0}
        if bad_exits:
            log(f"  scaling {layout} N={n}: processes that did not exit 0: {bad_exits}")
    finally:
        sampler.stop()
        for p in procs:
            p.kill()
    total_s = time.perf_counter() - t_start

    # -- the plants' summaries -------------------------------------------------------------
    text = "".join(p.stdout for p in procs if p.role in ("plant", "zones_node"))
    lines = {m.group("zone"): m for m in _PLANT_LINE.finditer(text)}
    if sorted(lines) != names:
        raise RuntimeError(f"plant summaries for {sorted(lines)}, expected {names}: {text[-1500:]}")
    done = [int(lines[z].group("done")) for z in names]
    if any(d != n_steps or lines[z].group("state") != "finished" for d, z in zip(done, names)):
        raise RuntimeError(f"not every plant finished {n_steps} steps: {done}")
    med = [float(lines[z].group("med")) for z in names]
    p95 = [float(lines[z].group("p95")) for z in names]
    mx = [float(lines[z].group("max")) for z in names]
    loop = [float(lines[z].group("loop")) for z in names]
    ack = [float(lines[z].group("ack") or 0.0) for z in names]  # separate plants only
    steps = int(sum(done))

    # -- messages ---------------------------------------------------------------------------
    rec = _REC_RE.search(recorder.stderr)
    received, written = (int(rec.group(1)), int(rec.group(2))) if rec else (-1, -1)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    in_bag = int(meta["message_count"])
    per_topic = {t: int(w) for t, _, w in _TOPIC_RE.findall(recorder.stderr)}
    short = sorted(t for t in wanted if per_topic.get(t, 0) < n_steps)
    expected = steps * LOOP_TOPICS

    # -- window and CPU -----------------------------------------------------------------------
    win = _bag_window(bag, names)
    t0, t1, window = win.pop("t0"), win.pop("t1"), win["window_s"]

    def cpu_s(p: Proc, main: bool = False) -> float:
        return p.cpu_at(t1, main) - p.cpu_at(t0, main)

    by_role: Dict[str, float] = {}
    for p in procs:
        if p.role != "gate":  # the benchmark's start barrier: idle, never matched
            by_role[p.role] = by_role.get(p.role, 0.0) + cpu_s(p)
    ours = sum(by_role.values())
    cpu = {f"{role}_cpus": v / window for role, v in by_role.items()}
    cpu["total_cpus"] = ours / window
    cpu["machine_cpus"] = sampler.machine_cpus(t0, t1)
    cpu["bench_cpus"] = sampler.own_cpus(t0, t1)
    cpu["other_cpus"] = cpu["machine_cpus"] - cpu["total_cpus"] - cpu["bench_cpus"]
    cpu["recorder_share"] = by_role["recorder"] / ours if ours > 0 else float("nan")
    cpu["recorder_main_thread_cpus"] = cpu_s(recorder, True) / window
    cpu["cpu_ms_per_step"] = 1e3 * ours / steps
    if layout == "separate":
        cpu["plant_cpus_each"] = by_role["plant"] / window / n
        cpu["controller_cpus_each"] = by_role["controller"] / window / n
    else:  # (per-core: summed over the processes)
        zps = [p for p in procs if p.role == "zones_node"]
        cpu["zones_node_main_thread_cpus"] = sum(cpu_s(zp, True) for zp in zps) / window
        cpu["zones_node_processes"] = len(zps)

    hwm = {p.name: p.peak_rss_mb for p in procs if p.role != "gate"}
    rss_all = sum(hwm.values())
    rss_rec = hwm["recorder"]
    zl = _ZONES_LINE.search(text) if layout == "composed" else None
    out = {
        "zones": n, "steps": steps, "steps_per_zone": n_steps,
        "steps_per_s": steps / window, "steps_per_s_per_zone": steps / window / n,
        "steps_per_s_max_loop": steps / max(loop), "loop_s_max": max(loop),
        "ack_wait_s_max": max(ack),  # the longest a plant waited at the end for acknowledgements
        **win,
        "latency_ms_median_of_medians": float(np.median(med)),
        "latency_ms_max_p95": float(max(p95)), "latency_ms_median_p95": float(np.median(p95)),
        "latency_ms_max": float(max(mx)),
        "peak_rss_mb_per_zone": rss_all / n,
        "peak_rss_mb_per_zone_no_recorder": (rss_all - rss_rec) / n,
        "peak_rss_mb_total": rss_all, "peak_rss_mb_recorder": rss_rec,
        "messages_expected": expected, "recorder_received": received, "recorder_written": written,
        "bag_message_count": in_bag, "messages_lost": expected - min(written, in_bag),
        "topics_short": len(short),
        "held": int(sum(int(lines[z].group("held")) for z in names)),
        "stale": int(sum(int(lines[z].group("stale")) for z in names)),
        "cpu": cpu,
        "startup_s": startup_s, "settle_s": settle_s, "run_wall_s": total_s,
    }
    out["topics_short_names"] = ",".join(short)  # topics the recorder got fewer than n_steps of
    out["exit_codes"] = ",".join(f"{k}={v}" for k, v in bad_exits.items())
    out["hangs"] = " | ".join(hangs)  # py-spy stacks of processes that did not stop in 20 s
    if zl:
        out["zones_node_steps_per_s"] = int(zl.group(2)) / float(zl.group(3))
    return out


# --------------------------------------------------------------------------------------------
# The section
# --------------------------------------------------------------------------------------------

def scaling_section(zones: Sequence[int], layouts: Sequence[str], events_zones: Sequence[int],
                    ident: int, closed_steps: int, reps_small: int, reps_large: int = 1,
                    small_max: int = 4, log=print) -> Dict[str, Any]:
    """Every (N, layout) pair, ``reps_small`` runs for N <= small_max, else ``reps_large``.

    The runs interleaved (rep by rep, N by N, layout by layout).
    """
    t_section = time.perf_counter()
    load_start = " ".join(f"{x:.2f}" for x in os.getloadavg())
    # (per-core with one block is the composed layout: not run twice)
    pairs = [(n, lay) for n in zones for lay in layouts
             if (lay != "events" or n in events_zones)
             and (lay != "per-core" or len(zone_blocks(n, lay)) > 1)]
    reps_of = {n: (reps_small if n <= small_max else reps_large) for n in zones}
    runs: Dict[Tuple[int, str], List[Dict[str, Any]]] = {p: [] for p in pairs}
    errors: Dict[str, str] = {}
    retried: List[Dict[str, Any]] = []  # runs that failed once and were run again
    for rep in range(max(reps_of.values())):
        for n, lay in pairs:
            if rep >= reps_of[n] or f"{lay}/{n}" in errors:
                continue
            t0 = time.perf_counter()
            run = None
            for attempt in (1, 2):
                try:
                    with tempfile.TemporaryDirectory(
                            prefix=f"deepc-bench-scaling-{lay}{n}-") as tmp:
                        run = scaling_once(n, lay, ident, closed_steps, Path(tmp), log=log)
                    break
                except Exception as exc:  # reported; the other pairs go on
                    # Paths relative to the repository: results.json is committed.
                    text = str(exc)  # its head names the process, its tail the last output
                    text = text if len(text) <= 600 else f"{text[:200]} ... {text[-400:]}"
                    msg = f"{type(exc).__name__}: {text}".replace(f"{ROOT}{os.sep}", "")
                    log(f"  scaling {lay} N={n} rep {rep + 1} attempt {attempt}: "
                        f"FAILED {msg[:400]}")
                    if lay == "events" or attempt == 2:
                        errors[f"{lay}/{n}"] = msg  # events: no retry (it crashes at once)
                        break
                    else:
                        retried.append({"layout": lay, "zones": n, "rep": rep + 1, "error": msg})
            if run is None:
                continue
            runs[(n, lay)].append(run)
            c = run["cpu"]
            log(f"  scaling {lay:8s} N={n:2d} rep {rep + 1}/{reps_of[n]}: "
                f"{run['steps_per_s']:6.0f} steps/s ({run['steps_per_s_per_zone']:5.0f}/zone), "
                "latency "
                f"{run['latency_ms_median_of_medians']:.2f}/{run['latency_ms_max_p95']:.2f} ms, "
                f"{run['peak_rss_mb_per_zone']:.0f} MiB/zone, lost {run['messages_lost']}, held "
                f"{run['held']}, CPU {c['total_cpus']:.2f} of {os.cpu_count()} (machine "
                f"{c['machine_cpus']:.2f}, recorder {c['recorder_cpus']:.2f}), window "
                f"{run['window_s']:.2f} s, run {time.perf_counter() - t0:.0f} s")
    out: Dict[str, Any] = {
        "zones": list(zones), "layouts": [lay for lay in layouts if any(
            runs[p] for p in pairs if p[1] == lay)],
        "events_zones": list(events_zones), "ident_steps": ident, "closed_loop_steps": closed_steps,
        "steps_per_zone": ident + closed_steps, "reps_small": reps_small, "reps_large": reps_large,
        "small_max": small_max, "reps": reps_small, "cpus": os.cpu_count(), "errors": errors,
        "retried": retried, "results": {},
        "loadavg_start": load_start,
    }
    for (n, lay), rs in runs.items():
        if rs:
            diag_keys = ("topics_short_names", "exit_codes", "hangs")
            fig = over_runs([{k: v for k, v in r.items() if k not in diag_keys} for r in rs])
            fig["diagnostics"] = [{k: r[k] for k in diag_keys} for r in rs]
            fig["runs_done"] = len(rs)
            out["results"].setdefault(lay, {})[str(n)] = fig
    out["loadavg_end"] = " ".join(f"{x:.2f}" for x in os.getloadavg())
    out["command_line"] = " ".join([os.path.relpath(sys.argv[0], ROOT)] + sys.argv[1:])
    out["wall_s"] = time.perf_counter() - t_section
    return out


# --------------------------------------------------------------------------------------------
# The start gate: all plants start together
# --------------------------------------------------------------------------------------------

GATE_NODE = "bench_gate"


def gate_main(n: int) -> int:
    """``python -m bench.scaling gate N``: the start barrier of the N plants.

    Every plant runs with ``wait_for_nodes:=[recorder, bench_gate]``, i.e. it waits until a node
    of that name has a subscription on each of its 11 loop topics. This node subscribes with a
    QoS that no publisher of the loop can serve (transient-local durability requested from
    volatile publishers): the subscriptions show in the graph, so the plants see them, but are
    never matched, so no message is ever sent to this process and it costs nothing during the
    loop. It first subscribes to 10 of the 11 topics of every zone (no plant can start yet),
    waits ``ARM_S + 0.25 N`` s for that to be discovered everywhere, then subscribes to the last
    topic of every zone in one quick burst: all plants see their gate complete within
    milliseconds of each other, wait ``startup_delay`` (2 s) and start together.
    Started by the benchmark once every other process is up and the recorder has subscribed to
    every topic. Runs until SIGINT/SIGTERM.
    """
    import rclpy
    from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile,
                           QoSReliabilityPolicy)
    from rclpy.signals import SignalHandlerOptions

    from deepc_ros.ros.zones import zone_name

    never = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                       reliability=QoSReliabilityPolicy.RELIABLE,
                       durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    halt = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: halt.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(GATE_NODE)
    subs = []
    try:
        zones = [zone_name(i) for i in range(1, n + 1)]
        *first, last = wire.LOOP_TOPICS
        for z in zones:
            for t in first:
                subs.append(node.create_subscription(wire.message_class(t), wire.zone_topic(t, z),
                                                     lambda m: None, never))
        # Let the other participants learn these first 10 N subscriptions (one discovery message
        # each to every participant) before the burst, so that the burst's N are seen at once.
        halt.wait(ARM_S + 0.25 * n)
        t0 = time.time()
        for z in zones:
            subs.append(node.create_subscription(wire.message_class(last), wire.zone_topic(last, z),
                                                 lambda m: None, never))
        print(f"gate: open for {n} zones at {t0:.6f} ({1e3 * (time.time() - t0):.1f} ms burst)",
              flush=True)
        while not halt.is_set():
            halt.wait(0.2)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "gate":
        sys.exit(gate_main(int(sys.argv[2])))
    print("usage: python -m bench.scaling gate N", file=sys.stderr)
    sys.exit(2)
