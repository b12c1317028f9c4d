# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Bags of the previous format (std_msgs types, the step in array labels, the status as JSON).

They still read: the lockstep run's typed bag is rewritten message by message into that format with
the project's BagWriter (the payloads built and serialized exactly as the nodes did before the
typed messages), and both bags must give the same run, KPIs, identification and evaluation. The
previous format had no ``applied_input`` (the plant's record of held steps): the rewritten bag
leaves it out, so its held steps are inferred from the publish times, as for such bags.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np
import pytest
from lockstep import METHOD, LockstepRun
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String

from deepc_ros.bags import evaluate, recorded
from deepc_ros.bags.bagfile import BagReader, BagWriter, type_description_hash
from deepc_ros.bags.kpi import bag_kpis
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.ros import wire

#: The previous format's column labels.
COLUMNS = {wire.DISTURBANCE: "ambient_degC,solar_W_m2", wire.FORECAST: "ambient_degC,solar_W_m2",
           wire.PLANNED_OUTPUT: "zone_temperature_degC", wire.PLANNED_INPUT: "heating_power_W"}


def old_array(first: int, rows: np.ndarray, columns: str) -> Float64MultiArray:
    """A steps x columns Float64MultiArray naming its first step in its first label."""
    n_cols = len(columns.split(","))
    rows = np.asarray(rows, float).reshape(-1, n_cols)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=f"steps_from_k={first}", size=rows.shape[0],
                                          stride=rows.size),
                      MultiArrayDimension(label=columns, size=n_cols, stride=n_cols)]
    msg.data = rows.ravel()
    return msg


def old_status(s: Any, y_plan: List[float], u_plan: List[float]) -> String:
    """The JSON status of the previous controller node (its json.dumps, NaN as null)."""
    d = wire.status_dict(s)
    as_json = lambda v: [float(x) if math.isfinite(x) else None for x in v]  # noqa: E731
    return String(data=json.dumps({**d, "y_plan": as_json(y_plan), "u_plan": as_json(u_plan)}))


def write_previous_format(source: Path, folder: Path) -> Path:
    """The messages of ``source`` (a typed bag) in the previous format, same times and QoS."""
    reader = BagReader(source)
    plans: Dict[str, Dict[int, List[float]]] = {wire.PLANNED_OUTPUT: {}, wire.PLANNED_INPUT: {}}
    for message, msg in reader.iter_decoded([wire.zone_topic(t) for t in plans]):
        plans[wire.base_name(message.topic)][msg.first_step - (
            1 if wire.base_name(message.topic) == wire.PLANNED_OUTPUT else 0)] = list(msg.values)
    writer = BagWriter(folder)
    dropped = {wire.zone_topic(wire.APPLIED_INPUT)}  # newer than the previous format
    for topic, info in reader.topics.items():
        if topic in dropped:
            continue
        legacy = wire.LEGACY_TOPIC_TYPES[wire.base_name(topic) if topic != wire.CLOCK else topic]
        writer.add_topic(topic, legacy, info.offered_qos_profiles, type_description_hash(legacy))
    for message in reader.messages():
        if message.topic in dropped:
            continue
        name = wire.base_name(message.topic)
        old: Optional[Any] = None
        if (message.topic == wire.CLOCK or name.startswith("zone_temperature")
                or name == wire.REFERENCE):
            data = message.data  # unchanged types
        else:
            msg = reader.decode(message)
            if name == wire.HEATING_POWER:
                old = Float64(data=msg.power_w)
            elif name == wire.DISTURBANCE:
                old = old_array(msg.step, [msg.ambient_degc, msg.solar_w_m2], COLUMNS[name])
            elif name == wire.FORECAST:
                old = old_array(msg.first_step,
                                np.column_stack((msg.ambient_degc, msg.solar_w_m2)), COLUMNS[name])
            elif name in plans:
                old = old_array(msg.first_step, np.asarray(msg.values, float), COLUMNS[name])
            elif name == wire.STATUS:
                old = old_status(msg, plans[wire.PLANNED_OUTPUT][msg.step],
                                 plans[wire.PLANNED_INPUT][msg.step])
            data = serialize_message(old)
        writer.write(message.topic, data, message.log_time_ns, message.publish_time_ns)
    writer.close()
    return folder


def same(a: Dict[str, Any], b: Dict[str, Any]) -> bool:
    """Equal as JSON, but for the bag's path and the wall-clock times of an evaluation's solves.

    The recorded solve times are data and must be equal.
    """
    def text(d: Dict[str, Any]) -> str:
        return json.dumps(recorded.json_safe({k: v for k, v in d.items()
                                              if k not in ("bag", "held_from")
                                              and not k.startswith("solve_ms")}),
                          sort_keys=True)
    return text(a) == text(b)


@pytest.fixture(scope="module")
def bags(lockstep_run: LockstepRun, tmp_path_factory: pytest.TempPathFactory) -> Dict[str, Path]:
    old = write_previous_format(lockstep_run.bag, tmp_path_factory.mktemp("legacy") / "bag")
    return {"typed": lockstep_run.bag, "old": old}


def test_the_rewritten_bag_is_of_the_previous_format(bags: Dict[str, Path]) -> None:
    types = {t: i.type for t, i in BagReader(bags["old"]).topics.items()}
    assert types == {wire.zone_topic(t): wire.LEGACY_TOPIC_TYPES[t] for t in wire.LOOP_TOPICS
                     if t != wire.APPLIED_INPUT}
    reader = BagReader(bags["old"])
    first = next(reader.iter_decoded(["/forecast"]))[1]
    assert first.layout.dim[0].label == "steps_from_k=0"
    status = next(reader.iter_decoded(["/status"]))[1]
    assert json.loads(status.data)["k"] == 0


def test_both_formats_read_into_the_same_run(bags: Dict[str, Path]) -> None:
    runs = {name: recorded.read_run(path, forecasts=True, plans=True)
            for name, path in bags.items()}
    typed, old = runs["typed"], runs["old"]
    assert list(typed.k) == list(old.k) and typed.k.size > 0
    assert typed.y_true == old.y_true and typed.y_measured == old.y_measured
    # The plant's record (typed) and the inference (old) agree on this run's steps.
    assert (typed.held_from, old.held_from) == ("applied_input", "publish_times")
    assert typed.held == old.held and sorted(typed.held) == list(typed.k)
    assert old.applied == {} and sorted(typed.applied) == list(typed.k)
    assert sorted(typed.forecast) == sorted(old.forecast)
    for k in typed.forecast:
        np.testing.assert_array_equal(typed.forecast[k], old.forecast[k])
    for a, b in zip(typed.status, old.status):
        assert set(a) <= set(b)
        for key in a:
            if key == "y_plan":
                np.testing.assert_array_equal(recorded.finite_list(a[key]),
                                              recorded.finite_list(b[key]))
            else:
                assert a[key] == b[key], key
    assert any(len(s["y_plan"]) for s in typed.status)  # the plans were read, not both empty


def test_both_formats_give_the_same_kpis_identification_and_evaluation(
        bags: Dict[str, Path]) -> None:
    runs = {name: recorded.read_run(path, forecasts=True, plans=True)
            for name, path in bags.items()}
    kpis = {name: bag_kpis(run) for name, run in runs.items()}
    assert same(kpis["typed"], kpis["old"]) and kpis["typed"]["closed_loop"]["steps"] > 0
    assert (kpis["typed"]["held_from"], kpis["old"]["held_from"]) == ("applied_input",
                                                                      "publish_times")
    ident = {name: recorded.identification_from_run(run) for name, run in runs.items()}
    for attr in ("u", "w", "y"):
        np.testing.assert_array_equal(getattr(ident["typed"], attr), getattr(ident["old"], attr))
    results = {name: evaluate.evaluate_run(run, METHOD, ControllerConfig(), ident[name])
               for name, run in runs.items()}
    assert same(results["typed"]["summary"], results["old"]["summary"])
    for a, b in zip(results["typed"]["steps"], results["old"]["steps"], strict=True):
        assert same(a, b), a["k"]
    planned = [r["planned_rmse_recorded"] for r in results["typed"]["steps"]]
    assert np.isfinite(planned).any()  # the recorded plans took part
