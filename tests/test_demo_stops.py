# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""run_demo.sh ends the run when a controller stops while the loop runs.

Without its controller the plant would hold every step for ``command_timeout`` (10 s in
config/plant.yaml) to the last one; the script stops the plant, names the process that stopped
and exits non-zero, and the recorder still closes a readable bag.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Optional

from rosutil import fresh_domain_id, metadata_counts, ros_env

from deepc_ros.bags.bagfile import BagReader

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scripts" / "run_demo.sh"


def node_pid(exe: str, domain: int) -> Optional[int]:
    """The pid of the process running ``exe`` with ROS_DOMAIN_ID = ``domain``, if any."""
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if any(exe.encode() in part for part in cmd[:3]) and \
                f"ROS_DOMAIN_ID={domain}".encode() in env:
            return int(d.name)
    return None


def test_a_controller_killed_while_the_loop_runs_ends_the_demo(tmp_path: Path) -> None:
    domain = fresh_domain_id()
    out = tmp_path / "demo"
    demo = subprocess.Popen(["bash", str(DEMO), "--days", "4", "--ident-steps", "300", "--out",
                             str(out)], env=ros_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        # the loop runs: the recorder's metadata.yaml (rewritten every 2 s) counts messages
        while demo.poll() is None and time.monotonic() < deadline and not any(
                (metadata_counts(out / "bag") or {}).values()):
            time.sleep(0.2)
        pid = node_pid("controller_node", domain)
        assert pid is not None, demo.communicate()
        os.kill(pid, signal.SIGKILL)
        stdout, stderr = demo.communicate(timeout=150)  # it would hold 10 s per step for hours
    finally:
        if demo.poll() is None:  # SIGTERM: the script's trap stops the nodes it started
            demo.terminate()
            demo.wait(120)
    assert demo.returncode == 1, stderr[-3000:]
    assert "run_demo: controller stopped while the loop ran; stopping the loop" in stderr
    assert "run_demo: controller exited 137" in stderr, stderr[-3000:]
    assert "Traceback" not in stderr
    with BagReader(out / "bag") as reader:  # closed by the recorder as usual
        assert reader.topics and sum(i.message_count for i in reader.topics.values()) > 0
