# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Faults as log lines (:class:`BurstLog`): one warning as a burst starts, few while it lasts."""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Deque, Dict, List, Tuple


__all__ = [
    "BurstLog",
]


@dataclass
class _Burst:
    count: int
    last_emitted: float
    text: str


class BurstLog:
    """Log lines for faults: one warning per burst, repeated at most every ``repeat_s`` seconds.

    ``fault(kind, text)`` reports one fault; ``end_step()`` closes the bursts of every kind that
    had no fault since the previous call (the controller calls it once per step). The lines wait
    in ``lines`` (bounded) until the node takes them with :meth:`drain`.

    Parameters
    ----------
    repeat_s : float, optional
        Shortest interval between two warnings of one burst [s].
    clock : callable, optional
        Time source in seconds (a test passes a fake one).
    maxlen : int, optional
        Most lines kept until :meth:`drain`.
    """

    def __init__(self, repeat_s: float = 60.0, clock: Callable[[], float] = time.monotonic,
                 maxlen: int = 256) -> None:
        self.repeat_s = float(repeat_s)
        self._clock = clock
        self._bursts: Dict[str, _Burst] = {}
        self._faulted: set = set()
        self.lines: Deque[Tuple[str, str]] = deque(maxlen=maxlen)
        self.warnings = 0  # warning lines emitted (a test checks the rate limit with it)

    def fault(self, kind: str, text: str) -> None:
        """Report one fault: a warning at the start of a burst, then at most every ``repeat_s``.

        Parameters
        ----------
        kind : str
            Fault kind (one burst per kind).
        text : str
            The warning text.
        """
        now = self._clock()
        self._faulted.add(kind)
        burst = self._bursts.get(kind)
        if burst is None:
            self._bursts[kind] = _Burst(1, now, text)
            self._emit("warning", text)
            return
        burst.count += 1
        burst.text = text
        if now - burst.last_emitted >= self.repeat_s:
            burst.last_emitted = now
            self._emit("warning", f"{text} [{burst.count} {kind} faults in this burst so far]")

    def end_step(self) -> None:
        """Close the bursts of every kind without a fault since the previous call."""
        for kind in [k for k in self._bursts if k not in self._faulted]:
            burst = self._bursts.pop(kind)
            if burst.count > 1:
                self._emit("info", f"{kind}: back to normal after {burst.count} faults in a row")
        self._faulted.clear()

    def active(self, kind: str) -> int:
        """Faults of the current burst of ``kind``.

        Parameters
        ----------
        kind : str
            Fault kind.

        Returns
        -------
        int
            Faults so far in the burst (0: none).
        """
        burst = self._bursts.get(kind)
        return burst.count if burst else 0

    def warning(self, text: str) -> None:
        """A one-off warning, not rate-limited: for events such as a restart.

        Parameters
        ----------
        text : str
            The warning text.
        """
        self._emit("warning", text)

    def info(self, text: str) -> None:
        """A one-off informational line.

        Parameters
        ----------
        text : str
            The text.
        """
        self._emit("info", text)

    def _emit(self, level: str, text: str) -> None:
        if level == "warning":
            self.warnings += 1
        self.lines.append((level, text))

    def drain(self) -> List[Tuple[str, str]]:
        """Take the waiting lines.

        Returns
        -------
        list of tuple of str
            (level, text) pairs, level "warning" or "info", oldest first.
        """
        out = list(self.lines)
        self.lines.clear()
        return out
