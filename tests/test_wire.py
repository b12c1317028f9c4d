"""deepc_ros.wire: the names, types and step convention the nodes and the bag tools share."""
from __future__ import annotations

import subprocess
import sys

import pytest

from deepc_ros import wire


def test_wire_imports_without_rclpy() -> None:
    code = "import sys, deepc_ros.wire; assert 'rclpy' not in sys.modules, 'rclpy imported'"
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
    assert set(wire.TOPIC_TYPES) == set(wire.LOOP_TOPICS)
    assert len(set(wire.LOOP_TOPICS)) == len(wire.LOOP_TOPICS) == 10
    for topic, type_name in wire.TOPIC_TYPES.items():
        cls = wire.message_class(topic)
        package, _, name = type_name.split("/")
        assert (cls.__module__.split(".")[0], cls.__name__) == (package, name)
        assert wire.message_class(wire.zone_topic(topic, "/zone_03")) is cls
    with pytest.raises(KeyError, match="'bogus'"):
        wire.message_class("bogus")


def test_the_zone_params_use_the_wire_namespace_rule() -> None:
    from deepc_ros.zones import zone_specs

    for spec in zone_specs(3):
        assert spec.clock == wire.zone_topic(wire.CLOCK, spec.namespace)
