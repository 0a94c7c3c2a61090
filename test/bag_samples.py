"""Synthetic bags for the bag tests: the graph's input topics (and the recorded setpoints)
with simple, known values, written with tracked_ems.bags.recorder."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from tracked_ems.bags.messages import new_message, serialize
from tracked_ems.bags.recorder import BagWriter, WrittenBag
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
