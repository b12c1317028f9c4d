# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""BagWriter / BagReader: rosbag2 layout, MCAP contents, kill-tolerance and error reporting.

No ROS graph here: CDR bytes come from rclpy's serializer (no rclpy.init), and the files are
also read back independently through mcap's own reader and mcap_ros2's decoder.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from typing import List, Tuple

import pytest
import yaml
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Footer, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64

from deepc_ros.bags.bagfile import (BagError, BagMessage, BagReader, BagTruncatedWarning, BagWriter,
                                    message_definition, qos_profiles_yaml, type_description_hash)

T0 = 1_700_000_000_000_000_000
DELIM = "=" * 80 + "\n"
RELIABLE_QOS = qos_profiles_yaml([{"history": "unknown", "depth": 0, "reliability": "reliable",
                                   "durability": "volatile", "liveliness": "automatic"}])


class FakeClock:

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def float_cdr(value: float) -> bytes:
    return serialize_message(Float64(data=value))


def temperature_cdr(value: float, stamp_ns: int) -> bytes:
    msg = Temperature()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = "zone1"
    msg.temperature = value
    msg.variance = 0.25
    return serialize_message(msg)


def write_sample_bag(folder: Path, n_float: int = 50, n_temp: int = 30, **kwargs) -> BagWriter:
    """Two topics, interleaved; log times strictly increase in write order."""
    writer = BagWriter(folder, **kwargs)
    writer.add_topic("/zone/temperature", "sensor_msgs/msg/Temperature", RELIABLE_QOS)
    writer.add_topic("/u", "std_msgs/msg/Float64", RELIABLE_QOS)
    t = T0
    for i in range(max(n_float, n_temp)):
        if i < n_temp:
            t += 1000
            writer.write("/zone/temperature", temperature_cdr(20.0 + i, t), t, t - 10)
        if i < n_float:
            t += 1000
            writer.write("/u", float_cdr(float(i)), t, t - 20)
    return writer


def read_metadata(folder: Path) -> dict:
    return yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


# ---------------------------------------------------------------------------------------------
# Round trip
# ---------------------------------------------------------------------------------------------

def test_round_trip_with_bag_reader(tmp_path: Path) -> None:
    folder = tmp_path / "run1"
    writer = write_sample_bag(folder)
    writer.close()
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    assert writer.counts["/u"].written == 50 and writer.counts["/u"].received == 50

    reader = BagReader(folder)
    assert not reader.truncated
    assert reader.recovered == {"/zone/temperature": 30, "/u": 50}
    temp = reader.topics["/zone/temperature"]
    assert temp.type == "sensor_msgs/msg/Temperature"
    assert temp.serialization_format == "cdr"
    assert temp.message_count == 30
    assert temp.offered_qos_profiles == RELIABLE_QOS
    assert temp.qos_profiles()[0]["reliability"] == "reliable"
    assert temp.type_description_hash == type_description_hash("sensor_msgs/msg/Temperature")
    assert temp.type_description_hash.startswith("RIHS01_")

    messages = list(reader.messages())
    assert len(messages) == 80
    times = [m.log_time_ns for m in messages]
    assert times == sorted(times)
    assert all(isinstance(m, BagMessage) for m in messages)
    u_values = [reader.decode(m).data for m in messages if m.topic == "/u"]
    assert u_values == [float(i) for i in range(50)]
    first_temp = next(m for m in messages if m.topic == "/zone/temperature")
    assert first_temp.type_name == "sensor_msgs/msg/Temperature"
    assert first_temp.publish_time_ns == first_temp.log_time_ns - 10
    decoded = reader.decode(first_temp)
    assert decoded.temperature == 20.0 and decoded.header.frame_id == "zone1"
    assert [m.topic for m in reader.messages(topics=["/u"])] == ["/u"] * 50
    pairs = list(reader.iter_decoded(["/zone/temperature"]))
    assert [d.temperature for _, d in pairs] == [20.0 + i for i in range(30)]


def test_independent_mcap_reader_sees_rosbag2_layout(tmp_path: Path) -> None:
    folder = tmp_path / "bag"
    write_sample_bag(folder).close()
    with open(folder / "bag_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 80
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {"sensor_msgs/msg/Temperature", "std_msgs/msg/Float64"}
        assert {s.encoding for s in schemas.values()} == {"ros2msg"}
        share = Path(sys.prefix) / "share"
        temp_text = schemas["sensor_msgs/msg/Temperature"].data.decode()
        expected = ((share / "sensor_msgs/msg/Temperature.msg").read_text()
                    + "\n" + DELIM + "MSG: std_msgs/Header\n"
                    + (share / "std_msgs/msg/Header.msg").read_text()
                    + "\n" + DELIM + "MSG: builtin_interfaces/Time\n"
                    + (share / "builtin_interfaces/msg/Time.msg").read_text())
        assert temp_text == expected
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert channel.metadata["offered_qos_profiles"] == RELIABLE_QOS
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        counts = {summary.channels[cid].topic: n
                  for cid, n in summary.statistics.channel_message_counts.items()}
        assert counts == {"/zone/temperature": 30, "/u": 50}
        decoded = [(c.topic, d) for _, c, _, d in reader.iter_decoded_messages()]
        assert [d.data for t, d in decoded if t == "/u"] == [float(i) for i in range(50)]
        assert [d.temperature for t, d in decoded if t == "/zone/temperature"][-1] == 49.0
        rosbag2_meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(rosbag2_meta) == 1
        inner = yaml.safe_load(rosbag2_meta[0].metadata["serialized_metadata"])
        assert inner["message_count"] == 80 and inner["storage_identifier"] == "mcap"


def test_metadata_yaml_final(tmp_path: Path) -> None:
    folder = tmp_path / "meta"
    write_sample_bag(folder, ros_distro="kilted", custom_data={"run": "7"}).close()
    info = read_metadata(folder)
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["message_count"] == 80
    assert info["relative_file_paths"] == ["meta_0.mcap"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0 + 1000
    assert info["duration"]["nanoseconds"] == 79 * 1000
    assert info["files"] == [{"path": "meta_0.mcap",
                              "starting_time": {"nanoseconds_since_epoch": T0 + 1000},
                              "duration": {"nanoseconds": 79 * 1000}, "message_count": 80}]
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["custom_data"] == {"run": "7"} and info["ros_distro"] == "kilted"
    by_topic = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert by_topic["/u"]["message_count"] == 50
    assert by_topic["/zone/temperature"]["message_count"] == 30
    meta = by_topic["/u"]["topic_metadata"]
    assert meta["type"] == "std_msgs/msg/Float64"
    assert meta["serialization_format"] == "cdr"
    # Version 9 (rosbag2's yaml.hpp, version >= 9): a YAML sequence of QoS maps with string
    # policies and {sec, nsec} durations, not the version-8 YAML string.
    assert meta["offered_qos_profiles"] == [{
        "history": "unknown", "depth": 0, "reliability": "reliable", "durability": "volatile",
        "deadline": {"sec": 9223372036, "nsec": 854775807},
        "lifespan": {"sec": 9223372036, "nsec": 854775807},
        "liveliness": "automatic",
        "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
        "avoid_ros_namespace_conventions": False}]
    assert meta["type_description_hash"] == type_description_hash("std_msgs/msg/Float64")


def test_metadata_ros_distro_defaults_to_kilted(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ROS_DISTRO", raising=False)
    write_sample_bag(tmp_path / "plain").close()
    assert read_metadata(tmp_path / "plain")["ros_distro"] == "kilted"
    monkeypatch.setenv("ROS_DISTRO", "rolling")
    write_sample_bag(tmp_path / "env").close()
    assert read_metadata(tmp_path / "env")["ros_distro"] == "rolling"


@pytest.mark.parametrize("version", [8, 9])
def test_unflushed_topic_qos_read_from_either_metadata_version(tmp_path: Path,
                                                               version: int) -> None:
    """A topic that only metadata.yaml lists (never flushed into the file) keeps its QoS.

    Whether the metadata stores it as version 9's sequence or version 8's YAML string.
    """
    folder = tmp_path / "bag"
    write_sample_bag(folder).close()
    path = folder / "metadata.yaml"
    doc = yaml.safe_load(path.read_text())
    topics = doc["rosbag2_bagfile_information"]["topics_with_message_count"]
    extra = {"name": "/only_in_metadata", "type": "std_msgs/msg/Float64",
             "serialization_format": "cdr", "type_description_hash": ""}
    extra["offered_qos_profiles"] = (RELIABLE_QOS if version == 8
                                     else yaml.safe_load(RELIABLE_QOS))
    topics.append({"topic_metadata": extra, "message_count": 0})
    doc["rosbag2_bagfile_information"]["version"] = version
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    info = BagReader(folder).topics["/only_in_metadata"]
    assert info.message_count == 0
    assert info.qos_profiles() == yaml.safe_load(RELIABLE_QOS)


def test_a_channel_per_publisher_keeps_who_sent_each_message(tmp_path: Path) -> None:
    folder = tmp_path / "pubs"
    with BagWriter(folder) as writer:
        writer.add_topic("/u", "std_msgs/msg/Float64", RELIABLE_QOS)
        plant = writer.add_publisher("/u", "/plant", "01ab")
        other = writer.add_publisher("/u", "/intruder", "02cd")
        for i in range(6):
            writer.write([plant, other, "/u"][i % 3], float_cdr(float(i)), T0 + i, T0 + i)
        with pytest.raises(BagError, match="unknown topic '/v'"):
            writer.add_publisher("/v", "/plant")
    with BagReader(folder) as reader:
        got = [(m.publisher, reader.decode(m).data) for m in reader.messages()]
        assert reader.topics["/u"].message_count == 6  # one topic, its channels' messages
        # Read linearly too (a truncated file has no index): the same publishers.
        f = reader._files[0]
        f._indexed = False
        assert [(m.publisher, reader.decode(m).data) for m in reader.messages()] == got
    assert got == [("/plant", 0.0), ("/intruder", 1.0), (None, 2.0),
                   ("/plant", 3.0), ("/intruder", 4.0), (None, 5.0)]
    meta = read_metadata(folder)
    assert [t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]] == ["/u"]
    assert meta["topics_with_message_count"][0]["message_count"] == 6


def test_out_of_order_log_times_are_sorted_and_bare_mcap_opens(tmp_path: Path) -> None:
    folder = tmp_path / "ooo"
    with BagWriter(folder) as writer:
        writer.add_topic("/u", "std_msgs/msg/Float64")
        for i, t in enumerate([5, 3, 9, 1, 7]):
            writer.write("/u", float_cdr(float(i)), T0 + t, T0 + t)
    reader = BagReader(folder / "ooo_0.mcap")
    assert [m.log_time_ns - T0 for m in reader.messages()] == [1, 3, 5, 7, 9]
    assert reader.metadata is None  # a bare file has no metadata.yaml to read


def test_message_definition_nested_depth_first_like_rosbag2() -> None:
    encoding, text = message_definition("geometry_msgs/msg/PoseStamped")
    assert encoding == "ros2msg"
    sections = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert sections == ["geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
                        "std_msgs/Header", "builtin_interfaces/Time"]
    assert message_definition("std_msgs/msg/Float64")[1].count(DELIM) == 0
    assert message_definition("no_such_pkg/msg/Nothing") == ("", "")
    assert type_description_hash("no_such_pkg/msg/Nothing") == ""
    with pytest.raises(BagError):
        message_definition("not a type")


def test_qos_profiles_yaml_format() -> None:
    text = qos_profiles_yaml([{"history": 1, "depth": 10, "reliability": 2, "durability": 1,
                               "deadline": 1_500_000_000, "liveliness": 1}])
    assert text.splitlines() == [
        "- history: keep_last",
        "  depth: 10",
        "  reliability: best_effort",
        "  durability: transient_local",
        "  deadline:",
        "    sec: 1",
        "    nsec: 500000000",
        "  lifespan:",
        "    sec: 9223372036",
        "    nsec: 854775807",
        "  liveliness: automatic",
        "  liveliness_lease_duration:",
        "    sec: 9223372036",
        "    nsec: 854775807",
        "  avoid_ros_namespace_conventions: false",
    ]
    assert qos_profiles_yaml([]) == ""
    with pytest.raises(ValueError):
        qos_profiles_yaml([{"reliability": "sometimes"}])


def test_bag_module_does_not_import_rclpy() -> None:
    code = ("import sys, deepc_ros.bags.bagfile; "
            "bad = [m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


# ---------------------------------------------------------------------------------------------
# Flushing and metadata while recording (what survives a kill)
# ---------------------------------------------------------------------------------------------

def test_metadata_written_at_open_and_refreshed_with_flushed_counts(tmp_path: Path) -> None:
    clock = FakeClock()
    folder = tmp_path / "live"
    writer = BagWriter(folder, flush_interval=1.0, metadata_interval=2.0, clock=clock)
    info = read_metadata(folder)
    assert info["message_count"] == 0 and info["topics_with_message_count"] == []
    assert info["relative_file_paths"] == ["live_0.mcap"]

    writer.add_topic("/u", "std_msgs/msg/Float64", RELIABLE_QOS)
    assert [t["message_count"] for t in read_metadata(folder)["topics_with_message_count"]] == [0]
    for i in range(5):
        writer.write("/u", float_cdr(float(i)), T0 + i, T0 + i)
    clock.t += 1.5
    writer.maybe_flush()  # flush due, metadata not yet
    assert read_metadata(folder)["message_count"] == 0
    writer.write("/u", float_cdr(5.0), T0 + 5, T0 + 5)  # pending, not flushed yet
    clock.t += 0.6
    writer.maybe_flush()  # metadata due: shows what the file holds (5), not the pending one
    info = read_metadata(folder)
    assert info["message_count"] == 5
    assert info["topics_with_message_count"][0]["message_count"] == 5
    writer.close()
    assert read_metadata(folder)["message_count"] == 6


def test_flush_interval_bounds_what_a_kill_loses(tmp_path: Path) -> None:
    clock = FakeClock()
    folder = tmp_path / "flush"
    writer = BagWriter(folder, chunk_size=1 << 20, flush_interval=1.0, clock=clock)
    writer.add_topic("/u", "std_msgs/msg/Float64")
    mcap_path = folder / "flush_0.mcap"
    size0 = mcap_path.stat().st_size
    assert size0 > 0  # the header is on disk right away
    writer.write("/u", float_cdr(0.0), T0, T0)
    clock.t += 0.5
    writer.write("/u", float_cdr(1.0), T0 + 1, T0 + 1)
    assert mcap_path.stat().st_size == size0  # still in the open chunk
    clock.t += 0.6
    writer.write("/u", float_cdr(2.0), T0 + 2, T0 + 2)  # > 1 s since the last flush
    size1 = mcap_path.stat().st_size
    assert size1 > size0
    writer.write("/u", float_cdr(3.0), T0 + 3, T0 + 3)
    clock.t += 1.1
    writer.maybe_flush()  # a timer flush, no write needed
    assert mcap_path.stat().st_size > size1

    # What a SIGKILL would leave: the file as it is now, without summary or footer.
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(mcap_path, killed / "killed_0.mcap")
    with pytest.warns(BagTruncatedWarning, match="recovered 4 messages"):
        reader = BagReader(killed)
    assert reader.truncated and reader.recovered == {"/u": 4}
    assert [reader.decode(m).data for m in reader.messages()] == [0.0, 1.0, 2.0, 3.0]
    writer.close()


def test_small_chunks_reach_the_file_without_a_flush(tmp_path: Path) -> None:
    folder = tmp_path / "chunks"
    writer = BagWriter(folder, chunk_size=4096, flush_interval=3600.0)
    writer.add_topic("/u", "std_msgs/msg/Float64")
    for i in range(2000):  # ~86 KiB of records: many 4 KiB chunks
        writer.write("/u", float_cdr(float(i)), T0 + i, T0 + i)
    # A copy of the file as it is now (no flush, no close) is a bag whose complete chunks
    # hold every message but those of the open chunk, in order and decodable.
    snapshot = tmp_path / "snapshot"
    snapshot.mkdir()
    shutil.copy(folder / "metadata.yaml", snapshot / "metadata.yaml")
    shutil.copy(folder / "chunks_0.mcap", snapshot / "chunks_0.mcap")
    writer.close()
    reader = BagReader(snapshot, warn=False)
    got = [reader.decode(m).data for m in reader.messages()]
    assert reader.truncated
    assert got == [float(i) for i in range(len(got))]
    # A message record is 43 bytes (opcode 1, length 8, channel 2, sequence 4, log and publish
    # time 8 + 8, CDR 12): the open chunk (< 4096 bytes) holds at most 4096 // 43 + 1 = 96.
    assert 2000 - 96 <= len(got) < 2000


# ---------------------------------------------------------------------------------------------
# Truncated files
# ---------------------------------------------------------------------------------------------

def _chunk_layout(mcap_path: Path) -> Tuple[List[Tuple[int, int]], int, int]:
    """(chunk end offset, messages in chunk) per chunk, the DataEnd offset and the header end.

    Found with mcap's own reader.
    """
    with open(mcap_path, "rb") as f:
        summary = make_reader(f).get_summary()
        layout = []
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            n = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
            layout.append((ci.chunk_start_offset + ci.chunk_length, n))
        f.seek(-(29 + 8), 2)  # Footer record (1 + 8 + 8 + 8 + 4 bytes) and magic
        footer = next(StreamReader(f, skip_magic=True).records)
        assert isinstance(footer, Footer)
        f.seek(0)
        records = StreamReader(f).records
        next(records)  # Header
        header_end = f.tell()
    return layout, footer.summary_start - 13, header_end  # DataEnd record: 1 + 8 + 4 bytes


def test_truncated_files_recover_complete_chunks(tmp_path: Path) -> None:
    source = tmp_path / "full"
    write_sample_bag(source, n_float=120, n_temp=80, chunk_size=1024).close()
    full_path = source / "full_0.mcap"
    full = list(BagReader(source).messages())
    written = []  # (topic, value) in write order, as write_sample_bag interleaves them
    for i in range(120):
        if i < 80:
            written.append(("/zone/temperature", 20.0 + i))
        written.append(("/u", float(i)))
    data = full_path.read_bytes()
    layout, data_end, header_end = _chunk_layout(full_path)
    assert len(layout) >= 5

    def expected_for(cut: int) -> int:
        return sum(n for end, n in layout if end <= cut)

    (end1, _), (end2, n2), (end3, _) = layout[0], layout[1], layout[2]
    cuts = {
        "after header": header_end,
        "inside chunk 2": (end1 + end2) // 2,
        "just after chunk 3": end3,
        "inside last chunk": layout[-1][0] - 7,
        "no summary": data_end,
        "footer cut": len(data) - 1,
    }
    for label, cut in cuts.items():
        folder = tmp_path / f"cut_{cut}"
        folder.mkdir()
        shutil.copy(source / "metadata.yaml", folder / "metadata.yaml")
        (folder / "full_0.mcap").write_bytes(data[:cut])
        with pytest.warns(BagTruncatedWarning, match="file ends early") as record:
            reader = BagReader(folder)
        assert str(folder / "full_0.mcap") in str(record[0].message)
        expected = expected_for(cut) if cut < data_end else len(full)
        assert reader.truncated, label
        got = list(reader.messages())
        assert len(got) == expected == sum(reader.recovered.values()), label
        assert got == full[:expected], label  # log times rise in write order: a prefix
        # Every recovered message decodes to the value written (write_sample_bag's order).
        values = [(m.topic, reader.decode(m).data if m.topic == "/u"
                   else reader.decode(m).temperature) for m in got]
        assert values == written[:expected], label
        # metadata.yaml topics stay visible even when no chunk survived
        assert set(reader.topics) == {"/u", "/zone/temperature"}, label
    assert expected_for(cuts["inside chunk 2"]) == layout[0][1] < layout[0][1] + n2


def test_truncated_without_warning_when_asked(tmp_path: Path) -> None:
    source = tmp_path / "src"
    write_sample_bag(source).close()
    path = source / "src_0.mcap"
    path.write_bytes(path.read_bytes()[:-100])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reader = BagReader(path, warn=False)
    assert reader.truncated and reader.message_count == 80


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------

def test_reader_errors_name_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "nope"
    with pytest.raises(BagError, match=str(missing)):
        BagReader(missing)

    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match="not a bag folder"):
        BagReader(empty)

    only_meta = tmp_path / "only_meta"
    write_sample_bag(only_meta).close()
    (only_meta / "only_meta_0.mcap").unlink()
    with pytest.raises(BagError, match="only_meta_0.mcap listed in metadata.yaml is missing"):
        BagReader(only_meta)

    text = tmp_path / "notes.mcap"
    text.write_text("hello, I am not an MCAP file\n")
    with pytest.raises(BagError, match=f"{text}: not an MCAP file"):
        BagReader(text)
    zero = tmp_path / "zero.mcap"
    zero.write_bytes(b"")
    with pytest.raises(BagError, match="empty file"):
        BagReader(zero)

    sqlite = tmp_path / "sqlite"
    sqlite.mkdir()
    (sqlite / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 5, "storage_identifier": "sqlite3", "relative_file_paths": ["x_0.db3"]}}))
    with pytest.raises(BagError, match="sqlite3"):
        BagReader(sqlite)
    assert issubclass(BagError, ValueError)


def _corrupt_first_chunk(path: Path) -> None:
    layout, _, _ = _chunk_layout(path)
    data = bytearray(path.read_bytes())
    end = layout[0][0]
    for i in range(end - 40, end - 30):  # inside the chunk's records, covered by its CRC
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def test_corrupted_chunk_in_complete_file(tmp_path: Path) -> None:
    folder = tmp_path / "bad"
    write_sample_bag(folder, chunk_size=1024).close()
    path = folder / "bad_0.mcap"
    _corrupt_first_chunk(path)
    reader = BagReader(folder)  # the summary is intact; the chunk is read lazily
    with pytest.raises(BagError, match=f"{path}: corrupted chunk"):
        list(reader.messages())


def test_corrupted_chunk_in_truncated_file(tmp_path: Path) -> None:
    folder = tmp_path / "badcut"
    write_sample_bag(folder, chunk_size=1024).close()
    path = folder / "badcut_0.mcap"
    _corrupt_first_chunk(path)
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(BagError, match=f"{path}: corrupted"):
        BagReader(folder)


def test_writer_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="storage"):
        BagWriter(tmp_path / "a", storage="sqlite3")
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "x").write_text("x")
    with pytest.raises(BagError, match=f"{busy}: bag folder already exists"):
        BagWriter(busy)

    empty_ok = tmp_path / "empty_ok"
    empty_ok.mkdir()
    writer = BagWriter(empty_ok)
    cid = writer.add_topic("/u", "std_msgs/msg/Float64")
    assert writer.add_topic("/u", "std_msgs/msg/Float64") == cid
    with pytest.raises(BagError, match="already added"):
        writer.add_topic("/u", "sensor_msgs/msg/Temperature")
    with pytest.raises(BagError, match="unknown topic"):
        writer.write("/v", float_cdr(1.0), T0, T0)
    assert writer.write(cid, float_cdr(1.0), T0, T0)
    writer.close()
    writer.close()  # idempotent
    assert writer.write("/u", float_cdr(2.0), T0 + 1, T0 + 1) is False
    assert writer.counts["/u"].received == 2 and writer.counts["/u"].written == 1
    assert BagReader(empty_ok).message_count == 1


def test_empty_bag_is_readable(tmp_path: Path) -> None:
    folder = tmp_path / "nothing"
    with BagWriter(folder) as writer:
        writer.add_topic("/u", "std_msgs/msg/Float64")
    reader = BagReader(folder)
    assert not reader.truncated
    assert list(reader.messages()) == []
    assert reader.topics["/u"].message_count == 0
    assert read_metadata(folder)["message_count"] == 0
