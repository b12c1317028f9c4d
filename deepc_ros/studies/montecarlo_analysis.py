# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The Monte-Carlo study's further questions: the offset, the robust bi-level form, the tables.

What the offset experiments (gains, bias, normalisation, y_ini, constant column, filter gain)
and the imperfect-forecast runs show, and the summary tables of the report.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from deepc_ros.studies.montecarlo_plan import MonteCarloConfig
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.statistics import Results, interval

__all__ = ["offset_analysis", "robust_analysis", "summary_tables"]


# -- the offset analysis -------------------------------------------------------------------------

def offset_analysis(res: Results, cfg: StudyConfig, mc: MonteCarloConfig) -> dict[str, Any]:
    """Tables of the offset experiments and the checks of the explanation (numbers in report.md).

    Parameters
    ----------
    res : Results
        The study's runs by experiment, variant and method.
    cfg : StudyConfig
        The study's settings.
    mc : MonteCarloConfig
        The Monte-Carlo settings (seeds, confidence, thresholds).

    Returns
    -------
    dict
        The tables and the checks, as the report and kpi.json show them.
    """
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

    Parameters
    ----------
    res : Results
        The study's runs by experiment, variant and method.
    cfg : StudyConfig
        The study's settings.
    mc : MonteCarloConfig
        The Monte-Carlo settings (seeds, confidence, thresholds).

    Returns
    -------
    dict
        Per method the intervals of the changes, and the robust BL table.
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
    """The main tables: each KPI's interval over seeds per scenario and method.

    Parameters
    ----------
    res : Results
        The study's runs by experiment, variant and method.
    cfg : StudyConfig
        The study's settings (its methods and scenarios).

    Returns
    -------
    dict
        Scenario -> method -> KPI -> interval.
    """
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
