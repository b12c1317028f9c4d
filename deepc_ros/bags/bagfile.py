# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""rosbag2-compatible MCAP bags: one import for the writer, the reader and what they share.

A bag is a folder holding ``metadata.yaml`` (rosbag2 ``rosbag2_bagfile_information``, version 9)
and ``<folder name>_0.mcap`` (MCAP profile ``ros2``, schemas ``ros2msg``, messages ``cdr``), laid
out the way ``ros2 bag record -s mcap`` lays it out, so that rosbag2 tools and other readers
recognise it. Nothing here imports rclpy: bags can be written from serialized bytes and read back
(and decoded through ``mcap_ros2``) on machines without a ROS runtime.

The parts, one concern each: :mod:`deepc_ros.bags.format` (file names, metadata keys, errors),
:mod:`deepc_ros.ros.typesupport` (message definitions and type hashes of the installed
packages), :mod:`deepc_ros.bags.qos` (QoS profiles as rosbag2 writes them),
:mod:`deepc_ros.bags.writer` and :mod:`deepc_ros.bags.reader`. This module re-exports their
public names, the import path the package and its users keep.
"""
from __future__ import annotations

from deepc_ros.bags.format import (DEFAULT_ROS_DISTRO, DURATION_INFINITE_NS, MCAP_MAGIC,
                                   METADATA_FILE, METADATA_VERSION, PUBLISHER_GID_KEY,
                                   PUBLISHER_KEY, STORAGE_ID, BagError, BagTruncatedWarning)
from deepc_ros.bags.qos import qos_profiles_yaml
from deepc_ros.bags.reader import BagMessage, BagReader, TopicInfo
from deepc_ros.bags.writer import BagWriter, TopicCounts
from deepc_ros.bags.writer import message_definition, type_description_hash
from deepc_ros.ros.typesupport import TypeSupportError, package_share_dir

__all__ = [
    "BagError", "BagMessage", "BagReader", "BagTruncatedWarning", "BagWriter", "PUBLISHER_KEY",
    "PUBLISHER_GID_KEY", "TopicCounts", "TopicInfo", "TypeSupportError", "message_definition",
    "package_share_dir", "qos_profiles_yaml", "type_description_hash", "METADATA_FILE",
    "METADATA_VERSION", "STORAGE_ID", "DEFAULT_ROS_DISTRO", "MCAP_MAGIC", "DURATION_INFINITE_NS",
]
