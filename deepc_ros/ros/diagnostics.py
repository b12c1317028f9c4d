# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Health of the nodes for ``/diagnostics``: counters -> (level, message, key-values), no rclpy.

Every node (plant, controller, recorder; composed ones too) publishes one
``diagnostic_msgs/DiagnosticStatus`` per :data:`PERIOD_S` of wall-clock time, built from its
counters by the rules below; :mod:`deepc_ros.nodes.common` only turns a :class:`Report` into the
message. A *period* is the time since the node's previous report: "increased" compares the
running totals with those of the previous report (the first report compares with zero).

Levels (``DiagnosticStatus`` OK = 0, WARN = 1, ERROR = 2), the highest rule that holds wins:

controller (:func:`controller_report`)
    ERROR: the last step applied ``safe_input`` (fallback limit or a guard), or the controller
    is in a history restart (a restart in the period, or still in the warm-up after one), or a
    step failed (``failed_steps``) or a command was not finite in the period.
    WARN: in the period, a QP fell back (``fallbacks``), a message was rejected or ignored
    (``bad_messages``: rejected temperatures/forecasts, duplicates, out of order, stale), a step
    was skipped, a measurement or forecast was substituted, /clock jumped, or messages were lost
    before their callback ran (``lost_messages``, from the publishers' sequence numbers).
plant (:func:`plant_report`)
    ERROR: another publisher than the zone's controller was seen on the command topic (since
    start: the loop's trust model is broken until the plant restarts).
    WARN: in the period, a step was held (no valid command in time) or a command was rejected
    (any reason of :data:`deepc_ros.sim.commands.REASONS`).
recorder (:func:`recorder_report`)
    ERROR: a write error stopped the bag, or messages were lost (sequence gaps) since start:
    the bag misses them for good.
    WARN: the recorder's lag (receive time minus the publisher's source time, the largest in the
    period) exceeded :data:`RECORDER_LAG_WARN_S`.

Lost messages are counted by :class:`SequenceGaps`: per (topic, publisher) the last
publication sequence number taken; a jump by more than one adds the missing numbers. Messages
lost before the first one taken from a publisher, or after the last one, show no gap.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple

__all__ = ["OK", "WARN", "ERROR", "LEVEL_NAMES", "PERIOD_S", "RECORDER_LAG_WARN_S",
           "CONTROLLER_ERROR_COUNTS", "CONTROLLER_WARN_COUNTS", "PLANT_WARN_COUNTS", "Report",
           "SequenceGaps", "controller_report", "plant_report", "recorder_report",
           "publisher_of"]

#: ``diagnostic_msgs/DiagnosticStatus`` levels.
OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}
#: Wall-clock seconds between two reports of a node.
PERIOD_S = 1.0
#: A recorder further behind than this (s) is WARN.
RECORDER_LAG_WARN_S = 1.0

#: Controller counts whose increase in a period is an ERROR.
CONTROLLER_ERROR_COUNTS: Tuple[str, ...] = ("history_restarts", "failed_steps",
                                            "nonfinite_commands")
#: Controller counts whose increase in a period is a WARN.
CONTROLLER_WARN_COUNTS: Tuple[str, ...] = (
    "fallbacks", "bad_messages", "rejected_temperatures", "rejected_forecasts", "duplicates",
    "out_of_order", "stale", "skipped_steps", "time_jumps", "substituted_temperatures",
    "substituted_forecasts", "lost_messages", "foreign", "timed_out")
#: Plant counts whose increase in a period is a WARN (``rejected_<reason>`` besides these).
PLANT_WARN_COUNTS: Tuple[str, ...] = ("held", "rejected_commands")


@dataclass(frozen=True)
class Report:
    """One node's health for one period.

    Attributes
    ----------
    level : int
        :data:`OK`, :data:`WARN` or :data:`ERROR`.
    message : str
        Why (the rules that hold), or ``"ok"``.
    values : tuple of (str, str)
        The counters as key-values, in a fixed order.
    """

    level: int
    message: str
    values: Tuple[Tuple[str, str], ...]


def _increases(now: Mapping[str, Any], before: Optional[Mapping[str, Any]],
               names: Iterable[str]) -> List[str]:
    """``name +d`` for each count of ``names`` that grew since ``before`` (None: zeros)."""
    out = []
    for name in names:
        d = int(now.get(name, 0)) - int((before or {}).get(name, 0))
        if d > 0:
            out.append(f"{name} +{d}")
    return out


def _values(counts: Mapping[str, Any]) -> Tuple[Tuple[str, str], ...]:
    def text(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return f"{v:.3f}"
        return str(v)

    return tuple((str(k), text(v)) for k, v in counts.items())


def _report(errors: List[str], warnings: List[str], counts: Mapping[str, Any]) -> Report:
    level = ERROR if errors else WARN if warnings else OK
    return Report(level, "; ".join(errors + warnings) or "ok", _values(counts))


def _check_counts(counts: Mapping[str, Any], what: str) -> None:
    for k, v in counts.items():
        if isinstance(v, int) and not isinstance(v, bool) and v < 0:
            raise ValueError(f"{what} count {k}={v}: expected a count >= 0")


def controller_report(counts: Mapping[str, Any], before: Optional[Mapping[str, Any]] = None, *,
                      safe_input: bool = False, restarting: bool = False) -> Report:
    """The controller's level by the module's rules.

    Parameters
    ----------
    counts : mapping of str to int
        Running totals (the status message's counts, ``lost_messages`` among them).
    before : mapping of str to int, optional
        The totals of the previous report (None: the first report, compared with zero).
    safe_input : bool, optional
        The last step applied ``safe_input``.
    restarting : bool, optional
        The controller is in the warm-up after a history restart.

    Returns
    -------
    Report
        Level, message and the counts (with the two states) as key-values.

    Raises
    ------
    ValueError
        If a count is negative.
    """
    _check_counts(counts, "controller")
    errors = _increases(counts, before, CONTROLLER_ERROR_COUNTS)
    if safe_input:
        errors.insert(0, "safe input applied")
    if restarting:
        errors.insert(0, "history restart in progress")
    warnings = _increases(counts, before, CONTROLLER_WARN_COUNTS)
    return _report(errors, warnings, {**counts, "safe_input": bool(safe_input),
                                      "restarting": bool(restarting)})


def plant_report(counts: Mapping[str, Any], before: Optional[Mapping[str, Any]] = None
                 ) -> Report:
    """The plant's level by the module's rules.

    Parameters
    ----------
    counts : mapping of str to int
        Running totals: ``held``, ``rejected_commands`` and ``rejected_<reason>`` per reason,
        ``other_publishers`` (publishers on the command topic other than the controller), any
        others (``steps``) reported as they are.
    before : mapping of str to int, optional
        The totals of the previous report (None: compared with zero).

    Returns
    -------
    Report
        Level, message and the counts as key-values.

    Raises
    ------
    ValueError
        If a count is negative.
    """
    _check_counts(counts, "plant")
    errors = []
    foreign = int(counts.get("other_publishers", 0))
    if foreign > 0:
        errors.append(f"{foreign} other publisher(s) on the command topic")
    reasons = [k for k in counts if k.startswith("rejected_") and k != "rejected_commands"]
    warnings = _increases(counts, before, PLANT_WARN_COUNTS)
    if any(w.startswith("rejected_commands") for w in warnings):
        warnings += _increases(counts, before, reasons)
    return _report(errors, warnings, counts)


def recorder_report(counts: Mapping[str, Any], *, lag_s: float = 0.0,
                    write_error: Optional[str] = None) -> Report:
    """The recorder's level by the module's rules.

    Parameters
    ----------
    counts : mapping of str to int
        Running totals: ``received``, ``written``, ``lost`` (sequence gaps), any others
        (``topics``, ``publishers``) reported as they are.
    lag_s : float, optional
        The largest lag in the period, s (receive time minus source time).
    write_error : str or None, optional
        The write error that stopped the bag.

    Returns
    -------
    Report
        Level, message and the counts, the lag and the error as key-values.

    Raises
    ------
    ValueError
        If a count or the lag is negative.
    """
    _check_counts(counts, "recorder")
    if not lag_s >= 0.0:
        raise ValueError(f"recorder lag_s={lag_s!r}: expected seconds >= 0")
    errors, warnings = [], []
    if write_error:
        errors.append(f"write error: {write_error}")
    lost = int(counts.get("lost", 0))
    if lost > 0:
        errors.append(f"{lost} message(s) lost")
    if lag_s > RECORDER_LAG_WARN_S:
        warnings.append(f"lag {lag_s:.1f} s > {RECORDER_LAG_WARN_S:g} s")
    return _report(errors, warnings, {**counts, "lag_s": float(lag_s),
                                      "write_error": write_error or ""})


def publisher_of(info: Optional[Mapping[str, Any]]) -> Tuple[Optional[bytes], Optional[int]]:
    """(publisher gid, publication sequence number) of rclpy's message info, None where absent.

    Parameters
    ----------
    info : mapping or None
        The ``MessageInfo`` dict rclpy passes to a two-argument callback.

    Returns
    -------
    tuple
        The gid bytes and the sequence number (each None if the middleware gave none).
    """
    if not info:
        return None, None
    gid = info.get("publisher_gid")
    # (rclpy gives a dict; the exact type test first: an ABC isinstance costs per message)
    data = gid.get("data") if type(gid) is dict or isinstance(gid, Mapping) else gid
    seq = info.get("publication_sequence_number")
    return (bytes(data) if data else None), (int(seq) if seq else None)


class SequenceGaps:
    """Messages lost before their callback ran, from gaps in each publisher's sequence numbers.

    Per (topic, publisher gid) the last sequence number seen is kept; a number more than one
    above it adds the numbers in between to ``lost[topic]``. A number below it (a late sample of
    a best-effort topic) was counted as lost and takes one back. The first number of a
    publisher starts its count: what it sent before this subscriber matched was never meant
    for it.
    """

    def __init__(self) -> None:
        self._last: Dict[Tuple[str, bytes], int] = {}
        self._first: Dict[Tuple[str, bytes], int] = {}
        #: Lost messages per topic.
        self.lost: Dict[str, int] = {}

    def observe(self, topic: str, publisher: Optional[bytes], sequence: Optional[int]) -> int:
        """Account one message taken; returns the messages found lost just before it.

        Parameters
        ----------
        topic : str
            The topic.
        publisher : bytes or None
            The publisher's gid (None: not known, the message is not accounted).
        sequence : int or None
            Its publication sequence number (None or 0: not known).

        Returns
        -------
        int
            The gap found (0 if none; -1 when a message counted as lost arrived late).
        """
        self.lost.setdefault(topic, 0)
        if not publisher or not sequence:
            return 0
        key = (topic, publisher)
        last = self._last.get(key)
        if last is None:
            self._last[key] = self._first[key] = sequence
            return 0
        if sequence <= last:
            if self.lost[topic] > 0 and sequence > self._first[key]:
                self.lost[topic] -= 1
                return -1
            return 0
        gap = sequence - last - 1
        self._last[key] = sequence
        self.lost[topic] += gap
        return gap

    @property
    def total(self) -> int:
        """Lost messages over every topic."""
        return sum(self.lost.values())

    def publishers(self, topic: str) -> Dict[bytes, Tuple[int, int]]:
        """The publishers seen on ``topic``: gid -> (first, last) sequence number taken.

        Parameters
        ----------
        topic : str
            The topic.

        Returns
        -------
        dict of bytes to (int, int)
            Per publisher, the first and the last sequence number seen.
        """
        return {gid: (self._first[(t, gid)], last)
                for (t, gid), last in self._last.items() if t == topic}
