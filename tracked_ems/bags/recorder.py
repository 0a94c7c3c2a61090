"""Write rosbag2 bags with MCAP storage: a folder holding ``metadata.yaml`` and one
``.mcap`` file, readable by ``ros2 bag``, Foxglove, rosbags and the ``mcap`` tools.

Messages arrive already serialized (CDR bytes from a raw subscription); nothing is
deserialized here. Each topic's message definition comes from
:func:`tracked_ems.bags.typestore.typestore` (our ``tracked_ems_msgs`` parsed from the
same ``.msg`` files as the live typesupport), so the MCAP embeds every schema in the
ROS 2 msgdef form and readers without our package decode the bag.

Chunks are written uncompressed: the ``mcap`` Python reader needs no extra codec, and a
file cut short loses at most the chunk being written (see :meth:`BagWriter.flush`).
Every chunk carries the CRC32 of its records and the footer the CRC32 of the summary
(rosbags writes 0, "not computed", in both), so a reader can tell damage from data.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Final, Literal

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from tracked_ems.bags.mcap_records import CHUNK_CRC_OFFSET, FOOTER_SIZE, MAGIC
from tracked_ems.bags.typestore import msgdef, type_hash
from tracked_ems.errors import InputError

BAG_VERSION: Final[Literal[9]] = 9  # rosbag2 metadata version of Jazzy


@dataclass(frozen=True)
class WrittenBag:
    """What a closed bag holds."""

    path: Path
    mcap_path: Path
    message_counts: dict[str, int]
    start_ns: int
    end_ns: int

    @property
    def message_count(self) -> int:
        return sum(self.message_counts.values())


class BagWriter:
    """A bag being written; ``close()`` (or leaving the ``with`` block) finalises it.

    Until then the MCAP has no summary and ``metadata.yaml`` is missing; the reader
    (:mod:`tracked_ems.bags.reader`) still recovers every flushed chunk of such a file.
    """

    def __init__(self, path: str | Path, *, custom_data: Mapping[str, str] | None = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise InputError(f"{self.path}: bag output folder exists already; choose a new one")
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        try:
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise InputError(f"{self.path}: cannot create bag: {exc}") from exc
        _checksum_chunks(self._writer.storage)
        self._connections: dict[str, Connection] = {}
        self._counts: dict[str, int] = {}
        self._start_ns = 2**63 - 1
        self._end_ns = 0
        self._closed: WrittenBag | None = None

    @property
    def mcap_path(self) -> Path:
        return self.path / f"{self.path.name}.mcap"

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of every topic added so far."""
        return {topic: conn.msgtype for topic, conn in self._connections.items()}

    @property
    def message_counts(self) -> dict[str, int]:
        return dict(self._counts)

    def add_topic(self, topic: str, msgtype: str, *, offered_qos: Sequence[Qos] = ()) -> None:
        """Register ``topic`` with its type (``pkg/msg/Name``) and the publishers' QoS."""
        if self._closed is not None:
            raise InputError(f"{self.path}: bag is closed; cannot add {topic}")
        if topic in self._connections:
            have = self._connections[topic].msgtype
            if have != msgtype:
                raise InputError(f"topic {topic}: already recorded as {have}, cannot add it as {msgtype}")
            return
        self._connections[topic] = self._writer.add_connection(
            topic,
            msgtype,
            msgdef=msgdef(msgtype),
            rihs01=type_hash(msgtype),
            offered_qos_profiles=list(offered_qos),
        )
        self._counts[topic] = 0

    def write(self, topic: str, time_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message of ``topic`` stamped ``time_ns``."""
        connection = self._connections.get(topic)
        if connection is None:
            raise InputError(f"topic {topic}: not added to the bag (call add_topic first)")
        if time_ns < 0:
            raise InputError(f"topic {topic}: negative timestamp {time_ns} ns")
        self._writer.write(connection, time_ns, data)
        self._counts[topic] += 1
        self._start_ns = min(self._start_ns, time_ns)
        self._end_ns = max(self._end_ns, time_ns)

    def flush(self) -> None:
        """Write the pending chunk to disk now, so a crash (SIGKILL, power loss) loses at
        most what arrived since the last flush. rosbags otherwise holds up to 1 MiB."""
        storage = self._writer.storage
        chunk = getattr(storage, "chunk", None)
        if chunk is None or not chunk.msgs:
            return
        storage.close_chunk()  # type: ignore[union-attr]  # rosbags 0.11 McapWriter
        storage.bio.flush()  # type: ignore[union-attr]

    def close(self) -> WrittenBag:
        """Write the MCAP summary and ``metadata.yaml``; safe to call twice."""
        if self._closed is None:
            self._writer.close()
            _checksum_summary(self.mcap_path)
            start = self._start_ns if any(self._counts.values()) else 0
            self._closed = WrittenBag(self.path, self.mcap_path, dict(self._counts), start, self._end_ns)
        return self._closed

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _checksum_chunks(storage: object) -> None:
    """Make rosbags' MCAP writer (0.11) fill in each chunk's CRC: wrap its ``close_chunk``
    (called for a full chunk, by :meth:`BagWriter.flush` and at close) to patch the field."""
    close_chunk = storage.close_chunk  # type: ignore[attr-defined]

    def close_chunk_with_crc() -> None:
        crc = zlib.crc32(storage.chunk.bio.getbuffer())  # type: ignore[attr-defined]
        out = storage.bio  # type: ignore[attr-defined]
        start = out.tell()
        close_chunk()
        end = out.tell()
        out.seek(start + CHUNK_CRC_OFFSET)
        out.write(struct.pack("<I", crc))
        out.seek(end)

    storage.close_chunk = close_chunk_with_crc  # type: ignore[attr-defined]


def _checksum_summary(mcap_path: Path) -> None:
    """Set the footer's summary CRC (rosbags writes 0): the summary section and the footer
    up to the CRC field, as the MCAP spec defines it."""
    with mcap_path.open("r+b") as f:
        total = f.seek(0, 2)
        f.seek(total - FOOTER_SIZE)
        footer = f.read(FOOTER_SIZE)
        (summary_start,) = struct.unpack_from("<Q", footer, 9)
        if footer[-len(MAGIC):] != MAGIC or not 0 < summary_start < total - FOOTER_SIZE:
            return
        f.seek(summary_start)
        crc = zlib.crc32(footer[:-12], zlib.crc32(f.read(total - FOOTER_SIZE - summary_start)))
        f.seek(total - 12)
        f.write(struct.pack("<I", crc))
