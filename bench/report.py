"""results.json -> targets and the Markdown table (bench/results.md)."""
from __future__ import annotations

from typing import Any, Dict, List

from deepc_ros import methods

METHODS = methods.BUILTIN  # the methods the benchmarks measure (bench/loops.py runs the built-ins)
LABEL = {m: methods.get(m).label for m in METHODS}


def _get(d: Dict[str, Any], *path: str) -> Any:
    for p in path:
        if d is None or p not in d:
            return None
        d = d[p]
    return d


def targets(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    """The performance targets (T = 720 on this machine), each with the measured median and spread."""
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
        add(f"p95 step, {LABEL[m]}, condensed", "<= 3 ms", _get(cond, m, "p95_ms"), lambda v: v <= 3.0, "ms")
    add("slowest / fastest method, median", "<= 3x", _get(res, "steps", "slowest_over_fastest_median"),
        lambda v: v <= 3.0, "x")
    add("cvxpy OP baseline / project OP, same run", ">= 100x",
        _get(res, "baseline", "op", "op_param", "baseline_over_project"), lambda v: v >= 100.0, "x")
    sweep = _get(res, "t_sweep", "ratio_median_tmax_over_tmin") or {}
    for m in METHODS:
        add(f"median step T=2880 / T=300, {LABEL[m]}", "<= 1.5x", sweep.get(m), lambda v: v <= 1.5, "x")
    add("default study, wall", "<= 15 s", _get(res, "study", "wall_s"), lambda v: v <= 15.0, "s")
    add("ROS 2 lockstep loop with recorder, steps/s", ">= 300 steps/s", _get(res, "ros", "steps_per_s"),
        lambda v: v >= 300.0, "steps/s")
    lost = _get(res, "ros", "messages_lost")
    if lost is not None:
        out.append({"figure": "ROS 2 lockstep loop, messages lost (recorder)", "target": "0",
                    "value": lost["max"], "min": lost["min"], "max": lost["max"], "unit": "",
                    "met": lost["max"] == 0})
    return out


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
    if v != v:
        return "nan"
    a = abs(v)
    if a >= 1000 or a == 0 or a >= 10 ** digits:
        return f"{v:.0f}"
    if a >= 1:
        return f"{v:.{max(0, digits - len(str(int(a))))}f}"
    return f"{v:.{digits}g}"


def markdown(res: Dict[str, Any]) -> str:
    meta = res.get("meta", {})
    lines = ["# deepc_ros benchmark results", "",
             f"Command: `{meta.get('command', 'scripts/bench.sh')}`"
             + (" (**quick smoke run: reduced steps and repetitions, not the figures of record**)"
                if meta.get("quick") else ""), "",
             f"Machine: {meta.get('machine', '?')}; Python {meta.get('python', '?')}, numpy "
             f"{meta.get('numpy', '?')}, OSQP {meta.get('osqp', '?')}; load average at start "
             f"{meta.get('loadavg_start', '?')}, at end {meta.get('loadavg_end', '?')}; "
             f"{meta.get('wall_s', 0):.0f} s in all.", "",
             "Every figure is the median over repeated runs with [min–max] over the runs; "
             "ratios are computed within each run, then summarised. T = 720 identification "
             "samples (667 Hankel columns), Tini = 6, Tf = 48, unless stated.", ""]
    lines += _provenance(res)
    tg = res.get("targets") or []
    if tg:
        lines += ["## Targets", "", "| figure | target | measured | met |", "|---|---|---|---|"]
        for t in tg:
            spread = "" if t["min"] == t["max"] else f" [{_num(t['min'], 3)}–{_num(t['max'], 3)}]"
            lines.append(f"| {t['figure']} | {t['target']} | {_num(t['value'], 3)}{spread} {t['unit']} | "
                         f"{'yes' if t['met'] else '**no**'} |")
        lines.append("")
    st = res.get("steps")
    if st:
        cs, ls = st["control_steps"]["condensed"], st["control_steps"]["lifted"]
        lines += [f"## Per-step controller time, closed loop ({cs} condensed steps = {cs / 144:g} days; "
                  f"lifted: the first {ls} steps)", "",
                  f"{st['reps']} runs. The whole step (update, solve, extract the input), ms. "
                  "condensed/lifted is the ratio of medians over the same first "
                  f"{ls} steps of the same run. ARX has no lifted form (its QP is the condensed one).", "",
                  "| method | condensed median | p95 | max | OSQP iter. | lifted median | p95 | max | OSQP iter. "
                  "| condensed/lifted | lifted/condensed |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for m in METHODS:
            c = st["condensed"][m]
            li = _get(st, "lifted", m)
            lifted_cells = (" | ".join(fmt(li[k]) for k in ("median_ms", "p95_ms", "max_ms", "iterations_median"))
                            if li else "- | - | - | -")
            r = _get(st, "condensed_over_lifted", m, "median")
            inv = _inverse(r) if r else None
            lines.append(f"| {LABEL[m]} | {fmt(c['median_ms'])} | {fmt(c['p95_ms'])} | {fmt(c['max_ms'])} | "
                         f"{fmt(c['iterations_median'])} | {lifted_cells} | {fmt(r) if r else '-'} | "
                         f"{fmt(inv) if inv else '-'} |")
        lines += ["", f"Slowest / fastest method (condensed medians): {fmt(st['slowest_over_fastest_median'])}.", ""]
    bl = res.get("baseline")
    if bl:
        lines += ["## cvxpy baselines (same closed loop, same (p, r) at every step)", "",
                  f"{bl['reps']} runs; parameters: first {bl['steps']['param']} control steps, rebuilt: "
                  f"first {bl['steps']['rebuilt']}. Baseline time: parameter update + `Problem.solve` "
                  "(OSQP, warm start) + reading u; project time: its whole step in the same run. "
                  "|du|: difference of the applied input from the project's, W.", "",
                  "| baseline | vs project | baseline median ms | p95 | first solve s | project median ms "
                  "| baseline/project | max abs du W |", "|---|---|---|---|---|---|---|---|"]
        names = {"op_param": "OP, parameters", "op_rebuilt": "OP, rebuilt every step",
                 "reg_param": f"regularized DeePC (rho {bl['reg_rho']:g}), parameters",
                 "reg_rebuilt": "regularized DeePC, rebuilt every step"}
        for fam in ("op", "reg"):
            f = bl[fam]
            for name in (f"{fam}_param", f"{fam}_rebuilt"):
                b = f[name]
                lines.append(f"| {names[name]} | {LABEL[f['project_method']]} | {fmt(b['median_ms'])} | "
                             f"{fmt(b['p95_ms'])} | {fmt(b['first_solve_s'])} | {fmt(b['project_median_ms'])} | "
                             f"{fmt(b['baseline_over_project'])} | {fmt(b['du_max_W'])} |")
        lines.append("")
    sw = res.get("t_sweep")
    if sw:
        lines += [f"## Identification length T (condensed, {sw['control_steps']} closed-loop steps)", "",
                  f"{sw['reps']} runs. Per-step median ms / one-off build s (DataModel from the "
                  "identification data plus the method's QP).", "",
                  "| T | " + " | ".join(f"{LABEL[m]} step ms | build s" for m in METHODS) + " |",
                  "|---|" + "---|---|" * len(METHODS)]
        for T in sw["T"]:
            row = sw[str(T)]
            lines.append(f"| {T} | " + " | ".join(
                f"{fmt(row[m]['median_ms'])} | {fmt(row[m]['build_s'])}" for m in METHODS) + " |")
        lines.append(f"| T={max(sw['T'])} / T={min(sw['T'])} (median step) | " + " | ".join(
            f"{fmt(sw['ratio_median_tmax_over_tmin'][m])} | " for m in METHODS) + " |")
        lines.append("")
    sd = res.get("study")
    if sd:
        lines += ["## Default study", "",
                  f"`{sd['command']}` (2 scenarios x 4 methods x {sd['days']:g} days, identification and "
                  f"figures included), {sd['reps']} runs, as a subprocess.", "",
                  "| wall s | run_study's own wall_s | CPU s | peak RSS MiB |", "|---|---|---|---|",
                  f"| {fmt(sd['wall_s'])} | {fmt(sd['study_wall_s'])} | {fmt(sd['cpu_s'])} | "
                  f"{fmt(sd['peak_rss_mb'])} |", ""]
    ro = res.get("ros")
    if ro:
        lines += ["## ROS 2 lockstep loop with the recorder", "",
                  f"recorder, controller (schedule {ro['schedule']}) and plant as three processes, "
                  f"{ro['ident_steps']} identification + {ro['days']} x 144 closed-loop steps, "
                  f"{ro['reps']} runs, loopback discovery, a fresh domain per run.", "",
                  "| steps | steps/s | loop s | messages expected | received | written | in bag | lost "
                  "| controller CPU ms/step | peak RSS MiB plant / controller / recorder |",
                  "|---|---|---|---|---|---|---|---|---|---|",
                  f"| {fmt(ro['steps'])} | {fmt(ro['steps_per_s'])} | {fmt(ro['loop_s'])} | "
                  f"{fmt(ro['messages_expected'])} | {fmt(ro['recorder_received'])} | "
                  f"{fmt(ro['recorder_written'])} | {fmt(ro['bag_message_count'])} | {fmt(ro['messages_lost'])} | "
                  f"{fmt(ro['controller_cpu_ms_per_step'])} | {fmt(ro['peak_rss_mb']['plant'])} / "
                  f"{fmt(ro['peak_rss_mb']['controller'])} / {fmt(ro['peak_rss_mb']['recorder'])} |", ""]
    lines += scaling_markdown(res.get("scaling"))
    mem = res.get("memory")
    if mem:
        lines += ["## Peak memory (RSS, MiB)", "", "| process | peak RSS MiB |", "|---|---|"]
        for name, fig in mem.items():
            lines.append(f"| {name} | {fmt(fig)} |")
        lines.append("")
    return "\n".join(lines)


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
    """The 'Scaling' tables."""
    if not sc:
        return []
    from .scaling import LAYOUT_LABEL

    res = sc.get("results") or {}
    lines = ["## Scaling", "",
             f"N zones in lockstep ({sc['ident_steps']} identification + {sc['closed_loop_steps']} "
             f"closed-loop steps per zone, the per-zone method schedule of `deepc-ros zones`), "
             "the recorder recording everything; separate processes (N plant_node + N "
             "controller_node) vs one composed `zones_node` process; recorder included in every "
             f"figure. {sc['reps_small']} run(s) for N <= {sc['small_max']}, {sc['reps_large']} "
             f"for larger N; load average at start {sc.get('loadavg_start', '?')}, at end "
             f"{sc.get('loadavg_end', '?')}; {sc.get('wall_s', 0):.0f} s for the section.", "",
             "Aggregate steps/s = all plants' steps / the window from the first step-0 message "
             "to the last command (DDS source timestamps in the bag, i.e. measured outside the "
             "plants; all plants start together behind a start gate). Latency = plant publish to "
             "command received (inside the plant): median of the per-zone medians / max of the "
             "per-zone p95. Peak RSS per zone = sum of the processes' VmHWM / N, with / without "
             "the recorder. Lost = expected (10 per step and zone) - min(written, in bag).", "",
             "| N | layout | aggregate steps/s | steps/s per zone | latency median / p95 ms "
             "| peak RSS MiB/zone with / without recorder | lost messages | held steps |",
             "|---|---|---|---|---|---|---|---|"]
    order = [lay for lay in ("separate", "composed", "events") if lay in res]
    for n in sc["zones"]:
        for lay in order:
            f = res[lay].get(str(n))
            if not f:
                continue
            lines.append(
                f"| {n} | {LAYOUT_LABEL.get(lay, lay)} | {fmt(f['steps_per_s'])} | "
                f"{fmt(f['steps_per_s_per_zone'])} | {fmt(f['latency_ms_median_of_medians'])} / "
                f"{fmt(f['latency_ms_max_p95'])} | {fmt(f['peak_rss_mb_per_zone'])} / "
                f"{fmt(f['peak_rss_mb_per_zone_no_recorder'])} | {fmt(f['messages_lost'])} | "
                f"{fmt(f['held'])} |")
    lines += ["", "CPU over the loop window, in cores (CPU s per s; the machine has "
              f"{sc.get('cpus', '?')}): our processes in all, the whole machine (/proc/stat; "
              "the rest is the benchmark itself and other users of the shared machine), the "
              "recorder (and its share of ours), per plant / controller process (separate) or "
              "the composed process and its main (executor) thread; CPU ms per step (all our "
              "processes); start spread = last plant start - first; recorder lag p95 = its "
              "receive time - the source timestamp; plants' wait for acks = the longest a separate "
              "plant waited after its loop for the recorder's acknowledgements (its ack_timeout).", "",
              "| N | layout | window s | CPU ours | machine | recorder (share) "
              "| plant / controller each, or composed (main thread) | CPU ms/step "
              "| start spread s | recorder lag p95 ms | plants' wait for acks s | steps/s while all N run |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in sc["zones"]:
        for lay in order:
            f = res[lay].get(str(n))
            if not f:
                continue
            c = f["cpu"]
            per = (f"{fmt(c['plant_cpus_each'])} / {fmt(c['controller_cpus_each'])}"
                   if "plant_cpus_each" in c else
                   f"{fmt(c['zones_node_cpus'])} ({fmt(c['zones_node_main_thread_cpus'])})")
            lines.append(
                f"| {n} | {LAYOUT_LABEL.get(lay, lay)} | {fmt(f['window_s'])} | {fmt(c['total_cpus'])} | "
                f"{fmt(c['machine_cpus'])} | {fmt(c['recorder_cpus'])} ({fmt(c['recorder_share'], 2)}) | "
                f"{per} | {fmt(c['cpu_ms_per_step'])} | {fmt(f['start_spread_s'])} | "
                f"{fmt(f['recorder_lag_ms_p95'])} | "
                f"{fmt(f['ack_wait_s_max']) if 'ack_wait_s_max' in f else '-'} | "
                f"{fmt(f['overlap_steps_per_s'])} |")
    lines.append("")
    short = [(lay, n, d) for lay in order for n, f in res[lay].items()
             for d in f.get("diagnostics", [])
             if d.get("topics_short_names") or d.get("exit_codes") or d.get("hangs")]
    if short:
        lines += ["Runs with topics the recorder got short (fewer messages than steps) or processes "
                  "that did not exit 0:", ""]
        for lay, n, d in short:
            per_zone: Dict[str, int] = {}
            for t in (d.get("topics_short_names") or "").split(","):
                if t:
                    per_zone[t.split("/")[1]] = per_zone.get(t.split("/")[1], 0) + 1
            zones_txt = ", ".join(f"{z} ({k})" for z, k in sorted(per_zone.items())) or "none"
            lines.append(f"- {LAYOUT_LABEL.get(lay, lay)}, N={n}: zones with topics short (how many "
                         f"of their 10): {zones_txt}; exit codes: {d.get('exit_codes') or 'all 0'}"
                         + (f"; hung at exit: {d['hangs']}" if d.get("hangs") else ""))
        lines.append("")
    for r in sc.get("retried") or []:
        lines.append(f"- {LAYOUT_LABEL.get(r['layout'], r['layout'])}, N={r['zones']}, run {r['rep']}: "
                     f"failed once and was run again: `{_oneline(r['error'])}`")
    if sc.get("retried"):
        lines.append("")
    for key, err in (sc.get("errors") or {}).items():
        lay, n = key.split("/")
        lines.append(f"- {LAYOUT_LABEL.get(lay, lay)}, N={n}: **failed**, left out: "
                     f"`{_oneline(err)}`")
    if sc.get("errors"):
        lines.append("")
    return lines
