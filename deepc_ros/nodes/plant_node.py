# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Plant node ``plant``: the simulated building of the core (:class:`BuildingPlant`) on ROS 2.

Topics (names relative to the node's namespace, except ``/clock``; QoS reliable, volatile,
keep-last ``qos_depth``; one message per 10-minute step; published in this order):

==========================  ================================  ==================================
topic                       type                              content
==========================  ================================  ==================================
``/clock``                  rosgraph_msgs/Clock               simulation time k * 600 s
``disturbance``             deepc_ros_interfaces/Disturbance  measured ambient degC and solar
                                                              W/m2 at step k
``forecast``                deepc_ros_interfaces/Forecast     ambient and solar for steps
                                                              k .. k+horizon-1 (first_step k)
``zone_temperature_true``   sensor_msgs/Temperature           noise-free zone temperature, degC,
                                                              for evaluation only (variance 0)
``zone_temperature``        sensor_msgs/Temperature           measured zone temperature, degC;
                                                              variance = noise variance (K^2)
``heating_power`` (sub)     deepc_ros_interfaces/             command ``power_w``, W, applied
                            HeatingCommand                    over step k
``applied_input``           deepc_ros_interfaces/             what was applied over step k:
                            AppliedInput                      ``power_w`` W, ``held``, ``reason``
                                                              (after the step's command, before
                                                              step k+1's /clock)
``weather_source``          deepc_ros_interfaces/             once, latched (transient_local,
                            WeatherSource                     depth 1), only with weather_file:
                                                              file basename and sha256, start,
                                                              scenario, step_s
==========================  ================================  ==================================

Every message is stamped with its step's simulation time k * 600 s and ``frame_id`` = ``zone``;
the package's own messages also carry the step (``step``, ``first_step``).

Parameters: the fields of :class:`deepc_ros.ros.node_params.PlantNodeParams`, declared from them
(``config/plant.yaml`` is generated from the same fields): the building's
(:class:`deepc_ros.config.PlantConfig`, ``weather.*`` dotted) and the run's (``n_steps``,
``horizon``, the timing below, ``qos_depth``, ``ack_timeout``), all read-only after start.

Timing (parameter ``timing``):

``lockstep``
    Publish step k, wait up to ``command_timeout`` s for one command, apply it and advance.
    Without one, the last input is held, a warning is logged and the step is counted as held.
``realtime``
    A wall-clock timer every ``seconds_per_step`` s applies the latest command received
    (zero-order hold; a step with no fresh command counts as held) and publishes the next step.
    With ``command_deadline`` > 0 a command the plant takes more than that many seconds after
    it published the step (by its executor, monotonic clock) is rejected as late and the step
    is held; 0: until the tick.

Every step, held or not, ends with its ``applied_input``: the power the building integrated,
``held`` and the reason (``command``; held: ``no_command``, ``past_deadline``), so a bag holds
the plant's own count of held steps (``deepc-ros kpi`` reads it; the summary's ``held H``).

Commands (:class:`deepc_ros.sim.commands.CommandGate`): the plant applies a ``heating_power``
message only if its ``step`` is the step waiting for its command (lockstep: the published step
while it waits; realtime: the step shown), its stamp is that step's time, its ``power_w`` is
finite and inside [``actuator_min``, ``actuator_max``] W, and its publisher is the node
``controller_name`` of the plant's namespace (by the publisher's endpoint id). Every other
command is rejected, counted by reason and never applied to any step; another publisher on
the topic is reported once by name.

Before step 0 the plant waits (up to ``startup_timeout`` s) for the controller
(``wait_for_controller``) and for every node in ``wait_for_nodes`` (e.g. ``[recorder]``) to
subscribe to every loop topic, then ``startup_delay`` s for the remote ends of discovery.

The disturbance realisation depends on ``n_steps`` and ``horizon`` (as in the core), so a run
equals the in-process :func:`deepc_ros.sim.loop.run_closed_loop` only with ``n_steps`` =
identification + closed-loop steps and ``horizon`` = the controller's ``tf``.

It exits 0 after ``n_steps`` steps, printing ``plant: finished K of N steps (lockstep), held H,
stale commands S, invalid commands I (by reason: ...), latency ms median / p95 / max, T s loop``
to stdout (stale: late or with no step waiting; invalid: every other reason; the
name with its namespace in a zone: ``zone_02/plant: ...``; latency = publishing a step to
receiving its command, in this process); 1 if stopped early (SIGINT/SIGTERM) or the controller
never showed up.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
from deepc_ros_interfaces.msg import (AppliedInput, Disturbance, Forecast, HeatingCommand,
                                      WeatherSource)
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Temperature

from deepc_ros.config import PlantConfig
from deepc_ros.nodes import common as c
from deepc_ros.nodes.collision import CollisionWatch
from deepc_ros.ros import diagnostics, wire
from deepc_ros.ros.node_params import TIMINGS, PlantNodeParams  # noqa: F401  (TIMINGS re-exported)
from deepc_ros.sim.building import BuildingPlant
from deepc_ros.sim.commands import CommandGate
from deepc_ros.sim.weather import file_sha256

NODE_NAME = wire.PLANT_NODE
#: At most one log line about rejected commands per this many seconds.
REJECT_LOG_S = 5.0
#: The latched profile of ``weather_source``: a late subscriber (the recorder) still gets it.
WEATHER_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                         reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)


def weather_source_msg(config: PlantConfig) -> WeatherSource:
    """The ``weather_source`` message of a plant with a weather file.

    Parameters
    ----------
    config : PlantConfig
        The plant; its ``weather_file`` must be set.

    Returns
    -------
    WeatherSource
        The file's basename and sha256, the start day, the scenario and the step length,
        stamped at step 0.
    """
    msg = WeatherSource(file=Path(config.weather_file).name,
                        sha256=file_sha256(config.weather_file),
                        start=str(config.weather_start), scenario=str(config.scenario),
                        step_s=wire.STEP_S)
    msg.header.frame_id = config.zone
    c.set_stamp(msg, 0)
    return msg


class PlantNode(Node):
    """Publishes what the building shows at each step and applies the heating command."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        files = c.node_params_files(kwargs.get("cli_args"))
        specs = c.declare_params(self, PlantNodeParams, files)
        c.check_overrides(self, files)  # an unknown key in a params file or -p: refuse to start
        #: Every parameter, validated once (deepc_ros/ros/node_params.py).
        self.params: PlantNodeParams = c.params_from_node(self, PlantNodeParams, specs)
        p = self.params
        self.config: PlantConfig = p.plant
        self.n_steps, self.horizon, self.timing = p.n_steps, p.horizon, p.timing
        self.seconds_per_step, self.command_timeout = p.seconds_per_step, p.command_timeout
        self.command_deadline = p.command_deadline  # realtime; 0: until the tick
        self.wait_for_controller = p.wait_for_controller
        self.wait_for_nodes: List[str] = list(p.wait_for_nodes)
        self.startup_timeout, self.startup_delay = p.startup_timeout, p.startup_delay
        # At the end: wait this long for every subscriber (the recorder) to acknowledge all we
        # published; a recorder far behind on a saturated machine loses the tail otherwise.
        self.ack_timeout = p.ack_timeout
        depth = p.qos_depth

        self.plant = BuildingPlant(self.config, self.n_steps, horizon=self.horizon)
        qos = c.loop_qos(depth)
        self._pub_clock = self.create_publisher(
            Clock, wire.CLOCK, qos, event_callbacks=c.quiet_events())
        self._pub_dist = self.create_publisher(
            Disturbance, wire.DISTURBANCE, qos, event_callbacks=c.quiet_events())
        self._pub_forecast = self.create_publisher(
            Forecast, wire.FORECAST, qos, event_callbacks=c.quiet_events())
        # Another live plant of this name on the domain (a second loop):
        # deepc_ros/nodes/collision.py.
        self.collisions = CollisionWatch(self, "plant")
        self._pub_true = self.create_publisher(
            Temperature, wire.ZONE_TEMPERATURE_TRUE, qos, event_callbacks=c.quiet_events())
        if p.collision_check:
            self.collisions.watch(Temperature, wire.ZONE_TEMPERATURE_TRUE, qos)
        self._pub_meas = self.create_publisher(
            Temperature, wire.ZONE_TEMPERATURE, qos, event_callbacks=c.quiet_events())
        self._pub_applied = self.create_publisher(
            AppliedInput, wire.APPLIED_INPUT, qos, event_callbacks=c.quiet_events())
        self.create_subscription(HeatingCommand, wire.HEATING_POWER, self._on_command, qos)

        # Preallocated messages: only the values change per step.
        self._msg_clock = Clock()
        self._msg_dist = Disturbance()
        self._msg_forecast = Forecast(step_s=wire.STEP_S)
        self._msg_true = Temperature()
        self._msg_meas = Temperature()
        self._msg_applied = AppliedInput()
        for msg in (self._msg_dist, self._msg_forecast, self._msg_true, self._msg_meas,
                    self._msg_applied):
            msg.header.frame_id = self.config.zone
        for msg, variance in ((self._msg_true, 0.0), (self._msg_meas, self.config.noise_variance)):
            msg.variance = float(variance)
        # The weather's provenance, once and latched, only with a weather file: a run on the
        # generated weather records exactly the topics it always did.
        self._pub_weather = None
        if self.config.weather_file:
            self._pub_weather = self.create_publisher(WeatherSource, wire.WEATHER_SOURCE,
                                                      WEATHER_QOS)
            self._pub_weather.publish(weather_source_msg(self.config))

        self.u_last = float(self.config.initial_input)  # held until the first command
        self._command: Optional[float] = None
        self._waiting = False  # a published step waits for its command (lockstep)
        self._published_at: Optional[float] = None  # monotonic time the waiting step went out
        self._step_out_at: Optional[float] = None  # the same, kept for the command deadline
        self._missed_deadline = False  # realtime: this step's command came past the deadline
        self.latency_s: List[float] = []  # per step: publish to command received (this process)
        self.held = 0
        self.gate = CommandGate(p.actuator_min, p.actuator_max)
        self._command_topic = self.resolve_topic_name(wire.HEATING_POWER)
        self._paired: set = set()  # endpoint ids of the controller's command publishers
        self._foreign_seen: set = set()  # other publishers on the command topic, reported once
        self._reject_logged_at = -math.inf  # monotonic time of the last rejected-command line
        self.finished = False
        # Health on /diagnostics, every second of wall-clock time (deepc_ros/ros/diagnostics.py).
        self._diag_before: Optional[Dict[str, int]] = None
        self._diag_timer = c.diagnostics_timer(self, self.diagnostic_report,
                                               lambda: self.config.zone)

    # -- messages -------------------------------------------------------------------------
    @property
    def stale(self) -> int:
        """Commands that came too late: for a step already done, or with no step waiting."""
        return self.gate.rejected["late"] + self.gate.rejected["not_waiting"]

    @property
    def invalid(self) -> int:
        """Commands rejected for any other reason (ahead, stamp, value, range, publisher)."""
        return self.gate.rejected_total - self.stale

    def _is_foreign(self, info: Dict[str, Any]) -> bool:
        """True unless the command's publisher is this plant's controller (by endpoint id)."""
        if not self.params.controller_name:
            return False
        gid = info.get("publisher_gid") if info else None
        if not gid:
            return False  # no endpoint id from this middleware: the step and value checks remain
        key = bytes(gid["data"])
        if key in self._paired:
            return False
        if key in self._foreign_seen:
            return True  # known to be another node's: no graph query per message
        # A publisher not seen before: look it up in the graph (only then, not per message).
        for pub in self.get_publishers_info_by_topic(self._command_topic):
            ident = bytes(pub.endpoint_gid)
            if self._is_controller(pub):
                self._paired.add(ident)
            elif pub.node_name == wire.NODE_NAME_UNKNOWN:
                # Its node's name has not come yet (it follows the endpoint's discovery): not
                # judged, asked again at its next command, so a new controller is not
                # taken for another node for good.
                continue
            elif ident not in self._foreign_seen:
                self._foreign_seen.add(ident)
                self.get_logger().error(
                    f"another publisher on {self._command_topic}: node "
                    f"{pub.node_namespace.rstrip('/')}/{pub.node_name}; its commands are rejected")
        return key not in self._paired

    def _is_controller(self, pub: Any) -> bool:
        """Whether a graph endpoint is this plant's controller (``controller_name``, namespace)."""
        return (pub.node_name == self.params.controller_name
                and pub.node_namespace == self.get_namespace())

    def _past_deadline(self) -> bool:
        """Realtime: the step shown was published more than ``command_deadline`` s ago."""
        return (self.timing == "realtime" and self.command_deadline > 0
                and self._step_out_at is not None
                and time.monotonic() - self._step_out_at > self.command_deadline)

    def _on_command(self, msg: HeatingCommand, info: Dict[str, Any]) -> None:
        waiting = self.plant.k if (self._waiting or self.timing == "realtime") else None
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        foreign = self._is_foreign(info)
        past = self._past_deadline()
        reason = self.gate.problem(waiting, msg.step, stamp_ns, msg.power_w, foreign, past)
        if reason == "late" and past and msg.step == waiting and self._command is None:
            self._missed_deadline = True  # the step's own command, too late: held for it
        if reason is not None:
            # At most one line per REJECT_LOG_S, decided here: a call with rclpy's own
            # throttle costs about 3 ms of CPU here even when it prints nothing, 100 times the
            # rest of this callback: under a flood of commands it would starve the executor.
            now = time.monotonic()
            if now - self._reject_logged_at >= REJECT_LOG_S:
                self._reject_logged_at = now
                self.get_logger().warning(
                    f"heating_power for step {msg.step} ({msg.power_w!r} W) rejected: {reason} "
                    f"(waiting for step {waiting}; {self.gate.rejected_total} rejected so far)")
            return
        u = float(msg.power_w)
        if self.timing == "lockstep":
            # The answer to the waiting step: apply it and publish the next step right here, so
            # that many plants can share one executor (zones_node) without a blocking loop.
            self._record_latency()
            self._waiting = False
            self.apply(u)
            if not self.finished:
                self.publish_next()
            return
        if self._command is None:
            self._record_latency()
        self._command = u

    def publish_step(self) -> None:
        """Publish what the plant shows at its current step (forecast before temperature)."""
        obs = self.plant.observe()
        sec, nanosec = wire.step_stamp(obs.k)
        self._msg_clock.clock.sec, self._msg_clock.clock.nanosec = sec, nanosec
        self._pub_clock.publish(self._msg_clock)
        c.publish_weather(obs, (sec, nanosec), self._msg_dist, self._pub_dist, self._msg_forecast,
                          self._pub_forecast)
        for msg, value, pub in ((self._msg_true, obs.y_true, self._pub_true),
                                (self._msg_meas, obs.y_measured, self._pub_meas)):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.temperature = float(value)
            pub.publish(msg)

    def apply(self, u: Optional[float], held_reason: str = wire.HELD_NO_COMMAND) -> None:
        """Advance one step with command u, or hold the last input when there is none.

        Then publish what was applied (``applied_input``; ``held_reason`` when u is None).
        """
        k = self.plant.k
        if u is None:
            self.held += 1
            reason = held_reason
            if self.timing == "lockstep":
                self.get_logger().warning(
                    f"no heating_power for step {k} within {self.command_timeout:g} s: "
                    f"holding {self.u_last:g} W ({self.held} held so far)")
        else:
            self.u_last = u
            reason = wire.APPLIED_COMMAND
        self.plant.step(self.u_last)
        self.publish_applied(k, self.u_last, reason)
        if self.plant.k >= self.n_steps:
            self.finished = True

    def publish_applied(self, k: int, power_w: float, reason: str) -> None:
        """Publish the plant's record of step k: the power integrated over it, held or not."""
        msg = self._msg_applied
        msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)
        msg.step = int(k)
        msg.power_w = float(power_w)
        msg.held = reason != wire.APPLIED_COMMAND
        msg.reason = reason
        self._pub_applied.publish(msg)

    # -- start-up -------------------------------------------------------------------------
    def controller_ready(self) -> bool:
        """Whether the zone's controller takes the measurement and forecast and gives the command.

        The measurement and forecast writers' own matched counts, not the graph's subscriber
        counts: the graph can know a reader before this writer has matched it, and a sample
        written in between is lost (volatile durability). The command side is this node's
        graph (only the controller's writer can know that it matched this reader): a publisher
        of the node ``controller_name`` by name, whose commands the plant then accepts.
        """
        if not (self._pub_meas.get_subscription_count() > 0
                and self._pub_forecast.get_subscription_count() > 0):
            return False
        if not self.params.controller_name:
            return self.count_publishers(wire.HEATING_POWER) > 0
        # The controller by name: its commands are judged by it (an endpoint whose node name
        # has not come yet would be rejected).
        return any(self._is_controller(pub)
                   for pub in self.get_publishers_info_by_topic(self._command_topic))

    def missing_subscriptions(self) -> List[str]:
        """``node: topic`` for every awaited node not yet subscribed to a loop topic."""
        missing = []
        for wanted in self.wait_for_nodes:
            # "recorder" matches that node name in any namespace, "/ns/recorder" only in /ns.
            namespace: Optional[str] = None
            name = wanted
            if "/" in wanted:
                namespace, name = wanted.rsplit("/", 1)
                namespace = namespace or "/"
            for topic in wire.LOOP_TOPICS:
                subs = self.get_subscriptions_info_by_topic(self.resolve_topic_name(topic))
                if not any(s.node_name == name
                           and (namespace is None or s.node_namespace == namespace)
                           for s in subs):
                    missing.append(f"{wanted}: {topic}")
        return missing

    # -- the loops --------------------------------------------------------------------------
    def publish_next(self) -> None:
        """Publish the current step; in lockstep it then waits for its command."""
        self._command = None
        self._missed_deadline = False
        self._waiting = self.timing == "lockstep"
        self._published_at = self._step_out_at = time.monotonic()
        self.publish_step()

    def _record_latency(self) -> None:
        if self._published_at is not None:
            self.latency_s.append(time.monotonic() - self._published_at)
            self._published_at = None

    def start(self) -> None:
        """Publish step 0.

        Lockstep: then the command callback drives the loop; call :meth:`check_timeout` while
        spinning. Realtime: a timer drives it.
        """
        self.publish_next()
        if self.timing == "realtime":
            self.create_timer(self.seconds_per_step, self._tick)

    def check_timeout(self, now: Optional[float] = None) -> None:
        """Lockstep: hold the last input and advance if the command is ``command_timeout`` late."""
        if not self._waiting or self._published_at is None:
            return
        now = time.monotonic() if now is None else now
        if now - self._published_at >= self.command_timeout:
            self._waiting = False
            self._published_at = None
            self.apply(None)
            if not self.finished:
                self.publish_next()

    def run(self, executor: Any, stop: c.StopFlag) -> None:
        """Run the loop of this one plant until it finishes or a stop is requested."""
        self.start()
        while not self.finished and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
            self.check_timeout()

    def _tick(self) -> None:
        if self.finished:
            return
        command = self._command
        self._published_at = None  # a command later than the tick is no answer to this step
        self.apply(command, wire.HELD_PAST_DEADLINE if self._missed_deadline
                   else wire.HELD_NO_COMMAND)
        if not self.finished:
            self.publish_next()

    def diagnostic_counts(self) -> Dict[str, int]:
        """The running totals that /diagnostics reports (deepc_ros.ros.diagnostics.plant_report)."""
        return {"steps": int(self.plant.k), "held": int(self.held),
                "accepted_commands": int(self.gate.accepted),
                "rejected_commands": int(self.gate.rejected_total),
                **{f"rejected_{r}": int(n) for r, n in self.gate.rejected.items()},
                "other_publishers": len(self._foreign_seen)}

    def diagnostic_report(self) -> diagnostics.Report:
        """This period's health (levels: :mod:`deepc_ros.ros.diagnostics`)."""
        counts = self.diagnostic_counts()
        report = diagnostics.plant_report(counts, self._diag_before)
        self._diag_before = counts
        return report

    def publishers(self) -> Tuple[Any, ...]:
        return (self._pub_clock, self._pub_dist, self._pub_forecast, self._pub_true,
                self._pub_meas, self._pub_applied)

    def wait_acked(self, timeout_s: Optional[float] = None) -> bool:
        """Wait until every subscriber (e.g. a recorder that lags) has acknowledged everything.

        At most ``timeout_s`` (default: the ``ack_timeout`` parameter).
        """
        return c.wait_all_acked(self.publishers(),
                                self.ack_timeout if timeout_s is None else timeout_s)

    def latency_ms(self) -> Dict[str, float]:
        """Median, p95 and max of the per-step latency (plant publish to command received), ms."""
        if not self.latency_s:
            return {"median": math.nan, "p95": math.nan, "max": math.nan}
        lat = np.sort(np.asarray(self.latency_s)) * 1e3
        return {"median": float(np.median(lat)), "p95": float(np.percentile(lat, 95)),
                "max": float(lat[-1])}

    def summary(self) -> str:
        """``<ns>/plant: finished K of N steps (lockstep), held H, ..., latency ms ...``."""
        lat = self.latency_ms()
        return (f"{self.get_fully_qualified_name().lstrip('/')}: "
                f"{'finished' if self.finished else 'stopped after'} {self.plant.k} "
                f"of {self.n_steps} steps ({self.timing}), held {self.held}, stale commands "
                f"{self.stale}, invalid commands {self.invalid} (by reason: "
                + ", ".join(f"{r} {n}" for r, n in self.gate.rejected.items())
                + f"), other publishers {len(self._foreign_seen)}, latency ms median "
                f"{lat['median']:.3f} p95 {lat['p95']:.3f} max {lat['max']:.3f}")


def _run(node: PlantNode, executor: SingleThreadedExecutor, stop: c.StopFlag) -> int:
    log = node.get_logger()
    if node.wait_for_controller and not c.wait_until(
            executor, node.controller_ready, node.startup_timeout, stop):
        if not stop.is_set():
            log.error(f"no controller subscribed to {wire.ZONE_TEMPERATURE} and {wire.FORECAST} "
                      f"and publishing {wire.HEATING_POWER} within {node.startup_timeout:g} s")
        return 1
    timed = c.run_loop(node, executor, stop)
    if timed is None:
        return 1
    loop_s, acked_s = timed
    print(f"{node.summary()}, {loop_s:.2f} s loop, {acked_s:.2f} s until acknowledged",
          flush=True)
    return 0 if node.finished else 1


def main(args: Optional[List[str]] = None) -> int:
    """Run the plant for ``n_steps`` steps; returns the process exit code."""
    return c.run_node(NODE_NAME, args, PlantNode, _run)


if __name__ == "__main__":
    sys.exit(main())
