# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The messages of the ``deepc_ros_interfaces`` package, as the bag tools need them (no rclpy).

The package (``deepc_ros_interfaces/`` in the repository: ament_cmake + rosidl) is built into
the venv by ``scripts/_venv.sh`` or by colcon into a workspace. Either way rosidl installs, per
message, ``share/deepc_ros_interfaces/msg/<Type>.msg`` (the definition), ``.idl`` and ``.json``
(the type description with its RIHS01 hash). A recorder embeds the definition in the MCAP schema
of each channel: the ``.msg`` text followed by the definitions of every type it uses
(``std_msgs/Header``, ``builtin_interfaces/Time``), the layout rosbag2 writes. This module finds
those files where the package is installed, through
:func:`deepc_ros.bags.typesupport.message_definition` and
:func:`deepc_ros.bags.typesupport.type_description_hash` (the ament index when
``AMENT_PREFIX_PATH`` is set, else the prefix the Python package lies in, else the venv).
"""
from __future__ import annotations

from pathlib import Path
from typing import Tuple

from deepc_ros.ros import typesupport
from deepc_ros.ros.wire import INTERFACES_PACKAGE

__all__ = ["PACKAGE", "MESSAGES", "InterfacesNotFound", "type_name", "share_dir", "schema",
           "type_hash"]

#: The interface package's name (its one home is :data:`deepc_ros.ros.wire.INTERFACES_PACKAGE`).
PACKAGE = INTERFACES_PACKAGE
#: Its message types (deepc_ros_interfaces/msg/<name>).
MESSAGES = ("HeatingCommand", "ControllerStatus", "Plan", "Forecast", "Disturbance",
            "WeatherSource",
            "AppliedInput")

_HOW_TO_INSTALL = ("built into the venv by scripts/_venv.sh (scripts/_interfaces.sh), or by "
                   "colcon in a workspace (docs/ros_nodes.md)")


class InterfacesNotFound(LookupError):
    """The interface package, or one of its files, is not installed where it is looked for."""


def type_name(message: str) -> str:
    """The full ROS type name of one of the package's messages.

    Parameters
    ----------
    message : str
        A name in :data:`MESSAGES` (``"HeatingCommand"``) or a full type name of this package
        (``"deepc_ros_interfaces/msg/HeatingCommand"``).

    Returns
    -------
    str
        ``deepc_ros_interfaces/msg/<message>``.

    Raises
    ------
    ValueError
        If ``message`` is not a message of the package.
    """
    base = message.rsplit("/", 1)[-1]
    full = f"{PACKAGE}/msg/{base}"
    if base not in MESSAGES or message not in (base, full):
        raise ValueError(f"{message!r}: not a message of {PACKAGE} (expected one of "
                         f"{', '.join(MESSAGES)}, or {PACKAGE}/msg/<one of them>)")
    return full


def share_dir() -> Path:
    """The installed ``share/deepc_ros_interfaces`` folder.

    Returns
    -------
    pathlib.Path
        The folder holding ``package.xml`` and ``msg/``.

    Raises
    ------
    InterfacesNotFound
        If the package is not installed.
    """
    found = typesupport.package_share_dir(PACKAGE)
    if found is None or not (found / "msg").is_dir():
        raise InterfacesNotFound(f"{PACKAGE}: share/{PACKAGE}/msg not found; the package is "
                                 + _HOW_TO_INSTALL)
    return found


def schema(message: str) -> Tuple[str, str]:
    """The MCAP schema of one of the package's messages: encoding and definition text.

    Parameters
    ----------
    message : str
        A name in :data:`MESSAGES`, or its full type name.

    Returns
    -------
    tuple of str
        (``"ros2msg"``, the ``.msg`` text followed by every nested type's definition, each after
        a ``====...`` line and ``MSG: pkg/Type``).

    Raises
    ------
    ValueError
        If ``message`` is not a message of the package.
    InterfacesNotFound
        If its ``.msg`` file, or that of a type it uses, is not installed.
    """
    full = type_name(message)
    msg_file = share_dir() / "msg" / f"{full.rsplit('/', 1)[-1]}.msg"
    if not msg_file.is_file():
        raise InterfacesNotFound(f"{full}: {msg_file} not found; the package is " + _HOW_TO_INSTALL)
    encoding, text = typesupport.message_definition(full)
    if encoding != "ros2msg":
        raise InterfacesNotFound(f"{full}: the definition of a type it uses was not found "
                                 "(std_msgs and builtin_interfaces are installed with rclpy)")
    return encoding, text


def type_hash(message: str) -> str:
    """The RIHS01 type hash of one of the package's messages, from its installed ``.json``.

    Parameters
    ----------
    message : str
        A name in :data:`MESSAGES`, or its full type name.

    Returns
    -------
    str
        ``RIHS01_<64 hex digits>``.

    Raises
    ------
    ValueError
        If ``message`` is not a message of the package.
    InterfacesNotFound
        If the type description is not installed.
    """
    full = type_name(message)
    found = typesupport.type_description_hash(full)
    if not found:
        raise InterfacesNotFound(f"{full}: no type hash in share/{PACKAGE}/msg/"
                                 f"{full.rsplit('/', 1)[-1]}.json; the package is "
                                 + _HOW_TO_INSTALL)
    return found
