"""tracked_ems.bags.typestore: our types in rosbags agree byte for byte with the live
(rclpy) typesupport built from the same .msg files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from msg_samples import (
    MSG_NAMES,
    from_rclpy,
    from_rosbags,
    rclpy_class,
    sample_fields,
    to_rclpy,
    to_rosbags,
    typename,
)

from tracked_ems.bags import typestore as ts_mod
from tracked_ems.ems.strategy import Mode

pytestmark = pytest.mark.replay

REPO = Path(__file__).resolve().parents[2]
SOURCE_MSG_DIR = REPO / "msg_defs" / "msg"

rclpy_serialization = pytest.importorskip("rclpy.serialization")
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")


def installed_msg_dir() -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("tracked_ems_msgs")) / "msg"


def test_registers_exactly_the_source_msg_files() -> None:
    stems = sorted(p.stem for p in SOURCE_MSG_DIR.glob("*.msg"))
    assert sorted(MSG_NAMES) == stems
    assert ts_mod.our_typenames() == tuple(sorted(typename(n) for n in stems))
    assert ts_mod.find_msg_dir() == SOURCE_MSG_DIR


def test_installed_msg_files_match_source() -> None:
    """The built package is not stale: its installed .msg files equal the sources."""
    installed = installed_msg_dir()
    for name in MSG_NAMES:
        assert (installed / f"{name}.msg").read_text() == (SOURCE_MSG_DIR / f"{name}.msg").read_text(), (
            f"{name}.msg changed since the last build: run scripts/setup.sh"
        )


@pytest.mark.parametrize("name", MSG_NAMES)
def test_rosbags_round_trip(name: str) -> None:
    store = ts_mod.typestore()
    fields = sample_fields(rclpy_class(typename(name)), seed=3)
    raw = store.serialize_cdr(to_rosbags(store, typename(name), fields), typename(name))
    back = store.deserialize_cdr(raw, typename(name))
    assert from_rosbags(back) == fields


def assert_same_cdr(live: bytes, offline: bytes) -> None:
    """Equal CDR apart from what Fast CDR leaves undefined: the content of alignment
    padding (rosbags writes zeros, Fast CDR leaves whatever was in its buffer) and up to
    8 trailing padding bytes after the last field."""
    assert live[:4] == offline[:4] == b"\x00\x01\x00\x00", "CDR little-endian encapsulation header"
    assert len(offline) <= len(live) <= len(offline) + 8
    differing = [i for i in range(len(offline)) if live[i] != offline[i]]
    assert all(offline[i] == 0 for i in differing), f"data bytes differ at {differing}"
    # padding runs are shorter than the 8-byte alignment
    run = 0
    for i in range(len(offline)):
        run = run + 1 if i in differing else 0
        assert run < 8, f"more than 7 consecutive differing bytes ending at {i}"


@pytest.mark.parametrize("name", MSG_NAMES)
def test_cdr_bytes_equal_rclpy(name: str) -> None:
    store = ts_mod.typestore()
    cls = rclpy_class(typename(name))
    fields = sample_fields(cls, seed=5)
    live = rclpy_serialization.serialize_message(to_rclpy(cls, fields))
    offline = bytes(store.serialize_cdr(to_rosbags(store, typename(name), fields), typename(name)))
    assert_same_cdr(live, offline)
    # Each side reads the other's bytes. rmw_serialize sizes its buffer by an estimate, so
    # serialize_message may leave up to 8 bytes after the data, and rosbags rejects more
    # than 3: cut them. Bytes received from the wire are exact (test/integration/test_msgs).
    assert from_rosbags(store.deserialize_cdr(live[: len(offline)], typename(name))) == fields
    assert from_rclpy(rclpy_serialization.deserialize_message(offline, cls)) == fields


@pytest.mark.parametrize("name", MSG_NAMES)
def test_type_hash_equals_rosidl_generated(name: str) -> None:
    """rosbag2 metadata records RIHS01 hashes; ours must equal what rosidl computed."""
    generated = json.loads((installed_msg_dir() / f"{name}.json").read_text())
    expected = {h["type_name"]: h["hash_string"] for h in generated["type_hashes"]}
    assert ts_mod.type_hash(typename(name)) == expected[typename(name)]


@pytest.mark.parametrize("name", MSG_NAMES)
def test_msgdef_decodable_by_foreign_reader(name: str) -> None:
    """mcap_ros2 (no tracked_ems_msgs needed) decodes our CDR from the msgdef text alone."""
    dynamic = pytest.importorskip("mcap_ros2._dynamic")
    store = ts_mod.typestore()
    text = ts_mod.msgdef(typename(name))
    assert "MSG: std_msgs/Header" in text
    fields = sample_fields(rclpy_class(typename(name)), seed=7)
    raw = bytes(store.serialize_cdr(to_rosbags(store, typename(name), fields), typename(name)))
    decoded = dynamic.generate_dynamic(typename(name), text)[typename(name)](raw)
    for field, value in fields.items():
        got = getattr(decoded, field)
        if field == "header":
            assert (got.frame_id, got.stamp.sec, got.stamp.nanosec) == (
                value["frame_id"],
                value["stamp"]["sec"],
                value["stamp"]["nanosec"],
            )
        elif isinstance(value, list):
            assert list(got) == value, field
        elif isinstance(value, dict):  # a nested message of plain fields (ChargePlan.valid_until)
            assert {key: getattr(got, key) for key in value} == value, field
        else:
            assert got == value, field


def test_msgdefs_cover_our_types_and_std_types() -> None:
    defs = ts_mod.msgdefs()
    assert set(defs) == {typename(n) for n in MSG_NAMES}
    assert "uint8 MODE_SAFE_IDLE=4" in defs[typename("GensetSetpoint")]
    assert "float64[] v_mps" in ts_mod.msgdef("tracked_ems_msgs/msg/VelocityForecast")
    assert ts_mod.msgdef("nav_msgs/msg/Odometry").startswith("std_msgs/Header header")
    with pytest.raises(ValueError, match="unknown message type 'nope/msg/Nope'"):
        ts_mod.msgdef("nope/msg/Nope")


def test_mode_constants_agree_between_setpoint_and_decision() -> None:
    store = ts_mod.typestore()
    setpoint = store.types[typename("GensetSetpoint")]
    decision = store.types[typename("EmsDecision")]
    names = [n for n in dir(setpoint) if n.startswith("MODE_")]
    assert sorted(names) == sorted(f"MODE_{m.name}" for m in Mode)
    live = rclpy_class(typename("GensetSetpoint"))
    for n in names:
        assert getattr(setpoint, n) == getattr(decision, n) == getattr(live, n) == Mode[n.removeprefix("MODE_")]


def test_msg_dir_override_and_missing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "Probe.msg").write_text("# a probe\nfloat64 x_m\nuint8 K=3\n")
    monkeypatch.setenv(ts_mod.MSG_DIR_ENV, str(tmp_path))
    assert ts_mod.find_msg_dir() == tmp_path
    store = ts_mod.build_typestore()
    probe = "tracked_ems_msgs/msg/Probe"
    assert store.deserialize_cdr(store.serialize_cdr(store.types[probe](x_m=1.5), probe), probe).x_m == 1.5
    with pytest.raises(FileNotFoundError, match="no .msg files in"):
        ts_mod.msg_files(tmp_path / "empty")
    (tmp_path / "Bad.msg").write_text("float64 = oops\n")
    with pytest.raises(ValueError, match="Bad.msg: cannot parse"):
        ts_mod.build_typestore(tmp_path)
