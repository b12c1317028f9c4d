# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Two demos on one ROS_DOMAIN_ID: the second is started while the first runs.

Neither may finish as if it had been alone; the nodes find the other run's nodes of their names
(deepc_ros/nodes/collision.py) and the demo that hits one exits 3 naming the other node.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from rosutil import fresh_domain_id

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scripts" / "run_demo.sh"


def stop(demo: subprocess.Popen) -> None:
    """End a demo that is still running with SIGTERM: its trap stops the nodes it started.

    (SIGKILL would leave them running on the test's domain: they are in sessions of their own.)
    """
    if demo.poll() is None:
        demo.terminate()
        demo.wait(120)


def test_two_demos_on_one_domain_fail_clearly(tmp_path: Path) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    # Long enough that the first run is still going when the second one's nodes are up, a few
    # seconds after its plant's log appears: at 500-800 steps/s, 6,060 steps last 8-12 s (4 days
    # were done before the second run's nodes were up once the loop got faster); a run that sees
    # the other ends at once.
    args = ["--days", "40", "--ident-steps", "300"]
    first = subprocess.Popen(["bash", str(DEMO), *args, "--out", str(tmp_path / "A")], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        plant_log = tmp_path / "A" / "logs" / "plant.log"
        while not plant_log.exists() and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert first.poll() is None, first.communicate()
        second = subprocess.Popen(["bash", str(DEMO), *args, "--out", str(tmp_path / "B")],
                                  env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True)
        try:
            out_b, err_b = second.communicate(timeout=400)
        finally:
            stop(second)
        out_a, err_a = first.communicate(timeout=400)
    finally:
        stop(first)
    assert second.returncode != 0, out_b[-3000:]
    assert second.returncode == 3, err_b[-3000:]
    assert f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} is in use by another run" in err_b
    assert "error: another " in err_b and ("/recorder" in err_b or "/plant" in err_b
                                           or "/controller" in err_b)
    assert "Traceback" not in err_b
    # Never both as if alone: the first run saw the second one's nodes too, or finished alone.
    assert not (first.returncode == 0 and second.returncode == 0)
    if first.returncode != 0:
        assert first.returncode == 3 and "is in use by another run" in err_a, err_a[-3000:]


# A node named "twin" that publishes /reference (Temperature) at about 200 Hz ("silent": 20
# messages, then it only spins, as a stopping instance still in the graph); with "watch" it also
# runs the collision watch on /reference, publishes 300 messages and prints what it found.
_TWIN = r"""
import sys, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import Temperature
from deepc_ros.nodes.collision import CollisionWatch, same_name_nodes
watch = sys.argv[1] == "watch"
rclpy.init()
node = rclpy.create_node("twin")
pub = node.create_publisher(Temperature, "reference", 10)
seen = []
if watch:
    end = time.monotonic() + 30.0  # discovery: the other instance is in the graph
    while same_name_nodes(node) < 1 and time.monotonic() < end:
        time.sleep(0.05)
    print("same-name nodes at start:", same_name_nodes(node), flush=True)
    cw = CollisionWatch(node, "controller")
    assert cw.watch(Temperature, "reference", 10)
    node.create_subscription(Temperature, "reference", lambda m: seen.append(m), 400)
ex = SingleThreadedExecutor()
ex.add_node(node)
n = 0
while not watch or n < 300:
    if sys.argv[1] == "silent" and n >= 20:
        ex.spin_once(timeout_sec=0.01)
        continue
    msg = Temperature()
    msg.temperature = float(n)
    pub.publish(msg)
    n += 1
    if n == 20:
        print("publishing", flush=True)
    ex.spin_once(timeout_sec=0.005)
end = time.monotonic() + 0.5
while time.monotonic() < end:
    ex.spin_once(timeout_sec=0.01)
print("own messages seen:", sum(1 for m in seen if m.temperature >= 0), flush=True)
print("collision:", cw.collision, flush=True)
"""


def _twin(mode: str, env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", _TWIN, mode], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=str(ROOT))


def _first_line(proc: subprocess.Popen, text: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if text in line:
            return
        assert proc.poll() is None, proc.stderr.read()
    raise AssertionError(f"no {text!r} within {timeout} s")


def _watch_with_other_instance(first_mode: str) -> str:
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(ROOT))
    first = _twin(first_mode, env)
    try:
        _first_line(first, "publishing")
        second = subprocess.run([sys.executable, "-c", _TWIN, "watch"], env=env,
                                capture_output=True, text=True, timeout=60, cwd=str(ROOT))
    finally:
        if first.poll() is None:
            first.kill()
            first.wait(10)
    assert second.returncode == 0, second.stderr[-3000:]
    return second.stdout


def test_an_earlier_instance_that_no_longer_publishes_is_not_a_collision() -> None:
    # A controller restarted while the previous one still shuts down: same name, its endpoints
    # still in the graph, but it publishes nothing more. The new node's own messages are its own.
    out = _watch_with_other_instance("silent")
    assert "same-name nodes at start: 1" in out, out
    seen = int(out.split("own messages seen:")[1].split()[0])
    assert seen >= 250, out  # the watch ran while the node's own messages arrived
    assert "collision: None" in out, out


def test_a_live_node_of_the_same_name_is_a_collision() -> None:
    out = _watch_with_other_instance("publish")
    assert "same-name nodes at start: 1" in out, out
    assert "collision: another controller node /twin (endpoint " in out, out
    assert "publishes /reference on ROS_DOMAIN_ID" in out, out
