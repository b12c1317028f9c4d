# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What the plant and controller nodes share.

QoS, stamps and forecasts, config dataclasses as ROS parameters, and SIGINT/SIGTERM handling.

Topic names, message types and the step convention (stamps ``k * 600 s``, the step in the
package's own messages) are :mod:`deepc_ros.ros.wire`'s, which the bag tools share without rclpy.
"""
from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from pathlib import Path
from typing import (TYPE_CHECKING, Any, Callable, Dict, Iterable, Iterator, List, Mapping,
                    Optional, Sequence, Tuple)

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

from deepc_ros.config import ConfigError
from deepc_ros.errors import unknown_key
from deepc_ros.ros import node_params, params, wire

if TYPE_CHECKING:
    import numpy as np


def loop_qos(depth: int) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``.

    Deep enough that a recorder that lags behind the lockstep loop for a while loses nothing,
    without KEEP_ALL back-pressure on the loop.
    """
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)


def set_stamp(msg: Any, k: int) -> None:
    """Stamp a message with the simulation time of step ``k`` (``header.stamp = k * 600 s``)."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)


def read_forecast(msg: Any, rows: int
                  ) -> Tuple[Optional[int], Optional["np.ndarray"], Optional[str]]:
    """(step, rows x 2 array, problem) of a ``deepc_ros_interfaces/Forecast``.

    The core's :func:`deepc_ros.control.faults.forecast_of_message`, which the bag reader uses too.
    """
    from deepc_ros.control.faults import forecast_of_message

    return forecast_of_message(msg, rows)


# --------------------------------------------------------------------------------------------
# Node-params dataclasses (deepc_ros/ros/node_params.py) as ROS parameters. The params files and
# the dataclasses themselves are rclpy-free (deepc_ros/ros/params.py, deepc_ros/ros/node_params.py);
# this is only the rclpy glue.
# A node refuses to start on a missing params file, an unknown key or a wrong type, naming the
# key, the type expected and the file.
# --------------------------------------------------------------------------------------------

def declare_params(node: Node, cls: type, files: Optional[Iterable[str]] = None
                   ) -> List[node_params.ParamSpec]:
    """Declare one ROS parameter per leaf field of the node-params dataclass ``cls``.

    Parameters
    ----------
    node : Node
        The node.
    cls : type
        Its node-params dataclass (:mod:`deepc_ros.ros.node_params`).
    files : iterable of str, optional
        The node's params files (default: those of its command line).

    Returns
    -------
    list of ParamSpec
        What was declared (:func:`deepc_ros.ros.node_params.parameters`).

    Raises
    ------
    ConfigError
        A value of the wrong type given in a params file or with ``-p``, naming key, type and
        file.

    Notes
    -----
    Names, defaults, types and the description come from the fields. Floats are dynamically
    typed so that ``-p u_max:=500`` (an integer on the command line) is accepted. A field whose
    default is None (``eps_g``) is a double parameter left unset ("the core derives it"); an
    empty list default (``wait_for_nodes``) is a string-array parameter left unset (rclpy
    cannot type an empty list). Every parameter is read-only except the class's
    ``runtime_parameters`` and ``guarded_parameters``.
    """
    files = list(files) if files is not None else None
    specs = node_params.parameters(cls)
    for spec in specs:
        check_override_type(node, spec, files)
        descriptor = ParameterDescriptor(read_only=not spec.writable, description=spec.doc,
                                         dynamic_typing=spec.kind == "float")
        if spec.kind == "optional_float":
            node.declare_parameter(spec.name, Parameter.Type.DOUBLE, descriptor)
        elif spec.kind == "str_list" and not spec.default:
            node.declare_parameter(spec.name, Parameter.Type.STRING_ARRAY, descriptor)
        elif spec.kind == "str_list":
            node.declare_parameter(spec.name, list(spec.default), descriptor)
        else:
            node.declare_parameter(spec.name, spec.default, descriptor)
    return specs


def params_from_node(node: Node, cls: type, specs: Iterable[node_params.ParamSpec]) -> Any:
    """Build the node-params dataclass ``cls`` once from the declared parameters.

    Parameters
    ----------
    node : Node
        The node, its parameters declared by :func:`declare_params`.
    cls : type
        The node-params dataclass.
    specs : iterable of ParamSpec
        What :func:`declare_params` returned.

    Returns
    -------
    object
        The validated instance.

    Raises
    ------
    ConfigError
        An invalid value, naming it and what was expected.
    """
    flat: Dict[str, Any] = {}
    for spec in specs:
        param = node.get_parameter_or(spec.name, Parameter(spec.name, Parameter.Type.NOT_SET))
        if param.type_ == Parameter.Type.NOT_SET:
            continue  # unset: the dataclass's default applies
        value = param.value
        flat[spec.name] = list(value) if isinstance(value, (list, tuple)) else value
    return node_params.from_flat(cls, flat, f"parameters of node {node.get_fully_qualified_name()}")


# rcl-free params-file helpers, re-exported for the nodes (one implementation:
# deepc_ros.ros.params).
params_files = params.params_files
node_params_files = params.node_params_files
node_key_matches = params.node_key_matches
origin_of = params.origin_of
explain_start_error = params.explain_start_error


def check_params_files(files: Iterable[str]) -> None:
    """Every file exists and is a YAML mapping (before rcl parses it, whose error is obscure).

    Parameters
    ----------
    files : iterable of str
        The ``--params-file`` arguments.

    Raises
    ------
    ConfigError
        Naming the first bad file.
    """
    for f in files:
        params.check_params_file(f)


def _overrides(node: Node) -> Mapping[str, Parameter]:
    # rclpy keeps what --params-file and -p gave the node here; it has no public accessor.
    return getattr(node, "_parameter_overrides", {}) or {}


def check_override_type(node: Node, spec: node_params.ParamSpec,
                        files: Optional[Iterable[str]] = None) -> None:
    """Raise ConfigError if the value given for parameter ``spec`` does not have its type.

    The error names the key, the type expected and the file (an int is a valid float).

    Parameters
    ----------
    node : Node
        The node (its overrides are what ``--params-file`` and ``-p`` gave it).
    spec : ParamSpec
        The parameter.
    files : iterable of str, optional
        The node's params files (default: those of the command line).

    Raises
    ------
    ConfigError
        Naming the key, its value and type, the type expected and where it was set.
    """
    files = node_params_files() if files is None else list(files)
    # The files themselves: with several files rcl silently keeps an earlier value when a later
    # one has another type, so a wrong type in a file would otherwise go unnoticed.
    fqn = node.get_fully_qualified_name()
    for f in files:
        given = params.params_for_node(f, fqn)
        value = given.get(spec.name)
        if value is not None and not spec.accepts(value):
            raise ConfigError(f"params file {f!r}: key {spec.name!r} has {value!r} of type "
                              f"{type(value).__name__}; expected {spec.expected}")
    given = _overrides(node).get(spec.name)
    if given is None or given.type_ == Parameter.Type.NOT_SET:
        return
    if not spec.accepts(given.value):
        raise ConfigError(f"{origin_of(spec.name, files, fqn)}: key {spec.name!r} has "
                          f"{given.value!r} of type {type(given.value).__name__}; expected "
                          f"{spec.expected}")


def check_overrides(node: Node, files: Optional[Iterable[str]] = None) -> None:
    """Raise ConfigError if the node was given a parameter it does not declare.

    That is an unknown key in a params file or a ``-p`` typo; the error names the key, the
    closest known one and the file.

    Parameters
    ----------
    node : Node
        The node, every parameter declared.
    files : iterable of str, optional
        Its params files (default: those of the command line).

    Raises
    ------
    ConfigError
        Naming the first unknown key.
    """
    files = node_params_files() if files is None else list(files)
    declared = list(getattr(node, "_parameters", {}))
    unknown = sorted(n for n in _overrides(node) if not node.has_parameter(n))
    if not unknown:
        check_file_types(node, files)
        return
    name = unknown[0]
    where = origin_of(name, files, node.get_fully_qualified_name())
    more = f"and {len(unknown) - 1} more: {', '.join(unknown[1:])}" if len(unknown) > 1 else ""
    raise unknown_key(where, name, declared, f"for node {node.get_name()}", more,
                      list_known=False)


_TYPE_NAMES = {Parameter.Type.BOOL: "bool", Parameter.Type.INTEGER: "int",
               Parameter.Type.DOUBLE: "float", Parameter.Type.STRING: "str"}


def check_file_types(node: Node, files: Iterable[str]) -> None:
    """Every value a params file gives a declared parameter has that parameter's type.

    rcl keeps an earlier file's value without a word when a later file has another type.

    Parameters
    ----------
    node : Node
        The node, every parameter declared (ROS's own, ``use_sim_time``, too).
    files : iterable of str
        Its params files.

    Raises
    ------
    ConfigError
        Naming the file, the key, its value and type and the type expected.
    """
    files = list(files)
    fqn = node.get_fully_qualified_name()
    for name, param in list(getattr(node, "_parameters", {}).items()):
        want = param.type_
        if want == Parameter.Type.NOT_SET:
            continue
        for f in files:
            given = params.params_for_node(f, fqn)
            if name not in given or given[name] is None:
                continue
            value = given[name]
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


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# --------------------------------------------------------------------------------------------
# Signals
# --------------------------------------------------------------------------------------------

class StopFlag:
    """SIGINT and SIGTERM set a flag instead of raising.

    So a node leaves its spin loop, flushes what it published and shuts rclpy down in order
    (rclpy's own handler would shut the context down under the executor).
    """

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signal: Optional[int] = None
        #: Wall time [ns] of the first SIGINT/SIGTERM (None before one).
        self.at_ns: Optional[int] = None
        self._previous: Dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)

    def _handle(self, signum: int, _frame: Any) -> None:
        if self.at_ns is None:
            self.at_ns = time.time_ns()
        self.signal = signum
        self.event.set()

    def is_set(self) -> bool:
        return self.event.is_set()

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()


def wait_all_acked(publishers: Iterable[Any], timeout_s: float) -> bool:
    """Wait until every subscriber acknowledged everything published, ``timeout_s`` in total.

    A reliable reader that went away would otherwise hold each publisher up in turn.
    """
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
    deadline = time.monotonic() + timeout
    while not predicate():
        if stop.is_set() or time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=poll)
    return True


# --------------------------------------------------------------------------------------------
# /diagnostics
# --------------------------------------------------------------------------------------------

def diagnostics_timer(node: Node, report: Callable[[], Any], hardware_id: Callable[[], str],
                      period_s: Optional[float] = None) -> Any:
    """Publish ``report()`` on ``/diagnostics`` every ``period_s`` s of wall-clock time.

    ``report()`` gives a :class:`deepc_ros.ros.diagnostics.Report`, published as a
    ``DiagnosticArray`` of one status (name: the node's fully qualified name).

    Parameters
    ----------
    node : Node
        The node.
    report : callable
        Builds the node's report (its rules: :mod:`deepc_ros.ros.diagnostics`).
    hardware_id : callable
        The zone, at the time of the report.
    period_s : float, optional
        Default :data:`deepc_ros.ros.diagnostics.PERIOD_S`.

    Returns
    -------
    rclpy.timer.Timer
        The timer (on the steady clock: the nodes use sim time, whose /clock jumps 600 s per
        lockstep step and stops between runs).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.clock import Clock, ClockType

    from deepc_ros.ros import diagnostics

    qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10,
                     reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.VOLATILE)
    pub = node.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, qos,
                                event_callbacks=quiet_events())
    name = node.get_fully_qualified_name()

    def publish() -> None:
        r = report()
        msg = DiagnosticArray()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(level=bytes([r.level]), name=name, message=r.message,
                                       hardware_id=hardware_id(),
                                       values=[KeyValue(key=k, value=v) for k, v in r.values])]
        pub.publish(msg)

    return node.create_timer(diagnostics.PERIOD_S if period_s is None else period_s, publish,
                             clock=Clock(clock_type=ClockType.STEADY_TIME))


def quiet_events() -> PublisherEventCallbacks:
    """Event callbacks for a loop publisher: none (no QoS event handler waitables).

    rclpy gives every publisher default handlers (incompatible QoS, incompatible type), each a
    waitable that the executor adds to its wait set at every wake-up: with the loop's five or six
    publishers they were half of what a ``spin_once`` cost (385 vs 194 us measured here). The
    subscribing side keeps its default handlers, so an incompatible pair is still reported there.
    """
    return PublisherEventCallbacks(use_default_callbacks=False)


# --------------------------------------------------------------------------------------------
# The process around one node
# --------------------------------------------------------------------------------------------

@contextlib.contextmanager
def client_node(prefix: str, **node_kwargs: Any) -> Iterator[Tuple[Node, Any]]:
    """A short-lived node of a command-line client, with its own context and executor.

    Discovery stays on this host unless the caller chose otherwise. The node is named
    ``<prefix>_<pid>`` and has no parameter services; everything is shut down on exit.

    Parameters
    ----------
    prefix : str
        The start of the node's name.
    **node_kwargs
        More keyword arguments of ``rclpy.create_node`` (e.g. ``enable_rosout=False``).

    Yields
    ------
    tuple
        ``(node, executor)``: the node, spun by a SingleThreadedExecutor of its context.
    """
    import os

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    try:
        node = rclpy.create_node(f"{prefix}_{os.getpid()}", context=context,
                                 start_parameter_services=False, **node_kwargs)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        yield node, executor
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


#: The nodes' Fast DDS profile (a reliable writer heartbeats every 100 ms; the file says why).
DDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")


def use_dds_profile() -> Optional[str]:
    """Point Fast DDS at :data:`DDS_PROFILE` unless the user chose a profile or a middleware.

    Call before ``rclpy.init`` (Fast DDS reads it when the participant is created).

    Returns
    -------
    str or None
        The profile file in effect for Fast DDS, or None for another middleware.
    """
    import os

    if os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return None
    return os.environ.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", str(DDS_PROFILE))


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
    Another node of the node's name (:mod:`deepc_ros.nodes.collision`: refused at start, or
    found by the node's ``collisions`` watch while it runs, which stops it) exits 3, named.
    """
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from deepc_ros.config import ConfigError
    from deepc_ros.nodes.collision import COLLISION_EXIT, Collision

    files = params_files(sys.argv if args is None else args)
    try:
        check_params_files(files)
    except ConfigError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    use_dds_profile()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    node: Optional[Node] = None
    executor: Optional[SingleThreadedExecutor] = None
    code = 1
    try:
        try:
            node = make()
        except Collision as exc:  # another node of this name: a second run on this domain
            print(f"{name}: error: {exc}", file=sys.stderr)
            code = COLLISION_EXIT  # (also the teardown watchdog's)
            return code
        except (ConfigError, ParameterException, ValueError, *start_errors) as exc:
            print(f"{name}: {explain_start_error(exc, files)}", file=sys.stderr)
            code = 2
            return code
        watch = getattr(node, "collisions", None)
        if watch is not None:  # another live node of this name: stop as on SIGTERM, exit 3
            watch.on_collision = lambda _text: stop.event.set()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        code = body(node, executor, stop)
        if watch is not None and watch.collision is not None:
            print(f"{name}: error: {watch.collision}", file=sys.stderr)
            code = COLLISION_EXIT
    finally:
        try:
            if node is not None and finish is not None:
                override = finish(node)
                if override is not None:
                    code = override
        finally:
            shutdown(executor, node, stop, name, lambda: code)
    return code


#: Seconds the teardown of a process's nodes may take before it exits without finishing it ...
TEARDOWN_TIMEOUT_S = 15.0
#: ... and, if the hang holds Python's GIL (a call into rclpy's C++ that does not release it),
#: after this many more seconds faulthandler's C thread prints every thread's stack and exits 1.
TEARDOWN_BACKSTOP_S = 5.0


@contextlib.contextmanager
def teardown_watchdog(name: str, code: Callable[[], int], timeout_s: float = TEARDOWN_TIMEOUT_S,
                      backstop_s: float = TEARDOWN_BACKSTOP_S) -> Iterator[None]:
    """Exit with ``code()`` if the teardown inside does not finish within ``timeout_s``.

    Destroying the last node destroys the DDS participant; Fast DDS then waits (spinning, a core
    busy) until its listener is not in use, and was seen waiting for minutes in a composed
    process whose job was done and whose summary was printed. What the process had to do is
    done by then: it says so and exits with its code instead of hanging. A Python timer needs
    the GIL, which rclpy's C++ may hold through such a call: ``backstop_s`` later,
    :func:`faulthandler.dump_traceback_later` (a C thread) dumps the stacks and exits 1.
    """
    import faulthandler
    import os
    import sys

    def expire() -> None:
        print(f"{name}: the teardown of rclpy and DDS took more than {timeout_s:g} s; exiting "
              "without it (peers see this process leave when its discovery lease ends)",
              file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(code())

    timer = threading.Timer(timeout_s, expire)
    timer.daemon = True
    timer.start()
    faulthandler.dump_traceback_later(timeout_s + backstop_s, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        timer.cancel()


def shutdown(executor: Any, nodes: Any, stop: StopFlag, name: str = "node",
             code: Callable[[], int] = lambda: 0) -> None:
    """The orderly end of a node process: executor, node(s), rclpy, then the signal handlers.

    ``nodes``: a node, a sequence of nodes (a composed process) or None. Under
    :func:`teardown_watchdog` (``name`` and ``code()`` for its message and exit code).
    """
    import rclpy

    with teardown_watchdog(name, code):
        if executor is not None:
            executor.shutdown()
        for node in (nodes if isinstance(nodes, (list, tuple)) else [nodes]):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown()
    stop.restore()
