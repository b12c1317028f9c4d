# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What the nodes, the bag tools and the benchmarks agree on over the wire, without rclpy.

One place for the loop's topic names, the message type of each topic, the step convention
and the controller's status keys, so that the nodes (``deepc_ros/nodes``, rclpy), the bag tools
(``deepc_ros/bags``, ``mcap`` only), the benchmarks (``bench/``) and the tests cannot drift apart.

Topic names
    Relative names (``zone_temperature``, ...), so that one namespace per zone works
    (``/zone_02/zone_temperature``, deepc_ros/ros/zones.py), except the simulation clock ``/clock``,
    which is global; every zone of a multi-zone run remaps it to ``<namespace>/clock``
    (:func:`zone_topic` gives a topic's name in a zone).
Message types
    :data:`TOPIC_TYPES`, one table (topic -> ``package/msg/Type``); :func:`message_class`
    imports the class of a topic's type (the ROS message packages, not rclpy).
Step convention (documented in docs/ros_nodes.md, "Topics")
    Every message of the loop is stamped with the simulation time ``t = k * 600 s`` of the
    step ``k`` it is published at (step 0 = Monday 00:00 = time 0; ``header.stamp``, or
    ``Clock.clock``), and the package's own messages (``deepc_ros_interfaces``) also carry the
    step as an integer: ``step`` (HeatingCommand, ControllerStatus, Disturbance, AppliedInput) or
    ``first_step`` (Plan, Forecast: the step of their first value, ``step_s`` apart). The
    controller pairs a temperature with the forecast of the same step, whatever order they
    arrive in.
Previous format (bags recorded before the typed messages)
    :data:`LEGACY_TOPIC_TYPES`: ``std_msgs/Float64`` commands, ``std_msgs/Float64MultiArray``
    arrays that name their first step in the label of their first dimension
    (``layout.dim[0].label == "steps_from_k=<k>"``, :func:`parse_step_label`), and the status
    as a JSON object in ``std_msgs/String``. The bag tools still read them
    (:mod:`deepc_ros.bags.recorded`); :func:`status_dict` turns a typed status into that JSON
    object's keys, so both formats read alike.
"""
from __future__ import annotations

import importlib
import re
from typing import Any, Dict, Optional, Tuple

from deepc_ros.config import DT_S

__all__ = [
    # topics and their message types
    "ZONE_TEMPERATURE", "ZONE_TEMPERATURE_TRUE", "DISTURBANCE", "FORECAST", "CLOCK",
    "HEATING_POWER", "REFERENCE", "STATUS", "PLANNED_OUTPUT", "PLANNED_INPUT", "WEATHER_SOURCE",
    "DIAGNOSTICS", "APPLIED_INPUT",
    "PLANT_NODE", "CONTROLLER_NODE", "BUILDING_NODE", "PLANT_TOPICS", "CONTROLLER_TOPICS",
    "LOOP_TOPICS",
    "RUN_TOPICS", "TOPIC_TYPES",
    "FORECAST_COLUMNS", "PLANNED_OUTPUT_COLUMNS", "PLANNED_INPUT_COLUMNS",
    "LOOP_QOS_DEPTH", "RECORDER_QOS_DEPTH", "base_name", "zone_topic", "message_class",
    "message_type",
    "INTERFACES_PACKAGE", "LEGACY_TOPIC_TYPES",
    # steps: stamps (and the previous format's array labels)
    "NS_PER_STEP", "STEP_S", "STEP_LABEL", "step_label", "parse_step_label", "array_step",
    "step_stamp_ns", "step_stamp", "step_of_stamp_ns", "step_of_stamp",
    # the controller's status
    "STATUS_STEP", "STATUS_PHASE", "STATUS_METHOD", "STATUS_U", "STATUS_U_MIN", "STATUS_U_MAX",
    "STATUS_REFERENCE",
    "STATUS_SOLVE_MS", "STATUS_FALLBACK", "PHASE_IDENTIFICATION", "PHASE_WARMUP",
    "PHASE_CONTROL", "STATUS_FAULT_COUNTS", "STATUS_FIELDS", "STATUS_ADDED_FIELDS",
    "status_dict",
    # what the plant applied
    "APPLIED_COMMAND", "HELD_NO_COMMAND", "HELD_PAST_DEADLINE", "APPLIED_REASONS",
]

# --------------------------------------------------------------------------------------------
# Topics
# --------------------------------------------------------------------------------------------

ZONE_TEMPERATURE = "zone_temperature"
ZONE_TEMPERATURE_TRUE = "zone_temperature_true"
DISTURBANCE = "disturbance"
FORECAST = "forecast"
CLOCK = "/clock"
HEATING_POWER = "heating_power"
REFERENCE = "reference"
STATUS = "status"
PLANNED_OUTPUT = "planned_output"
PLANNED_INPUT = "planned_input"
WEATHER_SOURCE = "weather_source"  # latched, only with a weather file
#: What the plant applied over each step (AppliedInput: the power, held or not, why), published
#: once the step's command was taken or given up on, before the next step's /clock.
APPLIED_INPUT = "applied_input"
#: Every node's health (diagnostic_msgs/DiagnosticArray, about 1 Hz of wall-clock time): not a
#: loop topic, and not recorded by default (deepc_ros.ros.diagnostics).
DIAGNOSTICS = "/diagnostics"
#: The node name the ROS graph gives an endpoint whose node is not known yet (rmw's placeholder:
#: the names come in a message of their own, after the endpoints' discovery).
NODE_NAME_UNKNOWN = "_NODE_NAME_UNKNOWN_"
#: The loop's node names (each node's default; the plant's ``controller_name`` and the
#: controller's ``plant_name`` default to the other's).
PLANT_NODE = "plant"
CONTROLLER_NODE = "controller"
#: The coupled building's one node (deepc_ros/nodes/building_node.py), in the root namespace: it
#: publishes every zone's plant topics in the zone's namespace.
BUILDING_NODE = "building"
#: What the plant publishes, in the order it publishes them each step (the applied input of
#: step k after the step's command, before step k + 1's /clock).
PLANT_TOPICS = (CLOCK, DISTURBANCE, FORECAST, ZONE_TEMPERATURE_TRUE, ZONE_TEMPERATURE,
                APPLIED_INPUT)
#: What the controller publishes, in the order it publishes them each step.
CONTROLLER_TOPICS = (HEATING_POWER, REFERENCE, PLANNED_OUTPUT, PLANNED_INPUT, STATUS)
#: Every topic of the closed loop: one message of each per step.
LOOP_TOPICS = PLANT_TOPICS + CONTROLLER_TOPICS
#: Topics with one latched message per run (reliable, transient_local, depth 1): the plant's
#: weather source, published only when it reads a weather file.
RUN_TOPICS = (WEATHER_SOURCE,)

#: The package of this project's own message types (``deepc_ros_interfaces/msg/*.msg``).
INTERFACES_PACKAGE = "deepc_ros_interfaces"

#: The ROS message type of every loop and run topic (``package/msg/Type``, as rosbag2 stores it).
TOPIC_TYPES: Dict[str, str] = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    DISTURBANCE: f"{INTERFACES_PACKAGE}/msg/Disturbance",
    FORECAST: f"{INTERFACES_PACKAGE}/msg/Forecast",
    ZONE_TEMPERATURE_TRUE: "sensor_msgs/msg/Temperature",
    ZONE_TEMPERATURE: "sensor_msgs/msg/Temperature",
    HEATING_POWER: f"{INTERFACES_PACKAGE}/msg/HeatingCommand",
    REFERENCE: "sensor_msgs/msg/Temperature",
    PLANNED_OUTPUT: f"{INTERFACES_PACKAGE}/msg/Plan",
    PLANNED_INPUT: f"{INTERFACES_PACKAGE}/msg/Plan",
    STATUS: f"{INTERFACES_PACKAGE}/msg/ControllerStatus",
    WEATHER_SOURCE: f"{INTERFACES_PACKAGE}/msg/WeatherSource",
    APPLIED_INPUT: f"{INTERFACES_PACKAGE}/msg/AppliedInput",
}

#: The types of the previous format (untyped, unstamped std_msgs; the step in array labels
#: and in the JSON status), which the bag tools still read. (Bags of that format have no
#: ``applied_input``; the bag tools then infer the held steps from the publish times.)
LEGACY_TOPIC_TYPES: Dict[str, str] = {
    **TOPIC_TYPES,
    DISTURBANCE: "std_msgs/msg/Float64MultiArray",
    FORECAST: "std_msgs/msg/Float64MultiArray",
    HEATING_POWER: "std_msgs/msg/Float64",
    PLANNED_OUTPUT: "std_msgs/msg/Float64MultiArray",
    PLANNED_INPUT: "std_msgs/msg/Float64MultiArray",
    STATUS: "std_msgs/msg/String",
}

#: Column names (with units) of the previous format's disturbance and forecast arrays.
FORECAST_COLUMNS = "ambient_degC,solar_W_m2"
#: Column name of the previous format's planned output and planned input arrays.
PLANNED_OUTPUT_COLUMNS = "zone_temperature_degC"
PLANNED_INPUT_COLUMNS = "heating_power_W"

#: History depth (keep-last) of the plant's and the controller's publishers and subscriptions,
#: and of a replay's publishers where the bag does not say.
LOOP_QOS_DEPTH = 1000
#: History depth of the recorder's subscriptions, per topic (deep enough that a recorder that
#: lags behind a saturated loop loses nothing).
RECORDER_QOS_DEPTH = 10000


def base_name(topic: str) -> str:
    """The last token of a topic name: ``/zone_02/status`` -> ``status``.

    Parameters
    ----------
    topic : str
        A topic name, absolute or relative.

    Returns
    -------
    str
        The name without its namespace (``clock`` for ``/clock``).
    """
    return topic.rsplit("/", 1)[-1]


def zone_topic(topic: str, namespace: str = "/") -> str:
    """The absolute name of a loop topic in a namespace, as the nodes of that namespace use it.

    A relative name goes under the namespace; ``/clock`` becomes ``<namespace>/clock`` in any
    namespace but the root (every zone remaps the global clock to its own, deepc_ros/ros/zones.py).

    Parameters
    ----------
    topic : str
        A loop topic, e.g. :data:`ZONE_TEMPERATURE` or :data:`CLOCK`.
    namespace : str
        ``/`` (the root, a single-zone run) or a namespace such as ``/zone_02``
        (a leading slash is added if missing).

    Returns
    -------
    str
        The fully qualified topic name, e.g. ``/zone_02/zone_temperature``.

    Raises
    ------
    ValueError
        If ``topic`` is absolute but not ``/clock`` (it would not move with the namespace).
    """
    if topic.startswith("/") and topic != CLOCK:
        raise ValueError(f"topic {topic!r}: expected a relative name or {CLOCK!r}")
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{topic.lstrip('/')}"


def message_class(topic: str) -> type:
    """The message class of a loop topic (imports its ROS message package, not rclpy).

    Parameters
    ----------
    topic : str
        A loop topic; a namespaced name (``/zone_02/forecast``) is looked up by its base name.

    Returns
    -------
    type
        E.g. ``sensor_msgs.msg.Temperature`` for :data:`ZONE_TEMPERATURE`.

    Raises
    ------
    KeyError
        If ``topic`` is not a loop topic (the message names the loop topics).
    """
    name = topic if topic in TOPIC_TYPES else base_name(topic)
    if name not in TOPIC_TYPES and "/" + name in TOPIC_TYPES:
        name = "/" + name  # a zone's clock, /zone_02/clock
    if name not in TOPIC_TYPES:
        raise KeyError(f"topic {topic!r}: not a loop topic (expected one of "
                       f"{', '.join(LOOP_TOPICS)})")
    return message_type(TOPIC_TYPES[name])


def message_type(type_name: str) -> type:
    """The generated Python class of a ROS 2 type name.

    Parameters
    ----------
    type_name : str
        ``package/msg/Type``, as in a bag's schema or the ROS graph.

    Returns
    -------
    type
        E.g. ``sensor_msgs.msg.Temperature`` for ``sensor_msgs/msg/Temperature``.

    Raises
    ------
    ValueError
        If the name is not of three parts.
    ImportError, AttributeError
        If the package or the type is not installed.
    """
    package, namespace, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


# --------------------------------------------------------------------------------------------
# Steps: stamps (and the previous format's array labels)
# --------------------------------------------------------------------------------------------

#: Simulation time of one step, ns.
NS_PER_STEP = int(round(DT_S * 1e9))
#: Simulation time of one step, s (the ``step_s`` of Plan and Forecast).
STEP_S = float(DT_S)
_NS_PER_S = 1_000_000_000
#: Previous format: prefix of the label of an array's first dimension; the step follows it.
STEP_LABEL = "steps_from_k="
STEP_LABEL_RE = re.compile(r"^steps_from_k=(\d+)$")


def step_label(k: int) -> str:
    """The first-dimension label of an array whose first row is step ``k``.

    Parameters
    ----------
    k : int
        The step of the first row (>= 0).

    Returns
    -------
    str
        ``steps_from_k=<k>``.
    """
    return f"{STEP_LABEL}{int(k)}"


def parse_step_label(label: str) -> Optional[int]:
    """The step a first-dimension label names.

    Parameters
    ----------
    label : str
        ``layout.dim[0].label`` of an array message.

    Returns
    -------
    int or None
        ``k`` of ``steps_from_k=<k>``; None if the label is not of that form.
    """
    match = STEP_LABEL_RE.match(label)
    return int(match.group(1)) if match else None


def array_step(msg: Any) -> Optional[int]:
    """The first step of an array message of this package (an rclpy or a decoded one).

    Parameters
    ----------
    msg : Float64MultiArray
        Anything with ``layout.dim[i].label`` and ``layout.data_offset``.

    Returns
    -------
    int or None
        The step its label names; None if its layout is not ours (two dimensions, offset 0,
        a step label).
    """
    if len(msg.layout.dim) != 2 or msg.layout.data_offset != 0:
        return None
    return parse_step_label(msg.layout.dim[0].label)


def step_stamp_ns(k: int) -> int:
    """The simulation time of step ``k``, ns.

    Parameters
    ----------
    k : int
        A step.

    Returns
    -------
    int
        ``k * 600 s`` in ns.
    """
    return int(k) * NS_PER_STEP


def step_stamp(k: int) -> Tuple[int, int]:
    """The simulation time of step ``k`` as a ROS time.

    Parameters
    ----------
    k : int
        A step (>= 0).

    Returns
    -------
    tuple of int
        ``(sec, nanosec)`` of ``k * 600 s``.
    """
    return divmod(step_stamp_ns(k), _NS_PER_S)


def step_of_stamp_ns(ns: int) -> Optional[int]:
    """The step whose simulation time ``ns`` is.

    Parameters
    ----------
    ns : int
        A stamp in ns.

    Returns
    -------
    int or None
        ``k`` with ``ns == k * 600 s``; None off the step grid or before step 0.
    """
    k, rest = divmod(int(ns), NS_PER_STEP)
    return int(k) if rest == 0 and k >= 0 else None


def step_of_stamp(sec: int, nanosec: int) -> Optional[int]:
    """The step whose simulation time the ROS time ``(sec, nanosec)`` is.

    Parameters
    ----------
    sec, nanosec : int
        The fields of a ``builtin_interfaces/Time`` (a header stamp, a ``Clock.clock``).

    Returns
    -------
    int or None
        See :func:`step_of_stamp_ns`.
    """
    return step_of_stamp_ns(int(sec) * _NS_PER_S + int(nanosec))


# --------------------------------------------------------------------------------------------
# The controller's status (ControllerStatus; the previous format: a JSON object)
# --------------------------------------------------------------------------------------------

STATUS_STEP = "k"
STATUS_PHASE = "phase"
STATUS_METHOD = "method"
STATUS_U = "u"
STATUS_U_MIN = "u_min"  # the input bounds in force at the step [W]
STATUS_U_MAX = "u_max"
STATUS_REFERENCE = "reference"
STATUS_SOLVE_MS = "solve_ms"
STATUS_FALLBACK = "fallback"
#: Values of the status' ``phase``.
PHASE_IDENTIFICATION = "identification"
PHASE_WARMUP = "warmup"  # a controller built from recorded data, before closed-loop control
PHASE_CONTROL = "control"
#: What the controller counts of the bad or late messages and the steps it could not run
#: normally (running totals in every status).
STATUS_FAULT_COUNTS = ("bad_messages", "rejected_temperatures", "rejected_forecasts",
                       "duplicates", "out_of_order", "stale", "skipped_steps",
                       "substituted_temperatures", "substituted_forecasts", "filled_steps",
                       "fallbacks", "safe_inputs", "history_restarts", "failed_steps")

#: ControllerStatus field -> the key of the previous format's JSON status (the keys above and
#: the names of the counts), in the message's order; :func:`status_dict` maps with it.
STATUS_FIELDS: Tuple[Tuple[str, str], ...] = (
    ("step", STATUS_STEP), ("phase", STATUS_PHASE), ("method", STATUS_METHOD),
    ("u_w", STATUS_U), ("u_min_w", STATUS_U_MIN), ("u_max_w", STATUS_U_MAX),
    ("reference_degc", STATUS_REFERENCE), ("solve_ms", STATUS_SOLVE_MS),
    ("osqp_status", "status"), ("iterations", "iterations"), ("fallback", STATUS_FALLBACK),
    ("safe_input", "safe_input"), ("substituted", "substituted"),
    ("forecast_substituted", "forecast_substituted"), ("restarted", "restarted"),
    ("skipped", "skipped"), ("filled", "filled"), ("fallbacks", "fallbacks"),
    ("consecutive_fallbacks", "consecutive_fallbacks"), ("failed_steps", "failed_steps"),
    ("bad_messages", "bad_messages"), ("rejected_temperatures", "rejected_temperatures"),
    ("rejected_forecasts", "rejected_forecasts"), ("duplicates", "duplicates"),
    ("out_of_order", "out_of_order"), ("stale", "stale"), ("skipped_steps", "skipped_steps"),
    ("time_jumps", "time_jumps"), ("substituted_temperatures", "substituted_temperatures"),
    ("substituted_forecasts", "substituted_forecasts"), ("filled_steps", "filled_steps"),
    ("history_restarts", "history_restarts"), ("safe_inputs", "safe_inputs"),
    ("nonfinite_commands", "nonfinite_commands"), ("lost_messages", "lost_messages"),
    ("foreign", "foreign"), ("timed_out", "timed_out"),
)
#: Fields added to ControllerStatus after bags were recorded without them -> their value there
#: (None: not known; the bounds of such a bag are the controller's defaults, deepc-ros kpi).
STATUS_ADDED_FIELDS: Dict[str, Any] = {"lost_messages": 0, "u_min_w": None, "u_max_w": None,
                                       "foreign": 0, "timed_out": 0}


def status_dict(msg: Any) -> Dict[str, Any]:
    """A ControllerStatus as the previous format's JSON object (keys of :data:`STATUS_FIELDS`).

    Parameters
    ----------
    msg : ControllerStatus
        An rclpy message or one decoded from a bag (anything with the fields).

    Returns
    -------
    dict
        The status by the JSON keys (``k``, ``phase``, ``u``, ...), without the planned
        trajectories (they are on their own topics).
    """
    return {key: getattr(msg, name, STATUS_ADDED_FIELDS.get(name)) if name in STATUS_ADDED_FIELDS
            else getattr(msg, name) for name, key in STATUS_FIELDS}


# --------------------------------------------------------------------------------------------
# What the plant applied (AppliedInput.reason; the message's REASON_* constants)
# --------------------------------------------------------------------------------------------

#: The controller's command for the step was applied (``held`` false).
APPLIED_COMMAND = "command"
#: No command came in time (lockstep: within ``command_timeout``; realtime: before the next
#: tick): the last input was held.
HELD_NO_COMMAND = "no_command"
#: Realtime: the step's command came after ``command_deadline`` and was rejected as late: the
#: last input was held.
HELD_PAST_DEADLINE = "past_deadline"
#: Every ``reason`` of an applied input.
APPLIED_REASONS: Tuple[str, ...] = (APPLIED_COMMAND, HELD_NO_COMMAND, HELD_PAST_DEADLINE)
