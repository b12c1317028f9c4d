# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Implausible but finite forecasts (hypothesis).

Values up to +-1e300 at any lead, any column and any step, fed to the controller core as the node
runs it (ClosedLoopController behind FaultGuard, no ROS). Every applied input is finite and inside
[u_min, u_max], every value outside the configured physical ranges is rejected and substituted, and
no solve falls back or reports non-convexity. A control run with the ranges opened up shows that the
same values do break the QP, so the property tests the ranges and not luck.
"""
from __future__ import annotations

import math
from typing import Dict, List, Tuple

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deepc_ros.config import ConfigError, PlantConfig
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.faults import FaultGuard, StepSync, forecast_problem
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.building import BuildingPlant

TINI, TF = 2, 8
IDENT = 120  # long enough for the solar column to vary (the plant starts at midnight)
CONTROL = 30
N = IDENT + CONTROL
METHODS = ("arx", "op", "bl", "iv")
WIDE = {"ambient_min": -1.7e308, "ambient_max": 1.7e308, "solar_min": -1.7e308,
        "solar_max": 1.7e308}

# (step, lead, column, value): finite extremes, and values just outside the default ranges.
extreme = st.one_of(
    st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, allow_infinity=False),
    st.sampled_from([1e300, -1e300, 1e5, -1e5, 1e6, -1e6, 60.5, -60.5, -1.0, 1500.5,
                     1.7976931348623157e308, -1.7976931348623157e308]))
injection = st.tuples(st.integers(1, N - 1), st.integers(0, TF - 1), st.integers(0, 1), extreme)


def run(method: str, injections: List[Tuple[int, int, int, float]], **ranges: float
        ) -> Tuple[ControllerConfig, FaultGuard, List[float], List[str], List[bool]]:
    """The closed loop with the injected values put into the plant's forecasts."""
    cfg = ControllerConfig(method=method, tini=TINI, tf=TF, ident_steps=IDENT, **ranges)
    ctrl = ClosedLoopController(cfg)
    guard = FaultGuard(ctrl)
    plant = BuildingPlant(PlantConfig(), N, horizon=TF)
    by_step: Dict[int, List[Tuple[int, int, float]]] = {}
    for k, lead, col, value in injections:
        by_step.setdefault(k, []).append((lead, col, value))
    applied, statuses, fallbacks = [], [], []
    for k in range(N):
        obs = plant.observe()
        forecast = np.array(obs.forecast, dtype=float)
        for lead, col, value in by_step.get(k, []):
            forecast[lead, col] = value
        u = guard.step(k, obs.y_measured, forecast)
        applied.append(u)
        statuses.append(str(ctrl.last.status))
        fallbacks.append(bool(ctrl.last.fallback))
        plant.step(u)
    return cfg, guard, applied, statuses, fallbacks


def implausible(cfg: ControllerConfig, col: int, value: float) -> bool:
    lo, hi = ((cfg.ambient_min, cfg.ambient_max) if col == 0 else (cfg.solar_min, cfg.solar_max))
    return not lo <= value <= hi


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(method=st.sampled_from(METHODS),
       injections=st.lists(injection, min_size=1, max_size=12))
def test_finite_extremes_never_reach_the_qp(method: str,
                                            injections: List[Tuple[int, int, int, float]]) -> None:
    cfg, guard, applied, statuses, fallbacks = run(method, injections)
    assert all(math.isfinite(u) and cfg.u_min <= u <= cfg.u_max for u in applied)
    assert not any("non convex" in s for s in statuses), statuses
    assert not any(fallbacks) and guard.ctrl.fallbacks == 0
    rejected_steps = {k for k, _, col, value in injections if implausible(cfg, col, value)}
    assert guard.counts.substituted_forecasts == len(rejected_steps)


@pytest.mark.parametrize("method", METHODS)
def test_without_the_ranges_the_same_values_break_the_solve(method: str) -> None:
    injections = [(IDENT + 10, 3, 0, 1e300), (IDENT + 20, 0, 1, -1e300)]
    _, guard, applied, statuses, fallbacks = run(method, injections, **WIDE)
    assert any("non convex" in s for s in statuses) and any(fallbacks)
    assert guard.counts.substituted_forecasts == 0
    # The default ranges: the same run solves every step.
    _, guard, _, statuses, fallbacks = run(method, injections)
    assert not any(fallbacks) and guard.counts.substituted_forecasts == 2


def test_forecast_problem_names_the_range_and_the_first_value() -> None:
    data = np.column_stack((np.full(4, 5.0), np.full(4, 100.0)))
    assert forecast_problem(data, 4, ambient_range=(-60, 60), solar_range=(0, 1500)) is None
    data[2, 0], data[3, 0] = 1e5, -70.0
    assert forecast_problem(data, 4, ambient_range=(-60, 60), solar_range=(0, 1500)) == (
        "2 ambient value(s) outside the physical range [-60, 60] degC (first: 100000 degC at "
        "lead 2)")
    data[:, 0] = 5.0
    data[1, 1] = -1.0
    assert "solar value(s) outside the physical range [0, 1500] W/m2 (first: -1 W/m2 at lead 1)" \
        in forecast_problem(data, 4, ambient_range=(-60, 60), solar_range=(0, 1500))
    # Without ranges (the previous signature) any finite value passes.
    assert forecast_problem(data, 4) is None


def test_step_sync_counts_an_implausible_forecast_as_rejected() -> None:
    sync = StepSync(4, forecast_ranges=((-60.0, 60.0), (0.0, 1500.0)))
    bad = np.column_stack((np.full(4, 5.0), np.full(4, 1e6)))
    sync.clock(0)
    sync.temperature(0, 20.0)
    ready = sync.forecast(0, bad)
    assert sync.counts.rejected_forecasts == 1
    assert [r.forecast for r in ready] in ([], [None])


@pytest.mark.parametrize("ranges", [{"ambient_min": 10.0, "ambient_max": -10.0},
                                    {"solar_min": 0.0, "solar_max": 0.0},
                                    {"solar_max": math.inf}, {"ambient_min": math.nan}])
def test_bad_ranges_are_config_errors(ranges: Dict[str, float]) -> None:
    name = next(iter(ranges)).split("_")[0]
    with pytest.raises(ConfigError,
                       match=f"{name} range .*expected finite {name}_min < {name}_max"):
        ControllerConfig(**ranges)


def test_the_default_weather_stays_inside_the_default_ranges() -> None:
    """The generated weather of a default demo, and the TMY3 file the season study uses."""
    cfg = ControllerConfig()
    plant = BuildingPlant(PlantConfig(), cfg.ident_steps + 4 * 144, horizon=cfg.tf)
    w = np.asarray(plant.w, dtype=float)
    assert cfg.ambient_min <= w[:, 0].min() and w[:, 0].max() <= cfg.ambient_max
    assert cfg.solar_min <= w[:, 1].min() and w[:, 1].max() <= cfg.solar_max
    import pvlib  # a runtime dependency (requirements.txt): missing, the test fails

    from deepc_ros.studies.season import default_weather_file

    data, _ = pvlib.iotools.read_tmy3(default_weather_file(), map_variables=True)
    assert cfg.ambient_min <= data["temp_air"].min() and data["temp_air"].max() <= cfg.ambient_max
    assert cfg.solar_min <= data["ghi"].min() and data["ghi"].max() <= cfg.solar_max
