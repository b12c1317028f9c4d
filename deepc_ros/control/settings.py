# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The controller's settings: :class:`ControllerConfig`, checked against the method table.

The settings class sits beside what it configures (the method table,
:mod:`deepc_ros.control.methods`, and the controller), above the base settings of
:mod:`deepc_ros.config` (the step, OSQP, the reference) that the control modules use.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from deepc_ros.config import (CV_RULES, FORMULATIONS, ConfigError, OsqpConfig, ReferenceConfig,
                              check_weight)
from deepc_ros.control import methods as _methods

__all__ = ["METHODS", "check_method", "ControllerConfig"]

# The built-in methods (the paper's four), the default method set of a study; the table of every
# registered method is deepc_ros.control.methods.
METHODS: tuple[str, ...] = _methods.BUILTIN


def check_method(method: str) -> str:
    """``method`` if it is a registered method (deepc_ros.control.methods).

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
