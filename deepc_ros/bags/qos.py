# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""QoS profiles in rosbag2's YAML form (metadata version 9: policies as strings).

How a topic's offered QoS profiles are written into a bag (``offered_qos_profiles`` of a channel
and of ``metadata.yaml``) and read back (:mod:`deepc_ros.bags.replay` offers them again).
"""
from __future__ import annotations

import copy
import functools
from typing import Any, Dict, List, Mapping
from typing import Sequence

import yaml


from deepc_ros.bags.format import DURATION_INFINITE_NS

__all__ = ["qos_profiles_yaml"]

# --------------------------------------------------------------------------------------------
# QoS profiles in rosbag2's YAML form (metadata version 9: policies as strings)
# --------------------------------------------------------------------------------------------

_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
                4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
               4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown",
               5: "best_available"}


def _policy(value: Any, names: Mapping[int, str], what: str) -> str:
    if isinstance(value, str):
        if value.lower() not in names.values():
            raise ValueError(f"unknown {what} policy {value!r}")
        return value.lower()
    try:
        return names[int(value)]
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"unknown {what} policy {value!r}") from None


def _duration(value: Any) -> Dict[str, int]:
    if value is None:
        return {"sec": 0, "nsec": 0}  # RMW_DURATION_UNSPECIFIED
    if isinstance(value, Mapping):
        return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
    ns = int(value)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_profiles_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """Serialize offered QoS profiles the way rosbag2 stores ``offered_qos_profiles``.

    Each profile maps ``history``, ``depth``, ``reliability``, ``durability``, ``liveliness``
    (rmw short names such as ``"keep_last"`` or their integer values), ``deadline``,
    ``lifespan``, ``liveliness_lease_duration`` (nanoseconds, ``{"sec", "nsec"}`` or None for
    unspecified) and ``avoid_ros_namespace_conventions``. Missing keys take rmw's defaults.

    Parameters
    ----------
    profiles : sequence of mapping
        The offered profiles, one per publisher.

    Returns
    -------
    str
        The YAML text.
    """
    if not profiles:
        return ""
    out = []
    for p in profiles:
        out.append({
            "history": _policy(p.get("history", 3), _HISTORY, "history"),
            "depth": int(p.get("depth", 0)),
            "reliability": _policy(p.get("reliability", 0), _RELIABILITY, "reliability"),
            "durability": _policy(p.get("durability", 0), _DURABILITY, "durability"),
            "deadline": _duration(p.get("deadline", DURATION_INFINITE_NS)),
            "lifespan": _duration(p.get("lifespan", DURATION_INFINITE_NS)),
            "liveliness": _policy(p.get("liveliness", 0), _LIVELINESS, "liveliness"),
            "liveliness_lease_duration": _duration(
                p.get("liveliness_lease_duration", DURATION_INFINITE_NS)),
            "avoid_ros_namespace_conventions": bool(p.get("avoid_ros_namespace_conventions",
                                                          False)),
        })
    return yaml.safe_dump(out, sort_keys=False, default_flow_style=False)


def _qos_sequence(qos_yaml: str) -> List[Dict[str, Any]]:
    """The QoS profiles of :func:`qos_profiles_yaml` text as the list metadata version 9 stores."""
    return copy.deepcopy(_parsed_qos(qos_yaml)) if qos_yaml else []


@functools.lru_cache(maxsize=256)
def _parsed_qos(qos_yaml: str) -> List[Dict[str, Any]]:
    # Parsed once per text: metadata.yaml is rewritten every metadata_interval.
    return list(yaml.load(qos_yaml, Loader=_SafeLoader) or [])


def _qos_text(value: Any) -> str:
    """``offered_qos_profiles`` of a metadata.yaml as YAML text.

    Version 9 stores a sequence of maps, versions 4-8 one YAML string.
    """
    if isinstance(value, list):
        return yaml.safe_dump(value, sort_keys=False, default_flow_style=False) if value else ""
    return "" if value is None else str(value)


# libyaml's emitter and parser where PyYAML has them (a metadata.yaml costs ~10 times less).
_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
