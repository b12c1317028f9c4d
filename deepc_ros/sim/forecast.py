# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Imperfect disturbance forecasts: seeded, bounded errors that grow with the lead time.

The paper forecasts perfectly. ``ForecastErrorPlant`` is the building whose forecast of
(ambient, solar) carries errors bounded by ``ForecastErrorConfig`` that grow linearly with the
lead (0 at lead 0: w_k is measured), so that every controller of a run sees the same forecasts;
robust BL (``deepc_ros.control.robust``) takes the same bounds as its uncertainty box.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from deepc_ros.config import ConfigError, PlantConfig
from deepc_ros.control.robust import lead_profile
from deepc_ros.sim.building import BuildingPlant, StepOutput

__all__ = [
    "ForecastErrorConfig", "forecast_errors", "ForecastErrorPlant",
]


@dataclass(frozen=True)
class ForecastErrorConfig:
    """Seeded forecast errors: bound ``ambient`` [K] and ``solar`` [W/m2] at the last lead.

    e_{k,j,c} = bound_c * j/(tf-1) * (slow_share * s_{k,c} + (1 - slow_share) * f_{k,j,c}), with s a
    slowly varying AR(1) level (correlation time ``slow_corr_h`` across forecast issues, clipped to
    [-1, 1]) and f uniform on [-1, 1], so ``|e|`` never exceeds the bound: the box is the true set.
    Solar forecasts stay >= 0 and are exact at night.

    Attributes
    ----------
    ambient : float
        Error bound of the ambient temperature at the last lead [K].
    solar : float
        Error bound of the solar radiation at the last lead [W/m2].
    seed : int
        Seed of the errors.
    slow_share : float
        Share of the slow (AR(1)) part, in [0, 1].
    slow_corr_h : float
        Correlation time of the slow part [h].

    Raises
    ------
    ConfigError
        On construction, for a negative bound, a share outside [0, 1] or a correlation time <= 0.
    """

    ambient: float = 0.0
    solar: float = 0.0
    seed: int = 0
    slow_share: float = 0.7
    slow_corr_h: float = 6.0

    def __post_init__(self) -> None:
        if self.ambient < 0 or self.solar < 0:
            raise ConfigError(f"forecast error bounds ambient={self.ambient} K, solar={self.solar} "
                              "W/m2: expected >= 0")
        if not 0.0 <= self.slow_share <= 1.0:
            raise ConfigError(f"slow_share={self.slow_share}: expected a fraction in [0, 1]")
        if self.slow_corr_h <= 0:
            raise ConfigError(f"slow_corr_h={self.slow_corr_h}: expected > 0 h")


def forecast_errors(n: int, tf: int, cfg: ForecastErrorConfig, dt_s: float = 600.0) -> np.ndarray:
    """Additive errors of the forecasts issued at steps 0..n-1.

    Parameters
    ----------
    n : int
        Number of forecast issues.
    tf : int
        Forecast length.
    cfg : ForecastErrorConfig
        Bounds and shape of the errors.
    dt_s : float, optional
        Step length [s].

    Returns
    -------
    numpy.ndarray
        Shape (n, tf, 2): ambient, solar; zero at lead 0.
    """
    rng = np.random.default_rng([cfg.seed, 7004])
    a = float(np.exp(-dt_s / 3600.0 / cfg.slow_corr_h))
    slow = np.empty((n, 2))
    level = rng.standard_normal(2) * 0.5
    innov = rng.standard_normal((n, 2)) * 0.5 * np.sqrt(1 - a * a)
    for k in range(n):
        level = a * level + innov[k] if k else level
        slow[k] = level
    slow = np.clip(slow, -1.0, 1.0)
    fast = rng.uniform(-1.0, 1.0, (n, tf, 2))
    shape = cfg.slow_share * slow[:, None, :] + (1.0 - cfg.slow_share) * fast
    bounds = np.array([cfg.ambient, cfg.solar])
    return bounds[None, None, :] * lead_profile(tf)[None, :, None] * shape


class ForecastErrorPlant(BuildingPlant):
    """The building of eq. buildEq with imperfect (ambient, solar) forecasts.

    The plant itself and the measured w_k (lead 0) are unchanged.

    Parameters
    ----------
    config : PlantConfig
        The plant.
    n_steps : int
        Steps the plant can run.
    horizon : int, optional
        Forecast length.
    errors : ForecastErrorConfig
        The forecast errors.
    """

    def __init__(self, config: PlantConfig, n_steps: int, horizon: int = 48, *,
                 errors: ForecastErrorConfig) -> None:
        super().__init__(config, n_steps, horizon)
        self.forecast_error = forecast_errors(self.n_steps + 1, self.horizon, errors)

    def observe(self) -> StepOutput:
        """Measurements and the imperfect forecast at the current step.

        Returns
        -------
        StepOutput
            As :meth:`BuildingPlant.observe`, the forecast with errors.
        """
        obs = super().observe()
        true = obs.forecast
        f = true + self.forecast_error[obs.k, :true.shape[0]]
        # night is known, no negative sun
        f[:, 1] = np.where(true[:, 1] > 0.0, np.maximum(f[:, 1], 0.0), 0.0)
        f[0] = true[0]
        return replace(obs, forecast=f)
