# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Two demos on one ROS_DOMAIN_ID: the second is started while the first runs. Neither may
finish as if it had been alone; the nodes find the other run's nodes of their names
(deepc_ros/nodes/collision.py) and the demo that hits one exits 3 naming the other node."""
from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

from rosutil import fresh_domain_id

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scripts" / "run_demo.sh"


def test_two_demos_on_one_domain_fail_clearly(tmp_path: Path) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    args = ["--days", "1", "--ident-steps", "300"]
    first = subprocess.Popen(["bash", str(DEMO), *args, "--out", str(tmp_path / "A")], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        plant_log = tmp_path / "A" / "logs" / "plant.log"
        while not plant_log.exists() and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert first.poll() is None, first.communicate()
        second = subprocess.run(["bash", str(DEMO), *args, "--out", str(tmp_path / "B")],
                                env=env, capture_output=True, text=True, timeout=400)
        out_a, err_a = first.communicate(timeout=400)
    finally:
        if first.poll() is None:
            first.terminate()
            first.wait(60)
    assert second.returncode != 0, second.stdout[-3000:]
    assert second.returncode == 3, second.stderr[-3000:]
    assert f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} is in use by another run" in second.stderr
    assert "error: another " in second.stderr and ("/recorder" in second.stderr
                                                   or "/plant" in second.stderr
                                                   or "/controller" in second.stderr)
    assert "Traceback" not in second.stderr
    # Never both as if alone: the first run saw the second one's nodes too, or finished alone.
    assert not (first.returncode == 0 and second.returncode == 0)
    if first.returncode != 0:
        assert first.returncode == 3 and "is in use by another run" in err_a, err_a[-3000:]
