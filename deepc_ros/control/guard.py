# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Substitution and resynchronisation around the controller: :class:`FaultGuard`.

It makes each step out of whatever arrived: a rejected measurement replaced by the
controller's own prediction, a rejected forecast by the last one shifted, skipped steps
refilled, a failed solve kept finite and inside the bounds (:mod:`deepc_ros.control.faults`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Dict, Optional, Tuple

import numpy as np

from deepc_ros.control.burstlog import BurstLog
from deepc_ros.control.checks import forecast_problem, shifted_forecast, temperature_problem

if TYPE_CHECKING:  # pragma: no cover
    from deepc_ros.control.controller import ClosedLoopController

__all__ = [
    "GuardCounts", "FaultGuard",
]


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
