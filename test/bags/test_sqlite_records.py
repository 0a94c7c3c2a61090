"""tracked_ems.bags.sqlite_records behind BagReader: rosbag2 sqlite3 bags written by rosbags'
Writer (never by our recorder) read like MCAP ones, in a folder, alone, or split; remapped
names; a cut or foreign sqlite3 file is one line."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import pytest
from bag_samples import FOREIGN_NAMES, NS, Stored, foreign_field_messages, write_foreign_bag
from rosbags.rosbag2 import Reader

from tracked_ems.bags.reader import BagReader, Db3File
from tracked_ems.ros.topics import GRAPH_TOPICS, REQUIRED_INPUT_TOPICS

pytestmark = pytest.mark.replay

OURS = {theirs: ours for ours, theirs in FOREIGN_NAMES.items()}
INPUTS = {t: GRAPH_TOPICS[t] for t in REQUIRED_INPUT_TOPICS}


@pytest.fixture(scope="module")
def messages() -> list[Stored]:
    return foreign_field_messages(10.0)


@pytest.fixture(scope="module")
def db3_bag(tmp_path_factory: pytest.TempPathFactory, messages: list[Stored]) -> Path:
    return write_foreign_bag(tmp_path_factory.mktemp("db3") / "field", messages)


def test_a_db3_bag_reads_its_messages_in_time_order(db3_bag: Path, messages: list[Stored]) -> None:
    reader = BagReader(db3_bag)
    assert all(isinstance(f, Db3File) for f in reader.files) and reader.storage_paths[0].suffix == ".db3"
    got = list(reader.raw_messages())
    assert [(r.topic, r.time_ns, r.data, r.msgtype) for r in got] == messages
    assert reader.topics["/odom"].message_count == 500 and reader.topics["/bms/battery_state"].message_count == 10
    assert (reader.start_ns, reader.end_ns) == (messages[0][1], messages[-1][1])
    speeds = [m.twist.twist.linear.x for _, _, m in reader.messages(["/odom"])]
    assert speeds == pytest.approx([0.2 * k / 50.0 for k in range(500)])
    window = list(reader.raw_messages(["/bms/battery_state"], start_ns=7 * NS, end_ns=9 * NS))
    assert [r.time_ns for r in window] == [7 * NS, 8 * NS]
    assert reader.truncation is None


def test_a_lone_db3_without_metadata_reads_the_same(db3_bag: Path, tmp_path: Path) -> None:
    lone = tmp_path / "copied_off_the_vehicle.db3"
    shutil.copy(next(db3_bag.glob("*.db3")), lone)
    folder = tmp_path / "no_metadata"
    folder.mkdir()
    shutil.copy(lone, folder / "x.db3")
    whole = [tuple(r) for r in BagReader(db3_bag).raw_messages()]
    for path in (lone, folder):
        assert [tuple(r) for r in BagReader(path).raw_messages()] == whole


def test_a_split_db3_bag_reads_as_one(tmp_path: Path, messages: list[Stored]) -> None:
    bag = write_foreign_bag(tmp_path / "split", messages, split_at_ns=9 * NS + NS // 2)
    reader = BagReader(bag)
    assert [p.name for p in reader.storage_paths] == ["split_0.db3", "split_1.db3"]
    assert [(r.topic, r.time_ns, r.data, r.msgtype) for r in reader.raw_messages()] == messages
    with Reader(bag) as theirs:  # the merged metadata is a valid rosbag2 split bag for rosbags too
        assert theirs.message_count == len(messages) == reader.message_count


def test_remap_renames_topics_and_messages(db3_bag: Path) -> None:
    reader = BagReader(db3_bag, remap=OURS)
    assert set(reader.topics) == {"/vehicle/odom", "/vehicle/battery", "/vehicle/genset_state", "/planning/local_path"}
    reader.require(INPUTS)
    odom = list(reader.raw_messages(["/vehicle/odom"]))
    assert len(odom) == 500 and {r.topic for r in odom} == {"/vehicle/odom"}
    assert {t for t, _, _ in reader.messages(["/vehicle/battery"])} == {"/vehicle/battery"}


def test_a_missing_topic_names_the_remap_that_fixes_it(db3_bag: Path) -> None:
    reader = BagReader(db3_bag, remap={k: v for k, v in OURS.items() if v != "/vehicle/odom"})
    with pytest.raises(ValueError) as exc:
        reader.require(INPUTS)
    assert str(exc.value) == (f"{db3_bag}: bag has no /vehicle/odom (nav_msgs/msg/Odometry); "
                              "it has /odom of that type: --remap /odom:=/vehicle/odom")  # fmt: skip


def test_a_mistyped_topic_names_the_remap_and_moves_it_aside(tmp_path: Path, messages: list[Stored]) -> None:
    battery_as_odom = [("/vehicle/odom", t, data, msgtype) for topic, t, data, msgtype in messages
                       if topic == "/bms/battery_state"]  # fmt: skip
    bag = write_foreign_bag(tmp_path / "clash", sorted(messages + battery_as_odom, key=lambda m: m[1]))
    others = {k: v for k, v in OURS.items() if v != "/vehicle/odom"}
    with pytest.raises(ValueError) as exc:
        BagReader(bag, remap=others).require(INPUTS)
    hint = "--remap /odom:=/vehicle/odom --remap /vehicle/odom:=/bag/vehicle/odom"
    assert str(exc.value) == (f"{bag}: topic /vehicle/odom has type sensor_msgs/msg/BatteryState, expected "
                              f"nav_msgs/msg/Odometry; it has /odom of that type: {hint}")  # fmt: skip
    fixed = BagReader(bag, remap={**others, "/odom": "/vehicle/odom", "/vehicle/odom": "/bag/vehicle/odom"})
    fixed.require(INPUTS)  # the hint, applied, works


def test_remaps_of_absent_topics_are_set_aside_and_clashes_refused(db3_bag: Path) -> None:
    reader = BagReader(db3_bag, remap={"/nope": "/vehicle/odom", "/odom": "/vehicle/odom"})
    assert reader.remap == {"/odom": "/vehicle/odom"} and reader.unused_remap == {"/nope": "/vehicle/odom"}
    with pytest.raises(ValueError, match="--remap: /odom and /powertrain/genset would both be /powertrain/genset"):
        BagReader(db3_bag, remap={"/odom": "/powertrain/genset"})


def test_damaged_and_foreign_sqlite_files(db3_bag: Path, tmp_path: Path) -> None:
    other = tmp_path / "app.db3"
    sqlite3.connect(other).execute("create table t (x)").connection.close()
    data = next(db3_bag.glob("*.db3")).read_bytes()
    cut = tmp_path / "cut.db3"
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(ValueError, match="a sqlite3 file, but not a rosbag2 bag"):
        BagReader(other)
    with pytest.raises(ValueError) as exc:  # its schema points past the cut: SQLite refuses it whole
        BagReader(cut)
    assert str(exc.value) == (f"{cut}: not a readable sqlite3 database, cut short or damaged "
                              "(database disk image is malformed)")  # fmt: skip
