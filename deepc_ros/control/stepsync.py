# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Pairing measurements and forecasts by step: which step runs, and with which samples.

:class:`StepSync` admits each message (:func:`admission`), counts what it drops by reason
(:class:`SyncCounts`) and says when a step is ready (:class:`Ready`); the rules are those of
:mod:`deepc_ros.control.faults`.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, fields
from typing import Callable, Deque, Dict, List, Optional, Tuple

import numpy as np

from deepc_ros.control.burstlog import BurstLog
from deepc_ros.control.checks import (ACCEPTED, AHEAD, DUPLICATE, FORECAST, LOSS_GRACE, MAX_AHEAD,
                                      OFF_GRID, PAST, REJECTED, REPLACES, STALE, TEMPERATURE,
                                      WRONG_SHAPE, Problem, forecast_problem, temperature_problem)

__all__ = [
    "SyncCounts", "Ready", "Event", "admission", "StepAdmission", "StepSync",
]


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
    loss_grace : float, optional
        How long [s] after a step's other sample its missing sample of a kind whose queue
        overflowed is still awaited before it is presumed lost (:meth:`overflowed`).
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

    A queue overflow (:meth:`overflowed`) makes a waiting step's missing sample of that kind
    presumed lost ``loss_grace`` after the step's other sample came (:meth:`expire` with the
    queues drained, at :meth:`next_deadline` or later): the overflow is only seen when a
    message behind the dropped ones is taken, and the middleware orders its keep-last queue by
    source time, so the plant's sample, delivered late behind a flood, may be dropped on arrival
    with nothing dropped after it. A sample presumed lost that comes after all while its step
    waits replaces the substitute; one that comes after the step ran is a duplicate.
    """

    def __init__(self, tf: int, temperature_range: Tuple[float, float] = (-40.0, 60.0),
                 log: Optional[BurstLog] = None,
                 can_run: Optional[Callable[[bool, bool], bool]] = None,
                 on_restart: Optional[Callable[[int, int], None]] = None,
                 pending_limit: int = 64, memory: int = 512, max_ahead: int = MAX_AHEAD,
                 forecast_ranges: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None,
                 sample_timeout: Optional[float] = None, loss_grace: float = LOSS_GRACE,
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
        loss_grace = float(loss_grace)
        if not (math.isfinite(loss_grace) and loss_grace >= 0.0):
            raise ValueError(f"loss_grace={loss_grace!r}: expected a finite number of s >= 0")
        self.loss_grace = loss_grace
        self._now = clock
        # Steps whose rejected sample of a kind is not final (a valid one may still come).
        self._tentative: Dict[str, set] = {TEMPERATURE: set(), FORECAST: set()}
        self._due: Dict[int, float] = {}  # step -> when its deadline started (monotonic)
        self._expired: set = set()  # steps past their deadline: run with what they have
        # kind -> step -> when its first sample of that kind was offered (monotonic)
        self._came: Dict[str, Dict[int, float]] = {TEMPERATURE: {}, FORECAST: {}}
        # kind -> when its queue last overflowed since the last step ran (monotonic)
        self._overflow_at: Dict[str, float] = {}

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
            for came in self._came.values():
                came.clear()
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

        The deadline of a step waiting for a valid sample (``sample_timeout``), or the time a
        waiting step's sample is presumed lost in an overflowed queue (``loss_grace``).

        Returns
        -------
        float or None
            The time :meth:`expire` should be called at; None while no step waits for one.
        """
        times = [t for _, _, t in self._presumed_losses()]
        if self.sample_timeout is not None:
            times += [t + self.sample_timeout for j, t in self._due.items()
                      if j > self.last_k and j not in self._expired and self._incomplete(j)]
        return min(times) if times else None

    def expire(self, now: Optional[float] = None, drained: bool = True) -> List[Event]:
        """Run the steps whose deadline has passed with what they have, substituting the rest.

        With the queues drained, a waiting step whose sample of a kind is presumed lost in an
        overflowed queue (its other sample came at least ``loss_grace`` ago,
        :meth:`overflowed`) runs with it substituted, not counted as timed out. A step past its
        deadline (``sample_timeout`` after its /clock or first sample)
        that has at least one sample but lacks a valid one of a kind from the plant (only a
        rejected one that is not final, or none at all) runs with that one substituted; counted
        in ``timed_out``. A step for which nothing came waits (a later step resynchronises).

        Parameters
        ----------
        now : float or None, optional
            Monotonic time [s]; None: the clock's.
        drained : bool, optional
            Whether everything waiting in the queues was taken. False (a flood still waits in
            the measurement queue, the plant's sample may be in it): only the deadlines.

        Returns
        -------
        list of Ready
            The steps that can run now.
        """
        now = self._now() if now is None else now
        events = self._judge_losses(now) if drained else []
        if self.sample_timeout is None:
            return events
        expired = [j for j, t in self._due.items()
                   if j > self.last_k and j not in self._expired
                   and now - t >= self.sample_timeout and self._incomplete(j)
                   and any(j in p for p in self._pending.values())
                   and (self.clock_k is None or j >= self.clock_k)]
        for j in expired:
            self._give_up(j, f"no valid sample from the plant within sample_timeout="
                             f"{self.sample_timeout:g} s")
        return events + (self._collect() if expired else [])

    def lost(self, kind: str, k: int, why: str = "lost before it was taken") -> List[Event]:
        """The plant's sample of ``kind`` for step k is lost: do not wait for it.

        The step runs as soon as it has its other sample, with this one substituted. (A valid
        sample of the step that comes while it still waits replaces the substitute.)

        Parameters
        ----------
        kind : str
            TEMPERATURE or FORECAST.
        k : int
            The step.
        why : str, optional
            For the (rate-limited) warning.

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
        self.log.fault("lost", f"{kind} for step {k} {why}; the controller substitutes it")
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

    def overflowed(self, kind: str) -> None:
        """A queue of ``kind`` dropped messages (a gap in a publisher's sequence numbers).

        Until the next step runs, a waiting step that lacks the plant's sample of ``kind`` but
        has its other one presumes the missing sample lost ``loss_grace`` after that other sample
        came, or at the first :meth:`expire` after that with the queues drained: the plant
        publishes both back to back, so its sample was pushed out of the queue, or dropped on
        arrival behind the flood (a keep-last queue keeps the newest by source time). Why no
        receive time decides it: the overflow is seen when a message behind the dropped ones is
        taken, up to a queue's depth after they were received, and the plant's messages can be
        delivered hundreds of ms late behind a flood, after messages of the flood published
        later. Only an overflow since the last step ran counts: the plant publishes a
        step's samples after the previous step's command (lockstep), and a drop hits the oldest
        messages, so the overflow that took a step's sample shows after the previous step ran.

        Parameters
        ----------
        kind : str
            TEMPERATURE or FORECAST.
        """
        self._overflow_at[kind] = self._now()

    def _presumed_losses(self) -> List[Tuple[str, int, float]]:
        """(kind, step, when) of each waiting step's sample presumed lost in an overflow."""
        out: List[Tuple[str, int, float]] = []
        for kind, at in self._overflow_at.items():
            other = FORECAST if kind == TEMPERATURE else TEMPERATURE
            own, tentative = self._pending[kind], self._tentative[kind]
            for j, came in self._came[other].items():
                if (j > self.last_k and j in self._pending[other]
                        and (j not in own or j in tentative)):
                    out.append((kind, j, max(came + self.loss_grace, at)))
        return out

    def _judge_losses(self, now: float) -> List[Event]:
        """Substitute the samples presumed lost by now (:meth:`overflowed`), queues drained."""
        events: List[Event] = []
        for kind, j, t in sorted(self._presumed_losses(), key=lambda e: (e[1], e[0])):
            if t <= now:
                events += self.lost(kind, j, f"presumed lost: its queue overflowed and it did "
                                             f"not come within loss_grace={self.loss_grace:g} s "
                                             "of the step's other sample")
        return events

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
        for came in self._came.values():
            came.clear()
        self._due.clear()
        self._expired.clear()
        self._overflow_at.clear()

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
            now = self._now()
            self._due.setdefault(k, now)
            self._came[kind].setdefault(k, now)
        while len(own) > self._pending_limit:
            j = min(own)
            del own[j]
            self._came[kind].pop(j, None)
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
        for came in self._came.values():
            for j in [j for j in came if j <= k]:
                del came[j]
        self._overflow_at.clear()  # an overflow before this step cannot have taken a later one
        self._expired.difference_update([j for j in self._expired if j <= k])
        skipped = k - self.last_k - 1 if self.last_k >= 0 else 0
        if skipped:
            self.counts.skipped_steps += skipped
            self.log.fault("skipped", f"steps {self.last_k + 1}..{k - 1} never ran (no complete "
                           f"data in time); resynchronising at step {k}")
        self.last_k = k
        return [Ready(k, None if y is None else float(y),  # type: ignore[arg-type]
                      None if forecast is None else np.asarray(forecast), frame_id, skipped)]
