# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A recorded closed loop read back from a recorder bag, per step, without rclpy.

The recorder stores the loop's topics as CDR (docs/ros_nodes.md); this module decodes them with
``mcap_ros2`` (through :class:`deepc_ros.bags.bagfile.BagReader`) and lines them up by step k, using
the package's step convention: stamped messages carry t = k * 600 s and the package's own messages
(``deepc_ros_interfaces``) their step. Bags of the previous format (``std_msgs`` types: arrays that
name their first step in ``layout.dim[0].label == "steps_from_k=<k>"``, the status a JSON object
with ``k``) are read as well, topic by topic by the type the bag stores, into the same
:class:`RecordedRun` (a typed status becomes that JSON object's keys,
:func:`deepc_ros.ros.wire.status_dict`, with ``y_plan`` from ``planned_output`` when the plans are
read). It is the common input of ``deepc-ros kpi``, ``deepc-ros evaluate`` and identification from a
bag (the controller node's ``ident_bag``, the study's ``--ident-bag``).

Held steps (the plant held its last input: no timely command) come from the plant's own record
where the bag has it (``applied_input``, one AppliedInput per step), so they are the plant's
count; bags without that topic (recorded before it, or with a topic list that left it out) have
them inferred from the publish times (:func:`_held_steps`).

Only reading: nothing is ever written into the bag.
"""
from __future__ import annotations

import bisect
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from deepc_ros.bags.bagfile import BagError, BagMessage, BagReader, BagTruncatedWarning
from deepc_ros.control.faults import (ACCEPTED, AHEAD, DUPLICATE, MAX_AHEAD, NOT_FINITE, OFF_GRID,
                                      OUT_OF_RANGE, REPLACES, WRONG_SHAPE, Problem, StepAdmission,
                                      forecast_of_message, forecast_problem, temperature_problem)
from deepc_ros.control.identification import IdentificationData, IdentificationError
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.jsonio import json_safe, write_json  # noqa: F401 (the bag tools' writer)
from deepc_ros.ros.wire import (
    APPLIED_COMMAND,
    APPLIED_INPUT,
    APPLIED_REASONS,
    BUILDING_NODE,
    CLOCK,
    CONTROLLER_NODE,
    FORECAST,
    HEATING_POWER,
    LEGACY_TOPIC_TYPES,
    PHASE_IDENTIFICATION,
    PLANNED_OUTPUT,
    PLANT_NODE,
    PLANT_TOPICS,
    RUN_TOPICS,
    STATUS,
    STATUS_FALLBACK,
    STATUS_METHOD,
    STATUS_PHASE,
    STATUS_REFERENCE,
    STATUS_SOLVE_MS,
    STATUS_STEP,
    STATUS_U,
    TOPIC_TYPES,
    WEATHER_SOURCE,
    ZONE_TEMPERATURE,
    ZONE_TEMPERATURE_TRUE,
    base_name,
    parse_step_label,
    status_dict,
    step_of_stamp_ns,
    zone_topic,
)

__all__ = [
    "RecordedRun", "read_run", "identification_from_run", "identification_from_bag",
    "bag_namespaces", "add_loop_node_arguments", "finite_list", "write_json",
    "check_output_outside", "skipped_text",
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
        of deepc_ros.ros.wire; from a typed bag :func:`deepc_ros.ros.wire.status_dict`, plus
        ``y_plan``
        from ``planned_output`` when read with ``plans``).
    y_true, y_measured : dict of int to float
        Step -> true and measured zone temperature [degC].
    forecast : dict of int to numpy.ndarray
        Step -> the forecast published at that step (steps x (ambient, solar)); read only
        when asked for.
    held : dict of int to bool
        Plant step -> held (no timely command): the plant's own record (``applied_input``)
        where the bag has one for the step, else inferred from the publish times.
    held_from : str
        Where ``held`` came from: ``applied_input`` (the bag has the plant's records) or
        ``publish_times`` (it has none: inferred).
    applied : dict of int to float
        Step -> the power the plant applied over it [W], from ``applied_input`` (empty
        without that topic).
    notes : list of str
        What the reader noticed (a truncated file), for the user.
    skipped : dict of str to dict of str to int
        Topic -> reason -> messages the reader did not use because they do not belong to the
        controller's loop, by the controller's own rules (see :func:`read_run`): off_grid,
        not_finite, out_of_range, wrong_shape, not_a_number, duplicate, out_of_order, ahead,
        foreign (a command that is not the one its status names; an applied input that
        contradicts the loop), unknown_reason (an applied input whose reason and held flag are
        not the plant's), wrong_type, undecodable, not_a_status.
    weather_source : dict or None
        The plant's latched ``weather_source`` (``file``, ``sha256``, ``start``, ``scenario``,
        ``step_s``); None when the plant ran on the generated weather (or the bag predates it).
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
    held_from: str = "publish_times"  # or "applied_input": the plant's own record
    applied: Dict[int, float] = field(default_factory=dict)  # step -> W, from applied_input
    notes: List[str] = field(default_factory=list)
    skipped: Dict[str, Dict[str, int]] = field(default_factory=dict)
    weather_source: Optional[Dict[str, Any]] = None  # the plant's weather file, if it had one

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
             plans: bool = False, config: Optional[ControllerConfig] = None,
             plant_name: str = PLANT_NODE,
             controller_name: str = CONTROLLER_NODE) -> RecordedRun:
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
    config : ControllerConfig or None
        The run's controller parameters whose fault rules apply (temperature_min/max,
        ambient/solar ranges); None: the core's defaults.
    plant_name, controller_name : str
        The loop's nodes (the controller's ``plant_name``, the plant's ``controller_name``),
        in the namespace of the loop's topics: in a bag that records who published each message,
        only theirs are used (see Notes).

    Returns
    -------
    RecordedRun
        The run, lined up by step, with what was skipped in ``skipped``.

    Raises
    ------
    BagError
        If the bag cannot be read, lacks a needed topic, holds several loops without a
        ``namespace``, or its status topic holds no usable status at all.

    Notes
    -----
    Messages that do not belong never make the bag unreadable: each topic's messages are fed, in
    receive (log-time) order, through the controller's own acceptance rule
    (:func:`deepc_ros.control.faults.admission`, via
    :class:`~deepc_ros.control.faults.StepAdmission`; the values checked by ``temperature_problem``
    / ``forecast_problem`` / ``forecast_of_message`` with ``config``'s ranges): per step the first
    valid message is used; a rejected one (off the step grid, not finite, outside the physical
    range, wrong length) leaves the step without a sample unless a valid one follows; duplicates,
    messages for a step the controller had already answered (by the publish times: one host clock)
    and messages more than ``MAX_AHEAD`` steps ahead of the plant's /clock are skipped. Forecasts
    are expected with the length most of them have (the plant's tf). Statuses: the first valid one
    per step (stamp on its step, ``u`` finite and inside [0, ``u_hardware_max``]). Commands: the
    HeatingCommand whose step and power equal that step's status, else the first valid one for the
    step; the others are ``foreign``. Applied inputs (the plant's record of each step; they give
    ``held``): stamped on their step, ``power_w`` finite and inside [0, ``u_hardware_max``], a known
    reason that agrees with ``held``, not for a step the plant's /clock had not shown yet
    (``ahead``); per step the first one that fits the loop (not held: the power of the step's
    status; held: the power applied to the step before), else the first; the others are ``foreign``
    if they do not fit, else ``duplicate``. Messages of another type than the topic's, or that do
    not decode, are skipped too.

    Who published: where the bag records each message's publisher (the recorder's channel per
    publisher, :attr:`~deepc_ros.bags.bagfile.BagMessage.publisher`), the plant's topics are read
    only from the node ``<namespace>/<plant_name>`` (in a zone of a coupled building, whose one
    node publishes every zone's plant topics: ``/building``) and the controller's from
    ``<namespace>/<controller_name>``, as the controller and the plant use only each other's
    messages; every other publisher's messages are skipped as ``foreign`` (those of a publisher
    the recorder never saw named too), so foreign traffic on the wire does not change a figure.
    A topic none of whose messages comes from the expected node (other node names, or a bag
    that does not record publishers) is read from every publisher, with a note where publishers
    are recorded: a plausible foreign message that comes *before* the loop's own is then taken.
    """
    reader = BagReader(path, warn=False)  # our own warning below counts steps, not messages
    roles: Dict[str, str] = {}
    wanted = set(need) | {STATUS, ZONE_TEMPERATURE, ZONE_TEMPERATURE_TRUE, HEATING_POWER,
                          WEATHER_SOURCE, APPLIED_INPUT}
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
    clock_topic = _find_clock(reader, namespace)
    if clock_topic is not None:
        by_topic[clock_topic] = CLOCK
    # The previous format, topic by topic: a std_msgs type where the typed one is now.
    legacy = {topic for topic, role in by_topic.items()
              if reader.topics[topic].type == LEGACY_TOPIC_TYPES.get(role)
              and LEGACY_TOPIC_TYPES[role] != TOPIC_TYPES[role]}
    skipped: Dict[str, Dict[str, int]] = {}
    notes: List[str] = []
    received = _received_by_role(reader, by_topic, skipped,
                                 _loop_publishers(by_topic, plant_name, controller_name), notes)
    cfg = config if config is not None else ControllerConfig()
    filters: Dict[str, StepAdmission] = {}

    def admit(role: str) -> StepAdmission:
        f = filters[role] = StepAdmission(MAX_AHEAD)
        return f

    # The plant's step when a message was published (the DDS source times: one host clock):
    # what /clock said last, or one past the last step the controller had answered.
    clock_pub = sorted((pub, k) for _, pub, k in
                       ((lt, pub, _clock_step(msg)) for lt, pub, msg in received.get(CLOCK, []))
                       if k is not None)
    clock_t = [t for t, _ in clock_pub]

    def clock_at(pub: int) -> Optional[int]:
        i = bisect.bisect_right(clock_t, pub) - 1
        return clock_pub[i][1] if i >= 0 else None

    # -- the controller's status: the first valid one per step (statuses in log-time order)
    stat = admit(STATUS)
    status_pub: Dict[int, int] = {}
    for _, pub, msg in received.get(STATUS, []):
        try:
            s = json.loads(msg.data) if roles.get(STATUS) in legacy else status_dict(msg)
            k = int(s[STATUS_STEP])
        except (ValueError, KeyError, TypeError, AttributeError):
            stat.skip("not_a_status")
            continue
        problem = _status_problem(s, msg, roles.get(STATUS) in legacy, cfg)
        if stat.offer(k, s, problem, clock_k=clock_at(pub)) in (ACCEPTED, REPLACES):
            status_pub[k] = pub
    status: Dict[int, Dict[str, Any]] = stat.used()  # type: ignore[assignment]
    answered = sorted((t, k) for k, t in status_pub.items())
    answered_t = [t for t, _ in answered]
    answered_max = list(np.maximum.accumulate([k for _, k in answered])) if answered else []

    def last_run_at(pub: int) -> int:
        i = bisect.bisect_left(answered_t, pub) - 1  # answered before this was published
        return int(answered_max[i]) if i >= 0 else -1

    def plant_step_at(pub: int) -> Optional[int]:
        c, last = clock_at(pub), last_run_at(pub)
        if c is None and last < 0:
            return None
        return max(c if c is not None else -1, last + 1)

    # -- measurements, forecasts, plans: the controller's rule (faults.admission), per topic
    lo, hi = cfg.temperature_min, cfg.temperature_max
    meas_pub: Dict[int, int] = {}
    for role in (ZONE_TEMPERATURE, ZONE_TEMPERATURE_TRUE):
        f = admit(role)
        for _, pub, msg in received.get(role, []):
            k = step_of_stamp_ns(_stamp_ns(msg))
            problem = (Problem("its stamp is not on the 600 s step grid", OFF_GRID) if k is None
                       else temperature_problem(msg.temperature, lo, hi))
            verdict = f.offer(k, None if problem else float(msg.temperature), problem,
                              last_run=last_run_at(pub), clock_k=plant_step_at(pub))
            if role == ZONE_TEMPERATURE and verdict in (ACCEPTED, REPLACES):
                meas_pub[k] = pub  # type: ignore[index]
    y_meas: Dict[int, float] = filters[ZONE_TEMPERATURE].used()  # type: ignore[assignment]
    y_true: Dict[int, float] = filters[ZONE_TEMPERATURE_TRUE].used()  # type: ignore[assignment]

    fc: Dict[int, np.ndarray] = {}
    if FORECAST in roles:
        f = admit(FORECAST)
        is_legacy = roles[FORECAST] in legacy
        msgs = received.get(FORECAST, [])
        tf = _forecast_rows(msgs, is_legacy)
        ranges = {"ambient_range": (cfg.ambient_min, cfg.ambient_max),
                  "solar_range": (cfg.solar_min, cfg.solar_max)}
        for _, pub, msg in msgs:
            k, data, problem = (_legacy_forecast(msg, tf) if is_legacy
                                else forecast_of_message(msg, tf))
            if problem is None and data is not None:
                problem = forecast_problem(data, tf, **ranges)
            f.offer(k, data, problem, last_run=last_run_at(pub), clock_k=plant_step_at(pub))
        fc = f.used()  # type: ignore[assignment]

    if PLANNED_OUTPUT in roles and roles[PLANNED_OUTPUT] not in legacy:
        # (the previous format's JSON status holds the plans already)
        f = admit(PLANNED_OUTPUT)
        for _, pub, msg in received.get(PLANNED_OUTPUT, []):
            k = step_of_stamp_ns(_stamp_ns(msg))
            f.offer(k, list(msg.values),
                    Problem("its stamp is not on the 600 s step grid", OFF_GRID) if k is None
                    else None, clock_k=plant_step_at(pub))
        for k, values in f.used().items():
            if k in status:
                status[k].setdefault("y_plan", values)

    # -- the controller's command of each step: the one its status names (step and power)
    command_pub: Optional[List[int]] = None
    command_at: Optional[Dict[int, int]] = None
    if HEATING_POWER in roles:
        if roles[HEATING_POWER] in legacy:  # no step: the one just before the status
            command_pub = sorted(pub for _, pub, _ in received.get(HEATING_POWER, []))
        else:
            f = admit(HEATING_POWER)
            command_at = _own_commands(received.get(HEATING_POWER, []), status, f)

    # -- what the plant applied (its own record of held steps), where the bag has it
    applied: Optional[Dict[int, Any]] = None
    if APPLIED_INPUT in roles:
        applied = _applied_inputs(received.get(APPLIED_INPUT, []), status, clock_at,
                                  admit(APPLIED_INPUT), cfg)

    for role, f in filters.items():
        if f.skipped and role in by_topic.values():
            topic = clock_topic if role == CLOCK else roles[role]
            merged = skipped.setdefault(topic, {})
            for reason, n in f.skipped.items():
                merged[reason] = merged.get(reason, 0) + n
    if STATUS in need and not status and received.get(STATUS):
        raise BagError(f"{reader.path}: no usable controller status in "
                       f"{roles[STATUS]}: every one of its {len(received[STATUS])} messages was "
                       f"skipped ({_skipped_text(skipped.get(roles[STATUS], {}))}); there is no "
                       "closed loop to read")
    ks = np.array(sorted(status), dtype=int)
    run = RecordedRun(path=Path(path), truncated=reader.truncated,
                      message_count=reader.message_count, topics=roles, k=ks,
                      status=[status[int(k)] for k in ks], y_true=y_true, y_measured=y_meas,
                      forecast=fc, skipped=skipped, notes=notes,
                      weather_source=_weather_source(received.get(WEATHER_SOURCE, [])))
    run.held = _held_steps(meas_pub, status_pub, command_pub or [],
                           have_commands=HEATING_POWER in roles, truncated=reader.truncated,
                           command_at=command_at)
    if applied is not None:
        # The plant's own record decides; a step without one (lost, or cut off with a killed
        # recorder's last chunk) keeps the inference.
        run.held_from = "applied_input"
        run.held.update({k: held for k, (_, held) in applied.items()})
        run.applied = {k: power for k, (power, _) in applied.items()}
    if reader.truncated:
        done = run.k[run.complete()]
        span = f" (k {done[0]}..{done[-1]})" if done.size else ""
        cut = ", ".join(str(p) for p in reader.files)
        note = (f"{cut}: file ends early (recorder killed?); recovered {done.size} complete "
                f"steps{span} from {reader.message_count} messages in complete chunks")
        run.notes.append(note)
        warnings.warn(BagTruncatedWarning(note), stacklevel=2)
    return run


def _find_clock(reader: BagReader, namespace: Optional[str]) -> Optional[str]:
    """The loop's /clock topic (``<namespace>/clock`` in a zone), or None."""
    if namespace is not None:
        wanted = zone_topic(CLOCK, namespace)
        return wanted if wanted in reader.topics else None
    matches = [t for t in reader.topics if base_name(t) == base_name(CLOCK)]
    return matches[0] if len(matches) == 1 else None


def add_loop_node_arguments(parser: Any) -> None:
    """The ``--plant-name`` and ``--controller-name`` options of the bag tools (:func:`read_run`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The tool's parser.
    """
    parser.add_argument("--plant-name", default=PLANT_NODE, metavar="NODE",
                        help="the loop's plant node (the controller's plant_name); only its "
                             f"messages are read where the bag names publishers (default "
                             f"{PLANT_NODE})")
    parser.add_argument("--controller-name", default=CONTROLLER_NODE, metavar="NODE",
                        help="the loop's controller node (the plant's controller_name; default "
                             f"{CONTROLLER_NODE})")


def _loop_publishers(by_topic: Dict[str, str], plant_name: str,
                     controller_name: str) -> Dict[str, Tuple[str, ...]]:
    """Topic -> the fully qualified nodes that may publish it in the loop.

    The controller's topics: ``controller_name`` in the topic's namespace. The plant's: the
    node ``plant_name`` in the topic's namespace, or a fully qualified ``plant_name`` as it is;
    in a zone's namespace also the coupled building's one node (``/building``,
    :mod:`deepc_ros.nodes.building_node`), which publishes every zone's plant topics.
    """
    plant_roles = {base_name(t) for t in PLANT_TOPICS + RUN_TOPICS}
    out = {}
    for topic, role in by_topic.items():
        ns = topic.rsplit("/", 1)[0]
        if base_name(role) in plant_roles:
            if not plant_name:
                continue
            names = [plant_name if plant_name.startswith("/") else f"{ns}/{plant_name}"]
            if ns and plant_name == PLANT_NODE:
                names.append("/" + BUILDING_NODE)
            out[topic] = tuple(names)
        elif controller_name:
            out[topic] = (f"{ns}/{controller_name}",)
    return out


def _received_by_role(reader: BagReader, by_topic: Dict[str, str],
                      skipped: Dict[str, Dict[str, int]],
                      publishers: Optional[Dict[str, Tuple[str, ...]]] = None,
                      notes: Optional[List[str]] = None) -> Dict[str, List[Any]]:
    """Role -> [(log time, publish time, decoded message)] in log-time order.

    A message of another type than its topic's, or one that does not decode, is counted in
    ``skipped``; so is one whose recorded publisher is not the topic's node in ``publishers``
    (``foreign``), on a topic where that node's messages are recorded (see :func:`read_run`).
    """
    publishers = publishers or {}
    # Topics whose expected node published something here: only its messages count there (the
    # first of the topic's nodes that did).
    messages: List[BagMessage] = list(reader.messages(list(by_topic)))
    named: Dict[str, set] = {}
    for message in messages:
        named.setdefault(message.topic, set()).add(message.publisher)
    source = {t: next(w for w in who if w in named.get(t, ())) for t, who in publishers.items()
              if any(w in named.get(t, ()) for w in who)}
    if notes is not None:
        for topic in sorted(set(publishers) - set(source)):
            others = sorted(p for p in named.get(topic, ()) if p)
            if others:
                notes.append(f"{topic}: no message from {publishers[topic][0]} (published by "
                             f"{', '.join(others)}); every publisher's messages are read")
    out: Dict[str, List[Any]] = {}
    for message in messages:
        if message.topic in source and message.publisher != source[message.topic]:
            _count(skipped, message.topic, "foreign")
            continue
        role = by_topic[message.topic]
        want = reader.topics[message.topic].type
        if message.type_name and want and message.type_name != want:
            _count(skipped, message.topic, "wrong_type")
            continue
        try:
            msg = reader.decode(message)
        except BagError:
            raise  # no schema for the topic: the bag's fault, not the message's
        except Exception:  # noqa: BLE001 - one message that is not ours
            _count(skipped, message.topic, "undecodable")
            continue
        out.setdefault(role, []).append((message.log_time_ns, message.publish_time_ns, msg))
    return out


def _weather_source(received: List[Any]) -> Optional[Dict[str, Any]]:
    """The plant's ``weather_source`` (latched, one per run; the last one if a bag holds more)."""
    if not received:
        return None
    msg = received[-1][2]
    return {"file": str(msg.file), "sha256": str(msg.sha256), "start": str(msg.start),
            "scenario": str(msg.scenario), "step_s": float(msg.step_s)}


def _count(skipped: Dict[str, Dict[str, int]], topic: str, reason: str, n: int = 1) -> None:
    per = skipped.setdefault(topic, {})
    per[reason] = per.get(reason, 0) + n


def _clock_step(msg: Any) -> Optional[int]:
    c = msg.clock
    return step_of_stamp_ns(int(c.sec) * 1_000_000_000 + int(c.nanosec))


def _status_problem(s: Dict[str, Any], msg: Any, legacy: bool,
                    cfg: ControllerConfig) -> Optional[Problem]:
    """Why a decoded status cannot be the controller's, or None."""
    if not legacy and step_of_stamp_ns(_stamp_ns(msg)) != int(s[STATUS_STEP]):
        return Problem(f"stamp {_stamp_ns(msg)} ns is not step {s[STATUS_STEP]}'s", OFF_GRID)
    try:
        u = float(s.get(STATUS_U))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return Problem(f"u {s.get(STATUS_U)!r} is not a number", NOT_FINITE)
    if not math.isfinite(u):
        return Problem(f"u {u!r} is not finite", NOT_FINITE)
    if not 0.0 <= u <= cfg.u_hardware_max:
        return Problem(f"u {u:g} W outside the heater's range [0, {cfg.u_hardware_max:g}] W",
                       OUT_OF_RANGE)
    return None


def _forecast_rows(msgs: List[Any], legacy: bool) -> int:
    """The forecast length most recorded forecasts have (the plant's tf)."""
    from collections import Counter

    lengths: Counter = Counter()
    for _, _, msg in msgs:
        if legacy:
            dims = msg.layout.dim
            lengths[int(dims[0].size) if len(dims) == 2 else -1] += 1
        else:
            lengths[len(msg.ambient_degc)] += 1
    return lengths.most_common(1)[0][0] if lengths else 0


def _legacy_forecast(msg: Any, tf: int) -> Any:
    """(step or None, data or None, problem) of a previous-format forecast array."""
    dims = msg.layout.dim
    first = parse_step_label(dims[0].label) if len(dims) == 2 else None
    if first is None:
        return None, None, Problem("its layout does not name its step (dim[0].label "
                                   "steps_from_k=<k>, two dims)", OFF_GRID)
    data = np.asarray(msg.data, dtype=float)
    if data.size != int(dims[0].size) * int(dims[1].size):
        return first, None, Problem(f"{data.size} values for a {dims[0].size} x "
                                    f"{dims[1].size} layout", WRONG_SHAPE)
    return first, data.reshape(int(dims[0].size), int(dims[1].size)), None


def _own_commands(msgs: List[Any], status: Dict[int, Dict[str, Any]],
                  f: StepAdmission) -> Dict[int, int]:
    """Step -> publish time of the controller's own HeatingCommand for that step.

    The one whose step and power equal the step's status (the controller publishes exactly
    the status' u); without a status, the first valid one. Every other command is counted in
    ``f.skipped``: ``foreign`` if it is not the status' power, else duplicate (or its
    stamp/power problem).
    """
    chosen: Dict[int, int] = {}
    candidates: Dict[int, List[Any]] = {}
    for _, pub, msg in msgs:
        k = int(msg.step)
        power = float(msg.power_w)
        if step_of_stamp_ns(_stamp_ns(msg)) != k:
            f.skip(OFF_GRID)
        elif not math.isfinite(power):
            f.skip(NOT_FINITE)
        else:
            candidates.setdefault(k, []).append((pub, power))
    for k, cands in candidates.items():
        s = status.get(k)
        u = None if s is None else float(s[STATUS_U])
        match = [i for i, (_, power) in enumerate(cands) if u is not None and power == u]
        pick = match[0] if match else (0 if u is None else None)
        for i, (pub, power) in enumerate(cands):
            if i == pick:
                chosen[k] = pub
            elif u is not None and power != u:
                f.skip("foreign")
            else:
                f.skip("duplicate")
    return chosen


def _applied_inputs(msgs: List[Any], status: Dict[int, Dict[str, Any]],
                    clock_at: Any, f: StepAdmission,
                    cfg: ControllerConfig) -> Dict[int, Any]:
    """Step -> (power applied, held) from the plant's ``applied_input`` records.

    A record must be stamped on its step, carry a finite power inside [0, ``u_hardware_max``]
    and a reason of the plant's that agrees with ``held``, and not be for a step the plant's
    /clock had not shown when it was published (``clock_at``: publish time -> the last /clock
    step, None without a clock). Of a step's records, the first that fits the loop is used: a
    command applied has the power of the step's status (the controller publishes exactly the
    status' u), a held input the power used for the step before; without a status or a step
    before, any fits. If none fits, the first. The others are counted in ``f.skipped``:
    ``foreign`` if they do not fit, else ``duplicate``.
    """
    candidates: Dict[int, List[Any]] = {}
    for _, pub, msg in msgs:
        k = int(msg.step)
        power = float(msg.power_w)
        reason = str(msg.reason)
        if step_of_stamp_ns(_stamp_ns(msg)) != k:
            f.skip(OFF_GRID)
        elif not math.isfinite(power):
            f.skip(NOT_FINITE)
        elif not 0.0 <= power <= cfg.u_hardware_max:
            f.skip(OUT_OF_RANGE)
        elif reason not in APPLIED_REASONS or bool(msg.held) != (reason != APPLIED_COMMAND):
            f.skip("unknown_reason")
        else:
            shown = clock_at(pub)
            if shown is not None and k > shown:
                f.skip(AHEAD)
            else:
                candidates.setdefault(k, []).append((power, bool(msg.held)))
    chosen: Dict[int, Any] = {}
    for k in sorted(candidates):
        s = status.get(k)
        u = None if s is None else float(s[STATUS_U])
        before = chosen.get(k - 1)

        def fits(power: float, held: bool) -> bool:
            if held:
                return before is None or power == before[0]
            return u is None or power == u

        cands = candidates[k]
        fitting = [i for i, c in enumerate(cands) if fits(*c)]
        pick = fitting[0] if fitting else 0
        for i, c in enumerate(cands):
            if i == pick:
                chosen[k] = c
            else:
                f.skip(DUPLICATE if fits(*c) else "foreign")
    return chosen


def skipped_text(skipped: Dict[str, Dict[str, int]]) -> str:
    """``topic: reason n, ...; topic: ...`` of :attr:`RecordedRun.skipped` ("none" if empty).

    Parameters
    ----------
    skipped : dict of str to dict of str to int
        Topic -> reason -> count.

    Returns
    -------
    str
        One line.
    """
    parts = [f"{topic}: {_skipped_text(reasons)}" for topic, reasons in sorted(skipped.items())
             if reasons]
    return "; ".join(parts) if parts else "none"


def _skipped_text(reasons: Dict[str, int]) -> str:
    return ", ".join(f"{reason} {n}" for reason, n in sorted(reasons.items())) or "none"


def _held_steps(meas_pub: Dict[int, int], status_pub: Dict[int, int], command_pub: List[int],
                have_commands: bool, truncated: bool,
                command_at: Optional[Dict[int, int]] = None) -> Dict[int, bool]:
    """Per plant step: True if its command did not reach the plant before the plant's next step.

    The plant publishes step k+1 only after it applied a command to step k (or held the last
    input after its timeout), so by the DDS source timestamps (the bags' publish times, one host
    clock) a step is held when the controller never answered it or its ``heating_power``, which
    the controller publishes just before its status, came after the plant's step k+1. With
    ``command_at`` (typed commands: step -> publish time of the controller's own) that one
    decides; else the command published last before the status.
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
        if command_at is not None:  # typed commands: the one the status names
            held[k] = k not in command_at or command_at[k] > nxt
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
    ident = [(int(k), s) for k, s in zip(run.k, run.status)
             if s.get(STATUS_PHASE) == PHASE_IDENTIFICATION]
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
    """The namespaces that hold a controller ``status`` topic (``/`` for the root), sorted.

    One per zone of a multi-zone bag (deepc_ros/ros/zones.py).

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


def identification_from_bag(path: PathLike, namespace: Optional[str] = None,
                            plant_name: str = PLANT_NODE,
                            controller_name: str = CONTROLLER_NODE) -> IdentificationData:
    """:func:`identification_from_run` of the bag at ``path`` (see :func:`read_run`).

    Parameters
    ----------
    path : str or Path
        The bag folder or ``.mcap`` file.
    namespace : str or None
        The zone's namespace; None: the bag's only loop.
    plant_name, controller_name : str
        The loop's nodes, as for :func:`read_run`.

    Returns
    -------
    IdentificationData
        The identification experiment as the controller logged it.

    Raises
    ------
    BagError
        As :func:`read_run` and :func:`identification_from_run`.
    """
    run = read_run(path, need=(STATUS, ZONE_TEMPERATURE), forecasts=True, namespace=namespace,
                   plant_name=plant_name, controller_name=controller_name)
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
