# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The Monte-Carlo study's runs: its settings, one run's spec and execution, and the plan.

:class:`MonteCarloConfig` (seeds, experiments), :class:`RunSpec` (one closed-loop run: seed,
method, scenario, variant) and :func:`execute` (what a worker runs), :func:`plan` (every run of
a study, longest first for the runner). The study itself: :mod:`deepc_ros.studies.montecarlo`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from functools import partial
from typing import Any, Callable

import numpy as np

from deepc_ros.config import STEPS_PER_DAY, ConfigError, PlantConfig, WeatherConfig
from deepc_ros.control import methods as method_table
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.studies.settings import StudyConfig

__all__ = ["REGIMES", "MonteCarloConfig", "RunSpec", "execute", "arx_gain_ratios", "plan"]


REGIMES = ("office", "off_hours")


@dataclass(frozen=True)
class MonteCarloConfig:
    """What ``deepc-ros study --seeds N`` runs on top of the StudyConfig (validated here).

    Raises
    ------
    ConfigError
        If a seed count is not an integer in range (``seeds`` >= 2, the others <= ``seeds``),
        or ``workers``, ``confidence``, ``robust_days``, ``lifted_steps``, a forecast error
        bound or a sweep scale is out of range.
    """

    seeds: int = 20  # seeds s = seed .. seed + seeds - 1 of the main runs (>= 2)
    offset_seeds: int = 8  # the first seeds, for the offset experiments
    sweep_scales: tuple[float, ...] = (0.0, 1.0, 2.0, 4.0, 8.0)  # x (gains_on, gains_off)
    bias: float = 1.0  # constant internal-gains bias of the timing experiments (1 = gains_on)
    forecast_ambient: float = 2.0  # K, error bound at the last lead (8 h)
    forecast_solar: float = 100.0  # W/m2, error bound at the last lead
    robust_seeds: int = 4  # robust BL costs ~50 ms a step (4512 more variables): a sample
    robust_days: float = 1.0  # closed-loop days of the imperfect-forecast runs of robust BL
    lifted_seeds: int = 3  # the first seeds, for the lifted forms' compute cost
    lifted_steps: int = 12  # control steps of each lifted run
    workers: int = 2  # worker processes (1: in this process)
    confidence: float = 0.95  # of every Student-t interval
    offset_threshold: float = 0.05  # K: an offset is "present" when its interval lies beyond this
    # DeePC variants similar: paired RMSE differences within 10 % of the mean
    similar_rel: float = 0.10
    op_iv_rel: float = 0.01  # OP ~ IV: within 1 % of IV's RMSE
    ratio_equiv: float = 2.0  # compute cost "~": within a factor of 2
    filter_gains: tuple[float, ...] = (0.1, 1.0)  # offset_filter gains of the filter experiment

    def __post_init__(self) -> None:
        for name in ("seeds", "offset_seeds", "robust_seeds", "lifted_seeds"):
            v = getattr(self, name)
            if int(v) != v or v < (2 if name == "seeds" else 0):
                raise ConfigError(f"{name}={v}: expected an integer >= "
                                  f"{2 if name == 'seeds' else 0}"
                                  + (" (a confidence interval needs two seeds)" if name == "seeds"
                                     else ""))
        for name in ("offset_seeds", "robust_seeds", "lifted_seeds"):
            if getattr(self, name) > self.seeds:
                raise ConfigError(f"{name}={getattr(self, name)}: expected <= seeds={self.seeds}")
        if self.workers < 1:
            raise ConfigError(f"workers={self.workers}: expected >= 1")
        if not 0.5 < self.confidence < 1.0:
            raise ConfigError(f"confidence={self.confidence}: expected in (0.5, 1)")
        if self.robust_days <= 0 or self.lifted_steps < 1:
            raise ConfigError(f"robust_days={self.robust_days}, lifted_steps={self.lifted_steps}: "
                              "expected > 0")
        if self.forecast_ambient < 0 or self.forecast_solar < 0:
            raise ConfigError(f"forecast errors {self.forecast_ambient} K, {self.forecast_solar} "
                              "W/m2: expected >= 0")
        if any(s < 0 for s in self.sweep_scales):
            raise ConfigError(f"sweep_scales={self.sweep_scales}: expected scales >= 0")


# -- one run ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunSpec:
    """One closed loop of the study; picklable, executed by ``execute`` in a worker.

    Attributes
    ----------
    experiment, variant : str
        The experiment (``main``, ``offset_free``, ``sweep``, ``timing``, ``forecast``, ...) and
        its variant (the scenario for ``main``); with ``label`` the address in Results.
    label : str
        The method, or ``rbl`` for robust BL.
    seed : int
        The plant's seed (noise, weather); the excitation seed is offset by it too.
    days : float
        Closed-loop days (unless ``control_steps`` is given).
    plant : PlantConfig
        The plant of this run.
    controller : ControllerConfig
        The controller of this run (its ``method`` is the method run).
    gains : tuple of float or None
        Constant internal-gains bias (before, after) the identification
        (:class:`~deepc_ros.studies.offset.GainsProfilePlant`); None: none.
    forecast : tuple of float or None
        Forecast error bounds (ambient K, solar W/m2); None: a perfect forecast.
    center, drop_latest_y : bool
        The knobs of :class:`~deepc_ros.studies.offset.VariantModel`.
    control_steps : int or None
        Closed-loop steps; None: ``days`` worth.
    measure_setup : bool
        Also time building the method's controller from the identification data.
    keep_trajectory : bool
        Keep the closed loop's k, y_true, reference and u in the result.
    settle_hours : float
        Hours of control left out of the KPIs.
    cost : float
        Expected run time (relative), for scheduling the longest first.
    """

    experiment: str
    variant: str
    label: str  # the method, or "rbl" for robust BL
    seed: int
    days: float
    plant: PlantConfig
    controller: ControllerConfig
    gains: tuple[float, float] | None = None  # constant bias (before, after) the identification
    forecast: tuple[float, float] | None = None  # forecast error bounds (ambient K, solar W/m2)
    center: bool = True
    drop_latest_y: bool = False
    control_steps: int | None = None
    measure_setup: bool = False
    keep_trajectory: bool = False
    settle_hours: float = 3.0
    cost: float = 1.0  # expected run time, for scheduling the longest first

    @property
    def method(self) -> str:
        return self.controller.method

    def describe(self) -> str:
        """The run in words, for a message.

        Returns
        -------
        str
            Experiment, variant, label, seed, method and scenario.
        """
        return (f"{self.experiment}/{self.variant} {self.label}: seed {self.seed}, method "
                f"{self.method}, scenario {self.plant.scenario}")


def execute(spec: RunSpec) -> dict[str, Any]:
    """Run one closed loop and return its KPIs (physical units).

    Parameters
    ----------
    spec : RunSpec
        The run: seed, method, scenario and variant.

    Returns
    -------
    dict
        The run's KPIs, its spec's keys and its timings.
    """
    from deepc_ros.control.controller import ClosedLoopController, build_qp
    from deepc_ros.control.model import DataModel
    from deepc_ros.control.predictor import LinearPredictor
    from deepc_ros.control.robust import RobustBLQP
    from deepc_ros.metrics import settle_steps, summarize
    from deepc_ros.sim.forecast import ForecastErrorConfig, ForecastErrorPlant
    from deepc_ros.sim.loop import run_closed_loop
    from deepc_ros.studies.offset import (GainsProfilePlant, VariantController,
                                          initial_condition_carry_over, offset_metrics)

    t0 = time.perf_counter()
    cfg = spec.controller
    steps = spec.control_steps or int(round(spec.days * STEPS_PER_DAY))
    factory: Callable[..., Any] | None = None
    if spec.gains is not None:
        factory = partial(GainsProfilePlant, switch_step=cfg.ident_steps, before=spec.gains[0],
                          after=spec.gains[1])
    if spec.forecast is not None:
        errors = ForecastErrorConfig(ambient=spec.forecast[0], solar=spec.forecast[1],
                                     seed=spec.seed)
        factory = partial(ForecastErrorPlant, errors=errors)
    ctrl: ClosedLoopController
    if not spec.center or spec.drop_latest_y:
        ctrl = VariantController(cfg, center=spec.center, drop_latest_y=spec.drop_latest_y)
    else:
        ctrl = ClosedLoopController(cfg)
    pred1: list[float] = []
    traj, ctrl = run_closed_loop(
        spec.plant, cfg, steps, controller=ctrl, plant_factory=factory,
        on_step=lambda k, s: pred1.append(float(s.y_plan[0]) if s.y_plan.size else math.nan))
    mask = traj.control_mask()
    settle = min(settle_steps(spec.settle_hours), max(int(mask.sum()) - 2, 0))
    kpi = summarize(traj.y_true[mask], traj.y_measured[mask], traj.u[mask], traj.reference[mask],
                    traj.solve_ms[mask], traj.fallback[mask], settle,
                    u_bounds=(cfg.u_min, cfg.u_max))
    kpi.update(offset_metrics(traj, spec.plant.weather, cfg.u_min, cfg.u_max, np.array(pred1),
                              spec.settle_hours, cfg.tini))
    kpi["u_min"], kpi["u_max"] = float(traj.u[mask].min()), float(traj.u[mask].max())
    kpi["iterations_median"] = float(np.median(traj.iterations[mask]))
    qp = ctrl.qp(spec.method)
    pred = getattr(qp, "base", None) or getattr(qp, "predictor", None)
    if isinstance(pred, LinearPredictor):
        co = initial_condition_carry_over(pred, cfg.tini, ctrl.model.blocks.nw)
        kpi["carry_over_1"], kpi["carry_over_6"], kpi["carry_over_48"] = (
            float(co[0]), float(co[min(5, co.size - 1)]), float(co[-1]))
        # Causality of the predictor: how much y_{k+j} depends on later inputs u_{k+i}, i > j (0 for
        # ARX, eq. refmpc; the DeePC predictors of eq. iv2b are non-causal), and how much yhat_{k+1}
        # depends on the
        # forecast beyond the measured w_k (lead >= 1).
        G = pred.G
        kpi["G_noncausal_share"] = float(np.linalg.norm(np.triu(G, 1)) / max(np.linalg.norm(G),
                                                                             1e-300))
        nw = ctrl.model.blocks.nw
        kpi["pred1_forecast_sensitivity"] = float(np.abs(pred.F[0,
                                                                cfg.tini * (2 + nw) + nw:]).sum())
    if spec.method == "arx" and ctrl.model is not None:
        kpi["arx_pole_max"] = float(np.max(np.abs(ctrl.model.arx_model.poles())))
        kpi.update(arx_gain_ratios(ctrl.model))
    if spec.method == "reg" and ctrl.model is not None:
        # the lambda regularized DeePC ran with (the config's, or the cross-validated one)
        kpi["reg_lambda"] = float(ctrl.model.reg_lambda)
    if isinstance(qp, RobustBLQP):
        K = qp.K_matrix()
        kpi["robust_tightened_share"] = qp.tightened_steps / max(qp.steps, 1)
        kpi["robust_K_abs_max"] = float(np.abs(K).max())
        # How far the box can move the planned inputs from u-bar [W] (largest over the plan).
        kpi["robust_margin_max_W"] = float(qp.margins().max() * ctrl.model.norm.u_std)
    if spec.measure_setup and ctrl.model is not None:
        # Building the method's controller from the identification data (predictor + OSQP setup).
        ts = time.perf_counter()
        fresh = DataModel(ctrl.model.data, cfg)
        build_qp(fresh, spec.method)
        kpi["setup_ms"] = 1e3 * (time.perf_counter() - ts)
    kpi["run_wall_s"] = time.perf_counter() - t0
    out: dict[str, Any] = {"experiment": spec.experiment, "variant": spec.variant,
                           "label": spec.label,
                           "seed": spec.seed, "kpi": kpi}
    if spec.keep_trajectory:
        sel = mask.copy()
        out["trajectory"] = {"k": traj.k[sel].tolist(), "y_true": traj.y_true[sel].tolist(),
                             "reference": traj.reference[sel].tolist(), "u": traj.u[sel].tolist()}
    return out


def arx_gain_ratios(model: Any) -> dict[str, float]:
    """Steady-state gains of the fitted ARX model (physical units) over the plant's true ones.

    The plant's are C (I - A)^-1 [B E]: > 1 on solar means the model attributes other heat (the
    unmeasured internal gains, which coincide with daylight) to the sun.

    Parameters
    ----------
    model : ArxModel
        The fitted ARX model.

    Returns
    -------
    dict of str to float
        The ratio per input (``u``, ``ambient``, ``solar``).
    """
    from deepc_ros.sim.building import A, B, C, E
    true = C @ np.linalg.solve(np.eye(3) - A, np.column_stack([B, E[:, :2]]))
    arx, n = model.arx_model, model.norm
    den = 1.0 - float(arx.a.sum())
    # a unit pole (noise-free, over-parameterised fit): no finite steady-state gain
    if abs(den) < 1e-9:
        return {f"arx_gain_ratio_{name}": math.nan for name in ("u", "ambient", "solar")}
    est = [arx.b.sum() * n.y_std / n.u_std / den] + [arx.c[:,
                                                           ch].sum() * n.y_std / n.w_std[ch] / den
                                                     for ch in range(2)]
    return {f"arx_gain_ratio_{name}": float(e / t) for name, e,
            t in zip(("u", "ambient", "solar"), est, true)}


# -- the plan -----------------------------------------------------------------------------------

def _scaled_weather(w: WeatherConfig, scale: float) -> WeatherConfig:
    return replace(w, gains_on=w.gains_on * scale, gains_off=w.gains_off * scale)


def plan(cfg: StudyConfig, mc: MonteCarloConfig) -> list[RunSpec]:
    """Every run of the study (see the module docstring).

    Parameters
    ----------
    cfg : StudyConfig
        Scenarios, methods, plant, controller, first seed, days and settling time.
    mc : MonteCarloConfig
        Seeds and settings of the experiments.

    Returns
    -------
    list of RunSpec
        The main and offset-free runs of every seed, scenario and method, then the offset
        experiments, the imperfect-forecast runs and the lifted-form sample.
    """
    seeds = [cfg.seed + i for i in range(mc.seeds)]
    methods = cfg.methods
    specs: list[RunSpec] = []

    def spec(experiment: str, variant: str, method: str, s: int, scenario: str = "with_gains",
             weather: WeatherConfig | None = None, days: float | None = None,
             label: str | None = None,
             cost: float = 1.0, **kw: Any) -> RunSpec:
        ctrl_kw = kw.pop("ctrl", {})
        plant = replace(cfg.plant, scenario=scenario, seed=s, weather=weather or cfg.plant.weather)
        ctrl = replace(cfg.controller, method=method, noise_variance=plant.noise_variance,
                       excitation_seed=cfg.controller.excitation_seed + s, **ctrl_kw)
        return RunSpec(experiment, variant, label or method, s, cfg.days if days is None else days,
                       plant, ctrl,
                       settle_hours=cfg.settle_hours, cost=cost, **kw)

    for s in seeds:
        for sc in cfg.scenarios:
            for m in methods:
                specs.append(spec("main", sc, m, s, sc, measure_setup=True,
                                  keep_trajectory=(sc == "with_gains")))
                specs.append(spec("offset_free", sc, m, s, sc, ctrl={"offset_free": True}))
    no_gains = _scaled_weather(cfg.plant.weather, 0.0)
    b = mc.bias
    for s in seeds[:mc.offset_seeds]:
        for m in methods:
            for scale in mc.sweep_scales:
                if ((scale == 0.0 and "without_gains" in cfg.scenarios)
                        or (scale == 1.0 and "with_gains" in cfg.scenarios)):
                    continue  # the main runs
                specs.append(spec("sweep", f"x{scale:g}", m, s,
                                  weather=_scaled_weather(cfg.plant.weather, scale)))
            for variant, gains in (("constant", (b, b)), ("after_ident", (0.0, b)),
                                   ("ident_only", (b, 0.0))):
                specs.append(spec("timing", variant, m, s, weather=no_gains, gains=gains,
                                  keep_trajectory=(s == seeds[0] and variant == "after_ident")))
            specs.append(spec("timing", "after_ident+offset_free", m, s, weather=no_gains,
                              gains=(0.0, b),
                              ctrl={"offset_free": True}, keep_trajectory=(s == seeds[0])))
            specs.append(spec("timing", "after_ident+affine", m, s, weather=no_gains,
                              gains=(0.0, b), ctrl={"affine": True}))
            specs.append(spec("normalisation", "constant, no mean removal", m, s, weather=no_gains,
                              gains=(b, b),
                              center=False))
            specs.append(spec("normalisation", "constant, no mean removal + constant column", m, s,
                              weather=no_gains, gains=(b, b), center=False, ctrl={"affine": True}))
            specs.append(spec("affine", "with_gains + constant column", m, s,
                              ctrl={"affine": True}))
            for sc in ("without_gains", "with_gains"):
                # Noise-free identification and control: what is
                # left of the offset is not errors-in-variables.
                r = spec("noise", f"{sc}, no measurement noise", m, s, sc)
                specs.append(replace(r, plant=replace(r.plant, noise_amplitude=0.0),
                                     controller=replace(r.controller, noise_variance=0.0)))
            for g in mc.filter_gains:
                # the default gain is the offset_free experiment
                if g != ControllerConfig().offset_filter:
                    specs.append(spec("filter", f"gain {g:g}", m, s,
                                      ctrl={"offset_free": True, "offset_filter": g}))
            if method_table.get(m).is_deepc:
                for sc in ("with_gains", "without_gains"):
                    specs.append(spec("initial_condition", f"{sc}, y_ini without y_k", m, s, sc,
                                      drop_latest_y=True))
    fc = (mc.forecast_ambient, mc.forecast_solar)
    for s in seeds:
        for m in methods:
            specs.append(spec("forecast", "imperfect", m, s, forecast=fc, keep_trajectory=True))
    for s in seeds[:mc.robust_seeds]:
        for m in methods:
            specs.append(spec("forecast_robust", "imperfect", m, s, days=mc.robust_days,
                              forecast=fc,
                              keep_trajectory=(m == "bl")))
        if "bl" in methods:
            specs.append(spec("forecast_robust", "imperfect", "bl", s, days=mc.robust_days,
                              forecast=fc, label="rbl",
                              cost=50.0 * mc.robust_days, keep_trajectory=True,
                              ctrl={"bl_uncertainty_ambient": fc[0],
                                    "bl_uncertainty_solar": fc[1]}))
    for s in seeds[:mc.lifted_seeds]:
        for m in methods:
            form = method_table.get(m).lifted
            if form is None:
                continue  # no lifted form (ARX: its condensed form is its natural form)
            specs.append(spec("lifted", "with_gains", m, s, control_steps=mc.lifted_steps,
                              ctrl={"formulation": "lifted"},
                              cost=form.cost * mc.lifted_steps / 24))
    return specs
