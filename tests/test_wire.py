# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""deepc_ros.ros.wire: the names, types and step convention the nodes and the bag tools share."""
from __future__ import annotations

import subprocess
import sys

import pytest

from deepc_ros.ros import wire


def test_wire_imports_without_rclpy() -> None:
    code = "import sys, deepc_ros.ros.wire; assert 'rclpy' not in sys.modules, 'rclpy imported'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


@pytest.mark.parametrize("k", [0, 1, 143, 144, 1234, 10**7])
def test_step_stamp_round_trips(k: int) -> None:
    sec, nanosec = wire.step_stamp(k)
    assert 0 <= nanosec < 1_000_000_000
    assert sec * 1_000_000_000 + nanosec == wire.step_stamp_ns(k) == k * wire.NS_PER_STEP
    assert wire.step_of_stamp(sec, nanosec) == k
    assert wire.step_of_stamp_ns(wire.step_stamp_ns(k)) == k


def test_stamps_off_the_grid_or_negative_have_no_step() -> None:
    assert wire.step_of_stamp(0, 1) is None
    assert wire.step_of_stamp_ns(wire.NS_PER_STEP - 1) is None
    assert wire.step_of_stamp_ns(-wire.NS_PER_STEP) is None
    assert wire.NS_PER_STEP == 600 * 1_000_000_000  # the paper's 10-minute step


def test_step_label_round_trips_and_rejects_other_labels() -> None:
    assert wire.step_label(17) == "steps_from_k=17"
    assert wire.parse_step_label(wire.step_label(17)) == 17
    for bad in ("", "steps", "steps_from_k=", "steps_from_k=-3", "steps_from_k=x",
                " steps_from_k=3", "steps_from_k=3 "):
        assert wire.parse_step_label(bad) is None, bad


def test_zone_topic_is_the_namespace_rule() -> None:
    assert wire.zone_topic(wire.STATUS) == "/status"
    assert wire.zone_topic(wire.CLOCK) == "/clock"
    assert wire.zone_topic(wire.STATUS, "/zone_02") == "/zone_02/status"
    assert wire.zone_topic(wire.STATUS, "zone_02/") == "/zone_02/status"
    assert wire.zone_topic(wire.CLOCK, "/zone_02") == "/zone_02/clock"
    with pytest.raises(ValueError, match="'/other'"):
        wire.zone_topic("/other", "/zone_02")
    assert wire.base_name("/zone_02/zone_temperature") == wire.ZONE_TEMPERATURE


def test_every_loop_topic_has_a_type_and_a_message_class() -> None:
    assert set(wire.TOPIC_TYPES) == set(wire.LOOP_TOPICS) | set(wire.RUN_TOPICS)
    assert not set(wire.RUN_TOPICS) & set(wire.LOOP_TOPICS)
    assert len(set(wire.LOOP_TOPICS)) == len(wire.LOOP_TOPICS) == 11
    for topic, type_name in wire.TOPIC_TYPES.items():
        cls = wire.message_class(topic)
        package, _, name = type_name.split("/")
        assert (cls.__module__.split(".")[0], cls.__name__) == (package, name)
        assert wire.message_class(wire.zone_topic(topic, "/zone_03")) is cls
    with pytest.raises(KeyError, match="'bogus'"):
        wire.message_class("bogus")


def test_the_zone_params_use_the_wire_namespace_rule() -> None:
    from deepc_ros.ros.zones import zone_specs

    for spec in zone_specs(3):
        assert spec.clock == wire.zone_topic(wire.CLOCK, spec.namespace)


def test_status_fields_cover_every_field_of_the_status_message() -> None:
    from deepc_ros_interfaces.msg import ControllerStatus

    fields = ControllerStatus.get_fields_and_field_types()
    names = [name for name, _ in wire.STATUS_FIELDS]
    assert names == [f for f in fields if f != "header"]
    keys = [key for _, key in wire.STATUS_FIELDS]
    assert len(set(keys)) == len(keys)
    assert set(wire.STATUS_FAULT_COUNTS) <= set(keys)
    msg = ControllerStatus(step=7, phase=wire.PHASE_CONTROL, u_w=123.5, fallback=True,
                           osqp_status="solved", stale=3)
    d = wire.status_dict(msg)
    assert (d[wire.STATUS_STEP], d[wire.STATUS_PHASE], d[wire.STATUS_U]) == (7, "control", 123.5)
    assert d[wire.STATUS_FALLBACK] is True and d["status"] == "solved" and d["stale"] == 3


def test_every_loop_message_is_stamped_and_the_legacy_table_differs_only_in_std_msgs() -> None:
    for topic in wire.LOOP_TOPICS:
        fields = wire.message_class(topic).get_fields_and_field_types()
        assert fields.get("header") == "std_msgs/Header" or topic == wire.CLOCK, topic
    changed = {t for t in wire.LOOP_TOPICS if wire.LEGACY_TOPIC_TYPES[t] != wire.TOPIC_TYPES[t]}
    assert changed == {wire.DISTURBANCE, wire.FORECAST, wire.HEATING_POWER, wire.PLANNED_OUTPUT,
                       wire.PLANNED_INPUT, wire.STATUS}
    assert all(wire.LEGACY_TOPIC_TYPES[t].startswith("std_msgs/") for t in changed)


def test_the_typed_topics_use_every_message_of_the_interface_package() -> None:
    from deepc_ros.ros import interfaces

    assert interfaces.PACKAGE is wire.INTERFACES_PACKAGE  # one home: wire
    ours = {t for t in wire.TOPIC_TYPES.values() if t.startswith(interfaces.PACKAGE + "/")}
    assert ours == {interfaces.type_name(m) for m in interfaces.MESSAGES}


def test_applied_input_reasons_are_the_message_constants() -> None:
    from deepc_ros_interfaces.msg import AppliedInput

    assert wire.APPLIED_REASONS == (AppliedInput.REASON_COMMAND, AppliedInput.REASON_NO_COMMAND,
                                    AppliedInput.REASON_PAST_DEADLINE)
    assert len(set(wire.APPLIED_REASONS)) == 3
    assert wire.PLANT_TOPICS[-1] == wire.APPLIED_INPUT  # after the step's command
    assert wire.message_class(wire.APPLIED_INPUT) is AppliedInput
