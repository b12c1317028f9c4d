# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``deepc-ros``: the project's command line (``deepc-ros --help`` lists the subcommands)."""
from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import replace
from pathlib import Path
from typing import Callable

from deepc_ros.config import FORMULATIONS, SCENARIOS, ConfigError
from deepc_ros.control import methods
from deepc_ros.errors import os_error_text
from deepc_ros.studies import presentation
from deepc_ros.studies.runner import RunError
from deepc_ros.studies.settings import load_study_config

# Subcommands with their own argument parser: ``deepc-ros NAME ARGS`` runs ``module.main(ARGS)``.
PASSTHROUGH: dict[str, tuple[str, str]] = {
    "set-method": ("deepc_ros.nodes.set_method",
                   "change a running controller node's method through its parameter services"),
    "lifecycle": ("deepc_ros.nodes.lifecycle",
                  "drive a managed node (the controller) through its lifecycle services: get, "
                  "list, configure, activate, deactivate, cleanup, shutdown"),
    "kpi": ("deepc_ros.bags.kpi",
            "KPIs of a recorded bag, per method segment; two bags side by side"),
    "replay": ("deepc_ros.nodes.replay_node", "publish a recorded bag again (like ros2 bag play)"),
    "evaluate": ("deepc_ros.bags.evaluate",
                 "what method M would have commanded over a recorded bag"),
    "zones": ("deepc_ros.ros.zones", "write the per-zone params file of an N-zone run"),
    "live": ("deepc_ros.nodes.live_node", "serve the running loop's topics to Foxglove over its "
             "WebSocket protocol on 127.0.0.1 (--port, default 8765)"),
    "params": ("deepc_ros.ros.node_params", "generate config/{plant,controller,recorder}.yaml "
               "from the nodes' parameter dataclasses (--write DIR, --check DIR)"),
}


def _csv(choices: tuple[str, ...] | Callable[[], tuple[str, ...]]):
    """An argparse type: a comma-separated subset of ``choices``.

    ``choices`` is a tuple, or a function giving it when the argument is parsed (e.g. the
    registered methods).
    """
    def parse(text: str) -> tuple[str, ...]:
        allowed = choices() if callable(choices) else choices
        items = tuple(s.strip() for s in text.split(",") if s.strip())
        bad = [s for s in items if s not in allowed]
        if bad or not items:
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected a comma-separated list of {', '.join(allowed)}")
        return items
    return parse


def check_writable_folder(folder: Path) -> None:
    """Create ``folder`` (and its parents) and write a probe file into it.

    So an output folder that cannot be written fails at start, not after the computation.

    Parameters
    ----------
    folder : Path
        The output folder.

    Raises
    ------
    OSError
        Naming the folder (or the parent that is in the way) and the reason.
    """
    import tempfile

    folder.mkdir(parents=True, exist_ok=True)
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:  # name the folder, not the probe's random name
        raise type(exc)(exc.errno, exc.strerror, str(folder)) from None


def _study(args: argparse.Namespace) -> int:
    from deepc_ros.studies.study import run_study, table
    cfg = load_study_config(args.config, days=args.days, seed=args.seed, methods=args.methods,
                            scenarios=args.scenarios)
    ctrl = cfg.controller
    if args.formulation:
        ctrl = replace(ctrl, formulation=args.formulation)
    if args.ident_steps:
        ctrl = replace(ctrl, ident_steps=args.ident_steps)
    ident = None
    if args.ident_bag:
        from deepc_ros.bags.bagfile import BagError
        from deepc_ros.bags.recorded import identification_from_bag
        if args.ident_steps:
            raise ConfigError("--ident-steps and --ident-bag exclude each other (the bag's "
                              "identification phase sets the length)")
        try:
            ident = identification_from_bag(args.ident_bag)
        except BagError as exc:
            print(f"deepc-ros study: {exc}", file=sys.stderr)
            return 2
        ctrl = replace(ctrl, ident_steps=ident.T)
    cfg = replace(cfg, controller=ctrl)
    if args.weather or args.start:
        if not args.weather:
            raise ConfigError("--start needs --weather FILE (the day of the weather "
                              "file at step 0)")
        cfg = replace(cfg, plant=replace(cfg.plant, weather_file=args.weather,
                                         weather_start=args.start or cfg.plant.weather_start))
    check_writable_folder(Path(args.out))  # every kind of study writes there
    if args.coupled:
        from deepc_ros.studies.coupled import cli_run as coupled_run
        return coupled_run(args)
    if args.season:
        from deepc_ros.studies.season import cli_run as season_run
        return season_run(args, cfg)
    if args.lambda_sweep:  # regularized DeePC's lambda over seeds (Monte-Carlo machinery)
        from deepc_ros.studies.tuning import cli_run as tuning_run
        if ident is not None:
            raise ConfigError("--lambda-sweep and --ident-bag exclude each other (every seed "
                              "runs its own identification experiment)")
        return tuning_run(args, cfg)
    if args.seeds is not None:  # the Monte-Carlo study
        from deepc_ros.studies.montecarlo import cli_run
        if ident is not None:
            raise ConfigError("--seeds and --ident-bag exclude each other (every seed runs its own "
                              "identification experiment)")
        return cli_run(args, cfg)
    out = Path(args.out)
    from deepc_ros.studies import runner
    executor = runner.executor_from_options(args.workers or 1, args.scheduler, args.dask_local)
    result = run_study(cfg, out, progress=not args.quiet, ident=ident, executor=executor)
    for sc, kp in result["scenarios"].items():
        print(f"\nKey performance indicators, {sc.replace('_', ' ')} (this study beside "
              "the paper)\n")
        print(table(kp, sc))
    print("\nThe paper's findings:")
    for f in result["findings"]:
        print(f"  [{'reproduced' if f['reproduced'] else 'not reproduced'}] {f['finding']} "
              f"({f['scenario']}): {f['evidence']}")
    bad = [(sc, m, k["u_min"], k["u_max"]) for sc, kp in result["scenarios"].items()
           for m, k in kp.items()
           if k["u_min"] < ctrl.u_min - 1e-9 or k["u_max"] > ctrl.u_max + 1e-9]
    if bad:
        print(f"error: inputs outside [{ctrl.u_min}, {ctrl.u_max}] W: {bad}", file=sys.stderr)
        return 1
    print(f"\nwrote {out / 'kpi.json'}, {out / 'report.md'} and figures ({result['wall_s']:.1f} s)")
    return 0


def _methods(args: argparse.Namespace) -> int:
    """``deepc-ros methods``: the method table (control.methods), for people and for scripts."""
    if args.check is not None:
        try:
            methods.check(args.check)
        except ConfigError as exc:
            print(f"deepc-ros methods: {exc}", file=sys.stderr)
            return 2
        return 0
    if args.schedule:
        print(",".join(methods.default_schedule()))
        return 0
    for name in methods.names():
        if not args.long:
            print(name)
            continue
        m = methods.get(name)
        lifted = f"lifted: {m.lifted.equation}" if m.lifted else "no lifted form"
        print(f"{name:<6} {presentation.label(name):<10} {m.kind:<6} {m.equation}; {lifted}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="deepc-ros", description=__doc__)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, text) in PASSTHROUGH.items():
        sub.add_parser(name, help=text, add_help=False)
    s = sub.add_parser("study", help="run the paper's study offline: KPI tables, figures, report")
    s.add_argument("--days", type=float, default=None, help="closed-loop days per run (default 7)")
    s.add_argument("--seed", type=int, default=None, help="seed of weather and noise (default 0)")
    s.add_argument("--out", default="out/study", help="output folder (default out/study)")
    s.add_argument("--methods", type=_csv(methods.names), default=None,
                   help=f"comma-separated subset of {','.join(methods.names())} (`deepc-ros "
                        "methods` lists them)")
    s.add_argument("--scenarios", type=_csv(SCENARIOS), default=None,
                   help="comma-separated subset of with_gains,without_gains")
    s.add_argument("--formulation", choices=FORMULATIONS, default=None,
                   help="condensed (default, fast) or lifted (g as decision variable, the "
                        "paper's form)")
    s.add_argument("--ident-steps", type=int, default=None,
                   help="identification samples (default 720)")
    s.add_argument("--ident-bag", default=None, metavar="BAG",
                   help="build the Hankel data from the identification phase of a recorded bag "
                        "instead of exciting the plant (the loop starts with Tini warm-up steps)")
    s.add_argument("--config", default=None,
                   help="YAML file with StudyConfig keys (see config/study.yaml)")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.add_argument("--weather", default=None, metavar="FILE",
                   help="TMY3 (.csv) or EPW (.epw) file for ambient temperature and "
                        "solar radiation (GHI); default: the generated weather")
    s.add_argument("--start", default=None, metavar="DATE",
                   help="day of the weather file at step 0 of the identification, MM-DD "
                        "or YYYY-MM-DD (default 01-01)")
    from deepc_ros.studies.coupled import add_arguments as coupled_arguments
    coupled_arguments(s)  # --coupled and its options
    from deepc_ros.studies.season import add_arguments as season_arguments
    season_arguments(s)  # --season and its options
    from deepc_ros.studies.montecarlo import add_arguments
    add_arguments(s)  # --seeds [N] and the Monte-Carlo options
    from deepc_ros.studies.tuning import add_arguments as tuning_arguments
    tuning_arguments(s)  # --lambda-sweep and its options
    from deepc_ros.studies.runner import add_arguments as runner_arguments
    runner_arguments(s)  # --scheduler ADDRESS, --dask-local N
    s.set_defaults(func=_study)
    m = sub.add_parser("methods",
                       help="list the registered methods (one name a line), check a name, "
                            "print the default per-day schedule")
    g = m.add_mutually_exclusive_group()
    g.add_argument("--check", metavar="NAME", default=None,
                   help="exit 0 if NAME is a registered method, else 2 with the registered names")
    g.add_argument("--schedule", action="store_true",
                   help="the default per-day schedule of the demo and the zones, comma-separated")
    g.add_argument("--long", action="store_true",
                   help="one line per method: label, kind, the paper's equation")
    m.set_defaults(func=_methods)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run ``deepc-ros COMMAND ...``; returns the exit code.

    A file that cannot be read or written (permission, a missing folder, a folder in the way)
    ends any command with exit code 2 and ``deepc-ros COMMAND: error: PATH: REASON`` instead of
    a traceback.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    command = argv[0] if argv else ""
    try:
        if command in PASSTHROUGH:
            return int(importlib.import_module(PASSTHROUGH[command][0]).main(argv[1:]) or 0)
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        try:
            return int(args.func(args) or 0)
        except ConfigError as exc:
            print(f"deepc-ros {args.command}: configuration error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:  # the runner has stopped its workers already
            print(f"deepc-ros {args.command}: interrupted", file=sys.stderr)
            return 130
        except RunError as exc:  # a study's run raised: its traceback, then which run
            print(f"{exc.remote_traceback}deepc-ros {args.command}: error: {exc}",
                  file=sys.stderr)
            return 1
    except OSError as exc:
        print(f"deepc-ros {command}: error: {os_error_text(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
