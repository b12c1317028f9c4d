# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""``deepc-ros kpi`` on hand-built bags: the bounds in force at each step, the applied input.

Each bag is written message by message with the package's bag writer, in the loop's order
(/clock, the temperatures, the command, the status, the plant's applied input), so every
number it holds is chosen here and every expected figure is worked out by hand beside it:

* saturation counts each command against the bounds the status says were in force at its step
  (the controller's ``u_min`` / ``u_max``, changed at run time), not against [0, 600] W;
* energy and peak are of the power the plant applied: on a held step the input it held, not the
  command that came too late.

The pooled building-control KPIs of several zones have their hand example at the end.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from deepc_ros.bags import kpi as bag_kpi
from deepc_ros.bags.bagfile import BagWriter
from deepc_ros.bags.recorded import RecordedRun, read_run
from deepc_ros.ros import wire

REL = 1e-12  # exact arithmetic up to float rounding
H = 600.0 / 3600.0  # one step [h]
T0 = 1_700_000_000_000_000_000  # publish times [ns]: any host clock


def _stamp(msg, k: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = wire.step_stamp(k)


def write_bag(folder: Path, steps: List[Dict], applied_topic: bool = True) -> Path:
    """A one-zone loop bag; each step: k, phase, u (command), u_min, u_max, applied, held, late.

    ``late``: the command and the status of the step come after the plant's next step (its
    /clock and temperatures): the plant held its last input over the step.
    """
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Temperature

    from deepc_ros_interfaces.msg import AppliedInput, ControllerStatus, HeatingCommand

    w = BagWriter(folder)
    topics = [wire.CLOCK, wire.ZONE_TEMPERATURE_TRUE, wire.ZONE_TEMPERATURE, wire.HEATING_POWER,
              wire.STATUS] + ([wire.APPLIED_INPUT] if applied_topic else [])
    for t in topics:
        w.add_topic(wire.zone_topic(t), wire.TOPIC_TYPES[t])
    t = T0

    def put(topic: str, msg) -> None:
        nonlocal t
        t += 1_000_000  # 1 ms apart, in the order written
        w.write(wire.zone_topic(topic), serialize_message(msg), t, t)

    def plant_shows(k: int) -> None:
        sec, nanosec = wire.step_stamp(k)
        put(wire.CLOCK, Clock(clock=Time(sec=sec, nanosec=nanosec)))
        for topic in (wire.ZONE_TEMPERATURE_TRUE, wire.ZONE_TEMPERATURE):
            m = Temperature(temperature=20.0, variance=0.0)
            _stamp(m, k)
            put(topic, m)

    def controller_answers(s: Dict) -> None:
        cmd = HeatingCommand(step=s["k"], power_w=s["u"])
        _stamp(cmd, s["k"])
        put(wire.HEATING_POWER, cmd)
        st = ControllerStatus(step=s["k"], phase=s["phase"], method=s.get("method", "op"),
                              u_w=s["u"],
                              u_min_w=s["u_min"], u_max_w=s["u_max"], reference_degc=20.0,
                              solve_ms=1.0, osqp_status="solved")
        _stamp(st, s["k"])
        put(wire.STATUS, st)

    def plant_applies(s: Dict) -> None:
        if applied_topic:
            a = AppliedInput(step=s["k"], power_w=s["applied"], held=s["held"],
                             reason=wire.HELD_NO_COMMAND if s["held"] else wire.APPLIED_COMMAND)
            _stamp(a, s["k"])
            put(wire.APPLIED_INPUT, a)

    late: Optional[Dict] = None
    for s in steps:
        plant_shows(s["k"])
        if late is not None:  # the late answer of the step before, after this step began
            controller_answers(late)
            late = None
        if s.get("late"):
            plant_applies(s)  # gave up waiting: held
            late = s
            continue
        controller_answers(s)
        plant_applies(s)
    if late is not None:  # the last step's late answer, after the plant's next step
        plant_shows(steps[-1]["k"] + 1)
        controller_answers(late)
    w.close()
    return folder


def _step(k: int, u: float, lo: float = 0.0, hi: float = 600.0, phase: str = "control",
          applied: Optional[float] = None, held: bool = False, late: bool = False,
          method: str = "op") -> Dict:
    return {"k": k, "phase": phase, "u": u, "u_min": lo, "u_max": hi,
            "applied": u if applied is None else applied, "held": held, "late": late,
            "method": method}


def _ident() -> List[Dict]:
    return [_step(0, 100.0, phase=wire.PHASE_IDENTIFICATION),
            _step(1, 200.0, phase=wire.PHASE_IDENTIFICATION)]


def test_saturation_counts_against_the_bounds_in_force_at_each_step(tmp_path: Path) -> None:
    """Bounds [0, 600] W for steps 2-4, then [100, 400] W from step 5 (changed at run time).

    Commands 600, 0, 300 | 400, 100, 250 W:
    at u_max: step 2 (600 = 600) and step 5 (400 = 400) -> 2 steps = 2/6 h;
    at u_min: step 3 (0 = 0) and step 6 (100 = 100) -> 2 steps = 2/6 h.
    Against [0, 600] W throughout, steps 5 and 6 would not count (1/6 h each side).
    Energy (no held step): (600 + 0 + 300 + 400 + 100 + 250) W * 600 s = 990 kJ = 0.275 kWh.
    """
    steps = _ident() + [_step(2, 600.0), _step(3, 0.0), _step(4, 300.0),
                        _step(5, 400.0, 100.0, 400.0), _step(6, 100.0, 100.0, 400.0),
                        _step(7, 250.0, 100.0, 400.0)]
    run = read_run(write_bag(tmp_path / "bounds", steps))
    lo, hi, source = bag_kpi.input_bounds(run)
    assert source == "status"
    assert list(lo) == [0.0] * 5 + [100.0] * 3 and list(hi) == [600.0] * 5 + [400.0] * 3
    k = bag_kpi.bag_kpis(run, settle_hours=0.0)
    assert k["bounds_from"] == "status"
    cl = k["closed_loop"]
    assert (cl["steps"], cl["held"]) == (6, 0)
    assert cl["saturated_max_h"] == pytest.approx(2 * H, rel=REL)
    assert cl["saturated_min_h"] == pytest.approx(2 * H, rel=REL)
    assert cl["saturated_h"] == pytest.approx(4 * H, rel=REL)
    assert cl["energy_kwh"] == pytest.approx(0.275, rel=REL)
    assert cl["peak_w"] == 600.0


def test_a_bag_without_recorded_bounds_uses_the_default_bounds() -> None:
    """A status without u_min / u_max (a bag recorded before they were): [0, 600] W, said so.

    Commands 600, 0, 400 W at steps 1-3 (step 0 identification): at u_max step 1, at u_min step
    2; 400 W is inside [0, 600]: 1/6 h each side.
    """
    status = [{"k": 0, "phase": "identification", "method": "op", "u": 0.0, "reference": 20.0,
               "solve_ms": 0.0, "fallback": False}]
    status += [{"k": i, "phase": "control", "method": "op", "u": u, "reference": 20.0,
                "solve_ms": 1.0, "fallback": False} for i, u in ((1, 600.0), (2, 0.0), (3, 400.0))]
    run = RecordedRun(path=Path("mem"), truncated=False, message_count=0, topics={},
                      k=np.arange(4), status=status, y_true=dict.fromkeys(range(4), 20.0),
                      y_measured=dict.fromkeys(range(4), 20.0))
    k = bag_kpi.bag_kpis(run, settle_hours=0.0)
    assert k["bounds_from"] == "defaults"
    assert k["closed_loop"]["saturated_max_h"] == pytest.approx(H, rel=REL)
    assert k["closed_loop"]["saturated_min_h"] == pytest.approx(H, rel=REL)


HELD_STEPS = _ident() + [_step(2, 200.0), _step(3, 300.0),
                         # the command (500 W) came too late: the plant held 300 W
                         _step(4, 500.0, applied=300.0, held=True, late=True),
                         _step(5, 100.0)]


def test_energy_and_peak_are_of_the_applied_input_on_held_steps(tmp_path: Path) -> None:
    """Commands 200, 300, 500 (late), 100 W; applied 200, 300, 300 (held), 100 W.

    Energy: (200 + 300 + 300 + 100) W * 600 s = 540 kJ = 0.15 kWh (the commands: 1100 W * 600 s
    = 0.18333 kWh). Peak: 300 W applied (the late command's 500 W never reached the heater).
    Smoothness and saturation stay of the controller's commands.
    """
    run = read_run(write_bag(tmp_path / "held", HELD_STEPS))
    assert run.held_from == "applied_input" and [k for k, h in run.held.items() if h] == [4]
    assert list(bag_kpi.applied_power(run)) == [100.0, 200.0, 200.0, 300.0, 300.0, 100.0]
    cl = bag_kpi.bag_kpis(run, settle_hours=0.0)["closed_loop"]
    assert (cl["steps"], cl["held"]) == (4, 1)
    assert cl["energy_kwh"] == pytest.approx(0.15, rel=REL)
    assert cl["peak_w"] == 300.0
    # smoothness of the commands u = [200, 300, 500, 100]: mean 275, d = [-75, 25, 225, -175]
    # num = -1875 + 5625 - 39375 = -35625; den = 5625 + 625 + 50625 + 30625 = 87500
    assert cl["smoothness"] == pytest.approx(-35625.0 / 87500.0, rel=REL)


def test_held_steps_inferred_from_publish_times_apply_the_input_before(tmp_path: Path) -> None:
    """Without the plant's records the held step is inferred and the held power is step 3's."""
    run = read_run(write_bag(tmp_path / "inferred", HELD_STEPS, applied_topic=False))
    assert run.held_from == "publish_times" and [k for k, h in run.held.items() if h] == [4]
    assert list(bag_kpi.applied_power(run)) == [100.0, 200.0, 200.0, 300.0, 300.0, 100.0]
    cl = bag_kpi.bag_kpis(run, settle_hours=0.0)["closed_loop"]
    assert cl["energy_kwh"] == pytest.approx(0.15, rel=REL) and cl["peak_w"] == 300.0


def test_kpi_command_prints_the_applied_energy(tmp_path: Path, capsys) -> None:
    """``deepc-ros kpi BAG --json``: the same figures through the command line."""
    import json

    bag = write_bag(tmp_path / "held", HELD_STEPS)
    assert bag_kpi.main([str(bag), "--settle-hours", "0", "--json",
                         str(tmp_path / "k.json")]) == 0
    cl = json.loads((tmp_path / "k.json").read_text())["closed_loop"]
    assert cl["energy_kwh"] == pytest.approx(0.15, rel=REL) and cl["peak_w"] == 300.0
    assert "applied" in capsys.readouterr().out


# --------------------------------------------------------------------------------------------
# Several zones: the building-control KPIs pooled over the zones
# --------------------------------------------------------------------------------------------

def _zone(u: List[float], e: List[float], solve: List[float], bounds=(0.0, 600.0),
          applied: Optional[Dict[int, float]] = None) -> RecordedRun:
    """Step 0 identification, steps 1.. control at reference 20 with true error e."""
    lo, hi = bounds
    status = [{"k": 0, "phase": "identification", "method": "op", "u": 0.0, "u_min": lo,
               "u_max": hi, "reference": 20.0, "solve_ms": 0.0, "fallback": False}]
    y = {0: 20.0}
    for i, (ui, ei, si) in enumerate(zip(u, e, solve), start=1):
        status.append({"k": i, "phase": "control", "method": "op", "u": ui, "u_min": lo,
                       "u_max": hi, "reference": 20.0, "solve_ms": si, "fallback": False})
        y[i] = 20.0 + ei
    run = RecordedRun(path=Path("mem"), truncated=False, message_count=0, topics={},
                      k=np.arange(len(status)), status=status, y_true=y, y_measured=dict(y))
    if applied is not None:
        run.applied = {0: 0.0, **{i: float(ui) for i, ui in enumerate(u, start=1)}, **applied}
        run.held = {k: k in applied for k in run.applied}
        run.held_from = "applied_input"
    return run


def test_pooled_building_kpis_over_zones_by_hand() -> None:
    """Two zones, three closed-loop steps each (no settling).

    Zone A, bounds [0, 600]: u = 600, 300, 0 W; true error 0, +2, -3 K (comfort band +-1 K:
    outside by 0, 1, 2 K); solve 1, 2, 3 ms.
    Zone B, bounds [50, 450]: u = 450, 450, 200 W, step 2 held at 450 W (the late command was
    450 W too), step 3 applied 200 W; error +1.5, 0, 0 K (outside by 0.5, 0, 0); solve 4, 5, 6.

    discomfort (trapezoid, dt = 1/6 h): A (0 + 1)/2 + (1 + 2)/2 = 2 -> 2/6 K h;
    B (0.5 + 0)/2 + 0 = 0.25 -> 0.25/6 K h; total (2 + 0.25)/6 = 0.375 K h.
    energy: A 900 W steps, B 1100 W steps: 2000 * 600 s / 3.6e6 = 1/3 kWh.
    peak: the largest zone peak: 600 W (A); B's is 450 W.
    at u_max: A step 1 (600), B steps 1, 2 (450 = its u_max) -> 3/6 h; at u_min: A step 3 (0)
    -> 1/6 h (B's 200 W is above its 50 W); saturated 4/6 h.
    time ratio: mean of the six solve times 3.5 ms / 600 s = 3.5e-3 / 600.
    """
    a = _zone([600.0, 300.0, 0.0], [0.0, 2.0, -3.0], [1.0, 2.0, 3.0])
    b = _zone([450.0, 450.0, 200.0], [1.5, 0.0, 0.0], [4.0, 5.0, 6.0], bounds=(50.0, 450.0),
              applied={2: 450.0})
    z = bag_kpi.zones_kpis({"/zone_a": a, "/zone_b": b}, settle_hours=0.0)
    total = z["total"]
    assert total["zones"] == 2 and total["steps"] == 6
    assert total["tdis_kh"] == pytest.approx(2.25 / 6.0, rel=REL)
    assert total["energy_kwh"] == pytest.approx(2000.0 * 600.0 / 3.6e6, rel=REL)
    assert total["peak_w"] == 600.0
    assert total["saturated_max_h"] == pytest.approx(3 * H, rel=REL)
    assert total["saturated_min_h"] == pytest.approx(1 * H, rel=REL)
    assert total["saturated_h"] == pytest.approx(4 * H, rel=REL)
    assert total["time_ratio"] == pytest.approx(3.5e-3 / 600.0, rel=REL)
    # per zone, the same figures on their own
    zb = z["zones"]["/zone_b"]["closed_loop"]
    assert zb["saturated_max_h"] == pytest.approx(2 * H, rel=REL)
    assert zb["energy_kwh"] == pytest.approx(1100.0 * 600.0 / 3.6e6, rel=REL)
    # the method over the zones that ran it: both, so the total again
    assert z["methods"]["op"]["energy_kwh"] == pytest.approx(total["energy_kwh"], rel=REL)


def test_pooled_energy_takes_each_zones_applied_input() -> None:
    """Zone B's step 2 held 450 W while its late command said 100 W: energy counts 450 W.

    A: 600 + 300 + 0 = 900; B: 450 + 450 (held) + 200 = 1100; total 2000 W steps = 1/3 kWh
    (the commands would give 900 + 450 + 100 + 200 = 1650 W steps = 0.275 kWh).
    """
    a = _zone([600.0, 300.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    b = _zone([450.0, 100.0, 200.0], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], applied={2: 450.0})
    total = bag_kpi.zones_kpis({"/zone_a": a, "/zone_b": b}, settle_hours=0.0)["total"]
    assert total["energy_kwh"] == pytest.approx(2000.0 * 600.0 / 3.6e6, rel=REL)
    assert total["peak_w"] == 600.0


def test_a_bag_of_segments_by_hand(tmp_path: Path) -> None:
    """Two identification steps, one warm-up step, then 22 closed-loop steps in three segments.

    OP for steps 3-10, ARX for 11-16 (its first and last step held: the command came late), OP
    for 17-24. Default settle_hours = 3 h = 18 steps from step 3: steps 21-24 are evaluated.
    """
    steps = [_step(0, 100.0, phase=wire.PHASE_IDENTIFICATION),
             _step(1, 200.0, phase=wire.PHASE_IDENTIFICATION),
             _step(2, 150.0, phase=wire.PHASE_WARMUP)]
    u = {k: 100.0 + 10 * k for k in range(3, 25)}  # 130 .. 340 W
    for k in range(3, 25):
        method = "arx" if 11 <= k <= 16 else "op"
        if k in (11, 16):  # held: the input applied at the step before stays (200 W, 250 W)
            steps.append(_step(k, u[k], applied=u[k - 1], held=True, late=True, method=method))
        else:
            steps.append(_step(k, u[k], method=method))
    path = write_bag(tmp_path / "segments", steps)
    doc = bag_kpi.bag_kpis(read_run(path))
    assert set(doc) == {"bag", "truncated", "notes", "skipped", "held_from", "bounds_from",
                        "weather_source", "settle_hours", "steps", "closed_loop", "segments",
                        "methods"}
    assert doc["bag"] == str(path) and doc["truncated"] is False and doc["notes"] == []
    assert doc["skipped"] == {} and doc["held_from"] == "applied_input"
    assert doc["bounds_from"] == "status" and doc["weather_source"] is None
    assert doc["settle_hours"] == 3.0
    assert doc["steps"] == {"recorded": 25, "complete": 25, "identification": 2, "warmup": 1,
                            "control": 22, "plant": 25, "held": 2}
    cl = doc["closed_loop"]
    assert (cl["method"], cl["k_first"], cl["k_last"], cl["held"]) == ("op+arx", 3, 24, 2)
    assert (cl["steps"], cl["evaluated_steps"]) == (22, 4)
    # energy of the evaluated steps 21-24 (none held): 310 + 320 + 330 + 340 W, 10 min each
    assert cl["energy_kwh"] == pytest.approx(1300.0 * 600.0 / 3.6e6, rel=REL)
    assert [(s["method"], s["k_first"], s["k_last"], s["held"]) for s in doc["segments"]] == \
        [("op", 3, 10, 0), ("arx", 11, 16, 2), ("op", 17, 24, 0)]
    assert [s["steps"] for s in doc["segments"]] == [8, 6, 8]
    assert set(doc["methods"]) == {"op", "arx"}
    op, arx = doc["methods"]["op"], doc["methods"]["arx"]
    assert (op["segments"], op["held"], op["k_first"], op["k_last"], op["steps"]) == \
        (2, 0, 3, 24, 16)
    assert (arx["segments"], arx["held"], arx["k_first"], arx["k_last"], arx["steps"]) == \
        (1, 2, 11, 16, 6)
    # ARX's steps all lie in the settling time: nothing of it is evaluated
    assert arx["evaluated_steps"] == 0 and op["evaluated_steps"] == 4
    # held steps: energy of the applied input; the ARX segment's applied power
    applied = bag_kpi.applied_power(read_run(path))
    assert list(applied[11:17]) == [200.0, 220.0, 230.0, 240.0, 250.0, 250.0]
    assert bag_kpi.bag_kpis(read_run(path), settle_hours=0.0)["methods"]["arx"][
        "energy_kwh"] == pytest.approx((200 + 220 + 230 + 240 + 250 + 250) * 600.0 / 3.6e6,
                                       rel=REL)


def test_zones_kpis_name_the_bag_settling_held_and_methods() -> None:
    """The zones' table: the first zone's bag, the settling it used, the held steps pooled.

    No zone at all: no bag, no total. Two zones (as above) with the default settling, 3 h: none
    of their three closed-loop steps is evaluated, yet the steps and the held step are counted.
    """
    empty = bag_kpi.zones_kpis({})
    assert empty == {"bag": "", "settle_hours": 3.0, "zones": {}, "total": None, "methods": {}}
    a = _zone([600.0, 300.0, 0.0], [0.0, 2.0, -3.0], [1.0, 2.0, 3.0])
    b = _zone([450.0, 450.0, 200.0], [1.5, 0.0, 0.0], [4.0, 5.0, 6.0], bounds=(50.0, 450.0),
              applied={2: 450.0})
    a.path = Path("zone_a.bag")
    z = bag_kpi.zones_kpis({"/zone_a": a, "/zone_b": b})
    assert z["bag"] == "zone_a.bag" and z["settle_hours"] == 3.0
    assert set(z["zones"]) == {"/zone_a", "/zone_b"}
    total = z["total"]
    assert (total["zones"], total["steps"], total["evaluated_steps"], total["held"]) == (2, 6, 0, 1)
    (method,) = z["methods"]
    pooled = z["methods"][method]
    assert (pooled["zones"], pooled["steps"], pooled["held"]) == (2, 6, 1)
    # per zone: bag_kpis with the same settling
    assert z["zones"]["/zone_b"]["settle_hours"] == 3.0
    assert z["zones"]["/zone_b"]["closed_loop"]["held"] == 1
