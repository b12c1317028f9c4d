# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``zones_node``: N zones (plant and/or controller nodes) composed into one process, one executor.

The same :class:`~deepc_ros.nodes.plant_node.PlantNode` and
:class:`~deepc_ros.nodes.controller_node.ControllerNode` as the single-node executables, each
in its zone's namespace (``/zone_01`` ..) with its clock remapped to ``/zone_NN/clock``
(:mod:`deepc_ros.ros.zones`), all spun by one single-threaded executor in one Python process. The
lockstep plants are event-driven (a command's callback applies it and publishes the next step),
so N plants and N controllers share the executor without blocking each other; the topics,
parameters and messages are exactly those of separate processes, so a recorder, ``deepc-ros
kpi`` and ``set-method --node /zone_02/controller`` see no difference.

    zones_node --zones N [--role all|plants|controllers] [--first-zone I]
               [--plant-params FILE]... [--controller-params FILE]... [--zones-params FILE]
               [--plant-set KEY:=VALUE]... [--controller-set KEY:=VALUE]...
               [--ros-args ...]

``--role plants`` / ``controllers`` host only one side (the two-host deployment: plants next to
the building, controllers and the recorder elsewhere). Params files apply in the order given,
``--zones-params`` (per-zone sections, ``deepc-ros zones``) after the role's files; without it
the default per-zone rule of :func:`deepc_ros.ros.zones.zone_specs` is used. ``--plant-set`` /
``--controller-set`` are ``-p`` overrides for every node of that role.

With plants, the process exits when every plant has finished (0) or on SIGINT/SIGTERM (1);
controllers only: it runs until SIGINT/SIGTERM (0). Every node's summary goes to stdout
(``zone_01/plant: finished ...``, ``controller: ...`` lines prefixed by the zone). Exit code 2:
a bad option or parameter, named; 3: another live node of a zone's name publishes its topics (a
second run on this ROS domain, :mod:`deepc_ros.nodes.collision`), named.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import TYPE_CHECKING, Any, List, Optional, Sequence, Tuple

import rclpy
import rclpy.executors
from rclpy.exceptions import ParameterException
from rclpy.signals import SignalHandlerOptions

from deepc_ros.config import ConfigError
from deepc_ros.nodes import common as c
from deepc_ros.nodes.collision import COLLISION_EXIT
from deepc_ros.ros.zones import MAX_ZONES, ZoneSpec, write_zones_params, zone_name, zone_specs

if TYPE_CHECKING:
    from deepc_ros.nodes.plant_node import PlantNode

ROLES = ("all", "plants", "controllers")


def parse_args(argv: Sequence[str]) -> Tuple[argparse.Namespace, List[str]]:
    """Our options, and the ``--ros-args ...`` part (global ROS arguments of the process)."""
    argv = list(argv)
    ros: List[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros = argv[:i], argv[i:]
    p = argparse.ArgumentParser(prog="zones_node", description=__doc__.splitlines()[0])
    p.add_argument("--zones", type=int, required=True, help=f"number of zones, 1..{MAX_ZONES}")
    p.add_argument("--first-zone", type=int, default=1, help="index of the first zone hosted")
    p.add_argument("--role", choices=ROLES, default="all")
    p.add_argument("--plant-params", action="append", default=[], metavar="FILE")
    p.add_argument("--controller-params", action="append", default=[], metavar="FILE")
    p.add_argument("--zones-params", default=None, metavar="FILE",
                   help="per-zone sections (deepc-ros zones); default: the rule of zone_specs")
    p.add_argument("--plant-set", action="append", default=[], metavar="KEY:=VALUE")
    p.add_argument("--controller-set", action="append", default=[], metavar="KEY:=VALUE")
    args = p.parse_args(argv)
    if not 1 <= args.zones <= MAX_ZONES or args.first_zone < 1 or \
            args.first_zone + args.zones - 1 > MAX_ZONES:
        p.error(f"--zones {args.zones} --first-zone {args.first_zone}: expected zones "
                f"1..{MAX_ZONES} in all")
    for text in args.plant_set + args.controller_set:
        if ":=" not in text:
            p.error(f"{text!r}: expected KEY:=VALUE")
    for key in ("--params-file", "-p", "--param"):
        if key in ros:
            p.error(f"{key} after --ros-args would reach plant and controller nodes alike; use "
                    "--plant-params/--controller-params or --plant-set/--controller-set")
    return args, ros


def _default_zones_file(first: int, n: int) -> str:
    """The default rule as a params file (a temporary file, removed at exit)."""
    import atexit
    import os
    import tempfile

    specs = zone_specs(first + n - 1)[first - 1:]
    fd, path = tempfile.mkstemp(prefix="deepc_zones_", suffix=".yaml")
    os.close(fd)
    write_zones_params(path, specs)
    atexit.register(lambda: os.path.exists(path) and os.remove(path))
    return path


def node_args(spec: ZoneSpec, files: Sequence[str], sets: Sequence[str]) -> List[str]:
    """The node-local ROS arguments of one node of zone ``spec``."""
    out = ["--ros-args", "-r", f"/clock:={spec.clock}"]
    for f in files:
        out += ["--params-file", f]
    for s in sets:
        out += ["-p", s]
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the zones (see the module docstring); returns the process exit code."""
    args, ros = parse_args(sys.argv[1:] if argv is None else argv)
    zones_file = args.zones_params or _default_zones_file(args.first_zone, args.zones)
    plant_files = list(args.plant_params) + [zones_file]
    ctrl_files = list(args.controller_params) + [zones_file]
    try:
        c.check_params_files(plant_files + ctrl_files)
    except ConfigError as exc:
        print(f"zones_node: {exc}", file=sys.stderr)
        return 2
    # Imported here: they import numpy and the core, which the --help path does not need.
    from deepc_ros.nodes.controller_node import ControllerNode
    from deepc_ros.nodes.plant_node import PlantNode

    c.use_dds_profile()
    rclpy.init(args=[sys.argv[0]] + ros, signal_handler_options=SignalHandlerOptions.NO)
    stop = c.StopFlag()
    plants: List[PlantNode] = []
    controllers: List[ControllerNode] = []
    executor: Any = None
    code = 1
    try:
        specs = [ZoneSpec(i, 0, 0, "arx", ()) for i in
                 # names only: files set the rest
                 range(args.first_zone, args.first_zone + args.zones)]
        fqn, files = "", plant_files
        try:
            for spec in specs:
                if args.role in ("all", "controllers"):
                    fqn, files = f"{spec.namespace}/controller", ctrl_files
                    controllers.append(ControllerNode(
                        namespace=spec.namespace,
                        cli_args=node_args(spec, ctrl_files, args.controller_set)))
                if args.role in ("all", "plants"):
                    fqn, files = f"{spec.namespace}/plant", plant_files
                    plants.append(PlantNode(
                        namespace=spec.namespace,
                        cli_args=node_args(spec, plant_files, args.plant_set)))
        except (ConfigError, ParameterException, ValueError) as exc:
            print(f"zones_node: {fqn}: {c.explain_start_error(exc, files, fqn)}",
                  file=sys.stderr)
            code = 2  # (also the teardown watchdog's)
            return code
        # rclpy's SingleThreadedExecutor. (rclpy 9.1.2's experimental EventsExecutor stops at the
        # first spin with "SystemError: null argument to internal routine" on subscriptions
        # whose callback takes the message info, as the controller's do: not offered.)
        executor = rclpy.executors.SingleThreadedExecutor()
        for node in controllers + plants:
            executor.add_node(node)
            # Another live node of a zone's name (a second run on this domain): stop, exit 3.
            node.collisions.on_collision = lambda _text: stop.event.set()
        print(f"zones_node: {len(plants)} plants and {len(controllers)} controllers in zones "
              f"{zone_name(specs[0].index)}..{zone_name(specs[-1].index)}, one "
              "executor", flush=True)
        if not plants:
            while not stop.is_set() and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
            code = 0
        else:
            code = _run_plants(plants, executor, stop)
        if controllers and not c.wait_all_acked(
                [pub for node in controllers for pub in node.publishers()],
                max(node.ack_timeout for node in controllers)):
            controllers[0].get_logger().warning(
                "not every subscriber acknowledged the controllers' last steps within "
                "ack_timeout")
        for node in controllers:
            print(node.summary(), flush=True)
        collisions = [n.collisions.collision for n in controllers + plants
                      if n.collisions.collision is not None]
        if collisions:
            for text in collisions:
                print(f"zones_node: error: {text}", file=sys.stderr)
            code = COLLISION_EXIT
    finally:
        c.shutdown(executor, plants + controllers, stop, "zones_node", lambda: code)
    return code


def _run_plants(plants: List["PlantNode"], executor: Any, stop: c.StopFlag) -> int:
    """Wait for every plant's counterparts, start them together, spin until all finished."""
    first = plants[0]
    timeout = max(p.startup_timeout for p in plants)
    log = first.get_logger()

    def ready() -> bool:
        return all((not p.wait_for_controller or p.controller_ready())
                   and not p.missing_subscriptions() for p in plants)

    if not c.wait_until(executor, ready, timeout, stop):
        if stop.is_set():
            return 1
        late = [p.get_namespace() for p in plants
                if p.wait_for_controller and not p.controller_ready()]
        if late:
            log.error(f"no controller matched within {timeout:g} s in: {', '.join(late)}")
            return 1
        missing = [m for p in plants for m in p.missing_subscriptions()]
        log.warning("starting without: " + ", ".join(missing))
    c.wait_until(executor, lambda: False, max(p.startup_delay for p in plants), stop)
    if stop.is_set():
        return 1
    started = time.monotonic()
    for p in plants:
        p.start()
    while not stop.is_set() and not all(p.finished for p in plants):
        executor.spin_once(timeout_sec=0.05)
        now = time.monotonic()
        for p in plants:
            if not p.finished:
                p.check_timeout(now)
    loop_s = time.monotonic() - started
    # One deadline for all (a reliable reader that went away would hold each publisher up).
    if not c.wait_all_acked([pub for p in plants for pub in p.publishers()],
                            max(p.ack_timeout for p in plants)):
        log.warning("not every subscriber acknowledged the plants' last steps within "
                    "ack_timeout")
    for p in plants:
        print(f"{p.summary()}, {loop_s:.2f} s loop", flush=True)
    steps = sum(p.plant.k for p in plants)
    print(f"zones_node: {len(plants)} plants, {steps} steps in {loop_s:.2f} s "
          f"({steps / loop_s if loop_s > 0 else float('nan'):.1f} steps/s aggregate)", flush=True)
    return 0 if all(p.finished for p in plants) else 1


if __name__ == "__main__":
    sys.exit(main())
