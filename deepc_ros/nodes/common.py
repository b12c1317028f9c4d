"""What the plant and controller nodes share: QoS, array messages, config dataclasses as ROS
parameters, and SIGINT/SIGTERM handling.

Topic names, message types and the step convention (stamps ``k * 600 s``, array labels
``steps_from_k=<k>``) are :mod:`deepc_ros.wire`'s, which the bag tools share without rclpy.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import re
import signal
import threading
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rcl_interfaces.msg import ParameterDescriptor
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from deepc_ros import wire


def loop_qos(depth: int) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``: deep enough that a recorder that lags behind
    the lockstep loop for a while loses nothing, without KEEP_ALL back-pressure on the loop."""
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)


def array_message(rows: int, columns: str) -> Float64MultiArray:
    """A preallocated steps x columns array message (the step label is set per step)."""
    n_cols = len(columns.split(","))
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=wire.step_label(0), size=rows, stride=rows * n_cols),
                      MultiArrayDimension(label=columns, size=n_cols, stride=n_cols)]
    msg.layout.data_offset = 0
    return msg


def set_array_step(msg: Float64MultiArray, k: int) -> None:
    """Name step ``k`` as the first row of an array message (:func:`deepc_ros.wire.step_label`)."""
    msg.layout.dim[0].label = wire.step_label(k)


def read_forecast(msg: Float64MultiArray, rows: int
                  ) -> Tuple[Optional[int], Optional["np.ndarray"], Optional[str]]:
    """(step, rows x 2 array, problem) of a forecast message: the step from the label of its first
    dimension (None if there is none), the data (None and a problem naming the layout fault if
    the layout is not rows x 2 of this package). Finiteness is checked by the core."""
    import numpy as np

    dims = msg.layout.dim
    k = wire.parse_step_label(dims[0].label) if dims else None
    if len(dims) != 2 or msg.layout.data_offset != 0:
        return k, None, (f"layout with {len(dims)} dims and data_offset {msg.layout.data_offset}: "
                         "expected 2 dims (steps, columns) and offset 0")
    if dims[0].size != rows or dims[1].size != 2:
        return k, None, f"layout {dims[0].size} x {dims[1].size}: expected {rows} x 2"
    data = np.asarray(msg.data, dtype=float)
    if data.size != 2 * rows:
        return k, None, f"{data.size} values for a {rows} x 2 layout"
    return k, data.reshape(rows, 2), None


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
                   exclude: Iterable[str] = (), files: Optional[Iterable[str]] = None) -> List[str]:
    """Declare one parameter per leaf field of ``cls`` with the core's default; returns the names.

    Floats are dynamically typed so that ``-p u_max:=500`` (an integer on the command line) is
    accepted; ``config.build`` then checks every type by name. A field whose default is None
    (``eps_g``) is a double parameter left unset, meaning "use the core's derived value".
    Every parameter is read-only except those in ``writable``. A value of the wrong type given
    in a params file (``files``) or with ``-p`` raises ConfigError naming key, type and file.
    """
    writable, exclude = set(writable), set(exclude)
    files = list(files) if files is not None else None
    names = []
    for name, default in _flat_fields(cls):
        if name in exclude:
            continue
        check_override_type(node, name, default, files)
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


# --------------------------------------------------------------------------------------------
# Params files: a node refuses to start on a missing file, an unknown key or a wrong type,
# naming the key, the type expected and the file
# --------------------------------------------------------------------------------------------

def params_files(args: Optional[Iterable[str]]) -> List[str]:
    """The files given with ``--params-file`` inside ``--ros-args`` of a command line."""
    files: List[str] = []
    in_ros = False
    items = list(args or [])
    for i, arg in enumerate(items):
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg == "--params-file" and i + 1 < len(items):
            files.append(items[i + 1])
    return files


def check_params_files(files: Iterable[str]) -> None:
    """Every file exists and is a YAML mapping (before rcl parses it, whose error is obscure)."""
    import yaml

    from deepc_ros.config import ConfigError

    for f in files:
        path = Path(f)
        if not path.is_file():
            raise ConfigError(f"params file {f!r} not found")
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (yaml.YAMLError, UnicodeDecodeError) as exc:
            raise ConfigError(f"params file {f!r} is not valid YAML: {exc}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"params file {f!r}: expected a mapping of node names to "
                              "'ros__parameters', got " + type(data).__name__)


def _params_of_file(path: str, node: Optional[str] = None) -> Dict[str, Any]:
    """Dotted name -> value of the parameters the file gives node ``node`` (its fully qualified
    name, e.g. ``/zone_02/plant``): the ``ros__parameters`` of every section whose key matches
    it, in file order (later sections win); ``node`` None: of every section."""
    try:
        stat = Path(path).stat()
    except OSError:
        return {}
    out: Dict[str, Any] = {}
    for key, params in _params_of_file_cached(str(path), stat.st_mtime_ns, stat.st_size):
        if node is None or node_key_matches(key, node):
            out.update(params)
    return out


def node_key_matches(key: str, node: str) -> bool:
    """Whether the node key of a params file (``/**``, ``/zone_02/plant``, ``/*/plant``,
    ``plant``) selects the node with fully qualified name ``node``, as rcl matches them:
    ``*`` one name token, ``**`` any number of tokens, a key without a leading ``/`` is
    taken from the root."""
    key = key if key.startswith("/") else "/" + key
    pattern = ""
    for part in key.strip("/").split("/"):
        if part == "**":
            pattern += "(/[^/]+)*"
        else:
            pattern += "/" + "[^/]+".join(re.escape(x) for x in part.split("*"))
    return re.fullmatch(pattern or "/", node) is not None


@functools.lru_cache(maxsize=32)
def _params_of_file_cached(path: str, _mtime_ns: int, _size: int
                           ) -> Tuple[Tuple[str, Dict[str, Any]], ...]:
    import yaml

    sections: List[Tuple[str, Dict[str, Any]]] = []

    def flatten(mapping: Mapping[str, Any], prefix: str, out: Dict[str, Any]) -> None:
        for key, value in mapping.items():
            if isinstance(value, Mapping):
                flatten(value, f"{prefix}{key}.", out)
            else:
                out[f"{prefix}{key}"] = value

    def walk(mapping: Any, node_key: str) -> None:
        if not isinstance(mapping, Mapping):
            return
        for key, value in mapping.items():
            if key == "ros__parameters" and isinstance(value, Mapping):
                params: Dict[str, Any] = {}
                flatten(value, "", params)
                sections.append((node_key, params))
            else:  # nested form: namespace: {node: {ros__parameters: ...}}
                walk(value, f"{node_key.rstrip('/')}/{key}" if node_key else str(key))

    try:
        walk(yaml.safe_load(Path(path).read_text(encoding="utf-8")), "")
    except Exception:  # noqa: BLE001 - check_params_files reports unreadable files
        pass
    return tuple(sections)


def node_params_files(cli_args: Optional[Iterable[str]] = None) -> List[str]:
    """The params files a node was started with: its own ``cli_args`` and the process's."""
    import sys

    return params_files(cli_args) + params_files(sys.argv)


def origin_of(name: str, files: Iterable[str], node: Optional[str] = None) -> str:
    """Where parameter ``name`` of node ``node`` (fully qualified name; None: any node) was set:
    the last params file that sets it, else the command line."""
    found = [f for f in files if name in _params_of_file(f, node)]
    return f"params file {found[-1]!r}" if found else "the command line"


def _overrides(node: Node) -> Mapping[str, Parameter]:
    # rclpy keeps what --params-file and -p gave the node here; it has no public accessor.
    return getattr(node, "_parameter_overrides", {}) or {}


def check_override_type(node: Node, name: str, default: Any,
                        files: Optional[Iterable[str]] = None) -> None:
    """Raise ConfigError naming the key, the type expected and the file if the value given for
    parameter ``name`` does not have the type of ``default`` (an int is a valid float)."""
    from deepc_ros.config import ConfigError, _type_ok

    files = node_params_files() if files is None else list(files)
    if default is None:
        expected = "a number (float)"
    else:
        expected = "a list" if isinstance(default, tuple) else type(default).__name__

    def ok(value: Any) -> bool:
        if default is None:
            return isinstance(value, (int, float)) and not isinstance(value, bool)
        return _type_ok(value, default)

    # The files themselves: with several files rcl silently keeps an earlier value when a later
    # one has another type, so a wrong type in a file would otherwise go unnoticed.
    fqn = node.get_fully_qualified_name()
    for f in files:
        params = _params_of_file(f, fqn)
        if name in params and params[name] is not None and not ok(params[name]):
            value = params[name]
            raise ConfigError(f"params file {f!r}: key {name!r} has {value!r} of type "
                              f"{type(value).__name__}; expected {expected}")
    given = _overrides(node).get(name)
    if given is None or given.type_ == Parameter.Type.NOT_SET:
        return
    if not ok(given.value):
        raise ConfigError(f"{origin_of(name, files, fqn)}: key {name!r} has {given.value!r} of type "
                          f"{type(given.value).__name__}; expected {expected}")


def check_overrides(node: Node, files: Optional[Iterable[str]] = None) -> None:
    """Raise ConfigError if the node was given a parameter it does not declare (an unknown key
    in a params file or a ``-p`` typo), naming the key, the closest known one and the file."""
    import difflib

    from deepc_ros.config import ConfigError

    declared = [n for n in getattr(node, "_parameters", {})]
    unknown = sorted(n for n in _overrides(node) if not node.has_parameter(n))
    if not unknown:
        check_file_types(node, node_params_files() if files is None else files)
        return
    name = unknown[0]
    close = difflib.get_close_matches(name, declared, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    where = origin_of(name, node_params_files() if files is None else files,
                      node.get_fully_qualified_name())
    more = f" (and {len(unknown) - 1} more: {', '.join(unknown[1:])})" if len(unknown) > 1 else ""
    raise ConfigError(f"{where}: unknown key {name!r} for node {node.get_name()}{hint}{more}")


_TYPE_NAMES = {Parameter.Type.BOOL: "bool", Parameter.Type.INTEGER: "int",
               Parameter.Type.DOUBLE: "float", Parameter.Type.STRING: "str"}


def check_file_types(node: Node, files: Iterable[str]) -> None:
    """Every value a params file gives a declared parameter has that parameter's type (rcl keeps
    an earlier file's value without a word when a later file has another type)."""
    from deepc_ros.config import ConfigError

    files = list(files)
    fqn = node.get_fully_qualified_name()
    for name, param in list(getattr(node, "_parameters", {}).items()):
        want = param.type_
        if want == Parameter.Type.NOT_SET:
            continue
        for f in files:
            params = _params_of_file(f, fqn)
            if name not in params or params[name] is None:
                continue
            value = params[name]
            try:
                got = Parameter.Type.from_parameter_value(value)
            except TypeError:
                got = None
            if got == want or (want == Parameter.Type.DOUBLE and got == Parameter.Type.INTEGER):
                continue
            if node.describe_parameter(name).dynamic_typing and got in (
                    Parameter.Type.INTEGER, Parameter.Type.DOUBLE) and want in (
                    Parameter.Type.INTEGER, Parameter.Type.DOUBLE):
                continue
            expected = _TYPE_NAMES.get(want, want.name.lower())
            raise ConfigError(f"params file {f!r}: key {name!r} has {value!r} of type "
                              f"{type(value).__name__}; expected {expected}")


def explain_start_error(exc: BaseException, files: Iterable[str],
                        node: Optional[str] = None) -> str:
    """A start-up error with the params file that set the parameter it names, if any (for node
    ``node``, its fully qualified name, when known)."""
    import re as _re

    text = str(exc)
    if "params file" in text or text.startswith("the command line:"):
        return text  # it names its origin already
    files = list(files)
    for name in _re.findall(r"'([A-Za-z_][\w.]*)'|\b([A-Za-z_][\w.]*)=", text):
        key = name[0] or name[1]
        for f in reversed(files):
            if key in _params_of_file(f, node):
                return f"params file {f!r}: {text}"
    return text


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


# --------------------------------------------------------------------------------------------
# The process around one node
# --------------------------------------------------------------------------------------------

def run_node(name: str, args: Optional[Sequence[str]], make: Callable[[], Node],
             body: Callable[[Any, Any, StopFlag], int],
             start_errors: Tuple[type, ...] = (),
             finish: Optional[Callable[[Any], Optional[int]]] = None) -> int:
    """What every node executable does around its node; returns the exit code.

    Checks the params files of the command line (exit 2 naming the file), starts rclpy with
    SIGINT/SIGTERM setting ``stop`` instead of raising, builds the node with ``make`` (a
    ConfigError, ParameterException, ValueError or one of ``start_errors`` exits 2 with the
    params file that set the parameter it names), spins it in a SingleThreadedExecutor through
    ``body(node, executor, stop)`` (its return value is the exit code), then ``finish(node)``
    (a non-None result replaces the exit code) and an orderly shutdown, also on an exception.
    """
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from deepc_ros.config import ConfigError

    files = params_files(sys.argv if args is None else args)
    try:
        check_params_files(files)
    except ConfigError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    node: Optional[Node] = None
    executor: Optional[SingleThreadedExecutor] = None
    code = 1
    try:
        try:
            node = make()
        except (ConfigError, ParameterException, ValueError, *start_errors) as exc:
            print(f"{name}: {explain_start_error(exc, files)}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        code = body(node, executor, stop)
    finally:
        try:
            if node is not None and finish is not None:
                override = finish(node)
                if override is not None:
                    code = override
        finally:
            shutdown(executor, node, stop)
    return code


def shutdown(executor: Any, node: Any, stop: StopFlag) -> None:
    """The orderly end of a node process: executor, node, rclpy, then the signal handlers."""
    import rclpy

    if executor is not None:
        executor.shutdown()
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    stop.restore()
