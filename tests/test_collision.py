# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Two demos on one ROS_DOMAIN_ID: the second is started while the first runs.

The second may not run as if it were alone: its recorder finds the first run's recorder
(deepc_ros/nodes/collision.py) before run_demo.sh starts any node of its loop, and the demo exits
3 naming that node; the first run goes on undisturbed (nothing of the second crossed it). Two
loops whose nodes do meet are stopped by the nodes' collision watch: the twin tests below.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from rosutil import fresh_domain_id, metadata_counts, wait_for

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scripts" / "run_demo.sh"
#: Closed-loop days of the first demo: minutes at any speed the loop reaches, so it still runs
#: when the second demo has ended; the test stops it.
DAYS = 2000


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
    args = ["--ident-steps", "300"]
    first = subprocess.Popen(["bash", str(DEMO), "--days", str(DAYS), *args, "--out",
                              str(tmp_path / "A")], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # the first loop runs: its recorder's metadata.yaml counts messages
        wait_for(lambda: first.poll() is not None
                 or any((metadata_counts(tmp_path / "A" / "bag") or {}).values()), 180,
                 "the first demo's bag to count messages", interval=0.2)
        assert first.poll() is None, first.communicate()
        second = subprocess.Popen(["bash", str(DEMO), "--days", "4", *args, "--out",
                                   str(tmp_path / "B")], env=env, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        try:
            out_b, err_b = second.communicate(timeout=400)
        finally:
            stop(second)
        # the first run was not disturbed: it still runs (its days take minutes)
        assert first.poll() is None, first.communicate()
    finally:
        stop(first)
        out_a, err_a = first.communicate(timeout=120)
    assert second.returncode == 3, (second.returncode, err_b[-3000:])
    assert f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} is in use by another run" in err_b
    assert "error: another node /recorder is already on ROS_DOMAIN_ID" in err_b, err_b[-3000:]
    assert "Traceback" not in err_b
    # nothing of the second run's loop was started
    logs_b = tmp_path / "B" / "logs"
    assert sorted(p.name for p in logs_b.glob("*.log")) == ["recorder.log"], sorted(
        logs_b.iterdir())
    # and nothing of it reached the first run's nodes
    logs_a = tmp_path / "A" / "logs"
    for log in logs_a.glob("*.log"):
        assert "error: another" not in log.read_text(), (log.name, log.read_text()[-3000:])
    assert "is in use by another run" not in err_a, err_a[-3000:]


# A node named "twin" that publishes /reference (Temperature) at about 200 Hz ("silent": 20
# messages, then it only spins, as a stopping instance still in the graph); with "watch" it also
# runs the collision watch on /reference, publishes 300 messages and prints what it found. The
# watch ends on events, each bounded only against a hang: with "quiet" once every one of its own
# messages came back through its subscription (then the watch reads its latest samples once
# more: only its own), with "collision" once the watch has found the other instance.
_TWIN = r"""
import sys, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import Temperature
from deepc_ros.nodes.collision import CollisionWatch, same_name_nodes
watch = sys.argv[1] == "watch"
rclpy.init()
node = rclpy.create_node("twin")
pub = node.create_publisher(Temperature, "reference", 400)  # keeps all 300
seen = []
if watch:
    end = time.monotonic() + 60.0  # discovery: the other instance is in the graph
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
end = time.monotonic() + 60.0  # only a hang uses it up
if sys.argv[2] == "quiet":
    while len(seen) < n and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    cw.poll()  # the watch's latest samples, after all of them came
else:
    while cw.collision is None and time.monotonic() < end:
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


def _watch_with_other_instance(first_mode: str, expect: str) -> str:
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONPATH=str(ROOT))
    first = _twin(first_mode, env)
    try:
        _first_line(first, "publishing")
        second = subprocess.run([sys.executable, "-c", _TWIN, "watch", expect], env=env,
                                capture_output=True, text=True, timeout=180, cwd=str(ROOT))
    finally:
        if first.poll() is None:
            first.kill()
            first.wait(10)
    assert second.returncode == 0, second.stderr[-3000:]
    return second.stdout


def test_an_earlier_instance_that_no_longer_publishes_is_not_a_collision() -> None:
    # A controller restarted while the previous one still shuts down: same name, its endpoints
    # still in the graph, but it publishes nothing more. The new node's own messages are its own.
    out = _watch_with_other_instance("silent", "quiet")
    assert "same-name nodes at start: 1" in out, out
    seen = int(out.split("own messages seen:")[1].split()[0])
    assert seen == 300, out  # the watch ran while every one of the node's own messages arrived
    assert "collision: None" in out, out


def test_a_live_node_of_the_same_name_is_a_collision() -> None:
    out = _watch_with_other_instance("publish", "collision")
    assert "same-name nodes at start: 1" in out, out
    assert "collision: another controller node /twin (endpoint " in out, out
    assert "publishes /reference on ROS_DOMAIN_ID" in out, out
