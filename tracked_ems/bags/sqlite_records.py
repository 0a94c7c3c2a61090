"""Records of one rosbag2 sqlite3 storage file (``.db3``), read with the standard library's
``sqlite3`` rather than ``rosbags.rosbag2.Reader``.

Why not rosbags: its reader opens a rosbag2 *folder* and needs its ``metadata.yaml``, but
field bags come as a lone ``.db3`` just as often (copied off the vehicle without it, or a
recording killed before rosbag2 wrote it); and the MCAP side reads file by file
(:mod:`tracked_ems.bags.mcap_records`), so a split bag of either storage is read the same
way. The rosbag2 sqlite3 schema is small and stable: ``topics(id, name, type,
serialization_format, offered_qos_profiles[, type_description_hash])``, ``messages(id,
topic_id, timestamp, data)`` and, since Iron, ``message_definitions(topic_type, encoding,
encoded_message_definition, ...)``, the schemas the MCAP side finds embedded.

The file is opened read-only. A file that is no rosbag2 database is one ``InputError``
line, and so is a copy cut short: unlike MCAP, whose records follow one another, SQLite's
schema and indexes point to pages past the cut, and SQLite refuses the file at once
("database disk image is malformed"). Damage SQLite only finds while reading the messages
ends the readable part there (a :class:`~tracked_ems.bags.mcap_records.Truncation`).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

from tracked_ems.bags.mcap_records import SQLITE_MAGIC, Truncation
from tracked_ems.errors import InputError


@dataclass(frozen=True)
class Db3Topic:
    """One row of the ``topics`` table, with its definition from ``message_definitions``."""

    id: int
    name: str
    msgtype: str
    serialization_format: str
    offered_qos_profiles: str
    definition_encoding: str = ""  # "ros2msg" / "ros2idl"; "" when the bag holds none
    definition: str = ""


@dataclass
class Db3Index:
    """What a file holds: topics by id, message counts per topic id, time range."""

    topics: dict[int, Db3Topic] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    truncation: Truncation | None = None


def is_sqlite(path: Path) -> bool:
    with path.open("rb") as f:
        return f.read(len(SQLITE_MAGIC)) == SQLITE_MAGIC


def connect(path: Path) -> sqlite3.Connection:
    """``path`` opened read-only (never creates or changes a file)."""
    try:
        return sqlite3.connect(f"file:{quote(str(path.resolve()))}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise InputError(f"{path}: cannot open as sqlite3 ({exc})") from None


def read_index(path: Path) -> Db3Index:
    """Topics, counts and time range of the rosbag2 sqlite3 file at ``path``."""
    index = Db3Index()
    con = connect(path)
    try:
        try:
            tables = {row[0] for row in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        except sqlite3.DatabaseError as exc:
            raise InputError(f"{path}: not a readable sqlite3 database, cut short or damaged ({exc})") from None
        if not {"topics", "messages"} <= tables:
            raise InputError(f"{path}: a sqlite3 file, but not a rosbag2 bag (no topics and messages tables)")
        try:
            definitions = _definitions(con) if "message_definitions" in tables else {}
            for tid, name, msgtype, fmt, qos in con.execute(
                "SELECT id, name, type, serialization_format, offered_qos_profiles FROM topics ORDER BY id"
            ):
                encoding, text = definitions.get(msgtype, ("", ""))
                index.topics[tid] = Db3Topic(tid, name, msgtype, fmt, qos or "", encoding, text)
        except sqlite3.DatabaseError as exc:
            raise InputError(f"{path}: its topics table is unreadable ({exc})") from None
        try:
            rows = con.execute(
                "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id"
            ).fetchall()
        except sqlite3.DatabaseError as exc:  # damaged pages: count what a scan can read
            return _index_by_scan(con, path, index, exc)
    finally:
        con.close()
    _set_counts(index, rows)
    return index


def _definitions(con: sqlite3.Connection) -> dict[str, tuple[str, str]]:
    rows = con.execute("SELECT topic_type, encoding, encoded_message_definition FROM message_definitions")
    return {msgtype: (encoding, text) for msgtype, encoding, text in rows}


def _set_counts(index: Db3Index, rows: list[tuple[int, int, int, int]]) -> None:
    """Counts per topic id, messages of topic ids the topics table lacks left out (unreadable)."""
    rows = [row for row in rows if row[0] in index.topics]
    index.counts = {tid: n for tid, n, _lo, _hi in rows}
    if rows:
        index.start_ns = min(lo for _tid, _n, lo, _hi in rows)
        index.end_ns = max(hi for _tid, _n, _lo, hi in rows)


def _index_by_scan(con: sqlite3.Connection, path: Path, index: Db3Index, exc: sqlite3.Error) -> Db3Index:
    """Counts from a row-by-row read that stops at the first unreadable page."""
    seen: dict[int, list[int]] = {}
    try:
        for tid, ts in con.execute("SELECT topic_id, timestamp FROM messages"):
            entry = seen.setdefault(tid, [0, ts, ts])
            entry[0] += 1
            entry[1], entry[2] = min(entry[1], ts), max(entry[2], ts)
    except sqlite3.DatabaseError:
        pass
    _set_counts(index, [(tid, n, lo, hi) for tid, (n, lo, hi) in seen.items()])
    size = path.stat().st_size
    index.truncation = Truncation(size, size, f"sqlite3: {exc}", kind="damaged")
    return index


def scan(path: Path, topic_ids: Collection[int], start_ns: int, end_ns: int,
         index: Db3Index) -> Iterator[tuple[int, int, bytes]]:  # fmt: skip
    """``(topic id, timestamp, data)`` of the selected messages in time order (ties in
    insertion order); an unreadable page ends the iteration and sets ``index.truncation``."""
    if not topic_ids:
        return
    marks = ",".join("?" * len(topic_ids))
    query = (f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks}) "
             "AND timestamp >= ? AND timestamp < ? ORDER BY timestamp, id")  # fmt: skip
    con = connect(path)
    try:
        for tid, ts, data in con.execute(query, (*topic_ids, start_ns, end_ns)):
            yield tid, ts, bytes(data)
    except sqlite3.DatabaseError as exc:
        size = path.stat().st_size
        index.truncation = Truncation(size, size, f"sqlite3: {exc}", kind="damaged")
    finally:
        con.close()
