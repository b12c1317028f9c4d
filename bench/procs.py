# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Whole processes: the default study, and the ROS 2 lockstep loop with the recorder.

Every process is started by this module as a :class:`tools.process.Process`, measured while
alive (/proc: VmHWM for the peak RSS, utime + stime) and through its own rusage when reaped
(``os.wait4``: CPU time); on an error only those processes are killed. Every rclpy process
runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a fresh ROS_DOMAIN_ID per run
(:func:`tools.process.ros_env`), so no DDS traffic leaves loopback and runs never cross-talk.
"""
from __future__ import annotations

import json
import os
import re
import signal
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

import yaml

from deepc_ros.ros import wire
from tools.process import ROOT, Process, executable, fresh_domain_id, proc_cpu_s, ros_env

from .common import over_runs

LOOP_TOPICS = len(wire.LOOP_TOPICS)  # messages per step: 6 from the plant, 5 from the controller
_PLANT_RE = re.compile(r"finished (\d+) of (\d+) steps \(lockstep\), held (\d+).*?([\d.]+) s loop")
_REC_RE = re.compile(r"total: received (\d+), written (\d+)")


def start(name: str, argv: List[str], env: Dict[str, str], logs: Path) -> Process:
    """A benchmark process.

    Own session, run from the repository root, logs in ``logs``, its peak RSS polled while it lives.
    """
    return Process(argv, env=env, name=name, log_dir=logs, cwd=ROOT, watch_memory=True)


def reap(child: Process, timeout: float) -> tuple:
    """Wait for the exit (SIGKILL after ``timeout`` s); (code, cpu_s, peak_mb, wall_s)."""
    code = child.reap(timeout)
    return code, child.cpu_s_total, child.peak_rss_mb, child.wall_s


def _settle(pid: int, quiet_s: float = 0.5, timeout: float = 15.0) -> None:
    """Wait until a started node stops using CPU (its start-up is over, it spins idle)."""
    deadline = time.monotonic() + timeout
    last = proc_cpu_s(pid)
    while time.monotonic() < deadline:
        time.sleep(quiet_s)
        now = proc_cpu_s(pid)
        if now - last < 0.03 * quiet_s:
            return
        last = now


# --------------------------------------------------------------------------------------------
# The default study
# --------------------------------------------------------------------------------------------

def study_once(days: Optional[float], tmp: Path) -> Dict[str, Any]:
    out = tmp / "study"
    argv = [executable("deepc-ros"), "study", "--out", str(out), "--quiet"]
    if days is not None:
        argv += ["--days", str(days)]
    env = dict(os.environ, MPLBACKEND="Agg")
    child = start("study", argv, env, tmp)
    code, cpu, peak, wall = reap(child, 900)
    if code != 0:
        raise RuntimeError(f"deepc-ros study exited {code}: {child.stderr[-2000:]}")
    kpi = json.loads((out / "kpi.json").read_text())
    return {"wall_s": wall, "cpu_s": cpu, "peak_rss_mb": peak, "study_wall_s": float(kpi["wall_s"])}


def study_section(reps: int, days: Optional[float], log=print) -> Dict[str, Any]:
    runs = []
    for rep in range(reps):
        with tempfile.TemporaryDirectory(prefix="deepc-bench-study-") as tmp:
            run = study_once(days, Path(tmp))
        log(f"  study rep {rep + 1}/{reps}: {run['wall_s']:.1f} s wall, peak "
            f"{run['peak_rss_mb']:.0f} MiB")
        runs.append(run)
    out = over_runs(runs)
    out["command"] = "deepc-ros study" + (f" --days {days:g}" if days is not None else "")
    out["days"] = 7.0 if days is None else days
    return out


# --------------------------------------------------------------------------------------------
# The ROS 2 lockstep loop
# --------------------------------------------------------------------------------------------

def ros_once(ident: int, days: int, tmp: Path, schedule: str = "arx,op,bl,iv") -> Dict[str, Any]:
    """The recorder + controller + plant in lockstep for ident + days * 144 steps."""
    n_steps = ident + days * 144
    env = ros_env(fresh_domain_id())
    cfg = ROOT / "config"
    bag = tmp / "bag"
    children: Dict[str, Process] = {}
    try:
        # (the bench's own domain: the recorder's name check, up to 5 s alone, is off)
        children["recorder"] = start("recorder", [
            executable("recorder_node"), "--ros-args", "--params-file", str(cfg / "recorder.yaml"),
            "-p", f"out:={bag}", "-p", "collision_check:=0.0"], env, tmp)
        first = schedule.split(",")[0] if schedule else "arx"
        children["controller"] = start("controller", [
            executable("controller_node"), "--ros-args", "--params-file",
            str(cfg / "controller.yaml"),
            "-p", f"ident_steps:={ident}", "-p", f"method:={first}", "-p", f"schedule:={schedule}"],
            env, tmp)
        for name in ("recorder", "controller"):
            _settle(children[name].pid)
        ctrl_pid = children["controller"].pid
        cpu0 = proc_cpu_s(ctrl_pid)
        children["plant"] = start("plant", [
            executable("plant_node"), "--ros-args", "--params-file", str(cfg / "plant.yaml"),
            "-p", f"n_steps:={n_steps}", "-p", "wait_for_nodes:=[recorder]",
            "-p", "command_timeout:=30.0"], env, tmp)
        p_code, p_cpu, p_peak, _ = reap(children["plant"], 600)
        cpu1 = proc_cpu_s(ctrl_pid)
        if p_code != 0:
            raise RuntimeError(f"plant exited {p_code}: {children['plant'].stderr[-2000:]}")
        children["controller"].signal(signal.SIGINT)
        c_code, c_cpu, c_peak, _ = reap(children["controller"], 30)
        children["recorder"].signal(signal.SIGINT)
        r_code, r_cpu, r_peak, _ = reap(children["recorder"], 30)
        if c_code != 0 or r_code != 0:
            raise RuntimeError(f"controller exited {c_code}, recorder {r_code}: "
                               f"{children['controller'].stderr[-1000:]} "
                               f"{children['recorder'].stderr[-1000:]}")
    finally:
        for child in children.values():
            child.kill()
    plant_out = children["plant"].stdout
    m = _PLANT_RE.search(plant_out)
    if not m:
        raise RuntimeError(f"no plant summary in: {plant_out[-500:]}")
    done, _, held, loop_s = int(m.group(1)), int(m.group(2)), int(m.group(3)), float(m.group(4))
    rec = _REC_RE.search(children["recorder"].stderr)
    received, written = (int(rec.group(1)), int(rec.group(2))) if rec else (-1, -1)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    expected = n_steps * LOOP_TOPICS
    return {
        "steps": done, "held": held, "loop_s": loop_s, "steps_per_s": done / loop_s,
        "messages_expected": expected, "recorder_received": received, "recorder_written": written,
        "bag_message_count": int(meta["message_count"]),
        "messages_lost": expected - min(written, int(meta["message_count"])),
        "controller_cpu_ms_per_step": 1e3 * (cpu1 - cpu0) / done,
        "controller_cpu_s_total": c_cpu,
        "peak_rss_mb": {"plant": p_peak, "controller": c_peak, "recorder": r_peak},
        "cpu_s_total": {"plant": p_cpu, "controller": c_cpu, "recorder": r_cpu},
    }


def ros_section(reps: int, ident: int, days: int, log=print) -> Dict[str, Any]:
    runs = []
    for rep in range(reps):
        with tempfile.TemporaryDirectory(prefix="deepc-bench-ros-") as tmp:
            run = ros_once(ident, days, Path(tmp))
        log(f"  ROS 2 rep {rep + 1}/{reps}: {run['steps']} steps at "
            f"{run['steps_per_s']:.0f} steps/s, written "
            f"{run['recorder_written']}/{run['messages_expected']}, controller "
            f"{run['controller_cpu_ms_per_step']:.2f} ms CPU/step")
        runs.append(run)
    out = over_runs(runs)
    out["ident_steps"], out["days"], out["schedule"] = ident, days, "arx,op,bl,iv (one per day)"
    return out
