# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The bag reader: a tolerant reader of rosbag2 MCAP bags (and their ``metadata.yaml``).

It recovers every complete chunk of a truncated file (its writer was killed, or the disk was
full) and says so (:class:`BagTruncatedWarning`); messages carry their publisher where the
recorder stored one channel per publisher.
"""
from __future__ import annotations

import heapq
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import (IO, Any, Callable, Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple,
                    Union)

import yaml
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from deepc_ros.bags.format import (MCAP_MAGIC, METADATA_FILE, PUBLISHER_KEY, STORAGE_ID,
                                   _FOOTER_AND_MAGIC, BagError, BagTruncatedWarning)
from deepc_ros.bags.qos import _qos_text

__all__ = ["BagMessage", "TopicInfo", "BagReader"]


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
