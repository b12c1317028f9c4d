# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Shared helpers for tests that start rclpy, in this process or in subprocesses.

Every rclpy process must keep DDS discovery on the local host and use its own domain id, so that
parallel or left-over processes never cross-talk and nothing leaves loopback. The processes
themselves are tools/process.py's (shared with the benchmarks and the soak harness; not installed,
so the repository root is put on ``sys.path`` here).
"""
from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional, TypeVar

_ROOT = str(Path(__file__).resolve().parents[1])  # for tools/, which is not installed
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)

from tools.process import (DISCOVERY_RANGE, Process, fresh_domain_id, node_argv,  # noqa: E402
                           ros_env)

__all__ = ["DISCOVERY_RANGE", "NodeProcess", "Process", "capture_status", "forecast_msg",
           "fresh_domain_id", "metadata_counts", "node_pid", "ros_context", "ros_env",
           "start_recorder", "subscribe_loop_topics", "wait_for", "wait_for_file"]

T = TypeVar("T")


@contextlib.contextmanager
def ros_context(domain_id: int) -> Iterator["object"]:
    """An initialised rclpy Context for this process, shut down on exit."""
    # rcl reads the discovery range from the environment at init time.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = DISCOVERY_RANGE
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    # No rclpy signal handlers in the test runner: Ctrl-C stays pytest's.
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def forecast_msg(k: int, values: "object", step_s: float = 600.0) -> "object":
    """A ``deepc_ros_interfaces/Forecast`` for step ``k`` from a steps x (ambient, solar) array.

    Stamped k * 600 s, as the plant publishes it.
    """
    import numpy as np
    from deepc_ros_interfaces.msg import Forecast

    from deepc_ros.ros import wire

    values = np.asarray(values, float).reshape(-1, 2)
    msg = Forecast(first_step=int(k), step_s=float(step_s))
    msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)
    msg.ambient_degc, msg.solar_w_m2 = values[:, 0], values[:, 1]
    return msg


def capture_status(node: "object", sink: List[dict]) -> None:
    """Make a controller node's status publisher append each status to ``sink`` as a dict.

    The dict is :func:`deepc_ros.ros.wire.status_dict` (keys ``k``, ``u``, ...) with the step's
    planned trajectories as lists ``y_plan`` and ``u_plan`` (published just before the status).
    """
    from deepc_ros.ros import wire

    plans: Dict[str, list] = {"y_plan": [], "u_plan": []}
    node._pub_y_plan.publish = lambda m: plans.__setitem__("y_plan", list(m.values))
    node._pub_u_plan.publish = lambda m: plans.__setitem__("u_plan", list(m.values))
    node._pub_status.publish = lambda m: sink.append({**wire.status_dict(m), **plans})


def wait_for(predicate: Callable[[], T], timeout: float, what: str,
             interval: float = 0.05) -> T:
    """Poll ``predicate`` until it returns something truthy; fail the test after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}")
        time.sleep(interval)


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


def wait_for_file(path: Path, timeout: float) -> Path:
    wait_for(path.is_file, timeout, f"file {path}")
    return path


class NodeProcess(Process):
    """A node module as the tests run it.

    ``python -m MODULE --ros-args ...``, its output in ``log_dir/<module>.stdout|.stderr``, killed
    on exit, at most ``timeout`` s (:meth:`alive` fails the test after that). See
    :class:`tools.process.Process`.
    """

    def __init__(self, module: str, ros_args: List[str], env: Dict[str, str], log_dir: Path,
                 timeout: float = 30.0) -> None:
        super().__init__(node_argv(module, ros_args), env=env, name=module.rsplit(".", 1)[-1],
                         log_dir=log_dir, budget_s=timeout, new_session=False)


def start_recorder(out: Path, topics: Optional[List[str]], env: Dict[str, str], log_dir: Path,
                   extra: Optional[List[str]] = None) -> NodeProcess:
    """A recorder of ``topics`` (None: all) into ``out``.

    Its name check (``collision_check``, up to 5 s of discovery alone) is off unless ``extra``
    sets it: each test has its own domain ids (tools/process.fresh_domain_id).
    """
    args = ["-p", f"out:={out}"]
    if topics is not None:
        args += ["-p", f"topics:=[{','.join(topics)}]"]
    extra = list(extra or [])
    if not any("collision_check" in a for a in extra):
        extra += ["-p", "collision_check:=0.0"]
    return NodeProcess("deepc_ros.nodes.recorder_node", args + extra, env, log_dir)


def spin_until_signalled(node: "object") -> "object":
    """Spin ``node`` on a SingleThreadedExecutor until SIGINT/SIGTERM.

    For the foreign-node scripts tests/intruder.py and tests/injector.py; returns the executor,
    for the caller to shut down.
    """
    import signal

    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    stop = [False]
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop[0]:
            executor.spin_once(timeout_sec=0.05)
    except ExternalShutdownException:
        pass
    return executor


def subscribe_loop_topics(node: "object", qos: "object",
                          callbacks: Optional[Dict[str, Callable[[object], None]]] = None,
                          skip: tuple = ()) -> None:
    """Subscribe ``node`` to every loop topic (``wire.LOOP_TOPICS``) but those in ``skip``.

    A plant that waits for a node (``wait_for_nodes``) starts only once that node is on every
    loop topic; a topic without a callback in ``callbacks`` gets one that drops the message.
    """
    from deepc_ros.ros import wire

    for topic in wire.LOOP_TOPICS:
        if topic not in skip:
            node.create_subscription(wire.message_class(topic), topic,
                                     (callbacks or {}).get(topic, lambda _m: None), qos)


def metadata_counts(folder: Path) -> Optional[Dict[str, int]]:
    """Per-topic counts of a bag's metadata.yaml as it is right now (None before it is readable)."""
    import yaml

    try:
        info = yaml.safe_load((folder / "metadata.yaml").read_text())
    except (FileNotFoundError, yaml.YAMLError):
        return None
    return {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["rosbag2_bagfile_information"]["topics_with_message_count"]}
