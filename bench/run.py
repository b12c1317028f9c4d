# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The benchmark: ``scripts/bench.sh [--quick] [options]`` (or ``python -m bench``).

Writes ``results.json`` (every figure with its runs) and ``results.md`` (the tables) into
``--out`` (default ``bench/``). See bench/README.md for what each figure means.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Dict, List, Optional

from . import report
from .common import all_finite

SECTIONS = ("steps", "baseline", "t_sweep", "study", "season", "ros", "coupled", "middleware",
            "scaling", "executors")
FULL = {"reps": 3, "days_steps": 7 * 144, "lifted_steps": 144, "baseline_steps": 100,
        "rebuilt_steps": 5, "sweep_steps": 7 * 144, "study_days": None, "ros_ident": 720,
        "ros_days": 9, "scaling_zones": "1,2,4,8,16", "scaling_steps": 2 * 144, "scaling_reps": 3,
        "season_days": 151, "season_seeds": 2, "season_reps": 1,
        "mw_round_trips": 20000, "mw_ident": 221, "mw_steps": 9 * 144,
        "executors_reps": 1, "executors_study": None, "task_probe": 2000, "idle_s": 20.0,
        "coupled_zones": 4, "coupled_ident": 720, "coupled_days": 2}
QUICK = {"reps": 2, "days_steps": 48, "lifted_steps": 2, "baseline_steps": 3, "rebuilt_steps": 1,
         "sweep_steps": 12, "study_days": 0.5, "ros_ident": 221, "ros_days": 1,
         "scaling_zones": "1,2", "scaling_steps": 24, "scaling_reps": 1,
         "season_days": 3, "season_seeds": 1, "season_reps": 1,
         "mw_round_trips": 500, "mw_ident": 221, "mw_steps": 144 + 48,
         "executors_reps": 1, "executors_study": None, "task_probe": 200, "idle_s": 2.0,
         "coupled_zones": 2, "coupled_ident": 300, "coupled_days": 1}
SCALING_IDENT = 221  # the shortest identification for tini 6 / tf 48
T_SWEEP = (300, 720, 1440, 2880)


def parse(argv: Optional[List[str]]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="scripts/bench.sh", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 2 repetitions, short loops (the test's mode; not figures of "
                        "record)")
    p.add_argument("--out", default=str(Path(__file__).resolve().parent),
                   help="folder for results.json and results.md (default bench/)")
    p.add_argument("--sections", default=",".join(SECTIONS),
                   help=f"comma-separated subset of {','.join(SECTIONS)}; with a subset, the other "
                        "sections of an existing results.json in --out are kept")
    p.add_argument("--reps", type=int, help="repetitions of every figure (default 3, quick 2)")
    p.add_argument("--days-steps", type=int,
                   help="condensed closed-loop steps (default 1008 = 7 days)")
    p.add_argument("--lifted-steps", type=int,
                   help="lifted closed-loop steps (default 144: the lifted BL takes ~0.3 s a step)")
    p.add_argument("--baseline-steps", type=int,
                   help="steps of the cvxpy parameter baselines (default 100)")
    p.add_argument("--rebuilt-steps", type=int,
                   help="steps of the rebuilt cvxpy baselines (default 5)")
    p.add_argument("--sweep-steps", type=int,
                   help="closed-loop steps per T of the sweep (default 1008)")
    p.add_argument("--study-days", type=float,
                   help="days of the study (default: the study's own, 7)")
    p.add_argument("--ros-ident", type=int,
                   help="identification steps of the ROS 2 loop (default 720)")
    p.add_argument("--ros-days", type=int,
                   help="closed-loop days of the ROS 2 loop (default 9: 2016 steps)")
    p.add_argument("--coupled-zones", type=int,
                   help="coupled: zones of the coupled building (default 4; quick 2)")
    p.add_argument("--coupled-ident", type=int,
                   help="coupled: identification steps (default 720; quick 300)")
    p.add_argument("--coupled-days", type=int,
                   help="coupled: closed-loop days (default 2; quick 1)")
    p.add_argument("--scaling-zones",
                   help="zone counts N of the scaling section (default 1,2,4,8,16; "
                        "quick 1,2)")
    p.add_argument("--scaling-steps", type=int,
                   help=f"closed-loop steps per zone after {SCALING_IDENT} identification steps "
                        "(default 288 = 2 days; quick 24)")
    p.add_argument("--scaling-reps", type=int,
                   help="runs of each (N, layout) for N <= 4 (default 3, quick 1); N > 4: one run")
    p.add_argument("--season-days", type=int,
                   help="days of the season study (default 151; quick 3)")
    p.add_argument("--season-seeds", type=int,
                   help="seeds of the season study (default 2, the committed "
                        "report's; quick 1)")
    p.add_argument("--season-reps", type=int,
                   help="runs of the season study (default 1: ~5 min each)")
    p.add_argument("--executors-reps", type=int,
                   help="executors: runs of the Monte-Carlo study through every executor "
                        "(default 1: ~30 min each for the study of record)")
    p.add_argument("--executors-study", metavar="OPTIONS",
                   help="executors: the study's `deepc-ros study` options (default the study of "
                        "record, quick a 2-seed half-day study)")
    p.add_argument("--executors-only", metavar="NAMES",
                   help="executors: a comma-separated subset of in-process,local-2,dask-1,dask-2 "
                        "(default all; the runs on paper need in-process)")
    p.add_argument("--task-probe", type=int,
                   help="executors: empty Dask tasks timed for the per-task overhead (default "
                        "2000; quick 200)")
    p.add_argument("--idle-s", type=float,
                   help="executors: seconds an idle LocalCluster of 2 is watched for its CPU, "
                        "with Dask's defaults and with the runner's settings (default 20; "
                        "quick 2)")
    p.add_argument("--mw-round-trips", type=int,
                   help="middleware: timed ping-pong round trips per variant (default 20000; "
                        "quick 500)")
    p.add_argument("--mw-ident", type=int,
                   help="middleware: identification steps of the loop (default 221)")
    p.add_argument("--mw-steps", type=int,
                   help="middleware: closed-loop steps of the loop, > 144 (timed from the first "
                        "method switch, after day 1; default 1296 = 9 days; quick 192)")
    p.add_argument("--baseline-ref", metavar="GITREF",
                   help="middleware: also measure the loop of this commit of the repository "
                        "(a temporary git worktree), in the same run")
    p.add_argument("--profile", metavar="DIR",
                   help="middleware: run one more loop with controller and plant under cProfile; "
                        "DIR/<node>.prof and the top 25 functions in DIR/<node>_*.txt")
    args = p.parse_args(argv)
    base = QUICK if args.quick else FULL
    for key, value in base.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.executors_study is None:
        from .executors import QUICK_STUDY, RECORD
        args.executors_study = QUICK_STUDY if args.quick else RECORD
    args.sections = [s.strip() for s in args.sections.split(",") if s.strip()]
    bad = [s for s in args.sections if s not in SECTIONS]
    if bad:
        p.error(f"unknown section(s) {bad}: expected a subset of {','.join(SECTIONS)}")
    if args.reps < 2:
        p.error("--reps must be >= 2 (every figure carries its spread over runs)")
    try:
        args.scaling_zone_list = [int(x) for x in str(args.scaling_zones).split(",") if x.strip()]
    except ValueError:
        p.error("--scaling-zones: expected comma-separated whole numbers")
    if not args.scaling_zone_list or not all(1 <= n <= 99 for n in args.scaling_zone_list) \
            or args.scaling_reps < 1 or args.scaling_steps < 1:
        p.error("--scaling-zones: N in 1..99; --scaling-reps and --scaling-steps >= 1")
    if args.executors_reps < 1 or args.task_probe < 1 or not args.idle_s > 0:
        p.error("--executors-reps and --task-probe: expected >= 1; --idle-s > 0")
    if args.mw_steps <= 144 or args.mw_round_trips < 1:
        p.error("--mw-steps must be > 144 (the loop is timed from the schedule's first method "
                "switch, after one closed-loop day); --mw-round-trips >= 1")
    return args


def _machine() -> str:
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} CPUs ({cpu}), {platform.system()} {platform.release()}"


def memory_summary(res: Dict[str, Any]) -> Dict[str, Any]:
    mem: Dict[str, Any] = {}
    if "study" in res:
        mem["deepc-ros study (whole process)"] = res["study"]["peak_rss_mb"]
    if "ros" in res:
        for node, fig in res["ros"]["peak_rss_mb"].items():
            mem[f"{node} node"] = fig
    return mem


def main(argv: Optional[List[str]] = None) -> int:
    args = parse(argv)
    import numpy
    import osqp

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.json"
    res: Dict[str, Any] = {}
    if set(args.sections) != set(SECTIONS) and path.is_file():
        res = json.loads(path.read_text())
    # Where each section comes from: a subset run keeps the other sections of results.json,
    # and their provenance (command, start, load) with them.
    old_meta = res.get("meta") or {}
    provenance = dict(old_meta.get("sections") or {})
    for sec in SECTIONS:
        if sec in res and sec not in provenance and old_meta:
            provenance[sec] = {k: old_meta.get(k) for k in
                               ("command", "started", "quick", "loadavg_start", "loadavg_end")}
    started = time.perf_counter()
    argv_text = " ".join(sys.argv[1:] if argv is None else argv)
    res["meta"] = {"command": f"scripts/bench.sh {argv_text}".strip(), "quick": bool(args.quick),
                   "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   "machine": _machine(), "python": platform.python_version(),
                   "numpy": numpy.__version__, "osqp": osqp.__version__,
                   "loadavg_start": " ".join(f"{x:.2f}" for x in os.getloadavg()),
                   "settings": {k: getattr(args, k) for k in FULL}, "sections": provenance}

    def log(msg: str) -> None:
        print(f"[bench {time.perf_counter() - started:6.1f} s] {msg}", file=sys.stderr, flush=True)

    def save() -> None:
        res["memory"] = memory_summary(res)
        res["targets"] = report.targets(res)
        res["meta"]["loadavg_end"] = " ".join(f"{x:.2f}" for x in os.getloadavg())
        res["meta"]["wall_s"] = time.perf_counter() - started
        path.write_text(json.dumps(res, indent=1))
        (out / "results.md").write_text(report.markdown(res))

    for sec in args.sections:
        t0 = time.perf_counter()
        load0 = " ".join(f"{x:.2f}" for x in os.getloadavg())
        started0 = datetime.now(timezone.utc).isoformat(timespec="seconds")
        log(f"section {sec}")
        if sec == "steps":
            from .loops import steps_section
            res[sec] = steps_section(args.reps, args.days_steps, args.lifted_steps, log=log)
        elif sec == "baseline":
            from .baseline import baseline_section
            res[sec] = baseline_section(args.reps, args.baseline_steps, args.rebuilt_steps, log=log)
        elif sec == "t_sweep":
            from .loops import t_sweep_section
            res[sec] = t_sweep_section(args.reps, T_SWEEP, args.sweep_steps, log=log)
        elif sec == "study":
            from .procs import study_section
            res[sec] = study_section(args.reps, args.study_days, log=log)
        elif sec == "season":
            from .season import season_section
            res[sec] = season_section(args.season_reps, args.season_days, args.season_seeds,
                                      log=log)
        elif sec == "ros":
            from .procs import ros_section
            res[sec] = ros_section(args.reps, args.ros_ident, args.ros_days, log=log)
        elif sec == "coupled":
            from .coupled import coupled_section
            res[sec] = coupled_section(args.reps, args.coupled_zones, args.coupled_ident,
                                       args.coupled_days, log=log)
        elif sec == "middleware":
            from .middleware import middleware_section
            res[sec] = middleware_section(args.reps, args.mw_round_trips, args.mw_ident,
                                          args.mw_steps, baseline_ref=args.baseline_ref,
                                          profile_dir=args.profile, log=log)
        elif sec == "scaling":
            from .scaling import LAYOUTS, scaling_section
            res[sec] = scaling_section(args.scaling_zone_list, LAYOUTS, [],
                                       SCALING_IDENT, args.scaling_steps, args.scaling_reps,
                                       log=log)
        elif sec == "executors":
            from .executors import executors_section
            from .executors import EXECUTORS
            names = (EXECUTORS if not args.executors_only
                     else [n.strip() for n in args.executors_only.split(",") if n.strip()])
            res[sec] = executors_section(args.executors_reps, args.executors_study,
                                         args.task_probe, log=log, names=names,
                                         idle_s=args.idle_s)
        provenance[sec] = {"command": res["meta"]["command"], "started": started0,
                           "quick": bool(args.quick), "loadavg_start": load0,
                           "loadavg_end": " ".join(f"{x:.2f}" for x in os.getloadavg())}
        res[sec].setdefault("reps", args.reps)
        res[sec]["section_wall_s"] = time.perf_counter() - t0
        res[sec]["quick"] = bool(args.quick)
        save()
    save()
    print(report.markdown(res))
    log(f"wrote {path} and {out / 'results.md'}")
    if not all_finite({k: v for k, v in res.items() if k != "meta"}):
        log("warning: some figures are not finite")
    return 0


if __name__ == "__main__":
    sys.exit(main())
