"""A field bag of a bundled scenario's drive, as a vehicle stack would record it: the offline
closed loop's drive (one strategy's powers) written by rosbags' Writer under the stack's names
(``bag_samples.FOREIGN_NAMES``), odometry at 10 Hz with the grade in its pitch, the battery's
voltage and current and the genset's power at 1 Hz, no local path and no EMS topics."""

from __future__ import annotations

import math
from pathlib import Path

from bag_samples import FOREIGN_NAMES, NS, Stored, battery, genset_state, header, write_foreign_bag

from tracked_ems.bags.messages import new_message, serialize
from tracked_ems.ros.topics import GRAPH_TOPICS, TOPIC_BATTERY, TOPIC_GENSET_STATE, TOPIC_ODOM
from tracked_ems.sim.closed_loop import RunResult
from tracked_ems.sim.drivers import Drive

ODOM_HZ = 10
VOLTAGE_V = 600.0


def _stored(topic: str, time_ns: int, msg: object) -> Stored:
    return FOREIGN_NAMES[topic], time_ns, serialize(msg), GRAPH_TOPICS[topic]


def field_messages(drive: Drive, run: RunResult, t0_ns: int = 3 * NS,
                   speeds: dict[int, float] | None = None) -> list[Stored]:
    """``speeds``: odometry sample i (10 Hz from the start) reports this speed instead (a bad reading)."""
    out: list[Stored] = []
    p_batt, p_gen = run.column("p_batt_w"), run.column("p_gen_w")
    for k in range(drive.n_steps):
        for j in range(ODOM_HZ):
            u = j / ODOM_HZ
            t_ns = t0_ns + round((k + u) * NS)
            msg = new_message("nav_msgs/msg/Odometry", header=header(t_ns, "odom"), child_frame_id="base_link")
            msg.pose.pose.position.x = float(drive.s_m[k] + u * (drive.s_m[k + 1] - drive.s_m[k]))
            pitch = -float(drive.grade_rad[k])  # REP-103: nose up is a negative pitch
            msg.pose.pose.orientation.y, msg.pose.pose.orientation.w = math.sin(0.5 * pitch), math.cos(0.5 * pitch)
            msg.twist.twist.linear.x = float(drive.v_mps[k] + u * (drive.v_mps[k + 1] - drive.v_mps[k]))
            if speeds and k * ODOM_HZ + j in speeds:
                msg.twist.twist.linear.x = speeds[k * ODOM_HZ + j]
            msg.twist.twist.angular.z = float(drive.yaw_rate_radps[k])
            out.append(_stored(TOPIC_ODOM, t_ns, msg))
        middle = t0_ns + round((k + 0.5) * NS)  # the power measured over the step
        bms = battery(middle, soc=float(run.records[k].soc))
        bms.voltage, bms.current = VOLTAGE_V, -float(p_batt[k]) / VOLTAGE_V  # discharging: current < 0
        out.append(_stored(TOPIC_BATTERY, middle, bms))
        genset = genset_state(middle, speed_rpm=float(run.records[k].engine_speed_rpm))
        genset.genset_power_w = float(p_gen[k])
        out.append(_stored(TOPIC_GENSET_STATE, middle, genset))
    out.sort(key=lambda m: m[1])
    return out


def write_field_bag(path: Path, drive: Drive, run: RunResult, storage: str = "sqlite3") -> Path:
    return write_foreign_bag(path, field_messages(drive, run), storage=storage)


