# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Configuration of the plant, the controllers and the study, with validation.

Every setting has the paper's value as its default. Values are checked when a
config is built, so a bad setting fails at start with a message that names the
value and what was expected, never half-way through a run.
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from deepc_ros import methods as _methods
# re-exported: one class for the whole package
from deepc_ros.errors import ConfigError, unknown_key  # noqa: F401
from deepc_ros.params import load_yaml

__all__ = [
    "ConfigError", "METHODS", "SCENARIOS", "FORMULATIONS", "CV_RULES", "DT_S", "STEPS_PER_DAY",
    "check_method",
    "check_scenario", "check_weight", "parse_weather_start", "WeatherConfig", "PlantConfig",
    "ReferenceConfig", "OsqpConfig",
    "ControllerConfig", "StudyConfig", "build", "load_study_config", "to_dict",
]

# The built-in methods (the paper's four), the default method set of a study; the table of every
# registered method is deepc_ros.methods.
METHODS: tuple[str, ...] = _methods.BUILTIN
SCENARIOS: tuple[str, ...] = ("with_gains", "without_gains")
FORMULATIONS: tuple[str, ...] = ("condensed", "lifted")
CV_RULES: tuple[str, ...] = ("1se", "min")  # reg_cv_rule (deepc_ros.control.family.cv_lambda)
DT_S: float = 600.0  # the paper's 10-minute step
STEPS_PER_DAY: int = int(86400 / DT_S)


def check_method(method: str) -> str:
    """``method`` if it is a registered method (deepc_ros.methods).

    Parameters
    ----------
    method : str
        A method name.

    Returns
    -------
    str
        The name.

    Raises
    ------
    ConfigError
        Naming the unknown method and the registered ones.
    """
    return _methods.check(method)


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


def _family_weights(cfg: "ControllerConfig") -> tuple[tuple[str, Any, bool, str], ...]:
    """(name, value, positive, what) of each weight of the family methods that is set."""
    out = (("reg_lam", cfg.reg_lam, True, "regularized DeePC's weight on ||g||^2"),
           ("gddpc_beta2", cfg.gddpc_beta2, False, "gamma-DDPC's weight on ||gamma_2||^2"))
    if cfg.gddpc_beta3 is not None:
        out += (("gddpc_beta3", cfg.gddpc_beta3, True, "gamma-DDPC's weight on ||gamma_3||^2; "
                 "unset: gamma_3 = 0"),)
    return out


@dataclass(frozen=True)
class ControllerConfig:
    """The four predictive controllers and their identification experiment."""

    method: str = "arx"  # a name of the method table (`deepc-ros methods` lists them)
    formulation: str = "condensed"
    """condensed | lifted (g as a decision variable, as the paper writes it)"""
    tini: int = 6  # initialisation length, steps (1 h)
    tf: int = 48  # prediction horizon, steps (8 h); must equal the plant's horizon
    lam: float = 1e5  # OP regularisation weight (paper, Sec. III)
    eps_g: float | None = None  # BL relaxation; None derives eq. bleps from tini and the noise
    noise_variance: float = 0.1 ** 2 / 12.0  # measurement-noise variance that eq. bleps uses
    bl_reg: float = 1e-10  # the paper's small quadratic cost on g, kappa, u_bar, K
    # Parameters of the DeePC family beyond the paper's methods (deepc_ros/control/family.py).
    reg_lam: float = 1.0
    """regularized DeePC's weight lambda on ||g||^2 (eq. deepc), finite > 0 (the best of the
    sweep in docs/tuning/report.md)"""
    reg_lam_cv: bool = False
    """regularized DeePC: lambda by k-fold cross-validation of the multi-step prediction error
    on the identification data (reg_lam is then unused)"""
    reg_cv_folds: int = 5  # folds of that cross-validation, >= 2
    reg_cv_rule: str = "1se"
    """how the cross-validation picks lambda: "1se" (the largest within one standard error of the
    smallest error) or "min" (the smallest error)"""
    gddpc_beta2: float = 1e-3
    """gamma-DDPC's weight on ||gamma_2||^2, finite >= 0 (0: the SPC plan; it pulls the input
    toward the data's mean input given p: one day's RMSE 0.20 K at 1e-3, 0.76 K at 1)"""
    gddpc_beta3: float | None = None
    """gamma-DDPC's weight on ||gamma_3||^2, finite > 0; unset: gamma_3 = 0"""
    u_min: float = 0.0  # W
    u_max: float = 600.0  # W
    u_hardware_max: float = 600.0  # W, the heater's range [0, u_hardware_max]
    ident_steps: int = 720  # identification experiment, steps (>= 221 for tini 6, tf 48)
    excitation_seed: int = 1  # seed of the excitation signal
    excitation_hold_min: int = 1  # steps an excitation level is held, at least
    excitation_hold_max: int = 6  # steps, at most
    pinv_rtol: float = 1e-10  # relative cut-off of the pseudo-inverses
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    """day/night set-point schedule"""
    osqp: OsqpConfig = field(default_factory=OsqpConfig)  # OSQP settings
    max_consecutive_fallbacks: int = 6  # failed solves in a row before safe_input is applied
    safe_input: float = 300.0  # W, held when the controller cannot act
    # Fault handling (deepc_ros/faults.py): a measurement outside
    # this range is rejected and substituted; up to max_gap_steps
    # skipped steps are refilled, a longer gap restarts the history.
    temperature_min: float = -40.0  # degC
    temperature_max: float = 60.0  # degC
    # A forecast with a value outside these ranges is rejected and substituted likewise: a finite
    # but absurd value (1e5 degC, 1e300) would otherwise reach the QP and break the solve.
    ambient_min: float = -60.0  # degC
    ambient_max: float = 60.0  # degC
    solar_min: float = 0.0  # W/m2
    solar_max: float = 1500.0  # W/m2 (above the solar constant at ground level)
    max_gap_steps: int = 12
    """skipped steps refilled from predictions; a longer gap restarts the history"""
    # Offset handling (deepc_ros/control/offset.py); both off reproduces the paper.
    offset_free: bool = False
    """add the disturbance estimate d_k = y_k - yhat_{k|k-1} to the prediction"""
    offset_filter: float = 0.1
    """gain of that estimate: d_k = d_{k-1} + offset_filter (e_k - d_{k-1})"""
    affine: bool = False  # constant column in the data: 1'g = 1 (DeePC), a constant term (ARX)
    # Robust BL (deepc_ros/robust.py): box uncertainty of the forecast,
    # bound at the last lead in physical units, growing linearly with
    # the lead from 0 at lead 0 (the measured w_k). 0 = nominal BL.
    bl_uncertainty_ambient: float = 0.0  # K
    bl_uncertainty_solar: float = 0.0  # W/m2

    def __post_init__(self) -> None:
        check_method(self.method)
        if self.formulation not in FORMULATIONS:
            raise ConfigError(
                f"unknown formulation {self.formulation!r}: expected one of "
                f"{', '.join(FORMULATIONS)}")
        if int(self.tini) != self.tini or self.tini < 1:
            raise ConfigError(f"tini={self.tini}: expected an integer >= 1")
        if int(self.tf) != self.tf or self.tf < 1:
            raise ConfigError(f"tf={self.tf}: expected an integer >= 1")
        if not self.u_min < self.u_max:
            raise ConfigError(f"bounds u_min={self.u_min}, u_max={self.u_max} reversed: expected "
                              "u_min < u_max")
        if self.u_min < 0 or self.u_max > self.u_hardware_max:
            raise ConfigError(
                f"bounds [{self.u_min}, {self.u_max}] W outside the hardware range [0, "
                f"{self.u_hardware_max}] W")
        if self.lam <= 0:
            raise ConfigError(f"lam={self.lam}: expected > 0")
        for name, value, positive, what in _family_weights(self):
            check_weight(name, value, positive, what)
        if self.reg_cv_rule not in CV_RULES:
            raise ConfigError(f"reg_cv_rule={self.reg_cv_rule!r}: expected one of "
                              f"{', '.join(CV_RULES)} (how the cross-validation picks reg_lam)")
        if int(self.reg_cv_folds) != self.reg_cv_folds or self.reg_cv_folds < 2:
            raise ConfigError(f"reg_cv_folds={self.reg_cv_folds!r}: expected an integer >= 2 "
                              "(folds of the cross-validation of reg_lam)")
        if self.eps_g is not None and self.eps_g < 0:
            raise ConfigError(f"eps_g={self.eps_g}: expected >= 0 or None (derived from eq. bleps)")
        if self.noise_variance < 0:
            raise ConfigError(f"noise_variance={self.noise_variance}: expected >= 0")
        if not 1 <= self.excitation_hold_min <= self.excitation_hold_max:
            raise ConfigError(
                f"excitation hold [{self.excitation_hold_min}, {self.excitation_hold_max}] steps: "
                "expected 1 <= min <= max")
        if not self.u_min <= self.safe_input <= self.u_max:
            raise ConfigError(f"safe_input={self.safe_input}: expected within [{self.u_min}, "
                              f"{self.u_max}] W")
        if not self.temperature_min < self.temperature_max:
            raise ConfigError(f"temperature range [{self.temperature_min}, "
                              f"{self.temperature_max}] degC: expected temperature_min < "
                              "temperature_max")
        for name, lo, hi, unit in (("ambient", self.ambient_min, self.ambient_max, "degC"),
                                   ("solar", self.solar_min, self.solar_max, "W/m2")):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ConfigError(f"{name} range [{lo}, {hi}] {unit}: expected finite "
                                  f"{name}_min < {name}_max")
        if self.max_consecutive_fallbacks < 0 or self.max_gap_steps < 0:
            raise ConfigError(f"max_consecutive_fallbacks={self.max_consecutive_fallbacks}, "
                              f"max_gap_steps={self.max_gap_steps}: expected integers >= 0")
        if not 0.0 < self.offset_filter <= 1.0:
            raise ConfigError(f"offset_filter={self.offset_filter}: expected a gain in (0, 1]")
        if self.bl_uncertainty_ambient < 0 or self.bl_uncertainty_solar < 0:
            raise ConfigError(f"bl_uncertainty_ambient={self.bl_uncertainty_ambient}, "
                              f"bl_uncertainty_solar={self.bl_uncertainty_solar}: expected >= 0 (0 "
                              "= the nominal, perfect-forecast BL)")
        if self.affine and _methods.get(self.method).affine is None:
            raise ConfigError(f"method={self.method!r} with affine=true: the method has no "
                              "constant-column variant; expected one of "
                              f"{', '.join(n for n in _methods.names() if _methods.get(n).affine)}"
                              " or affine=false")
        if (self.offset_free or self.affine) and self.formulation != "condensed":
            raise ConfigError("offset_free/affine need formulation 'condensed', got "
                              f"{self.formulation!r}")
        if self.formulation == "lifted":
            # osqp.* reaches the lifted QPs too, except what a lifted form fixes (methods.py).
            _methods.check_lifted_osqp(self.osqp)
        needed = self.min_ident_steps
        if self.ident_steps < needed:
            raise ConfigError(
                f"ident_steps={self.ident_steps} too short for Hankel depth "
                f"L=tini+tf={self.tini + self.tf}: expected >= {needed} samples (as many Hankel "
                "columns as rows of [Up; Wp; Yp; Uf; Wf])")

        if self.reg_lam_cv and self.cv_min_train_columns < needed - self.depth + 1:
            raise ConfigError(
                f"reg_cv_folds={self.reg_cv_folds} with ident_steps={self.ident_steps}: a "
                f"training set of the cross-validation of reg_lam keeps "
                f"{self.cv_min_train_columns} Hankel columns, expected >= "
                f"{needed - self.depth + 1} (the rows of [Up; Wp; Yp; Uf; Wf]): more folds or "
                "more identification samples")

    @property
    def cv_min_train_columns(self) -> int:
        """Hankel columns left to the smallest training set of the cross-validated reg_lam.

        A held-out block of at most ceil(n / folds) of the n = ident_steps - L + 1 columns, and
        the L - 1 columns either side that share samples with it, are not trained on
        (:func:`deepc_ros.control.family.cv_errors`).
        """
        n = self.ident_steps - self.depth + 1
        return n - math.ceil(n / self.reg_cv_folds) - 2 * (self.depth - 1)

    @property
    def depth(self) -> int:
        return self.tini + self.tf

    @property
    def min_ident_steps(self) -> int:
        rows = (1 + 2 + 1) * self.tini + (1 + 2) * self.tf
        return rows + self.depth - 1

    @property
    def robust_bl(self) -> bool:
        """BL with a non-zero uncertainty set (eq. bilevel with W-tilde != 0)."""
        return self.bl_uncertainty_ambient > 0 or self.bl_uncertainty_solar > 0

    @property
    def eps_g_value(self) -> float:
        """eq. bleps: eps_g = Tini^2 tr(Sigma_v), unless set explicitly."""
        if self.eps_g is not None:
            return float(self.eps_g)
        return float(self.tini ** 2 * self.noise_variance)


@dataclass(frozen=True)
class StudyConfig:
    """The offline study: scenarios x methods over a number of closed-loop days.

    Attributes
    ----------
    days : float
        Closed-loop days after the identification.
    seed : int
        Seed of the study.
    methods : tuple of str
        Methods to run (registered names).
    scenarios : tuple of str
        Scenarios to run ("with_gains", "without_gains").
    settle_hours : float
        Hours left out at the start of the tracking KPIs.
    plant : PlantConfig
        The plant.
    controller : ControllerConfig
        The controller (its method is replaced by each of ``methods``).

    Raises
    ------
    ConfigError
        On construction, for a non-positive length, a settling time outside the run, or an
        unknown method or scenario.
    """

    days: float = 7.0
    seed: int = 0
    methods: tuple[str, ...] = METHODS
    scenarios: tuple[str, ...] = SCENARIOS
    settle_hours: float = 3.0
    plant: PlantConfig = field(default_factory=PlantConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)

    def __post_init__(self) -> None:
        if self.days <= 0:
            raise ConfigError(f"days={self.days}: expected > 0")
        if self.settle_hours < 0 or self.settle_hours >= self.days * 24:
            raise ConfigError(f"settle_hours={self.settle_hours}: expected in [0, "
                              f"{self.days * 24}) h")
        for m in self.methods:
            check_method(m)
        for s in self.scenarios:
            check_scenario(s)
        if not self.methods or not self.scenarios:
            raise ConfigError("methods and scenarios must each name at least one entry")

    @property
    def control_steps(self) -> int:
        return int(round(self.days * STEPS_PER_DAY))


_NESTED = {"weather": WeatherConfig, "reference": ReferenceConfig, "osqp": OsqpConfig,
           "plant": PlantConfig, "controller": ControllerConfig}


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
        A config dataclass of this module.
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
        if key in _NESTED and dataclasses.is_dataclass(default):
            kwargs[key] = build(_NESTED[key], value, source, where + ".")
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


def load_study_config(path: str | Path | None = None, **overrides: Any) -> StudyConfig:
    """A study config from an optional YAML file (keys as in StudyConfig) plus overrides.

    Parameters
    ----------
    path : str, pathlib.Path or None, optional
        YAML file; None starts from the defaults.
    **overrides
        Top-level keys that replace the file's (None values are ignored).

    Returns
    -------
    StudyConfig
        The validated config.

    Raises
    ------
    ConfigError
        If the file is missing or malformed, or a value is invalid.
    """
    data: dict[str, Any] = load_yaml(path) if path else {}
    source = str(path) if path else "<defaults>"
    data.update({k: v for k, v in overrides.items() if v is not None})
    return build(StudyConfig, data, source)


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
