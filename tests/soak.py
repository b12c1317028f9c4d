# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Soak test of the three nodes with seeded random faults (``scripts/soak.sh``).

Run as ``python tests/soak.py`` or through ``scripts/soak.sh``.

A lockstep run of recorder, controller and plant for ``--days`` closed-loop days after the
identification, driven by this process (node ``soak_driver``), which

* relays the controller's commands to the plant: the controller's ``heating_power`` is remapped
  to ``heating_power_raw``; the driver forwards each command to ``heating_power`` except at the
  seeded *drop* steps (the plant then holds its input after ``command_timeout`` and counts it);
* relays the plant's measurement and forecast (remapped to ``zone_temperature_plant`` and
  ``forecast_plant``) to the controller and, at seeded steps, replaces one of them by a bad one:
  a temperature that is NaN, infinite, outside the physical range or stamped off the step grid; a
  forecast of the wrong length, with NaN entries or with fewer solar than ambient values; or
  sends it twice (duplicate); or holds a temperature back until after the next step's
  (delayed: the step waits `sample_timeout`, then runs substituted; the late one is a duplicate);
* SIGKILLs the controller once at a seeded closed-loop step and starts a new one, which
  identifies again (``--restart-from identify``, the default) or is built from the first bag's
  identification phase (``--restart-from ident_bag``; that needs a bag free of malformed
  messages, see docs/failure_behaviour.md);
* SIGTERMs the recorder once at a seeded step and starts a new one into a new bag.

Afterwards it checks: no process exited other than as intended (plant 0, the killed controller
by SIGKILL, the other controller and both recorders 0 at their signal), every bag readable and
complete (no truncation), its ``metadata.yaml`` counts equal to what the recorder wrote and to
what a reader finds, every command (``heating_power_raw`` and ``heating_power``, in every bag)
finite and inside [u_min, u_max], the plant's held steps equal to the steps the driver forwarded
no command for, and the steps recorded over the bags equal to the steps simulated minus the
documented gap (the steps published while no recorder was subscribed, between the SIGTERM and
the new recorder's subscriptions; each bag holds one contiguous range of steps). The result is
printed and written to ``OUT/soak.json``; the exit code is 0 if every check passed, 1 if not,
3 if other nodes already publish on this ``ROS_DOMAIN_ID`` (nothing was started; pick another).
Publishers of other runs that appear on the domain during the soak are reported as cross-talk.

Run it through ``scripts/soak.sh`` (loopback-only discovery, a fresh ``ROS_DOMAIN_ID``).
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import os
import re
import signal
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Set

import numpy as np

_ROOT = str(Path(__file__).resolve().parents[1])  # for tools/, which is not installed
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)

from rosutil import subscribe_loop_topics  # noqa: E402

from deepc_ros.config import STEPS_PER_DAY  # noqa: E402
from deepc_ros.ros import wire  # noqa: E402
from tools.process import ROOT, Process, node_argv, ros_env  # noqa: E402

RAW = "heating_power_raw"
PLANT_TEMPERATURE = "zone_temperature_plant"
PLANT_FORECAST = "forecast_plant"
BAD_TEMPERATURES = ("nan", "inf", "too_hot", "too_cold", "off_grid")
BAD_FORECASTS = ("short", "nan_entries", "uneven")
TEMPERATURE_FAULTS = BAD_TEMPERATURES + ("duplicate_temperature", "delayed_temperature")
FORECAST_FAULTS = BAD_FORECASTS + ("duplicate_forecast",)


class DomainBusy(RuntimeError):
    """Other nodes publish on this ROS_DOMAIN_ID: the soak would cross-talk with them."""


class Proc(Process):
    """A node process started by the driver (its output in files) and how it should end."""

    def __init__(self, name: str, module: str, ros_args: Sequence[str], logs: Path,
                 expected: str = "0 at its signal") -> None:
        # the driver's own domain, loopback discovery (main() checks both are set)
        super().__init__(node_argv(module, ros_args), name=name, log_dir=logs,
                         env=ros_env(int(os.environ["ROS_DOMAIN_ID"])))
        self.expected = expected


@dataclass
class Plan:
    """The seeded fault schedule."""

    n_steps: int
    bad: Dict[int, str] = field(default_factory=dict)
    drops: Set[int] = field(default_factory=set)
    controller_kill: int = 0
    recorder_restart: int = 0


def make_plan(seed: int, ident: int, days: float, bad_rate: float, drop_rate: float) -> Plan:
    rng = np.random.default_rng(seed)
    n = ident + int(round(days * STEPS_PER_DAY))
    control = n - ident
    plan = Plan(n)
    # early enough that the restarted controller identifies again and controls for a while
    plan.controller_kill = int(ident + rng.integers(max(20, control // 8), max(21, control // 4)))
    # early enough that the loop still runs when the new recorder has subscribed (~1-2 s)
    plan.recorder_restart = int(ident + rng.integers(3 * control // 8, control // 2))
    quiet = set()
    for k in (plan.controller_kill, plan.recorder_restart):
        quiet.update(range(k - 5, k + 30))  # keep the restarts' accounting clear of other faults
    kinds = TEMPERATURE_FAULTS + FORECAST_FAULTS
    for k in range(2, n - 2):
        if k in quiet or {k - 1, k - 2} & (set(plan.bad) | plan.drops):
            continue  # one fault at a time: each one's effect is counted on its own
        r = rng.random()
        if r < bad_rate:
            plan.bad[k] = str(kinds[rng.integers(len(kinds))])
        elif r < bad_rate + drop_rate and k > ident:
            plan.drops.add(k)
    return plan


class Driver:
    """Relay, fault injector and process manager (all in the main thread)."""

    def __init__(self, args: argparse.Namespace) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from deepc_ros.nodes import common as c

        self.args = args
        self.out = Path(args.out).resolve()
        self.logs = self.out / "logs"  # created once the domain is known to be free
        self.plan = make_plan(args.seed, args.ident_steps, args.days, args.bad_rate, args.drop_rate)
        self.procs: List[Proc] = []
        self.bags: List[Path] = []
        self.clock_k = -1
        self.forwarded: Set[int] = set()
        self.dropped: List[int] = []
        self.injected: Dict[str, int] = {}
        self.commands_seen = 0
        self.status_by_controller: Dict[int, dict] = {}
        self.delayed: Any = None  # a temperature held back until after the next step's
        self.pending_actions: List[str] = []
        self.recorder_gap: Dict[str, int] = {}
        self.controller_gap: Dict[str, int] = {}
        self.controller_index = 0
        self.foreign: Set[str] = set()

        from rclpy.signals import SignalHandlerOptions

        rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
        self.rclpy = rclpy
        self.node = Node("soak_driver")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        qos = c.loop_qos(wire.LOOP_QOS_DEPTH)
        kind = wire.message_class
        self.msg = {"Temperature": kind(wire.ZONE_TEMPERATURE), "Forecast": kind(wire.FORECAST)}
        self.pub_u = self.node.create_publisher(kind(wire.HEATING_POWER), wire.HEATING_POWER, qos)
        self.pub_t = self.node.create_publisher(kind(wire.ZONE_TEMPERATURE), wire.ZONE_TEMPERATURE,
                                                qos)
        self.pub_f = self.node.create_publisher(kind(wire.FORECAST), wire.FORECAST, qos)
        self.node.create_subscription(kind(wire.CLOCK), wire.CLOCK, self._on_clock, qos)
        # the relayed topics carry the types of the topics they stand for
        self.node.create_subscription(kind(wire.HEATING_POWER), RAW, self._on_command, qos)
        self.node.create_subscription(kind(wire.ZONE_TEMPERATURE), PLANT_TEMPERATURE,
                                      self._on_temperature, qos)
        self.node.create_subscription(kind(wire.FORECAST), PLANT_FORECAST, self._on_forecast, qos)
        self.node.create_subscription(kind(wire.STATUS), wire.STATUS, self._on_status, qos)
        # So that the plant's wait_for_nodes sees this node on every loop topic (the plant
        # waits startup_timeout for a missing one):
        subscribe_loop_topics(self.node, qos, skip=(wire.CLOCK, wire.ZONE_TEMPERATURE,
                                                    wire.FORECAST, wire.STATUS))

    # -- callbacks --------------------------------------------------------------------------
    def _on_clock(self, msg: Any) -> None:
        k = wire.step_of_stamp(msg.clock.sec, msg.clock.nanosec)
        if k is None:
            return
        self.clock_k = k
        if k == self.plan.controller_kill:
            self.pending_actions.append("restart_controller")
        if k == self.plan.recorder_restart:
            self.pending_actions.append("restart_recorder")

    def _on_command(self, msg: Any) -> None:
        k = self.clock_k
        self.commands_seen += 1
        if k in self.plan.drops and k not in self.dropped:
            self.dropped.append(k)  # the plant will hold its input after its timeout
            return
        if k in self.forwarded:
            return  # a second answer for a step (never expected): not passed on
        self.forwarded.add(k)
        self.pub_u.publish(msg)

    def _count(self, fault: str) -> None:
        self.injected[fault] = self.injected.get(fault, 0) + 1

    def _on_temperature(self, msg: Any) -> None:
        """Relay the plant's measurement of step k, or what the fault plan puts instead."""
        k = wire.step_of_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)
        fault = self.plan.bad.get(k) if k is not None else None
        late, self.delayed = self.delayed, None
        if fault in BAD_TEMPERATURES:
            bad = self.msg["Temperature"]()
            bad.header.stamp.sec, bad.header.stamp.nanosec = (msg.header.stamp.sec,
                                                              msg.header.stamp.nanosec)
            bad.header.frame_id = msg.header.frame_id
            bad.variance = msg.variance
            bad.temperature = {"nan": math.nan, "inf": math.inf, "too_hot": 85.0,
                               "too_cold": -55.0, "off_grid": msg.temperature}[fault]
            if fault == "off_grid":
                bad.header.stamp.nanosec += 1234
            self.pub_t.publish(bad)
            self._count(fault)
        elif fault == "delayed_temperature":
            self.delayed = msg  # step k waits, then runs substituted; sent after step k+1's
            self._count(fault)
        else:
            self.pub_t.publish(msg)
            if fault == "duplicate_temperature":
                self.pub_t.publish(msg)
                self._count(fault)
        if late is not None:
            self.pub_t.publish(late)

    def _on_forecast(self, msg: Any) -> None:
        """Relay the plant's forecast of step k, or what the fault plan puts instead."""
        k = int(msg.first_step)
        fault = self.plan.bad.get(k)
        if fault in BAD_FORECASTS:
            bad = self.msg["Forecast"]()
            bad.header = copy.deepcopy(msg.header)
            bad.first_step, bad.step_s = msg.first_step, msg.step_s
            ambient = np.asarray(msg.ambient_degc, dtype=float).copy()
            solar = np.asarray(msg.solar_w_m2, dtype=float).copy()
            if fault == "short":
                ambient, solar = ambient[:-1], solar[:-1]
            elif fault == "nan_entries":
                ambient[3] = np.nan
            else:  # uneven: one solar value missing
                solar = solar[:-1]
            bad.ambient_degc, bad.solar_w_m2 = ambient, solar
            self.pub_f.publish(bad)
            self._count(fault)
        else:
            self.pub_f.publish(msg)
            if fault == "duplicate_forecast":
                self.pub_f.publish(msg)
                self._count(fault)

    def _on_status(self, msg: Any) -> None:
        self.status_by_controller[self.controller_index] = wire.status_dict(msg)

    # -- processes ---------------------------------------------------------------------------
    def start(self, name: str, module: str, ros_args: Sequence[str],
              expected: str = "0 at its signal"
              ) -> Proc:
        p = Proc(name, module, ros_args, self.logs, expected)
        self.procs.append(p)
        return p

    def start_recorder(self) -> Proc:
        bag = self.out / f"bag_{len(self.bags)}"
        self.bags.append(bag)
        return self.start(f"recorder_{len(self.bags) - 1}", "deepc_ros.nodes.recorder_node",
                          ["--params-file", str(ROOT / "config/recorder.yaml"), "-p",
                           f"out:={bag}"])

    def start_controller(self, ident_bag: Optional[Path] = None) -> Proc:
        a = self.args
        extra = ["-p", f"ident_bag:={ident_bag}"] if ident_bag else []
        name = f"controller_{self.controller_index}"
        return self.start(name, "deepc_ros.nodes.controller_node",
                          ["--params-file", str(ROOT / "config/controller.yaml"),
                           "-p", f"ident_steps:={a.ident_steps}", "-p", f"tf:={a.tf}",
                           "-p", f"schedule:={a.schedule}", "-r", f"heating_power:={RAW}",
                           # its plant: the plant's /clock and this driver's relayed samples
                           "-p", "plant_name:=plant,soak_driver", *extra])

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def subscriptions_of(self, node_name: str, topics: Sequence[str]) -> Optional[Set[str]]:
        """The endpoint ids of ``node_name``'s subscriptions to every topic (None: not all)."""
        gids: Set[str] = set()
        for topic in topics:
            subs = [s for s in self.node.get_subscriptions_info_by_topic(
                self.node.resolve_topic_name(topic)) if s.node_name == node_name]
            if not subs:
                return None
            gids.update(str(list(s.endpoint_gid)) for s in subs)
        return gids

    def recorder_subscribed(self, old: Optional[Set[str]] = None) -> bool:
        """Whether the (new) recorder subscribes to every loop topic that has a publisher now.

        And no endpoint is the old recorder's.
        """
        topics = [t for t in wire.LOOP_TOPICS
                  if self.node.count_publishers(self.node.resolve_topic_name(t)) > 0]
        gids = self.subscriptions_of("recorder", topics)
        return gids is not None and not (old and gids & old)

    def foreign_publishers(self) -> Set[str]:
        """Publishers on the topics this driver relays that are not this driver's.

        Other nodes on the same ROS_DOMAIN_ID (another run picked it too) would cross-talk.
        """
        found = set()
        for topic in (wire.ZONE_TEMPERATURE, wire.FORECAST, wire.HEATING_POWER):
            for info in self.node.get_publishers_info_by_topic(self.node.resolve_topic_name(topic)):
                if info.node_name != "soak_driver":
                    found.add(f"{info.node_namespace.rstrip('/')}/{info.node_name} on {topic}")
        return found

    def wait(self, predicate, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                raise RuntimeError(f"timed out after {timeout:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    # -- the run --------------------------------------------------------------------------
    def run(self) -> Dict[str, Any]:
        a = self.args
        started = time.monotonic()
        self.spin(1.5)  # discovery: is anybody else on this domain?
        busy = self.foreign_publishers()
        if busy:
            raise DomainBusy(f"ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID')} is in use: "
                             + ", ".join(sorted(busy)))
        self.logs.mkdir(parents=True, exist_ok=True)
        recorder = self.start_recorder()
        controller = self.start_controller()
        # (the plant waits for the recorder itself: it subscribes once the plant publishes)
        self.wait(lambda: self.subscriptions_of("controller", (wire.ZONE_TEMPERATURE,
                                                               wire.FORECAST)) is not None,
                  30.0, "the controller")
        plant = self.start("plant", "deepc_ros.nodes.plant_node",
                           ["--params-file", str(ROOT / "config/plant.yaml"),
                            "-r", f"zone_temperature:={PLANT_TEMPERATURE}",
                            "-r", f"forecast:={PLANT_FORECAST}",
                            "-p", f"n_steps:={self.plan.n_steps}", "-p", f"horizon:={a.tf}",
                            "-p", f"seed:={a.seed}", "-p", f"command_timeout:={a.command_timeout}",
                            "-p", "wait_for_nodes:=[recorder, soak_driver]",
                            # the driver relays the controller's commands: it is their source
                            "-p", "controller_name:=soak_driver",
                            "-p", "startup_timeout:=60.0"], expected="0 when finished")
        last_progress = last_check = time.monotonic()
        while plant.alive():
            self.executor.spin_once(timeout_sec=0.05)
            if time.monotonic() - last_check > 1.0:
                last_check = time.monotonic()
                self.foreign |= self.foreign_publishers()
            for p in (controller, recorder):
                if not p.alive():
                    raise RuntimeError(f"{p.name} exited {p.returncode} during the run: "
                                       f"{p.stderr[-800:]}")
            while self.pending_actions:
                action = self.pending_actions.pop(0)
                if action == "restart_controller":
                    controller.expected = "killed (SIGKILL) on purpose"
                    controller.kill()
                    self.controller_gap = {"killed_at_clock": self.clock_k}
                    self.controller_index += 1
                    controller = self.start_controller(
                        ident_bag=self.bags[0] if a.restart_from == "ident_bag" else None)
                elif action == "restart_recorder":
                    self.recorder_gap = {"sigterm_at_clock": self.clock_k}
                    old = self.subscriptions_of("recorder", wire.LOOP_TOPICS) or set()
                    recorder.signal(signal.SIGTERM)
                    self.wait(lambda: not recorder.alive(), 30.0, "the recorder to stop")
                    recorder = self.start_recorder()
                    self.wait(lambda: self.recorder_subscribed(old), 30.0, "the new recorder")
                    self.recorder_gap["subscribed_at_clock"] = self.clock_k
            if time.monotonic() - last_progress > 5 and a.progress:
                last_progress = time.monotonic()
                print(f"soak: step {self.clock_k} of {self.plan.n_steps}", flush=True)
            if time.monotonic() - started > a.timeout:
                raise RuntimeError(f"the soak exceeded its {a.timeout:g} s budget")
        self.spin(1.0)  # the last status and commands
        for p in (controller, recorder):
            p.signal(signal.SIGINT)
        for p in (controller, recorder):
            p.wait(30.0)
        return {"wall_s": time.monotonic() - started}

    def shutdown(self) -> None:
        for p in self.procs:  # only what this driver started, by pid
            p.kill()
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


# --------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------

def _counts_from_stderr(text: str) -> Dict[str, int]:
    return {m.group(1): int(m.group(3)) for m in
            re.finditer(r"^recorder: (/\S+): received (\d+), written (\d+)", text, re.M)}


def check(driver: Driver, wall: Dict[str, Any]) -> Dict[str, Any]:
    import yaml

    from deepc_ros.bags.bagfile import BagReader, BagTruncatedWarning

    plan = driver.plan
    problems: List[str] = []
    result: Dict[str, Any] = {"steps_simulated": plan.n_steps, "seed": driver.args.seed,
                              "days_closed_loop": driver.args.days,
                              "ident_steps": driver.args.ident_steps, **wall}
    # -- processes ----------------------------------------------------------------------------
    procs = {}
    for p in driver.procs:
        code = p.returncode
        ok = (code == -signal.SIGKILL) if "SIGKILL" in p.expected else code == 0
        procs[p.name] = {"exit_code": code, "expected": p.expected, "ok": ok}
        if not ok:
            problems.append(f"{p.name} exited {code}, expected {p.expected}: {p.stderr[-500:]}")
        if "Traceback" in p.stderr:
            problems.append(f"{p.name}: a traceback in its log")
    result["processes"] = procs
    plant = next(p for p in driver.procs if p.name == "plant")
    if "starting without" in plant.stderr:  # a node it waits for was not on every loop topic
        problems.append("plant: " + plant.stderr.split("starting without", 1)[1].splitlines()[0])
    plant_out = plant.stdout
    m = re.search(r"finished (\d+) of (\d+) steps \(lockstep\), held (\d+), stale commands (\d+)",
                  plant_out)
    if not m:
        problems.append(f"plant summary missing: {plant_out!r}")
        held = stale = -1
    else:
        held, stale = int(m.group(3)), int(m.group(4))
        if int(m.group(1)) != plan.n_steps:
            problems.append(f"plant finished {m.group(1)} of {plan.n_steps} steps")
    not_forwarded = sorted(set(range(plan.n_steps)) - driver.forwarded)
    result["plant"] = {"held": held, "stale_commands": stale,
                       "steps_without_command": len(not_forwarded)}
    if held != len(not_forwarded):
        problems.append(f"plant held {held} steps, the driver forwarded no command for "
                        f"{len(not_forwarded)}")
    # -- faults -------------------------------------------------------------------------------
    statuses = driver.status_by_controller
    counted = {i: {k: s.get(k) for k in ("bad_messages", "rejected_temperatures",
                                         "rejected_forecasts", "duplicates", "out_of_order",
                                         "stale", "skipped_steps", "substituted_temperatures",
                                         "substituted_forecasts", "filled_steps", "fallbacks",
                                         "safe_inputs", "history_restarts", "failed_steps",
                                         "timed_out")}
               for i, s in statuses.items()}
    n_injected = sum(driver.injected.values())
    total = {key: sum(int(v[key] or 0) for v in counted.values()) for key in next(
        iter(counted.values()), {})}
    inj = driver.injected
    bad_t = sum(inj.get(f, 0) for f in BAD_TEMPERATURES)
    bad_f = sum(inj.get(f, 0) for f in BAD_FORECASTS)
    dups = inj.get("duplicate_temperature", 0) + inj.get("duplicate_forecast", 0)
    delayed = inj.get("delayed_temperature", 0)
    # A delayed measurement: its step waits sample_timeout (2 s, below the plant's
    # command_timeout) for it, then runs with it substituted (timed_out); when it comes, after
    # the next step's /clock, it is a second message for a step already run.
    expected = {  # what each injected fault must have done, summed over both controllers
        "rejected_temperatures": bad_t, "substituted_temperatures": bad_t + delayed,
        "rejected_forecasts": bad_f, "substituted_forecasts": bad_f,
        "duplicates": dups + delayed, "timed_out": delayed,
        "stale + out_of_order": 0, "skipped_steps": 0, "filled_steps": 0,
        "bad_messages": bad_t + bad_f + dups + delayed, "failed_steps": 0}
    got = dict(total)
    got["stale + out_of_order"] = total.get("stale", 0) + total.get("out_of_order", 0)
    result["faults"] = {"injected": inj, "injected_total": n_injected,
                        "dropped_commands": len(driver.dropped), "dropped_at": driver.dropped,
                        "controller_kill_step": plan.controller_kill,
                        "recorder_restart_step": plan.recorder_restart,
                        "counted_by_controllers": counted,
                        "expected_counts": expected}
    for key, want in expected.items():
        if got.get(key) != want:
            problems.append(f"controllers counted {key} = {got.get(key)}, the faults injected "
                            f"make {want}")
    last = statuses.get(max(statuses)) if statuses else None
    result["restarted_controller_last_phase"] = last.get("phase") if last else None
    if last is None or last.get("phase") != "control" or len(statuses) < 2:
        problems.append("the restarted controller did not get back to closed-loop control")
    # -- bags ---------------------------------------------------------------------------------
    bag_results = []
    steps_per_bag: List[List[int]] = []
    commands_ok = True
    n_commands = 0
    recorders = [p for p in driver.procs if p.name.startswith("recorder_")]
    for bag, rec in zip(driver.bags, recorders):
        entry: Dict[str, Any] = {"bag": str(bag)}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", BagTruncatedWarning)
                reader = BagReader(bag)
        except Exception as exc:  # noqa: BLE001 - reported as a problem
            problems.append(f"{bag}: not readable: {exc}")
            bag_results.append(entry)
            continue
        counts = {t: i.message_count for t, i in reader.topics.items()}
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        meta = {t["topic_metadata"]["name"]: t["message_count"]
                for t in info["topics_with_message_count"]}
        written = _counts_from_stderr(rec.stderr)
        entry.update({"messages": reader.message_count, "metadata_equals_file": meta == counts,
                      "metadata_equals_written": meta == written})
        if meta != counts or meta != written:
            problems.append(f"{bag}: metadata.yaml {meta}, file {counts}, recorder wrote {written}")
        steps = sorted(wire.step_of_stamp(m.header.stamp.sec, m.header.stamp.nanosec)
                       for _, m in reader.iter_decoded(
                           [wire.zone_topic(wire.ZONE_TEMPERATURE_TRUE)]))
        clock_steps = sorted(wire.step_of_stamp(m.clock.sec, m.clock.nanosec)
                             for _, m in reader.iter_decoded([wire.CLOCK]))
        # (a recorder subscribes topic by topic: at a bag's ends the topics' ranges may differ)
        for topic, ks in ((wire.zone_topic(wire.ZONE_TEMPERATURE_TRUE), steps),
                          (wire.CLOCK, clock_steps)):
            if ks and ks != list(range(ks[0], ks[-1] + 1)):
                problems.append(f"{bag}: {topic} steps are not one contiguous range, each once")
        steps_per_bag.append(steps)
        if not steps and steps_per_bag[:-1]:
            problems.append(f"{bag}: no step recorded: the recorder started after the SIGTERM "
                            "was not recording (or the one stopped did not stop)")
        entry["steps"] = len(steps)
        entry["first_step"], entry["last_step"] = (steps[0], steps[-1]) if steps else (None, None)
        for topic in (wire.zone_topic(wire.HEATING_POWER), wire.zone_topic(RAW)):
            for _, msg in reader.iter_decoded([topic]):
                n_commands += 1
                u = msg.power_w
                if not (math.isfinite(u) and driver.args.u_min <= u <= driver.args.u_max):
                    commands_ok = False
                    problems.append(f"{bag}: {topic} step {msg.step}: {u!r} outside the bounds")
        bag_results.append(entry)
    result["bags"] = bag_results
    result["commands"] = {"recorded": n_commands, "all_finite_and_in_bounds": commands_ok}
    recorded = sum(len(s) for s in steps_per_bag)
    union = set().union(*map(set, steps_per_bag)) if steps_per_bag else set()
    gap = sorted(set(range(plan.n_steps)) - union)
    a = driver.recorder_gap.get("sigterm_at_clock", -1)
    b = driver.recorder_gap.get("subscribed_at_clock", -1)
    result["gaps"] = {"recorder_restart": {"count": len(gap), "first": gap[0] if gap else None,
                                           "last": gap[-1] if gap else None,
                                           "sigterm_at_step": a, "new_recorder_at_step": b},
                      "controller_restart": _controller_gap(driver)}
    result["steps_recorded"] = recorded
    if recorded != plan.n_steps - len(gap) or len(union) != recorded:
        problems.append(f"recorded {recorded} steps over the bags, simulated {plan.n_steps}, "
                        f"gap {len(gap)} (overlapping bags?)")
    if gap and not (a <= gap[0] and gap[-1] <= b + 1 and gap == list(range(gap[0], gap[-1] + 1))):
        problems.append(f"steps {gap[0]}..{gap[-1]} missing outside the recorder's restart "
                        f"(clock {a}..{b})")
    result["foreign_publishers"] = sorted(driver.foreign)
    if driver.foreign:
        problems.insert(0, f"cross-talk: other nodes published on ROS_DOMAIN_ID "
                           f"{os.environ.get('ROS_DOMAIN_ID')} during the run "
                           f"({', '.join(sorted(driver.foreign))}); rerun with another domain")
    result["problems"] = problems
    result["ok"] = not problems
    return result


def _controller_gap(driver: Driver) -> Dict[str, Any]:
    """The steps between the controller's SIGKILL and the new controller's first command."""
    killed = driver.controller_gap.get("killed_at_clock")
    if killed is None:
        return {}
    later = [k for k in driver.forwarded if k >= killed]
    first = min(later) if later else None
    held = [k for k in range(killed, first if first is not None else driver.plan.n_steps)
            if k not in driver.forwarded]
    return {"killed_at_step": killed, "first_command_after": first, "held_steps": held}


def summary_lines(r: Dict[str, Any]) -> List[str]:
    f = r["faults"]
    lines = [f"soak: {r['steps_simulated']} steps ({r['ident_steps']} identification + "
             f"{r['days_closed_loop']:g} closed-loop days), seed {r['seed']}, {r['wall_s']:.0f} s",
             f"soak: faults injected {f['injected_total']} {f['injected']}, "
             f"commands dropped {f['dropped_commands']}, controller SIGKILLed at step "
             f"{f['controller_kill_step']}, recorder SIGTERMed at step "
             f"{f['recorder_restart_step']}",
             f"soak: plant held {r['plant']['held']} steps (= steps without a command), "
             f"stale commands {r['plant']['stale_commands']}; the new controller answered from "
             f"step {r['gaps']['controller_restart'].get('first_command_after')} (held "
             f"{r['gaps']['controller_restart'].get('held_steps')})"]
    for i, counts in f["counted_by_controllers"].items():
        lines.append(f"soak: controller_{i} counted " + ", ".join(
            f"{k} {v}" for k, v in counts.items()))
    for b in r["bags"]:
        lines.append(f"soak: {b['bag']}: steps {b.get('first_step')}..{b.get('last_step')} "
                     f"({b.get('steps')}), {b.get('messages')} messages, metadata = "
                     "file = written: "
                     f"{b.get('metadata_equals_file') and b.get('metadata_equals_written')}")
    g = r["gaps"]["recorder_restart"]
    lines.append(f"soak: recorded steps {r['steps_recorded']} = {r['steps_simulated']} simulated - "
                 f"{g['count']} in the recorder restart gap"
                 + (f" (steps {g['first']}..{g['last']})" if g["count"] else ""))
    lines.append(f"soak: commands recorded {r['commands']['recorded']}, all finite and in bounds: "
                 f"{r['commands']['all_finite_and_in_bounds']}")
    lines += [f"soak: PROBLEM: {p}" for p in r["problems"]]
    lines.append("soak: " + ("all checks passed" if r["ok"] else "FAILED"))
    return lines


def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="soak", description=__doc__.splitlines()[0])
    p.add_argument("--days", type=float, default=30.0, help="closed-loop days (default 30)")
    p.add_argument("--ident-steps", type=int, default=720, help="identification steps (720)")
    p.add_argument("--out", default="out/soak", help="output folder (bags, logs, soak.json)")
    p.add_argument("--seed", type=int, default=0, help="seed of the faults and the plant")
    p.add_argument("--bad-rate", type=float, default=0.02, help="bad messages per step (0.02)")
    p.add_argument("--drop-rate", type=float, default=0.002, help="dropped commands per step")
    p.add_argument("--command-timeout", type=float, default=3.0, help="plant's timeout, s")
    p.add_argument("--schedule", default="arx,op,bl,iv", help="controller's method schedule")
    p.add_argument("--restart-from", choices=("identify", "ident_bag"), default="identify",
                   help="the restarted controller identifies again (default) or is built from "
                        "the first bag's identification (ident_bag)")
    p.add_argument("--tf", type=int, default=48, help=argparse.SUPPRESS)
    p.add_argument("--u-min", type=float, default=0.0, help=argparse.SUPPRESS)
    p.add_argument("--u-max", type=float, default=600.0, help=argparse.SUPPRESS)
    p.add_argument("--timeout", type=float, default=3600.0, help="wall-clock budget, s")
    p.add_argument("--quiet", dest="progress", action="store_false", help="no progress lines")
    args = p.parse_args(argv)
    if args.days <= 0 or args.ident_steps < 1:
        p.error("--days and --ident-steps must be positive")
    if Path(args.out).exists() and any(Path(args.out).iterdir()):
        p.error(f"--out {args.out}: exists and is not empty")
    return args


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = parse_args(argv)
    for var in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID"):
        if not os.environ.get(var):
            print(f"soak: {var} is not set (run scripts/soak.sh)", file=sys.stderr)
            return 2
    driver = Driver(args)
    try:
        wall = driver.run()
    except DomainBusy as exc:
        print(f"soak: {exc}", file=sys.stderr)
        return 3
    except Exception as exc:  # noqa: BLE001 - reported, processes stopped below
        print(f"soak: run failed: {exc}", file=sys.stderr)
        return 1
    finally:
        driver.shutdown()
    result = check(driver, wall)
    (driver.out / "soak.json").write_text(json.dumps(result, indent=2) + "\n")
    for line in summary_lines(result):
        print(line, flush=True)
    print(f"soak: result in {driver.out / 'soak.json'}")
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
