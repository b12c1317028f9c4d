# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
r"""A lockstep loop flooded with foreign heating commands: it completes, and kpi counts its holds.

A foreign node (tests/flooder.py) sends ``RATE`` HeatingCommands per second for the step the
plant shows, stamped right and in range: only the publisher tells them from the controller's.
The plant rejects every one, but they share its command subscription's keep-last queue
(``qos_depth``) with the controller's command. Whether a step is held depends on the plant
keeping up with the flood (docs/failure_behaviour.md, "Limits worth knowing"), so the test
asserts what holds whatever the load: the run completes, only foreign commands are rejected,
no step is driven by a foreign command, and the plant's held count is the bag's. It prints the
figures (held steps, loop time, the command's latency, the commands the plant took per second).

Run as a script to measure a flood of another size::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python tests/test_flood.py \
        --rate 2000 --steps 40 --timeout 10
"""
from __future__ import annotations

import argparse
import contextlib
import re
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

_TESTS = Path(__file__).resolve().parent
if str(_TESTS) not in sys.path:  # run as a script
    sys.path.insert(0, str(_TESTS))

from lockstep import CONFIG, controller_args, wait_exit  # noqa: E402
from rosutil import NodeProcess, Process, fresh_domain_id, ros_env, start_recorder  # noqa: E402

from deepc_ros.bags import recorded  # noqa: E402
from deepc_ros.ros import wire  # noqa: E402

FLOODER = _TESTS / "flooder.py"
IDENT = 221  # the controller identifies over the whole run: its own answers take milliseconds
RATE, STEPS, TIMEOUT_S = 2000.0, 30, 2.0
BUDGET_S = 900.0


def flooded_run(tmp: Path, rate: float, n_steps: int, timeout_s: float,
                topics: List[str], domain: Optional[int] = None) -> Dict[str, Any]:
    """Run recorder, controller, flooder and a lockstep plant; return what they reported.

    Parameters
    ----------
    tmp : Path
        Folder for the bag and the logs.
    rate : float
        Flood messages per second, in all (0: no flooder).
    n_steps : int
        The plant's steps.
    timeout_s : float
        The plant's ``command_timeout``.
    topics : list of str
        The flooded topics (tests/flooder.py).
    domain : int, optional
        ROS_DOMAIN_ID (default: a fresh one).

    Returns
    -------
    dict
        ``plant``, ``controller`` (their summary lines), ``flooder`` (its line), ``held``
        (the plant's),
        ``run`` (the bag read by deepc_ros.bags.recorded), ``wall_s`` (plant start to exit).
    """
    env = ros_env(fresh_domain_id() if domain is None else domain)
    bag = tmp / "bag"
    with contextlib.ExitStack() as stack:
        recorder = stack.enter_context(start_recorder(
            bag, None, env, tmp, ["--params-file", str(CONFIG / "recorder.yaml")]))
        controller = stack.enter_context(NodeProcess(
            "deepc_ros.nodes.controller_node", controller_args("-p", f"ident_steps:={IDENT}"),
            env, tmp, timeout=BUDGET_S))
        flooder = None
        if rate > 0:
            flooder = stack.enter_context(Process(
                [sys.executable, str(FLOODER), str(rate), *topics], env=env, name="flooder",
                log_dir=tmp, budget_s=BUDGET_S))
        started = time.monotonic()
        plant = stack.enter_context(NodeProcess(
            "deepc_ros.nodes.plant_node",
            ["--params-file", str(CONFIG / "plant.yaml"), "-p", f"n_steps:={n_steps}",
             "-p", f"command_timeout:={timeout_s}",
             "-p", f"wait_for_nodes:=[recorder{',flooder' if rate > 0 else ''}]"],
            env, tmp, timeout=BUDGET_S))
        assert wait_exit(plant, BUDGET_S) == 0, plant.stderr
        wall_s = time.monotonic() - started
        flooder_line = ""
        if flooder is not None:
            flooder.stop(signal.SIGINT, timeout=10)
            flooder_line = flooder.stdout_path.read_text().strip()
        assert controller.stop(signal.SIGINT, timeout=30) == 0, controller.stderr
        controller_line = controller.stdout_path.read_text().strip()
        assert recorder.stop(signal.SIGINT, timeout=120) == 0, recorder.stderr
        plant_line = plant.stdout_path.read_text().strip()
    m = re.search(rf"finished {n_steps} of {n_steps} steps \(lockstep\), held (\d+), ", plant_line)
    assert m, plant_line
    return {"plant": plant_line, "controller": controller_line, "flooder": flooder_line,
            "held": int(m.group(1)),
            "run": recorded.read_run(bag), "wall_s": wall_s}


def report(got: Dict[str, Any], n_steps: int) -> str:
    """Format the figures of a flooded run, one line each."""
    run = got["run"]
    lat = re.search(r"latency ms median ([\d.]+) p95 ([\d.]+) max ([\d.]+)", got["plant"])
    loop = re.search(r"([\d.]+) s loop", got["plant"])
    taken = re.search(r"foreign (\d+)", got["plant"])
    loop_s = float(loop.group(1)) if loop else float("nan")
    return "\n".join([
        f"held {got['held']} of {n_steps} steps (kpi, from {run.held_from}: "
        f"{sum(run.held.values())}); loop {loop_s:.1f} s, plant start to exit "
        f"{got['wall_s']:.1f} s",
        f"command latency ms median {lat.group(1)} p95 {lat.group(2)} max {lat.group(3)}"
        if lat else "command latency: none taken",
        f"foreign commands rejected {taken.group(1) if taken else 0} "
        f"({int(taken.group(1)) / loop_s if taken and loop_s > 0 else 0:.0f}/s over the loop)",
        got["flooder"] or "no flooder"])


def test_flooded_lockstep_completes_and_kpi_counts_the_plants_holds(tmp_path: Path) -> None:
    got = flooded_run(tmp_path, RATE, STEPS, TIMEOUT_S, [wire.HEATING_POWER])
    print(report(got, STEPS))
    run = got["run"]
    # Only the flooder's commands were rejected, and by its identity alone.
    reasons = re.search(r"by reason: ([^)]*)\)", got["plant"]).group(1)
    counts = {r: int(n) for r, n in (item.rsplit(" ", 1) for item in reasons.split(", "))}
    assert counts["foreign"] > 0 and sum(counts.values()) == counts["foreign"], counts
    assert "other publishers 1" in got["plant"]
    # The plant's held steps are the bag's, and no step was driven by a flood command:
    # an applied one is the controller's (its status' u), a held one keeps the last input.
    assert run.held_from == "applied_input" and sorted(run.applied) == list(range(STEPS))
    assert sum(run.held.values()) == got["held"]
    u = dict(zip((int(k) for k in run.k), run.u))
    for k in range(1, STEPS):
        assert run.applied[k] == (run.applied[k - 1] if run.held[k] else u[k]), k


def main(argv: Optional[List[str]] = None) -> int:
    """Measure one flooded run (see the module docstring); print its figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rate", type=float, default=RATE, help="flood messages/s (0: none)")
    p.add_argument("--steps", type=int, default=STEPS, help="the plant's steps")
    p.add_argument("--timeout", type=float, default=TIMEOUT_S, help="command_timeout, s")
    p.add_argument("--topics", nargs="+", default=[wire.HEATING_POWER],
                   choices=[wire.HEATING_POWER, wire.ZONE_TEMPERATURE])
    p.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: fresh)")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        got = flooded_run(Path(tmp), a.rate, a.steps, a.timeout, a.topics, a.domain)
        print(got["plant"])
        print(got["controller"])
        print(report(got, a.steps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
