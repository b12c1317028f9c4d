# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The Monte-Carlo study's verdicts: is each of the paper's findings reproduced, refuted or open.

Each finding is decided by a confidence interval over seeds (paired differences, Student t), and
the compute-cost finding by the measured solve times.
"""
from __future__ import annotations

import math

import numpy as np

from deepc_ros.control import methods as method_table
from deepc_ros.studies.montecarlo_plan import REGIMES, MonteCarloConfig
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.statistics import Results, fmt_ci, fmt_ratio, labels, log_ratio

__all__ = ["COMPUTE_FINDING", "verdicts", "compute_verdicts"]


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
    list of dict
        One finding per reading: name, verdict, the deciding interval and the rule.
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
