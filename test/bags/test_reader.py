"""tracked_ems.bags.reader (with bagdir, mcap_records, schemas): round trips, filters, and
every kind of bad input gives one clear ValueError line (or, for a cut file, the valid
prefix and how much of it)."""

from __future__ import annotations

import shutil
import sqlite3
import struct
from pathlib import Path

import pytest
from bag_samples import NS, battery, input_messages, odom, write_bag, write_input_bag

from tracked_ems.bags.mcap_records import MAGIC
from tracked_ems.bags.reader import BagReader, read_messages
from tracked_ems.bags.recorder import BagWriter
from tracked_ems.ros.topics import GRAPH_TOPICS, REQUIRED_INPUT_TOPICS

pytestmark = pytest.mark.replay

INPUTS = {t: GRAPH_TOPICS[t] for t in REQUIRED_INPUT_TOPICS}


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("reader") / "inputs"
    write_input_bag(path, duration_s=10.0)
    return path


def one_line(exc: pytest.ExceptionInfo[ValueError]) -> str:
    text = str(exc.value)
    assert "\n" not in text and text, f"not one line: {text!r}"
    return text


def test_round_trip_values_and_order(bag: Path) -> None:
    expected = input_messages(duration_s=10.0)
    got = list(read_messages(bag))
    assert [(t, ts) for t, ts, _ in got] == [(t, ts) for t, ts, _ in expected]
    speeds = [m.twist.twist.linear.x for t, _, m in got if t == "/vehicle/odom"]
    assert speeds == pytest.approx([0.01 * k for k in range(200)])
    reader = BagReader(bag)
    assert reader.topics["/vehicle/odom"].message_count == 200
    assert reader.topics["/vehicle/genset_state"].msgtype == "tracked_ems_msgs/msg/GensetState"
    assert reader.start_ns == 5 * NS and reader.end_ns == expected[-1][1]
    assert reader.truncation is None and reader.truncation_note() == ""
    reader.require(INPUTS)


def test_topic_and_time_filters(bag: Path) -> None:
    reader = BagReader(bag)
    window = list(reader.messages(["/vehicle/battery"], start_ns=7 * NS, end_ns=8 * NS))
    assert [ts for _, ts, _ in window] == [7 * NS + k * NS // 10 for k in range(10)]
    assert {t for t, _, _ in window} == {"/vehicle/battery"}
    with pytest.raises(ValueError, match="no topic /nope in the bag"):
        list(reader.messages(["/nope"]))


def test_bag_folder_file_and_metadata_paths_are_equivalent(bag: Path) -> None:
    mcap = next(bag.glob("*.mcap"))
    counts = {p: BagReader(p).message_count for p in (bag, mcap, bag / "metadata.yaml")}
    assert len(set(counts.values())) == 1 and counts[bag] == len(input_messages(10.0))


def test_also_read_by_rosbags_anyreader(bag: Path) -> None:
    """The rosbag2 folder is a standard one: rosbags' own reader opens it."""
    from rosbags.highlevel import AnyReader

    from tracked_ems.bags.typestore import typestore

    with AnyReader([bag], default_typestore=typestore()) as reader:
        n = sum(1 for _ in reader.messages())
        assert n == len(input_messages(10.0))


def test_multi_chunk_bag_order_per_topic(tmp_path: Path) -> None:
    """> 1 MiB: several chunks; per-topic order survives chunk boundaries."""
    msgs = [("/vehicle/odom", 10 * NS + k * NS // 100, odom(k, 0.001 * k, float(k))) for k in range(3000)]
    write_bag(tmp_path / "big", msgs)
    got = [m.pose.pose.position.x for _, _, m in read_messages(tmp_path / "big")]
    assert got == [float(k) for k in range(3000)]


# ---------------------------------------------------------------------- truncation
def cut_copy(bag: Path, dest: Path, fraction: float) -> tuple[Path, int]:
    src = next(bag.glob("*.mcap"))
    data = src.read_bytes()
    size = int(len(data) * fraction)
    dest.write_bytes(data[:size])
    return dest, size


def test_truncated_mid_chunk_reads_valid_prefix_and_says_how_much(tmp_path: Path) -> None:
    msgs = [("/vehicle/odom", 10 * NS + k * NS // 100, odom(k, 0.001 * k, float(k))) for k in range(6000)]
    write_bag(tmp_path / "big", msgs)  # ~4 MB, 4 chunks
    cut, size = cut_copy(tmp_path / "big", tmp_path / "cut.mcap", 0.6)
    reader = BagReader(cut)
    xs = [m.pose.pose.position.x for _, _, m in reader.messages()]
    n = len(xs)
    # The valid prefix: messages 0..n-1 in order, the two whole chunks before the cut (the
    # cut one's CRC cannot be checked, so its records are not used), none invented.
    assert xs == [float(k) for k in range(n)]
    assert 0.45 * 6000 < n <= 0.6 * 6000
    assert reader.truncation is not None and reader.truncation.total_bytes == size
    assert reader.truncation.valid_bytes <= size
    note = reader.truncation_note()
    assert note.startswith("bag truncated (cut mid-chunk at byte ")
    assert f"of {size} bytes" in note and f"{n} messages" in note and "\n" not in note
    assert reader.message_count == n


def test_a_cut_chunk_without_crc_keeps_its_complete_messages(tmp_path: Path) -> None:
    """A foreign writer's cut chunk (no CRC, uncompressed): its complete records are the prefix."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from tracked_ems.bags.messages import serialize
    from tracked_ems.bags.typestore import typestore

    expected = input_messages(10.0)
    with Writer(tmp_path / "plain", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        topics = sorted({t for t, _, _ in expected})
        conns = {t: writer.add_connection(t, GRAPH_TOPICS[t], typestore=typestore()) for t in topics}
        for topic, t, msg in expected:
            writer.write(conns[topic], t, serialize(msg))
    cut, _ = cut_copy(tmp_path / "plain", tmp_path / "half.mcap", 0.5)
    reader = BagReader(cut)
    got = list(reader.messages())
    assert 0 < len(got) < len(expected)
    assert [(t, ts) for t, ts, _ in got] == [(t, ts) for t, ts, _ in expected[: len(got)]]


def test_a_cut_chunk_with_crc_is_not_used(bag: Path, tmp_path: Path) -> None:
    """Our recorder's chunks carry a CRC: a cut one cannot be checked, so none of it is read."""
    cut, _ = cut_copy(bag, tmp_path / "half.mcap", 0.5)  # inside the only chunk
    reader = BagReader(cut)
    assert list(reader.messages()) == [] and reader.message_count == 0
    assert reader.truncation is not None and reader.truncation.reason.startswith("cut mid-chunk")


def test_file_without_end_records_is_a_truncation_not_an_error(bag: Path, tmp_path: Path) -> None:
    """An unfinished recording cut exactly after a chunk: all its messages, flagged."""
    with BagWriter(tmp_path / "flushed") as writer:
        writer.add_topic("/vehicle/battery", GRAPH_TOPICS["/vehicle/battery"])
        from tracked_ems.bags.messages import serialize

        for k in range(50):
            writer.write("/vehicle/battery", NS + k, serialize(battery(NS + k, 0.5)))
        writer.flush()
        snapshot = writer.mcap_path.read_bytes()
    (tmp_path / "crashed").mkdir()
    (tmp_path / "crashed" / "crashed.mcap").write_bytes(snapshot)
    reader = BagReader(tmp_path / "crashed")  # folder without metadata.yaml
    assert sum(1 for _ in reader.messages()) == 50
    assert reader.truncation is not None and "not finalised" in reader.truncation.reason


def test_cut_before_any_message(bag: Path, tmp_path: Path) -> None:
    data = next(bag.glob("*.mcap")).read_bytes()
    data_start = len(MAGIC) + 9 + struct.unpack_from("<Q", data, len(MAGIC) + 1)[0]
    path = tmp_path / "tiny.mcap"
    path.write_bytes(data[: data_start + 20])  # inside the first chunk's header
    reader = BagReader(path)
    assert reader.message_count == 0 and reader.truncation is not None
    with pytest.raises(ValueError) as exc:
        reader.require(INPUTS)
    assert one_line(exc).endswith(f"bag has no messages (cut mid-chunk at byte {data_start})")


@pytest.mark.parametrize("size", [0, 5, 8, 12])
def test_cut_in_the_magic_or_header(bag: Path, tmp_path: Path, size: int) -> None:
    data = next(bag.glob("*.mcap")).read_bytes()[:size]
    path = tmp_path / "head.mcap"
    path.write_bytes(data)
    with pytest.raises(ValueError) as exc:
        BagReader(path)
    assert str(path) in one_line(exc)


def test_corrupt_chunk_checksum_stops_there(tmp_path: Path) -> None:
    """A chunk whose CRC does not match is damage: read up to it, flag it."""
    msgs = [("/vehicle/odom", NS + k, odom(k, 1.0, float(k))) for k in range(3000)]
    write_bag(tmp_path / "b", msgs)
    mcap = next((tmp_path / "b").glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    # rosbags writes CRC 0 (= not set); set a wrong CRC in the second chunk's header.
    first = data.index(b"\x06", len(MAGIC) + 9 + struct.unpack_from("<Q", data, len(MAGIC) + 1)[0])
    length = struct.unpack_from("<Q", data, first + 1)[0]
    second = first + 9 + length
    while data[second] != 0x06:  # skip message indexes after the first chunk
        second += 9 + struct.unpack_from("<Q", data, second + 1)[0]
    struct.pack_into("<I", data, second + 9 + 24, 0xDEADBEEF)
    path = tmp_path / "crc.mcap"
    path.write_bytes(bytes(data))
    reader = BagReader(path)
    xs = [m.pose.pose.position.x for _, _, m in reader.messages()]
    assert 0 < len(xs) < 3000 and xs == [float(k) for k in range(len(xs))]
    assert reader.truncation is not None and "checksum" in reader.truncation.reason


# ---------------------------------------------------------------------- bad input
def test_empty_bag(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "empty") as writer:
        writer.add_topic("/vehicle/odom", GRAPH_TOPICS["/vehicle/odom"])
    reader = BagReader(tmp_path / "empty")
    assert reader.message_count == 0 and list(reader.messages()) == []
    with pytest.raises(ValueError) as exc:
        reader.require(INPUTS)
    assert one_line(exc).endswith("bag has no messages")


def test_missing_required_topics(tmp_path: Path) -> None:
    write_bag(tmp_path / "partial", [m for m in input_messages(3.0) if m[0] != "/vehicle/battery"])
    with pytest.raises(ValueError) as exc:
        BagReader(tmp_path / "partial").require(INPUTS)
    text = one_line(exc)
    assert "bag has no /vehicle/battery (sensor_msgs/msg/BatteryState); no other topic of that type (bag has: " in text
    assert "/vehicle/odom (nav_msgs/msg/Odometry)" in text


def test_required_topic_with_wrong_type(tmp_path: Path) -> None:
    msgs = [("/vehicle/battery", NS, odom(NS, 1.0, 0.0))] + [
        m for m in input_messages(2.0) if m[0] != "/vehicle/battery"
    ]
    write_bag(tmp_path / "wrong", msgs, types={"/vehicle/battery": "nav_msgs/msg/Odometry"})
    with pytest.raises(ValueError) as exc:
        BagReader(tmp_path / "wrong").require(INPUTS)
    assert (
        "topic /vehicle/battery has type nav_msgs/msg/Odometry, expected sensor_msgs/msg/BatteryState"
        in one_line(exc)
    )


def one_message_mcap(path: Path, topic: str, msgtype: str, schema_text: bytes, data: bytes) -> Path:
    """An MCAP written with the plain ``mcap`` writer: one channel, one ros2msg schema, one message at 1 s."""
    from mcap.writer import Writer

    with path.open("wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2")
        schema = writer.register_schema(msgtype, "ros2msg", schema_text)
        channel = writer.register_channel(topic, "cdr", schema)
        writer.add_message(channel, log_time=NS, data=data, publish_time=NS)
        writer.finish()
    return path


def test_unknown_type_without_schema(tmp_path: Path) -> None:
    """A channel whose type is neither in the typestore nor described in the bag."""
    path = one_message_mcap(tmp_path / "unknown.mcap", "/vehicle/odom", "acme_msgs/msg/Secret", b"",
                            b"\x00\x01\x00\x00")  # fmt: skip
    reader = BagReader(path)
    assert reader.topics["/vehicle/odom"].msgtype == "acme_msgs/msg/Secret"
    with pytest.raises(ValueError) as exc:
        list(reader.messages())
    assert "topic /vehicle/odom: unknown message type acme_msgs/msg/Secret" in one_line(exc)


def test_foreign_type_with_schema_is_decoded(tmp_path: Path) -> None:
    """A type we do not know but the bag describes: decoded from its embedded schema."""
    from tracked_ems.bags.typestore import build_typestore

    store = build_typestore()
    from rosbags.typesys import get_types_from_msg

    store.register(get_types_from_msg("float64 depth_m\nstring name", "acme_msgs/msg/Probe"))
    raw = bytes(
        store.serialize_cdr(store.types["acme_msgs/msg/Probe"](depth_m=2.5, name="p1"), "acme_msgs/msg/Probe")
    )
    path = one_message_mcap(tmp_path / "foreign.mcap", "/acme/probe", "acme_msgs/msg/Probe",
                            b"float64 depth_m\nstring name", raw)  # fmt: skip
    ((topic, _, msg),) = list(read_messages(path))
    assert (topic, msg.depth_m, msg.name) == ("/acme/probe", 2.5, "p1")


def test_our_type_with_a_different_embedded_definition_is_refused(tmp_path: Path) -> None:
    """A bag recorded with another version of GensetState must not be misread."""
    old = b"std_msgs/Header header\nfloat64 engine_speed_rpm\n" + b"=" * 80 + b"\nMSG: std_msgs/Header\n"
    old += b"builtin_interfaces/Time stamp\nstring frame_id\n" + b"=" * 80
    old += b"\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    path = one_message_mcap(tmp_path / "old.mcap", "/vehicle/genset_state", "tracked_ems_msgs/msg/GensetState", old,
                            b"\x00\x01\x00\x00" + bytes(24))  # fmt: skip
    with pytest.raises(ValueError) as exc:
        list(read_messages(path))
    assert "definition of tracked_ems_msgs/msg/GensetState differs from this version's" in one_line(exc)


def test_undecodable_message_names_topic_and_time(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "junk") as writer:
        writer.add_topic("/vehicle/odom", GRAPH_TOPICS["/vehicle/odom"])
        writer.write("/vehicle/odom", 3 * NS, b"\x00\x01\x00\x00\x05")
    with pytest.raises(ValueError) as exc:
        list(read_messages(tmp_path / "junk"))
    assert (
        "topic /vehicle/odom, message 0 at t = 3.000 s: cannot decode as nav_msgs/msg/Odometry"
        in one_line(exc)
    )


def test_non_bag_inputs(tmp_path: Path) -> None:
    csv = tmp_path / "path.csv"
    csv.write_text("x_m,y_m\n0,0\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    db3 = tmp_path / "old.db3"
    sqlite3.connect(db3).execute("create table t (x)").connection.close()
    folder = tmp_path / "folder"
    folder.mkdir()
    cases = {
        csv: "not an MCAP file",
        empty: "empty file, not a bag",
        db3: "a sqlite3 file, but not a rosbag2 bag (no topics and messages tables)",
        folder: "not a bag (no metadata.yaml and no .mcap or .db3 file)",
        tmp_path / "missing": "no such file or folder",
    }
    for path, message in cases.items():
        with pytest.raises(ValueError) as exc:
            BagReader(path)
        text = one_line(exc)
        assert message in text and str(path) in text


def test_bad_metadata(bag: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    meta = copy / "metadata.yaml"
    meta.write_text(meta.read_text().replace("storage_identifier: mcap", "storage_identifier: rosbag_v1"))
    with pytest.raises(ValueError, match="storage 'rosbag_v1' is not supported, only MCAP and sqlite3"):
        BagReader(copy)
    meta.write_text("rosbag2_bagfile_information: [1, 2")
    with pytest.raises(ValueError, match="not a rosbag2 metadata file"):
        BagReader(copy)
    shutil.copy(bag / "metadata.yaml", meta)
    next(copy.glob("*.mcap")).unlink()
    with pytest.raises(ValueError, match="lists inputs.mcap, which is missing"):
        BagReader(copy)
