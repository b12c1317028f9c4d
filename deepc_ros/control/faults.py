# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Fault handling of the closed loop, without ROS: bad, missing, repeated, late and reordered data.

Every step k needs the measurement y_k and the disturbance forecast of step k. The controller
node only parses messages into (step, value); what is done with them is decided here, so that it
can be tested without a ROS graph:

:class:`StepSync` pairs measurements and forecasts by step and decides which step runs:

* a value that cannot be data (a temperature that is not finite or outside the physical range
  ``temperature_min`` .. ``temperature_max``; a forecast that is not finite, not tf x 2, whose
  layout is not ours, or with an ambient temperature outside ``ambient_min`` .. ``ambient_max`` or a
  solar radiation outside ``solar_min`` .. ``solar_max``) is *rejected*: counted, and the step's
  sample is marked missing, so that the controller substitutes it. A message whose step cannot be
  read (a stamp off the 600 s grid; the node reads a forecast's step from its ``first_step``) counts
  for the next step still waiting for that kind of sample;
* a second message for a step is a *duplicate* and ignored (a valid value may still replace a
  rejected one while its step waits);
* a message for a step already run, or abandoned, is *out of order* and ignored: the history
  never moves backwards; so is one for a step more than ``max_ahead`` steps ahead of the plant's
  /clock and of the last step run (a bogus stamp must not take the loop into the future);
* a message that arrived after the plant's /clock of a later step (by receive times) is *stale*
  and ignored: the plant had moved on. Steps that never ran between two that did are
  *skipped*; the controller resynchronises over them (:class:`FaultGuard`);
* time going backwards on /clock (or, before any /clock, one more than ``pending_limit`` steps
  behind the last step run: a controller started mid-run may get its first /clock a few steps
  late; a plant restarted within that many steps of it goes unnoticed) means the plant
  restarted: everything pending is dropped and ``on_restart`` is called (the node restarts the
  controller's history with it).

:class:`FaultGuard` wraps a :class:`~deepc_ros.control.controller.ClosedLoopController` and makes
each step out of whatever arrived:

* a rejected measurement is replaced by the controller's own one-step prediction of it (made at
  the previous closed-loop step with the input that was applied), or, where there is none
  (identification, warm-up, a solver without a predictor), by the last valid measurement;
* a rejected forecast is replaced by the last valid one shifted by the steps since it came, its
  last row repeated;
* skipped steps (up to ``max_gap_steps``, and no more than the last forecast covers) are refilled:
  the input the plant held (the last command), the disturbance from the last forecast, and the
  output predicted over the gap with the held input, corrected linearly so that it ends on the
  new measurement; so the Tini window is continuous and control resumes without a bump. A longer
  gap restarts the history (Tini warm-up steps with ``safe_input``; an unfinished identification
  starts over);
* a step taken in without an answer (:meth:`FaultGuard.hold`: a managed controller that is
  inactive) is recorded with the last command, which the plant holds, and the step's real
  samples, so that control resumes later on a continuous history;
* a solve that is not ``solved`` is already handled by the controller (previous plan shifted and
  clipped, ``safe_input`` after ``max_consecutive_fallbacks``); the guard adds the rate-limited
  warning and keeps the command finite and inside the bounds whatever happens.

:class:`BurstLog` turns faults into log lines: one warning when a burst of one kind starts (a
burst: consecutive steps with at least one fault of that kind), at most one more every
``repeat_s`` seconds while it lasts, with the count, and one line when it ends.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Callable, Deque, Dict, List, Optional, Tuple

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from deepc_ros.control.controller import ClosedLoopController

__all__ = [
    "TEMPERATURE", "FORECAST", "CLOCK", "Problem", "temperature_problem", "forecast_problem",
    "forecast_of_message", "shifted_forecast", "MAX_AHEAD", "admission", "StepAdmission",
    "NOT_A_NUMBER", "NOT_FINITE", "OUT_OF_RANGE", "WRONG_SHAPE", "OFF_GRID",
    "ACCEPTED", "REPLACES", "REJECTED", "DUPLICATE", "PAST", "AHEAD", "STALE",
    "BurstLog", "SyncCounts", "Ready", "Event", "StepSync", "GuardCounts", "FaultGuard",
]

TEMPERATURE = "temperature"
FORECAST = "forecast"
CLOCK = "clock"  # /clock (only counted: foreign)

# Why a value cannot be data (Problem.reason).
NOT_A_NUMBER = "not_a_number"
NOT_FINITE = "not_finite"
OUT_OF_RANGE = "out_of_range"
WRONG_SHAPE = "wrong_shape"  # forecast: wrong length, layout or step_s
OFF_GRID = "off_grid"  # stamp (or step) cannot be read as a step

# What :func:`admission` decides for one message.
ACCEPTED = "accepted"  # the step's sample (first valid message)
REPLACES = "replaces"  # a valid message replacing a rejected one while its step waits
REJECTED = "rejected"  # first message of its step, but not data: the step's sample is missing
DUPLICATE = "duplicate"  # a second message for a step
PAST = "out_of_order"  # for a step already run (not seen before): the history never goes back
AHEAD = "ahead"  # more than max_ahead steps ahead of the plant's clock
STALE = "stale"  # received after the plant's clock of a later step

#: How many steps ahead of the plant's /clock a message may be (StepSync's default).
MAX_AHEAD = 1


class Problem(str):
    """Why a value cannot be data: the text (the string itself) and a short ``reason`` code.

    Parameters
    ----------
    text : str
        The explanation, naming the value and what was expected.
    reason : str
        One of NOT_A_NUMBER, NOT_FINITE, OUT_OF_RANGE, WRONG_SHAPE, OFF_GRID (for counting).
    """

    reason: str

    def __new__(cls, text: str, reason: str) -> "Problem":
        obj = super().__new__(cls, text)
        obj.reason = reason
        return obj


# --------------------------------------------------------------------------------------------
# Checks of single values
# --------------------------------------------------------------------------------------------

def temperature_problem(y: object, lo: float, hi: float) -> Optional[str]:
    """Why ``y`` cannot be a zone temperature in degC, or None if it can.

    Parameters
    ----------
    y : object
        The received value.
    lo, hi : float
        Physical range [degC].

    Returns
    -------
    str or None
        The reason, or None for a valid temperature.
    """
    try:
        v = float(y)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return Problem(f"{y!r} is not a number", NOT_A_NUMBER)
    if not math.isfinite(v):
        return Problem(f"{v!r} is not finite", NOT_FINITE)
    if not lo <= v <= hi:
        return Problem(f"{v:g} degC is outside the physical range [{lo:g}, {hi:g}] degC",
                       OUT_OF_RANGE)
    return None


def forecast_problem(data: np.ndarray, tf: int, *,
                     ambient_range: Optional[Tuple[float, float]] = None,
                     solar_range: Optional[Tuple[float, float]] = None) -> Optional[str]:
    """Why ``data`` cannot be a forecast of tf steps x [ambient, solar], or None if it can.

    Parameters
    ----------
    data : numpy.ndarray
        The received forecast.
    tf : int
        Expected number of rows.
    ambient_range : tuple of float or None, optional
        (min, max) degC of a plausible ambient temperature; None: any finite value.
    solar_range : tuple of float or None, optional
        (min, max) W/m2 of a plausible solar radiation; None: any finite value.

    Returns
    -------
    str or None
        The reason, or None for a valid forecast.

    Notes
    -----
    A finite but absurd value (1e300 degC) would reach the QP's linear term and make OSQP
    report non-convexity or fail; the ranges keep such values out like non-finite ones.
    """
    if data.shape != (tf, 2):
        return Problem(f"{data.size} values in {' x '.join(map(str, data.shape))}: expected "
                       f"{tf} x 2", WRONG_SHAPE)
    bad = int(np.count_nonzero(~np.isfinite(data)))
    if bad:
        return Problem(f"{bad} of its {data.size} values are not finite", NOT_FINITE)
    for col, rng, what, unit in ((0, ambient_range, "ambient", "degC"),
                                 (1, solar_range, "solar", "W/m2")):
        if rng is None:
            continue
        lo, hi = rng
        values = data[:, col]
        outside = np.flatnonzero((values < lo) | (values > hi))
        if outside.size:
            i = int(outside[0])
            return Problem(f"{outside.size} {what} value(s) outside the physical range "
                           f"[{lo:g}, {hi:g}] {unit} (first: {values[i]:g} {unit} at lead {i})",
                           OUT_OF_RANGE)
    return None


def forecast_of_message(msg: object, rows: int
                        ) -> Tuple[int, Optional[np.ndarray], Optional[Problem]]:
    """(step, rows x 2 array, layout problem) of a ``deepc_ros_interfaces/Forecast``.

    The controller node and the bag reader (:mod:`deepc_ros.bags.recorded`) both read a
    forecast message with this function (rclpy's message class and mcap_ros2's decoded object
    alike). The step is ``first_step``; the data (columns ambient, solar) are None and the
    problem names the fault if the message does not hold ``rows`` values of each, ``step_s``
    apart. The numbers are checked by :func:`forecast_problem` (in :meth:`StepSync.forecast`).

    Parameters
    ----------
    msg : object
        The message (fields ``first_step``, ``step_s``, ``ambient_degc``, ``solar_w_m2``).
    rows : int
        Rows expected (the controller's tf).

    Returns
    -------
    tuple
        (step, data or None, Problem or None).
    """
    from deepc_ros.config import DT_S as STEP_S  # the wire's step (wire.STEP_S is this)

    m: Any = msg
    k = int(m.first_step)
    n_amb, n_sol = len(m.ambient_degc), len(m.solar_w_m2)
    if n_amb != rows or n_sol != rows:
        return k, None, Problem(f"{n_amb} ambient and {n_sol} solar values: expected {rows} "
                                "of each", WRONG_SHAPE)
    if m.step_s != STEP_S:
        return k, None, Problem(f"step_s {m.step_s!r}: expected {STEP_S:g} s", WRONG_SHAPE)
    return k, np.column_stack((np.asarray(m.ambient_degc, dtype=float),
                               np.asarray(m.solar_w_m2, dtype=float))), None


def shifted_forecast(forecast: np.ndarray, shift: int) -> np.ndarray:
    """The forecast of a step ``shift`` steps later: rows moved up, the last row repeated.

    Parameters
    ----------
    forecast : numpy.ndarray
        Forecast of shape (tf, 2).
    shift : int
        Steps (negative counts as 0).

    Returns
    -------
    numpy.ndarray
        A new array of the same shape.
    """
    f = np.asarray(forecast, dtype=float)
    shift = max(0, int(shift))
    if shift == 0:
        return f.copy()
    if shift >= f.shape[0]:
        return np.repeat(f[-1:], f.shape[0], axis=0)
    return np.vstack([f[shift:], np.repeat(f[-1:], shift, axis=0)])


# --------------------------------------------------------------------------------------------
# Rate-limited warnings
# --------------------------------------------------------------------------------------------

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


# --------------------------------------------------------------------------------------------
# Pairing by step
# --------------------------------------------------------------------------------------------

@dataclass
class SyncCounts:
    """Messages not used as they came, by reason (each message counted once), and step gaps.

    Attributes
    ----------
    rejected_temperatures : int
        Not finite, outside the physical range, or stamp off the step grid.
    rejected_forecasts : int
        Wrong length or layout, not finite, outside the physical ranges, or no step.
    duplicates : int
        A second message for a step already received.
    out_of_order : int
        For a step already run or abandoned.
    stale : int
        Arrived after the plant's /clock of a later step.
    foreign : int
        /clock, measurements and forecasts from a publisher other than the paired plant.
    skipped_steps : int
        Steps never run between two that were.
    time_jumps : int
        /clock went backwards (the plant restarted).
    timed_out : int
        Steps run at their deadline (``sample_timeout``) without a valid sample of each kind
        from the plant (the missing one substituted).
    """

    rejected_temperatures: int = 0  # not finite, outside the physical range, stamp off the grid
    rejected_forecasts: int = 0  # wrong length or layout, not finite, implausible, no step
    duplicates: int = 0  # a second message for a step already received
    out_of_order: int = 0  # for a step already run or abandoned
    stale: int = 0  # arrived after the plant's /clock of a later step
    foreign: int = 0  # not from the paired plant: never used
    skipped_steps: int = 0  # steps never run between two that were
    time_jumps: int = 0  # /clock went backwards (the plant restarted)
    timed_out: int = 0  # steps run at their deadline (sample_timeout), a sample substituted

    @property
    def bad_messages(self) -> int:
        return (self.rejected_temperatures + self.rejected_forecasts + self.duplicates
                + self.out_of_order + self.stale + self.foreign)

    def as_dict(self) -> Dict[str, int]:
        """The counts by name, plus their total ``bad_messages``.

        Returns
        -------
        dict of str to int
            The counts.
        """
        d = {f.name: int(getattr(self, f.name)) for f in fields(self)}
        d["bad_messages"] = self.bad_messages
        return d


@dataclass
class Ready:
    """A step to run: its measurement and forecast, None where rejected (to be substituted).

    Attributes
    ----------
    k : int
        Step.
    y : float or None
        Measurement [degC], or None.
    forecast : numpy.ndarray or None
        Forecast (tf, 2), or None.
    frame_id : str
        Frame id of the measurement message.
    skipped : int
        Steps since the last one run that never ran.
    """

    k: int
    y: Optional[float]
    forecast: Optional[np.ndarray]
    frame_id: str = ""
    skipped: int = 0  # steps since the last one run that never ran


Event = Ready


class _Recent:
    """A bounded set of recent steps."""

    def __init__(self, size: int) -> None:
        self._order: Deque[int] = deque()
        self._set: set = set()
        self._size = size

    def add(self, k: int) -> None:
        if k in self._set:
            return
        self._order.append(k)
        self._set.add(k)
        while len(self._order) > self._size:
            self._set.discard(self._order.popleft())

    def __contains__(self, k: object) -> bool:
        return k in self._set

    def clear(self) -> None:
        self._order.clear()
        self._set.clear()


def admission(k: int, valid: bool, *, seen: bool, pending: Optional[bool], last_run: int,
              clock_k: Optional[int], max_ahead: int = MAX_AHEAD, stale: bool = False) -> str:
    """What the controller does with one message of one kind for step k: the single rule.

    :class:`StepSync` (the controller node) and :class:`StepAdmission` (the bag reader, which
    sees the recorded messages afterwards) both decide with this function, so that a bag tool
    uses, step by step, the sample the controller used.

    Parameters
    ----------
    k : int
        The message's step.
    valid : bool
        Whether its value can be data (:func:`temperature_problem`, :func:`forecast_problem`).
    seen : bool
        Whether a message of this kind for step k came before (valid or not).
    pending : bool or None
        The step's sample while the step waits: None: none yet (or the step ran), True: a valid
        one, False: a rejected one.
    last_run : int
        The last step the controller ran (-1: none).
    clock_k : int or None
        The plant's step (/clock); None: unknown.
    max_ahead : int, optional
        How many steps ahead of ``clock_k`` (or of ``last_run``, if later) a message may be.
    stale : bool, optional
        It was received after the plant's /clock of a later step (the controller's receive
        times; a bag does not have them).

    Returns
    -------
    str
        ACCEPTED (the step's sample), REPLACES (a valid message replacing a rejected one while
        the step waits), REJECTED (the step's sample is missing: substituted), or, ignored,
        DUPLICATE (a second message for a step), PAST (for a step already run), STALE, AHEAD.
    """
    if k <= last_run:
        return DUPLICATE if seen else PAST  # the history never moves backwards
    if pending is not None:
        return REPLACES if (valid and not pending) else DUPLICATE  # the first valid one wins
    if stale:
        return STALE
    # A bogus stamp must not take the loop into the future. (Measured from the last step run
    # too: a /clock stream matched after the loop's other topics catches up from behind.)
    if clock_k is not None and k > max(clock_k, last_run) + max_ahead:
        return AHEAD
    return ACCEPTED if valid else REJECTED


class StepAdmission:
    """The controller's choice of one message per step, for messages of one kind seen later.

    The bag reader feeds the recorded messages of one topic, in receive (log-time) order,
    through :meth:`offer`; each is decided by :func:`admission`, the controller's rule, and
    what is not used is counted by reason in ``skipped``.

    Parameters
    ----------
    max_ahead : int, optional
        How many steps ahead of the plant's clock a message may be (the controller's).

    Attributes
    ----------
    values : dict of int to object
        Step -> the value used (None: only rejected messages came; the controller substituted).
    skipped : dict of str to int
        Reason -> messages not used: the :class:`Problem` reason of a value that cannot be
        data (not_finite, out_of_range, wrong_shape, off_grid, ...), else why it came at the
        wrong time (duplicate, out_of_order, ahead).
    """

    def __init__(self, max_ahead: int = MAX_AHEAD) -> None:
        self.max_ahead = int(max_ahead)
        self.values: Dict[int, object] = {}
        self.skipped: Dict[str, int] = {}

    def skip(self, reason: str) -> None:
        """Count one message not used.

        Parameters
        ----------
        reason : str
            Why.
        """
        self.skipped[reason] = self.skipped.get(reason, 0) + 1

    def offer(self, k: Optional[int], value: object, problem: Optional[str] = None, *,
              last_run: int = -1, clock_k: Optional[int] = None) -> str:
        """One message for step k, decided by :func:`admission`.

        Parameters
        ----------
        k : int or None
            Its step; None: it cannot be read (off the step grid): rejected. (The controller
            counts such a message for the step still waiting, where the next valid message
            replaces it; so the sample used is the same.)
        value : object
            The value.
        problem : str or None, optional
            Why the value cannot be data (a :class:`Problem` names its reason), or None.
        last_run : int, optional
            The last step the controller had run when the message came (-1: none).
        clock_k : int or None, optional
            The plant's step then; None: unknown.

        Returns
        -------
        str
            The verdict (see :func:`admission`).
        """
        reason = getattr(problem, "reason", None) or ("off_grid" if k is None else "rejected")
        if k is None:
            self.skip(reason)
            return REJECTED
        pending = (self.values[k] is not None) if k in self.values and k > last_run else None
        verdict = admission(k, problem is None, seen=k in self.values, pending=pending,
                            last_run=last_run, clock_k=clock_k, max_ahead=self.max_ahead)
        if verdict in (ACCEPTED, REPLACES):
            self.values[k] = value
        elif verdict == REJECTED:
            self.values[k] = None
            self.skip(reason)
        else:  # ignored; counted under its value's problem if it has one (more telling)
            self.skip(reason if problem is not None else verdict)
        return verdict

    def used(self) -> Dict[int, object]:
        """Step -> the value used, for the steps that had a valid one.

        Returns
        -------
        dict of int to object
            The accepted values.
        """
        return {k: v for k, v in self.values.items() if v is not None}


class StepSync:
    """Pairs each step's measurement with its forecast and decides which step runs (module doc).

    Parameters
    ----------
    tf : int
        Forecast rows expected.
    temperature_range : tuple of float, optional
        (min, max) degC of a valid measurement.
    log : BurstLog or None, optional
        Where fault lines go; None makes a new one.
    can_run : callable or None, optional
        ``can_run(y_missing, forecast_missing)``: whether the controller can substitute what is
        missing; a step waits (for a valid correction) while it cannot. None: always.
    on_restart : callable or None, optional
        ``on_restart(k, previous)``, called when /clock jumps back from step ``previous`` to
        ``k``, before any step of the new run is returned.
    pending_limit : int, optional
        Most messages of one kind waiting for their step.
    memory : int, optional
        Recent steps remembered per kind (to recognise duplicates).
    max_ahead : int, optional
        How many steps ahead of the plant's /clock a message may be.
    forecast_ranges : tuple of two (min, max) tuples or None, optional
        Plausible (ambient degC, solar W/m2) of a forecast (:func:`forecast_problem`); None:
        any finite value.
    sample_timeout : float or None, optional
        The step's deadline [s] from its /clock (or its first sample): a step still waiting then
        for a valid sample runs with the missing one substituted (:meth:`expire`). None: no
        deadline (a step waits until a later one runs).
    clock : callable, optional
        Monotonic time in seconds (a test passes a fake one).

    Notes
    -----
    Every message may come with its receive time (``received_ns``, the middleware's): a sample
    is stale if it was received after the /clock of a later step was, whenever it is processed;
    so a controller that is merely slow still answers every step whose data came in time.
    Without receive times the /clock processed so far decides.

    A rejected sample is *final* when it is known to be the plant's one sample of its step (the
    node knows its publisher: the plant publishes one per step and topic): the step runs at once
    with it substituted. A rejected sample that is not final never takes the step's slot: the
    step waits for a valid sample until its deadline (``sample_timeout``, :meth:`expire`), a
    final one, or a known loss (:meth:`lost`), and substitutes only then.
    """

    def __init__(self, tf: int, temperature_range: Tuple[float, float] = (-40.0, 60.0),
                 log: Optional[BurstLog] = None,
                 can_run: Optional[Callable[[bool, bool], bool]] = None,
                 on_restart: Optional[Callable[[int, int], None]] = None,
                 pending_limit: int = 64, memory: int = 512, max_ahead: int = MAX_AHEAD,
                 forecast_ranges: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None,
                 sample_timeout: Optional[float] = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.tf = int(tf)
        self.forecast_ranges = forecast_ranges
        self.lo, self.hi = (float(v) for v in temperature_range)
        self.log = log if log is not None else BurstLog()
        self._can_run = can_run or (lambda y_missing, f_missing: True)
        self._on_restart = on_restart
        self._pending_limit = pending_limit
        self.max_ahead = int(max_ahead)
        self.last_k = -1  # last step run, -1: none since start or restart
        self.clock_k: Optional[int] = None  # the plant's current step, from /clock
        self._clock_received: Dict[int, Optional[int]] = {}  # step -> receive time of its /clock
        # pending[kind][k] = (value or None if rejected, frame_id, receive time)
        self._pending: Dict[str, Dict[int, Tuple[Optional[object], str, Optional[int]]]] = {
            TEMPERATURE: {}, FORECAST: {}}
        self._seen = {TEMPERATURE: _Recent(memory), FORECAST: _Recent(memory)}
        # Messages taken for old ones just before a restart of the plant became visible on /clock.
        self._late: Deque[Tuple[str, int, Optional[object], str, Optional[int]]] = deque(maxlen=16)
        self.counts = SyncCounts()
        self.sample_timeout = None if sample_timeout is None else float(sample_timeout)
        self._now = clock
        # Steps whose rejected sample of a kind is not final (a valid one may still come).
        self._tentative: Dict[str, set] = {TEMPERATURE: set(), FORECAST: set()}
        self._due: Dict[int, float] = {}  # step -> when its deadline started (monotonic)
        self._expired: set = set()  # steps past their deadline: run with what they have
        # kind -> receive time of a message behind a queue overflow seen before the next /clock
        self._overflow_after: Dict[str, int] = {}

    # -- messages ---------------------------------------------------------------------------
    def temperature(self, k: Optional[int], y: object, frame_id: str = "",
                    received_ns: Optional[int] = None, final: bool = True) -> List[Event]:
        """A measurement for step k.

        Parameters
        ----------
        k : int or None
            Its step (None: its stamp is off the step grid).
        y : object
            The value, checked here.
        frame_id : str, optional
            Frame id of the message.
        received_ns : int or None, optional
            The middleware's receive time [ns].
        final : bool, optional
            It is the plant's one sample of its step (class doc); False: a rejected one waits
            for a valid one until the step's deadline.

        Returns
        -------
        list of Ready
            The steps that can run now, in order.
        """
        problem = None
        if k is None:
            k = self._waiting_step(TEMPERATURE)
            problem = Problem("its stamp is not on the 600 s step grid", OFF_GRID)
        else:
            problem = temperature_problem(y, self.lo, self.hi)
        value = None if problem else float(y)  # type: ignore[arg-type]
        return self._offer(TEMPERATURE, k, value, frame_id, problem, received_ns, final=final)

    def forecast(self, k: Optional[int], data: Optional[np.ndarray],
                 problem: Optional[str] = None, received_ns: Optional[int] = None,
                 final: bool = True) -> List[Event]:
        """A forecast for step k; the numbers are checked here.

        Parameters
        ----------
        k : int or None
            Its step (None: its step cannot be read).
        data : numpy.ndarray or None
            The forecast, (tf, 2) or flat.
        problem : str or None, optional
            A layout fault found by the caller.
        received_ns : int or None, optional
            The middleware's receive time [ns].
        final : bool, optional
            As for :meth:`temperature`.

        Returns
        -------
        list of Ready
            The steps that can run now, in order.
        """
        if k is None:
            k = self._waiting_step(FORECAST)
            problem = problem or Problem("its step cannot be read", OFF_GRID)
        if problem is None:
            if data is None:
                problem = Problem("no data", WRONG_SHAPE)
            else:
                data = np.asarray(data, dtype=float)
                if data.ndim == 1 and data.size == 2 * self.tf:
                    data = data.reshape(self.tf, 2)
                ambient, solar = self.forecast_ranges or (None, None)
                problem = forecast_problem(data, self.tf, ambient_range=ambient,
                                           solar_range=solar)
        value = None if problem else np.array(data, dtype=float)
        return self._offer(FORECAST, k, value, "", problem, received_ns, final=final)

    def clock(self, k: Optional[int], received_ns: Optional[int] = None) -> List[Event]:
        """Simulation time of the plant (its step); backwards means the plant restarted.

        Backwards: before the last /clock, or, if none came yet, more than ``pending_limit``
        steps before the last step run. A controller started while the loop runs may match
        the measurement's publisher before the /clock's and run a few steps before its first
        /clock arrives (repaired, in a burst): that /clock catches up and is no restart.

        Parameters
        ----------
        k : int or None
            The plant's step (None is ignored).
        received_ns : int or None, optional
            The middleware's receive time [ns].

        Returns
        -------
        list of Ready
            The steps that can run now, in order.
        """
        if k is None:
            return []
        # Before any /clock: steps run far beyond it were a run the plant never reached (it
        # restarted). A few steps beyond it are this plant's /clock, whose subscription matched
        # after the measurement's (discovery is per topic): it catches up, as later ones do.
        behind = self.clock_k is None and self.last_k > k + self._pending_limit
        if (self.clock_k is not None and k < self.clock_k) or behind:
            previous = max(self.clock_k if self.clock_k is not None else -1, self.last_k)
            self.counts.time_jumps += 1
            self.log.warning(f"/clock jumped back from step {previous} to step {k}: the plant "
                             "restarted; pending data dropped, the controller's history restarts")
            for pending in self._pending.values():
                pending.clear()
            for seen in self._seen.values():
                seen.clear()
            self._clock_received = {k: received_ns}
            self._forget_waits()
            self.last_k = -1
            self.clock_k = k
            if self._on_restart is not None:
                self._on_restart(k, previous)
            events: List[Event] = []
            late = [m for m in self._late if m[1] >= k]
            self._late.clear()
            for kind, kk, value, frame, recv in late:  # they belonged to the new run after all
                events += self._offer(kind, kk, value, frame, None, recv, recount=False)
            return events
        self.clock_k = k
        self._clock_received.setdefault(k, received_ns)
        if k > self.last_k:
            self._due.setdefault(k, self._now())
            while len(self._due) > self._pending_limit:
                self._due.pop(min(self._due))
        while len(self._clock_received) > 64:
            self._clock_received.pop(min(self._clock_received))
        # A queue that overflowed before this /clock was processed, with messages received
        # after it: the plant's sample of this step, published right after it, was dropped.
        notes, self._overflow_after = self._overflow_after, {}
        clock_ns = self._clock_received.get(k)
        if k > self.last_k and clock_ns:
            events: List[Event] = []
            for kind, after_ns in notes.items():
                if after_ns >= clock_ns:
                    events += self.lost(kind, k)
            if events:
                return events + self._collect()
        return self._collect()  # a step whose data came ahead of its /clock may run now

    def waiting(self) -> bool:
        """Whether a step that has not run yet has its measurement (it waits for the rest).

        Returns
        -------
        bool
            True while such a step is pending.
        """
        return any(j > self.last_k for j in self._pending[TEMPERATURE])

    def foreign(self, kind: str, text: str) -> None:
        """Count one message that is not from the paired plant (never used).

        Parameters
        ----------
        kind : str
            TEMPERATURE, FORECAST or ``"clock"``.
        text : str
            Who sent it, for the (rate-limited) warning.
        """
        self.counts.foreign += 1
        self.log.fault("foreign", f"{kind} from {text} ignored: not the paired plant")

    def next_deadline(self) -> Optional[float]:
        """When the earliest waiting step's deadline passes (monotonic s), or None.

        Returns
        -------
        float or None
            The time :meth:`expire` should be called at; None while no step waits for one.
        """
        if self.sample_timeout is None:
            return None
        waiting = [t for j, t in self._due.items() if j > self.last_k and j not in self._expired
                   and self._incomplete(j)]
        return min(waiting) + self.sample_timeout if waiting else None

    def expire(self, now: Optional[float] = None) -> List[Event]:
        """Run the steps whose deadline has passed with what they have, substituting the rest.

        A step past its deadline (``sample_timeout`` after its /clock or first sample) that has
        at least one sample but lacks a valid one of a kind from the plant (only a rejected one
        that is not final, or none at all) runs with that one substituted; counted in
        ``timed_out``. A step for which nothing came waits (a later step resynchronises).

        Parameters
        ----------
        now : float or None, optional
            Monotonic time [s]; None: the clock's.

        Returns
        -------
        list of Ready
            The steps that can run now.
        """
        if self.sample_timeout is None:
            return []
        now = self._now() if now is None else now
        expired = [j for j, t in self._due.items()
                   if j > self.last_k and j not in self._expired
                   and now - t >= self.sample_timeout and self._incomplete(j)
                   and any(j in p for p in self._pending.values())
                   and (self.clock_k is None or j >= self.clock_k)]
        for j in expired:
            self._give_up(j, f"no valid sample from the plant within sample_timeout="
                             f"{self.sample_timeout:g} s")
        return self._collect() if expired else []

    def lost(self, kind: str, k: int) -> List[Event]:
        """The plant's sample of ``kind`` for step k is known lost: do not wait for it.

        The node knows it from a gap in the plant publisher's sequence numbers, or its queue
        overflowing after the step's /clock came. The step runs as soon as it has its other
        sample, with this one substituted.

        Parameters
        ----------
        kind : str
            TEMPERATURE or FORECAST.
        k : int
            The step.

        Returns
        -------
        list of Ready
            The steps that can run now.
        """
        own = self._pending[kind]
        if k <= self.last_k or (k in own and own[k][0] is not None):
            return []
        own.setdefault(k, (None, "", None))
        self._tentative[kind].discard(k)
        self._seen[kind].add(k)
        self.log.fault("lost", f"{kind} for step {k} lost before it was taken; the controller "
                       "substitutes it")
        return self._collect()

    # -- internals ----------------------------------------------------------------------------
    def _arrived_late(self, k: int, received_ns: Optional[int]) -> bool:
        """Whether a sample of step k came after the plant had moved on to a later step."""
        if received_ns is None:
            return self.clock_k is not None and k < self.clock_k
        clocks = self._clock_received
        later = max(clocks, default=k) - k  # usually 0 or 1: look up those steps, not all 64
        if later <= len(clocks):
            steps = (clocks.get(j) for j in range(k + 1, k + 1 + later))
        else:
            steps = (t for j, t in clocks.items() if j > k)
        return any(t is not None and t <= received_ns for t in steps)

    def _waiting_step(self, kind: str) -> int:
        """The next step still waiting for a sample of ``kind``."""
        own = self._pending[kind]
        other = self._pending[FORECAST if kind == TEMPERATURE else TEMPERATURE]
        candidates = [j for j in other if j not in own or own[j][0] is None]
        if candidates:
            return min(candidates)
        nxt = self.last_k + 1
        if self.clock_k is not None:
            nxt = max(nxt, self.clock_k)
        return nxt

    def overflowed(self, kind: str, received_ns: Optional[int]) -> List[Event]:
        """A queue of ``kind`` dropped messages (a gap in another publisher's sequence numbers).

        If the plant's current step (its last /clock) still lacks its sample of ``kind`` and a
        message received after that /clock came behind the gap, the plant's sample, published
        right after its /clock, was among those dropped: it is :meth:`lost`. If that /clock is
        not processed yet (its queue is drained after this one), the note waits for it.

        Parameters
        ----------
        kind : str
            TEMPERATURE or FORECAST.
        received_ns : int or None
            Receive time of the first message after the gap [ns] (None or 0: unknown).

        Returns
        -------
        list of Ready
            The steps that can run now.
        """
        k = self.clock_k
        if k is None or k <= self.last_k:
            # The step's /clock is not processed yet (its queue is drained after this one):
            # judged when it is (:meth:`clock`).
            if received_ns:
                self._overflow_after[kind] = max(received_ns, self._overflow_after.get(kind, 0))
            return []
        own = self._pending[kind]
        if k in own and k not in self._tentative[kind]:
            return []  # the step has the plant's sample
        clock_ns = self._clock_received.get(k)
        if received_ns and clock_ns is not None and received_ns < clock_ns:
            return []  # dropped before the step's /clock: not its sample
        return self.lost(kind, k)

    def _incomplete(self, j: int) -> bool:
        """Step j still lacks a sample of a kind (none, or a rejected one that is not final)."""
        return any(j not in self._pending[kind] or j in self._tentative[kind]
                   for kind in (TEMPERATURE, FORECAST))

    def _give_up(self, j: int, why: str) -> None:
        """Stop waiting for step j's missing samples: they are substituted."""
        missing = [kind for kind in (TEMPERATURE, FORECAST)
                   if j not in self._pending[kind] or j in self._tentative[kind]]
        for kind in missing:
            self._pending[kind].setdefault(j, (None, "", None))
            self._tentative[kind].discard(j)
            self._seen[kind].add(j)
        self._expired.add(j)
        self.counts.timed_out += 1
        self.log.fault("deadline", f"step {j}: {why}; {' and '.join(missing)} substituted")

    def _forget_waits(self) -> None:
        for waiting in self._tentative.values():
            waiting.clear()
        self._due.clear()
        self._expired.clear()
        self._overflow_after.clear()

    def _ignore(self, reason: str, kind: str, k: int, text: str, recount: bool) -> List[Event]:
        if recount:
            setattr(self.counts, reason, getattr(self.counts, reason) + 1)
            self.log.fault(reason, f"{kind} for step {k} ignored: {text}")
        return []

    def _offer(self, kind: str, k: int, value: Optional[object], frame_id: str,
               problem: Optional[str], received_ns: Optional[int] = None,
               recount: bool = True, final: bool = True) -> List[Event]:
        own = self._pending[kind]
        seen = self._seen[kind]
        pending = None if k not in own else own[k][0] is not None
        verdict = admission(k, value is not None, seen=k in seen, pending=pending,
                            last_run=self.last_k, clock_k=self.clock_k, max_ahead=self.max_ahead,
                            stale=(k > self.last_k and pending is None
                                   and self._arrived_late(k, received_ns)))
        if verdict == DUPLICATE and k <= self.last_k:
            return self._ignore("duplicates", kind, k, "a second message for a step "
                                "already run", recount)
        if verdict == PAST:
            if recount:
                self._late.append((kind, k, value, frame_id, received_ns))
            return self._ignore("out_of_order", kind, k, f"step {k} is past (last run "
                                f"{self.last_k}); the history never moves backwards", recount)
        if verdict == REPLACES:
            own[k] = (value, frame_id, received_ns)  # a valid sample replaces a rejected one
            self._tentative[kind].discard(k)
            return self._collect()
        if verdict == DUPLICATE:
            events = self._ignore("duplicates", kind, k, "a second message for this step",
                                  recount)
            if pending is False and final and k in self._tentative[kind]:
                # The plant's own sample, rejected too: no valid one will come.
                self._tentative[kind].discard(k)
                events += self._collect()
            return events
        if verdict == STALE:
            return self._ignore("stale", kind, k, f"it came after the plant's /clock had moved "
                                f"past step {k} (now {self.clock_k})", recount)
        if verdict == AHEAD:
            return self._ignore("out_of_order", kind, k, f"ahead of the plant's step "
                                f"{self.clock_k} (/clock)", recount)
        if problem is not None and recount:
            if kind == TEMPERATURE:
                self.counts.rejected_temperatures += 1
            else:
                self.counts.rejected_forecasts += 1
            self.log.fault(kind, f"{kind} for step {k} rejected: {problem}; the controller "
                           "substitutes it")
        own[k] = (value, frame_id, received_ns)
        seen.add(k)
        if value is None and not final:
            self._tentative[kind].add(k)  # the slot stays open for a valid sample
        if k > self.last_k:
            self._due.setdefault(k, self._now())
        while len(own) > self._pending_limit:
            own.pop(min(own))
        return self._collect()

    def _runnable(self, j: int) -> bool:
        """Step j has both samples, in time, and is not beyond the plant's clock."""
        t, f = self._pending[TEMPERATURE].get(j), self._pending[FORECAST].get(j)
        if t is None or f is None:
            return False
        if j not in self._expired and (j in self._tentative[TEMPERATURE]
                                       or j in self._tentative[FORECAST]):
            return False  # a rejected sample does not take the slot: wait for a valid one
        if self.clock_k is not None and j > self.clock_k + self.max_ahead:
            return False
        # without receive times, what the /clock processed so far says
        return not any(e[2] is None and self._arrived_late(j, None) for e in (t, f))

    def _collect(self) -> List[Event]:
        temps, fcs = self._pending[TEMPERATURE], self._pending[FORECAST]
        both = [j for j in temps if j in fcs and self._runnable(j)]
        if not both:
            return []
        k = max(both)  # the newest complete step; older incomplete ones can no longer be used
        y, frame_id, _ = temps[k]
        forecast = fcs[k][0]
        if not self._can_run(y is None, forecast is None):
            return []  # nothing to substitute with yet: wait for a valid sample
        for pending in (temps, fcs):
            for j in [j for j in pending if j <= k]:
                del pending[j]
        for waiting in self._tentative.values():
            waiting.difference_update([j for j in waiting if j <= k])
        for j in [j for j in self._due if j <= k]:
            del self._due[j]
        self._expired.difference_update([j for j in self._expired if j <= k])
        skipped = k - self.last_k - 1 if self.last_k >= 0 else 0
        if skipped:
            self.counts.skipped_steps += skipped
            self.log.fault("skipped", f"steps {self.last_k + 1}..{k - 1} never ran (no complete "
                           f"data in time); resynchronising at step {k}")
        self.last_k = k
        return [Ready(k, None if y is None else float(y),  # type: ignore[arg-type]
                      None if forecast is None else np.asarray(forecast), frame_id, skipped)]


# --------------------------------------------------------------------------------------------
# Substitution and resynchronisation around the controller
# --------------------------------------------------------------------------------------------

@dataclass
class GuardCounts:
    """What the guard substituted or restarted, and what the controller had to fall back on.

    Attributes
    ----------
    substituted_temperatures, substituted_forecasts : int
        Samples made up (predicted measurement, shifted forecast).
    filled_steps : int
        Skipped steps refilled into the history.
    history_restarts : int
        History (and an unfinished identification) started over.
    safe_inputs : int
        Steps that applied safe_input (fallback limit, or a guard).
    nonfinite_commands : int
        A command that was not finite, replaced by safe_input.
    """

    substituted_temperatures: int = 0
    substituted_forecasts: int = 0
    filled_steps: int = 0  # skipped steps refilled into the history
    history_restarts: int = 0  # history (and an unfinished identification) started over
    safe_inputs: int = 0  # steps that applied safe_input (fallback limit, or a guard)
    nonfinite_commands: int = 0  # a command that was not finite, replaced by safe_input

    def as_dict(self) -> Dict[str, int]:
        """The counts by name.

        Returns
        -------
        dict of str to int
            The counts.
        """
        return {f.name: int(getattr(self, f.name)) for f in fields(self)}


class FaultGuard:
    """Runs a :class:`ClosedLoopController` step from whatever arrived (module doc).

    ``step(k, y, forecast)`` accepts y None (or not finite, or outside the physical range) and
    forecast None (or not finite, or outside the physical ranges); steps must increase. The last
    step's flags are in ``substituted``, ``forecast_substituted``, ``filled``, ``restarted``.

    Parameters
    ----------
    ctrl : ClosedLoopController
        The controller to run.
    log : BurstLog or None, optional
        Where fault lines go; None makes a new one.
    """

    def __init__(self, ctrl: "ClosedLoopController", log: Optional[BurstLog] = None) -> None:
        self.ctrl = ctrl
        self.log = log if log is not None else BurstLog()
        self.counts = GuardCounts()
        self.last_k: Optional[int] = None  # last step with a continuous history up to it
        self.last_y: Optional[Tuple[int, float]] = None  # last valid measurement
        self.last_forecast: Optional[Tuple[int, np.ndarray]] = None  # last valid forecast
        self.last_command: Optional[float] = None
        self._y_next: Optional[float] = None  # prediction of the next measurement
        self.substituted = False
        self.forecast_substituted = False
        self.filled = 0
        self.restarted = False
        self._restart_pending = False

    @property
    def cfg(self):  # noqa: ANN201
        return self.ctrl.cfg

    def can_run(self, y_missing: bool, forecast_missing: bool) -> bool:
        """Whether a step with these samples missing can be made up.

        Parameters
        ----------
        y_missing, forecast_missing : bool
            Which samples are missing.

        Returns
        -------
        bool
            True if a substitute exists for each missing sample.
        """
        y_ok = not y_missing or self._y_next is not None or self.last_y is not None
        f_ok = not forecast_missing or self.last_forecast is not None
        return y_ok and f_ok

    def restart(self, reason: str, forget: bool = False) -> None:
        """Start the history over.

        Parameters
        ----------
        reason : str
            Logged with the warning.
        forget : bool, optional
            Also forget the last valid samples (e.g. a new plant).
        """
        self.ctrl.reset_history()
        self.last_k = None
        self._y_next = None
        if forget:
            self.last_y = None
            self.last_forecast = None
            self.last_command = None
        self.counts.history_restarts += 1
        self._restart_pending = True
        self.log.warning(f"history restarts: {reason}"
                         + (" (identification starts over)" if self.ctrl.model is None else
                            f" ({self.cfg.tini} warm-up steps with safe_input)"))

    # -- the step -----------------------------------------------------------------------------
    def step(self, k: int, y: Optional[float], forecast: Optional[np.ndarray]) -> float:
        """One controller step from whatever arrived, substituting what is missing or invalid.

        Parameters
        ----------
        k : int
            Step; must increase from call to call.
        y : float or None
            Measurement [degC], or None if missing.
        forecast : numpy.ndarray or None
            Forecast (tf, 2), or None if missing.

        Returns
        -------
        float
            The heating power to apply [W] (``safe_input`` if the controller's command is not
            finite).

        Raises
        ------
        ValueError
            If k does not increase.
        """
        cfg = self.cfg
        ctrl = self.ctrl
        y_k, f_k = self._samples(k, y, forecast)
        u = ctrl.step(k, y_k, f_k)
        status = ctrl.last
        if status is not None and status.fallback:
            self.log.fault("solver",
                           f"step {k}: OSQP {status.status or 'failed'} ({status.method}); "
                           + ("applying safe_input" if status.safe_input else
                              "previous plan shifted by one step")
                           + f" ({ctrl.consecutive_fallbacks} in a row)")
        lo, hi = ctrl.u_min, ctrl.u_max
        if not math.isfinite(u):  # never reached by the controller as built; a last line
            self.counts.nonfinite_commands += 1
            u = float(np.clip(cfg.safe_input, lo, hi))
            self.log.fault("command", f"step {k}: command not finite, applying safe_input")
        u = float(min(max(u, lo), hi))
        if status is not None:
            status.u = u
            self.counts.safe_inputs += int(status.safe_input)
        self.restarted, self._restart_pending = self._restart_pending, False
        self._y_next = self._predict_next(u)
        self.last_k = k
        self.last_command = u
        self.log.end_step()
        return u

    def hold(self, k: int, y: Optional[float], forecast: Optional[np.ndarray]) -> bool:
        """Take in step k without deciding its input: the plant holds the last command over it.

        A managed controller that is inactive does not answer its steps. The step is recorded
        as :meth:`step` records one whose input was the last command (identification sample or
        Tini history), with the same checks, substitutions and gap refill, so that a later
        :meth:`step` continues on a continuous history.

        Parameters
        ----------
        k : int
            Step; must increase from call to call.
        y : float or None
            Measurement [degC], or None if missing.
        forecast : numpy.ndarray or None
            Forecast (tf, 2), or None if missing.

        Returns
        -------
        bool
            True if recorded; False (nothing changed) when no command was sent since the start
            or since the last valid samples were forgotten: the input the plant holds is then
            unknown, and the history starts with the next :meth:`step`.

        Raises
        ------
        ValueError
            If k does not increase, or a sample is missing with nothing to substitute.
        """
        if self.last_command is None:
            return False
        y_k, f_k = self._samples(k, y, forecast)
        self.ctrl.absorb(self.last_command, f_k[0], y_k)
        self.restarted, self._restart_pending = self._restart_pending, False
        self._y_next = None  # no plan was made for this step: nothing predicts the next one
        self.last_k = k
        self.log.end_step()
        return True

    # -- internals ----------------------------------------------------------------------------
    def _samples(self, k: int, y: Optional[float], forecast: Optional[np.ndarray]
                 ) -> Tuple[float, np.ndarray]:
        """Step k's measurement and forecast, checked and substituted where invalid or missing.

        The steps skipped since the last one are refilled first (or the history restarts).
        """
        cfg = self.cfg
        if self.last_k is not None and k <= self.last_k:
            raise ValueError(f"step {k} after step {self.last_k}: steps must increase")
        y_valid = y is not None and temperature_problem(
            y, cfg.temperature_min, cfg.temperature_max) is None
        f_valid = False
        if forecast is not None:
            forecast = np.asarray(forecast, dtype=float)
            f_valid = forecast_problem(
                forecast, cfg.tf, ambient_range=(cfg.ambient_min, cfg.ambient_max),
                solar_range=(cfg.solar_min, cfg.solar_max)) is None
        self.filled = self._resync(k, float(y) if y_valid else None)  # type: ignore[arg-type]

        self.substituted = not y_valid
        if y_valid:
            y_k = float(y)  # type: ignore[arg-type]
            self.last_y = (k, y_k)
        else:
            y_k = self._substitute_y(k, y)
        self.forecast_substituted = not f_valid
        if f_valid:
            f_k = forecast
            self.last_forecast = (k, forecast.copy())  # type: ignore[union-attr]
        else:
            f_k = self._substitute_forecast(k)
        return y_k, f_k  # type: ignore[return-value]

    def _substitute_y(self, k: int, y: object) -> float:
        self.counts.substituted_temperatures += 1
        if self._y_next is not None:
            value, how = self._y_next, "its one-step prediction"
        elif self.last_y is not None:
            value, how = self.last_y[1], f"the last valid one (step {self.last_y[0]})"
        else:
            raise ValueError(f"step {k}: measurement {y!r} rejected and no valid one to substitute")
        self.log.fault("substitute_temperature",
                       f"step {k}: measurement {y!r} replaced by {how}, {value:.3f} degC")
        return float(value)

    def _substitute_forecast(self, k: int) -> np.ndarray:
        if self.last_forecast is None:
            raise ValueError(f"step {k}: forecast rejected and no valid one to substitute")
        self.counts.substituted_forecasts += 1
        j, f = self.last_forecast
        self.log.fault("substitute_forecast",
                       f"step {k}: using the forecast of step {j} shifted by {k - j} step(s)")
        return shifted_forecast(f, k - j)

    def _predict_next(self, u: float) -> Optional[float]:
        """y_{k+1} as the controller predicts it with u_k applied (None outside control)."""
        pred = self.ctrl.predict_held(u, 1)
        if pred is None or not math.isfinite(float(pred[0])):
            return None
        return float(pred[0])

    def _resync(self, k: int, y_k: Optional[float]) -> int:
        """Refill the steps skipped since the last one (or restart the history).

        Returns how many were filled.
        """
        j = self.last_k
        if j is None or k == j + 1:
            return 0
        cfg = self.cfg
        gap = k - j - 1
        last_f = self.last_forecast
        if (gap > cfg.max_gap_steps or self.last_y is None or last_f is None
                or self.last_command is None or (k - 1) - last_f[0] >= cfg.tf):
            self.restart(f"{gap} step(s) after step {j} missing (more than max_gap_steps="
                         f"{cfg.max_gap_steps} or beyond the last forecast)")
            return 0
        u_held = self.last_command
        predicted = self.ctrl.predict_held(u_held, gap + 1)  # y_{j+1..k}, input held
        if predicted is None or not np.all(np.isfinite(predicted)):
            predicted = np.full(gap + 1, self.last_y[1])
        predicted = np.asarray(predicted, dtype=float)
        if y_k is not None:  # end on the new measurement: spread the error over the gap
            predicted = predicted + (y_k - predicted[-1]) * np.arange(1, gap + 2) / (gap + 1)
        jf, f = last_f
        for i, t in enumerate(range(j + 1, k)):
            self.ctrl.absorb(u_held, f[t - jf], float(predicted[i]))
        self._y_next = float(predicted[-1])
        self.counts.filled_steps += gap
        return gap
