# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Middleware: how close the ROS 2 lockstep loop comes to what rclpy and DDS can do.

Measured in the same run, once per repetition, one after the other:

The limit: ping-pong
    Two processes (``python -m bench.middleware ping|pong``), one node each under a
    SingleThreadedExecutor spun with ``spin_once`` as the loop's nodes spin, reliable volatile
    keep-last QoS of the loop's depth, loopback discovery. ``ping`` publishes message i,
    ``pong`` answers it from its subscription callback, ``ping`` publishes i + 1 from its own
    callback. Three variants, one after the other in the same pair of processes: ``float64``
    (std_msgs/Float64 each way), ``typed`` (the loop's sizes: a deepc_ros_interfaces Forecast
    of 48 x 2 values one way, a HeatingCommand back) and ``controlled``: the typed exchange with
    the controller's real step in ``pong``'s callback (an OP DeePC ClosedLoopController,
    identified before the exchange on a BuildingPlant of its own, steps on that plant's
    measurement and the forecast it decodes from the message with the controller node's
    ``forecast_of_message``; ``ping`` sends the generated weather's forecast of each step and
    ``pong`` answers with the input, once per step): the fastest a two-process lockstep loop
    with one message each way and no recorder could go. The messages are built once; only
    their index (and in ``controlled`` the forecast) changes. Each process times the same
    ``round_trips`` round trips after a warm-up of ``WARMUP`` with its own clocks
    (``perf_counter``; ``process_time``: the CPU of all its threads, what /proc's utime +
    stime count): round trips/s and CPU ms per round trip.
The loop
    The single-zone lockstep loop as ``bench/procs.py`` starts it (controller with the schedule
    arx, op, bl, iv, one method per closed-loop day; plant; with the recorder, the plant waits
    for it), each node ``python -m <module>`` with the tree's ``config/*.yaml``, without and
    with the recorder. Steps/s and CPU are taken over a window inside the closed loop: from the
    controller's first method switch (the log line ``method op from step K`` with its
    wall-clock time, at the start of step K, after the first closed-loop day: start-up,
    identification and the one-off build of the QPs are before it) to the end of the plant's
    loop (the time its summary line appears, seen within 10 ms, less the ``... s until
    acknowledged`` it states), i.e. ``n_steps - K`` steps. The CPU of every process (/proc
    utime + stime) is sampled every 10 ms and interpolated at the window's ends; the sampling
    thread's own CPU is reported too. With the recorder the rate is also taken from the bag (the
    DDS source timestamps of /clock of step K and of the last heating_power) as a cross-check.
Ratios (per repetition, then summarised)
    Loop steps/s over ping-pong round trips/s; each process's CPU per step over the ping-pong
    CPU per round trip of its counterpart (plant: ``ping``, which starts each exchange;
    controller: ``pong``, which answers).
Baseline (``--baseline-ref REF``)
    The same loop from another commit of this repository, checked out with ``git worktree add
    --detach`` into a temporary folder and run from there (``PYTHONPATH`` and working directory
    the checkout, its own ``config/``, the same venv; checked to import its own ``deepc_ros``),
    in the same repetitions; removed at the end. A commit whose loop fails is reported with its
    error instead of figures.
Profile (``--profile DIR``)
    One more loop with the recorder, controller and plant under cProfile
    (``python -m bench.middleware profile DIR/<node>.prof <module> ...``, timed by the main
    thread's CPU time); the top 25 functions by cumulative and by own time into
    ``DIR/<node>_cumulative.txt`` and ``DIR/<node>_tottime.txt``. Not part of the figures.

Every rclpy process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of
its own from 101..232 (:func:`domain_id`), a range the tests (1..100) never use, so that the
section can run beside them.
"""
from __future__ import annotations

import argparse
import json
import os
import pstats
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from tools.process import CLK_TCK, ROOT, Process, proc_cpu_s, ros_env

from .common import over_runs, ratio

VARIANTS = ("float64", "typed", "controlled")
#: The ping-pong variant the loop is judged against (the bare middleware round trip).
REFERENCE_VARIANT = "float64"
FORECAST_ROWS = 48  # the controller's tf: the loop's forecast is 48 x 2 values
WARMUP = 200  # round trips before the timed ones
SCHEDULE = "arx,op,bl,iv"
LOG_FORMAT = "[{severity}] [{time}] [{name}]: {message}"
SAMPLE_S = 0.01
PROFILE_TOP = 25
_SWITCH_RE = re.compile(
    r"^\[INFO\] \[(\d+\.\d+)\] \[controller\]: method (\w+) from step (\d+)", re.M)
_PLANT_RE = re.compile(
    r"finished (\d+) of (\d+) steps \(lockstep\), held (\d+).*?latency ms median ([\d.]+)"
    r".*?([\d.]+) s loop, ([\d.]+) s until acknowledged")
_NODES = {"plant": "deepc_ros.nodes.plant_node",
          "controller": "deepc_ros.nodes.controller_node",
          "recorder": "deepc_ros.nodes.recorder_node"}


def domain_id() -> int:
    """A random ROS domain id from 101..232 (the tests use 1..100).

    Returns
    -------
    int
        The domain id.
    """
    return random.randint(101, 232)


# --------------------------------------------------------------------------------------------
# The ping-pong processes (run as ``python -m bench.middleware ping|pong``)
# --------------------------------------------------------------------------------------------

def _messages(variant: str) -> Tuple[Any, Any, Callable[[Any, int], None], Callable[[Any], int]]:
    """(ping message, pong message, set index, get index) of a variant.

    The messages are built once and only their index changes, so that a round trip costs the
    middleware's work alone.
    """
    if variant == "float64":
        from std_msgs.msg import Float64

        def put(msg: Any, i: int) -> None:
            msg.data = float(i)
        return Float64(), Float64(), put, lambda msg: int(msg.data)
    if variant in ("typed", "controlled"):
        from deepc_ros_interfaces.msg import Forecast, HeatingCommand

        ping = Forecast(step_s=600.0, ambient_degc=[0.5 * j for j in range(FORECAST_ROWS)],
                        solar_w_m2=[10.0 * j for j in range(FORECAST_ROWS)])
        pong = HeatingCommand(power_w=300.0)

        def put(msg: Any, i: int) -> None:
            if hasattr(msg, "first_step"):
                msg.first_step = i
            else:
                msg.step = i

        def get(msg: Any) -> int:
            return int(msg.first_step if hasattr(msg, "first_step") else msg.step)
        return ping, pong, put, get
    raise ValueError(f"unknown variant {variant!r}: expected one of {VARIANTS}")


def _first_exchanged_step() -> int:
    """The plant step of exchange 0 in ``controlled``.

    The identification and one step more (the step that builds the model) run in ``pong``
    before the exchange.
    """
    from deepc_ros.control.settings import ControllerConfig

    return ControllerConfig().ident_steps + 1


def _weather(n: int) -> np.ndarray:
    """Ambient and solar of the default generated weather for ``n`` exchanges and a horizon."""
    from deepc_ros.control.settings import ControllerConfig
    from deepc_ros.config import PlantConfig
    from deepc_ros.sim.building import BuildingPlant

    k0 = _first_exchanged_step()
    return BuildingPlant(PlantConfig(), k0 + n, horizon=ControllerConfig().tf).w[k0:, :2]


def _forecasting(put: Callable[[Any, int], None], last: int) -> Callable[[Any, int], None]:
    """``put`` that also writes the forecast of exchange i into the Forecast (``controlled``)."""
    from deepc_ros.control.settings import ControllerConfig

    tf = ControllerConfig().tf
    w = _weather(last + 1)

    def put_forecast(msg: Any, i: int) -> None:
        put(msg, i)
        if hasattr(msg, "ambient_degc"):
            msg.ambient_degc, msg.solar_w_m2 = w[i:i + tf, 0], w[i:i + tf, 1]
    return put_forecast


def _controlling(last: int) -> Callable[[int, Any], float]:
    """The controller's step on its own plant, for exchange i and its Forecast (``controlled``).

    The controller (OP DeePC, the default config) is identified before the exchange, on the
    plant's first steps with the plant's own forecasts; exchange i is then the closed-loop step
    ``_first_exchanged_step() + i``, with the forecast of the message.
    """
    from deepc_ros.control.settings import ControllerConfig
    from deepc_ros.config import PlantConfig
    from deepc_ros.control.controller import ClosedLoopController
    from deepc_ros.control.faults import forecast_of_message
    from deepc_ros.sim.building import BuildingPlant

    cfg = replace(ControllerConfig(), method="op")
    ctrl = ClosedLoopController(cfg)
    k0 = _first_exchanged_step()
    plant = BuildingPlant(PlantConfig(), k0 + last + 1, horizon=cfg.tf)
    for k in range(k0):
        obs = plant.observe()
        plant.step(ctrl.step(k, obs.y_measured, obs.forecast))
    assert ctrl.phase == "control", ctrl.phase

    done: Dict[str, Any] = {"i": -1, "u": 0.0}

    def control(i: int, msg: Any) -> float:
        # ping sends a ping of the warm-up again when its answer is late: the step is not run
        # twice (the plant would run ahead of the exchange), its input is sent again
        if i == done["i"]:
            return done["u"]
        if i != done["i"] + 1:
            raise ValueError(f"controlled ping-pong: exchange {i} after {done['i']}")
        _, forecast, problem = forecast_of_message(msg, cfg.tf)
        if problem is not None:
            raise ValueError(f"controlled ping-pong: forecast of exchange {i}: {problem}")
        u = ctrl.step(k0 + i, plant.observe().y_measured, forecast)
        plant.step(u)
        done["i"], done["u"] = i, u
        return u
    return control


def _qos() -> Any:
    """Reliable, volatile, keep-last of the loop's depth (what the loop's topics use)."""
    from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile,
                           QoSReliabilityPolicy)

    from deepc_ros.ros import wire
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=wire.LOOP_QOS_DEPTH,
                      reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)


def _ping(variants: Sequence[str], round_trips: int, timeout_s: float) -> Dict[str, Any]:
    """Start every exchange, one variant after the other; the timed window of each."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node("mw_ping")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    out: Dict[str, Any] = {}
    deadline = time.monotonic() + timeout_s
    last = WARMUP + round_trips
    try:
        for variant in variants:
            ping, pong, put, get = _messages(variant)
            if variant == "controlled":
                put = _forecasting(put, last)
            pub = node.create_publisher(type(ping), f"mw_ping_{variant}", _qos())
            state: Dict[str, Any] = {"expect": 0, "done": False}

            def on_pong(msg: Any, pub=pub, ping=ping, put=put, get=get, state=state) -> None:
                i = get(msg)
                if i != state["expect"]:
                    return  # an answer to a ping sent again during start-up
                if i == WARMUP:
                    state["t0"], state["c0"] = time.perf_counter(), time.process_time()
                elif i == last:
                    state["t1"], state["c1"] = time.perf_counter(), time.process_time()
                    state["done"] = True
                    return
                state["expect"] = i + 1
                put(ping, i + 1)
                pub.publish(ping)

            sub = node.create_subscription(type(pong), f"mw_pong_{variant}", on_pong, _qos())
            while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{variant}: pong not matched")
                executor.spin_once(timeout_sec=0.05)
            end = time.monotonic() + 0.3  # the remote end matches ours about as we see it
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            put(ping, 0)
            pub.publish(ping)
            sent_at, sent = time.monotonic(), 0
            while not state["done"]:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{variant}: {state['expect']} of {last} round trips")
                executor.spin_once(timeout_sec=0.05)
                # Discovery may still be completing: a ping of the warm-up unanswered for 1 s is
                # sent again (pong answers every ping; ping ignores the extra answer).
                if state["expect"] != sent:
                    sent_at, sent = time.monotonic(), state["expect"]
                elif state["expect"] < WARMUP and time.monotonic() - sent_at > 1.0:
                    pub.publish(ping)
                    sent_at = time.monotonic()
            out[variant] = {"wall_s": state["t1"] - state["t0"], "cpu_s": state["c1"] - state["c0"]}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return out


def _pong(variants: Sequence[str], round_trips: int, timeout_s: float) -> Dict[str, Any]:
    """Answer every ping from the subscription callback; the CPU of each variant's window."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node("mw_pong")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    states: Dict[str, Dict[str, Any]] = {}
    pubs = []
    last = WARMUP + round_trips
    for variant in variants:
        ping, pong, put, get = _messages(variant)
        pub = node.create_publisher(type(pong), f"mw_pong_{variant}", _qos())
        pubs.append(pub)
        state: Dict[str, Any] = {"done": False}
        states[variant] = state
        control = _controlling(last) if variant == "controlled" else None

        def on_ping(msg: Any, pub=pub, pong=pong, put=put, get=get, state=state,
                    control=control) -> None:
            i = get(msg)
            put(pong, i)
            if control is not None:
                pong.power_w = control(i, msg)
            pub.publish(pong)
            if i == WARMUP and "c0" not in state:
                state["t0"], state["c0"] = time.perf_counter(), time.process_time()
            elif i == last and not state["done"]:
                state["t1"], state["c1"] = time.perf_counter(), time.process_time()
                state["done"] = True

        node.create_subscription(type(ping), f"mw_ping_{variant}", on_ping, _qos())
    deadline = time.monotonic() + timeout_s
    try:
        while not all(s["done"] for s in states.values()):
            if time.monotonic() > deadline:
                raise TimeoutError("pong: not every variant finished")
            executor.spin_once(timeout_sec=0.05)
        for pub in pubs:  # the last answers reach ping before this process goes
            pub.wait_for_all_acked(Duration(seconds=5))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return {v: {"wall_s": s["t1"] - s["t0"], "cpu_s": s["c1"] - s["c0"]}
            for v, s in states.items()}


def _profile(out: str, module: str, args: Sequence[str]) -> int:
    """Run ``python -m MODULE ARGS`` under cProfile, timed by the main thread's CPU time.

    CPU time (``time.thread_time``), not wall time: a node spends most of its wall time in
    rcl's wait, which costs no CPU; the middleware's own threads are not in it. The profile is
    written to ``out`` when the module exits.

    Parameters
    ----------
    out : str
        The profile's file (``pstats`` format).
    module : str
        The module to run as ``__main__``.
    args : sequence of str
        Its command line.

    Returns
    -------
    int
        The module's exit code.
    """
    import cProfile
    import runpy

    sys.argv = [module, *args]
    prof = cProfile.Profile(time.thread_time)
    code: Any = 0
    prof.enable()
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        code = exc.code
    finally:
        prof.disable()
        prof.dump_stats(out)
    return code if isinstance(code, int) else int(code is not None)


def _main(argv: Optional[List[str]] = None) -> int:
    """``ping|pong [--variants A,B] [--round-trips N]``, or ``profile OUT MODULE ARGS...``."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["profile"]:
        return _profile(argv[1], argv[2], argv[3:])
    p = argparse.ArgumentParser(prog="python -m bench.middleware",
                                description="one side of the ping-pong (bench/middleware.py), "
                                            "or 'profile OUT MODULE ARGS...': a node under "
                                            "cProfile")
    p.add_argument("role", choices=("ping", "pong"))
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--round-trips", type=int, default=2000)
    p.add_argument("--timeout", type=float, default=300.0)
    a = p.parse_args(argv)
    variants = [v for v in a.variants.split(",") if v]
    run = _ping if a.role == "ping" else _pong
    print(json.dumps(run(variants, a.round_trips, a.timeout)), flush=True)
    return 0


# --------------------------------------------------------------------------------------------
# The harness side
# --------------------------------------------------------------------------------------------

@dataclass
class Tree:
    """A source tree the loop's nodes run from: this repository, or a checkout of a commit.

    Attributes
    ----------
    root : Path
        The tree's root (its ``deepc_ros`` and ``config``).
    label : str
        Its name in the results (``this tree``, or the revision asked for).
    commit : str
        Its commit, short (``+modified`` for a working tree that differs from it).
    """

    root: Path
    label: str
    commit: str

    def env(self, domain: int) -> Dict[str, str]:
        """The environment of its rclpy processes.

        Parameters
        ----------
        domain : int
            Their ROS domain id.

        Returns
        -------
        dict
            :func:`tools.process.ros_env` with ``PYTHONPATH`` = the tree and log lines stamped
            with the wall-clock time (the window's start is read from one).
        """
        env = ros_env(domain)
        env["PYTHONPATH"] = str(self.root)
        env["RCUTILS_CONSOLE_OUTPUT_FORMAT"] = LOG_FORMAT
        return env


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=str(ROOT), capture_output=True, text=True,
                          check=True).stdout.strip()


def this_tree() -> Tree:
    """This repository's working tree, with whatever is modified in it.

    Returns
    -------
    Tree
        Its root, the label ``this tree`` and ``HEAD``'s commit (``+modified`` when tracked
        files differ from it).
    """
    try:
        commit = _git("rev-parse", "--short", "HEAD")
        if _git("status", "--porcelain", "--untracked-files=no"):
            commit += "+modified"
    except (OSError, subprocess.CalledProcessError):
        commit = "?"
    return Tree(ROOT, "this tree", commit)


@contextmanager
def checkout(ref: str) -> Iterator[Tree]:
    """Another commit of this repository in a temporary worktree, removed afterwards.

    Parameters
    ----------
    ref : str
        A git revision (commit, tag, branch).

    Yields
    ------
    Tree
        The checkout.

    Raises
    ------
    RuntimeError
        If this venv's Python does not import the checkout's ``deepc_ros`` from it.
    """
    commit = _git("rev-parse", "--short", f"{ref}^{{commit}}")
    tmp = Path(tempfile.mkdtemp(prefix="deepc-bench-ref-"))
    path = tmp / "tree"
    _git("worktree", "add", "--detach", "--quiet", str(path), commit)
    try:
        tree = Tree(path, ref, commit)
        found = subprocess.run(
            [sys.executable, "-c", "import deepc_ros; print(deepc_ros.__file__)"],
            env=tree.env(domain_id()), cwd=str(path), capture_output=True,
            text=True).stdout.strip()
        if not found.startswith(str(path)):
            raise RuntimeError(f"{ref}: deepc_ros imported from {found or '?'}, not from {path}")
        yield tree
    finally:
        try:
            _git("worktree", "remove", "--force", str(path))
        except subprocess.CalledProcessError:
            pass
        shutil.rmtree(tmp, ignore_errors=True)


def pingpong_once(round_trips: int, tmp: Path) -> Dict[str, Any]:
    """One pair of ping-pong processes, every variant.

    Parameters
    ----------
    round_trips : int
        Timed round trips per variant.
    tmp : Path
        Folder for the processes' logs.

    Returns
    -------
    dict
        Per variant: round_trips_per_s and the CPU ms per round trip of ping, pong and both.
    """
    env = Tree(ROOT, "", "").env(domain_id())
    args = ["--variants", ",".join(VARIANTS), "--round-trips", str(round_trips)]
    procs: Dict[str, Process] = {}
    try:
        for role in ("pong", "ping"):
            procs[role] = Process([sys.executable, "-m", "bench.middleware", role, *args],
                                  env=env, name=f"mw_{role}", log_dir=tmp, cwd=ROOT)
        budget = 120.0 + round_trips * len(VARIANTS) * 0.02
        codes = {role: procs[role].reap(budget) for role in ("ping", "pong")}
    finally:
        for p in procs.values():
            p.kill()
    if any(codes.values()):
        raise RuntimeError(f"ping-pong exited {codes}: {procs['ping'].stderr[-1500:]} "
                           f"{procs['pong'].stderr[-1500:]}")
    side = {role: json.loads(procs[role].stdout.strip().splitlines()[-1])
            for role in ("ping", "pong")}
    out: Dict[str, Any] = {}
    for v in VARIANTS:
        ping_ms = 1e3 * side["ping"][v]["cpu_s"] / round_trips
        pong_ms = 1e3 * side["pong"][v]["cpu_s"] / round_trips
        out[v] = {"round_trips_per_s": round_trips / side["ping"][v]["wall_s"],
                  "ping_cpu_ms_per_rt": ping_ms, "pong_cpu_ms_per_rt": pong_ms,
                  "total_cpu_ms_per_rt": ping_ms + pong_ms}
    return out


class _Watch(threading.Thread):
    """The loop's processes' CPU (and its own) every 10 ms, and when the plant's summary appears.

    Each process's ``/proc/<pid>/stat`` stays open and is read again with ``pread``: a fifth of
    the cost of opening it each time, so that the watcher itself costs little CPU.
    """

    def __init__(self, line_file: Path) -> None:
        super().__init__(daemon=True)
        self.line_file = line_file
        self.line_at: Optional[float] = None
        self.procs: Dict[str, Process] = {}
        self.fds: Dict[str, int] = {}
        self.samples: Dict[str, List[Tuple[float, float]]] = {"watcher": []}
        self._halt = threading.Event()
        self._lock = threading.Lock()

    def add(self, name: str, proc: Process) -> Process:
        with self._lock:
            self.procs[name] = proc
            self.samples[name] = []
            self.fds[name] = os.open(f"/proc/{proc.pid}/stat", os.O_RDONLY)
        return proc

    def run(self) -> None:
        while not self._halt.is_set():
            now = time.time()
            if self.line_at is None:
                try:
                    if self.line_file.stat().st_size > 0:
                        self.line_at = now
                except OSError:
                    pass  # the plant has not started yet
            with self._lock:
                for name, proc in self.procs.items():
                    if proc.returncode is None:
                        try:
                            raw = os.pread(self.fds[name], 1024, 0)
                            fields = raw[raw.rindex(b")") + 2:].split()  # utime, stime: 11, 12
                            cpu = (int(fields[11]) + int(fields[12])) / CLK_TCK
                            self.samples[name].append((time.time(), cpu))
                        except (OSError, ValueError, IndexError):
                            pass  # it has just exited
            self.samples["watcher"].append((time.time(), time.thread_time()))
            self._halt.wait(SAMPLE_S)

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=2.0)
        with self._lock:
            for fd in self.fds.values():
                os.close(fd)
            self.fds.clear()

    def cpu(self, name: str, t0: float, t1: float) -> float:
        """CPU s of ``name`` (a process, or ``watcher``) over wall times [t0, t1], interpolated."""
        s = self.samples[name]
        if len(s) < 2 or not s[0][0] <= t0 < t1 <= s[-1][0]:
            raise RuntimeError(f"{name}: no CPU samples around the window {t0:.3f}..{t1:.3f}")
        times, cpu = [x[0] for x in s], [x[1] for x in s]
        return float(np.interp(t1, times, cpu) - np.interp(t0, times, cpu))


def _settle(procs: Sequence[Process], quiet_s: float = 0.5, idle_cpus: float = 0.15,
            timeout: float = 120.0) -> None:
    """Wait until every started node is idle (its start-up is over; it waits for the others)."""
    deadline = time.monotonic() + timeout
    last = [proc_cpu_s(p.pid) for p in procs]
    while time.monotonic() < deadline:
        time.sleep(quiet_s)
        for p in procs:
            if not p.alive():
                raise RuntimeError(f"{p.name} exited {p.returncode} during start-up: "
                                   f"{p.stderr[-1500:]}")
        now = [proc_cpu_s(p.pid) for p in procs]
        if all(b - a < idle_cpus * quiet_s for a, b in zip(last, now)):
            return
        last = now


def _node_argv(tree: Tree, node: str, ros_args: Sequence[str],
               profile: Optional[Path]) -> List[str]:
    """``python -m MODULE --ros-args --params-file CONFIG ...``, or under :func:`_profile`."""
    run = ["-m", "bench.middleware", "profile", str(profile)] if profile is not None else ["-m"]
    return [sys.executable, *run, _NODES[node], "--ros-args", "--params-file",
            str(tree.root / "config" / f"{node}.yaml"), *ros_args]


def _bag_rate(bag: Path, k0: int, n_steps: int) -> float:
    """Steps/s from the bag's DDS source timestamps: /clock of step k0 to the last command.

    The /clock messages in the order they were published: the k-th is step k's.
    """
    from deepc_ros.bags.bagfile import BagReader

    clocks: List[int] = []
    last = 0
    for m in BagReader(bag, warn=False).messages(["/clock", "/heating_power"]):
        if m.topic == "/clock":
            clocks.append(m.publish_time_ns)
        else:
            last = max(last, m.publish_time_ns)
    clocks.sort()
    if len(clocks) != n_steps or last <= clocks[k0]:
        raise RuntimeError(f"bag: {len(clocks)} of {n_steps} /clock messages")
    return (n_steps - k0) / ((last - clocks[k0]) / 1e9)


def loop_once(tree: Tree, ident: int, closed: int, recorder: bool, tmp: Path,
              profile: Optional[Path] = None) -> Dict[str, Any]:
    """One single-zone lockstep loop: controller, plant and, optionally, the recorder.

    Parameters
    ----------
    tree : Tree
        Where the nodes come from.
    ident, closed : int
        Identification steps and closed-loop steps (``closed`` > 144: the window starts at
        the first method switch, one closed-loop day in).
    recorder : bool
        With the recorder (the plant waits for it, as in ``bench/procs.py``).
    tmp : Path
        Folder for the logs and the bag.
    profile : Path, optional
        Run controller and plant under :func:`_profile`, writing ``<profile>/<node>.prof``;
        nothing is measured then.

    Returns
    -------
    dict
        steps (in the window), steps_per_s, window_s, cpu_ms_per_step per process and
        ``total``, the plant's held steps, loop s and latency median, the watcher's CPU per
        step and, with the recorder, steps_per_s_bag (or bag_note, why not); {} when profiled.

    Raises
    ------
    RuntimeError
        If a node fails, the plant does not finish, or a line the window is read from is
        missing.
    """
    n_steps = ident + closed
    env = tree.env(domain_id())
    bag = tmp / "bag"
    names = (["recorder"] if recorder else []) + ["controller", "plant"]
    watch = _Watch(tmp / "plant.stdout")
    procs: Dict[str, Process] = {}

    def start(node: str, ros_args: List[str]) -> Process:
        prof = profile / f"{node}.prof" if profile is not None and node != "recorder" else None
        proc = Process(_node_argv(tree, node, ros_args, prof), env=env, name=node, log_dir=tmp,
                       cwd=tree.root)
        procs[node] = watch.add(node, proc)
        return proc

    watch.start()
    try:
        if recorder:
            start("recorder", ["-p", f"out:={bag}"])
        start("controller", ["-p", f"ident_steps:={ident}",
                             "-p", f"method:={SCHEDULE.split(',')[0]}",
                             "-p", f"schedule:={SCHEDULE}"])
        _settle(list(procs.values()))
        plant_args = ["-p", f"n_steps:={n_steps}", "-p", "command_timeout:=30.0"]
        if recorder:
            plant_args += ["-p", "wait_for_nodes:=[recorder]"]
        plant = start("plant", plant_args)
        code = plant.reap(300.0 + n_steps * 0.2 * (3 if profile else 1))
        if code != 0:
            raise RuntimeError(f"{tree.label}: plant exited {code}: {plant.stderr[-2000:]}")
        for node in ("controller", "recorder"):
            if node in procs:
                code = procs[node].stop(signal.SIGINT, timeout=90.0)
                if code != 0:
                    raise RuntimeError(f"{tree.label}: {node} exited {code}: "
                                       f"{procs[node].stderr[-2000:]}")
    finally:
        watch.stop()
        for p in procs.values():
            p.kill()
    if profile is not None:
        return {}
    m = _PLANT_RE.search(plant.stdout)
    switch = _SWITCH_RE.search(procs["controller"].stderr)
    if not m or not switch or watch.line_at is None:
        raise RuntimeError(f"{tree.label}: no plant summary, or no method switch logged by the "
                           f"controller: {plant.stdout[-500:]} "
                           f"{procs['controller'].stderr[-500:]}")
    done, held, latency = int(m.group(1)), int(m.group(3)), float(m.group(4))
    loop_s, acked_s = float(m.group(5)), float(m.group(6))
    if done != n_steps:
        raise RuntimeError(f"{tree.label}: the plant finished {done} of {n_steps} steps")
    # The window: from the schedule's first method switch (the start of its step k0) to the end
    # of the plant's loop (when its summary appeared, less the wait for acknowledgements).
    k0 = int(switch.group(3))
    t0, t1 = float(switch.group(1)), watch.line_at - acked_s
    steps = n_steps - k0
    cpu = {name: 1e3 * watch.cpu(name, t0, t1) / steps for name in names}
    cpu["total"] = sum(cpu.values())
    out: Dict[str, Any] = {
        "steps": steps, "steps_per_s": steps / (t1 - t0), "window_s": t1 - t0,
        "cpu_ms_per_step": cpu, "held": held, "plant_loop_s": loop_s,
        "plant_latency_median_ms": latency,
        "watcher_cpu_ms_per_step": 1e3 * watch.cpu("watcher", t0, t1) / steps}
    if recorder:
        try:
            out["steps_per_s_bag"] = _bag_rate(bag, k0, n_steps)
        except Exception as exc:  # noqa: B902 - a bag this reader cannot read: no cross-check
            out["bag_note"] = f"no cross-check from the bag: {type(exc).__name__}: {exc}"[:300]
    return out


def _with_ratios(loop: Dict[str, Any], pp: Dict[str, Any]) -> Dict[str, Any]:
    """A loop's figures with its ratios to the ping-pong of the same repetition."""
    cpu = loop["cpu_ms_per_step"]
    loop["fraction_of_pingpong"] = {v: ratio(loop["steps_per_s"], pp[v]["round_trips_per_s"])
                                    for v in VARIANTS}
    loop["cpu_over_pingpong"] = {
        v: {"plant_over_ping": ratio(cpu["plant"], pp[v]["ping_cpu_ms_per_rt"]),
            "controller_over_pong": ratio(cpu["controller"], pp[v]["pong_cpu_ms_per_rt"]),
            "total_over_pingpong": ratio(cpu["total"], pp[v]["total_cpu_ms_per_rt"])}
        for v in VARIANTS}
    return loop


def profile_loop(tree: Tree, ident: int, closed: int, out: Path,
                 log: Callable[[str], None] = print) -> List[Path]:
    """Controller and plant of one loop with the recorder under cProfile; their top functions.

    Parameters
    ----------
    tree : Tree
        Where the nodes come from.
    ident, closed : int
        Identification and closed-loop steps.
    out : Path
        Folder for ``<node>.prof``, ``<node>_cumulative.txt`` and ``<node>_tottime.txt``.
    log : callable
        Progress messages.

    Returns
    -------
    list of Path
        The text files written.
    """
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="deepc-bench-mw-prof-") as tmp:
        loop_once(tree, ident, closed, True, Path(tmp), profile=out)
    written = []
    for node in ("controller", "plant"):
        for key, what in (("cumulative", "cumulative time"), ("tottime", "own time")):
            path = out / f"{node}_{key}.txt"
            with open(path, "w") as f:
                f.write(f"# {node}_node, {ident} identification + {closed} closed-loop steps "
                        f"with the recorder, {tree.label} ({tree.commit}): the top "
                        f"{PROFILE_TOP} functions by {what} (CPU time of the main thread, "
                        "start-up included)\n")
                stats = pstats.Stats(str(out / f"{node}.prof"), stream=f)
                stats.sort_stats(key).print_stats(PROFILE_TOP)
            written.append(path)
    log(f"  profile: {', '.join(p.name for p in written)} in {out}")
    return written


def _same_keys(runs: List[Dict[str, Any]], key: str) -> None:
    """Keep a loop figure only where every run has it (a bag one run could not read)."""
    for tree in runs[0]["loops"]:
        for layout in runs[0]["loops"][tree]:
            loops = [r["loops"][tree][layout] for r in runs]
            if not all(key in lp for lp in loops):
                for lp in loops:
                    lp.pop(key, None)


def middleware_section(reps: int, round_trips: int, ident: int, closed: int,
                       baseline_ref: Optional[str] = None, profile_dir: Optional[str] = None,
                       log: Callable[[str], None] = print) -> Dict[str, Any]:
    """The section: per repetition the ping-pong, then each tree's loop without and with recorder.

    Parameters
    ----------
    reps : int
        Repetitions.
    round_trips : int
        Timed round trips of each ping-pong variant.
    ident, closed : int
        Identification and closed-loop steps of every loop.
    baseline_ref : str, optional
        A git revision whose loop is measured too, in the same repetitions.
    profile_dir : str, optional
        Folder for the cProfile output of one more loop of this tree (:func:`profile_loop`).
    log : callable
        Progress messages.

    Returns
    -------
    dict
        ``pingpong`` (per variant), ``loops`` (``current`` and ``baseline``, each
        ``no_recorder`` and ``recorder``, each loop with its ratios to the ping-pong of its
        repetition), every figure summarised over the repetitions; ``trees`` (label, commit,
        and a baseline's error if it could not run) and how it was run.
    """
    trees = [("current", this_tree())]
    out: Dict[str, Any] = {
        "round_trips": round_trips, "ident_steps": ident, "closed_loop_steps": closed,
        "schedule": SCHEDULE, "reference_variant": REFERENCE_VARIANT,
        "trees": {"current": {"label": trees[0][1].label, "commit": trees[0][1].commit}}}
    runs: List[Dict[str, Any]] = []
    notes: List[str] = []

    def loop(tree: Tree, rec: bool, folder: Path) -> Dict[str, Any]:
        folder.mkdir()
        figs = loop_once(tree, ident, closed, rec, folder)
        if "bag_note" in figs:
            notes.append(f"{tree.label}: {figs.pop('bag_note')}")
        log(f"    {tree.label}, {'with' if rec else 'without'} recorder: "
            f"{figs['steps_per_s']:.0f} steps/s, CPU ms/step "
            + ", ".join(f"{k} {v:.2f}" for k, v in figs["cpu_ms_per_step"].items()))
        return figs

    with _maybe_checkout(baseline_ref) as base:
        if base is not None:
            trees.append(("baseline", base))
            out["trees"]["baseline"] = {"label": base.label, "commit": base.commit}
        for rep in range(reps):
            with tempfile.TemporaryDirectory(prefix="deepc-bench-mw-") as tmp_s:
                tmp = Path(tmp_s)
                (tmp / "pingpong").mkdir()
                pp = pingpong_once(round_trips, tmp / "pingpong")
                run: Dict[str, Any] = {"pingpong": pp, "loops": {}}
                log(f"  middleware rep {rep + 1}/{reps}: ping-pong "
                    + ", ".join(f"{v} {pp[v]['round_trips_per_s']:.0f} rt/s" for v in VARIANTS))
                for key, tree in list(trees):
                    try:
                        run["loops"][key] = {
                            name: _with_ratios(loop(tree, rec, tmp / f"{key}-{name}"), pp)
                            for name, rec in (("no_recorder", False), ("recorder", True))}
                    except Exception as exc:  # noqa: B902 - a baseline that fails is reported
                        if key != "baseline":
                            raise
                        # A commit whose loop cannot run here: its error instead of figures.
                        error = f"{type(exc).__name__}: {exc}"[:2000]
                        out["trees"]["baseline"]["error"] = error
                        log(f"    {tree.label}: failed: {error[:300]}")
                        trees.remove((key, tree))
                        for r in runs:
                            r["loops"].pop(key, None)
                runs.append(run)
        _same_keys(runs, "steps_per_s_bag")
        out.update(over_runs(runs))
        if notes:
            out["notes"] = sorted(set(notes))
        if profile_dir:
            profile_loop(trees[0][1], ident, closed, Path(profile_dir).resolve(), log=log)
    return out


@contextmanager
def _maybe_checkout(ref: Optional[str]) -> Iterator[Optional[Tree]]:
    """:func:`checkout` of ``ref``, or None without one."""
    if not ref:
        yield None
        return
    with checkout(ref) as tree:
        yield tree


if __name__ == "__main__":
    sys.exit(_main())
