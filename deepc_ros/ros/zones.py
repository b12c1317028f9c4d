# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Many zones on one ROS 2 graph: one namespace per zone, its seeds, its methods, its params.

A zone is one plant/controller pair under the namespace ``/zone_NN`` (``NN`` from 01). Its
topics are the single-zone topics under that namespace, and its simulation clock is
``/zone_NN/clock`` (each plant advances on its own in lockstep, so one global ``/clock`` would
interleave N time lines; both nodes of the zone are started with ``-r /clock:=/zone_NN/clock``,
which also moves ``use_sim_time`` onto the zone's clock).

Zone ``i`` (1-based) differs from the others only by its seeds, unless a params file says more:

* plant ``seed = seed + i - 1``: the noise and the disturbance realisation (weather, gains);
* controller ``excitation_seed = excitation_seed + i - 1``: the identification experiment;
* methods: one fixed method for every zone (``method``), a fixed method per zone taken in turn
  from ``zone_methods``, or by default the schedule ``arx,op,bl,iv`` (one method per closed-loop
  day) started at entry ``i - 1``, so that on every day all four methods run side by side;
* ``zone`` (the temperature frame_id) is the zone's name;
* optionally a scaled copy of the building: plant ``size`` from ``zone_sizes`` in turn
  (capacities and conductances x size, see :class:`deepc_ros.sim.building.BuildingPlant`;
  default 1, the paper's building).

So zone 1 with the defaults is exactly the single-zone demo (seed 0, excitation seed 1, schedule
starting with ARX). :func:`zones_params` writes all of this as one ROS 2 params file with a
section per node (``/zone_01/plant``, ``/zone_01/controller``, ...), given to every node
after the shared ``config/plant.yaml`` / ``config/controller.yaml``; a user's own per-zone file
can follow it (later files win).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

from deepc_ros.config import ConfigError
from deepc_ros.control import methods as method_table
from deepc_ros.control.settings import check_method

__all__ = ["DEFAULT_SCHEDULE", "MAX_ZONES", "ZoneSpec", "zone_name", "zone_specs", "zones_params",
           "write_zones_params", "coupled_zones_params", "write_coupled_zones_params",
           "format_zones", "main"]

# The default per-day schedule: the method table's (every built-in method, in its order).
DEFAULT_SCHEDULE: Tuple[str, ...] = method_table.default_schedule()
MAX_ZONES = 99  # two digits in the namespace


@dataclass(frozen=True)
class ZoneSpec:
    """What makes one zone: its namespace, seeds and methods."""

    index: int  # 1-based
    seed: int  # the plant's seed (weather, noise): the run's seed + index - 1
    # the controller's identification excitation seed: the run's excitation_seed + index - 1
    excitation_seed: int
    method: str  # in force at the start
    schedule: Tuple[str, ...]  # empty: the method stays (unless changed at run time)
    size: float = 1.0  # plant size factor (a scaled copy of the building)

    @property
    def name(self) -> str:
        return zone_name(self.index)

    @property
    def namespace(self) -> str:
        return "/" + self.name

    @property
    def clock(self) -> str:
        return f"{self.namespace}/clock"

    def remaps(self) -> List[str]:
        """The ROS arguments that put a node into this zone (namespace and clock).

        Returns
        -------
        list of str
            ``-r __ns:=/zone_NN -r /clock:=/zone_NN/clock``, split into arguments.
        """
        return ["-r", f"__ns:={self.namespace}", "-r", f"/clock:={self.clock}"]


def zone_name(index: int) -> str:
    """The name of a zone: the namespace without its slash, and the frame_id.

    Parameters
    ----------
    index : int
        1-based zone number.

    Returns
    -------
    str
        ``zone_07`` for zone 7.
    """
    return f"zone_{int(index):02d}"


def zone_specs(n: int, *, seed: int = 0, excitation_seed: int = 1, method: Optional[str] = None,
               zone_methods: Optional[Sequence[str]] = None,
               schedule: Optional[Sequence[str]] = None,
               zone_sizes: Optional[Sequence[float]] = None) -> List[ZoneSpec]:
    """The ``n`` zones of a run (see the module docstring for the rule).

    Parameters
    ----------
    n : int
        Number of zones, 1 .. MAX_ZONES.
    seed : int
        Plant seed of zone 1; zone i gets ``seed + i - 1``.
    excitation_seed : int
        Excitation seed of zone 1; zone i gets ``excitation_seed + i - 1``.
    method : str, optional
        One fixed method for every zone.
    zone_methods : sequence of str, optional
        A fixed method per zone, taken in turn (excludes ``method``).
    schedule : sequence of str, optional
        The per-day schedule (default: the method table's); zone i starts at entry i - 1.
    zone_sizes : sequence of float, optional
        Size factors in [0.1, 10], taken in turn (default 1).

    Returns
    -------
    list of ZoneSpec
        One spec per zone, zone 1 first.

    Raises
    ------
    ConfigError
        For a bad count, an unknown method, both ``method`` and ``zone_methods``, an empty
        schedule or a size outside [0.1, 10].
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_ZONES:
        raise ConfigError(f"zones={n!r}: expected a whole number in 1..{MAX_ZONES}")
    if method is not None and zone_methods:
        raise ConfigError("give one method for all zones or one per zone, not both")
    fixed = [check_method(m) for m in zone_methods] if zone_methods else None
    sched = tuple(check_method(m)
                  for m in (method_table.default_schedule() if schedule is None else schedule))
    if method is not None:
        method = check_method(method)
    sizes = [float(x) for x in (zone_sizes or [1.0])]
    for x in sizes:
        if not 0.1 <= x <= 10.0:
            raise ConfigError(f"zone size {x:g}: expected a factor in [0.1, 10]")
    out = []
    for i in range(1, n + 1):
        if method is not None:
            first, plan = method, ()
        elif fixed:
            first, plan = fixed[(i - 1) % len(fixed)], ()
        else:
            if not sched:
                raise ConfigError("schedule is empty: expected methods from "
                                  + ", ".join(method_table.names()))
            plan = sched[(i - 1) % len(sched):] + sched[:(i - 1) % len(sched)]
            first = plan[0]
        out.append(ZoneSpec(i, int(seed) + i - 1, int(excitation_seed) + i - 1, first, plan,
                            sizes[(i - 1) % len(sizes)]))
    return out


def zones_params(specs: Sequence[ZoneSpec]) -> Dict[str, Any]:
    """The params-file mapping of the zones.

    Parameters
    ----------
    specs : sequence of ZoneSpec
        The zones.

    Returns
    -------
    dict
        A ``/zone_NN/plant`` and a ``/zone_NN/controller`` section per zone, each with its
        ``ros__parameters``.
    """
    doc: Dict[str, Any] = {}
    for z in specs:
        doc[f"{z.namespace}/plant"] = {"ros__parameters": {"seed": z.seed, "zone": z.name,
                                                           "size": z.size}}
        doc[f"{z.namespace}/controller"] = {"ros__parameters": {
            "excitation_seed": z.excitation_seed, "method": z.method,
            "schedule": ",".join(z.schedule)}}
    return doc


def write_zones_params(path: Union[str, Path], specs: Sequence[ZoneSpec]) -> Path:
    """Write :func:`zones_params` as a ROS 2 params file (parent folders created).

    Parameters
    ----------
    path : str or Path
        The file to write.
    specs : sequence of ZoneSpec
        The zones.

    Returns
    -------
    Path
        The path written.
    """
    return _write(path, zones_params(specs),
                  "# Per-zone parameters written by `deepc-ros zones` (deepc_ros/ros/zones.py): "
                  "seeds\n# and methods of each zone; given to every node after config/plant.yaml "
                  "or\n# config/controller.yaml.\n")


def coupled_zones_params(zones: int, *, topology: str = "chain", partitions: str = "",
                         kappa: float = 0.3, excitation_seed: int = 1,
                         method: Optional[str] = None) -> Dict[str, Any]:
    """The params-file mapping of a coupled building's zone controllers (one section per zone).

    Zone i's controller (``/zone_NN/controller``) gets its ``zone`` number, its excitation seed
    ``excitation_seed + i - 1`` (as every zone's) and its set-point schedule, the building's
    :meth:`~deepc_ros.sim.coupled.CoupledConfig.reference` of the zone (``reference.*``); the
    building's node (``/building``) and every controller get the layout (``zones``,
    ``topology``, ``partitions``, ``kappa``), so that both sides agree on who is whose
    neighbour.

    Parameters
    ----------
    zones : int
        Number of zones.
    topology, partitions : str
        The layout (:class:`deepc_ros.ros.node_params.BuildingLayout`).
    kappa : float
        Partition conductance relative to the zone's UA.
    excitation_seed : int
        Excitation seed of zone 1.
    method : str, optional
        One method for every zone at start (default: the controllers' ``method``).

    Returns
    -------
    dict
        Node key -> parameters.

    Raises
    ------
    ConfigError
        For a bad layout (a topology naming a zone that does not exist, a negative or
        non-finite kappa) or an unknown method, naming the value.
    """
    from deepc_ros.ros.node_params import BuildingLayout

    layout = BuildingLayout(zones=zones, topology=topology, partitions=partitions, kappa=kappa)
    cfg = layout.coupled()
    shared = {"zones": layout.zones, "topology": layout.topology,
              "partitions": layout.partitions, "kappa": float(layout.kappa)}
    doc: Dict[str, Any] = {"/building": {"ros__parameters": dict(shared)}}
    for i in range(1, layout.zones + 1):
        ref = cfg.reference(i - 1)
        own: Dict[str, Any] = {
            **shared, "zone": i, "excitation_seed": int(excitation_seed) + i - 1,
            "reference": {"day_setpoint": ref.day_setpoint, "night_setpoint": ref.night_setpoint,
                          "day_start_hour": ref.day_start_hour,
                          "day_end_hour": ref.day_end_hour}}
        if method is not None:
            own["method"] = check_method(method)
        doc[f"/{zone_name(i)}/controller"] = {"ros__parameters": own}
    return doc


def write_coupled_zones_params(path: Union[str, Path], zones: int, **kwargs: Any) -> Path:
    """Write :func:`coupled_zones_params` as a ROS 2 params file (parent folders created).

    Parameters
    ----------
    path : str or Path
        The file to write.
    zones : int
        Number of zones.
    **kwargs
        As :func:`coupled_zones_params`.

    Returns
    -------
    Path
        The path written.
    """
    return _write(path, coupled_zones_params(zones, **kwargs),
                  "# Per-zone parameters of a coupled building written by `deepc-ros zones "
                  "--coupled`\n# (deepc_ros/ros/zones.py): the layout for the building and every "
                  "zone's\n# controller, each controller's zone, excitation seed and set-point "
                  "schedule;\n# given after config/coupled_building.yaml or "
                  "config/zone_controller.yaml.\n")


def _write(path: Union[str, Path], docs: Dict[str, Any], header: str) -> Path:
    """Write node sections (``{key: {ros__parameters: ...}}``) as a params file; its path."""
    from deepc_ros.ros.params import ROS_PARAMETERS, params_file_text

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(params_file_text({key: doc[ROS_PARAMETERS] for key, doc in docs.items()},
                                     header))
    return path


def format_zones(specs: Sequence[ZoneSpec]) -> str:
    """The zones as a table: name, seeds, size, methods.

    Parameters
    ----------
    specs : sequence of ZoneSpec
        The zones.

    Returns
    -------
    str
        One header line and one line per zone.
    """
    lines = [f"{'zone':<9} {'seed':>4} {'exc.seed':>8} {'size':>5}  methods"]
    for z in specs:
        methods = ",".join(z.schedule) + " (one per day)" if z.schedule else z.method
        lines.append(f"{z.name:<9} {z.seed:>4} {z.excitation_seed:>8} {z.size:>5g}  {methods}")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``deepc-ros zones N --out FILE [options]``: write the params file.

    The options: ``[--method M | --zone-methods A,B] [--seed S] [--excitation-seed E]
    [--schedule A,B,...] [--zone-sizes X,Y]``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0, or 2 for a bad option.
    """
    import argparse
    import sys

    p = argparse.ArgumentParser(prog="deepc-ros zones", description=(
        "Write the per-zone params file of an N-zone run (namespaces /zone_01.., seeds, methods)."))
    p.add_argument("zones", type=int, help=f"number of zones, 1..{MAX_ZONES}")
    p.add_argument("--out", required=True, help="params file to write (YAML)")
    p.add_argument("--method", default=None, help="one fixed method for every zone")
    p.add_argument("--zone-methods", default=None, metavar="A,B,..",
                   help="a fixed method per zone, taken in turn (zone i gets entry (i-1) mod len)")
    p.add_argument("--schedule", default=",".join(method_table.default_schedule()),
                   metavar="A,B,..",
                   help="default: one method per day, zone i starting at entry i-1")
    p.add_argument("--zone-sizes", default=None, metavar="X,Y,..",
                   help="plant size factors, taken in turn (default 1: the paper's building)")
    p.add_argument("--seed", type=int, default=0, help="plant seed of zone 1 (zone i: + i-1)")
    p.add_argument("--excitation-seed", type=int, default=1,
                   help="controller excitation seed of zone 1 (zone i: + i-1)")
    p.add_argument("--coupled", action="store_true",
                   help="the zone controllers of one coupled building (zone_controller_node): "
                        "the layout, each zone's number, excitation seed and set points")
    p.add_argument("--topology", default="chain", help="--coupled: chain or four_room")
    p.add_argument("--partitions", default="", metavar="1-2,2-3,..",
                   help="--coupled: explicit partitions (default: the topology's)")
    p.add_argument("--coupling", type=float, default=0.3, metavar="KAPPA",
                   help="--coupled: partition conductance relative to a zone's UA (>= 0)")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    if args.coupled:
        try:
            write_coupled_zones_params(args.out, args.zones, topology=args.topology,
                                       partitions=args.partitions, kappa=args.coupling,
                                       excitation_seed=args.excitation_seed, method=args.method)
        except ConfigError as exc:
            print(f"deepc-ros zones: {exc}", file=sys.stderr)
            return 2
        print(f"{args.zones} coupled zones ({args.partitions or args.topology}, kappa "
              f"{args.coupling:g}): {args.out}")
        return 0

    def split(text: Optional[str]) -> List[str]:
        return [m.strip() for m in (text or "").split(",") if m.strip()]

    try:
        try:
            sizes = [float(x) for x in split(args.zone_sizes)] or None
        except ValueError:
            raise ConfigError(f"--zone-sizes {args.zone_sizes}: expected numbers like 1,0.8,1.2")
        specs = zone_specs(args.zones, seed=args.seed, excitation_seed=args.excitation_seed,
                           method=args.method, zone_methods=split(args.zone_methods) or None,
                           schedule=split(args.schedule), zone_sizes=sizes)
    except ConfigError as exc:
        print(f"deepc-ros zones: {exc}", file=sys.stderr)
        return 2
    write_zones_params(args.out, specs)
    print(format_zones(specs))
    return 0
