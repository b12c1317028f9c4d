# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The bag writer: pre-serialized CDR messages into a rosbag2-compatible MCAP bag.

Built to survive being killed: chunks are small, the file is flushed at least every
``flush_interval`` seconds and ``metadata.yaml`` is rewritten every ``metadata_interval``
seconds, so a SIGKILLed recorder loses about the last second and still leaves a bag folder. A
folder that cannot be written fails at once with a :class:`BagError`; a write error later
(disk full) stops the writer (``error`` is set, further messages are counted as received, not
written): the MCAP file is cut back to its last complete flush and ``metadata.yaml`` keeps the
counts of that flush, so what was written stays readable.
"""
from __future__ import annotations

import os
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Callable, Dict, Mapping
from typing import Optional, Tuple, Union

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter

from deepc_ros.bags.format import (DEFAULT_ROS_DISTRO, METADATA_FILE, METADATA_VERSION,
                                   PUBLISHER_GID_KEY, PUBLISHER_KEY, STORAGE_ID, BagError)
from deepc_ros.bags.qos import _qos_sequence
from deepc_ros.ros import typesupport


__all__ = ["TopicCounts", "BagWriter", "message_definition", "type_description_hash"]


def message_definition(type_name: str) -> Tuple[str, str]:
    """:func:`deepc_ros.ros.typesupport.message_definition`, its errors as :class:`BagError`.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    tuple of str
        (encoding, text): ``ros2msg`` or ``ros2idl`` and the definition with its dependencies,
        or ``("", "")`` if the type is not installed.

    Raises
    ------
    BagError
        If ``type_name`` is not a ROS type name or its definition nests too deeply.
    """
    try:
        return typesupport.message_definition(type_name)
    except typesupport.TypeSupportError as exc:
        raise BagError(str(exc)) from None


def type_description_hash(type_name: str) -> str:
    """:func:`deepc_ros.ros.typesupport.type_description_hash`, its errors as :class:`BagError`.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    str
        The RIHS01 hash, or ``""`` if the installed package has none.

    Raises
    ------
    BagError
        If ``type_name`` is not a ROS type name.
    """
    try:
        return typesupport.type_description_hash(type_name)
    except typesupport.TypeSupportError as exc:
        raise BagError(str(exc)) from None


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
