# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""ROS message definitions and type hashes from the installed message packages, without rclpy.

The full ``ros2msg`` (or ``ros2idl``) definition text of a type with its dependencies, as rosbag2
stores it in an MCAP schema, and its type-description hash (RIHS01), both looked up in the
``share/<pkg>/msg`` folders and ``.json`` type descriptions of the installed packages. The bag
writer (:mod:`deepc_ros.bags.writer`) and the interface package's checks
(:mod:`deepc_ros.ros.interfaces`) use it.
"""
from __future__ import annotations

import functools
import importlib.util
import json
import os
import re
import sys
from pathlib import Path
from typing import List
from typing import Optional, Tuple


__all__ = ["TypeSupportError", "message_definition", "package_share_dir", "type_description_hash"]

_DELIMITER = "=" * 80 + "\n"  # between a definition and each of its dependencies (rosbag2's)


class TypeSupportError(ValueError):
    """A type name that is not a ROS type, or a definition that cannot be assembled."""


# --------------------------------------------------------------------------------------------
# Message definitions and type hashes from the installed message packages
# --------------------------------------------------------------------------------------------

_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$")
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_IDL_INCLUDE_RE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([A-Za-z0-9_/]+)\.idl(?:"|>)')


def _split_type(type_name: str) -> Tuple[str, str, str]:
    match = _TYPE_RE.match(type_name)
    if match is None:
        raise TypeSupportError(f"{type_name!r}: not a ROS type name (expected pkg/msg/Type or "
                               "pkg/Type)")
    return match.group(1), match.group(2) or "msg", match.group(3)


@functools.lru_cache(maxsize=None)
def _share_dir(package: str) -> Optional[Path]:
    """Find ``share/<package>`` without importing rclpy or the package itself."""
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import get_package_share_directory
            return Path(get_package_share_directory(package))
        except Exception:  # not indexed there: fall through to the pip-wheel layout
            pass
    candidates = []
    spec = importlib.util.find_spec(package)  # locates, does not execute, a top-level package
    if spec is not None and spec.origin:
        # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py -> <prefix>/share/<package>
        candidates.append(Path(spec.origin).resolve().parents[4] / "share" / package)
    candidates += [Path(sys.prefix) / "share" / package, Path(sys.base_prefix) / "share" / package]
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    return None


def package_share_dir(package: str) -> Optional[Path]:
    """The installed ``share/<package>`` folder of a ROS package, found without rclpy.

    Looked up in the ament index when ``AMENT_PREFIX_PATH`` is set, else next to the package's
    Python module (``<prefix>/lib/pythonX.Y/site-packages/<package>`` -> ``<prefix>/share``),
    else below the interpreter's prefix (the venv, where the ROS wheels install).

    Parameters
    ----------
    package : str
        Package name, e.g. ``std_msgs``.

    Returns
    -------
    pathlib.Path or None
        The folder, or None if the package is not installed.
    """
    return _share_dir(package)


def _interface_file(package: str, namespace: str, name: str, ext: str) -> Optional[Path]:
    share = _share_dir(package)
    if share is None:
        return None
    path = share / namespace / f"{name}{ext}"
    return path if path.is_file() else None


def _msg_dependencies(text: str, package: str) -> List[str]:
    """Non-primitive field types of a .msg text, as ``pkg/Type``, sorted like rosbag2 does."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        base = re.sub(r"\[[^\]]*\]$", "", field_type).split("<=", 1)[0]
        if base in _PRIMITIVES:
            continue
        deps.add(base if "/" in base else f"{package}/{base}")
    return sorted(deps)


def _full_definition(type_name: str, ext: str, tag: str) -> Optional[str]:
    """Concatenate a definition with all nested ones, depth first, each once (rosbag2's layout)."""
    seen: set = set()

    def text_of(name: str, depth: int) -> Optional[str]:
        if depth > 50:
            raise TypeSupportError(f"{type_name}: message definition nests too deeply")
        package, namespace, base = _split_type(name)
        path = _interface_file(package, namespace, base, ext)
        if path is None:
            return None
        text = path.read_text(encoding="utf-8")
        if ext == ".msg":
            deps = _msg_dependencies(text, package)
        else:
            deps = sorted(set(_IDL_INCLUDE_RE.findall(text)))
        out = text
        for dep in deps:
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = text_of(dep, depth + 1)
            if dep_text is None:
                return None
            out += f"\n{_DELIMITER}{tag}: {dep}\n{dep_text}"
        return out

    result = text_of(type_name, 0)
    if result is not None and ext == ".idl":
        result = f"{_DELIMITER}{tag}: {type_name}\n{result}"
    return result


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> Tuple[str, str]:
    r"""Return ``(schema_encoding, text)`` for a type such as ``sensor_msgs/msg/Temperature``.

    The text is the .msg file followed by every nested type's definition, recursively, separated
    by ``====...\nMSG: pkg/Type`` lines, as rosbag2 stores it. Falls back to the .idl files
    (``ros2idl``); returns ``("", "")`` when neither is installed.

    Parameters
    ----------
    type_name : str
        ROS 2 type name ``pkg/msg/Type``.

    Returns
    -------
    tuple of str
        (schema encoding ``"ros2msg"`` or ``"ros2idl"``, definition text), or ("", "").
    """
    _split_type(type_name)
    text = _full_definition(type_name, ".msg", "MSG")
    if text is not None:
        return "ros2msg", text
    text = _full_definition(type_name, ".idl", "IDL")
    if text is not None:
        return "ros2idl", text
    return "", ""


@functools.lru_cache(maxsize=None)
def type_description_hash(type_name: str) -> str:
    """Return the RIHS01 type hash of an installed type, or ``""`` if it cannot be found.

    rosidl writes it to ``share/<pkg>/<msg>/<Type>.json`` next to the .msg file.

    Parameters
    ----------
    type_name : str
        ROS 2 type name ``pkg/msg/Type``.

    Returns
    -------
    str
        ``RIHS01_<hex>``, or "".
    """
    package, namespace, base = _split_type(type_name)
    path = _interface_file(package, namespace, base, ".json")
    if path is None:
        return ""
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError):
        return ""
    full_name = f"{package}/{namespace}/{base}"
    for entry in hashes:
        if entry.get("type_name") == full_name:
            return str(entry.get("hash_string", ""))
    return ""
