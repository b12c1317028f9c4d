# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``deepc-ros evaluate BAG --method M``: what method M would have commanded in a recorded run.

Counterfactual evaluation without the plant: a controller of method M, built from the run's own
identification phase (or ``--ident-bag``), is given at every recorded closed-loop step k the
recorded past (u_{k-Tini..k-1} as commanded, w from the forecasts, y measured; eq. extH's
u_ini, w_ini, y_ini) and the recorded forecast w_f, and solves its QP (eq. refmpc / deepc).
Its command u_k^M is set against the recorded u_k; its plan's predicted zone temperature
against the reference ("predicted tracking"), beside the recorded plan's. The recorded past is
used at every step, not M's own earlier commands: the plant never saw those. Only M's last plan
carries over (to warm-start the solver, as online), so with M equal to the recorded method the
recorded inputs are reproduced (the same controller on the same data).

The controller's parameters are not in the bag: give the run's ``--params-file`` (ROS 2 format,
e.g. config/controller.yaml) and ``-p NAME:=VALUE`` overrides as for the node; the defaults are
the core's. ``ident_steps`` follows the bag. A reference or horizon that disagrees with the bag
is reported as an error.
"""
from __future__ import annotations

import argparse
import csv
import sys
import warnings
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from deepc_ros.bags.bagfile import BagError, BagTruncatedWarning
from deepc_ros.bags.kpi import weather_text
from deepc_ros.bags.recorded import (RecordedRun, add_loop_node_arguments, check_output_outside,
                                     finite_list, identification_from_bag, identification_from_run,
                                     read_run, skipped_text, write_json)
from deepc_ros.config import ConfigError, to_dict
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.identification import IdentificationData
from deepc_ros.control.reference import setpoint
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.ros import params
from deepc_ros.ros.node_params import ControllerNodeParams, from_flat
from deepc_ros.ros.wire import PHASE_CONTROL, STATUS, ZONE_TEMPERATURE
from deepc_ros.studies import presentation

__all__ = [
    "load_controller_config", "evaluate_run", "format_summary", "format_steps", "main",
]

#: The node whose parameters a params file gives here (``--namespace NS``: ``NS/controller``).
DEFAULT_NODE = "/controller"
# ROS's own parameters that a node's params file may set besides the node's
# (config/controller.yaml).
_ROS_BUILTINS = frozenset(ControllerNodeParams.ros_builtins)


def load_controller_config(params_file: Optional[str] = None, overrides: Sequence[str] = (),
                           node: str = DEFAULT_NODE) -> ControllerConfig:
    """The controller's config from a params file and ``NAME:=VALUE`` overrides.

    Built as the node builds it.

    Parameters
    ----------
    params_file : str, optional
        A ROS 2 params file (``/**: ros__parameters: ...``, nested or dotted names; the sections
        that select ``node`` by rcl's rules, later ones winning) or a plain mapping of
        parameters. The node's own parameters (``schedule``, ``qos_depth``...) are checked like
        the node checks them; ROS's ``use_sim_time`` is skipped.
    overrides : sequence of str
        ``NAME:=VALUE`` (values in YAML), applied after the file.
    node : str
        The fully qualified node name whose sections apply (default ``/controller``).

    Returns
    -------
    ControllerConfig
        The validated config (defaults: the core's).

    Raises
    ------
    ConfigError
        A missing or malformed file, a file with sections for other nodes only, an unknown key
        or a bad value, naming it.
    """
    flat: Dict[str, Any] = {}
    source = "<defaults>"
    if params_file:
        source = params_file
        data = params.load_yaml(params_file, "params file")
        sections = params.params_file_sections(params_file)
        if sections:
            flat = params.params_for_node(params_file, node)
            if not any(params.node_key_matches(key, node) for key, _ in sections):
                raise ConfigError(f"params file {params_file!r}: no section for node {node} (it "
                                  f"has {', '.join(key for key, _ in sections)}); pass the "
                                  "run's --namespace")
        else:  # a plain mapping of parameters
            flat = params.flatten(data)
        flat = {k: v for k, v in flat.items() if k not in _ROS_BUILTINS}
    for item in overrides:
        name, value = params.parse_assignment(item)
        flat[name] = value
        source = f"{source} + -p"
    return from_flat(ControllerNodeParams, flat, source).controller


def _rms(x: np.ndarray) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def evaluate_run(run: RecordedRun, method: str, cfg: ControllerConfig,
                 ident: IdentificationData) -> Dict[str, Any]:
    """Run method M over the recorded closed-loop steps of ``run`` (see the module docstring).

    Parameters
    ----------
    run : RecordedRun
        The recorded run, read with its forecasts.
    method : str
        The method M evaluated (a registered method).
    cfg : ControllerConfig
        The run's controller parameters (:func:`load_controller_config`); its method and
        ``ident_steps`` are replaced by ``method`` and the identification data's length.
    ident : IdentificationData
        The identification data M is built from (the run's own or another bag's).

    Returns
    -------
    dict of str to Any
        JSON-ready: ``summary`` (input RMSE and largest difference against the recorded inputs,
        overall and per recorded method, predicted and recorded tracking RMSE, solve times,
        fallbacks, skipped steps, ``skipped_messages`` (topic -> reason -> count), the
        config) and ``steps``, one row per evaluated step.

    Raises
    ------
    BagError
        If the identification data cannot build M, or the recorded forecasts or reference
        disagree with ``cfg`` (the message says which parameters to pass).
    """
    try:
        cfg = replace(cfg, method=method, ident_steps=ident.T)
        ctrl = ClosedLoopController(cfg, ident=ident)
    except ConfigError as exc:
        raise BagError(f"{run.path}: identification data ({ident.T} samples) cannot build "
                       f"{method}: {exc}") from None
    tini, tf = cfg.tini, cfg.tf
    idx = {int(k): i for i, k in enumerate(run.k)}
    u_rec = run.u
    phase, rec_method = run.phase, run.method
    control = [int(k) for k, p in zip(run.k, phase) if p == PHASE_CONTROL]
    shapes = {run.forecast[k].shape for k in control if k in run.forecast}
    if shapes and shapes != {(tf, 2)}:
        raise BagError(f"{run.path}: recorded forecasts are {sorted(shapes)} (steps x columns), "
                       f"the controller's tf={tf} needs ({tf}, 2): pass the run's parameters "
                       "(--params-file / -p tf:=...)")
    ref_rec = run.reference
    for k in control:
        want = float(setpoint(k, cfg.reference))
        if ref_rec[idx[k]] != want:
            raise BagError(f"{run.path}: recorded reference at step {k} is "
                           f"{ref_rec[idx[k]]:g} degC, the configured set-point schedule gives "
                           f"{want:g}: pass the run's parameters (--params-file / -p "
                           "reference.*:=...)")

    rows: List[Dict[str, Any]] = []
    skipped: List[int] = []
    for k in control:
        past = range(k - tini, k)
        if (k not in run.y_measured or k not in run.forecast
                or any(j not in idx or j not in run.forecast or j not in run.y_measured
                       for j in past)):
            skipped.append(k)  # a gap in the recording: no complete past for this step
            continue
        ctrl.preload_history(u_rec[[idx[j] for j in past]],
                             np.array([run.forecast[j][0] for j in past]),
                             np.array([run.y_measured[j] for j in past]))
        u = ctrl.step(k, run.y_measured[k], run.forecast[k])
        s = ctrl.last
        r_h = setpoint(np.arange(k + 1, k + 1 + tf), cfg.reference)
        y_plan_rec = finite_list(run.status[idx[k]].get("y_plan") or [])
        rows.append({
            "k": k,
            "recorded_method": rec_method[idx[k]],
            "u_recorded": float(u_rec[idx[k]]),
            "u_evaluated": float(u),
            "u_diff": float(u - u_rec[idx[k]]),
            "reference": float(ref_rec[idx[k]]),
            "planned_rmse_evaluated": _rms(np.asarray(s.y_plan, float) - r_h),
            "planned_rmse_recorded": (_rms(y_plan_rec - r_h) if y_plan_rec.size == tf
                                      else float("nan")),
            "y_next_planned": float(s.y_plan[0]) if len(s.y_plan) else float("nan"),
            "y_next_true": run.y_true.get(k + 1, float("nan")),
            "status": s.status,
            "fallback": bool(s.fallback),
            "solve_ms": float(s.solve_ms),
        })

    diff = np.array([r["u_diff"] for r in rows])
    summary: Dict[str, Any] = {
        "bag": str(run.path),
        "method": method,
        "steps": len(rows),
        "skipped_steps": skipped,
        "recorded_methods": dict(Counter(r["recorded_method"] for r in rows)),
        "u_rmse_W": _rms(diff),
        "u_max_abs_diff_W": float(np.max(np.abs(diff))) if diff.size else float("nan"),
        "by_recorded_method": {},
        "planned_tracking_rmse_K": {
            # RMS of per-step RMSEs over tf samples each = RMSE over all planned samples.
            "evaluated": _rms(np.array([r["planned_rmse_evaluated"] for r in rows])),
            "recorded": _rms(np.array([r["planned_rmse_recorded"] for r in rows])),
        },
        "recorded_tracking_rmse_K": _rms(np.array(
            [run.y_true.get(r["k"], np.nan) - r["reference"] for r in rows])),
        "solve_ms_median": (float(np.median([r["solve_ms"] for r in rows])) if rows
                            else float("nan")),
        "fallbacks": sum(r["fallback"] for r in rows),
        "skipped_messages": {t: dict(r) for t, r in run.skipped.items()},
        "identification_samples": ident.T,
        # reported, not used: the evaluation replays the recorded forecasts, never the file
        "weather_source": run.weather_source,
        "config": to_dict(cfg),
    }
    for m in dict.fromkeys(r["recorded_method"] for r in rows):
        d = np.array([r["u_diff"] for r in rows if r["recorded_method"] == m])
        summary["by_recorded_method"][m] = {"steps": int(d.size), "u_rmse_W": _rms(d),
                                            "u_max_abs_diff_W": float(np.max(np.abs(d)))}
    if rows:
        summary["k_first"], summary["k_last"] = rows[0]["k"], rows[-1]["k"]
    return {"summary": summary, "steps": rows}


def format_summary(result: Dict[str, Any]) -> str:
    """The summary of an evaluation as ``deepc-ros evaluate`` prints it.

    Parameters
    ----------
    result : dict of str to Any
        What :func:`evaluate_run` returns.

    Returns
    -------
    str
        A few lines: input differences, predicted tracking, solve times, skipped steps.
    """
    s = result["summary"]
    m = s["method"]
    if not s["steps"]:
        return f"{s['bag']}: no recorded closed-loop step to evaluate"
    recorded = ", ".join(f"{k} {v}" for k, v in s["recorded_methods"].items())
    lines = [f"{s['bag']}: method {m} over {s['steps']} recorded closed-loop steps "
             f"(k {s['k_first']}-{s['k_last']}; recorded: {recorded}); identification from "
             f"{s['identification_samples']} recorded samples",
             f"  input {m} vs recorded: RMSE {s['u_rmse_W']:.6g} W, max |diff| "
             f"{s['u_max_abs_diff_W']:.6g} W"]
    for rm, d in s["by_recorded_method"].items():
        lines.append(f"    where {rm} was in force ({d['steps']} steps): RMSE "
                     f"{d['u_rmse_W']:.6g} W, max |diff| {d['u_max_abs_diff_W']:.6g} W")
    pt = s["planned_tracking_rmse_K"]
    lines.append(f"  predicted tracking (plan vs reference over the {s['config']['tf']}-step "
                 f"horizon): {m} {pt['evaluated']:.4f} K, recorded {pt['recorded']:.4f} K; "
                 f"recorded actual tracking {s['recorded_tracking_rmse_K']:.4f} K")
    lines.append(f"  {m} solves: median {s['solve_ms_median']:.3f} ms, fallbacks "
                 f"{s['fallbacks']}")
    if s["skipped_steps"]:
        lines.append(f"  skipped {len(s['skipped_steps'])} steps without a complete recorded "
                     f"past (first {s['skipped_steps'][:5]})")
    lines.append(f"  skipped messages: {skipped_text(s.get('skipped_messages') or {})}")
    lines.append(f"  {weather_text(s.get('weather_source'))}")
    return "\n".join(lines)


def format_steps(result: Dict[str, Any]) -> str:
    """The evaluated steps as a text table (``deepc-ros evaluate --steps``).

    Parameters
    ----------
    result : dict of str to Any
        What :func:`evaluate_run` returns.

    Returns
    -------
    str
        One line per step: recorded method, recorded and evaluated input, their difference and
        the planned tracking RMSE of both.
    """
    m = result["summary"]["method"]
    lines = [f"{'k':>6} {'recorded':>8} {'u rec [W]':>12} {'u ' + m + ' [W]':>12} "
             f"{'diff [W]':>11} {'plan rmse ' + m:>13} {'plan rmse rec':>13}"]
    for r in result["steps"]:
        lines.append(f"{r['k']:>6d} {r['recorded_method']:>8} {r['u_recorded']:>12.4f} "
                     f"{r['u_evaluated']:>12.4f} {r['u_diff']:>+11.4f} "
                     f"{r['planned_rmse_evaluated']:>13.4f} {r['planned_rmse_recorded']:>13.4f}")
    return "\n".join(lines)


def parse_args(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="deepc-ros evaluate", description=__doc__.splitlines()[0])
    p.add_argument("bag", metavar="BAG", help="bag folder or .mcap file written by the recorder")
    p.add_argument("--method", required=True, type=presentation.method_arg,
                   help="the method to evaluate (`deepc-ros methods` lists them)")
    p.add_argument("--ident-bag", metavar="BAG",
                   help="take the identification phase from this bag (default: BAG's own)")
    p.add_argument("--params-file", metavar="FILE",
                   help="the run's controller parameters (ROS 2 params file, e.g. "
                        "config/controller.yaml); default: the core's defaults")
    p.add_argument("-p", dest="overrides", action="append", default=[], metavar="NAME:=VALUE",
                   help="override one parameter, as for the node (repeatable)")
    p.add_argument("--json", metavar="FILE", help="write the summary and every step as JSON")
    p.add_argument("--csv", metavar="FILE", help="write one row per step as CSV")
    p.add_argument("--steps", action="store_true", help="print every step")
    p.add_argument("--namespace", default=None, help="the run's namespace if the bag holds "
                   "several (its params-file sections are those of NAMESPACE/controller)")
    add_loop_node_arguments(p)
    return p.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``deepc-ros evaluate``: evaluate a method over a recorded bag, print and write the result.

    Parameters
    ----------
    argv : sequence of str or None
        The command-line arguments (without the program name); None: ``sys.argv[1:]``.

    Returns
    -------
    int
        0; 1 if no recorded closed-loop step could be evaluated; 2 on a bag or config error.

    Raises
    ------
    SystemExit
        If the arguments are invalid (argparse's usage error, exit code 2).
    """
    args = parse_args(sys.argv[1:] if argv is None else argv)
    inputs = [args.bag] + ([args.ident_bag] if args.ident_bag else [])
    try:
        for output, what in ((args.json, "the JSON file"), (args.csv, "the CSV file")):
            if output:
                check_output_outside(output, inputs, what)
        node = f"{args.namespace.rstrip('/')}/controller" if args.namespace else DEFAULT_NODE
        cfg = load_controller_config(args.params_file, args.overrides, node)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BagTruncatedWarning)  # printed from notes below
            run = read_run(args.bag, need=(STATUS, ZONE_TEMPERATURE), forecasts=True, plans=True,
                           namespace=args.namespace, config=cfg, plant_name=args.plant_name,
                           controller_name=args.controller_name)
            ident = (identification_from_bag(args.ident_bag, args.namespace, args.plant_name,
                                             args.controller_name) if args.ident_bag
                     else identification_from_run(run))
        for note in run.notes:
            print(f"deepc-ros evaluate: warning: {note}", file=sys.stderr)
        result = evaluate_run(run, args.method, cfg, ident)
    except (BagError, ConfigError) as exc:
        print(f"deepc-ros evaluate: error: {exc}", file=sys.stderr)
        return 2
    if args.steps:
        print(format_steps(result))
    print(format_summary(result))
    if args.json:
        print(f"wrote {write_json(args.json, result)}")
    if args.csv:
        Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
        with open(args.csv, "w", newline="") as f:
            fields = list(result["steps"][0]) if result["steps"] else ["k"]
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            writer.writerows(result["steps"])
        print(f"wrote {args.csv}")
    return 0 if result["steps"] else 1


if __name__ == "__main__":
    sys.exit(main())
