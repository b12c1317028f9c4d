# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The 3rd-order single-zone building (paper eq. buildEq-buildC) and its disturbances.

States: zone air, internal wall, external wall temperature [degC]. Input: heating
power u [W]. Disturbances w = [ambient temperature degC, solar radiation W/m2,
internal gains (unit-less)]. Only the first two are measured and forecast; the
internal gains are the unobserved, biased input noise of the paper and never
reach a controller.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deepc_ros.config import DT_S, STEPS_PER_DAY, PlantConfig, WeatherConfig
from deepc_ros.sim.gains import internal_gains

__all__ = [
    "A", "B", "E", "C", "N_MEASURED_W", "disturbance_profile", "internal_gains",
    "measurement_noise", "equilibrium",
    "StepOutput", "BuildingPlant",
]

# eq. buildEq-buildC, exactly as printed (10-minute step).
A = np.array([[0.8511, 0.0541, 0.0707],
              [0.1293, 0.8635, 0.0055],
              [0.0989, 0.0032, 0.7541]])
B = np.array([0.0035, 0.0003, 0.0002])
E = 1e-3 * np.array([[22.2170, 1.7912, 42.2123],
                     [1.5376, 0.6944, 2.9214],
                     [103.1813, 0.1032, 196.0444]])
C = np.array([1.0, 0.0, 0.0])

N_MEASURED_W = 2  # ambient, solar: the disturbances a controller sees


def _ar1(rng: np.random.Generator, n: int, std: float, corr_steps: float) -> np.ndarray:
    """Stationary AR(1) sequence with marginal std ``std`` and correlation time ``corr_steps``."""
    if std == 0 or n == 0:
        return np.zeros(n)
    a = float(np.exp(-1.0 / max(corr_steps, 1e-9)))
    x0 = rng.standard_normal() * std  # drawn first, so a longer run extends a shorter one
    e = rng.standard_normal(n) * std * np.sqrt(1 - a * a)
    x = np.empty(n)
    x[0] = x0
    for i in range(1, n):
        x[i] = a * x[i - 1] + e[i]
    return x


def disturbance_profile(n: int, weather: WeatherConfig, seed: int,
                        with_gains: bool = True) -> np.ndarray:
    """(n, 3) disturbances from step 0 = Monday 00:00, deterministic for a given seed.

    The random parts are drawn from the seed alone, so the ``with_gains`` and
    ``without_gains`` scenarios share the same ambient and solar profiles, and
    each part has its own stream, so the profile of a longer run starts with
    the profile of a shorter one.

    Parameters
    ----------
    n : int
        Number of steps.
    weather : WeatherConfig
        The weather model.
    seed : int
        Seed of the random parts.
    with_gains : bool, optional
        Include the internal gains (False: zero, the ``without_gains`` scenario).

    Returns
    -------
    numpy.ndarray
        w of eq. buildEq, shape (n, 3): ambient [degC], solar [W/m2], internal gains.
    """
    def rng(part: int) -> np.random.Generator:
        return np.random.default_rng([seed, 7001, part])

    steps_per_hour = 3600.0 / DT_S
    hours = np.arange(n) / steps_per_hour
    hod = hours % 24.0
    day = (np.arange(n) // STEPS_PER_DAY).astype(int)

    ambient = (weather.ambient_mean
               - weather.ambient_daily_amplitude
               * np.cos(2 * np.pi * (hod - weather.ambient_min_hour) / 24.0)
               + _ar1(rng(1), n, weather.ambient_slow_std,
                      weather.ambient_slow_corr_h * steps_per_hour)
               + weather.ambient_fast_std * rng(2).standard_normal(n))

    daylight = (hod > weather.sunrise_hour) & (hod < weather.sunset_hour)
    phase = (hod - weather.sunrise_hour) / (weather.sunset_hour - weather.sunrise_hour)
    clear_sky = np.where(daylight, weather.solar_peak * np.sin(np.pi * np.clip(phase, 0, 1)), 0.0)
    n_days = int(day.max()) + 1 if n else 0
    cloud_day = rng(3).uniform(weather.cloud_day_min, 1.0, n_days)
    cloud_fast = _ar1(rng(4), n, weather.cloud_fast_std, weather.cloud_fast_corr_h * steps_per_hour)
    solar = clear_sky * np.clip(cloud_day[day] + cloud_fast, 0.0, 1.0)

    gains = internal_gains(n, weather, with_gains)
    return np.column_stack([ambient, solar, gains])


def measurement_noise(n: int, amplitude: float, seed: int) -> np.ndarray:
    """Uniform noise in [-amplitude, amplitude] K, the same realisation for every controller.

    Parameters
    ----------
    n : int
        Number of steps.
    amplitude : float
        Half-width [K].
    seed : int
        Seed.

    Returns
    -------
    numpy.ndarray
        Shape (n,).
    """
    rng = np.random.default_rng([seed, 7002])
    return rng.uniform(-amplitude, amplitude, n)


def equilibrium(u: float, w: np.ndarray, size: float = 1.0) -> np.ndarray:
    """Steady state of eq. buildEq, x = (I - A)^-1 (B u / size + E w).

    Parameters
    ----------
    u : float
        Constant heating power [W].
    w : numpy.ndarray
        Constant disturbances, shape (3,).
    size : float, optional
        Zone size factor (B / size).

    Returns
    -------
    numpy.ndarray
        The state, shape (3,).
    """
    return np.linalg.solve(np.eye(3) - A, B * (u / size) + E @ w)


@dataclass
class StepOutput:
    """What the plant shows at step k, before the input of step k is applied.

    Attributes
    ----------
    k : int
        Step.
    y_true : float
        Zone temperature y_k = C x_k of eq. buildC [degC].
    y_measured : float
        y_true plus measurement noise [degC].
    w_measured : numpy.ndarray
        Ambient [degC] and solar [W/m2] at step k, shape (2,).
    forecast : numpy.ndarray
        Ambient and solar for steps k .. k+horizon-1, shape (horizon, 2).
    """

    k: int
    y_true: float
    y_measured: float
    w_measured: np.ndarray  # (2,) ambient, solar at step k
    forecast: np.ndarray  # (horizon, 2) ambient, solar for steps k .. k+horizon-1


class BuildingPlant:
    """Discrete-time simulation of eq. buildEq: x_{k+1} = A x_k + B u_k + E w_k, y_k = C x_k.

    ``n_steps`` bounds the simulation; disturbances are generated for
    ``n_steps + horizon`` so that the forecast at the last step is complete.

    ``config.size`` scales the zone: a zone ``size`` times as large (every heat capacity and
    every conductance, the solar aperture and the internal gains times ``size``) keeps A and E,
    and the same heating power moves its temperatures ``size`` times less: B / size. Size 1 is
    eq. buildEq as printed.

    Parameters
    ----------
    config : PlantConfig
        Scenario, seed, noise, initial input, zone size and weather.
    n_steps : int
        Steps the plant can run.
    horizon : int, optional
        Forecast length (Tf).
    """

    def __init__(self, config: PlantConfig, n_steps: int, horizon: int = 48) -> None:
        self.config = config
        self.n_steps = int(n_steps)
        self.horizon = int(horizon)
        total = self.n_steps + self.horizon + 1
        if config.weather_file:
            from deepc_ros.sim.weather import file_disturbances  # pvlib only for a weather file
            self.w = file_disturbances(config.weather_file, config.weather_start, total,
                                       config.weather,
                                       with_gains=config.scenario == "with_gains")
        else:
            self.w = disturbance_profile(total, config.weather, config.seed,
                                         with_gains=config.scenario == "with_gains")
        self.noise = measurement_noise(total, config.noise_amplitude, config.seed)
        self._B = B / float(config.size)
        self.reset()

    def reset(self) -> None:
        """Back to step 0, at the equilibrium of ``config.initial_input``."""
        self.k = 0
        self.x = equilibrium(self.config.initial_input, self.w[0], self.config.size)

    @property
    def y_true(self) -> float:
        return float(C @ self.x)

    def observe(self) -> StepOutput:
        """Measurements and perfect forecast at the current step.

        Returns
        -------
        StepOutput
            What the controller sees at this step (and the true temperature).
        """
        k = self.k
        y = self.y_true
        return StepOutput(
            k=k,
            y_true=y,
            y_measured=y + float(self.noise[k]),
            w_measured=self.w[k, :N_MEASURED_W].copy(),
            forecast=self.w[k:k + self.horizon, :N_MEASURED_W].copy(),
        )

    def step(self, u: float) -> None:
        """Apply heating power u over step k and advance to k + 1.

        Parameters
        ----------
        u : float
            Heating power [W].

        Raises
        ------
        ValueError
            If u is not finite.
        IndexError
            If the plant is past its ``n_steps``.
        """
        if not math.isfinite(u):
            raise ValueError(f"heating power {u!r} is not finite: expected a number of W")
        if self.k >= self.n_steps:
            raise IndexError(f"plant was built for {self.n_steps} steps; step {self.k} is "
                             "past its end")
        self.x = A @ self.x + self._B * float(u) + E @ self.w[self.k]
        self.k += 1
