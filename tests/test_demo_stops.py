# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""run_demo.sh ends the run when a controller stops while the loop runs.

Without its controller the plant would hold every step for ``command_timeout`` (10 s in
config/plant.yaml) to the last one; the script stops the plant, names the process that stopped
and exits non-zero, and the recorder still closes a readable bag.

The run is far longer than the test lasts (DAYS: minutes at any speed the loop reaches), so the
controller is killed while the loop runs whatever the machine's load; the test waits on events
(the bag's metadata.yaml counting messages, the script's exit), each with a generous timeout.
"""
from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

from rosutil import fresh_domain_id, metadata_counts, node_pid, ros_env, wait_for

from deepc_ros.bags.bagfile import BagReader

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scripts" / "run_demo.sh"
#: Closed-loop days of the demo: 288,000 steps, several minutes even at 1000 steps/s; the test
#: ends it within seconds of its loop's start.
DAYS = 2000


def test_a_controller_killed_while_the_loop_runs_ends_the_demo(tmp_path: Path) -> None:
    domain = fresh_domain_id()
    out = tmp_path / "demo"
    demo = subprocess.Popen(["bash", str(DEMO), "--days", str(DAYS), "--ident-steps", "300",
                             "--out", str(out)], env=ros_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        # the loop runs: the recorder's metadata.yaml (rewritten every 2 s) counts messages
        wait_for(lambda: demo.poll() is not None
                 or any((metadata_counts(out / "bag") or {}).values()), 120,
                 "the demo's bag to count messages", interval=0.2)
        assert demo.poll() is None, demo.communicate()  # (it cannot have finished its days)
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
