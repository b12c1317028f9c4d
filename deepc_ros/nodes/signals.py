# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""SIGINT and SIGTERM as a flag, and waits that a stop ends."""
from __future__ import annotations

import signal
import threading
import time
from typing import Any, Callable, Dict, Iterable, Optional


__all__ = ["StopFlag", "wait_all_acked", "wait_until"]


class StopFlag:
    """SIGINT and SIGTERM set a flag instead of raising.

    So a node leaves its spin loop, flushes what it published and shuts rclpy down in order
    (rclpy's own handler would shut the context down under the executor).
    """

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signal: Optional[int] = None
        #: Wall time [ns] of the first SIGINT/SIGTERM (None before one).
        self.at_ns: Optional[int] = None
        self._previous: Dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)

    def _handle(self, signum: int, _frame: Any) -> None:
        if self.at_ns is None:
            self.at_ns = time.time_ns()
        self.signal = signum
        self.event.set()

    def is_set(self) -> bool:
        return self.event.is_set()

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()


def wait_all_acked(publishers: Iterable[Any], timeout_s: float) -> bool:
    """Wait until every subscriber acknowledged everything published, ``timeout_s`` in total.

    A reliable reader that went away would otherwise hold each publisher up in turn.
    """
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    ok = True
    for pub in publishers:
        remaining = max(0.0, deadline - time.monotonic())
        ok = pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))) and ok
    return ok


def wait_until(executor: Any, predicate: Callable[[], bool], timeout: float, stop: StopFlag,
               poll: float = 0.05) -> bool:
    """Spin ``executor`` until ``predicate()`` holds, ``timeout`` s pass or a stop is requested."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if stop.is_set() or time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=poll)
    return True
