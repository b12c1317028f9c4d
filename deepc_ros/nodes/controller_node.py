"""Controller node ``controller``: the core's :class:`ClosedLoopController` on ROS 2.

Topics (relative names; QoS reliable, volatile, keep-last ``qos_depth``; one message per step,
published in this order after the step's measurement and forecast have both arrived):

=======================  ===========================  ==========================================
topic                    type                         content
=======================  ===========================  ==========================================
``zone_temperature``     sensor_msgs/Temperature      (sub) measurement y_k, degC; the stamp
                                                      gives k = stamp / 600 s
``forecast``             std_msgs/Float64MultiArray   (sub) [ambient degC, solar W/m2] for steps
                                                      k .. k+tf-1, ``dim[0].label`` names k
``heating_power``        std_msgs/Float64             u_k, W, to apply over step k
``reference``            sensor_msgs/Temperature      set-point in force at step k, degC (stamp
                                                      k * 600 s, variance 0)
``planned_output``       std_msgs/Float64MultiArray   predicted zone temperature for steps
                                                      k+1 .. k+tf, degC (tf x 1; empty outside
                                                      closed-loop control)
``planned_input``        std_msgs/Float64MultiArray   planned heating power for steps
                                                      k .. k+tf-1, W (tf x 1; empty likewise)
``status``               std_msgs/String              JSON: k, phase, method, u, reference,
                                                      solve_ms, status, iterations, fallback,
                                                      safe_input, fallbacks, bad_messages,
                                                      y_plan, u_plan (lists; NaN -> null)
=======================  ===========================  ==========================================

Parameters: every field of :class:`deepc_ros.config.ControllerConfig` under its own name, nested
ones dotted (``reference.day_setpoint``, ``osqp.eps_abs``), with the core's defaults; ``eps_g``
unset means eq. bleps. All are read-only after start except:

``method`` (string)
    arx | op | bl | iv. Changeable at run time (``set-method``, ``ros2 param set``); takes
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

A message that cannot be a step (non-finite temperature, stamp off the 600 s grid, forecast of
the wrong shape or not finite, a step not after the last one) is counted in ``bad_messages``,
warned about (throttled) and skipped: no command is sent for it, so a lockstep plant holds its
input after its timeout. Stop with SIGINT or SIGTERM: prints a summary to stdout, exits 0.
"""
from __future__ import annotations

import json
import math
import sys
from typing import Any, Dict, List, Optional

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64, Float64MultiArray, String

from deepc_ros.config import STEPS_PER_DAY, ConfigError, ControllerConfig, check_method
from deepc_ros.controller import ClosedLoopController, StepStatus
from deepc_ros.nodes import common as c

NODE_NAME = "controller"
RUNTIME_PARAMETERS = ("method", "u_min", "u_max")
_PENDING_LIMIT = 64  # unpaired measurements/forecasts kept (a bound, not a queue)


def parse_schedule(text: str) -> List[str]:
    """``"arx, op"`` -> ["arx", "op"], each checked (ConfigError names the allowed values)."""
    return [check_method(m.strip()) for m in text.split(",") if m.strip()]


def scheduled_method(schedule: List[str], ident_steps: int, k: int) -> Optional[str]:
    """The method that ``schedule`` puts in force at step k (None before closed loop or if empty).

    Shared with the tests so that ``run_closed_loop(schedule=...)`` replays the node exactly.
    """
    if not schedule or k < ident_steps:
        return None
    return schedule[((k - ident_steps) // STEPS_PER_DAY) % len(schedule)]


def _json_list(values: np.ndarray) -> List[Optional[float]]:
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, float)]


class ControllerNode(Node):
    """Pairs each measurement with its forecast, steps the core, publishes command and plan."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        names = c.declare_config(self, ControllerConfig, writable=RUNTIME_PARAMETERS)
        self.config: ControllerConfig = c.config_from_parameters(self, ControllerConfig, names)
        self.schedule = parse_schedule(str(self.declare_parameter(
            "schedule", "", ParameterDescriptor(read_only=True)).value))
        depth = int(self.declare_parameter("qos_depth", 1000,
                                           ParameterDescriptor(read_only=True)).value)
        if depth < 1:
            raise ConfigError(f"qos_depth={depth}: expected >= 1")
        self.ctrl = ClosedLoopController(self.config)
        self._prepared = False
        self._schedule_day: Optional[int] = None
        self.last_k = -1
        self.bad_messages = 0
        self.errors = 0
        self._temperatures: Dict[int, tuple] = {}
        self._forecasts: Dict[int, np.ndarray] = {}

        qos = c.loop_qos(depth)
        self._pub_u = self.create_publisher(Float64, c.HEATING_POWER, qos)
        self._pub_ref = self.create_publisher(Temperature, c.REFERENCE, qos)
        self._pub_y_plan = self.create_publisher(Float64MultiArray, c.PLANNED_OUTPUT, qos)
        self._pub_u_plan = self.create_publisher(Float64MultiArray, c.PLANNED_INPUT, qos)
        self._pub_status = self.create_publisher(String, c.STATUS, qos)
        self.create_subscription(Temperature, c.ZONE_TEMPERATURE, self._on_temperature, qos)
        self.create_subscription(Float64MultiArray, c.FORECAST, self._on_forecast, qos)
        self._msg_u = Float64()
        self._msg_ref = Temperature()
        self._msg_y_plan = c.array_message(self.config.tf, "zone_temperature_degC")
        self._msg_u_plan = c.array_message(self.config.tf, "heating_power_W")
        self._msg_status = String()
        # Registered after declaring, so that it sees only changes made at run time.
        self.add_on_set_parameters_callback(self._on_set_parameters)

    # -- parameters at run time ------------------------------------------------------------
    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        method: Optional[str] = None
        u_min, u_max = self.ctrl.u_min, self.ctrl.u_max
        for p in params:
            if p.name == "method":
                try:
                    method = check_method(p.value if isinstance(p.value, str) else repr(p.value))
                except ConfigError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            elif p.name in ("u_min", "u_max"):
                if not c.is_number(p.value):
                    return SetParametersResult(
                        successful=False, reason=f"{p.name}={p.value!r}: expected a number of W")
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
    def _bad(self, why: str) -> None:
        self.bad_messages += 1
        self.get_logger().warning(f"skipped a message: {why} ({self.bad_messages} so far)",
                                  throttle_duration_sec=5.0)

    def _on_temperature(self, msg: Temperature) -> None:
        k = c.step_of_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)
        y = float(msg.temperature)
        if k is None:
            return self._bad(f"{c.ZONE_TEMPERATURE} stamp {msg.header.stamp.sec}."
                             f"{msg.header.stamp.nanosec:09d} s is not on the 600 s step grid")
        if not math.isfinite(y):
            return self._bad(f"{c.ZONE_TEMPERATURE} {y!r} at step {k} is not finite")
        if k <= self.last_k:
            return self._bad(f"{c.ZONE_TEMPERATURE} for step {k}, already past step {self.last_k}")
        self._temperatures[k] = (y, msg.header.frame_id)
        self._try_step(k)

    def _on_forecast(self, msg: Float64MultiArray) -> None:
        k = c.array_step(msg)
        tf = self.config.tf
        if k is None:
            return self._bad(f"{c.FORECAST} layout does not name its step "
                             f"(dim[0].label {c.STEP_LABEL}<k>, two dims)")
        data = np.asarray(msg.data, dtype=float)
        if data.shape != (2 * tf,) or msg.layout.dim[0].size != tf or msg.layout.dim[1].size != 2:
            return self._bad(f"{c.FORECAST} for step {k} has {data.size} values in "
                             f"{msg.layout.dim[0].size} x {msg.layout.dim[1].size}: "
                             f"expected {tf} x 2")
        if not np.all(np.isfinite(data)):
            return self._bad(f"{c.FORECAST} for step {k} is not finite")
        if k <= self.last_k:
            return self._bad(f"{c.FORECAST} for step {k}, already past step {self.last_k}")
        self._forecasts[k] = data.reshape(tf, 2)
        self._try_step(k)

    def _try_step(self, k: int) -> None:
        if k not in self._temperatures or k not in self._forecasts:
            for pending in (self._temperatures, self._forecasts):
                while len(pending) > _PENDING_LIMIT:
                    pending.pop(min(pending))
            return
        (y, frame_id), forecast = self._temperatures.pop(k), self._forecasts.pop(k)
        for pending in (self._temperatures, self._forecasts):
            for old in [j for j in pending if j < k]:
                del pending[old]  # their partner never came; they can no longer be used
        self._apply_schedule(k)
        try:
            u = self.ctrl.step(k, y, forecast)
        except (ValueError, ConfigError, np.linalg.LinAlgError) as exc:
            self.errors += 1
            self.get_logger().error(f"step {k} failed, no command sent: {exc}")
            return
        self.last_k = k
        self._publish(self.ctrl.last, u, frame_id)
        if self.ctrl.model is not None and not self._prepared:
            # Build all four controllers now, so that a later swap costs nothing at its step.
            self.ctrl.prepare()
            self._prepared = True

    def _apply_schedule(self, k: int) -> None:
        method = scheduled_method(self.schedule, self.config.ident_steps, k)
        if method is None:
            return
        day = (k - self.config.ident_steps) // STEPS_PER_DAY
        if day != self._schedule_day:
            self._schedule_day = day
            if method != self.ctrl.method:
                result = self.set_parameters([Parameter("method", Parameter.Type.STRING, method)])
                if not result[0].successful:  # cannot happen: the schedule was checked at start
                    self.get_logger().error(f"schedule: {result[0].reason}")

    def _publish(self, s: StepStatus, u: float, frame_id: str) -> None:
        self._msg_u.data = float(u)
        self._pub_u.publish(self._msg_u)  # first: the plant is waiting for it
        sec, nanosec = c.step_stamp(s.k)
        ref = self._msg_ref
        ref.header.stamp.sec, ref.header.stamp.nanosec = sec, nanosec
        ref.header.frame_id = frame_id
        ref.temperature = float(s.reference)
        self._pub_ref.publish(ref)
        for msg, values, first, pub in ((self._msg_y_plan, s.y_plan, s.k + 1, self._pub_y_plan),
                                        (self._msg_u_plan, s.u_plan, s.k, self._pub_u_plan)):
            values = np.asarray(values, float)
            msg.data = values
            msg.layout.dim[0].size = values.size
            msg.layout.dim[0].stride = values.size
            c.set_array_step(msg, first)
            pub.publish(msg)
        self._msg_status.data = json.dumps({
            "k": s.k, "phase": s.phase, "method": s.method, "u": s.u, "reference": s.reference,
            "solve_ms": s.solve_ms, "status": s.status, "iterations": int(s.iterations),
            "fallback": bool(s.fallback), "safe_input": bool(s.safe_input),
            "fallbacks": int(self.ctrl.fallbacks), "bad_messages": self.bad_messages,
            "y_plan": _json_list(s.y_plan), "u_plan": _json_list(s.u_plan)})
        self._pub_status.publish(self._msg_status)

    def wait_acked(self, timeout_s: float = 5.0) -> bool:
        return c.wait_all_acked((self._pub_u, self._pub_ref, self._pub_y_plan,
                                 self._pub_u_plan, self._pub_status), timeout_s)

    def summary(self) -> str:
        return (f"{NODE_NAME}: {self.ctrl.steps} steps (last k={self.last_k}, phase "
                f"{self.ctrl.phase}, method {self.ctrl.method}), fallbacks {self.ctrl.fallbacks}, "
                f"bad messages {self.bad_messages}, failed steps {self.errors}")


def main(args: Optional[List[str]] = None) -> int:
    """Run the controller until SIGINT/SIGTERM; returns the process exit code."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = c.StopFlag()
    node: Optional[ControllerNode] = None
    executor: Optional[SingleThreadedExecutor] = None
    try:
        try:
            node = ControllerNode()
        except (ConfigError, ParameterException, ValueError) as exc:
            print(f"{NODE_NAME}: {exc}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        if not node.wait_acked():
            node.get_logger().warning("not every subscriber acknowledged the last steps in 5 s")
        print(node.summary(), flush=True)
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
    return 0


if __name__ == "__main__":
    sys.exit(main())
