# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The simulated building's weather, noise and bookkeeping, against numbers worked out here.

The seeded weather model (config.WeatherConfig) with its random parts switched off is a daily
cosine and a daytime half-sine: its values at chosen hours are written down by hand. The random
parts are checked against their definitions (the AR(1) recursion, the uniform draws) computed
here from the same seeded generators. The plant's state, observation and step are checked against
eq. buildEq-buildC with the paper's matrices (tests/test_building_paper.py holds them).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from deepc_ros.config import PlantConfig, WeatherConfig
from deepc_ros.sim import building
from deepc_ros.sim.gains import internal_gains

PER_HOUR = 6  # 10-minute steps
#: The weather with every random part off: cosine and half-sine only, cloud factor 1.
PLAIN = replace(WeatherConfig(), ambient_mean=2.0, ambient_daily_amplitude=3.5,
                ambient_min_hour=5.0, ambient_slow_std=0.0, ambient_fast_std=0.0,
                solar_peak=450.0, sunrise_hour=8.0, sunset_hour=16.5, cloud_day_min=1.0,
                cloud_fast_std=0.0)


def _at(hour: float, day: int = 0) -> int:
    return int(round((24 * day + hour) * PER_HOUR))


def test_ambient_is_the_daily_cosine_by_hand() -> None:
    w = building.disturbance_profile(2 * 144, PLAIN, seed=3)
    assert w.shape == (288, 3)
    amb = w[:, 0]
    # minimum at 05:00 (mean - amplitude), maximum twelve hours later, the mean six hours away
    assert amb[_at(5.0)] == pytest.approx(2.0 - 3.5, abs=1e-12)
    assert amb[_at(17.0)] == pytest.approx(2.0 + 3.5, abs=1e-12)
    assert amb[_at(11.0)] == pytest.approx(2.0, abs=1e-12)
    assert amb[_at(23.0)] == pytest.approx(2.0, abs=1e-12)
    # 07:00: two hours after the minimum, cos(2 pi 2 / 24) = cos(30 deg)
    assert amb[_at(7.0)] == pytest.approx(2.0 - 3.5 * math.sqrt(3) / 2, abs=1e-12)
    # the second day repeats the first
    np.testing.assert_allclose(amb[144:], amb[:144], rtol=0, atol=1e-12)
    assert amb.min() == pytest.approx(-1.5, abs=1e-12) and amb.argmin() == _at(5.0)


def test_solar_is_the_daytime_half_sine_by_hand() -> None:
    w = building.disturbance_profile(144, PLAIN, seed=3)
    sol = w[:, 1]
    # nothing up to sunrise (08:00) and from sunset (16:30) on
    assert not sol[:_at(8.0) + 1].any() and not sol[_at(16.5):].any()
    # 10:00 and 14:00: 2 h and 6 h into the 8.5 h of daylight, sin(pi * 2 / 8.5) and
    # sin(pi * 6 / 8.5) of the peak (cloud factor 1)
    assert sol[_at(10.0)] == pytest.approx(450.0 * math.sin(math.pi * 2.0 / 8.5), rel=1e-12)
    assert sol[_at(14.0)] == pytest.approx(450.0 * math.sin(math.pi * 6.0 / 8.5), rel=1e-12)
    # 12:10 and 12:20 lie 5 min either side of the peak (12:15): equal, the day's largest
    assert sol[_at(12 + 1 / 6)] == pytest.approx(sol[_at(12 + 2 / 6)], rel=1e-12)
    assert sol.max() == sol[_at(12 + 1 / 6)]
    assert sol.max() == pytest.approx(450.0 * math.cos(math.pi * (1 / 12) / 8.5), rel=1e-12)
    assert sol.max() <= 450.0


def test_internal_gains_follow_the_scenario() -> None:
    w = building.disturbance_profile(300, PLAIN, seed=3, with_gains=True)
    np.testing.assert_array_equal(w[:, 2], internal_gains(300, PLAIN, True))
    assert w[:, 2].any()
    w0 = building.disturbance_profile(300, PLAIN, seed=3, with_gains=False)
    assert not w0[:, 2].any()
    np.testing.assert_array_equal(w0[:, :2], w[:, :2])  # the same weather either way


def _ar1_by_hand(rng: np.random.Generator, n: int, std: float, corr_steps: float) -> np.ndarray:
    """x_0 ~ N(0, std^2), x_i = a x_{i-1} + e_i, e_i ~ N(0, std^2 (1 - a^2)), a = exp(-1/tau)."""
    a = math.exp(-1.0 / corr_steps)
    x0 = rng.standard_normal() * std
    e = rng.standard_normal(n) * std * math.sqrt(1 - a * a)
    x = [x0]
    for i in range(1, n):
        x.append(a * x[-1] + e[i])
    return np.array(x)


def test_random_parts_are_their_definitions() -> None:
    """Each random part from its own seeded stream ([seed, 7001, part]), as defined."""
    cfg = WeatherConfig()
    n, seed = 3 * 144, 11
    w = building.disturbance_profile(n, cfg, seed)

    def rng(part: int) -> np.random.Generator:
        return np.random.default_rng([seed, 7001, part])

    hod = (np.arange(n) / PER_HOUR) % 24.0
    slow = _ar1_by_hand(rng(1), n, cfg.ambient_slow_std, cfg.ambient_slow_corr_h * PER_HOUR)
    fast = cfg.ambient_fast_std * rng(2).standard_normal(n)
    ambient = (cfg.ambient_mean - cfg.ambient_daily_amplitude
               * np.cos(2 * np.pi * (hod - cfg.ambient_min_hour) / 24.0) + slow + fast)
    np.testing.assert_allclose(w[:, 0], ambient, rtol=0, atol=1e-12)
    day = np.arange(n) // 144
    cloud_day = rng(3).uniform(cfg.cloud_day_min, 1.0, 3)
    cloud_fast = _ar1_by_hand(rng(4), n, cfg.cloud_fast_std, cfg.cloud_fast_corr_h * PER_HOUR)
    phase = np.clip((hod - cfg.sunrise_hour) / (cfg.sunset_hour - cfg.sunrise_hour), 0, 1)
    daylight = (hod > cfg.sunrise_hour) & (hod < cfg.sunset_hour)
    clear = np.where(daylight, cfg.solar_peak * np.sin(np.pi * phase), 0.0)
    solar = clear * np.clip(cloud_day[day] + cloud_fast, 0.0, 1.0)
    np.testing.assert_allclose(w[:, 1], solar, rtol=0, atol=1e-12)
    assert ((cfg.cloud_day_min <= cloud_day) & (cloud_day <= 1.0)).all()


def test_profile_edges() -> None:
    """No steps: an empty profile; the gains are in by default; strong cloud noise: solar >= 0."""
    assert building.disturbance_profile(0, WeatherConfig(), seed=1).shape == (0, 3)
    w = building.disturbance_profile(300, PLAIN, seed=3)
    np.testing.assert_array_equal(w[:, 2], internal_gains(300, PLAIN, True))
    cloudy = replace(WeatherConfig(), cloud_fast_std=2.0)
    sol = building.disturbance_profile(3 * 144, cloudy, seed=2)[:, 1]
    assert sol.min() == 0.0 and sol.max() <= cloudy.solar_peak
    hod = (np.arange(3 * 144) / PER_HOUR) % 24.0
    daylight = (hod > cloudy.sunrise_hour) & (hod < cloudy.sunset_hour)
    assert (sol[daylight] == 0.0).any() and (sol[daylight] > 0.0).any()  # clipped, not negative


def test_a_longer_profile_starts_with_the_shorter_one() -> None:
    cfg = WeatherConfig()
    short = building.disturbance_profile(200, cfg, seed=5)
    long = building.disturbance_profile(500, cfg, seed=5)
    np.testing.assert_array_equal(long[:200], short)
    assert not np.array_equal(building.disturbance_profile(200, cfg, seed=6), short)


def test_ar1_edge_cases() -> None:
    rng = np.random.default_rng(0)
    assert building._ar1(rng, 5, 0.0, 10.0).tolist() == [0.0] * 5
    assert building._ar1(rng, 0, 1.0, 10.0).size == 0
    for std, tau in ((2.0, 6.0), (1.0, 6.0), (1.0, 0.5)):  # (a correlation under one step too)
        got = building._ar1(np.random.default_rng(4), 50, std, tau)
        np.testing.assert_allclose(got, _ar1_by_hand(np.random.default_rng(4), 50, std, tau),
                                   rtol=0, atol=1e-12)
    # stationary: a long run has the marginal spread (100 000 samples, correlation 6 steps)
    long = building._ar1(np.random.default_rng(9), 100_000, 2.0, 6.0)
    assert long.std() == pytest.approx(2.0, rel=0.05)
    lag1 = np.corrcoef(long[:-1], long[1:])[0, 1]
    assert lag1 == pytest.approx(math.exp(-1 / 6.0), abs=0.02)


def test_measurement_noise_is_the_seeded_uniform_draw() -> None:
    got = building.measurement_noise(1000, 0.05, seed=7)
    want = np.random.default_rng([7, 7002]).uniform(-0.05, 0.05, 1000)
    np.testing.assert_array_equal(got, want)
    assert got.min() >= -0.05 and got.max() <= 0.05 and got.min() < -0.04 and got.max() > 0.04
    assert building.measurement_noise(10, 0.0, seed=7).tolist() == [0.0] * 10
    np.testing.assert_array_equal(building.measurement_noise(400, 0.05, 7)[:100], got[:100])


def test_plant_state_observation_and_step_by_hand() -> None:
    cfg = PlantConfig(initial_input=250.0, size=2.0, noise_amplitude=0.05)
    assert building.BuildingPlant(cfg, n_steps=3).w.shape == (3 + 48 + 1, 3)  # horizon 48
    plant = building.BuildingPlant(cfg, n_steps=10, horizon=4)
    # disturbances for every step and the last forecast: 10 + 4 + 1 rows
    assert plant.w.shape == (15, 3) and plant.noise.shape == (15,)
    np.testing.assert_array_equal(plant.noise, building.measurement_noise(15, 0.05, cfg.seed))
    # step 0 at the equilibrium of the initial input, the zone twice as large: B / 2
    x0 = np.linalg.solve(np.eye(3) - building.A, building.B * 250.0 / 2 + building.E @ plant.w[0])
    np.testing.assert_allclose(plant.x, x0, rtol=1e-12, atol=0)
    assert plant.k == 0
    obs = plant.observe()
    assert obs.k == 0 and obs.y_true == x0[0]
    assert obs.y_measured == x0[0] + plant.noise[0]
    np.testing.assert_array_equal(obs.w_measured, plant.w[0, :2])
    np.testing.assert_array_equal(obs.forecast, plant.w[0:4, :2])
    obs.forecast[:] = 0.0
    obs.w_measured[:] = 0.0  # copies: the plant's own are untouched
    assert plant.w[0, :2].any() and plant.w[1:4, :2].any()
    plant.step(100.0)
    x1 = building.A @ x0 + building.B / 2 * 100.0 + building.E @ plant.w[0]
    np.testing.assert_allclose(plant.x, x1, rtol=1e-12, atol=0)
    assert plant.k == 1
    obs = plant.observe()
    assert obs.k == 1 and obs.y_measured == pytest.approx(x1[0] + plant.noise[1], abs=1e-15)
    np.testing.assert_array_equal(obs.forecast, plant.w[1:5, :2])
    for u in (0.0, 600.0) + (300.0,) * 7:
        plant.step(u)
    assert plant.k == 10
    np.testing.assert_array_equal(plant.observe().forecast, plant.w[10:14, :2])
    with pytest.raises(IndexError, match=r"^plant was built for 10 steps; step 10 is past its "
                                         r"end$"):
        plant.step(100.0)
    plant.reset()
    assert plant.k == 0
    np.testing.assert_allclose(plant.x, x0, rtol=1e-12, atol=0)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_heating_power_that_is_not_finite_is_refused(bad: float) -> None:
    plant = building.BuildingPlant(PlantConfig(), n_steps=2, horizon=1)
    x = plant.x.copy()
    with pytest.raises(ValueError, match=rf"^heating power {bad!r} is not finite: expected a "
                                         "number of W$"):
        plant.step(bad)
    assert plant.k == 0 and np.array_equal(plant.x, x)


def test_the_scenario_without_gains_has_none() -> None:
    plant = building.BuildingPlant(PlantConfig(scenario="without_gains"), n_steps=5, horizon=2)
    assert not plant.w[:, 2].any()
    with_gains = building.BuildingPlant(PlantConfig(scenario="with_gains"), n_steps=5, horizon=2)
    np.testing.assert_array_equal(with_gains.w[:, :2], plant.w[:, :2])
    np.testing.assert_array_equal(with_gains.w[:, 2], internal_gains(8, PlantConfig().weather,
                                                                     True))
    assert with_gains.w[:, 2].any()


@pytest.mark.parametrize("scenario", ["with_gains", "without_gains"])
def test_a_weather_file_plant_takes_the_files_disturbances(scenario: str) -> None:
    """With a weather file: its disturbances from the start day, for every step and forecast."""
    from deepc_ros.sim.weather import file_disturbances
    from deepc_ros.studies.season import default_weather_file

    cfg = PlantConfig(scenario=scenario, weather_file=default_weather_file(),
                      weather_start="11-01")
    plant = building.BuildingPlant(cfg, n_steps=6, horizon=3)
    want = file_disturbances(cfg.weather_file, "11-01", 10, cfg.weather,
                             with_gains=scenario == "with_gains")
    np.testing.assert_array_equal(plant.w, want)
    assert plant.w[:, 2].any() == (scenario == "with_gains")
