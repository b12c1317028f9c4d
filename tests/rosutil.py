"""Shared helpers for tests that start rclpy, in this process or in subprocesses.

Every rclpy process must keep DDS discovery on the local host and use its own domain id, so that
parallel or left-over processes never cross-talk and nothing leaves loopback
(see docs/ros2_from_pip.md).
"""
from __future__ import annotations

import contextlib
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional, TypeVar

T = TypeVar("T")

DISCOVERY_RANGE = "LOCALHOST"


def fresh_domain_id() -> int:
    """A random ROS domain id for one test (1..100)."""
    return random.randint(1, 100)


def ros_env(domain_id: int) -> Dict[str, str]:
    """Environment for an rclpy subprocess: loopback discovery and the given domain."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = DISCOVERY_RANGE
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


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


def wait_for_file(path: Path, timeout: float) -> Path:
    wait_for(path.is_file, timeout, f"file {path}")
    return path


class NodeProcess:
    """A node module run as ``python -m MODULE --ros-args ...``, always killed on exit.

    stdout and stderr go to files (a full pipe would block the node).
    """

    def __init__(self, module: str, ros_args: List[str], env: Dict[str, str], log_dir: Path,
                 timeout: float = 30.0) -> None:
        self.timeout = timeout
        self.stdout_path = log_dir / f"{module.rsplit('.', 1)[-1]}.stdout"
        self.stderr_path = log_dir / f"{module.rsplit('.', 1)[-1]}.stderr"
        self._stdout = open(self.stdout_path, "wb")
        self._stderr = open(self.stderr_path, "wb")
        self.started = time.monotonic()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", module, "--ros-args", *ros_args],
            env=env, stdin=subprocess.DEVNULL, stdout=self._stdout, stderr=self._stderr)

    def stop(self, signum: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``signum`` and wait for the exit code."""
        self.proc.send_signal(signum)
        return self.proc.wait(timeout=timeout)

    def alive(self) -> bool:
        if time.monotonic() - self.started > self.timeout:
            self.kill()
            raise AssertionError(f"{self.proc.args} exceeded its {self.timeout} s budget")
        return self.proc.poll() is None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)

    @property
    def stderr(self) -> str:
        self._stderr.flush()
        return self.stderr_path.read_text(errors="replace")

    def __enter__(self) -> "NodeProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.kill()
        self._stdout.close()
        self._stderr.close()


def start_recorder(out: Path, topics: Optional[List[str]], env: Dict[str, str], log_dir: Path,
                   extra: Optional[List[str]] = None) -> NodeProcess:
    args = ["-p", f"out:={out}"]
    if topics is not None:
        args += ["-p", f"topics:=[{','.join(topics)}]"]
    return NodeProcess("deepc_ros.nodes.recorder_node", args + list(extra or []), env, log_dir)
