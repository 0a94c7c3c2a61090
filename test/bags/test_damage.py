"""Damage the reader must see (tracked_ems.bags.mcap_records, reader) and the CRCs the
recorder writes for it: every chunk's CRC and the summary CRC; a chunk it cannot trust
ends the readable part; a damaged summary is ignored; records that do not add up to the
summary are reported; bags of other writers (rosbags', mcap's; with or without CRCs,
uncompressed, zstd, lz4) still read whole. A property test: whatever bytes are damaged,
the reader either refuses with one line, or flags the damage, or reads every message."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import pytest
from bag_samples import NS, battery, odom
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tracked_ems.bags.mcap_records import CHUNK_CRC_OFFSET, FOOTER_SIZE, MAGIC
from tracked_ems.bags.messages import serialize
from tracked_ems.bags.reader import BagReader
from tracked_ems.bags.typestore import msgdef, typestore
from tracked_ems.ros.topics import GRAPH_TOPICS

pytestmark = pytest.mark.replay

ODOM, BATTERY = "/vehicle/odom", "/vehicle/battery"


def messages(n: int = 400) -> list[tuple[str, int, object]]:
    out: list[tuple[str, int, object]] = []
    for k in range(n):
        out.append((ODOM, NS + k * NS // 20, odom(k, 0.01 * k, float(k))))
        if k % 4 == 0:
            out.append((BATTERY, NS + k * NS // 20, battery(k, 0.5 + 1e-4 * k)))
    return out


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the top-level records."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data) - len(MAGIC):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, opcode, length))
        pos += 9 + length
    return out


@pytest.fixture(scope="module")
def crc_bag(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """Our recorder's MCAP, three chunks (flushed twice): 500 messages."""
    from tracked_ems.bags.recorder import BagWriter

    path = tmp_path_factory.mktemp("damage") / "bag"
    with BagWriter(path) as writer:
        for topic in (ODOM, BATTERY):
            writer.add_topic(topic, GRAPH_TOPICS[topic])
        for k, (topic, t, msg) in enumerate(messages()):
            writer.write(topic, t, serialize(msg))
            if k in (150, 300):
                writer.flush()
    return next(path.glob("*.mcap")).read_bytes()


def read_all(path: Path) -> tuple[list[tuple[str, int, bytes]], BagReader]:
    reader = BagReader(path)
    return [(m.topic, m.time_ns, m.data) for m in reader.raw_messages()], reader


def test_recorder_writes_chunk_and_summary_crcs(crc_bag: bytes, tmp_path: Path) -> None:
    chunks = [(pos, length) for pos, op, length in records(crc_bag) if op == 0x06]
    assert len(chunks) == 3
    for pos, _ in chunks:
        # chunk: start u64, end u64, uncompressed size u64, CRC u32, compression (u32 + text), records (u64 + bytes)
        usize, crc, clen = struct.unpack_from("<QII", crc_bag, pos + 9 + 16)
        assert pos + CHUNK_CRC_OFFSET == pos + 9 + 24
        data_at = pos + 9 + 32 + clen + 8
        assert crc != 0 and zlib.crc32(crc_bag[data_at : data_at + usize]) == crc
    summary_start, _, summary_crc = struct.unpack_from("<QQI", crc_bag, len(crc_bag) - FOOTER_SIZE + 9)
    footer = crc_bag[len(crc_bag) - FOOTER_SIZE : len(crc_bag) - 12]
    assert summary_crc == zlib.crc32(footer, zlib.crc32(crc_bag[summary_start : len(crc_bag) - FOOTER_SIZE]))
    # The mcap library agrees (it checks chunk CRCs when asked).
    from mcap.reader import make_reader

    path = tmp_path / "ok.mcap"
    path.write_bytes(crc_bag)
    with path.open("rb") as f:
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) == len(messages())


def test_a_flipped_bit_in_a_chunk_ends_the_readable_part_there(crc_bag: bytes, tmp_path: Path) -> None:
    second = [pos for pos, op, _ in records(crc_bag) if op == 0x06][1]
    data = bytearray(crc_bag)
    data[second + 400] ^= 0x04  # inside a message's CDR: only the CRC can tell
    path = tmp_path / "flip.mcap"
    path.write_bytes(bytes(data))
    got, reader = read_all(path)
    whole = [(t, ts, serialize(m)) for t, ts, m in messages()]
    assert 0 < len(got) < len(whole) and got == whole[: len(got)]
    assert reader.truncation is not None and "chunk checksum mismatch" in reader.truncation.reason
    assert reader.message_count == len(got)  # the note counts what was read, not the summary


def test_a_damaged_summary_is_ignored_and_the_data_read(crc_bag: bytes, tmp_path: Path) -> None:
    summary_start = struct.unpack_from("<Q", crc_bag, len(crc_bag) - FOOTER_SIZE + 9)[0]
    stats = next(pos for pos, op, _ in records(crc_bag) if op == 0x0B and pos > summary_start)
    data = bytearray(crc_bag)
    data[stats + 9] ^= 0x01  # the statistics' message count: the summary CRC no longer matches
    path = tmp_path / "summary.mcap"
    path.write_bytes(bytes(data))
    got, reader = read_all(path)
    assert len(got) == len(messages()) and reader.truncation is None
    assert reader.topics[ODOM].message_count == 400


def rosbags_bag(path: Path, compress: bool) -> bytes:
    """rosbags' own writer (chunk CRC 0, summary CRC 0), zstd chunks when ``compress``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compress:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        conns = {t: writer.add_connection(t, GRAPH_TOPICS[t], typestore=typestore()) for t in (ODOM, BATTERY)}
        for topic, t, msg in messages():
            writer.write(conns[topic], t, serialize(msg))
    return next(path.glob("*.mcap")).read_bytes()


def test_records_that_do_not_add_up_to_the_summary_are_reported(tmp_path: Path) -> None:
    """Without CRCs (rosbags' writer) a summary that counts more than the data holds is damage."""
    data = bytearray(rosbags_bag(tmp_path / "plain", compress=False))
    summary_start = struct.unpack_from("<Q", data, len(data) - FOOTER_SIZE + 9)[0]
    stats = next(pos for pos, op, _ in records(bytes(data)) if op == 0x0B and pos > summary_start)
    # statistics: message_count u64, schema u16, channel u32, attachment u32, metadata u32,
    # chunk u32, start u64, end u64, then the channel counts map (u32 length, u16 id, u64 n).
    first_count = stats + 9 + 8 + 2 + 4 * 4 + 8 + 8 + 4 + 2
    struct.pack_into("<Q", data, first_count, struct.unpack_from("<Q", data, first_count)[0] + 1)
    path = tmp_path / "counts.mcap"
    path.write_bytes(bytes(data))
    got, reader = read_all(path)
    assert len(got) == len(messages())
    assert reader.truncation is not None and reader.truncation.kind == "damaged"
    assert "the summary counts 401 messages on /vehicle/odom, the data section holds 400" in reader.truncation_note()
    assert reader.truncation_note().startswith("bag damaged (")


def test_a_record_that_does_not_belong_in_the_data_section_stops_the_read(crc_bag: bytes, tmp_path: Path) -> None:
    second = [pos for pos, op, _ in records(crc_bag) if op == 0x06][1]
    data = bytearray(crc_bag)
    data[second] = 0x00
    path = tmp_path / "opcode.mcap"
    path.write_bytes(bytes(data))
    got, reader = read_all(path)
    assert 0 < len(got) < len(messages())
    assert reader.truncation is not None and "opcode 0x00 in the data section" in reader.truncation.reason


@pytest.mark.parametrize("compress", [False, True], ids=["plain", "zstd"])
def test_rosbags_writer_bags_read_whole(tmp_path: Path, compress: bool) -> None:
    rosbags_bag(tmp_path / "b", compress)
    got, reader = read_all(tmp_path / "b")
    assert got == [(t, ts, serialize(m)) for t, ts, m in messages()] and reader.truncation is None


def mcap_writer_bag(path: Path, compression: str, crcs: bool, chunked: bool) -> Path:
    """The plain ``mcap`` library's writer, 4 kB chunks."""
    from mcap.writer import CompressionType, Writer

    with path.open("wb") as f:
        writer = Writer(f, chunk_size=4096, compression=CompressionType[compression.upper()], enable_crcs=crcs,
                        use_chunking=chunked)  # fmt: skip
        writer.start(profile="ros2")
        channels = {}
        for topic in (ODOM, BATTERY):
            schema = writer.register_schema(GRAPH_TOPICS[topic], "ros2msg", msgdef(GRAPH_TOPICS[topic]).encode())
            channels[topic] = writer.register_channel(topic, "cdr", schema)
        for topic, t, msg in messages():
            writer.add_message(channels[topic], log_time=t, data=serialize(msg), publish_time=t)
        writer.finish()
    return path


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
@pytest.mark.parametrize("crcs", [False, True], ids=["no_crc", "crc"])
@pytest.mark.parametrize("chunked", [True, False], ids=["chunked", "unchunked"])
def test_mcap_writer_bags_read_whole(tmp_path: Path, compression: str, crcs: bool, chunked: bool) -> None:
    got, reader = read_all(mcap_writer_bag(tmp_path / "m.mcap", compression, crcs, chunked))
    assert reader.truncation is None, reader.truncation_note()
    assert sorted(got) == sorted((t, ts, serialize(m)) for t, ts, m in messages())


@pytest.fixture(scope="module")
def lz4_bag(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The mcap library's writer: lz4 chunks with CRCs."""
    return mcap_writer_bag(tmp_path_factory.mktemp("lz4") / "m.mcap", "lz4", True, True).read_bytes()


DAMAGE = st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(1, 255)), min_size=1, max_size=4)
CUT = st.one_of(st.none(), st.floats(0.0, 1.0, exclude_max=True))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(damage=DAMAGE, cut=CUT)
def test_any_damage_is_refused_flagged_or_harmless(
    crc_bag: bytes, tmp_path: Path, damage: list[tuple[float, int]], cut: float | None
) -> None:
    """Never a silent loss: no note means every message, byte for byte, in order."""
    check_damage(crc_bag, tmp_path, damage, cut, in_order=True)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(damage=DAMAGE, cut=CUT)
def test_any_damage_to_a_compressed_foreign_bag_is_refused_flagged_or_harmless(
    lz4_bag: bytes, tmp_path: Path, damage: list[tuple[float, int]], cut: float | None
) -> None:
    check_damage(lz4_bag, tmp_path, damage, cut, in_order=False)


def check_damage(bag: bytes, tmp_path: Path, damage: list[tuple[float, int]], cut: float | None,
                 in_order: bool) -> None:  # fmt: skip
    """``bag`` damaged: one line, or a note with the counts of what was read, or all of it.
    (The mcap writer files a chunk's messages by channel: per-topic order, not file order.)"""
    data = bytearray(bag)
    for where, xor in damage:
        data[int(where * len(data))] ^= xor
    if cut is not None:
        data = data[: int(cut * len(data))]
    path = tmp_path / "fuzz.mcap"
    path.write_bytes(bytes(data))
    whole = [(t, ts, serialize(m)) for t, ts, m in messages()]
    try:
        got, reader = read_all(path)
    except ValueError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    if not in_order:
        got, whole = sorted(got), sorted(whole)
    if reader.truncation is None:
        assert got == whole
    else:
        assert "\n" not in reader.truncation_note()
        assert reader.message_count == len(got)  # the note counts what was read
        if reader.truncation.kind == "truncated":
            assert set(got) <= set(whole)  # nothing invented
            if in_order:
                assert got == whole[: len(got)]  # a prefix


def test_a_damaged_file_of_a_split_bag_ends_the_prefix(crc_bag: bytes, tmp_path: Path) -> None:
    """A two-file bag whose first file has a bad chunk: nothing of the second file is read
    (it would leave a hole, not a prefix), and the counts say what was read."""
    import yaml

    from tracked_ems.bags.recorder import BagWriter

    whole = [(t, ts, serialize(m)) for t, ts, m in messages()]
    half = len(whole) // 2
    bag = tmp_path / "split"
    bag.mkdir()
    for k, part in enumerate((whole[:half], whole[half:])):
        with BagWriter(tmp_path / f"part{k}") as writer:
            for topic in (ODOM, BATTERY):
                writer.add_topic(topic, GRAPH_TOPICS[topic])
            for n, (topic, t, data) in enumerate(part):
                writer.write(topic, t, data)
                if n == 100:
                    writer.flush()
        (tmp_path / f"part{k}" / f"part{k}.mcap").rename(bag / f"split_{k}.mcap")
    meta = yaml.safe_load((tmp_path / "part0" / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["relative_file_paths"] = ["split_0.mcap", "split_1.mcap"]
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    got, reader = read_all(bag)
    assert got == whole and reader.truncation is None
    first = bag / "split_0.mcap"
    data = bytearray(first.read_bytes())
    second_chunk = [pos for pos, op, _ in records(bytes(data)) if op == 0x06][1]
    data[second_chunk + 300] ^= 0x01
    first.write_bytes(bytes(data))
    got, reader = read_all(bag)
    assert 0 < len(got) < half and got == whole[: len(got)]
    assert reader.truncation is not None and reader.message_count == len(got)
    assert reader.end_ns < whole[half][1]


def test_damaged_metadata_is_one_line(crc_bag: bytes, tmp_path: Path) -> None:
    """metadata.yaml cut, flipped to binary, or of the wrong shape: one ValueError line."""
    import random

    from tracked_ems.bags.recorder import BagWriter

    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic(ODOM, GRAPH_TOPICS[ODOM])
        writer.write(ODOM, NS, serialize(odom(NS, 1.0, 0.0)))
    meta = tmp_path / "bag" / "metadata.yaml"
    good = meta.read_bytes()
    rng = random.Random(3)
    variants = [good[: len(good) * k // 10] for k in range(10)]
    variants += [bytes(b ^ 0xFF if rng.random() < 0.02 else b for b in good) for _ in range(10)]
    variants += [b"\xff\xfe\x00garbage", b"- 1\n- 2\n", b"rosbag2_bagfile_information: 3\n",
                 b"rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: 7\n"]  # fmt: skip
    for data in variants:
        meta.write_bytes(data)
        try:
            reader = BagReader(tmp_path / "bag")
        except ValueError as exc:
            assert str(exc) and "\n" not in str(exc), data
            continue
        assert reader.message_count == 1  # damage the YAML did not notice (a comment, a value)


@pytest.mark.parametrize("opcode", [0x0F, 0x02], ids=["data_end", "footer"])
def test_a_fake_end_record_in_an_unfinished_file_is_damage(crc_bag: bytes, tmp_path: Path, opcode: int) -> None:
    """A flipped opcode that reads as the end of the data, in a file without a summary to check against."""
    chunks = [pos for pos, op, _ in records(crc_bag) if op == 0x06]
    data = bytearray(crc_bag[: chunks[-1] + 50])  # cut: no summary
    data[chunks[1]] = opcode
    path = tmp_path / "end.mcap"
    path.write_bytes(bytes(data))
    got, reader = read_all(path)
    assert 0 < len(got) < len(messages())
    assert reader.truncation is not None and "misplaced end record" in reader.truncation.reason
