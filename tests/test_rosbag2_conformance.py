# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""metadata.yaml as rosbag2 writes version 9, checked against an independent writer.

``rosbags`` (a pure-Python rosbag2 implementation, a test-only dependency) writes a reference bag
of version 9 with MCAP storage; the project's BagWriter writes the same topic. Their
metadata.yaml must have the same keys, the same nesting and the same value type per key, the QoS
profiles as a sequence of maps with the same keys, string policies and {sec, nsec} durations
(rosbag2_storage's yaml.hpp for version >= 9), and the same type hash. Bags of the older
layout (offered_qos_profiles as a YAML string) still read: tests/test_bag.py
(test_unflushed_topic_qos_read_from_either_metadata_version).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from rclpy.serialization import serialize_message
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import Float64

from deepc_ros.bags.bagfile import BagWriter, qos_profiles_yaml

TOPIC, TYPE = "/u", "std_msgs/msg/Float64"
INFINITE = (9223372036, 854775807)  # rmw's infinite duration as rosbag2 stores it
T0 = 1_700_000_000_000_000_000


def structure(value: Any) -> Any:
    """Keys, nesting and value types of a YAML document (a list by its first element)."""
    if isinstance(value, dict):
        return {k: structure(v) for k, v in value.items()}
    if isinstance(value, list):
        return [structure(value[0])] if value else []
    return type(value).__name__


def reference_bag(folder: Path) -> dict:
    store = get_typestore(Stores.LATEST)
    inf = QosTime(*INFINITE)
    qos = Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.VOLATILE, inf, inf,
              QosLiveliness.AUTOMATIC, inf, False)
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.set_custom_data("run", "7")
        conn = writer.add_connection(TOPIC, TYPE, typestore=store, offered_qos_profiles=[qos])
        for i in range(3):
            msg = store.types[TYPE](data=float(i))
            writer.write(conn, T0 + 1000 * i, store.serialize_cdr(msg, TYPE))
    return yaml.safe_load((folder / "metadata.yaml").read_text())


def project_bag(folder: Path) -> dict:
    writer = BagWriter(folder, ros_distro="kilted", custom_data={"run": "7"})
    writer.add_topic(TOPIC, TYPE, qos_profiles_yaml([{
        "history": "unknown", "depth": 0, "reliability": "reliable", "durability": "volatile",
        "liveliness": "automatic"}]))
    for i in range(3):
        writer.write(TOPIC, serialize_message(Float64(data=float(i))), T0 + 1000 * i,
                     T0 + 1000 * i)
    writer.close()
    return yaml.safe_load((folder / "metadata.yaml").read_text())


def test_metadata_yaml_has_the_structure_of_an_independent_rosbag2_writer(tmp_path: Path) -> None:
    ref = reference_bag(tmp_path / "ref")
    ours = project_bag(tmp_path / "ours")
    assert structure(ours) == structure(ref)
    info_ref = ref["rosbag2_bagfile_information"]
    info = ours["rosbag2_bagfile_information"]
    assert info["version"] == info_ref["version"] == 9
    assert info["storage_identifier"] == info_ref["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "kilted"
    for key in ("message_count", "starting_time", "duration", "custom_data",
                "compression_format", "compression_mode"):
        assert info[key] == info_ref[key], key
    meta_ref = info_ref["topics_with_message_count"][0]["topic_metadata"]
    meta = info["topics_with_message_count"][0]["topic_metadata"]
    # The QoS: a sequence of maps, same keys, same policy strings and duration maps.
    assert isinstance(meta["offered_qos_profiles"], list)
    assert meta["offered_qos_profiles"] == meta_ref["offered_qos_profiles"]
    for key in ("name", "type", "serialization_format"):
        assert meta[key] == meta_ref[key], key
    # The RIHS01 hash: computed independently by rosbags from its own type store.
    assert meta["type_description_hash"] == meta_ref["type_description_hash"]
    assert meta["type_description_hash"].startswith("RIHS01_")
    # Per file: the same entry apart from the file name.
    (f_ref,), (f,) = info_ref["files"], info["files"]
    assert {k: v for k, v in f.items() if k != "path"} == \
        {k: v for k, v in f_ref.items() if k != "path"}
    assert info["relative_file_paths"] == [f["path"]]


def test_the_independent_reader_opens_the_projects_bag(tmp_path: Path) -> None:
    project_bag(tmp_path / "ours")
    store = get_typestore(Stores.LATEST)
    with Reader(tmp_path / "ours") as reader:
        (conn,) = reader.connections
        assert (conn.topic, conn.msgtype) == (TOPIC, TYPE)
        assert conn.ext.offered_qos_profiles[0].reliability == QosReliability.RELIABLE
        values = [store.deserialize_cdr(raw, conn.msgtype).data
                  for _, _, raw in reader.messages()]
    assert values == [0.0, 1.0, 2.0]
