# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The Foxglove layout ``config/foxglove/deepc_ros.json`` names only topics and fields that exist.

The layout is Foxglove's exported format (``configById``: panel id ``Type!name`` -> its
config; ``layout``: the split tree of panel ids; ``globalVariables``, ``userNodes``,
``playbackConfig``). Every topic it references must be a loop topic (``wire.TOPIC_TYPES``) or
``/diagnostics``, and every message path (Foxglove's syntax ``/topic.field.field[0]``, ``[:]``)
must resolve on the topic's message class (``get_fields_and_field_types``), to a number or a
bool for a plot and to a primitive for a state-transitions panel.
"""
from __future__ import annotations

import importlib
import json
import re
from pathlib import Path
from typing import Any, Dict, Iterator, List, Tuple

import pytest

from deepc_ros.ros import wire

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "config" / "foxglove" / "deepc_ros.json"
DIAGNOSTICS = ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
NUMERIC = {"double", "float", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
           "uint64", "octet", "boolean"}
PRIMITIVE = NUMERIC | {"string", "char", "wstring"}
PANEL_TYPES = {"Plot", "StateTransitions", "RawMessages", "DiagnosticSummary",
               "DiagnosticStatusPanel"}
_SEGMENT = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?P<index>\[(?:-?\d+|-?\d*:-?\d*)\])?$")


def load_layout() -> Dict[str, Any]:
    return json.loads(LAYOUT.read_text(encoding="utf-8"))


def _class_of(type_name: str) -> type:
    """``pkg/msg/Type`` or ``pkg/Type`` -> the generated message class."""
    parts = type_name.split("/")
    package, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f"{package}.msg"), name)


def topic_type(topic: str) -> str:
    """The type of a topic the layout may name; AssertionError for any other topic."""
    if topic == DIAGNOSTICS[0]:
        return DIAGNOSTICS[1]
    key = topic if topic == wire.CLOCK else topic[1:]
    assert topic.startswith("/") and key in wire.TOPIC_TYPES, \
        f"{topic!r}: not a loop topic (wire.TOPIC_TYPES) nor {DIAGNOSTICS[0]}"
    return wire.TOPIC_TYPES[key]


def resolve(path: str) -> str:
    """The ROS field type a Foxglove message path ends on.

    Parameters
    ----------
    path : str
        ``/topic`` or ``/topic.field[.field...]``, a field optionally indexed ``[i]`` or
        sliced ``[a:b]`` (only on a sequence or array field).

    Returns
    -------
    str
        The last field's type with any index applied (``double`` for ``values[0]``), or the
        topic's message type for a bare topic.

    Raises
    ------
    AssertionError
        Naming the topic or field that does not exist, or the index on a field that is not a
        sequence.
    """
    topic, _, rest = path.partition(".")
    current = topic_type(topic)
    for segment in rest.split(".") if rest else []:
        m = _SEGMENT.match(segment)
        assert m, f"{path!r}: segment {segment!r} is not `name`, `name[i]` or `name[a:b]`"
        assert current not in PRIMITIVE, f"{path!r}: {segment!r} below the primitive {current}"
        fields = _class_of(current).get_fields_and_field_types()
        assert m["name"] in fields, \
            f"{path!r}: {current} has no field {m['name']!r} (fields: {', '.join(fields)})"
        current = fields[m["name"]]
        if m["index"]:
            seq = re.match(r"^(?:sequence<(.+?)(?:, \d+)?>|(.+)\[\d+\])$", current)
            assert seq, f"{path!r}: {m['name']} is {current}, not a sequence; {m['index']} " \
                        "cannot index it"
            current = seq.group(1) or seq.group(2)
    return current


def message_paths(layout: Dict[str, Any]) -> Iterator[Tuple[str, str, str]]:
    """(panel id, kind, path) for every topic or message path a panel references."""
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!")[0]
        if kind in ("Plot", "StateTransitions"):
            for series in config["paths"]:
                yield panel_id, kind, series["value"]
            if config.get("xAxisPath"):
                yield panel_id, kind, config["xAxisPath"]["value"]
        elif kind == "RawMessages":
            yield panel_id, kind, config["topicPath"]
        elif kind in ("DiagnosticSummary", "DiagnosticStatusPanel"):
            yield panel_id, "topic", config["topicToRender"]


def layout_leaves(node: Any) -> List[str]:
    """The panel ids of a layout split tree, checking each split as it goes."""
    if isinstance(node, str):
        return [node]
    assert set(node) <= {"first", "second", "direction", "splitPercentage"}, node
    assert node["direction"] in ("row", "column"), node
    assert 0 < node.get("splitPercentage", 50) < 100, node
    return layout_leaves(node["first"]) + layout_leaves(node["second"])


def test_layout_is_foxglove_export_format_and_every_panel_is_placed() -> None:
    layout = load_layout()
    assert {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"} <= set(layout)
    leaves = layout_leaves(layout["layout"])
    assert len(leaves) == len(set(leaves)), f"a panel placed twice: {leaves}"
    assert set(leaves) == set(layout["configById"]), \
        f"placed but not configured, or configured but not placed: " \
        f"{set(leaves) ^ set(layout['configById'])}"
    for panel_id in leaves:
        kind, _, name = panel_id.partition("!")
        assert kind in PANEL_TYPES and name, f"{panel_id!r}: expected Type!name with a known type"


def test_every_topic_and_message_path_of_the_layout_exists() -> None:
    paths = list(message_paths(load_layout()))
    assert len(paths) > 10, paths
    for panel_id, kind, path in paths:
        leaf = resolve(path)
        if kind == "Plot":
            assert leaf in NUMERIC, f"{panel_id}: {path!r} is {leaf}, not a number to plot"
        elif kind == "StateTransitions":
            assert leaf in PRIMITIVE, f"{panel_id}: {path!r} is {leaf}, not a state"
        else:  # a whole topic's message
            assert "." not in path, f"{panel_id}: {path!r}: expected a topic"


def test_layout_shows_what_the_loop_is_judged_by() -> None:
    """The panels the docs promise.

    Temperatures vs reference with the plan, power with the plan, solve time and iterations, method,
    the guard flags, diagnostics, the raw status.
    """
    layout = load_layout()
    by_kind: Dict[str, set] = {}
    for _, kind, path in message_paths(layout):
        by_kind.setdefault(kind, set()).add(path)
    assert {"/zone_temperature.temperature", "/zone_temperature_true.temperature",
            "/reference.temperature", "/planned_output.values[0]", "/heating_power.power_w",
            "/planned_input.values[0]", "/status.solve_ms", "/status.iterations"} <= by_kind["Plot"]
    assert {"/status.method", "/status.fallback", "/status.safe_input"} <= \
        by_kind["StateTransitions"]
    assert by_kind["RawMessages"] == {"/status"}
    assert by_kind["topic"] == {"/diagnostics"}
    plan = [c for c in layout["configById"].values() if c.get("xAxisVal") == "index"]
    assert plan and all(s["value"].endswith("[:]") for c in plan for s in c["paths"])


@pytest.mark.parametrize("path, expected", [
    ("/status.solve_ms", "double"),
    ("/status.header.stamp.sec", "int32"),
    ("/planned_output.values[0]", "double"),
    ("/planned_input.values[:]", "double"),
    ("/clock.clock.nanosec", "uint32"),
    ("/heating_power", wire.TOPIC_TYPES["heating_power"]),
])
def test_resolve_follows_fields_and_indices(path: str, expected: str) -> None:
    assert resolve(path) == expected


@pytest.mark.parametrize("path, message", [
    ("/status.solve_time", "has no field 'solve_time'"),
    ("/status.solve_ms[0]", "not a sequence"),
    ("/zone_temperature.temperature.x", "below the primitive"),
    ("/heating_power.power_w{x==1}", "is not `name`"),
    ("/zone_02/status.solve_ms", "not a loop topic"),
    ("/heating_powr.power_w", "not a loop topic"),
])
def test_resolve_refuses_what_does_not_exist(path: str, message: str) -> None:
    with pytest.raises(AssertionError, match=re.escape(message)):
        resolve(path)
