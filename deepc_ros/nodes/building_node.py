# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Building node ``building``: the coupled N-zone building of the core on ROS 2, in lockstep.

One node simulates :class:`deepc_ros.sim.coupled.CoupledBuilding` (the zones' air nodes coupled
through their partitions, one exact zero-order hold of the whole building) and publishes each
zone's plant topics in the zone's namespace ``/zone_NN`` (:mod:`deepc_ros.ros.zones`), the topics
and messages of the single-zone plant (:mod:`deepc_ros.nodes.plant_node`):

==================================  ================================  ==========================
topic (zone i)                      type                              content
==================================  ================================  ==========================
``/zone_NN/clock``                  rosgraph_msgs/Clock               simulation time k * 600 s
                                                                      (one time line, a copy
                                                                      per zone)
``/zone_NN/disturbance``            deepc_ros_interfaces/Disturbance  measured ambient, solar
``/zone_NN/forecast``               deepc_ros_interfaces/Forecast     ambient and solar,
                                                                      k .. k+horizon-1
``/zone_NN/zone_temperature_true``  sensor_msgs/Temperature           zone i's true temperature
``/zone_NN/zone_temperature``       sensor_msgs/Temperature           measured (zone i's noise)
``/zone_NN/heating_power`` (sub)    deepc_ros_interfaces/             zone i's command for
                                    HeatingCommand                    step k
``/zone_NN/applied_input``          deepc_ros_interfaces/             what zone i's heater
                                    AppliedInput                      applied over step k
==================================  ================================  ==========================

Every message is stamped k * 600 s, ``frame_id`` = the zone's name (``zone_01``). Each step
goes out zone by zone in this order: every zone's clock, then every zone's disturbance,
forecast and true temperature, then every zone's measurement (a zone's controller also reads
its neighbours' measurements).

Lockstep: step k is published, then the node waits up to ``command_timeout`` s for every zone's
command; once all have come the building advances with all of them (one step of the coupled
model), each zone's ``applied_input`` goes out and step k + 1 is published. A zone whose command
does not come in time holds its last input (``held`` in its applied input, counted per zone);
the others' commands are applied.

Commands: zone i's ``heating_power`` is applied only from the node ``controller_name`` in the
namespace ``/zone_NN`` (by the publisher's endpoint id, as the single-zone plant pairs with its
controller), for the step waiting, stamped with its time, finite and inside [``actuator_min``,
``actuator_max``] (:class:`deepc_ros.sim.commands.CommandGate`, one per zone); every other one
is counted by reason and never applied to any zone.

Parameters: :class:`deepc_ros.ros.node_params.BuildingNodeParams` (``config/coupled_building.yaml``
generated from it): the zones' PlantConfig (zone i's noise seed ``seed + i - 1``; ``size`` 1),
the layout (``zones``, ``topology``, ``partitions``, ``kappa``; a topology naming a missing
zone or a negative or non-finite ``kappa`` refuses to start, exit 2, naming the value), the
``apertures``, ``n_steps``, ``horizon`` (the controllers' ``tf``) and the timing. The
disturbance realisation depends on ``n_steps`` and ``horizon``, so a run equals the offline
:func:`deepc_ros.sim.coupled_loop.run_controller` only with ``n_steps`` = identification +
closed-loop steps and ``horizon`` = ``tf``.

Before step 0 the node waits (up to ``startup_timeout`` s) until every zone's controller takes
its measurement and forecast and publishes its command (and every neighbour's controller takes
the zone's measurement), and every node of ``wait_for_nodes``
(``[recorder]``) subscribes to every zone's topics. It exits 0 after ``n_steps`` steps,
printing ``building: finished K of N steps (lockstep, Z zones), held H, ..., S steps/s`` and a
line per zone (``zone_01: held H, rejected commands ...``); 1 if stopped early.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
from deepc_ros_interfaces.msg import AppliedInput, Disturbance, Forecast, HeatingCommand
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Temperature

from deepc_ros.nodes import common as c
from deepc_ros.ros import diagnostics, wire
from deepc_ros.ros.node_params import BuildingNodeParams
from deepc_ros.ros.zones import zone_name
from deepc_ros.sim.commands import CommandGate
from deepc_ros.sim.coupled import CoupledBuilding

NODE_NAME = wire.BUILDING_NODE
#: At most one log line about rejected commands per this many seconds.
REJECT_LOG_S = 5.0


class _Zone:
    """One zone's endpoints, preallocated messages, command gate and counts."""

    def __init__(self, node: "BuildingNode", i: int, qos: Any) -> None:
        self.index = i  # 0-based
        self.name = zone_name(i + 1)
        self.namespace = "/" + self.name
        p = node.params

        def pub(msg_type: Any, topic: str) -> Any:
            return node.create_publisher(msg_type, wire.zone_topic(topic, self.namespace), qos,
                                         event_callbacks=c.quiet_events())

        self.pub_clock = pub(Clock, wire.CLOCK)
        self.pub_dist = pub(Disturbance, wire.DISTURBANCE)
        self.pub_forecast = pub(Forecast, wire.FORECAST)
        self.pub_true = pub(Temperature, wire.ZONE_TEMPERATURE_TRUE)
        self.pub_meas = pub(Temperature, wire.ZONE_TEMPERATURE)
        self.pub_applied = pub(AppliedInput, wire.APPLIED_INPUT)
        self.command_topic = wire.zone_topic(wire.HEATING_POWER, self.namespace)
        node.create_subscription(HeatingCommand, self.command_topic,
                                 lambda msg, info: node.on_command(self, msg, info), qos)
        self.msg_clock = Clock()
        self.msg_dist = Disturbance()
        self.msg_forecast = Forecast(step_s=wire.STEP_S)
        self.msg_true = Temperature()
        self.msg_meas = Temperature()
        self.msg_applied = AppliedInput()
        for msg in (self.msg_dist, self.msg_forecast, self.msg_true, self.msg_meas,
                    self.msg_applied):
            msg.header.frame_id = self.name
        self.msg_true.variance = 0.0
        self.msg_meas.variance = float(p.plant.noise_variance)
        self.gate = CommandGate(p.actuator_min, p.actuator_max)
        self.u_last = float(p.plant.initial_input)
        self.command: Optional[float] = None  # this step's command, once accepted
        self.held = 0
        self.paired: set = set()  # endpoint ids of the zone controller's command publishers
        self.foreign_seen: set = set()

    def publishers(self) -> Tuple[Any, ...]:
        return (self.pub_clock, self.pub_dist, self.pub_forecast, self.pub_true, self.pub_meas,
                self.pub_applied)


class BuildingNode(Node):
    """Publishes every zone's step, applies the zones' commands together, advances the building."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        files = c.node_params_files(kwargs.get("cli_args"))
        specs = c.declare_params(self, BuildingNodeParams, files)
        c.check_overrides(self, files)
        #: Every parameter, validated once (deepc_ros/ros/node_params.py).
        self.params: BuildingNodeParams = c.params_from_node(self, BuildingNodeParams, specs)
        p = self.params
        self.cfg = p.coupled()
        self.n_steps, self.horizon = p.n_steps, p.horizon
        self.command_timeout = p.command_timeout
        self.startup_timeout, self.startup_delay = p.startup_timeout, p.startup_delay
        self.ack_timeout = p.ack_timeout
        self.wait_for_nodes: List[str] = list(p.wait_for_nodes)
        self.building = CoupledBuilding(self.cfg, self.n_steps, horizon=self.horizon)
        qos = c.loop_qos(p.qos_depth)
        self.zones = [_Zone(self, i, qos) for i in range(self.cfg.zones)]
        self._waiting = False
        self._published_at: Optional[float] = None
        self._reject_logged_at = -math.inf
        self.latency_s: List[float] = []
        self.finished = False
        self._diag_before: Optional[Dict[str, int]] = None
        self._diag_timer = c.diagnostics_timer(self, self.diagnostic_report, lambda: "building")

    # -- commands ---------------------------------------------------------------------------
    def _is_foreign(self, zone: _Zone, info: Dict[str, Any]) -> bool:
        """True unless the publisher is the zone's controller (by endpoint id, graph once)."""
        gid = info.get("publisher_gid") if info else None
        if not gid:
            return False  # no endpoint id from this middleware: the step and value checks remain
        key = bytes(gid["data"])
        if key in zone.paired:
            return False
        if key in zone.foreign_seen:
            return True
        for pub in self.get_publishers_info_by_topic(zone.command_topic):
            ident = bytes(pub.endpoint_gid)
            if self._is_controller(zone, pub):
                zone.paired.add(ident)
            elif pub.node_name == wire.NODE_NAME_UNKNOWN:
                continue  # not named yet: asked again at its next command
            elif ident not in zone.foreign_seen:
                zone.foreign_seen.add(ident)
                self.get_logger().error(
                    f"another publisher on {zone.command_topic}: node "
                    f"{pub.node_namespace.rstrip('/')}/{pub.node_name}; its commands are rejected")
        return key not in zone.paired

    def _is_controller(self, zone: _Zone, pub: Any) -> bool:
        return (pub.node_name == self.params.controller_name
                and pub.node_namespace == zone.namespace)

    def on_command(self, zone: _Zone, msg: HeatingCommand, info: Dict[str, Any]) -> None:
        """A zone's command: applied with the others' once every zone's has come."""
        waiting = self.building.k if self._waiting and zone.command is None else None
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        reason = zone.gate.problem(waiting, msg.step, stamp_ns, msg.power_w,
                                   self._is_foreign(zone, info))
        if reason is not None:
            now = time.monotonic()
            if now - self._reject_logged_at >= REJECT_LOG_S:
                self._reject_logged_at = now
                self.get_logger().warning(
                    f"{zone.command_topic} for step {msg.step} ({msg.power_w!r} W) rejected: "
                    f"{reason} (waiting for step {self.building.k}; "
                    f"{zone.gate.rejected_total} rejected in {zone.name})")
            return
        zone.command = float(msg.power_w)
        if all(z.command is not None for z in self.zones):
            self._record_latency()
            self._advance()

    def _advance(self) -> None:
        """Apply every zone's command (or hold its last input), step the building, publish."""
        self._waiting = False
        k = self.building.k
        u = np.empty(len(self.zones))
        for z in self.zones:
            if z.command is None:
                z.held += 1
            else:
                z.u_last = z.command
            u[z.index] = z.u_last
        self.building.step(u)
        for z in self.zones:
            m = z.msg_applied
            m.header.stamp.sec, m.header.stamp.nanosec = wire.step_stamp(k)
            m.step = int(k)
            m.power_w = float(z.u_last)
            m.held = z.command is None
            m.reason = wire.HELD_NO_COMMAND if m.held else wire.APPLIED_COMMAND
            z.pub_applied.publish(m)
            z.command = None
        if self.building.k >= self.n_steps:
            self.finished = True
        else:
            self.publish_next()

    # -- steps ------------------------------------------------------------------------------
    def publish_next(self) -> None:
        """Publish the current step of every zone; then wait for their commands."""
        obs = self.building.observe()
        sec, nanosec = wire.step_stamp(obs.k)
        self._waiting = True
        self._published_at = time.monotonic()
        for z in self.zones:
            z.msg_clock.clock.sec, z.msg_clock.clock.nanosec = sec, nanosec
            z.pub_clock.publish(z.msg_clock)
        for z in self.zones:
            c.publish_weather(obs, (sec, nanosec), z.msg_dist, z.pub_dist, z.msg_forecast,
                              z.pub_forecast)
            t = z.msg_true
            t.header.stamp.sec, t.header.stamp.nanosec = sec, nanosec
            t.temperature = float(obs.y_true[z.index])
            z.pub_true.publish(t)
        for z in self.zones:
            m = z.msg_meas
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
            m.temperature = float(obs.y_measured[z.index])
            z.pub_meas.publish(m)

    def _record_latency(self) -> None:
        if self._published_at is not None:
            self.latency_s.append(time.monotonic() - self._published_at)
            self._published_at = None

    def check_timeout(self, now: Optional[float] = None) -> None:
        """Hold the zones whose command is ``command_timeout`` late, apply the others'."""
        if not self._waiting or self._published_at is None:
            return
        now = time.monotonic() if now is None else now
        if now - self._published_at >= self.command_timeout:
            late = [z.name for z in self.zones if z.command is None]
            self.get_logger().warning(
                f"no heating_power for step {self.building.k} within {self.command_timeout:g} s "
                f"from {', '.join(late)}: holding their last input")
            self._published_at = None
            self._advance()

    # -- start-up ---------------------------------------------------------------------------
    def controllers_ready(self) -> bool:
        """Every zone's controller takes its measurement and forecast and publishes commands.

        A zone's measurement is also read by its neighbours' controllers: its writer must have
        matched as many readers as the zone has controllers reading it (its own and its
        neighbours'), or a neighbour would miss step 0 and wait for it.
        """
        for z in self.zones:
            readers = 1 + len(self.cfg.neighbours[z.index])
            if not (z.pub_meas.get_subscription_count() >= readers
                    and z.pub_forecast.get_subscription_count() > 0):
                return False
            if not any(self._is_controller(z, pub)
                       for pub in self.get_publishers_info_by_topic(z.command_topic)):
                return False
        return True

    def missing_subscriptions(self) -> List[str]:
        """``node: topic`` for every awaited node not yet subscribed to a zone's loop topic."""
        missing = []
        for wanted in self.wait_for_nodes:
            for z in self.zones:
                for topic in wire.LOOP_TOPICS:
                    full = wire.zone_topic(topic, z.namespace)
                    if not any(s.node_name == wanted
                               for s in self.get_subscriptions_info_by_topic(full)):
                        missing.append(f"{wanted}: {full}")
        return missing

    def run(self, executor: Any, stop: c.StopFlag) -> None:
        """Publish step 0, then spin (the commands drive the loop) until finished or stopped."""
        self.publish_next()
        while not self.finished and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
            self.check_timeout()

    # -- reports ----------------------------------------------------------------------------
    def diagnostic_counts(self) -> Dict[str, int]:
        """Running totals over the zones (diagnostics.plant_report's keys)."""
        out = {"steps": int(self.building.k), "held": sum(z.held for z in self.zones),
               "accepted_commands": sum(z.gate.accepted for z in self.zones),
               "rejected_commands": sum(z.gate.rejected_total for z in self.zones)}
        for reason in self.zones[0].gate.rejected:
            out[f"rejected_{reason}"] = sum(z.gate.rejected[reason] for z in self.zones)
        out["other_publishers"] = sum(len(z.foreign_seen) for z in self.zones)
        return out

    def diagnostic_report(self) -> diagnostics.Report:
        """This period's health (the plant's rules, counts summed over the zones)."""
        counts = self.diagnostic_counts()
        report = diagnostics.plant_report(counts, self._diag_before)
        self._diag_before = counts
        return report

    def publishers(self) -> Tuple[Any, ...]:
        return tuple(p for z in self.zones for p in z.publishers())

    def wait_acked(self, timeout_s: Optional[float] = None) -> bool:
        """Wait until every subscriber (the recorder) has acknowledged everything."""
        return c.wait_all_acked(self.publishers(),
                                self.ack_timeout if timeout_s is None else timeout_s)

    def summary(self, loop_s: float) -> str:
        """The exit summary: the building's line, then one line per zone."""
        lat = np.sort(np.asarray(self.latency_s)) * 1e3 if self.latency_s else np.array([np.nan])
        steps = self.building.k
        lines = [f"{NODE_NAME}: {'finished' if self.finished else 'stopped after'} {steps} of "
                 f"{self.n_steps} steps (lockstep, {len(self.zones)} zones, kappa "
                 f"{self.cfg.kappa:g}), held {sum(z.held for z in self.zones)}, rejected "
                 f"commands {sum(z.gate.rejected_total for z in self.zones)}, latency ms "
                 f"median {np.median(lat):.3f} p95 {np.percentile(lat, 95):.3f} max "
                 f"{lat[-1]:.3f}, {loop_s:.2f} s loop, "
                 f"{steps / loop_s if loop_s > 0 else float('nan'):.1f} steps/s"]
        for z in self.zones:
            lines.append(f"{z.name}: held {z.held}, rejected commands {z.gate.rejected_total} "
                         "(by reason: " + ", ".join(f"{r} {n}" for r, n in z.gate.rejected.items())
                         + f"), other publishers {len(z.foreign_seen)}")
        return "\n".join(lines)


def _run(node: BuildingNode, executor: SingleThreadedExecutor, stop: c.StopFlag) -> int:
    log = node.get_logger()
    if not c.wait_until(executor, node.controllers_ready, node.startup_timeout, stop):
        if not stop.is_set():
            late = [z.name for z in node.zones
                    if not any(node._is_controller(z, pub) for pub in
                               node.get_publishers_info_by_topic(z.command_topic))]
            log.error(f"not every zone's controller matched within {node.startup_timeout:g} s "
                      f"(missing: {', '.join(late) or 'measurement/forecast subscribers'})")
        return 1
    timed = c.run_loop(node, executor, stop, most_missing=10)
    if timed is None:
        return 1
    print(node.summary(timed[0]), flush=True)
    return 0 if node.finished else 1


def main(args: Optional[List[str]] = None) -> int:
    """Run the building for ``n_steps`` steps; returns the process exit code."""
    return c.run_node(NODE_NAME, args, BuildingNode, _run)


if __name__ == "__main__":
    sys.exit(main())
