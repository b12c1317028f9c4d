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
``status``               deepc_ros_interfaces/                step, phase, method, u_w,
                         ControllerStatus                     reference_degc, solve_ms,
                                                              osqp_status, iterations, the
                                                              step's flags and the fault counts
=======================  ===================================  ===================================

Every message is stamped with the simulation time k * 600 s of its step and ``frame_id`` = the
zone (the measurement's ``frame_id``).

Parameters: the fields of :class:`deepc_ros.node_params.ControllerNodeParams`, declared from
them (``config/controller.yaml`` is generated from the same fields): every field of
:class:`deepc_ros.config.ControllerConfig` under its own name, nested ones dotted
(``reference.day_setpoint``, ``osqp.eps_abs``), with the core's defaults; ``eps_g`` unset means
eq. bleps. All are read-only after start except:

``method`` (string)
    A name of the method table (``deepc-ros methods``). Changeable at run time (``set-method``, ``ros2 param set``); takes
    effect at the next step, without re-identification (all four QPs are built right after the
    identification) and with the input history kept. An unknown name is rejected with a reason
    that names the allowed values; the old method stays.
``u_min``, ``u_max`` (double, W)
    Input bounds, changeable at run time; validated by the core (``set_bounds``).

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
    stops the node at start with a message naming the file.

Once the data model is built (after the experiment, or at start from ``ident_bag``) the node
logs ``identification data: T samples ...; Hankel sha256 <hex>``: equal digests mean bitwise
equal Hankel matrices.

Faults (the logic is in :mod:`deepc_ros.control.faults`, this node only parses messages): a temperature
that is not finite or outside [``temperature_min``, ``temperature_max``], a forecast of the wrong
length or layout, not finite, or with an ambient temperature outside [``ambient_min``,
``ambient_max``] degC or a solar radiation outside [``solar_min``, ``solar_max``] W/m2 (a finite
but absurd value would break the QP), a stamp off the 600 s grid are *rejected*; the step still runs,
with the controller's one-step prediction for the temperature and the last valid forecast
shifted for the forecast. Duplicates, messages for a past step or far ahead of /clock (out of
order) and messages received after the /clock of a later step (stale, by the middleware's
receive times) are ignored. Steps that never ran are *skipped* and
refilled (up to ``max_gap_steps``), a longer gap restarts the history; /clock going backwards
(the plant restarted) restarts it too. Everything is counted in the status message (``bad_messages``
and one field per reason, ``skipped_steps``, ``time_jumps``, ``substituted_*``, ``filled_steps``,
``history_restarts``, ``safe_inputs``, ``fallbacks``, ``lost_messages``: dropped before the
callback ran, from gaps in each publisher's sequence numbers) and in the exit summary; warnings
come once per burst. Health on ``/diagnostics`` every second of wall-clock time (levels in
:mod:`deepc_ros.diagnostics`). ``tini`` and ``tf`` are rejected while running with a reason. Every command
published is finite and inside [``u_min``, ``u_max``]. Stop with SIGINT or SIGTERM: prints a
summary to stdout, exits 0.
"""
from __future__ import annotations

import sys
import warnings
from dataclasses import replace
from typing import Any, Dict, List, Optional

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Temperature
from deepc_ros_interfaces.msg import ControllerStatus, Forecast, HeatingCommand, Plan

from deepc_ros.config import STEPS_PER_DAY, ConfigError, ControllerConfig, check_method
from deepc_ros.node_params import ControllerNodeParams, parse_schedule  # noqa: F401  (re-exported)
from deepc_ros.control.controller import ClosedLoopController, StepStatus
from deepc_ros.control.faults import FaultGuard, Ready, StepSync
from deepc_ros import diagnostics, wire
from deepc_ros.diagnostics import SequenceGaps, publisher_of
from deepc_ros.nodes import common as c
from deepc_ros.nodes.collision import CollisionWatch
from deepc_ros.bags.bagfile import BagTruncatedWarning
from deepc_ros.bags.recorded import bag_namespaces, identification_from_bag

NODE_NAME = "controller"
RUNTIME_PARAMETERS = ControllerNodeParams.runtime_parameters
# Declared writable only so that a change is rejected with a reason instead of "read-only".
HORIZONS = ControllerNodeParams.guarded_parameters
_PENDING_LIMIT = 64  # unpaired measurements/forecasts kept (a bound, not a queue)


def scheduled_method(schedule: List[str], ident_steps: int, k: int) -> Optional[str]:
    """The method that ``schedule`` puts in force at step k (None before closed loop or if empty).

    Shared with the tests so that ``run_closed_loop(schedule=...)`` replays the node exactly.
    """
    if not schedule or k < ident_steps:
        return None
    return schedule[((k - ident_steps) // STEPS_PER_DAY) % len(schedule)]


class ControllerNode(Node):
    """Pairs each measurement with its forecast, steps the core, publishes command and plan."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        files = c.node_params_files(kwargs.get("cli_args"))
        specs = c.declare_params(self, ControllerNodeParams, files)
        #: Every parameter, validated once (deepc_ros/node_params.py).
        self.params: ControllerNodeParams = c.params_from_node(self, ControllerNodeParams, specs)
        self.config: ControllerConfig = self.params.controller
        self.schedule: List[str] = list(self.params.schedule_methods)
        depth = self.params.qos_depth
        # On stop: wait this long for every subscriber (the recorder) to acknowledge all we
        # published; a recorder far behind on a saturated machine loses the tail otherwise.
        self.ack_timeout = self.params.ack_timeout
        ident_bag = self.params.ident_bag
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
                ident = identification_from_bag(ident_bag, namespace=zone)
                if zone is None and own != "/":
                    self.get_logger().warning(
                        f"ident_bag {ident_bag} holds one run, at the root namespace: {own} "
                        "identifies from it (that plant's seed and size may differ from this "
                        "zone's)")
            for w in caught:
                self.get_logger().warning(f"ident_bag: {w.message}")
            try:
                self.config = replace(self.config, ident_steps=ident.T)
                self.ctrl = ClosedLoopController(self.config, ident=ident)
            except ValueError as exc:  # too short, not exciting: say which bag
                raise ConfigError(f"ident_bag {ident_bag}: {exc}") from None
        else:
            self.ctrl = ClosedLoopController(self.config)
        # Schedule days count from the end of identification: step 0 when it came from a bag.
        self._schedule_start = 0 if ident is not None else self.config.ident_steps
        self._model_logged = False
        if ident is not None:
            self._log_model(f"bag {ident_bag}" + (f", namespace {zone}" if zone else ""))
        self._prepared = False
        self._schedule_day: Optional[int] = None
        self.last_k = -1
        self.errors = 0
        self._frame_id = ""
        # Fault handling (deepc_ros/faults.py): pairing by step, substitution, resynchronisation.
        self.guard = FaultGuard(self.ctrl)
        #: Messages lost before a callback ran, per subscribed topic (publishers' sequence gaps).
        self.gaps = SequenceGaps()
        self._diag_before: Optional[Dict[str, int]] = None
        self.sync = StepSync(self.config.tf,
                             (self.config.temperature_min, self.config.temperature_max),
                             log=self.guard.log, can_run=self.guard.can_run,
                             on_restart=self._on_plant_restart, pending_limit=_PENDING_LIMIT,
                             forecast_ranges=((self.config.ambient_min, self.config.ambient_max),
                                              (self.config.solar_min, self.config.solar_max)))
        if self.ctrl.model is not None:
            # Identified before the loop starts (ident_bag): build all four controllers now, not
            # while a lockstep plant waits for a command (a restarted controller must answer
            # within the plant's command_timeout, or its late answer is taken for the next step).
            self.ctrl.prepare()
            self._prepared = True

        qos = c.loop_qos(depth)
        self._pub_u = self.create_publisher(HeatingCommand, wire.HEATING_POWER, qos)
        # Another live controller of this name on the domain: deepc_ros/nodes/collision.py.
        self.collisions = CollisionWatch(self, "controller")
        self._pub_ref = self.create_publisher(Temperature, wire.REFERENCE, qos)
        if self.params.collision_check:
            self.collisions.watch(Temperature, wire.REFERENCE, qos)
        self._pub_y_plan = self.create_publisher(Plan, wire.PLANNED_OUTPUT, qos)
        self._pub_u_plan = self.create_publisher(Plan, wire.PLANNED_INPUT, qos)
        self._pub_status = self.create_publisher(ControllerStatus, wire.STATUS, qos)
        # With the middleware's receive times: a sample is stale if it came after a later /clock.
        self.create_subscription(Clock, wire.CLOCK, lambda m, i: self._on_clock(m, i), qos)
        self.create_subscription(Temperature, wire.ZONE_TEMPERATURE,
                                 lambda m, i: self._on_temperature(m, i), qos)
        self.create_subscription(Forecast, wire.FORECAST,
                                 lambda m, i: self._on_forecast(m, i), qos)
        self._msg_u = HeatingCommand()
        self._msg_ref = Temperature()
        self._msg_y_plan = Plan(step_s=wire.STEP_S)
        self._msg_u_plan = Plan(step_s=wire.STEP_S)
        self._msg_status = ControllerStatus()
        # Registered after declaring, so that it sees only changes made at run time.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Health on /diagnostics, every second of wall-clock time (deepc_ros/diagnostics.py).
        self._diag_timer = c.diagnostics_timer(
            self, self.diagnostic_report,
            lambda: self._frame_id or self.get_namespace().strip("/") or "zone")
        c.check_overrides(self, files)  # an unknown key in a params file or -p: refuse to start

    # -- parameters at run time ------------------------------------------------------------
    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        method: Optional[str] = None
        u_min, u_max = self.ctrl.u_min, self.ctrl.u_max
        for p in params:
            if p.name in HORIZONS:
                return SetParametersResult(successful=False, reason=(
                    f"{p.name}={p.value!r} rejected: the horizons are read-only while the "
                    f"controller runs (tini={self.config.tini}, tf={self.config.tf} since start; "
                    "the data model and the plant's forecast depend on them); restart the node "
                    "to change them"))
            if p.name == "method":
                try:
                    method = check_method(p.value if isinstance(p.value, str) else repr(p.value))
                except ConfigError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            elif p.name in ("u_min", "u_max"):
                if not c.is_number(p.value):
                    return SetParametersResult(successful=False, reason=(
                        f"{p.name}={p.value!r}: expected a finite number of W in [0, "
                        f"{self.config.u_hardware_max:g}]"))
                if p.name == "u_min":
                    u_min = float(p.value)
                else:
                    u_max = float(p.value)
        if (u_min, u_max) != (self.ctrl.u_min, self.ctrl.u_max):
            try:
                self.ctrl.set_bounds(u_min, u_max)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.get_logger().info(f"bounds [{u_min:g}, {u_max:g}] W from step {self.last_k + 1}")
        if method is not None and method != self.ctrl.method:
            self.ctrl.set_method(method)
            self.get_logger().info(f"method {method} from step {self.last_k + 1}")
        return SetParametersResult(successful=True)

    # -- messages --------------------------------------------------------------------------
    @property
    def bad_messages(self) -> int:
        return self.sync.counts.bad_messages

    @staticmethod
    def _received(info: Optional[Dict[str, Any]]) -> Optional[int]:
        t = (info or {}).get("received_timestamp")
        return int(t) if t else None

    def _on_clock(self, msg: Clock, info: Optional[Dict[str, Any]] = None) -> None:
        self.gaps.observe(wire.CLOCK, *publisher_of(info))
        ns = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)
        self._handle(self.sync.clock(ns // wire.NS_PER_STEP if ns >= 0 else None,
                                     self._received(info)))

    def _on_temperature(self, msg: Temperature, info: Optional[Dict[str, Any]] = None) -> None:
        self.gaps.observe(wire.ZONE_TEMPERATURE, *publisher_of(info))
        k = wire.step_of_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self._handle(self.sync.temperature(k, msg.temperature, msg.header.frame_id,
                                           self._received(info)))

    def _on_forecast(self, msg: Forecast,
                     info: Optional[Dict[str, Any]] = None) -> None:
        self.gaps.observe(wire.FORECAST, *publisher_of(info))
        k, data, problem = c.read_forecast(msg, self.config.tf)
        self._handle(self.sync.forecast(k, data, problem, self._received(info)))

    def _on_plant_restart(self, k: int, previous: int) -> None:
        self.last_k = -1
        self.guard.restart(f"/clock jumped back from step {previous} to step {k} (plant "
                           "restarted)", forget=True)

    def _handle(self, events: List[Ready]) -> None:
        for ready in events:
            self._run(ready)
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
        if self.ctrl.model is not None and not self._model_logged:
            self._log_model("this run's identification")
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
        """The running totals that /diagnostics reports (:func:`deepc_ros.diagnostics.controller_report`)."""
        return {"steps": int(self.ctrl.steps),
                "fallbacks": int(self.ctrl.fallbacks), "failed_steps": int(self.errors),
                **self.sync.counts.as_dict(), **self.guard.counts.as_dict(),
                "lost_messages": int(self.gaps.total),
                **{f"lost {t}": n for t, n in self.gaps.lost.items()}}

    def diagnostic_report(self) -> diagnostics.Report:
        """This period's health (levels: :mod:`deepc_ros.diagnostics`)."""
        counts = self.diagnostic_counts()
        last = self.ctrl.last
        restarting = (self.guard.counts.history_restarts > 0
                      and self.ctrl.phase == wire.PHASE_WARMUP)
        report = diagnostics.controller_report(
            counts, self._diag_before, safe_input=bool(last is not None and last.safe_input),
            restarting=restarting)
        self._diag_before = counts
        return report

    def publishers(self) -> tuple:
        return (self._pub_u, self._pub_ref, self._pub_y_plan, self._pub_u_plan,
                self._pub_status)

    def wait_acked(self, timeout_s: Optional[float] = None) -> bool:
        """Wait until every subscriber (e.g. a recorder that lags) has acknowledged everything,
        at most ``timeout_s`` (default: the ``ack_timeout`` parameter)."""
        return c.wait_all_acked(self.publishers(),
                                self.ack_timeout if timeout_s is None else timeout_s)

    def summary(self) -> str:
        return (f"{self.get_fully_qualified_name().lstrip('/')}: {self.ctrl.steps} steps (last k={self.last_k}, phase "
                f"{self.ctrl.phase}, method {self.ctrl.method}), fallbacks {self.ctrl.fallbacks}, "
                f"bad messages {self.bad_messages}, failed steps {self.errors}; "
                + ", ".join(f"{name.replace('_', ' ')} {n}" for name, n in
                            {**self.sync.counts.as_dict(), **self.guard.counts.as_dict()}.items()
                            if name != "bad_messages")
                + f", lost messages {self.gaps.total}"
                + "".join(f", lost {t} {n}" for t, n in self.gaps.lost.items() if n))


def _run(node: ControllerNode, executor: SingleThreadedExecutor, stop: c.StopFlag) -> int:
    while not stop.is_set() and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
    if not node.wait_acked():
        node.get_logger().warning(f"not every subscriber acknowledged the last steps within "
                                  f"{node.ack_timeout:g} s (ack_timeout)")
    print(node.summary(), flush=True)
    return 0


def main(args: Optional[List[str]] = None) -> int:
    """Run the controller until SIGINT/SIGTERM; returns the process exit code."""
    return c.run_node(NODE_NAME, args, ControllerNode, _run)


if __name__ == "__main__":
    sys.exit(main())
