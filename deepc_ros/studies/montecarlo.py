# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Monte-Carlo study: the paper's findings with confidence intervals, and further questions.

The further questions: the offset, the robust bi-level form on imperfect forecasts, and the
compute cost.

``deepc-ros study --seeds N`` runs, for seeds s = seed .. seed+N-1 (each varies the measurement
noise, the weather and the identification excitation: PlantConfig.seed = s, excitation_seed =
excitation_seed + s), every method in both scenarios of the paper, and on top:

* ``offset_free``: the same runs with the offered offset-free option (offset.py), N seeds;
* the offset experiments (first ``offset_seeds`` seeds): a sweep of the internal gains' magnitude,
  a constant bias present during identification and/or control, the normalisation's mean removal
  off, y_ini without the latest measurement, the constant column, the estimate's filter gain;
* ``forecast``: imperfect forecasts (robust.py) for the four methods, N seeds; ``forecast_robust``:
  the four methods and robust BL on the same forecasts (first ``robust_seeds`` seeds,
  ``robust_days`` days: the robust QP carries K and costs ~50 ms a step);
* ``lifted``: a short sample of the lifted forms (lifted.py) for the compute-cost finding.

Runs are independent and go to the studies' runner (runner.py: local worker processes with one
BLAS thread each by default, two workers on two cores; or a Dask cluster). Statistics are over
seeds: mean and a Student-t confidence interval; differences are paired by seed (same noise,
weather and excitation).
"""
from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any, Callable

import numpy as np

from deepc_ros.config import STEPS_PER_DAY, ConfigError, PlantConfig, WeatherConfig, to_dict
from deepc_ros.control import methods as method_table
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.jsonio import dumps
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.statistics import (STUDY_LABELS, Results, fmt_ci, fmt_ratio,  # noqa: F401
                                          interval, labels, log_ratio, t_quantile)

__all__ = [
    "MonteCarloConfig", "RunSpec", "plan", "verdicts", "run_montecarlo", "add_arguments", "cli_run",
]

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
    """Run one closed loop and return its KPIs (physical units)."""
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


# -- verdicts
# ---------------------------------------------------------------------------------------

def _sci(c: dict[str, float]) -> str:
    return f"{c['mean']:+.1e} [{c['lo']:+.1e}, {c['hi']:+.1e}]"


def _verdict(reproduced: bool, refuted: bool) -> str:
    return "reproduced" if reproduced else ("not reproduced" if refuted else "inconclusive")


def _finding(name: str, scenario: str, verdict: str, deciding: str, rule: str,
             evidence: str) -> dict[str, str]:
    return {"finding": name, "scenario": scenario, "verdict": verdict, "deciding": deciding,
            "rule": rule,
            "evidence": evidence}


def verdicts(res: Results, cfg: StudyConfig, mc: MonteCarloConfig) -> list[dict[str, str]]:
    """Each of the paper's findings: reproduced / not reproduced / inconclusive.

    With the interval that decides it (all intervals:
    paired by seed, ``mc.confidence``).

    Parameters
    ----------
    res : Results
        The per-seed KPIs of the runs of :func:`plan`.
    cfg : StudyConfig
        The scenarios and methods run (a finding is decided only if its runs are present).
    mc : MonteCarloConfig
        Confidence and the thresholds of the rules (``similar_rel``, ``op_iv_rel``,
        ``offset_threshold``, ``ratio_equiv``).

    Returns
    -------
    list of dict of str to str
        One record per finding: ``finding``, ``scenario``, ``verdict`` (``reproduced``,
        ``not reproduced`` or ``inconclusive``), ``deciding`` (the deciding interval),
        ``rule`` and ``evidence``; the compute-cost finding (the paper's Tab. cmpr) last.
    """
    out: list[dict[str, str]] = []
    methods = cfg.methods
    deepc = list(method_table.deepc_names(tuple(methods)))
    pct = f"{100 * mc.confidence:g} %"
    for sc in cfg.scenarios:
        if "arx" in methods and deepc:
            for key, name, sign in (("rmse", "ARX-MPC has the smallest tracking RMSE", 1.0),
                                    ("smoothness", "ARX-MPC has the smoothest input", -1.0)):
                # d > 0 supports the finding: RMSE_m - RMSE_ARX, or smoothness_ARX - smoothness_m.
                d = {m: res.paired(("main", sc, m), ("main", sc, "arx"), key) for m in deepc}
                if sign < 0:
                    d = {m: {**c, "mean": -c["mean"], "lo": -c["hi"], "hi": -c["lo"]} for m,
                         c in d.items()}
                weakest = min(deepc, key=lambda m: d[m]["lo"])
                ok = all(d[m]["lo"] > 0 for m in deepc)
                bad = [m for m in deepc if d[m]["hi"] < 0]
                decide = bad[0] if bad else weakest
                what = "RMSE_m - RMSE_ARX [K]" if sign > 0 else "smoothness_ARX - smoothness_m"
                out.append(_finding(
                    name, sc, _verdict(ok, bool(bad)),
                    f"{labels()[decide]}: {fmt_ci(d[decide])}",
                    f"reproduced if the {pct} interval of {what} is > 0 for every DeePC variant; "
                    "not reproduced if one lies < 0",
                    "; ".join(f"{m.upper()} {fmt_ci(d[m])}" for m in deepc)))
        if len(deepc) >= 2:
            mean = float(np.mean([res.ci("main", sc, m, "rmse")["mean"] for m in deepc]))
            margin = mc.similar_rel * mean
            pairs = [(a, b) for i, a in enumerate(deepc) for b in deepc[i + 1:]]
            d = {(a, b): res.paired(("main", sc, a), ("main", sc, b), "rmse") for a, b in pairs}
            worst = max(pairs, key=lambda p: max(abs(d[p]["lo"]), abs(d[p]["hi"])))
            ok = all(-margin < d[p]["lo"] and d[p]["hi"] < margin for p in pairs)
            bad = any(d[p]["lo"] > margin or d[p]["hi"] < -margin for p in pairs)
            out.append(_finding(
                "the DeePC variants perform similarly", sc, _verdict(ok, bad),
                f"{worst[0].upper()} - {worst[1].upper()}: {fmt_ci(d[worst])} K",
                "reproduced if every paired RMSE difference lies within "
                f"+-{100 * mc.similar_rel:g} % of their mean (+-{margin:.4f} K)",
                "; ".join(f"{a.upper()}-{b.upper()} {fmt_ci(d[(a, b)])}" for a, b in pairs)))
        if "op" in methods and "iv" in methods:
            margin = mc.op_iv_rel * res.ci("main", sc, "iv", "rmse")["mean"]
            d = res.paired(("main", sc, "op"), ("main", sc, "iv"), "rmse")
            out.append(_finding(
                "OP and IV DeePC are nearly identical", sc,
                _verdict(-margin < d["lo"] and d["hi"] < margin,
                         d["lo"] > margin or d["hi"] < -margin),
                f"RMSE_OP - RMSE_IV: {d['mean']:+.1e} [{d['lo']:+.1e}, {d['hi']:+.1e}] K",
                f"reproduced if the interval lies within +-{100 * mc.op_iv_rel:g} % of IV's RMSE "
                f"(+-{margin:.5f} K)",
                "RMSE_OP - RMSE_IV " + _sci(d) + "; smoothness OP - IV "
                + _sci(res.paired(("main", sc, "op"), ("main", sc, "iv"), "smoothness"))))
    if {"with_gains", "without_gains"} <= set(cfg.scenarios) and {"arx", "op", "bl",
                                                                  "iv"} <= set(methods):
        th = mc.offset_threshold
        shift = {(m, rg): res.paired(("main", "with_gains", m), ("main", "without_gains", m),
                                     f"offset_{rg}")
                 for m in ("arx", "op", "bl", "iv") for rg in REGIMES}

        def present(m: str) -> bool:
            return any(shift[(m, rg)]["lo"] > th or shift[(m, rg)]["hi"] < -th for rg in REGIMES)

        def absent(m: str) -> bool:
            return all(-th < shift[(m, rg)]["lo"] and shift[(m, rg)]["hi"] < th for rg in REGIMES)

        ok = present("op") and present("iv") and absent("bl") and absent("arx")
        bad = absent("op") or absent("iv") or present("bl") or present("arx")
        key = max(((m, rg) for m in ("op", "iv") for rg in REGIMES),
                  key=lambda p: max(abs(shift[p]["lo"]), abs(shift[p]["hi"])))
        out.append(_finding(
            "OP and IV DeePC show a steady-state offset under internal gains, BL and ARX do not",
            "with_gains vs without_gains", _verdict(ok, bad),
            f"{key[0].upper()} {key[1].replace('_', ' ')}: {fmt_ci(shift[key], 3)} K",
            "offset = mean(y - r) on flat reference, input unsaturated for the last hour, per "
            "regime of the gains schedule; shift = with gains - without, paired by seed; present "
            f"if an interval lies beyond +-{th:g} K, absent if all lie within",
            "; ".join(f"{m.upper()} {rg.replace('_', ' ')} {fmt_ci(shift[(m, rg)], 3)}"
                      for m in ("arx", "op", "bl", "iv") for rg in REGIMES)))
    out.extend(compute_verdicts(res, cfg, mc))
    return out


#: The finding decided by solve times (compute_verdicts): its verdict depends on the machine.
COMPUTE_FINDING = "compute cost BL > OP > ARX ~ IV"


def compute_verdicts(res: Results, cfg: StudyConfig, mc: MonteCarloConfig) -> list[dict[str, str]]:
    """The finding 'Compute cost BL > OP > ARX ~ IV' (the paper's Tab. cmpr) in three readings.

    paper's forms: OP and BL lifted (g a decision variable, as the paper states them), IV as the
    paper reshapes it (eq. iv2b, our condensed IV), ARX as eq. refmpc; condensed: all four as this
    package runs them; lifted: IV as eq. ivorig too. Per-step solve times, median per run, ratios
    paired by seed (with gains).
    """
    if not {"arx", "op", "bl", "iv"} <= set(cfg.methods) or "with_gains" not in cfg.scenarios:
        return []
    main = lambda m: ("main", "with_gains", m)  # noqa: E731
    lift = lambda m: ("lifted", "with_gains", m)  # noqa: E731
    q = mc.ratio_equiv
    out = []
    readings = {"paper's forms (OP, BL lifted; IV eq. iv2b; ARX)": {"arx": main("arx"),
                                                                    "iv": main("iv"),
                                                                    "op": lift("op"),
                                                                    "bl": lift("bl")},
                "condensed (all four as deepc_ros runs them)": {m: main(m)
                                                                for m in ("arx", "op", "bl", "iv")},
                "lifted (IV as eq. ivorig)": {"arx": main("arx"), "iv": lift("iv"),
                                              "op": lift("op"), "bl": lift("bl")}}
    for reading, src in readings.items():
        if any(not res.has(*v) for v in src.values()):
            continue
        r_bl_op = log_ratio(res, src["bl"], src["op"])
        r_op_arx = log_ratio(res, src["op"], src["arx"])
        r_op_iv = log_ratio(res, src["op"], src["iv"])
        r_iv_arx = log_ratio(res, src["iv"], src["arx"])
        gt = [r_bl_op, r_op_arx, r_op_iv]
        ok = all(r["lo"] > 1 for r in gt) and 1 / q < r_iv_arx["lo"] and r_iv_arx["hi"] < q
        # ">" fails when the ratio is below 1 or practically 1 (its interval inside [1/q, q]).
        bad = (any(r["hi"] < 1 or (1 / q < r["lo"] and r["hi"] < q) for r in gt)
               or r_iv_arx["lo"] > q or r_iv_arx["hi"] < 1 / q)
        weakest = min((("BL/OP", r_bl_op), ("OP/ARX", r_op_arx), ("OP/IV", r_op_iv)),
                      key=lambda t: t[1]["lo"] if np.isfinite(t[1]["lo"]) else -math.inf)
        iv_fail = not (1 / q < r_iv_arx["lo"] and r_iv_arx["hi"] < q)
        decide = (f"IV/ARX {fmt_ratio(r_iv_arx)}" if iv_fail
                  else f"{weakest[0]} {fmt_ratio(weakest[1])}")
        out.append(_finding(
            COMPUTE_FINDING, reading, _verdict(ok, bad), decide,
            "per-step solve time ratios (median per run, paired by seed): reproduced if the "
            f"BL/OP, OP/ARX, OP/IV intervals lie above 1 and IV/ARX within [1/{q:g}, {q:g}]; not "
            f"reproduced if a '>' ratio lies below 1 or inside [1/{q:g}, {q:g}] (equal cost), or "
            "IV/ARX outside it",
            f"BL/OP {fmt_ratio(r_bl_op)}; OP/ARX {fmt_ratio(r_op_arx)}; OP/IV "
            f"{fmt_ratio(r_op_iv)}; IV/ARX {fmt_ratio(r_iv_arx)}"))
    return out


# -- the offset analysis -------------------------------------------------------------------------

def offset_analysis(res: Results, cfg: StudyConfig, mc: MonteCarloConfig) -> dict[str, Any]:
    """Tables of the offset experiments and the checks of the explanation (numbers in report.md)."""
    methods = cfg.methods
    th = mc.offset_threshold
    keys = ("offset_office", "offset_off_hours", "pred1_bias_office", "pred1_bias_off_hours",
            "flat_saturated_share", "offset_flat", "carry_over_48", "rmse", "smoothness",
            "arx_gain_ratio_solar", "arx_gain_ratio_u")

    def source(scale: float) -> tuple[str, str]:
        if scale == 0.0 and "without_gains" in cfg.scenarios:
            return ("main", "without_gains")
        if scale == 1.0 and "with_gains" in cfg.scenarios:
            return ("main", "with_gains")
        return ("sweep", f"x{scale:g}")

    seeds = {cfg.seed + i for i in range(mc.offset_seeds)}

    def ci_sub(exp: str, var: str, m: str, key: str) -> dict[str, float]:
        v = res.values(exp, var, m, key)
        return interval([v[s] for s in sorted(v) if s in seeds], mc.confidence)

    sweep = {f"{scale:g}": {m: {k: ci_sub(*source(scale), m, k) for k in keys} for m in methods}
             for scale in mc.sweep_scales}
    rows: list[tuple[str, str, str]] = [("main", "without_gains", "no internal gains"),
                                        ("main", "with_gains", "internal gains (paper)"),
                                        ("noise", "without_gains, no measurement noise",
                                         "no gains, no measurement noise"),
                                        ("noise", "with_gains, no measurement noise",
                                         "internal gains, no measurement noise"),
                                        ("timing", "constant",
                                         f"constant bias {mc.bias:g} in identification and "
                                         "control"),
                                        ("timing", "after_ident",
                                         f"bias {mc.bias:g} only after identification"),
                                        ("timing", "ident_only",
                                         f"bias {mc.bias:g} only during identification"),
                                        ("normalisation", "constant, no mean removal",
                                         "constant bias, no mean removal"),
                                        ("normalisation",
                                         "constant, no mean removal + constant column",
                                         "constant bias, no mean removal, constant column"),
                                        ("affine", "with_gains + constant column",
                                         "internal gains, constant column"),
                                        ("initial_condition", "with_gains, y_ini without y_k",
                                         "internal gains, y_ini without y_k"),
                                        ("initial_condition", "without_gains, y_ini without y_k",
                                         "no gains, y_ini without y_k"),
                                        ("timing", "after_ident+affine",
                                         "bias after identification, constant column"),
                                        ("offset_free", "with_gains",
                                         "internal gains, offset-free"),
                                        ("timing", "after_ident+offset_free",
                                         "bias after identification, offset-free")]
    experiments = []
    for exp, var, text in rows:
        if not any(res.has(exp, var, m) for m in methods):
            continue
        experiments.append({"experiment": exp, "variant": var, "text": text,
                            "by_method": {m: {k: ci_sub(exp, var, m, k) for k in keys}
                                          for m in methods if res.has(exp, var, m)}})
    # Checks of the explanation, each a paired interval against the no-gains baseline.
    base = ("main", "without_gains")
    checks: list[dict[str, Any]] = []

    def paired_sub(a: tuple[str, str, str], b: tuple[str, str, str], key: str) -> dict[str, float]:
        va, vb = res.values(*a, key), res.values(*b, key)
        return interval([va[s] - vb[s] for s in sorted(set(va) & set(vb) & seeds)], mc.confidence)

    def add(name: str, claim: str, intervals: dict[str, dict[str, float]], holds: bool) -> None:
        checks.append({"check": name, "claim": claim, "holds": bool(holds),
                       "intervals": dict(intervals.items())})

    if all(res.has("main", sc, m) for sc in ("with_gains", "without_gains") for m in methods):
        # 1. The offset is the one-step prediction bias (the
        # controller is near dead-beat: no input weight).
        gaps = {}
        for exp, var, _ in rows:
            for m in methods:
                if not res.has(exp, var, m):
                    continue
                o, p = res.values(exp, var, m, "offset_office"), res.values(exp, var, m,
                                                                            "pred1_bias_office")
                for s in set(o) & set(p) & seeds:
                    if np.isfinite(o[s]) and np.isfinite(p[s]):
                        gaps[(exp, var, m, s)] = (o[s], p[s])
        if gaps:
            o = np.array([v[0] for v in gaps.values()])
            p = np.array([v[1] for v in gaps.values()])
            slope = float(np.polyfit(p, o, 1)[0]) if np.ptp(p) > 0 else math.nan
            add("one_step_bias",
                "the steady-state offset equals the bias of the one-step prediction yhat_{k|k-1} "
                "(office hours, every run)",
                {"max |offset - one-step bias| [K]": {"mean": float(np.max(np.abs(o - p))),
                                                      "lo": math.nan, "hi": math.nan, "n": len(o)},
                 "slope offset vs one-step bias": {"mean": slope, "lo": math.nan, "hi": math.nan,
                                                   "n": len(o)}},
                bool(np.max(np.abs(o - p)) < 0.02 and abs(slope - 1) < 0.2))
        # 2. A bias that is the same in identification and control is absorbed (normalisation).
        if all(res.has("timing", "constant", m) for m in methods):
            iv = {m: paired_sub(("timing", "constant", m), (*base, m), "offset_office")
                  for m in methods}
            add("constant_bias_absorbed",
                "a constant bias present in identification and control leaves no offset (vs no "
                f"gains, within +-{th:g} K)",
                iv, all(-th < c["lo"] and c["hi"] < th for c in iv.values()))
        # 3. A bias that changes after identification
        # produces the offset, the same for every method.
        if all(res.has("timing", v, m) for v in ("after_ident", "ident_only") for m in methods):
            after = {m: paired_sub(("timing", "after_ident", m), (*base, m), "offset_office")
                     for m in methods}
            before = {m: paired_sub(("timing", "ident_only", m), (*base, m), "offset_office")
                      for m in methods}
            spread = max(c["mean"] for c in after.values()) - min(c["mean"] for c in after.values())
            add("bias_change_drives_offset",
                "a bias appearing after identification shifts every method up, one that "
                "disappears shifts it down",
                {**{f"{m.upper()} after_ident": c for m, c in after.items()},
                 **{f"{m.upper()} ident_only": c for m, c in before.items()}},
                all(c["lo"] > 0 for c in after.values())
                and all(c["hi"] < 0 for c in before.values()))
            add("same_for_all_methods",
                "the offset of a bias change is the same for all methods (spread of the means "
                "below a third of the mean)",
                {"spread of the means [K]": {"mean": spread, "lo": math.nan, "hi": math.nan,
                                             "n": len(after)},
                 "mean over methods [K]": {"mean": float(np.mean([c["mean"]
                                                                  for c in after.values()])),
                                           "lo": math.nan, "hi": math.nan, "n": len(after)}},
                spread < abs(float(np.mean([c["mean"] for c in after.values()]))) / 3)
        # 4. The mean removal is not needed to absorb a constant
        # bias here (lagged y and u act as a constant).
        if all(res.has("normalisation", "constant, no mean removal", m) for m in methods):
            iv = {m: paired_sub(("normalisation", "constant, no mean removal", m),
                                ("timing", "constant", m),
                                "offset_office") for m in methods}
            add("mean_removal_not_needed",
                "without the mean removal a constant bias still leaves no offset (vs with it, "
                f"within +-{th:g} K)",
                iv, all(-th < c["lo"] and c["hi"] < th for c in iv.values()))
        # 5. Dropping y_k from the DeePC initial condition changes the offset little.
        ic = {m: paired_sub(("initial_condition", "with_gains, y_ini without y_k", m),
                            ("main", "with_gains", m),
                            "offset_office") for m in methods
              if res.has("initial_condition", "with_gains, y_ini without y_k", m)}
        if ic:
            add("initial_condition_minor",
                "y_ini without the latest measurement changes the office-hours offset by less "
                f"than {th:g} K",
                ic, all(-th < c["lo"] and c["hi"] < th for c in ic.values()))
        # 6. The offset-free augmentation removes the offset
        # of a bias change (and the noise-induced one).
        if all(res.has("timing", "after_ident+offset_free", m) for m in methods):
            of = {m: ci_sub("timing", "after_ident+offset_free", m, "offset_office")
                  for m in methods}
            add("offset_free_removes",
                "with the offset-free estimate a bias change after identification leaves no "
                f"offset (office offset within +-{th / 5:g} K)", of,
                all(-th / 5 < c["lo"] and c["hi"] < th / 5 for c in of.values()))
        # 8. The offset without any gains is an
        # errors-in-variables bias of least squares on noisy data.
        if all(res.has("noise", "without_gains, no measurement noise", m) for m in methods):
            nf = {f"{m.upper()} no noise": ci_sub("noise", "without_gains, no measurement noise", m,
                                                  "offset_office")
                  for m in methods}
            wn = {f"{m.upper()} with noise": ci_sub("main", "without_gains", m, "offset_office")
                  for m in methods}
            add("noise_causes_baseline",
                "without gains the remaining offset comes from the measurement noise in the "
                "identification data: without noise it vanishes (|mean| < 0.003 K), with noise its "
                "interval lies above 0",
                {**wn, **nf}, all(abs(c["mean"]) < 0.003 for c in nf.values())
                and all(c["lo"] > 0 for c in wn.values()))
        # 9. Why the offset does not grow with the gains:
        # the unmeasured gains are learnt as solar heat.
        if "arx" in methods and len(mc.sweep_scales) > 1:
            scales = sorted(mc.sweep_scales)
            ratio = {f"x{sc:g}": sweep[f"{sc:g}"]["arx"]["arx_gain_ratio_solar"] for sc in scales}
            low, high = ratio[f"x{scales[0]:g}"], ratio[f"x{[x for x in scales if x <= 4][-1]:g}"]
            add("gains_learnt_as_solar",
                "the larger the gains in the identification data, the more ARX's steady-state "
                "solar gain exceeds the plant's (the gains coincide with daylight): the model "
                "predicts part of the office-hours heat",
                {f"ARX solar gain / true, {k}": v for k, v in ratio.items()},
                high["lo"] > low["hi"])
        # 7. Large gains saturate the input (0 W) rather than bias the predictor.
        big = max(mc.sweep_scales)
        if big > 1:
            sat = {m: sweep[f"{big:g}"][m]["flat_saturated_share"] for m in methods}
            one = {m: sweep["1"][m]["flat_saturated_share"]
                   for m in methods} if "1" in sweep else {}
            add("saturation_at_large_gains",
                f"at x{big:g} the input saturates on a large share of the flat samples (vs x1)",
                {**{f"{m.upper()} x{big:g}": c for m, c in sat.items()},
                 **{f"{m.upper()} x1": c for m, c in one.items()}},
                all(sat[m]["mean"] > 2 * one.get(m, {"mean": 0.0})["mean"] for m in methods))
    # Context for the size of the offset: the gains' level in the identification data and the direct
    # one-step effect of the office-hours excess on the zone (E_13 of eq. buildEq).
    from deepc_ros.sim.building import E, disturbance_profile
    w = cfg.plant.weather
    gains = disturbance_profile(cfg.controller.ident_steps, w, cfg.seed)[:, 2]
    excess = w.gains_on - float(gains.mean())
    context = {"gains_identification_mean": float(gains.mean()), "office_excess": excess,
               "one_step_direct_effect_K": float(E[0, 2] * excess), "E13": float(E[0, 2])}
    return {"sweep": sweep, "experiments": experiments, "checks": checks, "context": context}


def robust_analysis(res: Results, cfg: StudyConfig, mc: MonteCarloConfig) -> dict[str, Any]:
    """Imperfect forecasts: every method, and the robust BL sample.

    Every method over all seeds (vs its perfect-forecast run), and the robust BL sample (vs nominal
    BL and the others on the same forecasts).
    """
    keys = ("rmse", "smoothness", "solve_ms_median", "offset_office", "fallbacks")
    full = {m: {k: res.ci("forecast", "imperfect", m, k) for k in keys} for m in cfg.methods
            if res.has("forecast", "imperfect", m)}
    degradation = {m: {k: res.paired(("forecast", "imperfect", m), ("main", "with_gains", m), k)
                       for k in ("rmse", "smoothness")} for m in full
                   if res.has("main", "with_gains", m)}
    for m in full:
        full[m]["G_noncausal_share"] = res.ci("forecast", "imperfect", m, "G_noncausal_share")
        full[m]["pred1_forecast_sensitivity"] = res.ci("forecast", "imperfect", m,
                                                       "pred1_forecast_sensitivity")
        du = _input_changes(res, ("forecast", "imperfect", m), ("main", "with_gains", m))
        full[m]["du_mean_W"] = interval(du[0], mc.confidence)
        full[m]["du_max_W"] = interval(du[1], mc.confidence)
    labels = list(cfg.methods) + ["rbl"]
    table = {lab: {k: res.ci("forecast_robust", "imperfect", lab, k) for k in keys}
             for lab in labels
             if res.has("forecast_robust", "imperfect", lab)}
    vs = {}
    for ref in ("arx", "bl"):
        if res.has("forecast_robust", "imperfect", ref):
            vs[ref] = {lab: {k: res.paired(("forecast_robust", "imperfect", lab),
                                           ("forecast_robust", "imperfect", ref), k)
                             for k in ("rmse", "smoothness")} for lab in table if lab != ref}
    extra: dict[str, Any] = {}
    if res.has("forecast_robust", "imperfect", "rbl"):
        extra = {k: res.ci("forecast_robust", "imperfect", "rbl", k)
                 for k in ("robust_tightened_share", "robust_K_abs_max", "robust_margin_max_W",
                           "solve_ms_median")}
        # Applied inputs of robust and nominal BL, step by step on the same forecasts.
        du_mean, du_max = _input_changes(res, ("forecast_robust", "imperfect", "rbl"),
                                         ("forecast_robust", "imperfect", "bl"))
        extra["du_max_W"] = interval(du_max, mc.confidence)
        extra["du_mean_W"] = interval(du_mean, mc.confidence)
    return {"full": full, "degradation": degradation, "table": table, "paired": vs, "robust": extra,
            "forecast_error": {"ambient_K": mc.forecast_ambient, "solar_W_m2": mc.forecast_solar},
            "seeds": mc.robust_seeds, "days": mc.robust_days, "full_seeds": mc.seeds,
            "full_days": cfg.days}


def _input_changes(res: Results, a: tuple[str, str, str],
                   b: tuple[str, str, str]) -> tuple[list[float], list[float]]:
    """Per seed: mean and largest |u_a - u_b| [W] over the closed loops of two runs of a seed."""
    ua = {r["seed"]: np.asarray(r["trajectory"]["u"]) for r in res.runs
          if (r["experiment"], r["variant"], r["label"]) == a and "trajectory" in r}
    ub = {r["seed"]: np.asarray(r["trajectory"]["u"]) for r in res.runs
          if (r["experiment"], r["variant"], r["label"]) == b and "trajectory" in r}
    mean, big = [], []
    for s in sorted(set(ua) & set(ub)):
        if ua[s].shape == ub[s].shape:
            d = np.abs(ua[s] - ub[s])
            mean.append(float(d.mean()))
            big.append(float(d.max()))
    return mean, big


def summary_tables(res: Results, cfg: StudyConfig) -> dict[str, Any]:
    from deepc_ros.metrics import FIELD_KPI_KEYS

    keys = ("rmse", "smoothness", "solve_ms_median", "solve_ms_p95", "setup_ms", "fallbacks",
            "offset_office", "offset_off_hours", "flat_saturated_share",
            "carry_over_48") + FIELD_KPI_KEYS
    out: dict[str, Any] = {}
    for exp in ("main", "offset_free"):
        out[exp] = {}
        for sc in cfg.scenarios:
            out[exp][sc] = {m: {k: res.ci(exp, sc, m, k) for k in keys} for m in cfg.methods}
            if "arx" in cfg.methods:
                out[exp][sc]["paired_vs_arx"] = {
                    m: {k: res.paired((exp, sc, m), (exp, sc, "arx"), k)
                        for k in ("rmse", "smoothness")}
                    for m in cfg.methods if m != "arx"}
        if exp == "offset_free":
            out[exp]["paired_vs_nominal"] = {
                sc: {m: {k: res.paired(("offset_free", sc, m), ("main", sc, m), k)
                         for k in ("rmse", "smoothness", "offset_office", "offset_off_hours")}
                     for m in cfg.methods} for sc in cfg.scenarios}
    lifted = {m: res.ci("lifted", "with_gains", m, "solve_ms_median") for m in cfg.methods
              if res.has("lifted", "with_gains", m)}
    out["lifted"] = lifted
    filt = {}
    for m in cfg.methods:
        row = {}
        for var in sorted({r["variant"] for r in res.runs if r["experiment"] == "filter"}):
            if res.has("filter", var, m):
                row[var] = {k: res.ci("filter", var, m, k)
                            for k in ("rmse", "smoothness", "offset_office")}
        filt[m] = row
    out["filter"] = filt
    return out


def run_montecarlo(cfg: StudyConfig, mc: MonteCarloConfig, out: Path | None = None,
                   progress: bool = True, executor: Any = None) -> dict[str, Any]:
    """Run the whole study and write kpi.json, report.md and the figures to ``out``.

    Parameters
    ----------
    cfg : StudyConfig
        Scenarios, methods, plant, controller, first seed, days and settling time.
    mc : MonteCarloConfig
        Seeds, workers and settings of the experiments.
    out : Path or None
        The folder written (created if missing); None writes nothing.
    progress : bool
        Print the progress of the runs to stderr.
    executor : runner.Executor or None
        Where the runs execute (:mod:`deepc_ros.studies.runner`); None: ``mc.workers`` local
        processes (this process for one).

    Returns
    -------
    dict of str to Any
        What kpi.json holds: ``config``, ``montecarlo``, ``seeds``, ``summary``, ``findings``
        (:func:`verdicts`), ``offset``, ``robust``, ``runs`` (without trajectories), ``n_runs``,
        ``wall_s``, ``cpu_s``, ``workers`` and ``wall_s_total``.
    """
    t0 = time.perf_counter()
    from deepc_ros.studies import runner

    specs = plan(cfg, mc)
    if executor is None:
        executor = runner.executor_from_options(mc.workers)
    runs = runner.run(specs, execute, executor, progress=progress,
                      line=runner.count_lines("montecarlo"), label="montecarlo")
    mc = replace(mc, workers=executor.workers or mc.workers)
    wall = time.perf_counter() - t0
    res = Results(runs, mc.confidence)
    result: dict[str, Any] = {
        "config": to_dict(cfg), "montecarlo": to_dict(mc),
        "seeds": [cfg.seed + i for i in range(mc.seeds)],
        "summary": summary_tables(res, cfg),
        "findings": verdicts(res, cfg, mc),
        "offset": offset_analysis(res, cfg, mc),
        "robust": robust_analysis(res, cfg, mc),
        "runs": [{k: v for k, v in r.items() if k != "trajectory"} for r in runs],
        "n_runs": len(runs), "wall_s": wall,
        "cpu_s": float(sum(r["kpi"]["run_wall_s"] for r in runs)),
        "workers": mc.workers,
    }
    if out is not None:
        from deepc_ros.studies.montecarlo_report import figures, report
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        figs = figures(res, result, cfg, mc, out)
        result["wall_s_total"] = time.perf_counter() - t0
        (out / "kpi.json").write_text(kpi_json(result))
        (out / "report.md").write_text(report(result, figs))
    else:
        result["wall_s_total"] = time.perf_counter() - t0
    return result


def kpi_json(result: dict[str, Any]) -> str:
    """The text of kpi.json: the study's result, JSON-safe (NaN as null), 7 significant digits.

    Parameters
    ----------
    result : dict
        What :func:`run_montecarlo` returns.

    Returns
    -------
    str
        The file's text, as :func:`run_montecarlo` writes it.
    """
    return dumps(result, indent=1, digits=7)


def comparable(kpi: dict[str, Any]) -> dict[str, Any]:
    """kpi.json without what depends on where and how fast the runs executed.

    Drops :data:`deepc_ros.studies.runner.EXECUTION_KEYS` at any depth (wall and CPU times,
    per-run and per-solve times, workers), the table of the lifted forms' solve times
    (``summary.lifted``) and the compute-cost findings (:data:`COMPUTE_FINDING`: decided by
    solve times). What is left is the same on every executor.

    Parameters
    ----------
    kpi : dict
        A Monte-Carlo study's kpi.json, loaded.

    Returns
    -------
    dict
        Its executor-independent part.
    """
    from deepc_ros.studies.runner import without_execution

    out = without_execution(kpi)
    out["findings"] = [f for f in out.get("findings", []) if f.get("finding") != COMPUTE_FINDING]
    out.get("summary", {}).pop("lifted", None)
    return out


# -- command line
# ------------------------------------------------------------------------------------

def add_arguments(parser: Any) -> None:
    """The Monte-Carlo options of ``deepc-ros study`` (cli.py).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``study`` subcommand's parser; ``--seeds``, ``--offset-seeds``, ``--robust-seeds``,
        ``--robust-days``, ``--lifted-seeds``, ``--lifted-steps``, ``--forecast-error`` and
        ``--workers`` are added.
    """
    parser.add_argument("--seeds", type=int, nargs="?", const=MonteCarloConfig.seeds, default=None,
                        metavar="N",
                        help="Monte-Carlo study over N seeds (default N=20): intervals, "
                             "verdicts, the offset experiments, robust BL on imperfect forecasts, "
                             "compute cost")
    parser.add_argument("--offset-seeds", type=int, default=None, metavar="N",
                        help="seeds of the offset experiments (default min(10, N))")
    parser.add_argument("--robust-seeds", type=int, default=None, metavar="N",
                        help="seeds of the imperfect-forecast scenario (default min(6, N))")
    parser.add_argument("--robust-days", type=float, default=None, metavar="D",
                        help="closed-loop days of the imperfect-forecast scenario (default "
                             f"{MonteCarloConfig.robust_days:g})")
    parser.add_argument("--lifted-seeds", type=int, default=None, metavar="N",
                        help="seeds of the lifted-form timing sample (default min(3, N))")
    parser.add_argument("--lifted-steps", type=int, default=None, metavar="K",
                        help="control steps of each lifted run (default "
                             f"{MonteCarloConfig.lifted_steps})")
    parser.add_argument("--forecast-error", default=None, metavar="AMB,SOL",
                        help="forecast error bounds at the last lead: ambient K, solar "
                             "W/m2 (default "
                             f"{MonteCarloConfig.forecast_ambient:g},"
                             f"{MonteCarloConfig.forecast_solar:g})")
    parser.add_argument("--workers", type=int, default=None, metavar="P",
                        help="worker processes (default: min(2, CPU count))")


def config_from_args(args: Any) -> MonteCarloConfig:
    n = int(args.seeds)
    if n < 2:
        raise ConfigError(f"--seeds {n}: expected an integer >= 2 (a confidence interval "
                          "needs two seeds)")
    d = MonteCarloConfig()
    kw: dict[str, Any] = {"seeds": n,
                          "offset_seeds": min(d.offset_seeds, n) if args.offset_seeds is None
                          else args.offset_seeds,
                          "robust_seeds": min(d.robust_seeds, n) if args.robust_seeds is None
                          else args.robust_seeds,
                          "lifted_seeds": min(d.lifted_seeds, n) if args.lifted_seeds is None
                          else args.lifted_seeds,
                          "workers": _workers(args)}
    if args.robust_days is not None:
        kw["robust_days"] = args.robust_days
    if args.lifted_steps is not None:
        kw["lifted_steps"] = args.lifted_steps
    if args.forecast_error is not None:
        try:
            a, s = (float(v) for v in str(args.forecast_error).split(","))
        except ValueError:
            raise ConfigError(f"--forecast-error {args.forecast_error!r}: expected "
                              "AMB,SOL, e.g. 2,100") from None
        kw["forecast_ambient"], kw["forecast_solar"] = a, s
    return MonteCarloConfig(**kw)


def _workers(args: Any) -> int:
    """Workers of the study: ``--dask-local N``, else ``--workers P`` (default min(2, CPUs))."""
    if getattr(args, "dask_local", None) is not None:
        return int(args.dask_local)
    return min(2, os.cpu_count() or 1) if args.workers is None else int(args.workers)


def cli_run(args: Any, cfg: StudyConfig) -> int:
    """``deepc-ros study --seeds N``: run, write, print the verdicts and the runtime.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (those of :func:`add_arguments`, ``out`` and ``quiet``).
    cfg : StudyConfig
        The study's settings.

    Returns
    -------
    int
        The exit code: 0, or 1 if a run applied an input outside the bounds.

    Raises
    ------
    ConfigError
        If an option is invalid (e.g. ``--seeds 1``, a malformed ``--forecast-error``).
    """
    from deepc_ros.studies import runner

    mc = config_from_args(args)
    executor = runner.executor_from_options(mc.workers, getattr(args, "scheduler", None),
                                            getattr(args, "dask_local", None))
    out = Path(args.out)
    result = run_montecarlo(cfg, mc, out, progress=not args.quiet, executor=executor)
    print(f"\nThe paper's findings over {mc.seeds} seeds ({100 * mc.confidence:g} % intervals, "
          "paired by seed):")
    for f in result["findings"]:
        print(f"  [{f['verdict']}] {f['finding']} ({f['scenario']}): {f['deciding']}")
    bad = [(r["experiment"], r["variant"], r["label"], r["seed"]) for r in result["runs"]
           if r["kpi"]["u_min"] < cfg.controller.u_min - 1e-9
           or r["kpi"]["u_max"] > cfg.controller.u_max + 1e-9]
    if bad:
        print(f"error: inputs outside [{cfg.controller.u_min}, {cfg.controller.u_max}] W: "
              f"{bad[:5]}", file=sys.stderr)
        return 1
    print(f"\nwrote {out / 'kpi.json'}, {out / 'report.md'} and figures: "
          f"{result['n_runs']} runs in {result['wall_s_total']:.0f} s on {executor}")
    return 0
