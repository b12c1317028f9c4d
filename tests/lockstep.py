# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""One lockstep run of the three nodes, recorded once per test session (see conftest.py).

Recorder, controller and plant as separate processes: 300 identification steps + one day with
OP. A second recorder (``recorder_killed``) records the same run in 256 KiB chunks without a timed
flush and is SIGKILLed at the end: a real killed-recorder bag whose last, unfinished chunk (up
to a few dozen closed-loop steps) is lost.
"""
from __future__ import annotations

import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import List

from rosutil import NodeProcess, fresh_domain_id, ros_env, start_recorder

from deepc_ros.config import STEPS_PER_DAY

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
IDENT = 300
DAYS = 1
N_STEPS = IDENT + DAYS * STEPS_PER_DAY
METHOD = "op"
RUN_BUDGET_S = 50.0
KILLED_RECORDER = "recorder_killed"


def controller_args(*extra: str) -> List[str]:
    return ["--params-file", str(CONFIG / "controller.yaml"), *extra]


def plant_args(*extra: str) -> List[str]:
    return ["--params-file", str(CONFIG / "plant.yaml"), "-p", "command_timeout:=30.0",
            "-p", "startup_timeout:=30.0", *extra]


def wait_exit(proc: NodeProcess, budget_s: float) -> int:
    deadline = time.monotonic() + budget_s
    while proc.proc.poll() is None:
        assert time.monotonic() < deadline, f"{proc.proc.args} still running after {budget_s} s"
        time.sleep(0.05)
    return proc.proc.returncode


@dataclass
class LockstepRun:
    bag: Path
    plant_out: str
    controller_out: str
    recorder_err: str
    seconds: float
    controller_err: str = ""
    killed_bag: Path = Path()


def record_lockstep_run(tmp: Path) -> LockstepRun:
    env = ros_env(fresh_domain_id())
    bag = tmp / "bag"
    killed_bag = tmp / "killed_bag"
    killed_logs = tmp / "killed_logs"
    killed_logs.mkdir()
    started = time.monotonic()
    with start_recorder(bag, None, env, tmp, ["--params-file", str(CONFIG / "recorder.yaml")]) \
            as recorder, \
            start_recorder(killed_bag, None, env, killed_logs,
                           ["-r", f"__node:={KILLED_RECORDER}", "-p", "chunk_size:=262144",
                            "-p", "flush_interval:=3600.0"]) as killed, \
            NodeProcess("deepc_ros.nodes.controller_node",
                        controller_args("-p", f"ident_steps:={IDENT}", "-p", f"method:={METHOD}"),
                        env, tmp, timeout=RUN_BUDGET_S) as controller, \
            NodeProcess("deepc_ros.nodes.plant_node",
                        plant_args("-p", f"n_steps:={N_STEPS}",
                                   "-p", f"wait_for_nodes:=[recorder,{KILLED_RECORDER}]"),
                        env, tmp, timeout=RUN_BUDGET_S) as plant:
        assert wait_exit(plant, RUN_BUDGET_S) == 0, plant.stderr
        assert controller.stop(signal.SIGINT, timeout=15) == 0, controller.stderr
        killed.proc.send_signal(signal.SIGKILL)  # after the controller: it waits for its acks
        killed.proc.wait(timeout=10)
        assert recorder.stop(signal.SIGINT, timeout=15) == 0, recorder.stderr
        return LockstepRun(bag, plant.stdout_path.read_text(),
                           controller.stdout_path.read_text(), recorder.stderr,
                           time.monotonic() - started, controller.stderr, killed_bag)
