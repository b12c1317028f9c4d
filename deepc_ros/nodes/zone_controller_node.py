# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Zone controller node ``controller``: one zone's distributed controller of a coupled building.

The core's :class:`deepc_ros.control.distributed.DistributedZoneController` on ROS 2, one node
per zone in the zone's namespace ``/zone_NN`` (started with ``-r __ns:=/zone_NN -r
/clock:=/zone_NN/clock``), the building being :mod:`deepc_ros.nodes.building_node`.

Topics (relative names in the zone's namespace; QoS reliable, volatile, keep-last
``qos_depth``):

===============================  ===================================  =========================
topic                            type                                 content
===============================  ===================================  =========================
``zone_temperature`` (sub)       sensor_msgs/Temperature              the zone's measurement
``forecast`` (sub)               deepc_ros_interfaces/Forecast        ambient and solar,
                                                                      k .. k+tf-1
``/zone_MM/zone_temperature``    sensor_msgs/Temperature              each neighbour's
(sub)                                                                 measurement (a measured
                                                                      input of the predictor)
``/zone_MM/planned_output``      deepc_ros_interfaces/Plan            each neighbour's planned
(sub)                                                                 temperature: the forecast
                                                                      of that input
``planned_output``               deepc_ros_interfaces/Plan            the zone's planned
                                                                      temperature, k+1 .. k+tf
                                                                      (empty during
                                                                      identification)
``heating_power``                deepc_ros_interfaces/HeatingCommand  the zone's command for k
``reference``                    sensor_msgs/Temperature              set point in force at k
``planned_input``                deepc_ros_interfaces/Plan            planned heating power
``status``                       deepc_ros_interfaces/                step, phase, method,
                                 ControllerStatus                     command, solve, counts
===============================  ===================================  =========================

Each step is published in the order above, the plan first: the neighbours wait for it, the
building for the command. Every message is stamped k * 600 s, ``frame_id`` the zone.

A step k runs once the zone's measurement and forecast and every neighbour's measurement of k
have come, and every neighbour's plan of step k-1 (one exchange per step: that plan, shifted,
is the forecast of the neighbour's temperature), or ``plan_timeout`` s after the zone's own
samples if a plan or a neighbour's measurement is missing: the step then runs with the
neighbour's older plan shifted further (or its measured temperature held, if none came yet),
the missing plan counted ``late``, and a missing neighbour measurement substituted by that
neighbour's plan for step k (or its last temperature, at step 0 the zone's own; counted
``substituted``). A late, lost or bad plan or neighbour measurement never stalls the loop.

Source check (the single-zone controller's ``plant_name`` rule, by each publisher's endpoint
id, looked up in the graph once per publisher): measurements and forecasts are used only from
the node ``plant_name`` (the building, ``/building``); a neighbour's plan only from the node
``neighbour_controller`` in that neighbour's namespace. Anything else is counted ``foreign``
and never used. A neighbour plan of the wrong length, not finite or older than the one held
is counted (by reason) and ignored; an empty plan (a neighbour still identifying) is no plan.
Nothing that does not come from a zone's own neighbour changes its commands.

Counts: the status message (``foreign``: messages and plans of other nodes; ``bad_messages``:
those and the plans ignored for length, non-finite values or age; ``timed_out``: steps run at
``plan_timeout`` without a neighbour's plan of the step before or its measurement;
``substituted_temperatures``: neighbour measurements substituted; ``fallbacks``), the exit
summary (each reason apart) and ``/diagnostics`` (WARN when one grows).

Parameters: :class:`deepc_ros.ros.node_params.ZoneControllerNodeParams`
(``config/zone_controller.yaml`` generated from it): the ControllerConfig fields, the
building's layout (``zones``, ``topology``, ``partitions``, ``kappa``: who the neighbours
are), the node's ``zone`` (which must be its namespace's), ``plant_name``,
``neighbour_controller``, ``plan_timeout``. ``method`` is changeable at run time
(``set-method --node /zone_02/controller iv``): it takes effect at the next step, with the
data model and the received plans kept; an unknown name is rejected with the registered ones.

The process runs until SIGINT/SIGTERM and prints ``zone_02/controller: K steps (phase,
method), fallbacks F, plans late L, plans rejected R (foreign a, length b, non_finite c, old
d), foreign samples S``. A bad parameter (a topology naming a missing zone, a negative or
non-finite kappa, a zone of another namespace) exits 2 naming the value.
"""
from __future__ import annotations

import sys
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
from deepc_ros_interfaces.msg import ControllerStatus, Forecast, HeatingCommand, Plan
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Temperature

from deepc_ros.config import ConfigError
from deepc_ros.control.distributed import DistributedZoneController, ZoneStep
from deepc_ros.control.settings import check_method
from deepc_ros.nodes import common as c
from deepc_ros.ros import diagnostics, wire
from deepc_ros.ros.diagnostics import publisher_of
from deepc_ros.ros.node_params import ZoneControllerNodeParams
from deepc_ros.ros.zones import zone_name

NODE_NAME = wire.CONTROLLER_NODE
#: Steps kept waiting for their samples (a bound, not a queue).
PENDING_LIMIT = 64
#: A publisher whose node the graph has not named yet is asked again at most this often [s];
#: its messages are kept meanwhile (at most UNNAMED_KEEP).
GRAPH_RETRY_S = 0.05
UNNAMED_KEEP = 256
PAIRED, FOREIGN, UNNAMED = "paired", "foreign", "unnamed"


class _Pending:
    """What has come for one step."""

    __slots__ = ("y", "forecast", "neighbours", "complete_at")

    def __init__(self) -> None:
        self.y: Optional[float] = None
        self.forecast: Optional[np.ndarray] = None
        self.neighbours: Dict[int, float] = {}
        self.complete_at: Optional[float] = None  # monotonic time all samples were there


class ZoneControllerNode(Node):
    """Feeds the zone's core with its samples and its neighbours' plans; publishes its step."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        files = c.node_params_files(kwargs.get("cli_args"))
        specs = c.declare_params(self, ZoneControllerNodeParams, files)
        c.check_overrides(self, files)
        self.params: ZoneControllerNodeParams = c.params_from_node(
            self, ZoneControllerNodeParams, specs)
        p = self.params
        own = self.get_namespace()
        if own != "/" + zone_name(p.zone):
            raise ConfigError(f"zone={p.zone} in namespace {own}: expected the namespace "
                              f"/{zone_name(p.zone)} (or the zone number of {own})")
        self.config = p.controller
        self.zone = p.zone - 1
        self.neighbours = p.neighbours
        self.core = DistributedZoneController(self.zone, self.neighbours, p.layout.zones,
                                              self.config)
        self.frame_id = zone_name(p.zone)
        qos = c.loop_qos(p.qos_depth)
        # The plan first: the neighbours wait for it (and the building for the command).
        self._pub_y_plan = self._publisher(Plan, wire.PLANNED_OUTPUT, qos)
        self._pub_u = self._publisher(HeatingCommand, wire.HEATING_POWER, qos)
        self._pub_ref = self._publisher(Temperature, wire.REFERENCE, qos)
        self._pub_u_plan = self._publisher(Plan, wire.PLANNED_INPUT, qos)
        self._pub_status = self._publisher(ControllerStatus, wire.STATUS, qos)
        self._resolved: Dict[str, str] = {}
        self._source: Dict[str, str] = {}  # resolved topic -> the node that may publish it

        def sub(msg_type: Any, topic: str, source: str, handler: Any) -> None:
            resolved = self.resolve_topic_name(topic)
            self._source[resolved] = source
            self.create_subscription(msg_type, topic,
                                     lambda msg, info: self._take(resolved, handler, msg, info),
                                     qos)

        sub(Forecast, wire.FORECAST, p.plant_name, self._on_forecast)
        sub(Temperature, wire.ZONE_TEMPERATURE, p.plant_name,
            lambda msg: self._on_temperature(msg, None))
        for j in self.neighbours:
            ns = "/" + zone_name(j + 1)
            sub(Temperature, wire.zone_topic(wire.ZONE_TEMPERATURE, ns), p.plant_name,
                lambda msg, j=j: self._on_temperature(msg, j))
            sub(Plan, wire.zone_topic(wire.PLANNED_OUTPUT, ns), f"{ns}/{p.neighbour_controller}",
                lambda msg, j=j: self._on_plan(msg, j))
        self._pending: Dict[int, _Pending] = {}
        self._paired: set = set()
        self._others: Dict[bytes, str] = {}
        self._asked: Dict[bytes, float] = {}
        self._unnamed: Dict[bytes, List[Tuple[str, Any, Any]]] = {}
        #: Counts: samples of other nodes, samples that could not be used, steps run at the plan
        #: deadline, steps that raised.
        self.foreign_samples = 0
        self.bad_samples = 0
        self.out_of_order = 0
        self.timed_out = 0
        self.failed_steps = 0
        self.last: Optional[ZoneStep] = None
        self._msg_u = HeatingCommand()
        self._msg_ref = Temperature()
        self._msg_y_plan = Plan(step_s=wire.STEP_S)
        self._msg_u_plan = Plan(step_s=wire.STEP_S)
        self._msg_status = ControllerStatus()
        self._deadline = self.create_timer(p.plan_timeout, self._on_deadline,
                                           clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self._deadline.cancel()
        self._retry = self.create_timer(GRAPH_RETRY_S, self._judge_unnamed,
                                        clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self._retry.cancel()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._diag_before: Optional[Dict[str, int]] = None
        self._diag_timer = c.diagnostics_timer(self, self.diagnostic_report,
                                               lambda: self.frame_id)

    def _publisher(self, msg_type: Any, topic: str, qos: Any) -> Any:
        return self.create_publisher(msg_type, topic, qos, event_callbacks=c.quiet_events())

    # -- the source check -------------------------------------------------------------------
    def _judge(self, topic: str, gid: Optional[bytes]) -> Optional[str]:
        """PAIRED (the topic's source node), FOREIGN, UNNAMED, or None (no endpoint id)."""
        if gid is None:
            return None
        if gid in self._paired:
            return PAIRED
        if gid in self._others:
            return FOREIGN
        now = time.monotonic()
        if now - self._asked.get(gid, -GRAPH_RETRY_S) < GRAPH_RETRY_S:
            return UNNAMED
        self._asked[gid] = now
        wanted = self._source[topic]
        for pub in self.get_publishers_info_by_topic(topic):
            ident = bytes(pub.endpoint_gid)
            if pub.node_name == wire.NODE_NAME_UNKNOWN:
                continue
            who = f"{pub.node_namespace.rstrip('/')}/{pub.node_name}"
            if who == wanted:
                self._paired.add(ident)
            elif ident not in self._others:
                self._others[ident] = who
                self.get_logger().warning(f"another publisher on {topic}: node {who}; its "
                                          f"messages are ignored (the source is {wanted})")
        if gid in self._paired:
            return PAIRED
        return FOREIGN if gid in self._others else UNNAMED

    def _take(self, topic: str, handler: Any, msg: Any, info: Optional[Dict[str, Any]]) -> None:
        gid, _ = publisher_of(info)
        verdict = self._judge(topic, gid)
        if verdict == UNNAMED:  # kept until the graph names its node
            kept = self._unnamed.setdefault(gid, [])
            if len(kept) >= UNNAMED_KEEP:
                kept.pop(0)
                self._count_foreign(topic)
            kept.append((topic, handler, msg))
            if self._retry.is_canceled():
                self._retry.reset()
            return
        if gid in self._unnamed:
            self._release(gid, verdict)
        if verdict == FOREIGN:
            self._count_foreign(topic)
            return
        handler(msg)

    def _count_foreign(self, topic: str) -> None:
        if wire.base_name(topic) == wire.PLANNED_OUTPUT:
            self.core.foreign_plan()
        else:
            self.foreign_samples += 1

    def _release(self, gid: bytes, verdict: Optional[str]) -> None:
        for topic, handler, msg in self._unnamed.pop(gid, []):
            if verdict == FOREIGN:
                self._count_foreign(topic)
            else:
                handler(msg)

    def _judge_unnamed(self) -> None:
        for gid in list(self._unnamed):
            topic = self._unnamed[gid][0][0]
            verdict = self._judge(topic, gid)
            if verdict != UNNAMED:
                self._release(gid, verdict)
        if not self._unnamed:
            self._retry.cancel()

    # -- messages ---------------------------------------------------------------------------
    def _slot(self, k: Optional[int]) -> Optional[_Pending]:
        if k is None:
            self.bad_samples += 1
            return None
        if k <= self.core.last_k:
            self.out_of_order += 1
            return None
        slot = self._pending.get(k)
        if slot is None:
            if len(self._pending) >= PENDING_LIMIT:
                self._pending.pop(min(self._pending))
            slot = self._pending[k] = _Pending()
        return slot

    def _on_temperature(self, msg: Temperature, j: Optional[int]) -> None:
        value = float(msg.temperature)
        if not np.isfinite(value):
            self.bad_samples += 1
            return
        slot = self._slot(wire.step_of_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec))
        if slot is None:
            return
        if j is None:
            slot.y = value
        else:
            slot.neighbours[j] = value
        self._try_run()

    def _on_forecast(self, msg: Forecast) -> None:
        k, data, problem = c.read_forecast(msg, self.config.tf)
        if problem is not None:
            self.bad_samples += 1
            return
        slot = self._slot(k)
        if slot is None:
            return
        slot.forecast = data
        self._try_run()

    def _on_plan(self, msg: Plan, j: int) -> None:
        values = np.asarray(msg.values, dtype=float)
        if values.size == 0:
            return  # the neighbour is identifying: no plan
        self.core.offer_plan(j, int(msg.first_step) - 1, values)
        self._try_run()

    # -- the step ---------------------------------------------------------------------------
    def _try_run(self, deadline: bool = False) -> None:
        k = self.core.last_k + 1
        slot = self._pending.get(k)
        if slot is None or slot.y is None or slot.forecast is None:
            return
        missing = len(slot.neighbours) < len(self.neighbours)
        if (missing or self.core.waiting_for(k)) and not deadline:
            if slot.complete_at is None:  # the deadline counts from the zone's own samples
                slot.complete_at = time.monotonic()
                self._deadline.reset()
            return
        self._deadline.cancel()
        if missing or self.core.waiting_for(k):
            self.timed_out += 1
        del self._pending[k]
        # (NaN: a neighbour's temperature that did not come; the core substitutes it)
        y_nb = np.array([slot.neighbours.get(j, np.nan) for j in self.neighbours])
        try:
            s = self.core.step(k, slot.y, y_nb, slot.forecast)
        except (ValueError, ConfigError, np.linalg.LinAlgError) as exc:
            self.failed_steps += 1
            self.get_logger().error(f"step {k} failed, no command sent: {exc}")
            return
        if s.late:
            self.get_logger().warning(
                f"step {k}: {s.late} neighbour plan(s) of step {k - 1} missing after "
                f"{self.params.plan_timeout:g} s: the older plan is used ({self.core.late} so far)")
        self.last = s
        self._publish(s)
        if k + 1 in self._pending:  # (the next step's samples came meanwhile)
            self._try_run()

    def _on_deadline(self) -> None:
        self._deadline.cancel()
        self._try_run(deadline=True)

    def _publish(self, s: ZoneStep) -> None:
        sec, nanosec = wire.step_stamp(s.k)
        for msg, values, first, pub in ((self._msg_y_plan, s.y_plan, s.k + 1, self._pub_y_plan),):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.header.frame_id = self.frame_id
            msg.first_step = int(first)
            msg.values = np.asarray(values, float)
            pub.publish(msg)
        cmd = self._msg_u
        cmd.header.stamp.sec, cmd.header.stamp.nanosec = sec, nanosec
        cmd.header.frame_id = self.frame_id
        cmd.step = int(s.k)
        cmd.power_w = float(s.u)
        self._pub_u.publish(cmd)
        ref = self._msg_ref
        ref.header.stamp.sec, ref.header.stamp.nanosec = sec, nanosec
        ref.header.frame_id = self.frame_id
        ref.temperature = float(s.reference)
        self._pub_ref.publish(ref)
        m = self._msg_u_plan
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
        m.header.frame_id = self.frame_id
        m.first_step = int(s.k)
        m.values = np.asarray(s.u_plan, float)
        self._pub_u_plan.publish(m)
        st = self._msg_status
        st.header.stamp.sec, st.header.stamp.nanosec = sec, nanosec
        st.header.frame_id = self.frame_id
        st.step, st.phase, st.method = int(s.k), s.phase, s.method
        st.u_w, st.reference_degc, st.solve_ms = float(s.u), float(s.reference), float(s.solve_ms)
        st.u_min_w, st.u_max_w = float(self.config.u_min), float(self.config.u_max)
        st.osqp_status, st.iterations = s.status, int(s.iterations)
        st.fallback = bool(s.fallback)
        st.fallbacks = int(self.core.fallbacks)
        st.failed_steps = int(self.failed_steps)
        counts = self.counts()
        st.foreign = counts["foreign"]
        st.bad_messages = counts["bad_messages"]
        st.out_of_order = int(self.out_of_order)
        st.timed_out = int(self.timed_out)
        st.substituted_temperatures = int(self.core.substituted)
        self._pub_status.publish(st)

    def counts(self) -> Dict[str, int]:
        """Running totals: every reason apart, and the status message's sums."""
        rejected = self.core.rejected
        foreign = self.foreign_samples + rejected["foreign"]
        return {"steps": int(self.core.steps), "fallbacks": int(self.core.fallbacks),
                "failed_steps": int(self.failed_steps), "foreign": int(foreign),
                "bad_messages": int(foreign + self.bad_samples + rejected["length"]
                                    + rejected["non_finite"] + rejected["old"]),
                "out_of_order": int(self.out_of_order), "timed_out": int(self.timed_out),
                "plans_late": int(self.core.late),
                "substituted_temperatures": int(self.core.substituted),
                **{f"plans_{r}": int(n) for r, n in rejected.items()},
                "foreign_samples": int(self.foreign_samples),
                "bad_samples": int(self.bad_samples)}

    # -- parameters at run time -------------------------------------------------------------
    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name != "method":
                continue  # (the others are read-only: rclpy refuses them first)
            try:
                name = check_method(p.value if isinstance(p.value, str) else repr(p.value))
                self.core.set_method(name)
            except (ConfigError, ValueError, np.linalg.LinAlgError) as exc:
                # (a method whose QP cannot be built from this zone's data: the old one stays)
                return SetParametersResult(successful=False, reason=f"method {p.value!r}: {exc}")
            self.get_logger().info(f"method {name} from step {self.core.last_k + 1}")
        return SetParametersResult(successful=True)

    # -- reports ----------------------------------------------------------------------------
    def diagnostic_report(self) -> diagnostics.Report:
        """This period's health: the controller's rules (foreign, timed_out, fallbacks: WARN)."""
        counts = self.counts()
        report = diagnostics.controller_report(counts, self._diag_before)
        self._diag_before = counts
        return report

    def publishers(self) -> Tuple[Any, ...]:
        return (self._pub_y_plan, self._pub_u, self._pub_ref, self._pub_u_plan, self._pub_status)

    def summary(self) -> str:
        """The exit summary line."""
        n = self.counts()
        rejected = self.core.rejected
        return (f"{self.get_fully_qualified_name().lstrip('/')}: {self.core.steps} steps (last "
                f"k={self.core.last_k}, phase {self.core.phase}, method {self.core.method}), "
                f"fallbacks {n['fallbacks']}, failed steps {n['failed_steps']}, plans late "
                f"{n['plans_late']} (steps run at plan_timeout {n['timed_out']}), plans rejected "
                f"{sum(rejected.values())} ("
                + ", ".join(f"{r} {v}" for r, v in rejected.items())
                + f"), stale plan views {self.core.inbox.stale}, neighbour temperatures "
                f"substituted {n['substituted_temperatures']}, foreign samples "
                f"{n['foreign_samples']}, bad samples {n['bad_samples']}, out of order "
                f"{n['out_of_order']}")


def _run(node: ZoneControllerNode, executor: SingleThreadedExecutor, stop: c.StopFlag) -> int:
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)
    if not c.wait_all_acked(node.publishers(), node.params.ack_timeout):
        node.get_logger().warning("not every subscriber acknowledged the last steps within "
                                  f"{node.params.ack_timeout:g} s (ack_timeout)")
    print(node.summary(), flush=True)
    return 0


def main(args: Optional[List[str]] = None) -> int:
    """Run the zone's controller until SIGINT/SIGTERM; returns the exit code."""
    return c.run_node(NODE_NAME, args, ZoneControllerNode, _run)


if __name__ == "__main__":
    sys.exit(main())
