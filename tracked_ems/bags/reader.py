"""Read rosbag2 MCAP bags safely: every failure is one clear ``ValueError`` line, and a
file cut short (recorder killed, copy interrupted) still yields its valid prefix.

A bag is a rosbag2 folder (``metadata.yaml`` + its ``.mcap`` files: a recording split by
size or duration is read as one, file after file), a folder holding just one ``.mcap`` (a
recording that never got its ``metadata.yaml``) or a bare ``.mcap``.

Opening indexes the bag: topics, types, counts and time range from the MCAP summary
when the file is complete, otherwise from one scan that finds where the valid data
ends (:class:`Truncation`). Messages then come in file order, each chunk sorted by log
time (stable, so per-topic order is kept), as ``(topic, time_ns, msg)`` decoded with
:func:`tracked_ems.bags.typestore.typestore`; types the store lacks are decoded from the
schema embedded in the bag, and an embedded definition of one of our types that differs
from this version's is refused instead of misread.

The MCAP records are parsed here rather than with ``mcap.reader`` because that reader
cannot tell a cut chunk from a corrupt one; record layouts follow the MCAP spec.
"""

from __future__ import annotations

import struct
import sys
import zlib
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import IO, Any, NamedTuple

import yaml
from lz4.frame import decompress as lz4_decompress
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Channel, Schema, Statistics
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from tracked_ems.bags.typestore import build_typestore, typestore
from tracked_ems.errors import InputError

if sys.version_info >= (3, 14):
    from compression import zstd
else:
    from backports import zstd

MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_STATISTICS, OP_DATA_END = 0x0B, 0x0F
FOOTER_SIZE = 9 + 20 + len(MAGIC)
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQII")


class RawMessage(NamedTuple):
    """One message as stored: CDR bytes, not deserialized."""

    topic: str
    time_ns: int
    data: bytes
    msgtype: str


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    message_count: int  # in the readable part of the file
    offered_qos: tuple[Qos, ...] = ()


@dataclass(frozen=True)
class Truncation:
    """Where a damaged or unfinished MCAP stops being readable."""

    valid_bytes: int
    total_bytes: int
    reason: str

    def describe(self, messages: int, start_ns: int, end_ns: int) -> str:
        pct = 100.0 * self.valid_bytes / self.total_bytes if self.total_bytes else 0.0
        span = f", t = {start_ns / 1e9:.3f} .. {end_ns / 1e9:.3f} s" if messages else ""
        return (
            f"bag truncated ({self.reason}): read the valid prefix, {self.valid_bytes} of "
            f"{self.total_bytes} bytes ({pct:.1f} %), {messages} messages{span}"
        )


@dataclass
class _Index:
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    truncation: Truncation | None = None


def _record_body(stream: bytes | memoryview) -> ReadDataStream:
    return ReadDataStream(BytesIO(bytes(stream)))


class McapFile:
    """One opened MCAP file of a bag; ``path`` is how errors name it."""

    def __init__(self, mcap_path: Path, path: Path) -> None:
        self.path = path
        self.mcap_path = mcap_path
        self.total_bytes = self.mcap_path.stat().st_size
        with self.mcap_path.open("rb") as f:
            self._data_start = _check_header(f, self.mcap_path, self.total_bytes)
            index = _index_from_summary(f, self.total_bytes)
            if index is None:
                index = _Index()
                for _ in _scan(f, self._data_start, self.total_bytes, index, collect=None):
                    pass
        self._index = index
        self._topics: dict[str, TopicInfo] | None = None
        self._stores: dict[int, Typestore] = {}
        self._private_store: Typestore | None = None

    # ------------------------------------------------------------------ index
    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Every topic in the bag (by name) with its type and message count."""
        if self._topics is None:
            self._topics = self._topic_infos()
        return dict(self._topics)

    def _topic_infos(self) -> dict[str, TopicInfo]:
        out: dict[str, TopicInfo] = {}
        for cid, channel in sorted(self._index.channels.items()):
            msgtype = self._msgtype(cid)
            count = self._index.counts.get(cid, 0)
            if channel.topic in out:  # several channels (publishers' QoS) on one topic
                count += out[channel.topic].message_count
            out[channel.topic] = TopicInfo(channel.topic, msgtype, count, _offered_qos(channel))
        return out

    @property
    def message_count(self) -> int:
        return sum(self._index.counts.values())

    @property
    def start_ns(self) -> int:
        return self._index.start_ns if self.message_count else 0

    @property
    def end_ns(self) -> int:
        return self._index.end_ns if self.message_count else 0

    @property
    def truncation(self) -> Truncation | None:
        """Set when the file is cut short or damaged: how much of it is readable."""
        return self._index.truncation

    # ------------------------------------------------------------------ messages
    def raw_messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[RawMessage]:
        """Stored messages of ``topics`` (default: all) with ``start_ns <= t < end_ns``."""
        wanted = self._channel_ids(topics)
        names = {cid: (self._index.channels[cid].topic, self._msgtype(cid)) for cid in wanted}
        lo = 0 if start_ns is None else start_ns
        hi = 2**63 - 1 if end_ns is None else end_ns
        index = _Index()
        with self.mcap_path.open("rb") as f:
            for cid, time_ns, data in _scan(
                f, self._data_start, self.total_bytes, index, collect=(wanted, lo, hi)
            ):
                topic, msgtype = names[cid]
                yield RawMessage(topic, time_ns, data, msgtype)
        if index.truncation is not None and self._index.truncation is None:
            self._index.truncation = index.truncation  # damage the summary did not show
            self._topics = None

    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[tuple[str, int, Any]]:
        """``(topic, time_ns, msg)`` with ``msg`` deserialized (a rosbags dataclass)."""
        wanted = self._channel_ids(topics)
        decoders = {self._index.channels[cid].topic: self._store(cid) for cid in wanted}
        for n, raw in enumerate(self.raw_messages(topics, start_ns, end_ns)):
            try:
                msg = decoders[raw.topic].deserialize_cdr(raw.data, raw.msgtype)
            except Exception as exc:  # rosbags raises assorted errors on bad CDR
                raise InputError(
                    f"{self.path}: topic {raw.topic}, message {n} at t = {raw.time_ns / 1e9:.3f} s: "
                    f"cannot decode as {raw.msgtype} ({type(exc).__name__}: {exc})"
                ) from None
            yield raw.topic, raw.time_ns, msg

    # ------------------------------------------------------------------ types
    def _msgtype(self, cid: int) -> str:
        channel = self._index.channels[cid]
        schema = self._index.schemas.get(channel.schema_id)
        return schema.name if schema is not None else ""

    def _channel_ids(self, topics: Collection[str] | None) -> list[int]:
        """Channels of ``topics`` (all when None); BagReader asks only for topics the file holds."""
        channels = self._index.channels
        if topics is None:
            return sorted(channels)
        return sorted(cid for cid, c in channels.items() if c.topic in topics)

    def _store(self, cid: int) -> Typestore:
        """The typestore that decodes channel ``cid`` (checked against the bag's schema)."""
        if cid in self._stores:
            return self._stores[cid]
        channel = self._index.channels[cid]
        schema = self._index.schemas.get(channel.schema_id)
        where = f"{self.path}: topic {channel.topic}"
        if channel.message_encoding != "cdr":
            raise InputError(f"{where}: message encoding {channel.message_encoding!r} is not cdr")
        shared = typestore()
        msgtype = schema.name if schema is not None else ""
        defined = _parse_schema(schema, where) if schema is not None and schema.data else {}
        if not defined:
            if msgtype not in shared.fielddefs:
                name = msgtype or "(none)"
                raise InputError(
                    f"{where}: unknown message type {name} (not in the typestore, no schema in the bag)"
                )
            store = shared
        else:
            differing = _differing_types(shared, defined, where)
            if differing:
                raise InputError(
                    f"{where}: the bag's definition of {', '.join(differing)} differs from this version's "
                    "(recorded with other message definitions)"
                )
            store = shared
            if any(name not in shared.fielddefs for name in defined):
                if self._private_store is None:
                    self._private_store = build_typestore()
                store = self._private_store
                try:
                    store.register(defined)
                except Exception as exc:  # rosbags TypesysError: clashing definitions in one bag
                    raise InputError(f"{where}: cannot register its schema ({exc})") from None
        self._stores[cid] = store
        return store


class BagReader:
    """An opened bag, its files read as one in order; iterate :meth:`messages` or
    :meth:`raw_messages` (any number of times)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        found = _locate_mcaps(self.path)
        self.files = [McapFile(f, self.path if len(found) == 1 else f) for f in found]
        self.total_bytes = sum(f.total_bytes for f in self.files)

    @property
    def mcap_paths(self) -> list[Path]:
        return [f.mcap_path for f in self.files]

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Every topic in the bag (by name) with its type and message count."""
        out: dict[str, TopicInfo] = {}
        for part in self.files:
            for name, info in part.topics.items():
                if name in out:
                    first = out[name]
                    info = TopicInfo(name, first.msgtype, first.message_count + info.message_count, first.offered_qos)
                out[name] = info
        return out

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self.files)

    @property
    def start_ns(self) -> int:
        return min((f.start_ns for f in self.files if f.message_count), default=0)

    @property
    def end_ns(self) -> int:
        return max((f.end_ns for f in self.files if f.message_count), default=0)

    @property
    def truncation(self) -> Truncation | None:
        """Set when a file is cut short or damaged: how much of it is readable."""
        return next((f.truncation for f in self.files if f.truncation is not None), None)

    def truncation_note(self) -> str:
        """One line about the truncation, empty for a complete file."""
        if self.truncation is None:
            return ""
        return self.truncation.describe(self.message_count, self.start_ns, self.end_ns)

    def require(self, expected: Mapping[str, str]) -> None:
        """Fail unless the bag has messages and every ``topic -> type`` in ``expected``
        is present with that type and at least one message."""
        if self.message_count == 0:
            note = f" ({self.truncation.reason})" if self.truncation else ""
            raise InputError(f"{self.path}: bag has no messages{note}")
        topics = self.topics
        missing = [t for t in expected if t not in topics or topics[t].message_count == 0]
        if missing:
            have = ", ".join(sorted(topics)) or "none"
            raise InputError(f"{self.path}: missing required topics {', '.join(missing)} (bag has: {have})")
        for topic, msgtype in expected.items():
            if topics[topic].msgtype != msgtype:
                raise InputError(
                    f"{self.path}: topic {topic} has type {topics[topic].msgtype}, expected {msgtype}"
                )

    def raw_messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[RawMessage]:
        """Stored messages of ``topics`` (default: all) with ``start_ns <= t < end_ns``, file by file."""
        for part, wanted in self._parts(topics):
            yield from part.raw_messages(wanted, start_ns, end_ns)

    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[tuple[str, int, Any]]:
        """``(topic, time_ns, msg)`` with ``msg`` deserialized (a rosbags dataclass), file by file."""
        for part, wanted in self._parts(topics):
            yield from part.messages(wanted, start_ns, end_ns)

    def _parts(self, topics: Collection[str] | None) -> Iterator[tuple[McapFile, list[str] | None]]:
        """Each file with the asked topics it holds (an unknown topic is an error)."""
        if topics is not None:
            unknown = sorted(set(topics) - set(self.topics))
            if unknown:
                raise InputError(f"{self.path}: no topic {', '.join(unknown)} in the bag")
        for part in self.files:
            if topics is None:
                yield part, None
                continue
            held = [t for t in topics if t in part.topics]
            if held:
                yield part, held


# ---------------------------------------------------------------------- locating
def _locate_mcaps(path: Path) -> list[Path]:
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if path.is_file() and path.name == "metadata.yaml":
        path = path.parent
    if path.is_file():
        return [path]
    meta = path / "metadata.yaml"
    if meta.is_file():
        return _mcaps_from_metadata(meta)
    found = sorted(path.glob("*.mcap"))
    if len(found) == 1:
        return found
    if not found:
        raise InputError(f"{path}: not a bag (no metadata.yaml and no .mcap file)")
    raise InputError(f"{path}: several .mcap files and no metadata.yaml; pass one file")


def _mcaps_from_metadata(meta: Path) -> list[Path]:
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        storage = str(info.get("storage_identifier", ""))
        files = [str(p) for p in info.get("relative_file_paths", [])]
        compression = str(info.get("compression_mode", "") or "")
    except (yaml.YAMLError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"{meta}: not a rosbag2 metadata file ({type(exc).__name__})") from None
    if storage != "mcap":
        raise InputError(
            f"{meta}: storage {storage!r} is not supported, only MCAP (ros2 bag convert can convert)"
        )
    if compression.lower() == "file":
        raise InputError(f"{meta}: file-compressed bags are not supported; decompress the .mcap first")
    if not files:
        raise InputError(f"{meta}: lists no storage files")
    missing = [f for f in files if not (meta.parent / f).is_file()]
    if missing:
        raise InputError(f"{meta}: lists {', '.join(missing)}, which {'is' if len(missing) == 1 else 'are'} missing")
    return [meta.parent / f for f in files]


def _check_header(f: IO[bytes], path: Path, total: int) -> int:
    """Validate magic and header record; return where the data section starts."""
    head = f.read(len(SQLITE_MAGIC))
    if not head:
        raise InputError(f"{path}: empty file, not a bag")
    if head.startswith(SQLITE_MAGIC):
        raise InputError(f"{path}: a SQLite rosbag2 file; only MCAP bags are supported")
    if not head.startswith(MAGIC):
        raise InputError(f"{path}: not an MCAP file (starts with {head[:8]!r})")
    f.seek(len(MAGIC))
    raw = f.read(_RECORD_HEAD.size)
    if len(raw) < _RECORD_HEAD.size:
        raise InputError(f"{path}: MCAP file cut before its header record ({total} bytes)")
    opcode, length = _RECORD_HEAD.unpack(raw)
    if opcode != OP_HEADER or len(MAGIC) + _RECORD_HEAD.size + length > total:
        raise InputError(f"{path}: MCAP header record missing or cut")
    f.seek(length, 1)
    return f.tell()


# ---------------------------------------------------------------------- summary
def _index_from_summary(f: IO[bytes], total: int) -> _Index | None:
    """Schemas, channels and counts from the summary section; None if there is none
    (unfinished file) or it is unusable, then the caller scans."""
    if total < len(MAGIC) * 2 + FOOTER_SIZE:
        return None
    f.seek(total - FOOTER_SIZE)
    footer = f.read(FOOTER_SIZE)
    if footer[-8:] != MAGIC or footer[0] != OP_FOOTER:
        return None
    (summary_start,) = struct.unpack_from("<Q", footer, 9)
    if not 0 < summary_start < total - FOOTER_SIZE:
        return None
    f.seek(summary_start)
    body = f.read(total - FOOTER_SIZE - summary_start)
    index = _Index()
    stats: Statistics | None = None
    try:
        for opcode, record, _end in _records_in(body):
            if opcode == OP_SCHEMA:
                schema = Schema.read(_record_body(record))
                index.schemas[schema.id] = schema
            elif opcode == OP_CHANNEL:
                channel = Channel.read(_record_body(record))
                index.channels[channel.id] = channel
            elif opcode == OP_STATISTICS:
                stats = Statistics.read(_record_body(record))
    except (McapError, struct.error, UnicodeDecodeError):
        return None
    if stats is None:
        return None
    index.counts = {cid: stats.channel_message_counts.get(cid, 0) for cid in index.channels}
    index.start_ns, index.end_ns = stats.message_start_time, stats.message_end_time
    return index


def _records_in(buf: bytes | memoryview) -> Iterator[tuple[int, memoryview, int]]:
    """``(opcode, body, end offset)`` of each complete record in ``buf``; stops at a cut one."""
    view = memoryview(buf)
    pos, size = 0, len(view)
    while pos + _RECORD_HEAD.size <= size:
        opcode, length = _RECORD_HEAD.unpack_from(view, pos)
        end = pos + _RECORD_HEAD.size + length
        if end > size:
            return
        yield opcode, view[pos + _RECORD_HEAD.size : end], end
        pos = end


# ---------------------------------------------------------------------- scanning
def _scan(
    f: IO[bytes],
    data_start: int,
    total: int,
    index: _Index,
    collect: tuple[Collection[int], int, int] | None,
) -> Iterator[tuple[int, int, bytes]]:
    """Walk the data section, filling ``index`` (schemas, channels, counts, truncation).

    With ``collect = (channel_ids, start_ns, end_ns)`` yield ``(channel_id, log_time,
    data)`` of the matching messages; with None only index.
    """
    f.seek(data_start)
    pos = data_start
    while True:
        head = f.read(_RECORD_HEAD.size)
        if len(head) < _RECORD_HEAD.size:
            reason = (
                "cut between records" if head else "file ends without the MCAP end records (not finalised)"
            )
            index.truncation = Truncation(pos, total, reason)
            return
        opcode, length = _RECORD_HEAD.unpack(head)
        if opcode in (OP_DATA_END, OP_FOOTER):
            return
        body = f.read(length) if length <= total - pos else f.read()
        cut = len(body) < length
        if opcode == OP_CHUNK:
            records, valid, damage = _chunk_records(body, cut, index, collect)
            yield from records
            if damage:
                where = pos + _RECORD_HEAD.size + valid
                index.truncation = Truncation(where, total, f"{damage} at byte {pos}")
                return
        elif cut:
            index.truncation = Truncation(pos, total, f"cut mid-record at byte {pos}")
            return
        else:
            yield from _data_record(opcode, body, index, collect)
        pos += _RECORD_HEAD.size + length


def _data_record(
    opcode: int, body: bytes | memoryview, index: _Index, collect: tuple[Collection[int], int, int] | None
) -> Iterator[tuple[int, int, bytes]]:
    if opcode == OP_SCHEMA:
        schema = Schema.read(_record_body(body))
        index.schemas[schema.id] = schema
    elif opcode == OP_CHANNEL:
        channel = Channel.read(_record_body(body))
        index.channels[channel.id] = channel
    elif opcode == OP_MESSAGE:
        cid, _seq, log_time, _pub = _MESSAGE_HEAD.unpack_from(body)
        index.counts[cid] = index.counts.get(cid, 0) + 1
        index.start_ns = min(index.start_ns, log_time)
        index.end_ns = max(index.end_ns, log_time)
        if collect is not None and cid in collect[0] and collect[1] <= log_time < collect[2]:
            yield cid, log_time, bytes(body[_MESSAGE_HEAD.size :])


def _chunk_records(
    body: bytes, cut: bool, index: _Index, collect: tuple[Collection[int], int, int] | None
) -> tuple[list[tuple[int, int, bytes]], int, str]:
    """Messages of one chunk (sorted by log time), how many bytes of the chunk record were
    usable, and what was wrong with it ('' if nothing). A cut uncompressed chunk gives up
    the complete records it holds; a cut compressed one or a corrupt one gives none."""
    head_end = _CHUNK_HEAD.size
    if len(body) < head_end + 12:
        return [], 0, "cut mid-chunk"
    start_ns, end_ns, usize, crc, clen = _CHUNK_HEAD.unpack_from(body)
    compression = body[head_end : head_end + clen].decode("utf-8", "replace")
    data_at = head_end + clen + 8
    (dlen,) = struct.unpack_from("<Q", body, head_end + clen) if len(body) >= data_at else (0,)
    data = body[data_at : data_at + dlen]
    if collect is not None and (end_ns < collect[1] or start_ns >= collect[2]) and not cut:
        # Outside the time window: count nothing, the index pass already did.
        return [], len(body), ""
    damage = ""
    if cut:
        if compression:
            return [], 0, "cut mid-chunk"
        damage = "cut mid-chunk"
    else:
        try:
            data = _decompress(data, compression, usize)
        except ValueError as exc:
            return [], 0, str(exc)
        if crc and zlib.crc32(data) != crc:
            return [], 0, "chunk checksum mismatch"
    out: list[tuple[int, int, bytes]] = []
    consumed = 0
    for opcode, record, end in _records_in(data):
        out.extend(_data_record(opcode, record, index, collect))
        consumed = end
    out.sort(key=lambda m: m[1])
    return out, (data_at + consumed if cut else len(body)), damage


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "":
        raw = data
    elif compression == "zstd":
        raw = zstd.decompress(data)
    elif compression == "lz4":
        raw = lz4_decompress(data)
    else:
        raise InputError(f"unsupported chunk compression {compression!r}")
    if len(raw) != size:
        raise InputError(f"chunk decompressed to {len(raw)} bytes, header says {size}")
    return bytes(raw)


# ---------------------------------------------------------------------- schemas
def _parse_schema(schema: Schema, where: str) -> dict[str, Any]:
    """Type definitions in an embedded schema (``ros2msg`` or ``ros2idl``)."""
    text = schema.data.decode("utf-8", "replace")
    try:
        if schema.encoding == "ros2msg":
            return dict(get_types_from_msg(text, schema.name))
        if schema.encoding == "ros2idl":
            sep = "=" * 80 + "\n"
            types: dict[str, Any] = {}
            parts = text.split(sep)[1:] if text.startswith(sep + "IDL: ") else [text]
            for part in parts:
                types.update(get_types_from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
            return types
    except Exception as exc:  # rosbags parse errors
        raise InputError(
            f"{where}: cannot parse its {schema.encoding} schema of {schema.name} ({exc})"
        ) from None
    raise InputError(f"{where}: schema encoding {schema.encoding!r} of {schema.name} is not ros2msg/ros2idl")


def _differing_types(shared: Typestore, defined: Mapping[str, Any], where: str) -> list[str]:
    """Names whose definition in the bag differs from the shared store's."""
    known = [name for name in defined if name in shared.fielddefs]
    if not known:
        return []
    probe = get_typestore(Stores.EMPTY)
    try:
        probe.register(dict(defined))
    except Exception as exc:  # rosbags TypesysError / codegen errors on an incomplete schema
        raise InputError(f"{where}: its schema does not define a complete type ({exc})") from None

    def fields(store: Typestore, name: str) -> list[tuple[str, Any]]:
        return [(n.lower(), t) for n, t in store.fielddefs[name][1]]

    return [name for name in known if fields(shared, name) != fields(probe, name)]


def _offered_qos(channel: Channel) -> tuple[Qos, ...]:
    text = channel.metadata.get("offered_qos_profiles", "")
    try:
        return tuple(parse_qos(text)) if text else ()
    except Exception:  # rosbags ReaderError on malformed YAML: QoS is advisory
        return ()


def read_messages(
    path: str | Path,
    topics: Collection[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> Iterator[tuple[str, int, Any]]:
    """``(topic, time_ns, msg)`` of a bag; see :class:`BagReader` for the guarantees."""
    yield from BagReader(path).messages(topics, start_ns, end_ns)
