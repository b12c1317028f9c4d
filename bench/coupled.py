# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The coupled building's distributed lockstep loop through ROS 2, with the recorder.

The recorder, one ``zone_controller_node`` per zone and one ``building_node`` (N + 2 processes,
one exchange of plans per step), as ``scripts/run_demo.sh --zones N --architecture distributed``
starts them, for ``ident + days * 144`` steps; in the same run, as the baseline, the single-zone
loop of the ``ros`` section (recorder, controller and plant, method arx) for the same steps.
Figures per run: the building's steps/s (one step = every zone's step), zone-steps/s (N times
that), the building's per-step latency (publishing a step to the last zone's command), messages
recorded against those expected (6 per zone and step from the building, 5 from each
controller), CPU per building step of all processes (start-up and identification included), and
the coupled loop's steps/s over the single-zone loop's.
"""
from __future__ import annotations

import re
import signal
import tempfile
from pathlib import Path
from typing import Any, Dict, List

import yaml

from deepc_ros.ros import wire
from tools.process import ROOT, Process, executable, fresh_domain_id, ros_env

from .common import over_runs, ratio
from .procs import reap, ros_once, start

#: Messages per zone and step: the building's plant topics and the controller's.
PER_ZONE_STEP = len(wire.LOOP_TOPICS)
_BUILDING_RE = re.compile(r"building: finished (\d+) of (\d+) steps \(lockstep, (\d+) zones.*?"
                          r"held (\d+).*?latency ms median ([\d.]+) p95 ([\d.]+).*?"
                          r"([\d.]+) s loop")
_REC_RE = re.compile(r"total: received (\d+), written (\d+)")
TARGET_STEPS_PER_S = 200.0  # the 4-zone loop with one exchange per step


def coupled_once(zones: int, ident: int, days: int, tmp: Path, kappa: float = 0.3
                 ) -> Dict[str, Any]:
    """One run of the coupled loop with the recorder; its figures."""
    from deepc_ros.ros.zones import write_coupled_zones_params

    n_steps = ident + days * 144
    env = ros_env(fresh_domain_id())
    cfg = ROOT / "config"
    zfile = write_coupled_zones_params(tmp / "zones.yaml", zones, kappa=kappa)
    bag = tmp / "bag"
    children: Dict[str, Process] = {}
    try:
        children["recorder"] = start("recorder", [
            executable("recorder_node"), "--ros-args", "--params-file", str(cfg / "recorder.yaml"),
            "-p", f"out:={bag}", "-p", "collision_check:=0.0"], env, tmp)
        for z in range(1, zones + 1):
            ns = f"/zone_{z:02d}"
            children[f"controller_{z}"] = start(f"controller_{z}", [
                executable("zone_controller_node"), "--ros-args", "--params-file",
                str(cfg / "zone_controller.yaml"), "--params-file", str(zfile),
                "-r", f"__ns:={ns}", "-r", f"/clock:={ns}/clock", "-p", f"ident_steps:={ident}"],
                env, tmp)
        children["building"] = start("building", [
            executable("building_node"), "--ros-args", "--params-file",
            str(cfg / "coupled_building.yaml"), "--params-file", str(zfile),
            "-p", f"n_steps:={n_steps}", "-p", "wait_for_nodes:=[recorder]",
            "-p", "command_timeout:=30.0"], env, tmp)
        b_code, b_cpu, _, _ = reap(children["building"], 900)
        if b_code != 0:
            raise RuntimeError(f"building exited {b_code}: {children['building'].stderr[-2000:]}")
        cpu = b_cpu
        for z in range(1, zones + 1):
            children[f"controller_{z}"].signal(signal.SIGINT)
        for z in range(1, zones + 1):
            code, c_cpu, _, _ = reap(children[f"controller_{z}"], 60)
            if code != 0:
                raise RuntimeError(f"controller {z} exited {code}")
            cpu += c_cpu
        children["recorder"].signal(signal.SIGINT)
        r_code, r_cpu, _, _ = reap(children["recorder"], 60)
        if r_code != 0:
            raise RuntimeError(f"recorder exited {r_code}")
        cpu += r_cpu
    finally:
        for child in children.values():
            child.kill()
    m = _BUILDING_RE.search(children["building"].stdout)
    if not m:
        raise RuntimeError(f"no building summary in: {children['building'].stdout[-500:]}")
    done, held = int(m.group(1)), int(m.group(4))
    lat_med, lat_p95, loop_s = float(m.group(5)), float(m.group(6)), float(m.group(7))
    rec = _REC_RE.search(children["recorder"].stderr)
    written = int(rec.group(2)) if rec else -1
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    expected = n_steps * zones * PER_ZONE_STEP
    return {"steps": done, "held": held, "loop_s": loop_s, "steps_per_s": done / loop_s,
            "zone_steps_per_s": zones * done / loop_s, "latency_median_ms": lat_med,
            "latency_p95_ms": lat_p95, "messages_expected": expected,
            "messages_lost": expected - min(written, int(meta["message_count"])),
            "cpu_ms_per_step": 1e3 * cpu / done, "recorder_cpu_ms_per_step": 1e3 * r_cpu / done}


def coupled_section(reps: int, zones: int, ident: int, days: int, log=print) -> Dict[str, Any]:
    """The coupled loop and, interleaved in each run, the single-zone loop as its baseline."""
    runs: List[Dict[str, Any]] = []
    for rep in range(reps):
        with tempfile.TemporaryDirectory(prefix="deepc-bench-coupled-") as tmp:
            run = coupled_once(zones, ident, days, Path(tmp))
        with tempfile.TemporaryDirectory(prefix="deepc-bench-coupled-base-") as tmp:
            base = ros_once(ident, days, Path(tmp), schedule="arx")
        run["single_zone_steps_per_s"] = base["steps_per_s"]
        run["steps_per_s_over_single_zone"] = ratio(run["steps_per_s"], base["steps_per_s"])
        log(f"  coupled rep {rep + 1}/{reps}: {zones} zones, {run['steps']} steps at "
            f"{run['steps_per_s']:.0f} steps/s ({run['zone_steps_per_s']:.0f} zone-steps/s; "
            f"single zone {base['steps_per_s']:.0f}), lost {run['messages_lost']}, "
            f"{run['cpu_ms_per_step']:.1f} ms CPU/step")
        runs.append(run)
    out = over_runs(runs)
    out["zones"], out["ident_steps"], out["days"] = zones, ident, days
    out["target_steps_per_s"] = TARGET_STEPS_PER_S
    out["command"] = (f"scripts/run_demo.sh --zones {zones} --coupling 0.3 --architecture "
                      f"distributed (its nodes, {ident} + {days} x 144 steps)")
    return out
