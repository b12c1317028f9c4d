# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The deepc_ros_interfaces messages as installed in the venv: import, MCAP schema text, type hash.

scripts/_venv.sh builds the package into the venv; these tests read what it installed
(``share/deepc_ros_interfaces/msg``) through :mod:`deepc_ros.ros.interfaces`, and check that the
schema text a bag embeds decodes what rclpy serialises.
"""
from __future__ import annotations

import importlib
import re
from pathlib import Path
from typing import Any, Dict

import pytest

from deepc_ros.bags.bagfile import BagReader, BagWriter
from deepc_ros.ros import interfaces
from deepc_ros.ros import typesupport

_VALUES: Dict[str, Any] = {"uint64": 7, "uint32": 3, "double": -1.25, "string": "control",
                           "boolean": True, "sequence<double>": [20.5, -3.0, 0.125]}


def message_class(name: str) -> type:
    return getattr(importlib.import_module(f"{interfaces.PACKAGE}.msg"), name)


def filled(name: str) -> Any:
    """An instance with a non-default value in every field."""
    cls = message_class(name)
    msg = cls()
    for field, kind in cls.get_fields_and_field_types().items():
        if field == "header":
            msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 4200, 5, "zone"
        else:
            setattr(msg, field, _VALUES[kind])
    return msg


def plain(value: Any) -> Any:
    """A sequence field as a list (rclpy gives array.array, mcap_ros2 a list); others as given."""
    return value if isinstance(value, (str, bytes, int, float, bool)) else list(value)


@pytest.mark.parametrize("name", interfaces.MESSAGES)
def test_schema_is_the_msg_file_followed_by_its_dependencies(name: str) -> None:
    encoding, text = interfaces.schema(name)
    assert encoding == "ros2msg"
    own = (interfaces.share_dir() / "msg" / f"{name}.msg").read_text(encoding="utf-8")
    assert text.startswith(own)
    # Every message has a Header, and a Header a builtin_interfaces/Time: each listed once, in
    # the depth-first order rosbag2 writes.
    assert re.findall(r"^MSG: (\S+)$", text, flags=re.M) == ["std_msgs/Header",
                                                             "builtin_interfaces/Time"]
    header = text.split("MSG: std_msgs/Header\n", 1)[1]
    assert "builtin_interfaces/Time stamp" in header.split("\n====", 1)[0]
    assert interfaces.schema(f"{interfaces.PACKAGE}/msg/{name}") == (encoding, text)


def test_every_message_file_is_listed() -> None:
    installed = sorted(p.stem for p in (interfaces.share_dir() / "msg").glob("*.msg"))
    assert installed == sorted(interfaces.MESSAGES)
    source = Path(__file__).resolve().parents[1] / interfaces.PACKAGE / "msg"
    assert sorted(p.stem for p in source.glob("*.msg")) == installed


def test_bag_schema_decodes_what_rclpy_serializes(tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message
    sent = {name: filled(name) for name in interfaces.MESSAGES}
    with BagWriter(tmp_path / "bag") as writer:
        for name, msg in sent.items():
            writer.add_topic(f"/{name.lower()}", interfaces.type_name(name),
                             type_hash=interfaces.type_hash(name))
            writer.write(f"/{name.lower()}", serialize_message(msg), 600_000_000_000,
                         600_000_000_000)
    with BagReader(tmp_path / "bag") as reader:
        for name, msg in sent.items():
            topic = reader.topics[f"/{name.lower()}"]
            assert topic.type == interfaces.type_name(name)
            assert topic.schema_encoding == "ros2msg"
            (message,) = list(reader.messages([f"/{name.lower()}"]))
            decoded = reader.decode(message)  # through mcap_ros2, from the embedded text alone
            for field in type(msg).get_fields_and_field_types():
                if field == "header":
                    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec,
                            decoded.header.frame_id) == (4200, 5, "zone")
                else:
                    assert plain(getattr(decoded, field)) == plain(getattr(msg, field)), \
                        (name, field)


def test_type_hash_is_the_one_the_middleware_announces() -> None:
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("interfaces_hash_check", context=context)
        try:
            for name in interfaces.MESSAGES:
                topic = f"/interfaces_hash_check_{name.lower()}"
                node.create_publisher(message_class(name), topic, 1)
                announced = str(node.get_publishers_info_by_topic(topic)[0].topic_type_hash)
                assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", announced), announced
                assert interfaces.type_hash(name) == announced, name
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize("bad", ["Temperature", "sensor_msgs/msg/Temperature",
                                 "deepc_ros_interfaces/srv/Plan", "std_msgs/msg/Plan"])
def test_a_name_outside_the_package_is_rejected_by_name(bad: str) -> None:
    with pytest.raises(ValueError, match=re.escape(repr(bad))):
        interfaces.schema(bad)


def test_a_missing_installation_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(typesupport, "package_share_dir", lambda package: None)
    with pytest.raises(interfaces.InterfacesNotFound, match=r"scripts/_venv\.sh"):
        interfaces.schema("Plan")
