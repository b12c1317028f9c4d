# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Fault handling of the closed loop, without ROS: bad, missing, repeated, late and reordered data.

One import for its parts, one concern each: :mod:`~deepc_ros.control.checks` (what a sample can
be, the checks of one value), :mod:`~deepc_ros.control.stepsync` (pairing by step),
:mod:`~deepc_ros.control.guard` (substitution around the controller) and
:mod:`~deepc_ros.control.burstlog` (the log lines); a forecast message is read by
:func:`deepc_ros.ros.messages.forecast_of_message`. The rules:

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
* a queue that overflowed (a gap in a publisher's sequence numbers: a flood pushed messages out
  of the middleware's keep-last queue) while a step waits makes the plant's missing sample of that
  kind *presumed lost*: the step runs with it substituted once it has waited ``loss_grace`` after
  the step's other sample (published by the plant right before or after it), not the
  ``sample_timeout``. The overflow shows when a message behind the dropped ones is taken, not
  when the plant's sample was dropped, and the middleware's receive times do not order the
  plant's messages against the flood's, so no receive time decides it;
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

from deepc_ros.control.burstlog import BurstLog
from deepc_ros.control.checks import (ACCEPTED, AHEAD, CLOCK, DUPLICATE, FORECAST, LOSS_GRACE,
                                      MAX_AHEAD, NOT_A_NUMBER, NOT_FINITE, OFF_GRID,
                                      OUT_OF_RANGE, PAST, REJECTED, REPLACES, STALE, TEMPERATURE,
                                      WRONG_SHAPE, Problem, forecast_problem, shifted_forecast,
                                      temperature_problem)
from deepc_ros.control.guard import FaultGuard, GuardCounts
from deepc_ros.control.stepsync import (Event, Ready, StepAdmission, StepSync, SyncCounts,
                                        admission)

__all__ = [
    "TEMPERATURE", "FORECAST", "CLOCK", "Problem", "temperature_problem", "forecast_problem",
    "shifted_forecast", "MAX_AHEAD", "LOSS_GRACE", "admission",
    "StepAdmission",
    "NOT_A_NUMBER", "NOT_FINITE", "OUT_OF_RANGE", "WRONG_SHAPE", "OFF_GRID",
    "ACCEPTED", "REPLACES", "REJECTED", "DUPLICATE", "PAST", "AHEAD", "STALE",
    "BurstLog", "SyncCounts", "Ready", "Event", "StepSync", "GuardCounts", "FaultGuard",
]
