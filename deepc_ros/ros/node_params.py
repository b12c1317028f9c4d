# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The parameters of the plant, controller and recorder nodes, as validated dataclasses.

One home for every ROS parameter of a node (rclpy-free): the node declares its parameters from
these fields (:func:`parameters`: names, defaults, types, read-only or changeable at run time,
the description), builds the dataclass once (:func:`from_flat`) and uses its validated values
from then on. The core
configs (:class:`~deepc_ros.config.PlantConfig`,
:class:`~deepc_ros.control.settings.ControllerConfig`)
are embedded, so each of their fields is declared once, in ``deepc_ros/config.py``, and is a
top-level parameter of the node (``seed``, ``weather.solar_peak``, ``tini``, ``osqp.eps_abs``).

``config/plant.yaml``, ``config/controller.yaml`` and ``config/recorder.yaml`` are generated
from these classes (``deepc-ros params --write config/``), each field's docstring (or trailing
comment in config.py) becoming the parameter's YAML comment (:func:`render`);
``deepc-ros params --check config/`` fails if a committed file is not current. The params files
themselves are read by :mod:`deepc_ros.ros.params`.
"""
from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import io
import math
import sys
import textwrap
import tokenize
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import (TYPE_CHECKING, Any, ClassVar, Dict, Iterable, List, Mapping, Optional,
                    Sequence, Tuple)


from deepc_ros.config import STEPS_PER_DAY, ConfigError, PlantConfig, _type_ok, build
from deepc_ros.control import methods
from deepc_ros.control.settings import ControllerConfig, check_method
from deepc_ros.errors import unknown_key
from deepc_ros.ros import wire
from deepc_ros.ros.params import Param, nest, params_file_text

if TYPE_CHECKING:
    from deepc_ros.sim.coupled import CoupledConfig

__all__ = [
    "ParamSpec", "field_docs", "parameters", "from_flat", "values", "render", "main",
    "TIMINGS", "parse_schedule", "PlantNodeParams", "ControllerNodeParams", "RecorderNodeParams",
    "BuildingLayout", "BuildingNodeParams", "ZoneControllerNodeParams",
]

# --------------------------------------------------------------------------------------------
# Dataclasses as parameters
# --------------------------------------------------------------------------------------------

#: Field metadata of a config embedded in a node's parameters: its fields are the node's own
#: top-level parameters (``seed``, ``weather.solar_peak``), declared once, in the config.
EMBED = {"embed": True}
#: Field metadata of a parameter that the generated params file leaves as a comment (given on
#: the command line instead, e.g. the recorder's ``out``).
NOT_IN_FILE = {"in_file": False}


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter of a node, derived from a dataclass field.

    Attributes
    ----------
    name : str
        Dotted parameter name.
    default : Any
        The field's default (None: unset, the core derives the value; ``()``: an unset list).
    doc : str
        The field's docstring or trailing comment.
    writable : bool
        Whether the parameter may be set while the node runs.
    listed : bool
        Whether the generated params file sets it (else it shows as a comment).
    """

    name: str
    default: Any
    doc: str
    writable: bool = False
    listed: bool = True  # False: written as a comment in the params file (given elsewhere)

    @property
    def kind(self) -> str:
        """``bool``, ``int``, ``float``, ``str``, ``str_list`` or ``optional_float``."""
        d = self.default
        if d is None:
            return "optional_float"
        if isinstance(d, tuple):
            return "str_list"
        return type(d).__name__

    @property
    def expected(self) -> str:
        """What a value must be, for error messages."""
        return {"optional_float": "a number (float)", "str_list": "a list"}.get(self.kind,
                                                                                self.kind)

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` has this parameter's type (an int is a valid float).

        Parameters
        ----------
        value : Any
            A parameter value as given (params file, ``-p``, a set request).

        Returns
        -------
        bool
            True if its type fits the default's (any number for an unset optional float).
        """
        if self.default is None:
            return isinstance(value, (int, float)) and not isinstance(value, bool)
        return _type_ok(value, self.default)

    @property
    def in_file(self) -> bool:
        """Written as a value in a params file (an unset parameter is written as a comment)."""
        return self.listed and self.default is not None and self.default != ()


@functools.lru_cache(maxsize=None)
def field_docs(cls: type) -> Dict[str, str]:
    """The documentation of each field of a dataclass, from its source.

    A field's docstring (a string right after it, as Sphinx reads it) or else its trailing
    ``# comment``.

    Parameters
    ----------
    cls : type
        A dataclass.

    Returns
    -------
    dict
        Field name -> text (one paragraph; fields without documentation are absent).
    """
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    comments: Dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
    body = next(n for n in ast.parse(source).body if isinstance(n, ast.ClassDef)).body
    docs: Dict[str, str] = {}
    for i, stmt in enumerate(body):
        if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
            continue
        after = body[i + 1] if i + 1 < len(body) else None
        if (isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            docs[stmt.target.id] = " ".join(inspect.cleandoc(after.value.value).split())
        elif stmt.end_lineno in comments:
            docs[stmt.target.id] = comments[stmt.end_lineno]
    return docs


def _writable(cls: type) -> frozenset:
    return frozenset(getattr(cls, "runtime_parameters", ())) | frozenset(
        getattr(cls, "guarded_parameters", ()))


def parameters(cls: type) -> List[ParamSpec]:
    """The ROS parameters of a node-params dataclass, one per leaf field.

    Nested configs become dotted names (``osqp.eps_abs``); a field with :data:`EMBED` metadata
    contributes its fields at the top level. Writable: the names in the class's
    ``runtime_parameters`` and ``guarded_parameters`` (declared writable so that a change gets
    a reason, not "read-only").

    Parameters
    ----------
    cls : type
        A dataclass with defaults for every field.

    Returns
    -------
    list of ParamSpec
        In field order.
    """
    writable = _writable(cls)
    return [dataclasses.replace(s, writable=s.name in writable) for s in _leaves(cls, "")]


def _leaves(cls: type, prefix: str) -> Iterable[ParamSpec]:
    defaults = cls()
    docs = field_docs(cls)
    for f in fields(cls):
        value = getattr(defaults, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(type(value), prefix if f.metadata.get("embed") else
                               f"{prefix}{f.name}.")
        else:
            yield ParamSpec(f"{prefix}{f.name}", value, docs.get(f.name, ""),
                            listed=f.metadata.get("in_file", True))


def from_flat(cls: type, flat: Mapping[str, Any], source: str = "<parameters>") -> Any:
    """Build and validate a node-params dataclass from dotted parameter names.

    Parameters
    ----------
    cls : type
        A node-params dataclass (:mod:`deepc_ros.ros.node_params`).
    flat : Mapping
        Dotted name -> value; names not given keep their defaults.
    source : str
        Where the values come from, for error messages.

    Returns
    -------
    object
        The validated instance.

    Raises
    ------
    ConfigError
        An unknown name (with the closest known one), a wrong type or an invalid value, naming
        the value and what was expected.
    """
    known = [s.name for s in parameters(cls)]
    for name in flat:
        if name not in known:
            raise unknown_key(source, name, known, list_known=False)
    return _build(cls, nest(flat), source)


def _build(cls: type, data: Dict[str, Any], source: str) -> Any:
    defaults = cls()
    embedded = {}
    for f in fields(cls):
        if f.metadata.get("embed"):
            sub = type(getattr(defaults, f.name))
            names = {g.name for g in fields(sub)}
            embedded[f.name] = _build(sub, {k: data.pop(k) for k in list(data) if k in names},
                                      source)
    obj = build(cls, data, source)
    if not embedded:
        return obj
    try:
        return dataclasses.replace(obj, **embedded)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def values(obj: Any) -> Dict[str, Any]:
    """Dotted name -> value of every parameter of a node-params instance (its ROS parameters).

    Parameters
    ----------
    obj : object
        A node-params dataclass instance.

    Returns
    -------
    dict
        As :func:`parameters` names them (lists for tuples).
    """
    out: Dict[str, Any] = {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            sub = values(value)
            out.update(sub if f.metadata.get("embed") else
                       {f"{f.name}.{k}": v for k, v in sub.items()})
        else:
            out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


# --------------------------------------------------------------------------------------------
# The generated params files
# --------------------------------------------------------------------------------------------

def _entries(cls: type, prefix: str, runtime: frozenset, depth: int = 0) -> List[Param]:
    """The params-file entries of the fields of ``cls``.

    Nested configs become groups; embedded ones stand inline between two comment lines.
    """
    out: List[Param] = []
    defaults = cls()
    docs = field_docs(cls)
    for f in fields(cls):
        value = getattr(defaults, f.name)
        doc = docs.get(f.name, "")
        if dataclasses.is_dataclass(value):
            if f.metadata.get("embed"):
                title = (type(value).__doc__ or "").strip().splitlines()[0]
                out.append(Param("", doc=f"-- {type(value).__name__}: {title}", depth=depth))
                out += _entries(type(value), prefix, runtime, depth)
                out.append(Param("", doc="-- the node", depth=depth))
            else:
                out.append(Param(f"{prefix}{f.name}", doc=doc, group=True))
                out += _entries(type(value), f"{prefix}{f.name}.", runtime, depth + 1)
            continue
        spec = ParamSpec(f"{prefix}{f.name}", value, doc, listed=f.metadata.get("in_file", True))
        if f"{prefix}{f.name}" in runtime:
            doc = f"{doc}; changeable at run time" if doc else "changeable at run time"
        out.append(Param(f"{prefix}{f.name}", value, doc, in_file=spec.in_file))
    return out


def render(cls: type) -> str:
    """The params file of a node, generated from its node-params dataclass.

    Parameters
    ----------
    cls : type
        A node-params dataclass with ``node`` (the executable's module) and optional
        ``ros_builtins`` (ROS's own parameters to set, name -> (value, comment)).

    Returns
    -------
    str
        YAML text: a header from the class docstring, then ``/**: ros__parameters:`` with every
        parameter and its documentation as comment.
    """
    doc = inspect.cleandoc(cls.__doc__ or "")
    header = [f"# {line}".rstrip() for line in doc.splitlines()]
    header += ["#", f"# Generated from {cls.__name__} (deepc_ros/ros/node_params.py) by",
               "# `deepc-ros params --write config/`: edit the dataclass, not this file."]
    entries = _entries(cls, "", frozenset(getattr(cls, "runtime_parameters", ())))
    entries += [Param(name, value, comment)
                for name, (value, comment) in getattr(cls, "ros_builtins", {}).items()]
    return params_file_text({"/**": entries}, "\n".join(header) + "\n")


def generated_files() -> Dict[str, str]:
    """File name -> generated text of every node's params file in ``config/``.

    Returns
    -------
    dict
        ``{"plant.yaml": ..., "controller.yaml": ..., "recorder.yaml": ...}``.
    """
    return {name: render(cls) for name, cls in PARAMS_FILES.items()}


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``deepc-ros params (--write DIR | --check DIR | --show NAME)``.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0; 1 if ``--check`` found a file that is not current.
    """
    import argparse

    p = argparse.ArgumentParser(prog="deepc-ros params", description=(
        "Generate the nodes' params files (plant.yaml, controller.yaml, recorder.yaml) from "
        "their parameter dataclasses (deepc_ros/ros/node_params.py)."))
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", metavar="DIR", help="write the files into DIR (e.g. config/)")
    g.add_argument("--check", metavar="DIR", help="exit 1 if a file in DIR is not current")
    g.add_argument("--show", metavar="NAME", help="print one file (plant.yaml, ...)")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    files = generated_files()
    if args.show:
        if args.show not in files:
            p.error(f"--show {args.show!r}: expected one of {', '.join(files)}")
        sys.stdout.write(files[args.show])
        return 0
    folder = Path(args.write or args.check)
    stale = []
    for name, text in files.items():
        path = folder / name
        current = path.read_text(encoding="utf-8") if path.is_file() else None
        if args.write:
            folder.mkdir(parents=True, exist_ok=True)
            if current != text:
                path.write_text(text, encoding="utf-8")
                print(f"wrote {path}")
        elif current != text:
            stale.append(str(path))
    if stale:
        print("not current (run `deepc-ros params --write " + str(folder) + "`): "
              + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


TIMINGS: Tuple[str, ...] = ("lockstep", "realtime")


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_at_least(owner: object, minimum: float, *names: str, unit: str = "",
                    strict: bool = False) -> None:
    """Raise ConfigError naming the first of ``names`` that is not a number >= (>) minimum."""
    for name in names:
        value = getattr(owner, name)
        if not _number(value) or (value <= minimum if strict else value < minimum):
            op = ">" if strict else ">="
            raise ConfigError(f"{name}={value!r}: expected a number {op} {minimum:g}{unit}")


def parse_schedule(text: str) -> Tuple[str, ...]:
    """``"arx, op"`` -> ("arx", "op"), each checked.

    Parameters
    ----------
    text : str
        Comma-separated method names (empty entries are skipped).

    Returns
    -------
    tuple of str
        The methods, in order.

    Raises
    ------
    ConfigError
        An unknown method, naming the registered ones.
    """
    return tuple(check_method(m.strip()) for m in str(text).split(",") if m.strip())


@dataclass(frozen=True)
class PlantNodeParams:
    """Parameters of the plant node (deepc_ros/nodes/plant_node.py), ROS 2 --params-file format.

    The building's fields are those of deepc_ros/config.py (PlantConfig, WeatherConfig), with the
    core's defaults. All parameters are read-only after start.
    """

    plant: PlantConfig = field(default_factory=PlantConfig, metadata=EMBED)
    """The simulated building (its fields are top-level parameters)."""
    n_steps: int = ControllerConfig.ident_steps + 4 * STEPS_PER_DAY
    """Total steps, identification included (720 + 4 days x 144). A longer run extends the
    disturbance and noise realisation of a shorter one with the same seed."""
    horizon: int = ControllerConfig.tf
    """forecast rows; must equal the controller's tf"""
    timing: str = "lockstep"
    """lockstep | realtime"""
    seconds_per_step: float = 1.0
    """realtime: wall seconds per 10-minute step"""
    command_timeout: float = 10.0
    """lockstep: s to wait for heating_power before holding"""
    command_deadline: float = 0.0
    """realtime: s after a step is published by which its command must arrive; a later one is
    rejected as late and the step held; 0: the whole step (until the next tick)"""
    wait_for_controller: bool = True
    """wait before step 0 until the controller is matched"""
    wait_for_nodes: Tuple[str, ...] = ()
    """also wait until these nodes (e.g. [recorder]; /ns/name for one namespace) subscribe to
    every loop topic"""
    startup_timeout: float = 30.0
    """s to wait for the controller and wait_for_nodes"""
    startup_delay: float = 0.5
    """s after matching, for the remote ends of discovery"""
    ack_timeout: float = 60.0
    """s at the end to wait for every subscriber (recorder) to acknowledge"""
    qos_depth: int = wire.LOOP_QOS_DEPTH
    """history depth of the loop's publishers and subscription"""
    actuator_min: float = 0.0
    """W; the heater's lowest power: a command below it is rejected, never applied"""
    actuator_max: float = 600.0
    """W; the heater's highest power: a command above it is rejected, never applied"""
    controller_name: str = wire.CONTROLLER_NODE
    """the node (in the plant's namespace) whose commands are applied; empty: any publisher"""
    collision_check: bool = True
    """stop (exit 3) when another live node of this name publishes this plant's topics"""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.actuator_min) and math.isfinite(self.actuator_max)
                and self.actuator_min < self.actuator_max):
            raise ConfigError(f"actuator range [{self.actuator_min}, {self.actuator_max}] W: "
                              "expected finite actuator_min < actuator_max")
        if "/" in self.controller_name:
            raise ConfigError(f"controller_name={self.controller_name!r}: expected a node name "
                              "without namespace (the plant's own namespace is used)")
        if self.timing not in TIMINGS:
            raise ConfigError(f"timing={self.timing!r}: expected one of {', '.join(TIMINGS)}")
        for name in ("n_steps", "horizon", "qos_depth"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name}={getattr(self, name)}: expected an integer >= 1")
        _check_at_least(self, 0.0, "seconds_per_step", "command_timeout", unit=" s", strict=True)
        _check_at_least(self, 0.0, "startup_timeout", "startup_delay", "ack_timeout",
                        "command_deadline", unit=" s")
        if self.timing == "realtime" and self.command_deadline > self.seconds_per_step:
            raise ConfigError(f"command_deadline={self.command_deadline:g} s: expected at most "
                              f"seconds_per_step={self.seconds_per_step:g} s (a command is "
                              "applied at the next tick anyway; 0: the whole step)")
        bad = [n for n in self.wait_for_nodes if not isinstance(n, str)]
        if bad:
            raise ConfigError(f"wait_for_nodes entry {bad[0]!r}: expected node names (strings)")
        # An empty entry (as an empty -p list item gives) names no node.
        object.__setattr__(self, "wait_for_nodes", tuple(n for n in self.wait_for_nodes if n))


@dataclass(frozen=True)
class ControllerNodeParams:
    """Parameters of the controller node (deepc_ros/nodes/controller_node.py).

    ROS 2 --params-file format. The controller's fields are those of deepc_ros/config.py
    (ControllerConfig, ReferenceConfig, OsqpConfig), with the core's defaults.
    Changeable at run time: method, u_min, u_max and the methods' own parameters (reg_lam,
    reg_lam_cv, reg_cv_folds, reg_cv_rule, gddpc_beta2, gddpc_beta3). All others are read-only
    after start.
    """

    runtime_parameters: ClassVar[Tuple[str, ...]] = (
        ("method", "u_min", "u_max") + methods.method_params())
    # Declared writable only so that a change is rejected with a reason instead of "read-only".
    guarded_parameters: ClassVar[Tuple[str, ...]] = ("tini", "tf")
    ros_builtins: ClassVar[Dict[str, Tuple[object, str]]] = {
        "use_sim_time": (True, "the plant publishes /clock")}

    controller: ControllerConfig = field(default_factory=ControllerConfig, metadata=EMBED)
    """The predictive controller (its fields are top-level parameters)."""
    schedule: str = ""
    """e.g. "arx,op,bl,iv": one method per closed-loop day"""
    ident_bag: str = ""
    """a recorded bag: Hankel data from its identification phase"""
    qos_depth: int = wire.LOOP_QOS_DEPTH
    """history depth of publishers and subscriptions"""
    ack_timeout: float = 60.0
    """s on stop to wait for every subscriber (recorder) to acknowledge"""
    collision_check: bool = True
    """stop (exit 3) when another live node of this name publishes this controller's topics"""
    plant_name: str = wire.PLANT_NODE
    """the node (in the controller's namespace) whose /clock, measurements and forecasts are
    used, or several comma-separated (a gateway that relays the plant's measurements); empty:
    any publisher"""
    sample_timeout: float = 2.0
    """s a step waits, after its /clock, for a valid sample of its plant before substituting
    (keep it below the plant's command_timeout)"""
    autostart: bool = True
    """configure and activate at start; false: a managed node that waits unconfigured for its
    lifecycle transitions (`deepc-ros lifecycle /controller configure`)"""

    def __post_init__(self) -> None:
        # Parsed and checked once here; the node uses schedule_methods from then on.
        object.__setattr__(self, "_schedule", parse_schedule(self.schedule))
        if self.qos_depth < 1:
            raise ConfigError(f"qos_depth={self.qos_depth}: expected an integer >= 1")
        _check_at_least(self, 0.0, "ack_timeout", unit=" s")
        _check_at_least(self, 0.0, "sample_timeout", unit=" s", strict=True)
        if "/" in self.plant_name:
            raise ConfigError(f"plant_name={self.plant_name!r}: expected node names without "
                              "namespace (the controller's own namespace is used)")

    @property
    def plant_nodes(self) -> Tuple[str, ...]:
        """The names of ``plant_name`` (comma-separated), empty for no source check."""
        return tuple(n.strip() for n in self.plant_name.split(",") if n.strip())

    @property
    def schedule_methods(self) -> Tuple[str, ...]:
        """The schedule's methods, validated (empty: no schedule)."""
        return self._schedule  # type: ignore[attr-defined]


@dataclass(frozen=True)
class RecorderNodeParams:
    """Parameters of the recorder node (deepc_ros/nodes/recorder_node.py).

    ROS 2 --params-file format. `out` is given on the command line (run_demo.sh: --out DIR).
    """

    out: str = field(default="", metadata=NOT_IN_FILE)
    """bag folder to create; empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory"""
    topics: Tuple[str, ...] = ()
    """unset = every topic except /rosout, /parameter_events"""
    discovery_period: float = 0.2
    """s"""
    qos_depth: int = wire.RECORDER_QOS_DEPTH
    """per topic: a recorder this far behind loses the oldest samples"""
    chunk_size: int = 64 * 1024
    """bytes"""
    flush_interval: float = 1.0
    """s; a SIGKILL loses about this much"""
    metadata_interval: float = 2.0
    """s"""
    drain_timeout: float = 60.0
    """s; at stop, keep taking what had arrived before the signal until none is left, at most
    this long"""
    poll_period: float = 0.02
    """s between two reads of every topic's queue (taken in batches: no executor wake-up per
    message; doubling while nothing arrives, up to 8 x); 0: a callback per message"""
    collision_check: float = 5.0
    """s, at most, of discovery before the bag is created (a node's name can take over 2 s to be
    seen); another node of this name seen meanwhile: exit 3 at once (0: no check)"""

    def __post_init__(self) -> None:
        _check_at_least(self, 0.0, "discovery_period", "flush_interval", "drain_timeout", unit=" s",
                        strict=True)
        _check_at_least(self, 0.0, "metadata_interval", "collision_check", "poll_period",
                        unit=" s")
        for name in ("qos_depth", "chunk_size"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name}={getattr(self, name)}: expected an integer >= 1")
        bad = [t for t in self.topics if not isinstance(t, str)]
        if bad:
            raise ConfigError(f"topics entry {bad[0]!r}: expected topic names (strings)")
        object.__setattr__(self, "topics", tuple(t for t in self.topics if t))


def _parse_partitions(text: str) -> Tuple[Tuple[int, int], ...]:
    """``"1-2, 2-3"`` -> ((1, 2), (2, 3)) (1-based zone pairs; empty: none given)."""
    out = []
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            continue
        a, sep, b = item.partition("-")
        try:
            if not sep:
                raise ValueError
            out.append((int(a), int(b)))
        except ValueError:
            raise ConfigError(f"partitions={text!r}: entry {item!r} is not a pair of zone "
                              "numbers like 1-2") from None
    return tuple(out)


def _parse_apertures(text: str) -> Tuple[float, ...]:
    """``"1.0, 0.3"`` -> (1.0, 0.3)."""
    try:
        return tuple(float(a) for a in str(text).split(",") if a.strip())
    except ValueError:
        raise ConfigError(f"apertures={text!r}: expected numbers in [0, 1] like 1.0,0.3") from None


@dataclass(frozen=True)
class BuildingLayout:
    """Zones and partitions of the coupled building, shared by its nodes.

    See deepc_ros/sim/coupled.py.

    The building node and every zone's controller take the same values (the controllers read
    their neighbours from them).
    """

    zones: int = 4
    """number of zones (chain 2..16, four_room 4)"""
    topology: str = "chain"
    """chain | four_room; ignored when partitions are given"""
    partitions: str = ""
    """explicit partitions as 1-based zone pairs, e.g. "1-2,2-3,1-3"; empty: the topology's"""
    kappa: float = 0.3
    """partition conductance relative to the zone's UA (K_ij = kappa * UA), finite, >= 0"""

    def __post_init__(self) -> None:
        self.coupled()  # refuses a bad layout by name (CoupledConfig's checks)

    def coupled(self, **kwargs: Any) -> "CoupledConfig":
        """The :class:`~deepc_ros.sim.coupled.CoupledConfig` of this layout.

        Parameters
        ----------
        **kwargs
            Its other fields (``apertures``, ``plant``, ``references``).

        Returns
        -------
        CoupledConfig
            The building.

        Raises
        ------
        ConfigError
            For a topology naming a zone that does not exist, a bad zone count, a negative or
            non-finite kappa.
        """
        from deepc_ros.sim.coupled import CoupledConfig  # scipy only where a building is made

        if isinstance(self.kappa, bool) or not isinstance(self.kappa, (int, float)):
            raise ConfigError(f"kappa={self.kappa!r}: expected a finite coupling >= 0")
        return CoupledConfig(zones=self.zones, topology=self.topology,
                             partitions=_parse_partitions(self.partitions),
                             kappa=float(self.kappa), **kwargs)


@dataclass(frozen=True)
class BuildingNodeParams:
    """Parameters of the coupled building's node (deepc_ros/nodes/building_node.py).

    ROS 2 --params-file format. One node simulates the N thermally coupled zones
    (deepc_ros/sim/coupled.py) and publishes each zone's topics in the zone's namespace
    (/zone_01/...), in lockstep. The zones' fields are those of PlantConfig (size must be 1).
    All parameters are read-only after start.
    """

    plant: PlantConfig = field(default_factory=PlantConfig, metadata=EMBED)
    """The zones' scenario, weather and noise (zone i's noise seed: seed + i - 1)."""
    layout: BuildingLayout = field(default_factory=BuildingLayout, metadata=EMBED)
    """The zones and partitions (shared with the zones' controllers)."""
    apertures: str = "1.0,0.3"
    """solar aperture per zone (share of the measured radiation), taken in turn"""
    n_steps: int = ControllerConfig.ident_steps + 4 * STEPS_PER_DAY
    """total steps, identification included"""
    horizon: int = ControllerConfig.tf
    """forecast rows; must equal the controllers' tf"""
    command_timeout: float = 10.0
    """s to wait for every zone's heating_power before holding the missing ones"""
    wait_for_nodes: Tuple[str, ...] = ()
    """also wait until these nodes (e.g. [recorder]) subscribe to every zone's loop topics"""
    startup_timeout: float = 60.0
    """s to wait for the controllers and wait_for_nodes"""
    startup_delay: float = 0.5
    """s after matching, for the remote ends of discovery"""
    ack_timeout: float = 60.0
    """s at the end to wait for every subscriber (recorder) to acknowledge"""
    qos_depth: int = wire.LOOP_QOS_DEPTH
    """history depth of the loop's publishers and subscriptions"""
    actuator_min: float = 0.0
    """W; a command below it is rejected, never applied"""
    actuator_max: float = 600.0
    """W; a command above it is rejected, never applied"""
    controller_name: str = wire.CONTROLLER_NODE
    """the node in each zone's namespace whose commands are applied to that zone"""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.actuator_min) and math.isfinite(self.actuator_max)
                and self.actuator_min < self.actuator_max):
            raise ConfigError(f"actuator range [{self.actuator_min}, {self.actuator_max}] W: "
                              "expected finite actuator_min < actuator_max")
        if not self.controller_name or "/" in self.controller_name:
            raise ConfigError(f"controller_name={self.controller_name!r}: expected a node name "
                              "without namespace (each zone's namespace is used)")
        for name in ("n_steps", "horizon", "qos_depth"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name}={getattr(self, name)}: expected an integer >= 1")
        _check_at_least(self, 0.0, "command_timeout", unit=" s", strict=True)
        _check_at_least(self, 0.0, "startup_timeout", "startup_delay", "ack_timeout", unit=" s")
        object.__setattr__(self, "wait_for_nodes", tuple(n for n in self.wait_for_nodes if n))
        self.coupled()

    def coupled(self) -> "CoupledConfig":
        """The building these parameters describe (refuses a bad one by name).

        Returns
        -------
        CoupledConfig
            Layout, apertures and the zones' PlantConfig.
        """
        return self.layout.coupled(apertures=_parse_apertures(self.apertures), plant=self.plant)


@dataclass(frozen=True)
class ZoneControllerNodeParams:
    """Parameters of a zone's distributed controller (deepc_ros/nodes/zone_controller_node.py).

    ROS 2 --params-file format. One node per zone of the coupled building, in the zone's
    namespace; its neighbours' planned_output is the forecast of their temperatures. The
    controller's fields are those of deepc_ros/config.py (ControllerConfig); excitation_seed and
    reference.* are the zone's own (`deepc-ros zones --coupled` writes them per zone).
    Changeable at run time: method. All others are read-only after start.
    """

    runtime_parameters: ClassVar[Tuple[str, ...]] = ("method",)
    ros_builtins: ClassVar[Dict[str, Tuple[object, str]]] = {
        "use_sim_time": (True, "the building publishes each zone's clock")}

    controller: ControllerConfig = field(default_factory=ControllerConfig, metadata=EMBED)
    """The zone's predictive controller (its fields are top-level parameters)."""
    layout: BuildingLayout = field(default_factory=BuildingLayout, metadata=EMBED)
    """The zones and partitions (the building's): who the zone's neighbours are."""
    zone: int = 1
    """this controller's zone, 1..zones (its namespace is /zone_NN)"""
    plant_name: str = "/" + wire.BUILDING_NODE
    """the building node (fully qualified) whose clock, measurements and forecasts are used"""
    neighbour_controller: str = wire.CONTROLLER_NODE
    """the node in a neighbour's namespace whose planned_output is that neighbour's plan"""
    plan_timeout: float = 2.0
    """s a step waits for the neighbours' plans of the step before; then it runs with the
    older ones (counted late)"""
    qos_depth: int = wire.LOOP_QOS_DEPTH
    """history depth of publishers and subscriptions"""
    ack_timeout: float = 60.0
    """s on stop to wait for every subscriber (recorder) to acknowledge"""

    def __post_init__(self) -> None:
        if self.qos_depth < 1:
            raise ConfigError(f"qos_depth={self.qos_depth}: expected an integer >= 1")
        _check_at_least(self, 0.0, "ack_timeout", unit=" s")
        _check_at_least(self, 0.0, "plan_timeout", unit=" s", strict=True)
        if not self.plant_name.startswith("/"):
            raise ConfigError(f"plant_name={self.plant_name!r}: expected the building node's "
                              "fully qualified name, e.g. /building")
        if not self.neighbour_controller or "/" in self.neighbour_controller:
            raise ConfigError(f"neighbour_controller={self.neighbour_controller!r}: expected a "
                              "node name without namespace (each neighbour's namespace is used)")
        n = self.layout.zones
        if isinstance(self.zone, bool) or not isinstance(self.zone, int) or not 1 <= self.zone <= n:
            raise ConfigError(f"zone={self.zone!r}: expected a zone of the building, 1..{n}")
        if not self.layout.coupled().neighbours[self.zone - 1]:
            raise ConfigError(f"zone={self.zone}: it has no neighbour in this layout (partitions "
                              f"{self.layout.coupled().edges}): nothing to exchange")

    @property
    def neighbours(self) -> Tuple[int, ...]:
        """The zone's neighbours, 0-based."""
        return self.layout.coupled().neighbours[self.zone - 1]


#: The generated files of config/ and the class of each.
PARAMS_FILES: Dict[str, type] = {"plant.yaml": PlantNodeParams,
                                 "controller.yaml": ControllerNodeParams,
                                 "recorder.yaml": RecorderNodeParams,
                                 "coupled_building.yaml": BuildingNodeParams,
                                 "zone_controller.yaml": ZoneControllerNodeParams}


if __name__ == "__main__":
    sys.exit(main())
