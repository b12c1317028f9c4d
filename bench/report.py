# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""results.json -> targets and the Markdown table (bench/results.md)."""
from __future__ import annotations

from typing import Any, Dict, List

from deepc_ros.control import methods
from deepc_ros.studies import presentation
from deepc_ros.studies.markdown import heading, join, md_table, paragraph

METHODS = methods.names()  # the methods the benchmarks measure (bench/loops.py runs them all)
LABEL = {m: presentation.label(m) for m in METHODS}


def _present(section: Any, key: str = "condensed") -> List[str]:
    """The methods of METHODS that a section measured.

    A results.json of an older run may have only the paper's four.
    """
    have = (section or {}).get(key) or {}
    return [m for m in METHODS if m in have]


def _get(d: Dict[str, Any], *path: str) -> Any:
    """``d[path[0]][path[1]]...``, or None where a key is missing."""
    for p in path:
        if d is None or p not in d:
            return None
        d = d[p]
    return d


def targets(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The performance targets, T = 720 on this machine, with the measured medians and spreads."""
    out: List[Dict[str, Any]] = []

    def add(figure: str, target: str, fig: Any, ok, unit: str = "") -> None:
        if fig is None:
            return
        out.append({"figure": figure, "target": target, "value": fig["median"], "min": fig["min"],
                    "max": fig["max"], "unit": unit, "met": bool(ok(fig["median"]))})

    cond = _get(res, "steps", "condensed") or {}
    for m in METHODS:
        limit = 0.5 if m in ("arx", "iv") else 1.0
        add(f"median step, {LABEL[m]}, condensed", f"<= {limit} ms", _get(cond, m, "median_ms"),
            lambda v, lim=limit: v <= lim, "ms")
    for m in METHODS:
        add(f"p95 step, {LABEL[m]}, condensed", "<= 3 ms", _get(cond, m, "p95_ms"),
            lambda v: v <= 3.0, "ms")
    add("slowest / fastest method, median", "<= 3x",
        _get(res, "steps", "slowest_over_fastest_median"),
        lambda v: v <= 3.0, "x")
    add("cvxpy OP baseline / project OP, same run", ">= 100x",
        _get(res, "baseline", "op", "op_param", "baseline_over_project"), lambda v: v >= 100.0, "x")
    sweep = _get(res, "t_sweep", "ratio_median_tmax_over_tmin") or {}
    for m in METHODS:
        add(f"median step T=2880 / T=300, {LABEL[m]}", "<= 1.5x", sweep.get(m), lambda v: v <= 1.5,
            "x")
    add("default study, wall", "<= 15 s", _get(res, "study", "wall_s"), lambda v: v <= 15.0, "s")
    if _get(res, "season", "days") == 151:  # the whole season only (--quick runs 3 days)
        add(f"season study ({_get(res, 'season', 'seeds')} seeds), wall", "<= 60 s",
            _get(res, "season", "wall_s"), lambda v: v <= 60.0, "s")
    add("ROS 2 lockstep loop with recorder, steps/s", ">= 300 steps/s",
        _get(res, "ros", "steps_per_s"),
        lambda v: v >= 300.0, "steps/s")
    lost = _get(res, "ros", "messages_lost")
    if lost is not None:
        out.append({"figure": "ROS 2 lockstep loop, messages lost (recorder)", "target": "0",
                    "value": lost["max"], "min": lost["min"], "max": lost["max"], "unit": "",
                    "met": lost["max"] == 0})
    mw = _get(res, "middleware", "loops", "current", "recorder")
    if mw is not None:
        ref = _get(res, "middleware", "reference_variant")
        add("ROS 2 lockstep loop with recorder, closed-loop steps/s (middleware section)",
            ">= 1000 steps/s", mw["steps_per_s"], lambda v: v >= 1000.0, "steps/s")
        add(f"loop with recorder / {ref} ping-pong round trips/s, same run", ">= 55 %",
            _percent(_get(mw, "fraction_of_pingpong", ref)), lambda v: v >= 55.0, "%")
        cpu = mw["cpu_ms_per_step"]
        add("loop with recorder, CPU per step, all processes", "<= 1.2 ms", cpu["total"],
            lambda v: v <= 1.2, "ms")
        add("loop with recorder, controller CPU per step", "<= 0.5 ms", cpu["controller"],
            lambda v: v <= 0.5, "ms")
        add("loop with recorder, recorder CPU per step", "<= 0.4 ms", cpu["recorder"],
            lambda v: v <= 0.4, "ms")
    add("Dask LocalCluster overhead vs local processes, 2 workers, same run", "<= 5 %",
        _get(res, "executors", "dask2_overhead_pct"), lambda v: v <= 5.0, "%")
    # 16 zones, spread over processes as the cores allow: the best layout measured
    best = None
    for lay, by_n in (_get(res, "scaling", "results") or {}).items():
        fig = by_n.get("16")
        if fig is not None and (best is None
                                or fig["steps_per_s"]["median"] > best[1]["steps_per_s"]["median"]):
            best = (lay, fig)
    if best is not None:
        lay, fig = best
        add(f"16 zones, aggregate steps/s ({_layout(lay)}, the fastest layout)",
            ">= 1200 steps/s", fig["steps_per_s"], lambda v: v >= 1200.0, "steps/s")
        add(f"16 zones, messages lost ({_layout(lay)})", "0", fig["messages_lost"],
            lambda v: v == 0)
        add(f"16 zones, recorder lag p95 ({_layout(lay)})", "< 1000 ms",
            fig["recorder_lag_ms_p95"], lambda v: v < 1000.0, "ms")
    return out


def _percent(fig: Any) -> Any:
    """A fraction over runs (median, min, max) in percent; None stays None."""
    if fig is None:
        return None
    return {k: 100.0 * fig[k] for k in ("median", "min", "max")}


def _inverse(fig: Dict[str, Any]) -> Dict[str, Any]:
    """The per-run inverses of a ratio, summarised the same way (median and range over runs)."""
    inv = sorted(1.0 / v for v in fig["runs"] if v > 0)
    n = len(inv)
    med = inv[n // 2] if n % 2 else 0.5 * (inv[n // 2 - 1] + inv[n // 2])
    return {"median": med, "min": inv[0], "max": inv[-1]}


def fmt(fig: Any, digits: int = 3) -> str:
    """'median [min-max]' of a figure over runs."""
    if fig is None:
        return "-"
    if isinstance(fig, (int, float)):
        return _num(fig, digits)
    med, lo, hi = fig["median"], fig["min"], fig["max"]
    if lo == hi:
        return _num(med, digits)
    return f"{_num(med, digits)} [{_num(lo, digits)}–{_num(hi, digits)}]"


def _num(v: float, digits: int) -> str:
    """A number with about ``digits`` significant digits (integers above 1000)."""
    if v != v:
        return "nan"
    a = abs(v)
    if a >= 1000 or a == 0 or a >= 10 ** digits:
        return f"{v:.0f}"
    if a >= 1:
        return f"{v:.{max(0, digits - len(str(int(a))))}f}"
    return f"{v:.{digits}g}"


def markdown(res: Dict[str, Any]) -> str:
    """results.md: the run's provenance, the targets and one section per benchmark present."""
    return join(_header(res.get("meta", {})), _provenance(res),
                _targets_section(res.get("targets")),
                _steps_section(res.get("steps")), _baseline_section(res.get("baseline")),
                _t_sweep_section(res.get("t_sweep")), _study_section(res.get("study")),
                _season_section(res.get("season")), _executors_section(res.get("executors")),
                _ros_section(res.get("ros")), _coupled_section(res.get("coupled")),
                middleware_markdown(res.get("middleware")),
                scaling_markdown(res.get("scaling")),
                _memory_section(res.get("memory")))


def _header(meta: Dict[str, Any]) -> List[str]:
    """Title, command, machine and load, and how the figures are summarised."""
    quick = (" (**quick smoke run: reduced steps and repetitions, not the figures of record**)"
             if meta.get("quick") else "")
    return heading("deepc_ros benchmark results", 1) + paragraph(
        f"Command: `{meta.get('command', 'scripts/bench.sh')}`" + quick,
        f"Machine: {meta.get('machine', '?')}; Python {meta.get('python', '?')}, numpy "
        f"{meta.get('numpy', '?')}, OSQP {meta.get('osqp', '?')}; load average at start "
        f"{meta.get('loadavg_start', '?')}, at end {meta.get('loadavg_end', '?')}; "
        f"{meta.get('wall_s', 0):.0f} s in all.",
        "Every figure is the median over repeated runs with [min–max] over the runs; "
        "ratios are computed within each run, then summarised. T = 720 identification "
        "samples (667 Hankel columns), Tini = 6, Tf = 48, unless stated.")


def _targets_section(tg: Any) -> List[str]:
    """The targets (:func:`targets`) with the measured figure and whether each is met."""
    if not tg:
        return []
    rows = []
    for t in tg:
        spread = "" if t["min"] == t["max"] else f" [{_num(t['min'], 3)}–{_num(t['max'], 3)}]"
        rows.append([t["figure"], t["target"], f"{_num(t['value'], 3)}{spread} {t['unit']}",
                     "yes" if t["met"] else "**no**"])
    return heading("Targets") + md_table(("figure", "target", "measured", "met"), rows) + [""]


def _steps_section(st: Any) -> List[str]:
    """Per-step controller time per method, condensed and lifted, and their ratios."""
    if not st:
        return []
    cs, ls = st["control_steps"]["condensed"], st["control_steps"]["lifted"]
    rows = []
    for m in _present(st):
        c, li = st["condensed"][m], _get(st, "lifted", m)
        keys = ("median_ms", "p95_ms", "max_ms", "iterations_median")
        r = _get(st, "condensed_over_lifted", m, "median")
        inv = _inverse(r) if r else None
        rows.append([LABEL[m]] + [fmt(c[k]) for k in keys]
                    + ([fmt(li[k]) for k in keys] if li else ["-"] * 4)
                    + [fmt(r) if r else "-", fmt(inv) if inv else "-"])
    return (heading(f"Per-step controller time, closed loop ({cs} condensed steps = {cs / 144:g} "
                    f"days; lifted: the first {ls} steps)")
            + paragraph(f"{st['reps']} runs. The whole step (update, solve, extract the input), "
                        "ms. condensed/lifted is the ratio of medians over the same first "
                        f"{ls} steps of the same run. ARX, SPC and gamma-DDPC have no lifted "
                        "form (their QP is the condensed one).")
            + md_table(("method", "condensed median", "p95", "max", "OSQP iter.", "lifted median",
                        "p95", "max",
                        "OSQP iter.", "condensed/lifted", "lifted/condensed"), rows) + [""]
            + paragraph("Slowest / fastest method (condensed medians): "
                        f"{fmt(st['slowest_over_fastest_median'])}."))


def _baseline_section(bl: Any) -> List[str]:
    """The cvxpy baselines against the project's controller in the same closed loop."""
    if not bl:
        return []
    names = {"op_param": "OP, parameters", "op_rebuilt": "OP, rebuilt every step",
             "reg_param": f"regularized DeePC (rho {bl['reg_rho']:g}), parameters",
             "reg_rebuilt": "regularized DeePC, rebuilt every step"}
    rows = []
    for fam in ("op", "reg"):
        f = bl[fam]
        for name in (f"{fam}_param", f"{fam}_rebuilt"):
            b = f[name]
            rows.append([names[name], LABEL[f["project_method"]]] + [fmt(b[k]) for k in (
                "median_ms", "p95_ms", "first_solve_s", "project_median_ms",
                "baseline_over_project", "du_max_W")])
    return (heading("cvxpy baselines (same closed loop, same (p, r) at every step)")
            + paragraph(f"{bl['reps']} runs; parameters: first {bl['steps']['param']} control "
                        f"steps, rebuilt: first {bl['steps']['rebuilt']}. Baseline time: parameter "
                        "update + `Problem.solve` (OSQP, warm start) + reading u; project time: "
                        "its whole step in the same run. |du|: difference of the applied input "
                        "from the project's, W.")
            + md_table(("baseline", "vs project", "baseline median ms", "p95", "first solve s",
                        "project median ms",
                        "baseline/project", "max abs du W"), rows) + [""])


def _t_sweep_section(sw: Any) -> List[str]:
    """Per-step and build time over the identification length T; the ratio largest / smallest T."""
    if not sw:
        return []
    ms = _present(sw, "ratio_median_tmax_over_tmin")
    header = ["T"] + [c for m in ms for c in (f"{LABEL[m]} step ms", "build s")]
    rows = [[T]
            + [c for m in ms
               for c in (fmt(sw[str(T)][m]["median_ms"]), fmt(sw[str(T)][m]["build_s"]))]
            for T in sw["T"]]
    # the ratio row fills the step-time columns and leaves the build-time ones empty
    rows.append([f"T={max(sw['T'])} / T={min(sw['T'])} (median step)"]
                + [c for m in ms for c in (fmt(sw["ratio_median_tmax_over_tmin"][m]), "")])
    return (heading(f"Identification length T (condensed, {sw['control_steps']} closed-loop steps)")
            + paragraph(f"{sw['reps']} runs. Per-step median ms / one-off build s (DataModel from "
                        "the identification data plus the method's QP).")
            + md_table(header, rows) + [""])


def _study_section(sd: Any) -> List[str]:
    """The default study's wall time, CPU time and peak memory as a subprocess."""
    if not sd:
        return []
    return (heading("Default study")
            + paragraph(f"`{sd['command']}` (2 scenarios x 4 methods x {sd['days']:g} days, "
                        f"identification and figures included), {sd['reps']} runs, as a "
                        "subprocess.")
            + md_table(("wall s", "run_study's own wall_s", "CPU s", "peak RSS MiB"),
                       [[fmt(sd[k]) for k in ("wall_s", "study_wall_s", "cpu_s", "peak_rss_mb")]])
            + [""])


def _season_section(se: Any) -> List[str]:
    """The heating-season study: wall time, steps/s and its cost per step against the plain loop."""
    if not se:
        return []
    row = [fmt(se[k])
           for k in ("wall_s", "steps_per_s", "ms_per_step_per_worker", "baseline_ms_per_step",
                     "season_over_baseline")]
    return (heading("Heating-season study")
            + paragraph(f"`{se['command']}`: {se['runs']} runs ({se['seeds']} seed(s) x 2 "
                        f"scenarios x 4 methods) of {se['days']} days on {se['workers']} worker "
                        f"processes, {se['steps']} steps in all (the identification days "
                        "included). The baseline is the plain condensed closed loop "
                        "(run_closed_loop, OP) over one run's closed-loop steps, in the same run; "
                        "the ratio is the season's wall time x workers per step over the "
                        "baseline's time per step.")
            + md_table(("wall s", "steps/s", "ms/step/worker", "plain loop ms/step",
                        "season / plain loop"),
                       [row]) + [""])


def _executors_section(ex: Any) -> List[str]:
    """The studies' runner on each executor: wall time, runs/s, Dask's overhead, scaling."""
    if not ex:
        return []
    names = {"in-process": ("this process", 1), "local-2": ("local processes", 2),
             "dask-1": ("Dask LocalCluster", 1), "dask-2": ("Dask LocalCluster", 2)}
    rows = [[names[k][0], str(names[k][1]), fmt(ex["wall_s"][k]), fmt(_get(ex, "cpu_s", k)),
             fmt(ex["runs_per_s"][k]), fmt(_get(ex, "paper_runs_per_s", str(names[k][1])))]
            for k in ex["executors"]]
    paper = [[str(w), fmt(_get(ex, "paper_runs_per_s", str(w)))] for w in ex["paper_workers"]]
    return (heading("Studies on each executor")
            + paragraph(f"`{ex['command']}`: {ex['runs']} closed loops through every executor "
                        "of the studies' runner (deepc_ros/studies/runner.py), one after the "
                        "other in each of "
                        f"{ex['reps']} run(s) (the order reversed in every other run); wall = "
                        "run_montecarlo's wall_s (the executor's start-up included, no figures); "
                        "CPU = this process and its worker processes over the same span "
                        "(getrusage). Dask's overhead = wall(Dask, 2 workers) "
                        "/ wall(local processes, 2 workers) - 1, per run: "
                        f"{fmt(ex.get('dask2_overhead_pct'))} % (target <= 5 %); in CPU time, "
                        "which the load of other users of the machine moves much less: "
                        f"{fmt(ex.get('dask2_cpu_overhead_pct'))} %. Speed-up at 2 "
                        f"workers: local processes {fmt(ex.get('local2_speedup'))}x over this "
                        f"process, Dask {fmt(ex.get('dask2_speedup'))}x over Dask with 1 "
                        "worker.")
            + md_table(("executor", "workers", "wall s", "CPU s", "runs/s", "runs/s on paper"),
                       rows) + [""]
            + _idle_paragraph(ex)
            + paragraph("On paper (bench/executors.py): wall(W) = max(sum of the run times / W, "
                        "the longest run, runs x the scheduler's time per task), from the run "
                        f"times of the in-process pass (mean {fmt(ex.get('run_s_mean'))} s, "
                        f"longest {fmt(ex.get('run_s_max'))} s) and the time per task of a "
                        "LocalCluster of 2 "
                        f"on {ex['task_probe']} empty tasks ({fmt(ex['task_overhead_ms'])} ms); "
                        "no start-up, no network between hosts.")
            + md_table(("workers", "runs/s on paper"), paper) + [""])


def _idle_paragraph(ex: Any) -> List[str]:
    """The idle LocalCluster's CPU, with Dask's defaults and with the runner's settings."""
    idle = ex.get("idle_cpu_pct")
    if not idle:
        return []
    conf = ", ".join(f"`{k}: {v}`" for k, v in ex.get("local_cluster_config", {}).items())
    return paragraph(f"An idle LocalCluster of 2 workers ({fmt(ex.get('idle_s'))} s once its "
                     "workers are up; this process, where the scheduler and the nannies run, and "
                     "the worker processes) burns "
                     f"{fmt(_get(ex, 'idle_cpu_pct', 'defaults'))} % of one core with Dask's "
                     f"defaults and {fmt(_get(ex, 'idle_cpu_pct', 'runner'))} % with the "
                     f"settings the runner gives the LocalCluster it starts ({conf}).")


def _ros_section(ro: Any) -> List[str]:
    """The ROS 2 lockstep loop with the recorder: throughput, messages, CPU and memory."""
    if not ro:
        return []
    rss = ro["peak_rss_mb"]
    row = [fmt(ro[k])
           for k in ("steps", "steps_per_s", "loop_s", "messages_expected", "recorder_received",
                     "recorder_written", "bag_message_count", "messages_lost",
                     "controller_cpu_ms_per_step")]
    row.append(f"{fmt(rss['plant'])} / {fmt(rss['controller'])} / {fmt(rss['recorder'])}")
    return (heading("ROS 2 lockstep loop with the recorder")
            + paragraph(f"recorder, controller (schedule {ro['schedule']}) and plant as three "
                        f"processes, {ro['ident_steps']} identification + {ro['days']} x 144 "
                        f"closed-loop steps, {ro['reps']} runs, loopback discovery, a fresh domain "
                        "per run.")
            + md_table(("steps", "steps/s", "loop s", "messages expected", "received", "written",
                        "in bag", "lost",
                        "controller CPU ms/step", "peak RSS MiB plant / controller / recorder"),
                       [row]) + [""])


def _coupled_section(co: Any) -> List[str]:
    """The coupled building's distributed loop with the recorder, against the single-zone loop."""
    if not co:
        return []
    row = [fmt(co[k]) for k in ("steps", "steps_per_s", "zone_steps_per_s",
                                "single_zone_steps_per_s", "steps_per_s_over_single_zone",
                                "latency_median_ms", "latency_p95_ms", "messages_expected",
                                "messages_lost", "held", "cpu_ms_per_step",
                                "recorder_cpu_ms_per_step")]
    met = co["steps_per_s"]["median"] >= co["target_steps_per_s"]
    return (heading("Coupled zones: the distributed lockstep loop with the recorder")
            + paragraph(f"`{co['command']}`: the recorder, {co['zones']} zone controllers and "
                        f"the building node ({co['zones'] + 2} processes, one exchange of plans "
                        f"per step), {co['reps']} runs, each followed by the single-zone loop "
                        "(recorder, controller, plant; arx) for the same steps as its baseline. "
                        "A step is every zone's step; CPU per step: all the loop's processes, "
                        "start-up and identification included. Target "
                        f"{co['target_steps_per_s']:g} steps/s: "
                        + ("met." if met else "**not met**."))
            + md_table(("steps", "steps/s", "zone-steps/s", "single zone steps/s",
                        "coupled / single", "latency median ms", "latency p95 ms",
                        "messages expected", "lost", "held", "CPU ms/step",
                        "recorder CPU ms/step"), [row]) + [""])


def middleware_markdown(mw: Any) -> List[str]:
    """The middleware section: the ping-pong limit, the loop against it, CPU per step."""
    if not mw:
        return []
    ref = mw["reference_variant"]
    pp_rows = [[name, fmt(pp["round_trips_per_s"]), fmt(pp["ping_cpu_ms_per_rt"]),
                fmt(pp["pong_cpu_ms_per_rt"]), fmt(pp["total_cpu_ms_per_rt"])]
               for name, pp in mw["pingpong"].items()]
    other = [v for v in mw["pingpong"] if v != ref]
    rows = []
    for key, tree in mw["trees"].items():
        for layout, label in (("no_recorder", "without recorder"), ("recorder", "with recorder")):
            lp = _get(mw, "loops", key, layout)
            if lp is None:
                continue
            cpu = lp["cpu_ms_per_step"]
            ratios = lp["cpu_over_pingpong"][ref]
            name = tree["label"] if tree["label"] == tree["commit"] \
                else f"{tree['label']} ({tree['commit']})"
            rows.append([name, label, fmt(lp["steps_per_s"]),
                         fmt(lp["steps_per_s_bag"]) if "steps_per_s_bag" in lp else "-",
                         fmt(_percent(lp["fraction_of_pingpong"][ref]))]
                        + [fmt(_percent(lp["fraction_of_pingpong"][v])) for v in other]
                        + [fmt(cpu["plant"]), fmt(cpu["controller"]),
                           fmt(cpu["recorder"]) if "recorder" in cpu else "-", fmt(cpu["total"]),
                           fmt(ratios["plant_over_ping"]), fmt(ratios["controller_over_pong"]),
                           fmt(lp["watcher_cpu_ms_per_step"])])
    errors = [f"- {t['label']}: **not measured**: `{_oneline(t['error'])}`"
              for t in mw["trees"].values() if t.get("error")]
    notes = [f"- {_oneline(n)}" for n in mw.get("notes", [])]
    return (heading("Middleware limit and the lockstep loop")
            + paragraph(
                f"{mw['reps']} runs, each: the ping-pong, then each tree's loop without and with "
                "the recorder. Ping-pong: two rclpy processes, one SingleThreadedExecutor each, "
                "reliable QoS, loopback discovery; ping publishes, pong answers from its "
                f"callback, ping sends the next from its callback; {mw['round_trips']} timed "
                f"round trips per variant ({ref}: std_msgs/Float64 each way; typed: a Forecast "
                "of 48 x 2 values, a HeatingCommand back; controlled: the typed exchange with "
                "the controller's real step (OP DeePC on a plant of its own) in pong's callback, "
                "the fastest a two-process lockstep loop with one message each way and no "
                "recorder could go). CPU: each process's own, per round trip.")
            + md_table(("variant", "round trips/s", "ping CPU ms/rt", "pong CPU ms/rt",
                        "total CPU ms/rt"), pp_rows) + [""]
            + paragraph(
                f"The loop: controller (schedule {mw['schedule']}) and plant, and the recorder, "
                f"as processes; {mw['ident_steps']} identification + {mw['closed_loop_steps']} "
                "closed-loop steps, timed from the controller's first method switch (after the "
                "first closed-loop day) to the end of the plant's loop; CPU per step of each "
                "process (/proc) over that window. bag: the same rate from the recorded DDS "
                f"source timestamps. % of ping-pong: loop steps/s / round trips/s, same run; "
                f"plant / ping, controller / pong: CPU per step over CPU per round trip "
                f"({ref}). watcher: the benchmark's own sampling thread.")
            + md_table(("tree", "loop", "steps/s", "steps/s (bag)", f"% of {ref} ping-pong")
                       + tuple(f"% of {v}" for v in other)
                       + ("plant CPU ms/step", "controller", "recorder", "total",
                          "plant / ping CPU", "controller / pong CPU", "watcher ms/step"), rows)
            + [""] + ((errors + [""]) if errors else []) + ((notes + [""]) if notes else []))


def _memory_section(mem: Any) -> List[str]:
    """Peak RSS per process."""
    if not mem:
        return []
    return (heading("Peak memory (RSS, MiB)")
            + md_table(("process", "peak RSS MiB"),
                       [[name, fmt(fig)] for name, fig in mem.items()]) + [""])


def _provenance(res: Dict[str, Any]) -> List[str]:
    """A note when sections come from different runs (``--sections`` keeps the others)."""
    meta = res.get("meta", {})
    prov = meta.get("sections") or {}
    groups: Dict[tuple, List[str]] = {}
    for sec, p in prov.items():
        if sec in res:
            key = (p.get("command"), p.get("started"), p.get("loadavg_start"), p.get("loadavg_end"))
            groups.setdefault(key, []).append(sec)
    if len(groups) <= 1 and all(k[0] == meta.get("command") for k in groups):
        return []
    out = ["The sections come from separate runs (a `--sections` run keeps the others of "
           "results.json):", ""]
    for (cmd, started, l0, l1), secs in groups.items():
        out.append(f"- {', '.join(secs)}: `{cmd}`, started {started}, load average at start {l0}, "
                   f"at end {l1}")
    return out + [""]


def _oneline(err: str, n: int = 300) -> str:
    """An error message on one line: its first line and, for a traceback, its last."""
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    if not lines:
        return ""
    text = lines[0] if len(lines) == 1 else f"{lines[0]} ... {lines[-1]}"
    return text.replace("`", "'")[:n]


def scaling_markdown(sc: Any) -> List[str]:
    """The 'Scaling' section: throughput and latency, CPU, and the runs that went wrong."""
    if not sc:
        return []
    res = sc.get("results") or {}
    order = [lay for lay in ("separate", "composed", "per-core", "events") if lay in res]
    # (N, layout, figures) of every run present, N first
    runs = [(n, lay, res[lay][str(n)]) for n in sc["zones"] for lay in order
            if res[lay].get(str(n))]
    return (_scaling_intro(sc) + _scaling_table(runs) + [""] + _scaling_cpu_table(sc, runs) + [""]
            + _scaling_problems(res, order) + _scaling_failures(sc))


def _layout(lay: str) -> str:
    """The display label of a process layout."""
    from .scaling import LAYOUT_LABEL

    return LAYOUT_LABEL.get(lay, lay)


def _scaling_intro(sc: Dict[str, Any]) -> List[str]:
    """The scaling section's heading and what its figures measure."""
    return heading("Scaling") + paragraph(
        f"N zones in lockstep ({sc['ident_steps']} identification + {sc['closed_loop_steps']} "
        f"closed-loop steps per zone, the per-zone method schedule of `deepc-ros zones`), "
        "the recorder recording everything; separate processes (N plant_node + N "
        "controller_node) vs one composed `zones_node` process vs one `zones_node` per CPU "
        "(each a contiguous block of the zones); recorder included in every "
        f"figure. {sc['reps_small']} run(s) for N <= {sc['small_max']}, {sc['reps_large']} "
        f"for larger N; load average at start {sc.get('loadavg_start', '?')}, at end "
        f"{sc.get('loadavg_end', '?')}; {sc.get('wall_s', 0):.0f} s for the section.",
        "Aggregate steps/s = all plants' steps / the window from the first step-0 message "
        "to the last command (DDS source timestamps in the bag, i.e. measured outside the "
        "plants; all plants start together behind a start gate). Latency = plant publish to "
        "command received (inside the plant): median of the per-zone medians / max of the "
        "per-zone p95. Peak RSS per zone = sum of the processes' VmHWM / N, with / without "
        "the recorder. Lost = expected (10 per step and zone) - min(written, in bag).")


def _scaling_table(runs: List[tuple]) -> List[str]:
    """Throughput, latency, memory and losses per N and layout."""
    rows = [[n, _layout(lay), fmt(f["steps_per_s"]), fmt(f["steps_per_s_per_zone"]),
             f"{fmt(f['latency_ms_median_of_medians'])} / {fmt(f['latency_ms_max_p95'])}",
             f"{fmt(f['peak_rss_mb_per_zone'])} / {fmt(f['peak_rss_mb_per_zone_no_recorder'])}",
             fmt(f["messages_lost"]), fmt(f["held"])] for n, lay, f in runs]
    return md_table(("N", "layout", "aggregate steps/s", "steps/s per zone",
                     "latency median / p95 ms",
                     "peak RSS MiB/zone with / without recorder", "lost messages", "held steps"),
                    rows)


def _scaling_cpu_table(sc: Dict[str, Any], runs: List[tuple]) -> List[str]:
    """CPU use over the loop window per N and layout, with start spread and recorder lag."""
    rows = []
    for n, lay, f in runs:
        c = f["cpu"]
        per = (f"{fmt(c['plant_cpus_each'])} / {fmt(c['controller_cpus_each'])}"
               if "plant_cpus_each" in c
               else f"{fmt(c['zones_node_cpus'])} ({fmt(c['zones_node_main_thread_cpus'])})")
        rows.append([n, _layout(lay), fmt(f["window_s"]), fmt(c["total_cpus"]),
                     fmt(c["machine_cpus"]),
                     f"{fmt(c['recorder_cpus'])} ({fmt(c['recorder_share'], 2)})", per,
                     fmt(c["cpu_ms_per_step"]),
                     fmt(f["start_spread_s"]), fmt(f["recorder_lag_ms_p95"]),
                     fmt(f["ack_wait_s_max"]) if "ack_wait_s_max" in f else "-",
                     fmt(f["overlap_steps_per_s"])])
    return paragraph(
        "CPU over the loop window, in cores (CPU s per s; the machine has "
        f"{sc.get('cpus', '?')}): our processes in all, the whole machine (/proc/stat; "
        "the rest is the benchmark itself and other users of the shared machine), the "
        "recorder (and its share of ours), per plant / controller process (separate) or "
        "the composed process and its main (executor) thread; CPU ms per step (all our "
        "processes); start spread = last plant start - first; recorder lag p95 = its "
        "receive time - the source timestamp; plants' wait for acks = the longest a separate "
        "plant waited after its loop for the recorder's acknowledgements (its "
        "ack_timeout).") + md_table(
        ("N", "layout", "window s", "CPU ours", "machine", "recorder (share)",
         "plant / controller each, or composed (main thread)", "CPU ms/step", "start spread s",
         "recorder lag p95 ms", "plants' wait for acks s", "steps/s while all N run"), rows)


def _scaling_problems(res: Dict[str, Any], order: List[str]) -> List[str]:
    """Runs whose recorder got topics short, or whose processes did not exit 0 or hung."""
    short = [(lay, n, d) for lay in order for n, f in res[lay].items()
             for d in f.get("diagnostics", [])
             if d.get("topics_short_names") or d.get("exit_codes") or d.get("hangs")]
    if not short:
        return []
    lines = paragraph("Runs with topics the recorder got short (fewer messages than steps) or "
                      "processes that did not exit 0:")
    for lay, n, d in short:
        per_zone: Dict[str, int] = {}
        for t in (d.get("topics_short_names") or "").split(","):
            if t:
                per_zone[t.split("/")[1]] = per_zone.get(t.split("/")[1], 0) + 1
        zones_txt = ", ".join(f"{z} ({k})" for z, k in sorted(per_zone.items())) or "none"
        lines.append(f"- {_layout(lay)}, N={n}: zones with topics short (how many "
                     f"of their 10): {zones_txt}; exit codes: {d.get('exit_codes') or 'all 0'}"
                     + (f"; hung at exit: {d['hangs']}" if d.get("hangs") else ""))
    return lines + [""]


def _scaling_failures(sc: Dict[str, Any]) -> List[str]:
    """Runs that failed once and were run again, and runs that failed and are left out."""
    lines: List[str] = []
    retried = [f"- {_layout(r['layout'])}, N={r['zones']}, run {r['rep']}: "
               f"failed once and was run again: `{_oneline(r['error'])}`"
               for r in sc.get("retried") or []]
    if retried:
        lines += retried + [""]
    errors = []
    for key, err in (sc.get("errors") or {}).items():
        lay, n = key.split("/")
        errors.append(f"- {_layout(lay)}, N={n}: **failed**, left out: `{_oneline(err)}`")
    if errors:
        lines += errors + [""]
    return lines
