# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""rosbag2-compatible MCAP bags: a writer for pre-serialized CDR messages and a tolerant reader.

A bag is a folder holding ``metadata.yaml`` (rosbag2 ``rosbag2_bagfile_information``, version 9)
and ``<folder name>_0.mcap`` (MCAP profile ``ros2``, schemas ``ros2msg``, messages ``cdr``), laid
out the way ``ros2 bag record -s mcap`` lays it out, so that rosbag2 tools and other readers
recognise it.

This module deliberately does not import rclpy: bags can be written from serialized bytes and read
back (and decoded through ``mcap_ros2``) on machines without a ROS runtime. Message definitions
and type hashes are looked up in the ``share/<pkg>/msg`` folders of the installed message packages.

The writer is built to survive being killed: chunks are small, the file is flushed at least every
``flush_interval`` seconds and ``metadata.yaml`` is rewritten every ``metadata_interval`` seconds,
so a SIGKILLed recorder loses about the last second and still leaves a bag folder. A folder that
cannot be written fails at once with a :class:`BagError`; a write error later (disk full) stops
the writer (``error`` is set, further messages are counted as received, not written): the MCAP
file is cut back to its last complete flush and ``metadata.yaml`` keeps the counts of that flush,
so what was written stays readable. The reader
recovers every complete chunk of such a truncated file and says so (:class:`BagTruncatedWarning`).
"""
from __future__ import annotations

import copy
import functools
import heapq
import importlib.util
import json
import os
import re
import sys
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Callable, Dict, Iterable, Iterator, List, Mapping, NamedTuple
from typing import Optional, Sequence, Tuple, Union

import yaml
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter

__all__ = [
    "BagError",
    "BagMessage",
    "BagReader",
    "BagTruncatedWarning",
    "BagWriter",
    "PUBLISHER_KEY",
    "PUBLISHER_GID_KEY",
    "TopicCounts",
    "TopicInfo",
    "message_definition",
    "package_share_dir",
    "qos_profiles_yaml",
    "type_description_hash",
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
        raise BagError(f"{type_name!r}: not a ROS type name (expected pkg/msg/Type or pkg/Type)")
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
            raise BagError(f"{type_name}: message definition nests too deeply")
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


class _MetadataDumper(getattr(yaml, "CSafeDumper", yaml.SafeDumper)):  # type: ignore[misc]
    """Writes multi-line strings (the QoS YAML) as literal blocks, as readable as rosbag2's."""

    def ignore_aliases(self, data: Any) -> bool:  # noqa: D102 - no &anchors: plain YAML
        return True


def _represent_str(dumper: yaml.SafeDumper, value: str) -> yaml.Node:
    style = "|" if "\n" in value else None
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style=style)


_MetadataDumper.add_representer(str, _represent_str)


# --------------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------------

@dataclass
class TopicCounts:
    """Messages handed to :meth:`BagWriter.write` (received) and accepted into the file.

    Attributes
    ----------
    received : int
        Messages handed to ``write``.
    written : int
        Messages accepted into the file.
    """

    received: int = 0
    written: int = 0


@dataclass
class _WriterTopic:
    name: str
    type_name: str
    channel_id: int
    serialization_format: str
    qos_yaml: str
    type_hash: str
    counts: TopicCounts = field(default_factory=TopicCounts)
    flushed: int = 0  # written messages known to be in the file (at the last flush)


_COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4}


class BagWriter:
    """Write pre-serialized messages into a new rosbag2 bag folder with MCAP storage.

    Parameters
    ----------
    folder : str or os.PathLike
        The bag folder to create; it must not exist or be empty.
    chunk_size : int, optional
        MCAP chunk size in bytes; small chunks bound what a kill can lose.
    storage : str, optional
        Only ``"mcap"``.
    compression : str, optional
        MCAP chunk compression, ``"none"`` (rosbag2's default), ``"zstd"`` or ``"lz4"``.
    flush_interval : float, optional
        At most this many seconds between a message and its flush to the file (checked on each
        write and on :meth:`maybe_flush`, which a recorder calls on a timer).
    metadata_interval : float, optional
        Seconds between rewrites of ``metadata.yaml`` while recording.
    ros_distro : str or None, optional
        Stored in the metadata; defaults to ``$ROS_DISTRO``.
    custom_data : mapping of str to str or None, optional
        Key/values stored in the metadata's ``custom_data``.
    clock : callable, optional
        Monotonic clock in seconds (injectable for tests).

    Raises
    ------
    BagError
        If the folder exists and is not empty, or an option is not supported.
    """

    def __init__(
        self,
        folder: Union[str, os.PathLike],
        *,
        chunk_size: int = 64 * 1024,
        storage: str = STORAGE_ID,
        compression: str = "none",
        flush_interval: float = 1.0,
        metadata_interval: float = 2.0,
        ros_distro: Optional[str] = None,
        custom_data: Optional[Mapping[str, str]] = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if storage != STORAGE_ID:
            raise ValueError(f"unsupported storage {storage!r}: only {STORAGE_ID!r} is available")
        if compression not in _COMPRESSION:
            raise ValueError(f"unknown compression {compression!r}; use one of "
                             f"{sorted(_COMPRESSION)}")
        self.folder = Path(folder)
        try:
            if self.folder.exists() and (not self.folder.is_dir() or any(self.folder.iterdir())):
                raise BagError(f"{self.folder}: bag folder already exists and is not empty")
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"{self.folder}: cannot create the bag folder: {exc.strerror or exc} "
                           "(is the output folder writable?)") from None
        self.mcap_name = f"{self.folder.resolve().name}_0.mcap"
        self.mcap_path = self.folder / self.mcap_name
        self.metadata_path = self.folder / METADATA_FILE
        self._flush_interval = flush_interval
        self._metadata_interval = metadata_interval
        self._ros_distro = (os.environ.get("ROS_DISTRO") or DEFAULT_ROS_DISTRO
                            if ros_distro is None else ros_distro)
        self._custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._clock = clock
        self._lock = threading.RLock()
        self._topics: Dict[str, _WriterTopic] = {}
        self._by_channel: Dict[int, _WriterTopic] = {}
        self._schemas: Dict[str, int] = {}
        self._pending = 0
        self._start_ns: Optional[int] = None
        self._end_ns: Optional[int] = None
        self._flushed_times: Tuple[Optional[int], Optional[int]] = (None, None)
        self._metadata_dirty = False
        self.closed = False
        self.error: Optional[OSError] = None  # the write error that stopped the writer
        self._good_size = 0  # bytes of the file known complete (at the last successful flush)

        try:
            self._file: IO[bytes] = open(self.mcap_path, "xb")
        except OSError as exc:
            raise BagError(f"{self.mcap_path}: cannot create the bag file: "
                           f"{exc.strerror or exc} (is the output folder writable?)") from None
        try:
            self._mcap = _McapWriter(self._file, chunk_size=chunk_size,
                                     compression=_COMPRESSION[compression])
            self._mcap.start(profile="ros2", library="deepc_ros.bags.bagfile (mcap-python)")
            self._file.flush()  # a killed writer still leaves a recognisable MCAP header
            self._good_size = self._file.tell()
            now = self._clock()
            self._last_flush = now
            self._last_metadata = now
            self._write_metadata_file()
        except OSError as exc:
            try:
                self._file.close()
            except OSError:
                pass
            raise BagError(f"{self.folder}: cannot write the bag: {exc.strerror or exc} "
                           "(disk full or folder not writable?)") from None
        except BaseException:
            self._file.close()
            raise

    # -- topics and messages --------------------------------------------------------------

    def add_topic(self, name: str, type_name: str, qos_yaml: str = "", type_hash: str = "",
                  *, serialization_format: str = "cdr") -> int:
        """Register a topic and return its MCAP channel id (idempotent for the same type).

        Parameters
        ----------
        name : str
            Topic name.
        type_name : str
            ROS 2 type name ``pkg/msg/Type``.
        qos_yaml : str, optional
            The publishers' offered QoS (see :func:`qos_profiles_yaml`).
        type_hash : str, optional
            The RIHS01 hash; looked up in the installed package when empty.
        serialization_format : str, optional
            Serialization of the data (``"cdr"``).

        Returns
        -------
        int
            The channel id.

        Raises
        ------
        BagError
            If the topic was added with another type, or the file cannot be written.
        """
        with self._lock:
            self._check_open()
            known = self._topics.get(name)
            if known is not None:
                if known.type_name != type_name:
                    raise BagError(f"{self.mcap_path}: topic {name} already added with type "
                                   f"{known.type_name}, not {type_name}")
                return known.channel_id
            if not type_hash:
                type_hash = type_description_hash(type_name)
            try:
                return self._add_topic_locked(name, type_name, qos_yaml, type_hash,
                                              serialization_format)
            except OSError as exc:
                self._fail(exc)
                raise BagError(f"{self.mcap_path}: write failed: {exc.strerror or exc}") from None

    def _add_topic_locked(self, name: str, type_name: str, qos_yaml: str, type_hash: str,
                          serialization_format: str) -> int:
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            encoding, text = message_definition(type_name)
            if not encoding:
                warnings.warn(f"{type_name}: no message definition installed; the bag "
                              "stores the topic without a schema text", stacklevel=3)
            schema_id = self._mcap.register_schema(name=type_name, encoding=encoding,
                                                   data=text.encode("utf-8"))
            self._schemas[type_name] = schema_id
        channel_id = self._mcap.register_channel(
            topic=name, message_encoding=serialization_format, schema_id=schema_id,
            metadata={"offered_qos_profiles": qos_yaml, "topic_type_hash": type_hash})
        topic = _WriterTopic(name, type_name, channel_id, serialization_format, qos_yaml,
                             type_hash)
        self._topics[name] = topic
        self._by_channel[channel_id] = topic
        self._write_metadata_file()  # the topic shows up even if the writer is killed now
        return channel_id

    def add_publisher(self, name: str, publisher: str, gid: str = "") -> int:
        """Register a channel of topic ``name`` for the messages of one publisher.

        The channel has the topic's schema and metadata plus ``publisher`` (the node's fully
        qualified name, "" if the graph never named it) and ``publisher_gid`` (its endpoint
        id, hex): so a bag tells which node sent each message (:attr:`BagMessage.publisher`).
        ``metadata.yaml`` still lists the topic once, with all its channels' messages.

        Parameters
        ----------
        name : str
            A topic added with :meth:`add_topic`.
        publisher : str
            The publishing node, e.g. ``/zone_02/plant``.
        gid : str, optional
            Its endpoint id (hex).

        Returns
        -------
        int
            The channel id.

        Raises
        ------
        BagError
            For a topic not added, or if the file cannot be written.
        """
        with self._lock:
            self._check_open()
            topic = self._topics.get(name)
            if topic is None:
                raise BagError(f"{self.mcap_path}: unknown topic {name!r}; call add_topic first")
            try:
                channel_id = self._mcap.register_channel(
                    topic=name, message_encoding=topic.serialization_format,
                    schema_id=self._schemas[topic.type_name],
                    metadata={"offered_qos_profiles": topic.qos_yaml,
                              "topic_type_hash": topic.type_hash,
                              PUBLISHER_KEY: publisher, PUBLISHER_GID_KEY: gid})
            except OSError as exc:
                self._fail(exc)
                raise BagError(f"{self.mcap_path}: write failed: {exc.strerror or exc}") from None
            self._by_channel[channel_id] = topic
            return channel_id

    def write(self, channel_or_topic: Union[int, str], data: bytes, log_time_ns: int,
              publish_time_ns: int, sequence: int = 0) -> bool:
        """Append one serialized message.

        Parameters
        ----------
        channel_or_topic : int or str
            Channel id from :meth:`add_topic`, or a registered topic name.
        data : bytes
            The serialized (CDR) message.
        log_time_ns : int
            Receive time [ns].
        publish_time_ns : int
            Publish time [ns].
        sequence : int, optional
            MCAP sequence number.

        Returns
        -------
        bool
            True if written; False (and counted) if the bag is closed.

        Raises
        ------
        BagError
            For an unknown topic or channel, or if the file cannot be written.
        """
        topic = (self._by_channel.get(channel_or_topic) if isinstance(channel_or_topic, int)
                 else self._topics.get(channel_or_topic))
        channel_id = (channel_or_topic if isinstance(channel_or_topic, int) or topic is None
                      else topic.channel_id)
        if topic is None:
            raise BagError(f"{self.mcap_path}: unknown topic or channel {channel_or_topic!r}; "
                           "call add_topic first")
        if log_time_ns < 0 or publish_time_ns < 0:
            raise ValueError(f"negative timestamp on {topic.name}: log {log_time_ns}, "
                             f"publish {publish_time_ns}")
        with self._lock:
            topic.counts.received += 1
            if self.closed:
                return False
            try:
                self._mcap.add_message(channel_id=channel_id, log_time=log_time_ns,
                                       data=data, publish_time=publish_time_ns, sequence=sequence)
            except OSError as exc:
                self._fail(exc)
                return False
            topic.counts.written += 1
            self._pending += 1
            if self._start_ns is None or log_time_ns < self._start_ns:
                self._start_ns = log_time_ns
            if self._end_ns is None or log_time_ns > self._end_ns:
                self._end_ns = log_time_ns
            try:
                self._maybe_flush_locked(self._clock())
            except OSError as exc:
                self._fail(exc)  # this message was in the tail that is cut off
                return False
            return True

    # -- durability -----------------------------------------------------------------------

    def flush(self) -> None:
        """Finish the current chunk and push everything to the OS (no fsync)."""
        with self._lock:
            if self.closed:
                return
            try:
                self._flush_locked(self._clock())
            except OSError as exc:
                self._fail(exc)

    def maybe_flush(self) -> None:
        """Flush and refresh ``metadata.yaml`` when their intervals have passed.

        Call this periodically so that a message followed by silence still reaches the file.
        """
        with self._lock:
            if not self.closed:
                try:
                    self._maybe_flush_locked(self._clock())
                except OSError as exc:
                    self._fail(exc)

    def _maybe_flush_locked(self, now: float) -> None:
        if self._pending and now - self._last_flush >= self._flush_interval:
            self._flush_locked(now)
        if self._metadata_dirty and now - self._last_metadata >= self._metadata_interval:
            self._write_metadata_file()
            self._last_metadata = now

    def _flush_locked(self, now: float) -> None:
        self._mcap.flush()
        self._good_size = self._file.tell()
        self._last_flush = now
        if self._pending:
            self._pending = 0
            for topic in self._topics.values():
                topic.flushed = topic.counts.written
            self._flushed_times = (self._start_ns, self._end_ns)
            self._metadata_dirty = True

    def close(self) -> None:
        """Write the MCAP summary (statistics, indexes) and the final ``metadata.yaml``."""
        with self._lock:
            if self.closed:
                return
            try:
                self._flush_locked(self._clock())
                for topic in self._topics.values():
                    topic.flushed = topic.counts.written
                self._flushed_times = (self._start_ns, self._end_ns)
                # rosbag2 also keeps its metadata inside the MCAP file, as a Metadata record.
                info = self._bag_info()
                self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.dump(
                    info, Dumper=_MetadataDumper, sort_keys=False)})
                self._mcap.finish()
                self._file.flush()
            except OSError as exc:
                self._fail(exc)
                return
            finally:
                if not self.closed:
                    self._file.close()
                    self.closed = True
            try:
                self._write_metadata_file()
            except OSError as exc:
                self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """A write failed (disk full, I/O error): stop writing, keep the last flush readable.

        What was complete at the last flush stays readable (the file cut back to it,
        metadata.yaml counting it).
        """
        if self.error is None:
            self.error = exc
        if not self.closed:
            self.closed = True
            try:
                self._file.close()  # flushing its buffer may fail again: the tail is cut below
            except OSError:
                pass
            try:
                if self.mcap_path.stat().st_size > self._good_size:
                    os.truncate(self.mcap_path, self._good_size)
            except OSError:
                pass
        # What the file holds now: the messages of the last successful flush.
        for topic in self._topics.values():
            topic.counts.written = topic.flushed
        try:
            self._write_metadata_file()
        except OSError:
            pass  # the previous metadata.yaml stays: it counts no more than the file holds

    @property
    def failed(self) -> bool:
        return self.error is not None

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- counters ---------------------------------------------------------------------------

    @property
    def topics(self) -> Dict[str, str]:
        """Topic name -> type name, in the order added."""
        return {name: t.type_name for name, t in self._topics.items()}

    @property
    def counts(self) -> Dict[str, TopicCounts]:
        """Per topic: messages received by :meth:`write` and written to the file."""
        with self._lock:
            return {name: TopicCounts(t.counts.received, t.counts.written)
                    for name, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(t.counts.written for t in self._topics.values())

    # -- metadata.yaml --------------------------------------------------------------------

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f"{self.mcap_path}: bag is closed")

    def _bag_info(self) -> Dict[str, Any]:
        # Counts and times as of the last flush: what a reader can find in the file right now.
        start, end = self._flushed_times
        start_ns = start or 0
        duration_ns = (end - start) if start is not None and end is not None else 0
        total = sum(t.flushed for t in self._topics.values())
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": {"nanoseconds": duration_ns},
            "starting_time": {"nanoseconds_since_epoch": start_ns},
            "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type_name,
                                    "serialization_format": t.serialization_format,
                                    # Version 9: a sequence of QoS maps (version <= 8
                                    # stored this YAML as one string; the MCAP channel
                                    # metadata still does, as rosbag2's mcap plugin).
                                    "offered_qos_profiles": _qos_sequence(t.qos_yaml),
                                    "type_description_hash": t.type_hash},
                 "message_count": t.flushed}
                for t in self._topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.mcap_name],
            "files": [{"path": self.mcap_name,
                       "starting_time": {"nanoseconds_since_epoch": start_ns},
                       "duration": {"nanoseconds": duration_ns},
                       "message_count": total}],
            "custom_data": dict(self._custom_data),
            "ros_distro": self._ros_distro,
        }

    def _write_metadata_file(self) -> None:
        text = yaml.dump({"rosbag2_bagfile_information": self._bag_info()},
                         Dumper=_MetadataDumper, sort_keys=False)
        # Replace atomically: a kill mid-write must not leave a half-written metadata.yaml.
        tmp = self.metadata_path.with_name(METADATA_FILE + ".tmp")
        try:
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.metadata_path)
        except OSError:
            try:
                tmp.unlink()
            except OSError:
                pass
            raise
        self._metadata_dirty = False


# --------------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------------

class BagMessage(NamedTuple):
    """One stored message, not decoded.

    Attributes
    ----------
    topic : str
        Topic name.
    type_name : str
        ROS 2 type name.
    log_time_ns, publish_time_ns : int
        Receive and publish times [ns].
    data : bytes
        The serialized message.
    publisher : str or None
        The node that published it (fully qualified, e.g. ``/plant``) where the recorder
        recorded it (a channel per publisher, :meth:`BagWriter.add_publisher`); "" for a
        publisher the graph never named; None where the bag does not say.
    """

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    publisher: Optional[str] = None


def _publisher(channel: Channel) -> Optional[str]:
    """The publishing node a channel records (None: a channel of any publisher)."""
    return channel.metadata.get(PUBLISHER_KEY) if channel.metadata else None


@dataclass
class TopicInfo:
    """A topic of a bag, as its metadata and MCAP channel describe it.

    Attributes
    ----------
    name : str
        Topic name.
    type : str
        ROS 2 type name.
    serialization_format : str
        Serialization of the data (``"cdr"``).
    offered_qos_profiles : str
        The publishers' QoS as rosbag2's YAML text.
    type_description_hash : str
        RIHS01 type hash ("" if unknown).
    message_count : int
        Messages of the topic.
    schema_encoding : str
        Encoding of the stored definition (``"ros2msg"``, ``"ros2idl"`` or "").
    definition : str
        The stored message definition.
    """

    name: str
    type: str  # noqa: A003  (the field of rosbag2's topic metadata, which names it so)
    serialization_format: str
    offered_qos_profiles: str
    type_description_hash: str
    message_count: int
    schema_encoding: str = ""
    definition: str = ""

    def qos_profiles(self) -> List[Dict[str, Any]]:
        """The offered QoS profiles parsed from their YAML.

        Returns
        -------
        list of dict
            One mapping per profile ([] when none were stored).
        """
        return list(yaml.safe_load(self.offered_qos_profiles) or [])


class _ShortRead(Exception):
    """The file ended inside a record."""


class _StrictStream:
    """File wrapper whose short reads raise, so a truncated record never parses as data."""

    def __init__(self, raw: IO[bytes]) -> None:
        self._raw = raw

    def read(self, size: int = -1) -> bytes:
        data = self._raw.read(size)
        if size is not None and size >= 0 and len(data) < size:
            raise _ShortRead()
        return data


class _McapFile:
    """One MCAP file of a bag: its schemas, channels and counts, and its messages on demand."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.truncated = False
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, Channel] = {}
        self.counts: Dict[int, int] = {}
        self._indexed = False
        if not path.is_file():
            raise BagError(f"{path}: no such file")
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                what = "empty file" if size == 0 else "bad magic"
                raise BagError(f"{path}: not an MCAP file ({what})")
            f.seek(max(0, size - len(MCAP_MAGIC)))
            self._ends_with_magic = size > len(MCAP_MAGIC) and f.read() == MCAP_MAGIC
            if not self._load_summary(f, size):
                self._scan_for_contents(f)

    def _load_summary(self, f: IO[bytes], size: int) -> bool:
        """Use the summary section of a cleanly closed file; False if there is none usable."""
        if not self._ends_with_magic or size < len(MCAP_MAGIC) + _FOOTER_AND_MAGIC:
            return False
        try:
            f.seek(0)
            reader = SeekingReader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return False
        except Exception:  # a damaged summary: the linear scan below decides what is readable
            return False
        self.schemas = dict(summary.schemas)
        self.channels = dict(summary.channels)
        self.counts = {cid: summary.statistics.channel_message_counts.get(cid, 0)
                       for cid in self.channels}
        self._indexed = True
        return True

    def _records(self, f: IO[bytes]) -> Iterator[Any]:
        """Complete records in file order; a file that ends early sets ``truncated``."""
        f.seek(0)
        records = StreamReader(_StrictStream(f), validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except _ShortRead:
                if self._ends_with_magic:  # the file looks complete: a bad length, not a cut
                    raise BagError(f"{self.path}: corrupted record near byte {f.tell()} "
                                   "(length runs past the end of the file)") from None
                self.truncated = True
                return
            except Exception as exc:
                raise BagError(f"{self.path}: corrupted chunk or record near byte {f.tell()}: "
                               f"{exc}") from exc
            yield record  # after the Footer, the loop still checks the closing magic

    def _scan_for_contents(self, f: IO[bytes]) -> None:
        for record in self._records(f):
            if isinstance(record, Schema):
                self.schemas[record.id] = record
            elif isinstance(record, Channel):
                self.channels[record.id] = record
                self.counts.setdefault(record.id, 0)
            elif isinstance(record, Message):
                if record.channel_id not in self.channels:
                    raise BagError(f"{self.path}: message on unknown channel {record.channel_id}")
                self.counts[record.channel_id] += 1

    def messages(self, topics: Optional[set]) -> Iterator[BagMessage]:
        """Messages in log-time order (file order among equal times)."""
        with open(self.path, "rb") as f:
            if self._indexed:
                try:
                    for schema, channel, msg in SeekingReader(f, validate_crcs=True).iter_messages(
                            topics=topics, log_time_order=True):
                        yield BagMessage(channel.topic, schema.name if schema else "",
                                         msg.log_time, msg.publish_time, msg.data,
                                         _publisher(channel))
                except BagError:
                    raise
                except Exception as exc:
                    raise BagError(f"{self.path}: corrupted chunk: {exc}") from exc
                return
            # No index (truncated file): read linearly and sort in memory.
            found = []
            for record in self._records(f):
                if isinstance(record, Message):
                    channel = self.channels[record.channel_id]
                    if topics is None or channel.topic in topics:
                        found.append(record)
        found.sort(key=lambda m: m.log_time)  # stable: keeps file order for equal times
        for msg in found:
            channel = self.channels[msg.channel_id]
            schema = self.schemas.get(channel.schema_id)
            yield BagMessage(channel.topic, schema.name if schema else "", msg.log_time,
                             msg.publish_time, msg.data, _publisher(channel))


class BagReader:
    """Read a rosbag2 bag folder with MCAP storage, or a bare ``.mcap`` file.

    Opening checks the files and reads their summaries; a file whose writer was killed has no
    summary, so it is scanned, every complete chunk is recovered, ``truncated`` is set and a
    :class:`BagTruncatedWarning` is issued. ``recovered`` holds the per-topic counts found in the
    files (for an intact bag, the recorded counts). Problems raise :class:`BagError`; a corrupted
    chunk in an intact file is noticed when its messages are read.

    Parameters
    ----------
    path : str or os.PathLike
        A bag folder (with ``metadata.yaml`` or ``.mcap`` files) or one ``.mcap`` file.
    warn : bool, optional
        Issue :class:`BagTruncatedWarning` for a truncated file.

    Raises
    ------
    BagError
        If the path is missing, not a bag, or a file cannot be read.
    """

    def __init__(self, path: Union[str, os.PathLike], *, warn: bool = True) -> None:
        self.path = Path(path)
        self.metadata: Optional[Dict[str, Any]] = None
        if not self.path.exists():
            raise BagError(f"{self.path}: no such file or directory")
        try:
            if self.path.is_dir():
                os.listdir(self.path)  # an unreadable folder would look like "not a bag"
                file_paths = self._files_of_folder()
            else:
                file_paths = [self.path]
            self._files = [_McapFile(p) for p in file_paths]
        except PermissionError as exc:  # also a folder without search permission
            raise BagError(f"{exc.filename or self.path}: cannot read: "
                           f"{(exc.strerror or str(exc)).lower()}") from None
        except OSError as exc:
            if exc.filename is None:
                raise
            raise BagError(f"{exc.filename}: cannot read: "
                           f"{(exc.strerror or str(exc)).lower()}") from None
        self.truncated = any(f.truncated for f in self._files)
        self.topics: Dict[str, TopicInfo] = self._collect_topics()
        self.recovered: Dict[str, int] = {n: t.message_count for n, t in self.topics.items()}
        self._decoders: Dict[str, Callable[[bytes], Any]] = {}
        if self.truncated and warn:
            cut = ", ".join(str(f.path) for f in self._files if f.truncated)
            warnings.warn(BagTruncatedWarning(
                f"{cut}: file ends early (writer killed?); recovered {self.message_count} "
                f"messages from complete chunks: {self.recovered}"), stacklevel=2)

    def _files_of_folder(self) -> List[Path]:
        meta_path = self.path / METADATA_FILE
        if meta_path.is_file():
            try:
                loaded = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
                info = loaded["rosbag2_bagfile_information"]
            except OSError:
                raise  # unreadable, not malformed: BagReader names the file and the reason
            except Exception as exc:
                raise BagError(f"{meta_path}: not a rosbag2 metadata file: {exc}") from exc
            self.metadata = info
            storage = info.get("storage_identifier")
            if storage != STORAGE_ID:
                raise BagError(f"{meta_path}: storage {storage!r} is not supported (only "
                               f"{STORAGE_ID!r})")
            if info.get("compression_format"):
                raise BagError(f"{meta_path}: rosbag2 file/message compression "
                               f"{info['compression_format']!r} is not supported")
            paths = []
            for rel in info.get("relative_file_paths") or []:
                candidate = self.path / rel
                if not candidate.is_file():  # early rosbag2 versions prefixed the folder name
                    candidate = self.path / Path(rel).name
                if not candidate.is_file():
                    raise BagError(f"{self.path}: file {rel} listed in {METADATA_FILE} is missing")
                paths.append(candidate)
            if paths:
                return paths
        paths = sorted(self.path.glob("*.mcap"))
        if not paths:
            raise BagError(f"{self.path}: not a bag folder (no {METADATA_FILE} listing files "
                           "and no .mcap file)")
        return paths

    def _collect_topics(self) -> Dict[str, TopicInfo]:
        topics: Dict[str, TopicInfo] = {}
        for f in self._files:
            for cid, channel in f.channels.items():
                info = topics.get(channel.topic)
                if info is None:
                    schema = f.schemas.get(channel.schema_id)
                    info = TopicInfo(
                        name=channel.topic,
                        type=schema.name if schema else "",
                        serialization_format=channel.message_encoding,
                        offered_qos_profiles=channel.metadata.get("offered_qos_profiles", ""),
                        type_description_hash=channel.metadata.get("topic_type_hash", ""),
                        message_count=0,
                        schema_encoding=schema.encoding if schema else "",
                        definition=schema.data.decode("utf-8", "replace") if schema else "")
                    topics[channel.topic] = info
                info.message_count += f.counts.get(cid, 0)
        # Topics registered but never flushed live only in metadata.yaml (killed writer).
        for entry in (self.metadata or {}).get("topics_with_message_count") or []:
            meta = entry.get("topic_metadata", {})
            name = meta.get("name")
            if name and name not in topics:
                topics[name] = TopicInfo(
                    name=name, type=meta.get("type", ""),
                    serialization_format=meta.get("serialization_format", ""),
                    offered_qos_profiles=_qos_text(meta.get("offered_qos_profiles")),
                    type_description_hash=meta.get("type_description_hash", ""),
                    message_count=0)
        return topics

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    @property
    def files(self) -> List[Path]:
        return [f.path for f in self._files]

    def messages(self, topics: Optional[Iterable[str]] = None) -> Iterator[BagMessage]:
        """The stored messages in log-time order.

        Parameters
        ----------
        topics : iterable of str or None, optional
            Only these topics; None: all.

        Yields
        ------
        BagMessage
            ``(topic, type_name, log_time_ns, publish_time_ns, data)``.

        Raises
        ------
        BagError
            If a chunk is corrupted.
        """
        wanted = None if topics is None else set(topics)
        streams = [f.messages(wanted) for f in self._files]
        if len(streams) == 1:
            yield from streams[0]
        else:
            yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)

    __iter__ = messages

    def decode(self, message: BagMessage) -> Any:
        """Decode one message's CDR bytes through ``mcap_ros2`` (needs a ``ros2msg`` schema).

        Parameters
        ----------
        message : BagMessage
            A message of this bag.

        Returns
        -------
        object
            The decoded message (attributes as the ROS message's fields).

        Raises
        ------
        BagError
            If the topic has no usable schema or the bytes do not decode.
        """
        decoder = self._decoders.get(message.topic)
        if decoder is None:
            from mcap_ros2.decoder import DecoderFactory
            for f in self._files:
                for channel in f.channels.values():
                    if channel.topic == message.topic:
                        decoder = DecoderFactory().decoder_for(
                            channel.message_encoding, f.schemas.get(channel.schema_id))
                        break
                if decoder is not None:
                    break
            if decoder is None:
                raise BagError(f"{self.path}: cannot decode {message.topic}: no ros2msg schema "
                               "with cdr encoding")
            self._decoders[message.topic] = decoder
        return decoder(message.data)

    def iter_decoded(self, topics: Optional[Iterable[str]] = None
                     ) -> Iterator[Tuple[BagMessage, Any]]:
        """Like :meth:`messages`, paired with the decoded message object.

        Parameters
        ----------
        topics : iterable of str or None, optional
            Only these topics; None: all.

        Yields
        ------
        tuple
            (BagMessage, decoded message).
        """
        for message in self.messages(topics):
            yield message, self.decode(message)

    def close(self) -> None:
        """Nothing stays open between reads; kept for symmetry and ``with`` blocks."""

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
