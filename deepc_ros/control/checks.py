# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What a sample can be: the kinds, the reasons a value is not data, and the checks of one value.

A temperature that is not finite or outside the physical range, a forecast that is not finite,
not tf x 2 or outside its ranges is not data (:class:`Problem`, with a reason code for counting).
The pairing by step (:mod:`deepc_ros.control.stepsync`) and the bag reader judge with these.
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np


__all__ = [
    "TEMPERATURE", "FORECAST", "CLOCK", "NOT_A_NUMBER", "NOT_FINITE", "OUT_OF_RANGE",
    "WRONG_SHAPE", "OFF_GRID", "ACCEPTED", "REPLACES", "REJECTED", "DUPLICATE", "PAST", "AHEAD",
    "STALE", "MAX_AHEAD", "LOSS_GRACE", "Problem", "temperature_problem", "forecast_problem",
    "shifted_forecast",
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
#: How long [s] a step waits for the plant's sample of a kind after the step's other sample
#: came, once that kind's queue overflowed while the step waited (StepSync's default): the
#: plant publishes forecast and measurement back to back (a few ms apart, tens of ms on a
#: loaded machine), so a sample not taken by then was pushed out of the queue. Well below the
#: default ``sample_timeout`` (2 s), a few steps' latency of a lockstep loop.
LOSS_GRACE = 0.1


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
