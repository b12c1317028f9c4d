# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The nodes' Fast DDS profile: used only where the user chose none, and what it sets."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from deepc_ros.nodes.common import DDS_PROFILE, use_dds_profile

NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_makes_reliable_writers_heartbeat_every_100_ms() -> None:
    root = ET.parse(DDS_PROFILE).getroot()
    writers = root.findall("d:profiles/d:data_writer", NS)
    assert len(writers) == 1 and writers[0].get("is_default_profile") == "true"
    period = writers[0].find("d:times/d:heartbeat_period", NS)
    assert int(period.find("d:sec", NS).text) == 0
    assert int(period.find("d:nanosec", NS).text) == 100_000_000
    # nothing else: ROS QoS stays the nodes'
    assert [child.tag.split("}")[1] for child in writers[0]] == ["times"]


def test_used_only_where_no_profile_file_is_set(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("FASTDDS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("RMW_IMPLEMENTATION", raising=False)
    assert use_dds_profile() == str(DDS_PROFILE)
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", "/users/own.xml")
    assert use_dds_profile() == "/users/own.xml"  # the user's file is kept
    monkeypatch.delenv("FASTDDS_DEFAULT_PROFILES_FILE")
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
    assert use_dds_profile() is None  # another middleware: nothing set
    import os
    assert "FASTDDS_DEFAULT_PROFILES_FILE" not in os.environ
