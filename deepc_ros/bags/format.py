# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""What a rosbag2 MCAP bag folder holds: file names, versions, metadata keys, and the errors.

Shared by the writer (:mod:`deepc_ros.bags.writer`) and the reader (:mod:`deepc_ros.bags.reader`).
"""
from __future__ import annotations


__all__ = [
    "METADATA_FILE", "METADATA_VERSION", "STORAGE_ID", "PUBLISHER_KEY", "PUBLISHER_GID_KEY",
    "DEFAULT_ROS_DISTRO", "MCAP_MAGIC", "DURATION_INFINITE_NS", "BagError", "BagTruncatedWarning",
]

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_ID = "mcap"
#: Channel metadata of a channel per publisher (BagWriter.add_publisher): the publishing node's
#: fully qualified name ("" if the graph never named it) and its endpoint id (hex).
PUBLISHER_KEY = "publisher"
PUBLISHER_GID_KEY = "publisher_gid"
# The ROS 2 release whose message packages requirements.txt pins (rclpy 9.1); stored in the
# metadata when $ROS_DISTRO is not set (the pip-installed ROS 2 sets no environment).
DEFAULT_ROS_DISTRO = "kilted"
MCAP_MAGIC = b"\x89MCAP0\r\n"
# Byte size of a Footer record (opcode, length, three fields) followed by the closing magic.
_FOOTER_AND_MAGIC = 1 + 8 + 8 + 8 + 4 + len(MCAP_MAGIC)
_DELIMITER = "=" * 80 + "\n"
DURATION_INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE: {sec: 9223372036, nsec: 854775807}


class BagError(ValueError):
    """A bag cannot be written or read; the message names the file or folder."""


class BagTruncatedWarning(UserWarning):
    """A bag file ends early (its writer was killed); only complete chunks were recovered."""
