"""Per-method KPIs of a recorded closed loop: ``python -m deepc_ros.nodes.bag_summary BAG``.

Reads the bag (``status`` for the method, phase, reference and input of each step,
``zone_temperature_true`` for the true temperature) and prints,
per method, the closed-loop steps it ran, the tracking RMSE of the true temperature against the
reference and the input smoothness (deepc_ros.kpi), both over its steps after the first
``--settle-hours`` (3 h) of every stretch it was in force, and its solve times and fallbacks.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from deepc_ros.bag import BagReader
from deepc_ros.config import DT_S
from deepc_ros.kpi import rmse, settle_steps, smoothness

STATUS, TRUE = "status", "zone_temperature_true"


@dataclass
class LoopRecord:
    """The per-step series of one run, indexed by step k."""

    k: np.ndarray
    y_true: np.ndarray
    u: np.ndarray
    reference: np.ndarray
    method: List[str]
    phase: List[str]
    solve_ms: np.ndarray
    fallback: np.ndarray
    status: List[dict] = field(default_factory=list)


def _topic(reader: BagReader, name: str, path: str) -> str:
    """The recorded topic whose last name component is ``name`` (any namespace)."""
    for topic in reader.topics:
        if topic.rsplit("/", 1)[-1] == name:
            return topic
    raise KeyError(f"bag {path} has no {name} topic")


def read_loop(path: str) -> LoopRecord:
    """Align status, true temperature and input by step (status k; temperature stamp)."""
    with BagReader(path) as reader:
        status_t, true_t = (_topic(reader, n, path) for n in (STATUS, TRUE))
        statuses: List[dict] = []
        y_true: Dict[int, float] = {}
        for message, msg in reader.iter_decoded([status_t, true_t]):
            if message.topic == status_t:
                statuses.append(json.loads(msg.data))
            else:
                ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                y_true[int(round(ns / (DT_S * 1e9)))] = float(msg.temperature)
    statuses.sort(key=lambda s: s["k"])
    k = np.array([s["k"] for s in statuses], dtype=int)
    return LoopRecord(
        k=k, y_true=np.array([y_true.get(int(i), np.nan) for i in k]),
        u=np.array([s["u"] for s in statuses], float),
        reference=np.array([s["reference"] for s in statuses], float),
        method=[s["method"] for s in statuses], phase=[s["phase"] for s in statuses],
        solve_ms=np.array([s["solve_ms"] for s in statuses], float),
        fallback=np.array([bool(s["fallback"]) for s in statuses]), status=statuses)


def per_method(rec: LoopRecord, settle_hours: float = 3.0) -> Dict[str, dict]:
    """KPIs per method over its closed-loop steps, each stretch without its first hours."""
    settle = settle_steps(settle_hours)
    evaluated: Dict[str, List[int]] = {}
    steps: Dict[str, int] = {}
    run_start: Optional[int] = None
    for i, (m, p) in enumerate(zip(rec.method, rec.phase)):
        if p != "control":
            run_start = None
            continue
        if run_start is None or rec.method[i - 1] != m:
            run_start = i  # a new stretch of this method begins (start of control or a swap)
        steps[m] = steps.get(m, 0) + 1
        if i - run_start >= settle:
            evaluated.setdefault(m, []).append(i)
    out = {}
    for m in steps:
        idx = np.array(evaluated.get(m, []), dtype=int)
        ctrl = np.array([i for i, (mm, p) in enumerate(zip(rec.method, rec.phase))
                         if mm == m and p == "control"])
        out[m] = {
            "steps": steps[m], "evaluated": int(idx.size),
            "rmse": rmse(rec.y_true[idx], rec.reference[idx]) if idx.size else float("nan"),
            "smoothness": smoothness(rec.u[idx]) if idx.size > 1 else float("nan"),
            "solve_ms_median": float(np.median(rec.solve_ms[ctrl])),
            "fallbacks": int(np.sum(rec.fallback[ctrl])),
        }
    return out


def format_table(kpis: Dict[str, dict], settle_hours: float) -> str:
    lines = [f"{'method':<7} {'steps':>6} {'evaluated':>9} {'RMSE [K]':>9} {'smoothness':>10} "
             f"{'solve ms':>9} {'fallbacks':>9}"]
    for m, r in kpis.items():
        lines.append(f"{m:<7} {r['steps']:>6d} {r['evaluated']:>9d} {r['rmse']:>9.4f} "
                     f"{r['smoothness']:>10.4f} {r['solve_ms_median']:>9.3f} {r['fallbacks']:>9d}")
    lines.append(f"(RMSE of the true zone temperature vs the reference and lag-1 input "
                 f"autocorrelation, after the first {settle_hours:g} h of each stretch)")
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="bag_summary", description=__doc__.splitlines()[0])
    parser.add_argument("bag", help="rosbag2 bag folder (or .mcap file)")
    parser.add_argument("--settle-hours", type=float, default=3.0)
    args = parser.parse_args(argv)
    rec = read_loop(args.bag)
    ident = sum(p == "identification" for p in rec.phase)
    print(f"{rec.k.size} steps recorded: {ident} identification, "
          f"{sum(p == 'control' for p in rec.phase)} closed loop")
    kpis = per_method(rec, args.settle_hours)
    if not kpis:
        print("no closed-loop steps in the bag")
        return 1
    print(format_table(kpis, args.settle_hours))
    return 0


if __name__ == "__main__":
    sys.exit(main())
