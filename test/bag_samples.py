"""Synthetic bags for the bag tests: the graph's input topics (and the recorded setpoints)
with simple, known values, written with tracked_ems.bags.recorder; and field bags as other
writers leave them (:func:`write_foreign_bag`: rosbags' Writer, sqlite3 or MCAP, zstd, split;
the ``mcap`` library's writer for lz4), under foreign topic names (``FOREIGN_NAMES``)."""

from __future__ import annotations

import math
import shutil
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from tracked_ems.bags.messages import new_message, serialize
from tracked_ems.bags.recorder import BagWriter, WrittenBag
from tracked_ems.bags.typestore import msgdef, typestore
from tracked_ems.ros.topics import GRAPH_TOPICS

NS = 1_000_000_000


def header(time_ns: int, frame_id: str = "map") -> Any:
    sec, nsec = divmod(time_ns, NS)
    return new_message(
        "std_msgs/msg/Header",
        stamp=new_message("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec),
        frame_id=frame_id,
    )


def odom(time_ns: int, speed_mps: float, x_m: float) -> Any:
    msg = new_message("nav_msgs/msg/Odometry", header=header(time_ns), child_frame_id="base_link")
    msg.pose.pose.position.x = x_m
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = speed_mps
    return msg


def battery(time_ns: int, soc: float) -> Any:
    return new_message(
        "sensor_msgs/msg/BatteryState", header=header(time_ns), voltage=600.0, percentage=soc, present=True
    )


def genset_state(time_ns: int, speed_rpm: float) -> Any:
    return new_message("tracked_ems_msgs/msg/GensetState", header=header(time_ns), engine_speed_rpm=speed_rpm)


def setpoint(time_ns: int, speed_rpm: float, torque_nm: float) -> Any:
    return new_message(
        "tracked_ems_msgs/msg/GensetSetpoint",
        header=header(time_ns),
        engine_speed_rpm=speed_rpm,
        generator_torque_nm=torque_nm,
        genset_power_w=speed_rpm * torque_nm * math.pi / 30.0,
    )


def path_msg(time_ns: int, n_points: int = 50, spacing_m: float = 5.0) -> Any:
    poses = []
    for i in range(n_points):
        pose = new_message("geometry_msgs/msg/PoseStamped", header=header(time_ns))
        pose.pose.position.x = i * spacing_m
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    return new_message("nav_msgs/msg/Path", header=header(time_ns), poses=poses)


def input_messages(
    duration_s: float = 10.0, odom_hz: float = 20.0, t0_ns: int = 5 * NS
) -> list[tuple[str, int, Any]]:
    """(topic, time_ns, msg): path at 1 Hz, odometry at ``odom_hz``, battery and genset
    state at 10 Hz, setpoints at 1 Hz; speeds and SOC vary so values are checkable."""
    out: list[tuple[str, int, Any]] = []
    n_odom = int(duration_s * odom_hz)
    for k in range(n_odom):
        t = t0_ns + round(k * NS / odom_hz)
        out.append(("/vehicle/odom", t, odom(t, speed_mps=0.01 * k, x_m=0.001 * k * k)))
    for k in range(int(duration_s * 10)):
        t = t0_ns + k * NS // 10
        out.append(("/vehicle/battery", t, battery(t, soc=0.6 - 1e-4 * k)))
        out.append(("/vehicle/genset_state", t, genset_state(t, speed_rpm=1500.0 + k)))
    for k in range(int(duration_s)):
        t = t0_ns + k * NS
        out.append(("/planning/local_path", t, path_msg(t)))
        out.append(("/ems/genset_setpoint", t + NS // 100, setpoint(t + NS // 100, 1800.0 + k, 200.0 + k)))
    out.sort(key=lambda m: m[1])
    return out


def write_bag(
    path: Path, messages: Iterable[tuple[str, int, Any]], types: dict[str, str] | None = None
) -> WrittenBag:
    """Write ``messages`` (topic, time_ns, rosbags msg) in the given order."""
    types = types or {}
    with BagWriter(path) as bag:
        for topic, time_ns, msg in messages:
            if topic not in bag.topics:
                bag.add_topic(topic, types.get(topic, GRAPH_TOPICS.get(topic, msg.__msgtype__)))
            bag.write(topic, time_ns, serialize(msg))
    return bag.close()


def write_input_bag(path: Path, duration_s: float = 10.0, odom_hz: float = 20.0) -> WrittenBag:
    return write_bag(path, input_messages(duration_s, odom_hz))


# ---------------------------------------------------------------------- foreign bags
# our topic -> a vehicle stack's name for it
FOREIGN_NAMES = {
    "/vehicle/odom": "/odom",
    "/vehicle/battery": "/bms/battery_state",
    "/vehicle/genset_state": "/powertrain/genset",
    "/planning/local_path": "/nav/local_plan",
    "/planning/local_path_speed_limits": "/nav/local_plan_limits",
    "/ems/genset_setpoint": "/powertrain/genset_cmd",
}
REMAP_ARGS: tuple[str, ...] = tuple(
    arg for ours, theirs in FOREIGN_NAMES.items() for arg in ("--remap", f"{theirs}:={ours}")
)

# (topic, time_ns, CDR bytes, msgtype)
Stored = tuple[str, int, bytes, str]


def foreign_field_messages(duration_s: float, odom_hz: float = 50.0, battery_hz: float = 1.0,
                           genset_hz: float = 10.0, t0_ns: int = 5 * NS) -> list[Stored]:  # fmt: skip
    """A vehicle's inputs only (no setpoints), at its own rates and under its own names."""
    out: list[Stored] = []

    def add(topic: str, hz: float, make: Any) -> None:
        for k in range(int(duration_s * hz)):
            t = t0_ns + round(k * NS / hz)
            msg = make(t, k)
            out.append((FOREIGN_NAMES[topic], t, serialize(msg), GRAPH_TOPICS[topic]))

    add("/vehicle/odom", odom_hz, lambda t, k: odom(t, speed_mps=0.2 * k / odom_hz, x_m=0.1 * (k / odom_hz) ** 2))
    add("/vehicle/battery", battery_hz, lambda t, k: battery(t, soc=0.6 - 1e-3 * k / battery_hz))
    add("/vehicle/genset_state", genset_hz, lambda t, k: genset_state(t, speed_rpm=1500.0 + k))
    add("/planning/local_path", 1.0, lambda t, k: path_msg(t))
    out.sort(key=lambda m: m[1])
    return out


def write_foreign_bag(
    path: Path,
    messages: Sequence[Stored],
    *,
    storage: str = "sqlite3",
    compression: str = "",
    split_at_ns: int | None = None,
    qos: Mapping[str, Sequence[Any]] | None = None,
) -> Path:
    """``messages`` as a rosbag2 bag written by rosbags' Writer (``storage`` sqlite3 or mcap,
    ``compression`` "" or zstd chunks), in two files split at ``split_at_ns``; lz4 by the
    ``mcap`` library's writer (rosbags writes zstd only): a folder with one .mcap, no metadata."""
    if compression == "lz4":
        return _mcap_lz4_bag(path, messages)
    if split_at_ns is None:
        _rosbags_bag(path, messages, storage, compression, qos or {})
        return path
    parts = [path.parent / f"{path.name}.part{k}" for k in range(2)]
    for k, part in enumerate(parts):
        _rosbags_bag(part, [m for m in messages if (m[1] >= split_at_ns) == bool(k)], storage, compression, qos or {})
    _merge_split(path, parts)
    return path


def _rosbags_bag(path: Path, messages: Sequence[Stored], storage: str, compression: str,
                 qos: Mapping[str, Sequence[Any]]) -> None:  # fmt: skip
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    writer = Writer(path, version=9, storage_plugin=StoragePlugin[storage.upper()])
    if compression:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat[compression.upper()])
    with writer:
        connections: dict[str, Any] = {}
        for topic, time_ns, data, msgtype in messages:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msgtype, typestore=typestore(),
                                                           offered_qos_profiles=qos.get(topic, ()))  # fmt: skip
            writer.write(connections[topic], time_ns, data)


def _merge_split(dst: Path, parts: Sequence[Path]) -> None:
    """rosbags bags ``parts`` as one split rosbag2 bag (``<dst>_0``, ``<dst>_1``; one metadata.yaml)."""
    dst.mkdir()
    infos, names = [], []
    for k, part in enumerate(parts):
        (storage_file,) = [f for f in part.iterdir() if f.suffix in (".db3", ".mcap")]
        names.append(f"{dst.name}_{k}{storage_file.suffix}")
        storage_file.rename(dst / names[-1])
        infos.append(yaml.safe_load((part / "metadata.yaml").read_text())["rosbag2_bagfile_information"])
        shutil.rmtree(part)
    merged = dict(infos[0])
    merged["relative_file_paths"] = names
    merged["files"] = [dict(info["files"][0], path=name) for info, name in zip(infos, names)]
    merged["message_count"] = sum(info["message_count"] for info in infos)
    start = min(info["starting_time"]["nanoseconds_since_epoch"] for info in infos)
    end = max(info["starting_time"]["nanoseconds_since_epoch"] + info["duration"]["nanoseconds"] for info in infos)
    merged["starting_time"] = {"nanoseconds_since_epoch": start}
    merged["duration"] = {"nanoseconds": end - start}
    topics: dict[str, dict[str, Any]] = {}
    for info in infos:
        for entry in info["topics_with_message_count"]:
            name = entry["topic_metadata"]["name"]
            seen = topics.setdefault(name, {"topic_metadata": entry["topic_metadata"], "message_count": 0})
            seen["message_count"] += entry["message_count"]
    merged["topics_with_message_count"] = list(topics.values())
    (dst / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": merged}))


def _mcap_lz4_bag(path: Path, messages: Sequence[Stored]) -> Path:
    from mcap.writer import CompressionType, Writer

    path.mkdir()
    with (path / f"{path.name}.mcap").open("wb") as f:
        writer = Writer(f, chunk_size=64 * 1024, compression=CompressionType.LZ4)
        writer.start(profile="ros2")
        channels: dict[str, int] = {}
        for topic, time_ns, data, msgtype in messages:
            if topic not in channels:
                schema = writer.register_schema(msgtype, "ros2msg", msgdef(msgtype).encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channels[topic], log_time=time_ns, data=data, publish_time=time_ns)
        writer.finish()
    return path
