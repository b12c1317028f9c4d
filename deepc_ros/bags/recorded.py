"""A recorded closed loop read back from a recorder bag, per step, without rclpy.

The recorder stores the loop's topics as CDR (docs/ros_nodes.md); this module decodes them with
``mcap_ros2`` (through :class:`deepc_ros.bags.bagfile.BagReader`) and lines them up by step k, using the
package's step convention: stamped messages carry t = k * 600 s and the package's own messages
(``deepc_ros_interfaces``) their step. Bags of the previous format (``std_msgs`` types: arrays
that name their first step in ``layout.dim[0].label == "steps_from_k=<k>"``, the status a JSON
object with ``k``) are read as well, topic by topic by the type the bag stores, into the same
:class:`RecordedRun` (a typed status becomes that JSON object's keys, :func:`deepc_ros.wire.status_dict`,
with ``y_plan`` from ``planned_output`` when the plans are read). It is the common
input of ``deepc-ros kpi``, ``deepc-ros evaluate`` and identification from a bag (the controller
node's ``ident_bag``, the study's ``--ident-bag``).

Only reading: nothing is ever written into the bag.
"""
from __future__ import annotations

import bisect
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

import numpy as np

from deepc_ros.bags.bagfile import BagError, BagReader, BagTruncatedWarning
from deepc_ros.wire import (FORECAST, HEATING_POWER, LEGACY_TOPIC_TYPES, PHASE_IDENTIFICATION,
                            PLANNED_OUTPUT, STATUS, STATUS_FALLBACK, STATUS_METHOD, STATUS_PHASE,
                            STATUS_REFERENCE, STATUS_SOLVE_MS, STATUS_STEP, STATUS_U,
                            ZONE_TEMPERATURE, ZONE_TEMPERATURE_TRUE, base_name, parse_step_label,
                            TOPIC_TYPES, status_dict, step_of_stamp_ns, zone_topic)
from deepc_ros.control.identification import IdentificationData, IdentificationError

__all__ = [
    "RecordedRun", "read_run", "identification_from_run", "identification_from_bag",
    "bag_namespaces", "finite_list", "write_json", "check_output_outside",
]

PathLike = Union[str, Path]


@dataclass
class RecordedRun:
    """The per-step series of one recorded run.

    Status fields are indexed like ``k`` (the steps the controller answered, ascending);
    the plant's measurements and forecasts are keyed by step.

    Attributes
    ----------
    path : Path
        The bag (folder or ``.mcap`` file) as given.
    truncated : bool
        The file ends early (a killed recorder); what follows is what its complete chunks held.
    message_count : int
        Messages read from the bag.
    topics : dict of str to str
        Role (status, zone_temperature, ...) -> topic name in the bag.
    k : numpy.ndarray
        The steps that have a controller status, ascending.
    status : list of dict
        The controller's status of each step of ``k`` (the previous format's JSON object, keys
        of deepc_ros.wire; from a typed bag :func:`deepc_ros.wire.status_dict`, plus ``y_plan``
        from ``planned_output`` when read with ``plans``).
    y_true, y_measured : dict of int to float
        Step -> true and measured zone temperature [degC].
    forecast : dict of int to numpy.ndarray
        Step -> the forecast published at that step (steps x (ambient, solar)); read only
        when asked for.
    held : dict of int to bool
        Plant step -> held (no timely command).
    notes : list of str
        What the reader noticed (a truncated file), for the user.
    """

    path: Path
    truncated: bool
    message_count: int
    topics: Dict[str, str]  # role (status, zone_temperature, ...) -> topic name in the bag
    k: np.ndarray
    status: List[Dict[str, Any]]
    y_true: Dict[int, float]
    y_measured: Dict[int, float]
    forecast: Dict[int, np.ndarray] = field(default_factory=dict)
    held: Dict[int, bool] = field(default_factory=dict)  # plant step -> held (no timely command)
    notes: List[str] = field(default_factory=list)

    # -- status fields as arrays ------------------------------------------------------------
    def _field(self, name: str, dtype: Any = float) -> np.ndarray:
        return np.array([s.get(name) for s in self.status], dtype=dtype)

    @property
    def phase(self) -> List[str]:
        return [str(s.get(STATUS_PHASE, "")) for s in self.status]

    @property
    def method(self) -> List[str]:
        return [str(s.get(STATUS_METHOD, "")) for s in self.status]

    @property
    def u(self) -> np.ndarray:
        return self._field(STATUS_U)

    @property
    def reference(self) -> np.ndarray:
        return self._field(STATUS_REFERENCE)

    @property
    def solve_ms(self) -> np.ndarray:
        return self._field(STATUS_SOLVE_MS)

    @property
    def fallback(self) -> np.ndarray:
        return np.array([bool(s.get(STATUS_FALLBACK, False)) for s in self.status])

    @property
    def plant_steps(self) -> List[int]:
        return sorted(self.y_measured)

    def series(self, values: Dict[int, float]) -> np.ndarray:
        """A by-step mapping as an array aligned with ``k`` (NaN where a step is missing).

        Parameters
        ----------
        values : dict of int to float
            E.g. :attr:`y_true` or :attr:`y_measured`.

        Returns
        -------
        numpy.ndarray
            One float per step of ``k``.
        """
        return np.array([values.get(int(k), np.nan) for k in self.k], dtype=float)

    def complete(self) -> np.ndarray:
        """Mask over ``k``: steps that have a status and both zone temperatures.

        Returns
        -------
        numpy.ndarray
            Boolean, one per step of ``k``.
        """
        return np.array([int(k) in self.y_true and int(k) in self.y_measured for k in self.k],
                        dtype=bool)


def _find_topic(reader: BagReader, name: str, namespace: Optional[str]) -> Optional[str]:
    if namespace is not None:
        wanted = zone_topic(name, namespace)
        return wanted if wanted in reader.topics else None
    matches = [t for t in reader.topics if base_name(t) == name]
    if len(matches) > 1:
        raise BagError(f"{reader.path}: several {name} topics ({', '.join(sorted(matches))}); "
                       "choose one run with its namespace")
    return matches[0] if matches else None


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def read_run(path: PathLike, *, need: Sequence[str] = (STATUS, ZONE_TEMPERATURE_TRUE,
                                                       ZONE_TEMPERATURE),
             forecasts: bool = False, namespace: Optional[str] = None,
             plans: bool = False) -> RecordedRun:
    """Read a recorder bag (folder or bare ``.mcap``) into a :class:`RecordedRun`.

    ``need`` names the topics (base names) without which the bag cannot serve; a bag without
    them raises :class:`BagError` naming the file and listing what it holds. A truncated file
    (a killed recorder) is read as far as its complete chunks go: ``truncated`` is set and a
    :class:`BagTruncatedWarning` says how many complete steps were recovered.

    Parameters
    ----------
    path : str or Path
        The bag folder or ``.mcap`` file.
    need : sequence of str
        Base names of the topics the caller cannot do without.
    forecasts : bool
        Also read the forecasts (and require the ``forecast`` topic).
    plans : bool
        Also read the planned outputs of a typed bag into each status' ``y_plan`` (the
        previous format's JSON status holds them already).
    namespace : str or None
        The zone's namespace (e.g. ``/zone_02``); None: the bag's only loop, wherever it is.

    Returns
    -------
    RecordedRun
        The run, lined up by step.

    Raises
    ------
    BagError
        If the bag cannot be read, lacks a needed topic, holds several loops without a
        ``namespace``, or holds messages that are not the package's (a status without ``k``,
        a step twice, a stamp off the step grid, an array without a step label).
    """
    reader = BagReader(path, warn=False)  # our own warning below counts steps, not messages
    roles: Dict[str, str] = {}
    wanted = set(need) | {STATUS, ZONE_TEMPERATURE, ZONE_TEMPERATURE_TRUE, HEATING_POWER}
    if forecasts:
        wanted.add(FORECAST)
    if plans:
        wanted.add(PLANNED_OUTPUT)
    for role in sorted(wanted):
        topic = _find_topic(reader, role, namespace)
        if topic is not None:
            roles[role] = topic
    missing = [n for n in need if n not in roles]
    if forecasts and FORECAST not in roles:
        missing.append(FORECAST)
    if missing:
        held = ", ".join(sorted(reader.topics)) or "no topics"
        where = f" in namespace {namespace}" if namespace is not None else ""
        raise BagError(f"{reader.path}: not a deepc_ros closed-loop bag: no "
                       f"{' / '.join(missing)} topic{where} (it holds {held})")

    by_topic = {topic: role for role, topic in roles.items()}
    # The previous format, topic by topic: a std_msgs type where the typed one is now.
    legacy = {topic for topic, role in by_topic.items()
              if reader.topics[topic].type == LEGACY_TOPIC_TYPES[role]
              and LEGACY_TOPIC_TYPES[role] != TOPIC_TYPES[role]}
    y_plans: Dict[int, List[float]] = {}
    status: Dict[int, Dict[str, Any]] = {}
    status_pub: Dict[int, int] = {}
    y_true: Dict[int, float] = {}
    y_meas: Dict[int, float] = {}
    meas_pub: Dict[int, int] = {}
    fc: Dict[int, np.ndarray] = {}
    command_pub: List[int] = []
    try:
        for message, msg in reader.iter_decoded(list(by_topic)):
            role = by_topic[message.topic]
            if role == STATUS:
                try:
                    s = json.loads(msg.data) if message.topic in legacy else status_dict(msg)
                    k = int(s[STATUS_STEP])
                except (ValueError, KeyError, TypeError) as exc:
                    raise BagError(f"{reader.path}: {message.topic} message at log time "
                                   f"{message.log_time_ns} is not a controller status: "
                                   f"{exc}") from None
                if k in status:
                    raise BagError(f"{reader.path}: {message.topic} holds step {k} twice "
                                   "(two runs in one bag?)")
                status[k] = s
                status_pub[k] = message.publish_time_ns
            elif role in (ZONE_TEMPERATURE, ZONE_TEMPERATURE_TRUE):
                k = step_of_stamp_ns(_stamp_ns(msg))
                if k is None:
                    raise BagError(f"{reader.path}: {message.topic} stamp {_stamp_ns(msg)} ns "
                                   "is not on the 600 s step grid")
                if role == ZONE_TEMPERATURE:
                    y_meas[k] = float(msg.temperature)
                    meas_pub[k] = message.publish_time_ns
                else:
                    y_true[k] = float(msg.temperature)
            elif role == FORECAST and message.topic not in legacy:
                fc[int(msg.first_step)] = np.column_stack(
                    (np.asarray(msg.ambient_degc, dtype=float),
                     np.asarray(msg.solar_w_m2, dtype=float)))
            elif role == PLANNED_OUTPUT and message.topic not in legacy:
                # (the previous format's JSON status holds the plans already)
                k = step_of_stamp_ns(_stamp_ns(msg))
                if k is None:
                    raise BagError(f"{reader.path}: {message.topic} stamp {_stamp_ns(msg)} ns "
                                   "is not on the 600 s step grid")
                y_plans[k] = list(msg.values)
            elif role == FORECAST:
                dims = msg.layout.dim
                first = parse_step_label(dims[0].label) if len(dims) == 2 else None
                if first is None:
                    raise BagError(f"{reader.path}: {message.topic} layout does not name its "
                                   "step (dim[0].label steps_from_k=<k>, two dims)")
                fc[first] = np.asarray(msg.data, dtype=float).reshape(
                    int(dims[0].size), int(dims[1].size))
            elif role == HEATING_POWER:
                command_pub.append(message.publish_time_ns)
    except BagError:
        raise
    except Exception as exc:  # a decoder failure means the schema or the data are not ours
        raise BagError(f"{reader.path}: cannot decode the recorded messages: {exc}") from exc

    for k, values in y_plans.items():
        if k in status:
            status[k].setdefault("y_plan", values)
    ks = np.array(sorted(status), dtype=int)
    run = RecordedRun(path=Path(path), truncated=reader.truncated,
                      message_count=reader.message_count, topics=roles, k=ks,
                      status=[status[int(k)] for k in ks], y_true=y_true, y_measured=y_meas,
                      forecast=fc)
    run.held = _held_steps(meas_pub, status_pub, sorted(command_pub),
                           have_commands=HEATING_POWER in roles, truncated=reader.truncated)
    if reader.truncated:
        done = run.k[run.complete()]
        span = f" (k {done[0]}..{done[-1]})" if done.size else ""
        cut = ", ".join(str(p) for p in reader.files)
        note = (f"{cut}: file ends early (recorder killed?); recovered {done.size} complete "
                f"steps{span} from {reader.message_count} messages in complete chunks")
        run.notes.append(note)
        warnings.warn(BagTruncatedWarning(note), stacklevel=2)
    return run


def _held_steps(meas_pub: Dict[int, int], status_pub: Dict[int, int], command_pub: List[int],
                have_commands: bool, truncated: bool) -> Dict[int, bool]:
    """Per plant step: True if its command did not reach the plant before the plant's next step.

    The plant publishes step k+1 only after it applied a command to step k (or held the last
    input after its timeout), so by the DDS source timestamps (the bags' publish times, one host
    clock) a step is held when the controller never answered it or its ``heating_power``, which
    the controller publishes just before its status, came after the plant's step k+1.
    """
    held: Dict[int, bool] = {}
    last_answered = max(status_pub, default=-1)
    for k in sorted(meas_pub):
        nxt = meas_pub.get(k + 1)
        if k not in status_pub:
            # In a truncated file, answers after the last recovered one may just be lost.
            if not truncated or k < last_answered:
                held[k] = True
            continue
        if nxt is None or not have_commands:
            held[k] = False
            continue
        j = bisect.bisect_right(command_pub, status_pub[k]) - 1  # its command, just before
        held[k] = j < 0 or command_pub[j] > nxt
    return held


def identification_from_run(run: RecordedRun) -> IdentificationData:
    """The identification experiment of a recorded run, exactly as the controller logged it.

    u_t from the status of each identification step, w_t = the first row of that step's
    forecast (what ``ClosedLoopController.step`` stores), y_t the measured zone temperature,
    plus y_T of the first step after the experiment (see :class:`IdentificationData`). With it,
    the Hankel matrices of eq. Hu / extH are the ones the online controller built.

    Parameters
    ----------
    run : RecordedRun
        A run read with its forecasts (``read_run(..., forecasts=True)``).

    Returns
    -------
    IdentificationData
        u, w and y of the experiment (y one sample longer).

    Raises
    ------
    BagError
        If the run has no identification phase, the phase has gaps, a step lacks its
        measurement or forecast, or the data are unusable (IdentificationError's message).
    """
    ident = [(int(k), s) for k, s in zip(run.k, run.status) if s.get(STATUS_PHASE) == PHASE_IDENTIFICATION]
    if not ident:
        raise BagError(f"{run.path}: no identification phase recorded (status phase "
                       "'identification'); record a run that identifies, or pass its bag")
    steps = [k for k, _ in ident]
    k0, k_end = steps[0], steps[-1] + 1
    gaps = sorted(set(range(k0, k_end)) - set(steps))
    if gaps:
        raise BagError(f"{run.path}: identification phase k {k0}..{k_end - 1} is incomplete: "
                       f"no status for {len(gaps)} steps (first {gaps[:5]})")
    missing_y = [k for k in range(k0, k_end + 1) if k not in run.y_measured]
    missing_w = [k for k in range(k0, k_end) if k not in run.forecast]
    if missing_y or missing_w:
        what = []
        if missing_y:
            what.append(f"zone_temperature of steps {missing_y[:5]}")
        if missing_w:
            what.append(f"forecast of steps {missing_w[:5]}")
        hint = (" (the measurement of the first step after identification is needed too)"
                if missing_y == [k_end] else "")
        raise BagError(f"{run.path}: identification phase k {k0}..{k_end - 1} lacks "
                       f"{' and '.join(what)}{hint}")
    u = np.array([float(s[STATUS_U]) for _, s in ident])
    w = np.array([run.forecast[k][0] for k in range(k0, k_end)], dtype=float)
    y = np.array([run.y_measured[k] for k in range(k0, k_end + 1)], dtype=float)
    try:
        return IdentificationData(u, w, y)
    except IdentificationError as exc:
        raise BagError(f"{run.path}: identification data: {exc}") from None


def bag_namespaces(path: PathLike) -> List[str]:
    """The namespaces that hold a controller ``status`` topic (``/`` for the root), sorted:
    one per zone of a multi-zone bag (deepc_ros/zones.py).

    Parameters
    ----------
    path : str or Path
        The bag folder or ``.mcap`` file.

    Returns
    -------
    list of str
        E.g. ``["/"]`` or ``["/zone_01", "/zone_02"]``; empty without a status topic.
    """
    reader = BagReader(path, warn=False)
    return sorted({t[: -len("/" + STATUS)] or "/" for t in reader.topics
                   if base_name(t) == STATUS})


def identification_from_bag(path: PathLike, namespace: Optional[str] = None
                            ) -> IdentificationData:
    """:func:`identification_from_run` of the bag at ``path`` (see :func:`read_run`).

    Parameters
    ----------
    path : str or Path
        The bag folder or ``.mcap`` file.
    namespace : str or None
        The zone's namespace; None: the bag's only loop.

    Returns
    -------
    IdentificationData
        The identification experiment as the controller logged it.

    Raises
    ------
    BagError
        As :func:`read_run` and :func:`identification_from_run`.
    """
    run = read_run(path, need=(STATUS, ZONE_TEMPERATURE), forecasts=True, namespace=namespace)
    return identification_from_run(run)


def finite_list(values: Iterable[Any]) -> np.ndarray:
    """A JSON list with nulls (the status' NaN) as a float array.

    Parameters
    ----------
    values : iterable
        Numbers or None.

    Returns
    -------
    numpy.ndarray
        Float array, NaN for None.
    """
    return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


def json_safe(obj: Any) -> Any:
    """Replace NaN/inf by None and numpy scalars by Python ones, recursively (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [json_safe(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: PathLike, doc: Any) -> Path:
    """Write ``doc`` as strict JSON (:func:`json_safe`), parents created; returns the path.

    Parameters
    ----------
    path : str or Path
        The file written.
    doc : Any
        Dicts, lists, numbers (numpy's too; NaN and infinities become null), strings.

    Returns
    -------
    Path
        ``path``.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(json_safe(doc), indent=2) + "\n")
    return out


def check_output_outside(output: PathLike, bags: Sequence[PathLike], what: str) -> None:
    """Refuse an output path inside an input bag: nothing is ever written into a bag.

    Parameters
    ----------
    output : str or Path
        The file or folder about to be written.
    bags : sequence of str or Path
        The input bags (folders or ``.mcap`` files).
    what : str
        What would be written (for the message), e.g. ``the JSON file``.

    Raises
    ------
    BagError
        If ``output`` is an input bag's file, its folder, or inside that folder.
    """
    out = Path(output).resolve()
    for bag in bags:
        b = Path(bag).resolve()
        if b.is_dir():
            folder: Optional[Path] = b
        elif (b.parent / "metadata.yaml").is_file():
            folder = b.parent  # the .mcap file of a bag folder
        else:
            folder = None  # a bare .mcap file: only the file itself
        if out == b or (folder is not None and (out == folder or folder in out.parents)):
            raise BagError(f"{output}: {what} would be written into the input bag {bag}; "
                           "choose a path outside it")
