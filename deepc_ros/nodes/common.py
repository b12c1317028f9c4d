"""What the plant and controller nodes share: topic names, QoS, the step stamp, array layouts,
config dataclasses as ROS parameters, and SIGINT/SIGTERM handling.

Step pairing convention (documented in the README's topic table):

* Stamped messages (``sensor_msgs/Temperature``, ``rosgraph_msgs/Clock``) carry the simulation
  time ``t = k * 600 s`` of their step ``k`` (step 0 = Monday 00:00 = time 0).
* ``std_msgs/Float64MultiArray`` has no header, so every array of this package is laid out as
  steps x columns and names its first step in the label of its first dimension:
  ``layout.dim[0].label == "steps_from_k=<k>"`` (``dim[0].size`` rows, ``dim[1].label`` the
  comma-separated column names with units, ``data_offset`` 0). The controller pairs a
  temperature with the forecast whose label names the same step, whatever order they arrive in.
"""
from __future__ import annotations

import dataclasses
import math
import re
import signal
import threading
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Tuple

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rcl_interfaces.msg import ParameterDescriptor
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from deepc_ros.config import DT_S

# Topic names, relative so that a namespace per zone works (except /clock, which is global).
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
PLANT_TOPICS = (CLOCK, DISTURBANCE, FORECAST, ZONE_TEMPERATURE_TRUE, ZONE_TEMPERATURE)
CONTROLLER_TOPICS = (HEATING_POWER, REFERENCE, PLANNED_OUTPUT, PLANNED_INPUT, STATUS)
LOOP_TOPICS = PLANT_TOPICS + CONTROLLER_TOPICS

FORECAST_COLUMNS = "ambient_degC,solar_W_m2"
STEP_LABEL = "steps_from_k="
_STEP_LABEL_RE = re.compile(r"^steps_from_k=(\d+)$")
_NS_PER_STEP = int(round(DT_S * 1e9))


def loop_qos(depth: int) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``: deep enough that a recorder that lags behind
    the lockstep loop for a while loses nothing, without KEEP_ALL back-pressure on the loop."""
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)


def step_stamp(k: int) -> Tuple[int, int]:
    """(sec, nanosec) of the simulation time of step k."""
    ns = int(k) * _NS_PER_STEP
    return ns // 1_000_000_000, ns % 1_000_000_000


def step_of_stamp(sec: int, nanosec: int) -> Optional[int]:
    """The step whose simulation time this is, or None if it is not on the step grid."""
    ns = int(sec) * 1_000_000_000 + int(nanosec)
    k, rest = divmod(ns, _NS_PER_STEP)
    return int(k) if rest == 0 and k >= 0 else None


def array_message(rows: int, columns: str) -> Float64MultiArray:
    """A preallocated steps x columns array message (the step label is set per step)."""
    n_cols = len(columns.split(","))
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=f"{STEP_LABEL}0", size=rows, stride=rows * n_cols),
                      MultiArrayDimension(label=columns, size=n_cols, stride=n_cols)]
    msg.layout.data_offset = 0
    return msg


def set_array_step(msg: Float64MultiArray, k: int) -> None:
    msg.layout.dim[0].label = f"{STEP_LABEL}{int(k)}"


def array_step(msg: Float64MultiArray) -> Optional[int]:
    """The first step of an array message of this package, or None if its layout is not ours."""
    if len(msg.layout.dim) != 2 or msg.layout.data_offset != 0:
        return None
    match = _STEP_LABEL_RE.match(msg.layout.dim[0].label)
    return int(match.group(1)) if match else None


# --------------------------------------------------------------------------------------------
# Config dataclasses <-> ROS parameters
# --------------------------------------------------------------------------------------------

def _flat_fields(cls: type, prefix: str = "") -> Iterable[Tuple[str, Any]]:
    """(dotted name, default) of every leaf field; nested dataclasses become ``prefix.field``."""
    defaults = cls()
    for f in dataclasses.fields(cls):
        value = getattr(defaults, f.name)
        if dataclasses.is_dataclass(value):
            yield from _flat_fields(type(value), f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", value


def declare_config(node: Node, cls: type, writable: Iterable[str] = (),
                   exclude: Iterable[str] = ()) -> List[str]:
    """Declare one parameter per leaf field of ``cls`` with the core's default; returns the names.

    Floats are dynamically typed so that ``-p u_max:=500`` (an integer on the command line) is
    accepted; ``config.build`` then checks every type by name. A field whose default is None
    (``eps_g``) is a double parameter left unset, meaning "use the core's derived value".
    Every parameter is read-only except those in ``writable``.
    """
    writable, exclude = set(writable), set(exclude)
    names = []
    for name, default in _flat_fields(cls):
        if name in exclude:
            continue
        read_only = name not in writable
        if default is None:
            node.declare_parameter(name, Parameter.Type.DOUBLE,
                                   ParameterDescriptor(read_only=read_only,
                                                       description="unset: derived by the core"))
        elif isinstance(default, float):
            node.declare_parameter(name, default,
                                   ParameterDescriptor(read_only=read_only, dynamic_typing=True))
        elif isinstance(default, tuple):
            node.declare_parameter(name, list(default), ParameterDescriptor(read_only=read_only))
        else:
            node.declare_parameter(name, default, ParameterDescriptor(read_only=read_only))
        names.append(name)
    return names


def config_from_parameters(node: Node, cls: type, names: Iterable[str],
                           extra: Optional[Mapping[str, Any]] = None) -> Any:
    """Build ``cls`` from the declared parameters (nested by their dots), validated by the core."""
    from deepc_ros.config import build

    data: Dict[str, Any] = {}
    for name in names:
        param = node.get_parameter_or(name, Parameter(name, Parameter.Type.NOT_SET, None))
        if param.type_ == Parameter.Type.NOT_SET:
            continue  # unset optional: the core's default (None) applies
        value = param.value
        if isinstance(value, (list, tuple)) and not isinstance(value, str):
            value = list(value)
        parts = name.split(".")
        target = data
        for part in parts[:-1]:
            target = target.setdefault(part, {})
        target[parts[-1]] = value
    data.update(extra or {})
    return build(cls, data, f"parameters of node {node.get_fully_qualified_name()}")


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# --------------------------------------------------------------------------------------------
# Signals
# --------------------------------------------------------------------------------------------

class StopFlag:
    """SIGINT and SIGTERM set a flag instead of raising, so that a node leaves its spin loop,
    flushes what it published and shuts rclpy down in order (rclpy's own handler would shut the
    context down under the executor)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signal: Optional[int] = None
        self._previous: Dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)

    def _handle(self, signum: int, _frame: Any) -> None:
        self.signal = signum
        self.event.set()

    def is_set(self) -> bool:
        return self.event.is_set()

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()


def wait_all_acked(publishers: Iterable[Any], timeout_s: float) -> bool:
    """Wait until every subscriber acknowledged everything published, ``timeout_s`` in total
    (a reliable reader that went away would otherwise hold each publisher up in turn)."""
    import time

    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    ok = True
    for pub in publishers:
        remaining = max(0.0, deadline - time.monotonic())
        ok = pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))) and ok
    return ok


def wait_until(executor: Any, predicate: Callable[[], bool], timeout: float, stop: StopFlag,
               poll: float = 0.05) -> bool:
    """Spin ``executor`` until ``predicate()`` holds, ``timeout`` s pass or a stop is requested."""
    import time

    deadline = time.monotonic() + timeout
    while not predicate():
        if stop.is_set() or time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=poll)
    return True
