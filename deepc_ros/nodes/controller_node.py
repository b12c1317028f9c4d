# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Controller node ``controller``: the core's :class:`ClosedLoopController` on ROS 2.

Topics (relative names; QoS reliable, volatile, keep-last ``qos_depth``; one message per step,
published in this order after the step's measurement and forecast have both arrived):

=======================  ===================================  ===================================
topic                    type                                 content
=======================  ===================================  ===================================
``zone_temperature``     sensor_msgs/Temperature              (sub) measurement y_k, degC; the
                                                              stamp gives k = stamp / 600 s
``forecast``             deepc_ros_interfaces/Forecast        (sub) ambient degC and solar W/m2
                                                              for steps k .. k+tf-1
                                                              (``first_step`` k)
``heating_power``        deepc_ros_interfaces/HeatingCommand  ``power_w`` u_k, W, to apply over
                                                              step ``step`` k
``reference``            sensor_msgs/Temperature              set-point in force at step k, degC
                                                              (variance 0)
``planned_output``       deepc_ros_interfaces/Plan            predicted zone temperature for
                                                              steps k+1 .. k+tf, degC (empty
                                                              outside closed-loop control)
``planned_input``        deepc_ros_interfaces/Plan            planned heating power for steps
                                                              k .. k+tf-1, W (empty likewise)
``status``               deepc_ros_interfaces/                step, phase, method, u_w, the
                         ControllerStatus                     bounds u_min_w / u_max_w in force,
                                                              reference_degc, solve_ms,
                                                              osqp_status, iterations, the
                                                              step's flags and the fault counts
=======================  ===================================  ===================================

Every message is stamped with the simulation time k * 600 s of its step and ``frame_id`` = the
zone (the measurement's ``frame_id``).

Parameters: the fields of :class:`deepc_ros.ros.node_params.ControllerNodeParams`, declared from
them (``config/controller.yaml`` is generated from the same fields): every field of
:class:`deepc_ros.control.settings.ControllerConfig` under its own name, nested ones dotted
(``reference.day_setpoint``, ``osqp.eps_abs``), with the core's defaults; ``eps_g`` unset means
eq. bleps. All are read-only after start except:

``method`` (string)
    A name of the method table (``deepc-ros methods``). Changeable at run time
    (``set-method``, ``ros2 param set``); takes effect at the next step, without
    re-identification (all four QPs are built right after the
    identification) and with the input history kept. An unknown name is rejected with a reason
    that names the allowed values; the old method stays.
``u_min``, ``u_max`` (double, W)
    Input bounds, changeable at run time; validated by the core (``set_bounds``). Every
    status carries the bounds in force at its step (``u_min_w``, ``u_max_w``), so a bag records
    when they changed.
``reg_lam``, ``reg_lam_cv``, ``reg_cv_folds``, ``reg_cv_rule``, ``gddpc_beta2``, ``gddpc_beta3``
    The methods' own weights (:attr:`deepc_ros.control.methods.Method.params`), changeable at run
    time
    (``ros2 param set``): validated like the config (a value out of range is rejected with a
    reason naming the parameter and its range, and nothing changes); otherwise the QP of the
    method they belong to is rebuilt at its next step, the active method and history kept.

and the node's own:

``schedule`` (string, read-only)
    Comma-separated methods, e.g. ``arx,op,bl,iv``: at the first step of closed-loop day d
    (steps counted from the end of identification, 144 per day) the node sets its ``method``
    parameter to entry ``d mod len``, through the same parameter path as ``set-method``. Driven by
    the step index, so a lockstep run is deterministic. Empty (default): no schedule. A method set
    from outside lasts until the next day boundary.
``qos_depth`` (int)
    History depth of publishers and subscriptions (default 1000).
``ident_bag`` (string, read-only)
    A recorder bag (folder or ``.mcap``) of an earlier run: the Hankel data are built from its
    identification phase (:func:`deepc_ros.bags.recorded.identification_from_bag`) instead of
    exciting the plant again; ``ident_steps`` becomes the bag's length. The controller then
    holds ``safe_input`` for Tini warm-up steps and controls from there; a ``schedule`` counts
    its days from step 0. Empty (default): identify online. A bag of several zones
    (``/zone_NN/...``) serves the zone of the node's own namespace. A bag that cannot serve
    fails ``configure`` with a message naming the file (with ``autostart``: the node stops at
    start).

Once the data model is built (after the experiment, or at configure from ``ident_bag``) the node
logs ``identification data: T samples ...; Hankel sha256 <hex>``: equal digests mean bitwise
equal Hankel matrices.

Faults (the logic is in :mod:`deepc_ros.control.faults`, this node only parses messages): a
temperature that is not finite or outside [``temperature_min``, ``temperature_max``], a forecast
of the wrong length or layout, not finite, or with an ambient temperature outside
[``ambient_min``, ``ambient_max``] degC or a solar radiation outside [``solar_min``,
``solar_max``] W/m2 (a finite but absurd value would break the QP), a stamp off the 600 s grid
are *rejected*; the step still runs, with the controller's one-step prediction for the
temperature and the last valid forecast shifted for the forecast. Duplicates, messages for a
past step or far ahead of /clock (out of order) and messages received after the /clock of a
later step (stale, by the middleware's receive times) are ignored. Steps that never ran are
*skipped* and refilled (up to ``max_gap_steps``), a longer gap restarts the history; /clock
going backwards (the plant restarted) restarts it too. Everything is counted in the status
message (``bad_messages`` and one field per reason, ``skipped_steps``, ``time_jumps``,
``substituted_*``, ``filled_steps``, ``history_restarts``, ``safe_inputs``, ``fallbacks``,
``lost_messages``: dropped before the callback ran, from gaps in each publisher's sequence
numbers; ``foreign``, ``timed_out``: below) and in the exit summary; warnings come once per
burst. Health on ``/diagnostics`` every second of wall-clock time (levels in
:mod:`deepc_ros.ros.diagnostics`). ``tini`` and ``tf`` are rejected while running with a reason.
Every command published is finite and inside [``u_min``, ``u_max``].

Source check (the plant's rule for commands, the other way round): /clock, measurements and
forecasts are used only from the node ``plant_name`` (default ``plant``) in this node's
namespace, by each publisher's endpoint id, looked up in the graph once per publisher. Every
other publisher's messages are counted ``foreign`` (status, summary, ``/diagnostics`` WARN) and
never used; another node's /clock never moves this node's time. A publisher whose node name
the graph does not know yet is asked again (at most every ``GRAPH_RETRY_S``); its messages are
kept meanwhile (at most ``UNNAMED_KEEP``) and then used in order if it is the plant, counted
``foreign`` otherwise. ``plant_name`` empty, or a middleware without endpoint ids: no source
check (the value and step checks remain).

A rejected sample never takes its step's slot unless it is the plant's one sample of that step
(the plant publishes one per step and topic): a rejected sample of an unchecked source leaves
the step waiting for a valid one until its deadline, ``sample_timeout`` s after the step's
/clock (lockstep: the plant's /clock of the next step comes first if the plant moves on); only
then is it substituted (``timed_out``). A sample known lost (a gap in the plant publisher's
sequence numbers, or a queue that overflowed after the step's /clock) is substituted at once:
the step is answered without waiting for a timeout. A flood on the measurement topic is drained
``DRAIN_BATCH`` messages per wake-up, so the plant's own sample is not pushed out of the queue.

Lifecycle: a managed node (``rclpy.lifecycle``) with the standard services
``<node>/change_state``, ``<node>/get_state``, ``<node>/get_available_transitions`` (driven by
``deepc-ros lifecycle``, :mod:`deepc_ros.nodes.lifecycle`):

``configure`` (unconfigured -> inactive)
    Reads and validates every parameter, sets up the identification experiment or loads
    ``ident_bag`` (and then builds every QP), creates the loop's publishers and subscriptions.
    A bad value fails the transition (FAILURE, the node stays unconfigured) with a logged
    reason naming it.
``activate`` (inactive -> active)
    Controls: from the next step that arrives, each step is answered with command, reference,
    plans and status.
``deactivate`` (active -> inactive)
    Stops answering: the lockstep plant holds its last input after ``command_timeout``. The
    measurements and forecasts are still taken in and recorded with that held input
    (:meth:`deepc_ros.control.faults.FaultGuard.hold`), so a later ``activate`` continues on a
    consistent history (identification included); a plant restart is handled as when active.
``cleanup`` (inactive -> unconfigured)
    Drops the data model, the QPs and the loop's endpoints (the summary of that configuration
    is logged).
``shutdown`` (any state -> finalized)
    Stops taking in; the process then waits for its subscribers' acknowledgements, prints its
    summary and exits 0. SIGINT and SIGTERM shut down from whatever state the node is in.

``autostart`` (default true) configures and activates in the constructor, so the node starts
controlling as it always did; a configuration error is then raised (the process exits 2 naming
it). An unexpected error in a transition returns ERROR and the node falls back to unconfigured.
"""
from __future__ import annotations

import sys
import time
import traceback
import warnings
from collections import deque
from dataclasses import replace
from typing import Any, Callable, Deque, Dict, List, Optional, Tuple

import numpy as np
import rclpy
from deepc_ros_interfaces.msg import ControllerStatus, Forecast, HeatingCommand, Plan
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Temperature

from deepc_ros.bags.bagfile import BagTruncatedWarning
from deepc_ros.bags.recorded import bag_namespaces, identification_from_bag
from deepc_ros.config import STEPS_PER_DAY, ConfigError
from deepc_ros.control import methods
from deepc_ros.control.controller import ClosedLoopController, StepStatus
from deepc_ros.control.faults import CLOCK, FORECAST, TEMPERATURE, FaultGuard, Ready, StepSync
from deepc_ros.control.settings import ControllerConfig, check_method
from deepc_ros.nodes import common as c
from deepc_ros.nodes.collision import CollisionWatch
from deepc_ros.nodes.polled import PolledGroup, can_take, subscribe, take
from deepc_ros.ros import diagnostics, wire
from deepc_ros.ros.diagnostics import SequenceGaps, publisher_of
from deepc_ros.ros.node_params import (  # noqa: F401 (re-exported)
    ControllerNodeParams, parse_schedule)

NODE_NAME = wire.CONTROLLER_NODE
RUNTIME_PARAMETERS = ControllerNodeParams.runtime_parameters
# Declared writable only so that a change is rejected with a reason instead of "read-only".
HORIZONS = ControllerNodeParams.guarded_parameters
METHOD_PARAMETERS = frozenset(methods.method_params())
_PENDING_LIMIT = 64  # unpaired measurements/forecasts kept (a bound, not a queue)
#: Period [s] of the timer that takes /clock and forecasts when no measurement comes after them
#: (usually they are taken with the measurement, which the plant publishes last; a step that
#: cannot run without its measurement waits for it anyway, and receive times decide what was
#: stale, so this is not urgent: a wake-up of a composed process costs every node in it) ...
POLL_IDLE_S = 0.5
#: ... and while a step has a measurement but still waits for its forecast (or /clock),
POLL_WAITING_S = 0.002
#: at most this long after the measurement.
POLL_WAITING_FOR_S = 0.1
#: A publisher whose node name the graph does not know yet is asked again at its next message,
#: at most this often [s] (a flood from such a publisher must not cost a graph query each).
GRAPH_RETRY_S = 0.05
#: Messages of a publisher the graph has not named yet, kept per publisher until it is named.
UNNAMED_KEEP = 256
#: The source check's verdicts (:meth:`ControllerNode._judge`).
PAIRED, FOREIGN, UNNAMED = "paired", "foreign", "unnamed"
#: Measurements taken from the queue per wake-up (the rest at the next one): a flood of
#: foreign ones is drained at take() speed, so the plant's own sample is not pushed out.
DRAIN_BATCH = 5000
#: What a transition callback reports as FAILURE (the node stays in its state): a bad value or
#: an unusable ident_bag, named in the message. Anything else is ERROR (back to unconfigured).
CONFIGURATION_ERRORS: Tuple[type, ...] = (ConfigError, ParameterException, ValueError)
#: s the process keeps serving its lifecycle services after a shutdown requested through them,
#: so that the caller gets the answer (and a get_state right after it says finalized).
FINALIZED_LINGER_S = 0.3
SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


def scheduled_method(schedule: List[str], ident_steps: int, k: int) -> Optional[str]:
    """The method that ``schedule`` puts in force at step k (None before closed loop or if empty).

    Shared with the tests so that ``run_closed_loop(schedule=...)`` replays the node exactly.
    """
    if not schedule or k < ident_steps:
        return None
    return schedule[((k - ident_steps) // STEPS_PER_DAY) % len(schedule)]


class ControllerNode(LifecycleNode):
    """Pairs each measurement with its forecast, steps the core, publishes command and plan.

    A managed node (module docstring: Lifecycle); with ``autostart`` (default) it is configured
    and active when the constructor returns, and a configuration error is raised from it.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._files = c.node_params_files(kwargs.get("cli_args"))
        self._specs = c.declare_params(self, ControllerNodeParams, self._files)
        #: Every parameter, validated once at configure (deepc_ros/ros/node_params.py); None while
        #: unconfigured, like everything built from it.
        self.params: Optional[ControllerNodeParams] = None
        self.config: Optional[ControllerConfig] = None
        self.ctrl: Optional[ClosedLoopController] = None
        self.guard: Optional[FaultGuard] = None
        self.sync: Optional[StepSync] = None
        self.schedule: List[str] = []
        self._schedule_start = 0
        self._schedule_day: Optional[int] = None
        self._model_logged = False
        self._prepared = False
        self.last_k = -1
        self.errors = 0
        #: Steps taken in while inactive (recorded with the held input, not answered).
        self.inactive_steps = 0
        self._frame_id = ""
        #: Messages lost before a callback ran, per subscribed topic (publishers' sequence gaps).
        self.gaps = SequenceGaps()
        #: The same for the other publishers: a gap there shows the queue overflowed.
        self.foreign_gaps = SequenceGaps()
        self._paired: set = set()  # endpoint ids of the paired plant's publishers
        self._others: Dict[bytes, str] = {}  # other publishers' endpoint ids -> node (logged once)
        self._asked: Dict[bytes, float] = {}  # unnamed publishers -> when the graph was asked
        self._resolved: Dict[str, str] = {}  # topic -> its fully qualified name
        self._temperature_sub: Any = None
        self._overflow: Dict[str, int] = {}  # kind -> receive time after a foreign gap
        self._unnamed: Dict[bytes, Deque[tuple]] = {}  # kept until the graph names them
        self._sim_time_feed = self._own_sim_time()
        self._diag_before: Optional[Dict[str, int]] = None
        self._active = False  # answer the steps (state active)
        self._stopped = False  # shut down: take nothing in any more
        #: The reason the last transition failed (None after one that succeeded).
        self.transition_error: Optional[str] = None
        self._failure: Optional[BaseException] = None
        self._raise_failures = False  # autostart: the constructor raises instead of logging
        self._pub_u = self._pub_ref = self._pub_y_plan = self._pub_u_plan = None
        self._pub_status = None
        self._subscriptions_loop: List[Any] = []
        self._polled_loop: List[Tuple[Any, Callable[[Any, Dict[str, Any]], None]]] = []
        self._poll_timer: Any = None
        self._waiting_since = 0.0  # monotonic time of the last measurement
        # Another live controller of this name on the domain: deepc_ros/nodes/collision.py.
        self.collisions = CollisionWatch(self, "controller")
        self._watching = False
        self._msg_u = HeatingCommand()
        self._msg_ref = Temperature()
        self._msg_y_plan = Plan(step_s=wire.STEP_S)
        self._msg_u_plan = Plan(step_s=wire.STEP_S)
        self._msg_status = ControllerStatus()
        # Registered after declaring, so that it sees only changes made at run time.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Health on /diagnostics, every second of wall-clock time (deepc_ros/ros/diagnostics.py).
        self._diag_timer = c.diagnostics_timer(
            self, self.diagnostic_report,
            lambda: self._frame_id or self.get_namespace().strip("/") or "zone")
        # An unknown key in a params file or -p: refuse to start, whatever autostart says.
        c.check_overrides(self, self._files)
        if self.get_parameter("autostart").value:
            self._autostart()

    def _autostart(self) -> None:
        """Configure and activate now.

        If a transition fails, the node is destroyed and what made it fail is raised (the caller
        never gets the node).
        """
        self._raise_failures = True
        try:
            for trigger in (self.trigger_configure, self.trigger_activate):
                if trigger() != SUCCESS:
                    failure = self._failure or RuntimeError(self.transition_error or "failed")
                    self.destroy_node()
                    raise failure
        finally:
            self._raise_failures = False

    # -- the lifecycle ---------------------------------------------------------------------
    @property
    def lifecycle_state(self) -> str:
        """The current state's label.

        unconfigured, inactive, active, finalized (or a transition state while a callback runs).
        """
        return str(self._state_machine.current_state[1])

    @property
    def finalized(self) -> bool:
        return self.lifecycle_state == "finalized"

    def _transition(self, name: str, body: Callable[[], None]) -> TransitionCallbackReturn:
        """Run a transition's work: SUCCESS, FAILURE (a bad value, named) or ERROR."""
        try:
            body()
        except CONFIGURATION_ERRORS as exc:
            return self._failed(name, exc, FAILURE)
        except Exception as exc:  # noqa: BLE001 (reported, and the node falls back to unconfigured)
            return self._failed(name, exc, ERROR)
        self.transition_error = None
        self._failure = None
        return SUCCESS

    def _failed(self, name: str, exc: BaseException,
                code: TransitionCallbackReturn) -> TransitionCallbackReturn:
        text = (c.explain_start_error(exc, self._files, self.get_fully_qualified_name())
                if isinstance(exc, CONFIGURATION_ERRORS) else f"{type(exc).__name__}: {exc}")
        self.transition_error = f"{name} failed: {text}"
        self._failure = exc
        if name == "configure":
            self._release()  # what this configure had built so far
        if not self._raise_failures:
            log = self.get_logger()
            log.error(self.transition_error)
            if code == ERROR:
                log.error("".join(traceback.format_exception(exc)).rstrip())
        return code

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Read and validate the parameters and the identification data.

        Builds the QPs when the data are there (``ident_bag``) and creates the loop's endpoints.
        """
        return self._transition("configure", self._configure)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Answer every step from the next one on."""
        def body() -> None:
            if super(ControllerNode, self).on_activate(state) != SUCCESS:  # the publishers
                raise RuntimeError("a lifecycle publisher refused to activate")
            self._active = True
            if not self._raise_failures:
                self.get_logger().info(f"active: answering from step {self.last_k + 1}")
        return self._transition("activate", body)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop answering; keep taking the measurements in, with the held input."""
        def body() -> None:
            self._active = False
            super(ControllerNode, self).on_deactivate(state)
            self.get_logger().info(
                f"inactive after step {self.last_k}: no commands (the plant holds its last "
                "input); measurements are still taken in")
        return self._transition("deactivate", body)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop the data model, the QPs and the loop's endpoints."""
        def body() -> None:
            if self.ctrl is not None:
                self.get_logger().info(f"cleanup: {self.summary()}")
            self._release()
        return self._transition("cleanup", body)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop answering and taking in; the process ends after its subscribers' acks."""
        def body() -> None:
            self._active = False
            self._stopped = True
            super(ControllerNode, self).on_shutdown(state)
            self.get_logger().info(f"shutdown from state {state.label}")
        return self._transition("shutdown", body)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """After an unexpected error in a transition: release everything, back to unconfigured."""
        self._active = False
        self._release()
        self.get_logger().error(f"error processing after {self.transition_error}: back to "
                                "unconfigured")
        return SUCCESS

    def destroy_node(self) -> None:
        """Destroy the node and its lifecycle state machine.

        The state machine holds the rcl node: without it the node would stay in the graph until
        it is garbage collected.
        """
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    def shut_down(self) -> None:
        """The shutdown transition from the current primary state (none once finalized)."""
        if self.lifecycle_state in ("unconfigured", "inactive", "active"):
            self.trigger_shutdown()

    def _configure(self) -> None:
        params: ControllerNodeParams = c.params_from_node(self, ControllerNodeParams, self._specs)
        config = params.controller
        ident_bag = params.ident_bag
        ident = None
        zone: Optional[str] = None  # the bag's namespace this controller identifies from
        if ident_bag:
            with warnings.catch_warnings(record=True) as caught:  # to the ROS log instead
                warnings.simplefilter("always", BagTruncatedWarning)
                # A multi-zone bag: this zone's own run (same namespace); BagError names the file.
                spaces = bag_namespaces(ident_bag)
                own = self.get_namespace()
                zone = own if len(spaces) > 1 or (spaces and spaces[0] != "/") else None
                if zone is not None and zone not in spaces:
                    raise ConfigError(f"ident_bag {ident_bag}: no run of namespace {own} in it "
                                      f"(it holds {', '.join(spaces)})")
                ident = identification_from_bag(
                    ident_bag, namespace=zone,
                    plant_name=(params.plant_nodes or (wire.PLANT_NODE,))[0])
                if zone is None and own != "/":
                    self.get_logger().warning(
                        f"ident_bag {ident_bag} holds one run, at the root namespace: {own} "
                        "identifies from it (that plant's seed and size may differ from this "
                        "zone's)")
            for w in caught:
                self.get_logger().warning(f"ident_bag: {w.message}")
            try:
                config = replace(config, ident_steps=ident.T)
                ctrl = ClosedLoopController(config, ident=ident)
            except ValueError as exc:  # too short, not exciting: say which bag
                raise ConfigError(f"ident_bag {ident_bag}: {exc}") from None
        else:
            ctrl = ClosedLoopController(config)
        self.params, self.config, self.ctrl = params, config, ctrl
        self.schedule = list(params.schedule_methods)
        # Schedule days count from the end of identification: step 0 when it came from a bag.
        self._schedule_start = 0 if ident is not None else config.ident_steps
        self._model_logged = False
        if ident is not None:
            self._log_model(f"bag {ident_bag}" + (f", namespace {zone}" if zone else ""))
        self._prepared = False
        self._schedule_day = None
        self.last_k = -1
        self.errors = 0
        self.inactive_steps = 0
        self._frame_id = ""
        # Fault handling (deepc_ros/faults.py): pairing by step, substitution, resynchronisation.
        self.guard = FaultGuard(ctrl)
        self.gaps = SequenceGaps()
        self.foreign_gaps = SequenceGaps()
        self._overflow = {}
        self._unnamed = {}
        self._diag_before = None
        self._stopped = False
        self.sync = StepSync(config.tf, (config.temperature_min, config.temperature_max),
                             log=self.guard.log, can_run=self.guard.can_run,
                             on_restart=self._on_plant_restart, pending_limit=_PENDING_LIMIT,
                             forecast_ranges=((config.ambient_min, config.ambient_max),
                                              (config.solar_min, config.solar_max)),
                             sample_timeout=params.sample_timeout)
        if ctrl.model is not None:
            # Identified before the loop starts (ident_bag): build all four controllers now, not
            # while a lockstep plant waits for a command (a restarted controller must answer
            # within the plant's command_timeout, or its late answer is taken for the next step).
            ctrl.prepare()
            self._prepared = True
        self._create_endpoints(params)

    def _create_endpoints(self, params: ControllerNodeParams) -> None:
        qos = c.loop_qos(params.qos_depth)
        self._pub_u = self.create_lifecycle_publisher(
            HeatingCommand, wire.HEATING_POWER, qos, event_callbacks=c.quiet_events())
        self._pub_ref = self.create_lifecycle_publisher(
            Temperature, wire.REFERENCE, qos, event_callbacks=c.quiet_events())
        if params.collision_check and not self._watching:  # once: it outlives a cleanup
            self._watching = self.collisions.watch(Temperature, wire.REFERENCE, qos)
        self._pub_y_plan = self.create_lifecycle_publisher(
            Plan, wire.PLANNED_OUTPUT, qos, event_callbacks=c.quiet_events())
        self._pub_u_plan = self.create_lifecycle_publisher(
            Plan, wire.PLANNED_INPUT, qos, event_callbacks=c.quiet_events())
        self._pub_status = self.create_lifecycle_publisher(
            ControllerStatus, wire.STATUS, qos, event_callbacks=c.quiet_events())
        # With the middleware's receive times: a sample is stale if it came after a later /clock.
        # One executor wake-up per step: the plant publishes /clock and the forecast before the
        # measurement, so /clock and forecast wait in their queues (a polled group) and are
        # taken when the measurement comes, or by a timer if it does not. A wake-up of rclpy's
        # executor costs this node more than the step's control (the wait set is rebuilt).
        group = PolledGroup()
        self._polled_loop = []
        self._subscriptions_loop = []
        for msg_type, topic, handler in ((Clock, wire.CLOCK, self._on_clock),
                                         (Forecast, wire.FORECAST, self._on_forecast)):
            sub, polled = subscribe(self, msg_type, topic, handler, qos, group)
            if polled:  # (else an rclpy that cannot take: a callback each)
                self._polled_loop.append((sub, handler))
            self._subscriptions_loop.append(sub)
        self._temperature_sub = self.create_subscription(
            Temperature, wire.ZONE_TEMPERATURE, self._on_temperature_message, qos)
        self._subscriptions_loop.append(self._temperature_sub)
        self._resolved = {t: self.resolve_topic_name(t)
                          for t in (wire.CLOCK, wire.FORECAST, wire.ZONE_TEMPERATURE)}
        self._poll_timer = self.create_timer(POLL_IDLE_S, self._poll_tick,
                                             clock=RosClock(clock_type=ClockType.STEADY_TIME))

    def _release(self) -> None:
        """Back to unconfigured: no endpoints of the loop, no model, no QPs."""
        for pub in self.publishers():
            self.destroy_lifecycle_publisher(pub)
        for sub in self._subscriptions_loop:
            self.destroy_subscription(sub)
        self._subscriptions_loop = []
        self._temperature_sub = None
        self._polled_loop = []
        if self._poll_timer is not None:
            self.destroy_timer(self._poll_timer)
            self._poll_timer = None
        self._pub_u = self._pub_ref = self._pub_y_plan = self._pub_u_plan = None
        self._pub_status = None
        self.params = self.config = self.ctrl = self.guard = self.sync = None
        self._active = False

    # -- parameters at run time ------------------------------------------------------------
    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        method: Optional[str] = None
        weights: Dict[str, Any] = {}  # the methods' own parameters (reg_lam, gddpc_beta2, ...)
        ctrl = self.ctrl
        u_min, u_max = (ctrl.u_min, ctrl.u_max) if ctrl is not None else (None, None)
        for p in params:
            if p.name in HORIZONS:
                tini, tf = ((self.config.tini, self.config.tf) if self.config is not None else
                            (self.get_parameter("tini").value, self.get_parameter("tf").value))
                return SetParametersResult(successful=False, reason=(
                    f"{p.name}={p.value!r} rejected: the horizons are read-only while the "
                    f"controller runs (tini={tini}, tf={tf} since start; "
                    "the data model and the plant's forecast depend on them); restart the node "
                    "to change them"))
            if p.name == "method":
                try:
                    method = check_method(p.value if isinstance(p.value, str) else repr(p.value))
                    if ctrl is not None:  # the config may exclude it (affine: a constant column)
                        ctrl.check_runnable(method)
                except ConfigError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            elif p.name in METHOD_PARAMETERS:
                weights[p.name] = None if p.type_ == Parameter.Type.NOT_SET else p.value
            elif p.name in ("u_min", "u_max"):
                hardware = (self.config.u_hardware_max if self.config is not None
                            else self.get_parameter("u_hardware_max").value)
                if not c.is_number(p.value):
                    return SetParametersResult(successful=False, reason=(
                        f"{p.name}={p.value!r}: expected a finite number of W in [0, "
                        f"{hardware:g}]"))
                if p.name == "u_min":
                    u_min = float(p.value)
                else:
                    u_max = float(p.value)
        if weights:  # checked before anything changes: a bad weight keeps every value
            try:
                replace(ctrl.cfg if ctrl is not None else ControllerConfig(), **weights)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if ctrl is None:  # unconfigured: the values are read (and checked) at configure
            return SetParametersResult(successful=True)
        if (u_min, u_max) != (ctrl.u_min, ctrl.u_max):
            try:
                ctrl.set_bounds(u_min, u_max)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.get_logger().info(f"bounds [{u_min:g}, {u_max:g}] W from step {self.last_k + 1}")
        if weights:
            rebuilt = ctrl.set_method_params(**weights)
            self.get_logger().info(
                f"{', '.join(f'{k}={v!r}' for k, v in weights.items())} from step "
                f"{self.last_k + 1} (QP rebuilt: {', '.join(rebuilt) or 'none'})")
        if method is not None and method != ctrl.method:
            ctrl.set_method(method)
            self.get_logger().info(f"method {method} from step {self.last_k + 1}")
        return SetParametersResult(successful=True)

    # -- messages --------------------------------------------------------------------------
    @property
    def bad_messages(self) -> int:
        return self.sync.counts.bad_messages if self.sync is not None else 0

    @staticmethod
    def _received(info: Optional[Dict[str, Any]]) -> Optional[int]:
        t = (info or {}).get("received_timestamp")
        return int(t) if t else None

    @property
    def _taking_in(self) -> bool:
        return self.sync is not None and not self._stopped

    def poll_loop_topics(self) -> int:
        """Take the /clock and forecast messages waiting in their queues, in receive order.

        Returns
        -------
        int
            How many were taken.
        """
        taken: List[Tuple[int, int, Callable[[Any, Dict[str, Any]], None], Any, Dict[str, Any]]]
        taken = []
        for order, (sub, handler) in enumerate(self._polled_loop):
            while True:
                got = take(sub)
                if got is None:
                    break
                msg, info = got
                taken.append((self._received(info) or 0, order, handler, msg, info))
        taken.sort(key=lambda t: (t[0], t[1]))  # (/clock first at equal times)
        for _, _, handler, msg, info in taken:
            handler(msg, info)
        self._check_overflow()
        return len(taken)

    def _on_temperature_message(self, msg: Temperature, info: Dict[str, Any]) -> None:
        """The measurement, after what /clock and forecast brought before it.

        Then every measurement waiting behind it (up to DRAIN_BATCH): a flood of foreign ones
        costs a take() each, not an executor wake-up each, so the plant's sample stays in the
        queue; if the queue overflowed anyway after the step's /clock, the plant's sample is
        known lost (:meth:`StepSync.lost`).
        """
        self.poll_loop_topics()
        self._on_temperature(msg, info)
        sub = self._temperature_sub
        if sub is not None and can_take(sub):
            for _ in range(DRAIN_BATCH):
                got = take(sub)
                if got is None:
                    break
                self._on_temperature(*got)
        self._check_overflow()
        self._waiting_since = time.monotonic()
        self._poll_soon()

    def _poll_tick(self) -> None:
        """The timer: /clock and forecasts that came without a measurement after them.

        And the deadline of a step that waits for a valid sample (``sample_timeout``).
        """
        self.poll_loop_topics()
        if self._unnamed:
            self._judge_unnamed()
        if self._taking_in:
            self._handle(self.sync.expire())
        self._poll_soon()

    def _poll_soon(self) -> None:
        """Poll every POLL_WAITING_S while a measured step waits for its data, else POLL_IDLE_S.

        For at most POLL_WAITING_FOR_S after the measurement: a forecast that never comes is
        the plant's loss; the step is skipped and counted once a later one runs.
        """
        timer = self._poll_timer
        if timer is None:
            return
        now = time.monotonic()
        waiting = (self.sync is not None and self.sync.waiting()
                   and now - self._waiting_since < POLL_WAITING_FOR_S)
        period_s = POLL_WAITING_S if waiting else POLL_IDLE_S
        if self._unnamed:  # messages wait for the graph to name their publisher
            period_s = min(period_s, GRAPH_RETRY_S)
        deadline = self.sync.next_deadline() if self.sync is not None else None
        if deadline is not None:  # wake up at a waiting step's deadline
            period_s = min(period_s, max(deadline - now, POLL_WAITING_S))
        period = int(period_s * 1e9)
        if period != timer.timer_period_ns:
            timer.timer_period_ns = period
            timer.reset()

    def _own_sim_time(self) -> Optional[Callable[[Clock], None]]:
        """Feed ROS time (``use_sim_time``) from the loop's /clock subscription.

        Under ``use_sim_time`` rclpy's TimeSource subscribes to /clock on its own: a second
        executor wake-up per step for a message this node takes anyway. That subscription is
        removed and the TimeSource's ``clock_callback`` is called with each /clock taken (while
        the node is configured). Another rclpy without that attribute keeps its own.
        """
        source = getattr(self, "_time_source", None)
        sub = getattr(source, "_clock_sub", None)
        if sub is None or not hasattr(source, "clock_callback"):
            return None
        self.destroy_subscription(sub)
        source._clock_sub = None
        return source.clock_callback

    # -- the source check: only the paired plant's messages are used ------------------------
    def _judge(self, topic: str, gid: Optional[bytes]) -> Optional[str]:
        """Whose message this is: PAIRED, FOREIGN, UNNAMED, or None (no check possible).

        PAIRED: a publisher of the node ``plant_name`` in this node's namespace (by its endpoint
        id, looked up in the graph once per publisher). FOREIGN: any other node's. UNNAMED: a
        publisher whose node name the graph does not know yet (its name follows the endpoint's
        discovery; asked again at its next message or poll, at most every GRAPH_RETRY_S). None:
        no endpoint id from this middleware, or ``plant_name`` empty (the step and value checks
        remain, as the plant's for commands).
        """
        names = self.params.plant_nodes if self.params is not None else ()
        if gid is None or not names:
            return None
        if gid in self._paired:
            return PAIRED
        if gid in self._others:
            return FOREIGN
        now = time.monotonic()
        if now - self._asked.get(gid, -GRAPH_RETRY_S) < GRAPH_RETRY_S:
            return UNNAMED
        self._asked[gid] = now
        own = self.get_namespace()
        resolved = self._resolved.get(topic, topic)
        for pub in self.get_publishers_info_by_topic(resolved):
            ident = bytes(pub.endpoint_gid)
            if pub.node_name in names and pub.node_namespace == own:
                self._paired.add(ident)
            elif pub.node_name == wire.NODE_NAME_UNKNOWN:
                continue  # not judged yet
            elif ident not in self._others:
                who = f"{pub.node_namespace.rstrip('/')}/{pub.node_name}"
                self._others[ident] = who
                self.get_logger().warning(
                    f"another publisher on {resolved}: node {who}; its messages are ignored "
                    f"(the paired plant is {', '.join(own.rstrip('/') + '/' + n for n in names)})")
        if gid in self._paired:
            self._asked.pop(gid, None)
            return PAIRED
        if gid in self._others:
            self._asked.pop(gid, None)
            return FOREIGN
        return UNNAMED

    def _source(self, kind: str, topic: str, msg: Any,
                info: Optional[Dict[str, Any]]) -> Tuple[bool, Optional[str], Optional[bytes],
                                                         Optional[int]]:
        """(use it?, verdict, gid, sequence number) of one message; a foreign one is counted.

        A message of a publisher whose name is not known yet is kept aside (at most
        UNNAMED_KEEP per publisher) until the graph names it: then it is used in its order if
        the publisher is the plant's, counted ``foreign`` otherwise. So the plant's first
        samples are not lost to discovery order, and another node's never count.
        """
        gid, seq = publisher_of(info)
        verdict = self._judge(topic, gid)
        if verdict == UNNAMED:
            kept = self._unnamed.setdefault(gid, deque())
            if len(kept) >= UNNAMED_KEEP:
                kept.popleft()
                self.sync.foreign(kind, "a publisher not named in the graph (kept too long)")
            kept.append((kind, topic, msg, info))
            return False, verdict, gid, seq
        if gid in self._unnamed:
            self._release_unnamed(gid, verdict)
        if verdict == FOREIGN:
            self._foreign(kind, topic, gid, seq, info)
            return False, verdict, gid, seq
        return True, verdict, gid, seq

    def _release_unnamed(self, gid: bytes, verdict: Optional[str]) -> None:
        """The kept messages of a publisher now named: used (the plant's) or counted foreign."""
        for kind, topic, msg, info in self._unnamed.pop(gid, ()):
            if verdict == FOREIGN:
                self._foreign(kind, topic, gid, publisher_of(info)[1], info)
            else:
                self._use(kind, msg, info, verdict)

    def _judge_unnamed(self) -> None:
        """Ask the graph again about publishers whose messages are kept aside (poll timer)."""
        for gid in list(self._unnamed):
            kind, topic = self._unnamed[gid][0][:2]
            verdict = self._judge(topic, gid)
            if verdict != UNNAMED and gid in self._unnamed:
                self._release_unnamed(gid, verdict)

    def _foreign(self, kind: str, topic: str, gid: Optional[bytes], seq: Optional[int],
                 info: Optional[Dict[str, Any]]) -> None:
        """Count a message that is not the paired plant's; note a gap in its sequence."""
        self.sync.foreign(kind, self._others.get(gid, "a publisher not named in the graph")
                          if gid is not None else "an unknown publisher")
        if self.foreign_gaps.observe(topic, gid, seq) > 0:
            # The queue dropped messages: the plant's sample may have been among them.
            self._overflow[kind] = self._received(info) or 0

    def _check_overflow(self) -> None:
        """After a queue was drained: a plant sample missing behind an overflow is lost."""
        while self._overflow and self._taking_in:
            kind, received_ns = self._overflow.popitem()
            self._handle(self.sync.overflowed(kind, received_ns))

    def _on_clock(self, msg: Clock, info: Optional[Dict[str, Any]] = None) -> None:
        if self.sync is None:  # unconfigured: /clock only feeds the sim time
            if self._sim_time_feed is not None:
                self._sim_time_feed(msg)
            return
        use, verdict, _, _ = self._source(CLOCK, wire.CLOCK, msg, info)
        if use:
            self._use(CLOCK, msg, info, verdict)

    def _on_temperature(self, msg: Temperature, info: Optional[Dict[str, Any]] = None) -> None:
        if not self._taking_in:
            return
        use, verdict, _, _ = self._source(TEMPERATURE, wire.ZONE_TEMPERATURE, msg, info)
        if use:
            self._use(TEMPERATURE, msg, info, verdict)

    def _on_forecast(self, msg: Forecast,
                     info: Optional[Dict[str, Any]] = None) -> None:
        if not self._taking_in:
            return
        use, verdict, _, _ = self._source(FORECAST, wire.FORECAST, msg, info)
        if use:
            self._use(FORECAST, msg, info, verdict)

    def _use(self, kind: str, msg: Any, info: Optional[Dict[str, Any]],
             verdict: Optional[str]) -> None:
        """A message of the paired plant (or of an unchecked source) into the step sync.

        Only the plant's own samples are *final* (:class:`StepSync`): it publishes one per step
        and topic, so a rejected one of them is substituted at once; a rejected sample of an
        unchecked source waits for a valid one until the step's deadline.
        """
        final = verdict == PAIRED
        gid, seq = publisher_of(info)
        if kind != CLOCK and not self._taking_in:
            return  # (a kept message released after the stop)
        if kind == CLOCK:
            if self._sim_time_feed is not None:  # only the plant's time moves this node's
                self._sim_time_feed(msg)
            if not self._taking_in:
                return
            self.gaps.observe(wire.CLOCK, gid, seq)
            ns = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)
            self._handle(self.sync.clock(ns // wire.NS_PER_STEP if ns >= 0 else None,
                                         self._received(info)))
        elif kind == TEMPERATURE:
            self._note_gap(TEMPERATURE, wire.ZONE_TEMPERATURE, gid, seq, final)
            k = wire.step_of_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)
            self._handle(self.sync.temperature(k, msg.temperature, msg.header.frame_id,
                                               self._received(info), final=final))
        else:
            self._note_gap(FORECAST, wire.FORECAST, gid, seq, final)
            k, data, problem = c.read_forecast(msg, self.config.tf)
            self._handle(self.sync.forecast(k, data, problem, self._received(info),
                                            final=final))

    def _note_gap(self, kind: str, topic: str, gid: Optional[bytes], seq: Optional[int],
                  final: bool) -> None:
        """A gap in the plant's own sequence: its sample of the current step may be lost."""
        if self.gaps.observe(topic, gid, seq) > 0 and final:
            self._overflow[kind] = 0  # checked once this message is in (_check_overflow)

    def _on_plant_restart(self, k: int, previous: int) -> None:
        self.last_k = -1
        self.guard.restart(f"/clock jumped back from step {previous} to step {k} (plant "
                           "restarted)", forget=True)

    def _handle(self, events: List[Ready]) -> None:
        for ready in events:
            if self._active:
                self._run(ready)
            else:
                self._take_in(ready)
        log = self.get_logger()
        for level, text in self.guard.log.drain():
            if level == "warning":  # (rclpy fixes a logging call site's severity: two calls)
                log.warning(text)
            else:
                log.info(text)

    def _run(self, ready: Ready) -> None:
        k = ready.k
        self._frame_id = ready.frame_id or self._frame_id
        self._apply_schedule(k)
        try:
            u = self.guard.step(k, ready.y, ready.forecast)
        except (ValueError, ConfigError, np.linalg.LinAlgError) as exc:
            self.errors += 1
            self.get_logger().error(f"step {k} failed, no command sent: {exc}")
            return
        self.last_k = k
        self._publish(self.ctrl.last, u, self._frame_id, ready.skipped)
        self._model_ready("this run's identification")

    def _take_in(self, ready: Ready) -> None:
        """Inactive: record the step with the input the plant holds, answer nothing."""
        k = ready.k
        self._frame_id = ready.frame_id or self._frame_id
        try:
            recorded = self.guard.hold(k, ready.y, ready.forecast)
        except (ValueError, ConfigError, np.linalg.LinAlgError) as exc:
            self.errors += 1
            self.get_logger().error(f"step {k} (inactive) could not be taken in: {exc}")
            return
        if recorded:
            self.last_k = k
            self.inactive_steps += 1
            # The experiment may end here: build the model's QPs while nobody waits for them.
            self._model_ready("this run's identification")

    def _model_ready(self, source: str) -> None:
        if self.ctrl.model is not None and not self._model_logged:
            self._log_model(source)
        if self.ctrl.model is not None and not self._prepared:
            # Build all four controllers now, so that a later swap costs nothing at its step.
            self.ctrl.prepare()
            self._prepared = True

    def _log_model(self, source: str) -> None:
        model = self.ctrl.model
        self.get_logger().info(f"identification data: {model.data.T} samples from {source}; "
                               f"Hankel sha256 {model.blocks.digest()}")
        self._model_logged = True

    def _apply_schedule(self, k: int) -> None:
        method = scheduled_method(self.schedule, self._schedule_start, k)
        if method is None:
            return
        day = (k - self._schedule_start) // STEPS_PER_DAY
        if day != self._schedule_day:
            self._schedule_day = day
            if method != self.ctrl.method:
                result = self.set_parameters([Parameter("method", Parameter.Type.STRING, method)])
                if not result[0].successful:  # cannot happen: the schedule was checked at start
                    self.get_logger().error(f"schedule: {result[0].reason}")

    def _publish(self, s: StepStatus, u: float, frame_id: str, skipped: int = 0) -> None:
        sec, nanosec = wire.step_stamp(s.k)
        cmd = self._msg_u
        cmd.header.stamp.sec, cmd.header.stamp.nanosec = sec, nanosec
        cmd.header.frame_id = frame_id
        cmd.step = int(s.k)
        cmd.power_w = float(u)
        self._pub_u.publish(cmd)  # first: the plant is waiting for it
        ref = self._msg_ref
        ref.header.stamp.sec, ref.header.stamp.nanosec = sec, nanosec
        ref.header.frame_id = frame_id
        ref.temperature = float(s.reference)
        self._pub_ref.publish(ref)
        for msg, values, first, pub in ((self._msg_y_plan, s.y_plan, s.k + 1, self._pub_y_plan),
                                        (self._msg_u_plan, s.u_plan, s.k, self._pub_u_plan)):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.header.frame_id = frame_id
            msg.first_step = int(first)
            msg.values = np.asarray(values, float)
            pub.publish(msg)
        st = self._msg_status
        st.header.stamp.sec, st.header.stamp.nanosec = sec, nanosec
        st.header.frame_id = frame_id
        st.step, st.phase, st.method = int(s.k), s.phase, s.method
        st.u_w, st.reference_degc, st.solve_ms = float(s.u), float(s.reference), float(s.solve_ms)
        st.u_min_w, st.u_max_w = float(self.ctrl.u_min), float(self.ctrl.u_max)
        st.osqp_status, st.iterations = str(s.status), int(s.iterations)
        st.fallback, st.safe_input = bool(s.fallback), bool(s.safe_input)
        st.substituted = bool(self.guard.substituted)
        st.forecast_substituted = bool(self.guard.forecast_substituted)
        st.restarted = bool(self.guard.restarted)
        st.skipped, st.filled = int(skipped), int(self.guard.filled)
        st.fallbacks = int(self.ctrl.fallbacks)
        st.consecutive_fallbacks = int(self.ctrl.consecutive_fallbacks)
        st.failed_steps = int(self.errors)
        # The counts by name (bad_messages among them): the same fields as the message's.
        for name, n in self.sync.counts.as_dict().items():
            setattr(st, name, n)
        for name, n in self.guard.counts.as_dict().items():
            setattr(st, name, n)
        st.lost_messages = int(self.gaps.total)
        self._pub_status.publish(st)

    def diagnostic_counts(self) -> Dict[str, int]:
        """The running totals that /diagnostics reports.

        See :func:`deepc_ros.ros.diagnostics.controller_report`.
        """
        if self.ctrl is None:
            return {}
        return {"steps": int(self.ctrl.steps),
                "fallbacks": int(self.ctrl.fallbacks), "failed_steps": int(self.errors),
                **self.sync.counts.as_dict(), **self.guard.counts.as_dict(),
                "lost_messages": int(self.gaps.total),
                **{f"lost {t}": n for t, n in self.gaps.lost.items()},
                "inactive_steps": int(self.inactive_steps)}

    def diagnostic_report(self) -> diagnostics.Report:
        """This period's health (levels: :mod:`deepc_ros.ros.diagnostics`) and lifecycle state.

        The state is the key-value ``lifecycle_state``; a node that is not active says so first
        in the message.
        """
        state = self.lifecycle_state
        if self.ctrl is None:
            return diagnostics.Report(diagnostics.OK, state, (("lifecycle_state", state),))
        counts = self.diagnostic_counts()
        last = self.ctrl.last
        restarting = (self.guard.counts.history_restarts > 0
                      and self.ctrl.phase == wire.PHASE_WARMUP)
        report = diagnostics.controller_report(
            counts, self._diag_before, safe_input=bool(last is not None and last.safe_input),
            restarting=restarting)
        self._diag_before = counts
        message = report.message if state == "active" else f"{state}: {report.message}"
        return diagnostics.Report(report.level, message,
                                  report.values + (("lifecycle_state", state),))

    def publishers(self) -> tuple:
        return tuple(p for p in (self._pub_u, self._pub_ref, self._pub_y_plan, self._pub_u_plan,
                                 self._pub_status) if p is not None)

    @property
    def ack_timeout(self) -> float:
        """Seconds to wait on stop for every subscriber (the ``ack_timeout`` parameter)."""
        if self.params is not None:
            return self.params.ack_timeout
        return float(self.get_parameter("ack_timeout").value)

    def wait_acked(self, timeout_s: Optional[float] = None) -> bool:
        """Wait until every subscriber (e.g. a recorder that lags) has acknowledged everything.

        At most ``timeout_s`` (default: the ``ack_timeout`` parameter).
        """
        # On stop: a recorder far behind on a saturated machine loses the tail otherwise.
        return c.wait_all_acked(self.publishers(),
                                self.ack_timeout if timeout_s is None else timeout_s)

    def summary(self) -> str:
        fqn = self.get_fully_qualified_name().lstrip("/")
        if self.ctrl is None:
            return f"{fqn}: not configured (state {self.lifecycle_state})"
        return (f"{fqn}: {self.ctrl.steps} steps (last k={self.last_k}, phase "
                f"{self.ctrl.phase}, method {self.ctrl.method}), fallbacks {self.ctrl.fallbacks}, "
                f"bad messages {self.bad_messages}, failed steps {self.errors}; "
                + ", ".join(f"{name.replace('_', ' ')} {n}" for name, n in
                            {**self.sync.counts.as_dict(), **self.guard.counts.as_dict()}.items()
                            if name != "bad_messages")
                + f", lost messages {self.gaps.total}"
                + "".join(f", lost {t} {n}" for t, n in self.gaps.lost.items() if n)
                # (other publishers' messages dropped from a full queue: never used anyway)
                + (f", foreign lost in the queue {self.foreign_gaps.total}"
                   if self.foreign_gaps.total else "")
                + (f", taken in while inactive {self.inactive_steps}" if self.inactive_steps
                   else ""))


def _run(node: ControllerNode, executor: SingleThreadedExecutor, stop: c.StopFlag) -> int:
    while not stop.is_set() and rclpy.ok() and not node.finalized:
        executor.spin_once(timeout_sec=0.1)
    if node.finalized:
        # Shut down through the lifecycle service: let its answer (and a get_state) go out.
        c.wait_until(executor, lambda: False, FINALIZED_LINGER_S, stop)
    else:  # SIGINT/SIGTERM (or a collision): the shutdown transition from where it stands
        node.shut_down()
    if not node.wait_acked():
        node.get_logger().warning(f"not every subscriber acknowledged the last steps within "
                                  f"{node.ack_timeout:g} s (ack_timeout)")
    node.get_logger().info(f"state {node.lifecycle_state}")
    print(node.summary(), flush=True)
    return 0


def main(args: Optional[List[str]] = None) -> int:
    """Run the controller until SIGINT/SIGTERM or its shutdown transition; returns the exit code."""
    return c.run_node(NODE_NAME, args, ControllerNode, _run)


if __name__ == "__main__":
    sys.exit(main())
