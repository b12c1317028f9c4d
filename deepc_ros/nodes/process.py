# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The process around one node: client nodes, the DDS profile, start, teardown and shutdown."""
from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Optional, Sequence, Tuple

from rclpy.node import Node


from deepc_ros.nodes.parameters import check_params_files, explain_start_error, params_files
from deepc_ros.nodes.signals import StopFlag, wait_until

__all__ = [
    "client_node", "run_loop", "use_dds_profile", "run_node", "teardown_watchdog", "shutdown",
    "DDS_PROFILE", "TEARDOWN_TIMEOUT_S", "TEARDOWN_BACKSTOP_S",
]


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


def run_loop(node: Any, executor: Any, stop: StopFlag,
             most_missing: Optional[int] = None) -> Optional[Tuple[float, float]]:
    """A plant-side node's start and loop, after its own readiness wait (plant, building).

    Waits for every node in ``node.wait_for_nodes`` (warning of those missing after
    ``startup_timeout``), then ``startup_delay`` (the remote ends match our endpoints at about
    the same time as we see theirs), runs ``node.run`` and waits for the subscribers'
    acknowledgements of the last steps (``wait_acked``, warning after ``ack_timeout``).

    Parameters
    ----------
    node : Node
        With ``wait_for_nodes``, ``missing_subscriptions()``, ``startup_timeout``,
        ``startup_delay``, ``run(executor, stop)``, ``wait_acked()`` and ``ack_timeout``.
    executor : Executor
        The node's executor.
    stop : StopFlag
        SIGINT/SIGTERM.
    most_missing : int or None, optional
        At most this many missing subscriptions named in the warning (None: all).

    Returns
    -------
    tuple of float or None
        (loop s, s from the loop's end until acknowledged), or None if stopped before the loop.
    """
    log = node.get_logger()
    if node.wait_for_nodes and not wait_until(
            executor, lambda: not node.missing_subscriptions(), node.startup_timeout, stop):
        if stop.is_set():
            return None
        log.warning("starting without: "
                    + ", ".join(node.missing_subscriptions()[:most_missing]))
    wait_until(executor, lambda: False, node.startup_delay, stop)
    if stop.is_set():
        return None
    started = time.monotonic()
    node.run(executor, stop)
    loop_s = time.monotonic() - started
    if not node.wait_acked():
        log.warning(f"not every subscriber acknowledged the last steps within "
                    f"{node.ack_timeout:g} s (ack_timeout): a subscriber that lags may miss them")
    return loop_s, time.monotonic() - started - loop_s
