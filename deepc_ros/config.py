# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The base settings: the step, the plant, the weather, the reference and OSQP, with validation.

Every setting has the paper's value as its default. Values are checked when a config is built,
so a bad setting fails at start with a message that names the value and what was expected,
never half-way through a run. This module is the bottom layer: it imports nothing of the
package but :mod:`deepc_ros.errors`. The controller's settings, which the method table checks,
are :class:`deepc_ros.control.settings.ControllerConfig`; a study's are
:class:`deepc_ros.studies.settings.StudyConfig`. :func:`build` makes any of them from a mapping.
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

# re-exported: one class for the whole package
from deepc_ros.errors import ConfigError, unknown_key  # noqa: F401

__all__ = [
    "ConfigError", "SCENARIOS", "FORMULATIONS", "CV_RULES", "DT_S", "STEPS_PER_DAY",
    "check_scenario", "check_weight", "parse_weather_start", "WeatherConfig", "PlantConfig",
    "ReferenceConfig", "OsqpConfig", "build", "to_dict",
]

SCENARIOS: tuple[str, ...] = ("with_gains", "without_gains")
FORMULATIONS: tuple[str, ...] = ("condensed", "lifted")
CV_RULES: tuple[str, ...] = ("1se", "min")  # reg_cv_rule (deepc_ros.control.family.cv_lambda)
DT_S: float = 600.0  # the paper's 10-minute step
STEPS_PER_DAY: int = int(86400 / DT_S)


def check_scenario(scenario: str) -> str:
    """``scenario`` if it is one of SCENARIOS.

    Parameters
    ----------
    scenario : str
        A scenario name.

    Returns
    -------
    str
        The name.

    Raises
    ------
    ConfigError
        Naming the unknown scenario and the known ones.
    """
    if scenario not in SCENARIOS:
        raise ConfigError(f"unknown scenario {scenario!r}: expected one of {', '.join(SCENARIOS)}")
    return scenario


@dataclass(frozen=True)
class WeatherConfig:
    """Deterministic, seeded disturbance profiles: cold, moderately sunny days, low internal gains.

    Documented in ``config/building.yaml``. Ambient: a daily cosine (minimum at
    ``ambient_min_hour``) around ``ambient_mean`` plus a slow AR(1) variation and a
    small fast one. Solar: a daytime half-sine between sunrise and sunset with a
    per-day cloudiness and a fast cloud process. Internal gains: an office
    on/off pattern on weekdays (unit-less, as in the paper).
    """

    ambient_mean: float = 0.0  # degC, mean of the daily cosine
    ambient_daily_amplitude: float = 3.5  # degC, minimum at ambient_min_hour
    ambient_min_hour: float = 5.0  # h of the daily minimum
    ambient_slow_std: float = 1.5  # degC, AR(1) with correlation time ambient_slow_corr_h
    ambient_slow_corr_h: float = 24.0  # h
    ambient_fast_std: float = 0.15  # degC per sample (white)
    solar_peak: float = 450.0  # W/m2 at noon on a clear day
    sunrise_hour: float = 8.0  # h; solar is a half-sine between sunrise and sunset
    sunset_hour: float = 16.5  # h
    cloud_day_min: float = 0.55  # per-day cloudiness factor drawn in [cloud_day_min, 1]
    cloud_fast_std: float = 0.12  # fast AR(1) cloud process (factor clipped to [0, 1])
    cloud_fast_corr_h: float = 1.0  # h
    gains_on: float = 1.0  # internal gains in office hours (unit-less, as in the paper)
    gains_off: float = 0.2  # base load outside office hours: a constant bias
    gains_start_hour: float = 8.0  # h
    gains_end_hour: float = 18.0  # h
    gains_weekend: bool = False  # office hours on Saturday and Sunday too

    def __post_init__(self) -> None:
        if not 0.0 <= self.sunrise_hour < self.sunset_hour <= 24.0:
            raise ConfigError(
                f"sunrise_hour={self.sunrise_hour}, sunset_hour={self.sunset_hour}: expected 0 <= "
                "sunrise < sunset <= 24")
        if self.solar_peak < 0:
            raise ConfigError(f"solar_peak={self.solar_peak}: expected >= 0 W/m2")
        if not 0.0 <= self.cloud_day_min <= 1.0:
            raise ConfigError(f"cloud_day_min={self.cloud_day_min}: expected a fraction in [0, 1]")


def parse_weather_start(start: str) -> tuple[int, int]:
    """Month and day of a weather start, "MM-DD" or "YYYY-MM-DD" (typical years mix years).

    Parameters
    ----------
    start : str
        The start day.

    Returns
    -------
    tuple of (int, int)
        Month and day.

    Raises
    ------
    ConfigError
        For another format, an invalid date or 29 February (a typical year has 365 days).
    """
    parts = str(start).split("-") if isinstance(start, str) else []
    if len(parts) == 3 and len(parts[0]) == 4 and parts[0].isdigit():
        parts = parts[1:]
    if len(parts) != 2 or not all(p.isdigit() and len(p) == 2 for p in parts):
        raise ConfigError(f'weather_start={start!r}: expected a day as "MM-DD" or "YYYY-MM-DD"')
    month, day = int(parts[0]), int(parts[1])
    try:
        _dt.date(2001, month, day)  # a non-leap year: typical years have no 29 February
    except ValueError:
        raise ConfigError(f"weather_start={start!r}: not a day of a typical "
                          "(365-day) year") from None
    return month, day


@dataclass(frozen=True)
class PlantConfig:
    """The simulated building (eq. buildEq-buildC) and its measurement noise."""

    scenario: str = "with_gains"  # with_gains | without_gains (unmeasured internal gains on/off)
    seed: int = 0  # disturbance and noise realisation
    noise_amplitude: float = 0.05  # uniform +-0.05 K on the zone temperature (paper, Sec. III)
    initial_input: float = 300.0  # W, the plant starts at the equilibrium for this input
    zone: str = "zone"  # frame_id of the temperature messages
    size: float = 1.0  # zone size relative to eq. buildEq (capacities and conductances x size)
    weather: WeatherConfig = field(default_factory=WeatherConfig)  # disturbance profiles
    # Internal gains keep weather's office schedule with or without a weather file.
    weather_file: str = ""
    """TMY3 (.csv) or EPW (.epw) file for ambient and solar (GHI); "" = generated"""
    weather_start: str = "01-01"
    """day of the weather file at step 0, "MM-DD" or "YYYY-MM-DD" (year ignored)"""

    def __post_init__(self) -> None:
        check_scenario(self.scenario)
        parse_weather_start(self.weather_start)
        if self.weather_file and not Path(self.weather_file).is_file():
            raise ConfigError(f"weather_file={self.weather_file!r} does not exist: "
                              "expected a TMY3 (.csv) or EPW (.epw) file, or '' for the "
                              "generated weather")
        if self.noise_amplitude < 0:
            raise ConfigError(f"noise_amplitude={self.noise_amplitude}: expected >= 0 K")
        if not (isinstance(self.size, (int, float)) and 0.1 <= self.size <= 10.0):
            raise ConfigError(f"size={self.size!r}: expected a zone size factor in [0.1, 10] "
                              "(1 = the paper's building)")

    @property
    def noise_variance(self) -> float:
        """Variance of the uniform measurement noise, a^2/3 for U(-a, a)."""
        return self.noise_amplitude ** 2 / 3.0


@dataclass(frozen=True)
class ReferenceConfig:
    """Day/night set-point schedule of the zone temperature."""

    day_setpoint: float = 21.0  # degC
    night_setpoint: float = 18.0  # degC
    day_start_hour: float = 7.0  # h, day set-point from this hour
    day_end_hour: float = 19.0  # h, night set-point from this hour

    def __post_init__(self) -> None:
        if not 0.0 <= self.day_start_hour < self.day_end_hour <= 24.0:
            raise ConfigError(
                f"day_start_hour={self.day_start_hour}, day_end_hour={self.day_end_hour}: "
                "expected 0 <= start < end <= 24")


@dataclass(frozen=True)
class OsqpConfig:
    """OSQP settings of the condensed QP (48 variables, box constraints)."""

    eps_abs: float = 1e-6  # absolute tolerance
    eps_rel: float = 1e-6  # relative tolerance
    max_iter: int = 4000  # iterations per solve
    polish: bool = False  # OSQP 1.1 prints to stdout from polishing even with verbose off
    adaptive_rho: bool = True  # OSQP's step-size adaptation
    scaling: int = 10  # Ruiz equilibration iterations
    sigma: float = 1e-6  # OSQP's proximal regularisation of x; the lifted BL needs 1e-3 to converge
    eps_dual_inf: float = 1e-4
    """the lifted BL (cost 1e-10 on most variables) needs ~0 against false alarms"""

    def __post_init__(self) -> None:
        if self.eps_abs <= 0 or self.eps_rel < 0:
            raise ConfigError(f"eps_abs={self.eps_abs}, eps_rel={self.eps_rel}: expected eps_abs > "
                              "0, eps_rel >= 0")
        if self.max_iter < 1:
            raise ConfigError(f"max_iter={self.max_iter}: expected >= 1")


def check_weight(name: str, value: Any, positive: bool, what: str) -> float:
    """A method's weight as a float, or ConfigError naming it and its range.

    Parameters
    ----------
    name : str
        The parameter's name (``reg_lam``).
    value : Any
        The value given.
    positive : bool
        True: the range is (0, inf); False: [0, inf).
    what : str
        What the weight is, for the message.

    Returns
    -------
    float
        The value.

    Raises
    ------
    ConfigError
        If the value is not a finite number in the range.
    """
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value) and (value > 0 if positive else value >= 0))
    if not ok:
        rng = "(0, inf): a finite number > 0" if positive else "[0, inf): a finite number >= 0"
        raise ConfigError(f"{name}={value!r}: expected {rng} ({what})")
    return float(value)


def _type_ok(value: Any, default: Any) -> bool:
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, str):
        return isinstance(value, str)
    if isinstance(default, tuple):
        return isinstance(value, (list, tuple))
    return True


def build(cls: type, data: Mapping[str, Any], source: str = "<dict>", prefix: str = "") -> Any:
    """Build dataclass ``cls`` from a mapping, rejecting unknown keys and wrong types by name.

    Parameters
    ----------
    cls : type
        A config dataclass (of this module, control.settings or studies.settings).
    data : Mapping
        Keys as the dataclass's fields; nested configs as nested mappings.
    source : str, optional
        Where the data came from (a file name), for the error messages.
    prefix : str, optional
        Key path of ``data`` inside the source (for nested configs), for the error messages.

    Returns
    -------
    object
        An instance of ``cls``.

    Raises
    ------
    ConfigError
        For a key that is not a field, a value of the wrong type or an invalid value, naming
        the source, the key and what was expected.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: {prefix or 'top level'} must be a mapping, got "
                          f"{type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    defaults = cls()
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        where = f"{prefix}{key}"
        if key not in known:
            raise unknown_key(source, where, known)
        default = getattr(defaults, key)
        if dataclasses.is_dataclass(default):  # a nested config: built as its own class
            kwargs[key] = build(type(default), value, source, where + ".")
            continue
        if value is None and known[key].default is None:
            kwargs[key] = None
            continue
        if default is None:  # optional float
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            expected = "a number or null"
        else:
            ok = _type_ok(value, default)
            expected = type(default).__name__ if not isinstance(default, tuple) else "a list"
        if not ok:
            raise ConfigError(f"{source}: key {where!r} has {value!r} of type "
                              f"{type(value).__name__}; expected {expected}")
        if isinstance(default, float) and default is not None:
            value = float(value)
        if isinstance(default, tuple):
            value = tuple(value)
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def to_dict(obj: Any) -> Any:
    """A JSON-friendly dict of a (nested) config dataclass.

    Parameters
    ----------
    obj : object
        A config dataclass (or a value inside one).

    Returns
    -------
    object
        Nested dicts and lists of plain values.
    """
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, tuple):
        return list(obj)
    return obj
