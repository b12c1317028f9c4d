# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""tools/process.py: the one process wrapper of the tests, the benchmarks and the soak harness."""
from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import pytest
from rosutil import Process, ros_env

from tools.process import BudgetExceeded, ProcessExited, node_argv, proc_state

# A child that reports, allocates 64 MiB, then waits for a signal (SIGTERM: exit code 7).
CHILD = ("import signal, sys, time\n"
         "signal.signal(signal.SIGTERM, lambda *_: sys.exit(7))\n"
         "block = bytearray(64 * 2**20)\n"
         "print('to stdout', flush=True)\n"
         "print('ready 42', file=sys.stderr, flush=True)\n"
         "time.sleep(60)\n")


def test_ros_env_keeps_discovery_on_this_host() -> None:
    env = ros_env(17, base={"ROS_STATIC_PEERS": "10.0.0.2",
                            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "17" and "ROS_STATIC_PEERS" not in env
    for bad in (-1, 233, "3", True):
        with pytest.raises(ValueError, match="domain_id"):
            ros_env(bad)


def test_node_argv() -> None:
    assert node_argv("m", ["-p", "a:=1"], ["--x"]) == [sys.executable, "-m", "m", "--x",
                                                       "--ros-args", "-p", "a:=1"]
    assert node_argv("m") == [sys.executable, "-m", "m"]


def test_line_signal_exit_code_and_proc_figures(tmp_path: Path) -> None:
    with Process([sys.executable, "-c", CHILD], name="child", log_dir=tmp_path,
                 watch_memory=True) as p:
        assert p.wait_for_line(r"ready (\d+)", 30).group(1) == "42"
        assert p.alive() and p.returncode is None
        assert p.cpu_s() >= 0.0
        assert p.sample_memory() >= 64.0  # the child's 64 MiB block is resident
        assert p.stop(signal.SIGTERM, 30) == 7
        assert not p.alive() and proc_state(p.pid) is None  # reaped
        assert p.cpu_s_total > 0.0 and p.wall_s > 0.0
        assert not p.signal(signal.SIGKILL)  # never to a reaped pid
    assert (tmp_path / "child.stdout").read_text() == "to stdout\n" == p.stdout
    assert "ready 42" in p.stderr


def test_sigkill_after_the_timeout_of_stop() -> None:
    code = ("import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "print('up', flush=True); time.sleep(60)")
    p = Process([sys.executable, "-c", code])
    p.wait_for_line("up", 30, stream="stdout")
    assert p.stop(signal.SIGINT, timeout=0.5) == -signal.SIGKILL


def test_pipes_are_drained_so_a_chatty_child_never_blocks() -> None:
    p = Process([sys.executable, "-c", "import sys; sys.stdout.write('x' * 1_000_000)"])
    assert p.wait(60) == 0
    assert len(p.stdout) == 1_000_000


def test_an_exit_without_the_line_and_a_budget_are_reported(tmp_path: Path) -> None:
    p = Process([sys.executable, "-c", "import sys; print('bye', file=sys.stderr); sys.exit(3)"],
                name="quitter", log_dir=tmp_path)
    with pytest.raises(ProcessExited, match="quitter exited 3 .*'never'.*bye"):
        p.wait_for_line("never", 30)
    slow = Process([sys.executable, "-c", "import time; time.sleep(60)"], budget_s=0.2)
    with pytest.raises(BudgetExceeded, match="0.2 s budget"):
        while slow.alive():
            time.sleep(0.05)
    assert slow.returncode == -signal.SIGKILL
    with pytest.raises(ValueError, match="'both'"):
        p.text("both")


TEARDOWN = """
import ctypes, sys, time
from deepc_ros.nodes import common as c
code = 5
print("job done", flush=True)
timeout_s, teardown_s, hold_gil = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == "gil"
with c.teardown_watchdog("demo_node", lambda: code, timeout_s=timeout_s, backstop_s=0.5):
    # the teardown: a DDS participant that does not let go, in a call that keeps the GIL or not
    if hold_gil:
        ctypes.PyDLL(None).sleep(int(teardown_s))
    else:
        time.sleep(teardown_s)
print("teardown finished", flush=True)
sys.exit(0)
"""


@pytest.mark.parametrize("timeout_s, teardown_s, how, code, finished, says", [
    (0.5, 30, "sleep", 5, False, "demo_node: the teardown of rclpy and DDS took more than 0.5 s"),
    (0.5, 30, "gil", 1, False, "Timeout (0:00:01)!"),  # faulthandler's stacks, then exit 1
    (5.0, 0, "sleep", 0, True, None)])
def test_a_teardown_that_hangs_exits(timeout_s: float, teardown_s: int, how: str, code: int,
                                     finished: bool, says: str) -> None:
    """With the process's code, or, if the hang holds the GIL, through faulthandler with 1."""
    import subprocess

    proc = subprocess.run([sys.executable, "-c", TEARDOWN, str(timeout_s), str(teardown_s), how],
                          capture_output=True, text=True, timeout=20)
    assert proc.returncode == code, proc.stderr
    assert proc.stdout.startswith("job done")
    assert ("teardown finished" in proc.stdout) == finished
    if says is None:
        assert "teardown" not in proc.stderr and "Timeout" not in proc.stderr, proc.stderr
    else:
        assert says in proc.stderr, proc.stderr
