"""A field drive from a bag as a scenario: ``evaluate --scenario BAG`` and ``simulate --scenario BAG``.

What the bag holds becomes a speed trace (:class:`tracked_ems.sim.scenario.TraceScenario`) that
the usual strategies and global DP then run on, so a field bag gets a Table III row:

- speed: the odometry's forward speed, its magnitude (reversing drives the tracks as hard);
- yaw rate: the odometry's;
- grade: the local path's map grade where the vehicle was (the path attributes' ``grade_rad``,
  else the slope of the path poses' z), else the odometry's pitch, else level;
- curvature: the path attributes' where the vehicle was, else the yaw rate over the speed;
- rolling resistance: estimated from the measured DC-bus power (genset state + battery) by
  :mod:`tracked_ems.sim.road_load`, else the vehicle's default;
- the route: the drive's schedule (distance over time) with that grade and curvature, as for a
  speed trace.

Odometry is averaged into ``BIN_S`` bins (a 50 Hz bag of an hour is 180 000 samples; the drive
steps at 1 s). Times are the bag's log times, as in the replay. The trace goes through the same
checks as a CSV's (:func:`tracked_ems.sim.scenario.trace_scenario`), each error naming the bag, the
topic and the time. Topics are renamed with ``remap`` (the bag's name := ours) as in the replay.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tracked_ems.bags.reader import BagReader
from tracked_ems.errors import InputError
from tracked_ems.model.params import VehicleParams, load_powertrain_params
from tracked_ems.ros import convert
from tracked_ems.ros.topics import (
    GRAPH_TOPICS,
    TOPIC_BATTERY,
    TOPIC_GENSET_STATE,
    TOPIC_ODOM,
    TOPIC_PATH,
    TOPIC_SPEED_LIMITS,
)
from tracked_ems.sim.road_load import estimate_rolling_resistance
from tracked_ems.sim.scenario import TraceScenario, trace_scenario

FloatArray = NDArray[np.float64]

PathPoints = tuple[float, FloatArray, FloatArray, FloatArray | None, FloatArray | None]  # t, x, y, grade, kappa
BIN_S = 0.1  # odometry is averaged over bins of this length
NS = 1e9


@dataclass
class BagDrive:
    scenario: TraceScenario
    info: dict[str, Any] = field(default_factory=dict)  # what came from where (JSON ``derived_from_bag``)


def bag_scenario(path: str | Path, remap: Mapping[str, str] | None = None,
                 vehicle: VehicleParams | None = None) -> BagDrive:
    """The drive recorded in the bag at ``path`` as a speed-trace scenario (see the module docstring)."""
    reader = BagReader(path, remap)
    reader.require({TOPIC_ODOM: GRAPH_TOPICS[TOPIC_ODOM]})
    topics = reader.topics
    optional = [t for t in (TOPIC_PATH, TOPIC_SPEED_LIMITS, TOPIC_BATTERY, TOPIC_GENSET_STATE)
                if t in topics and topics[t].message_count]
    reader.require({t: GRAPH_TOPICS[t] for t in optional})
    vehicle = vehicle if vehicle is not None else load_powertrain_params().vehicle
    name = Path(path).stem if Path(path).is_file() else Path(path).name
    odom: list[tuple[float, float, float, float, float, float]] = []  # t, x, y, v, yaw rate, pitch grade
    paths: list[PathPoints] = []
    stamps: list[float] = []  # of the paths, to match their attributes (the same header stamp)
    attributes: dict[float, convert.PathAttributes] = {}
    battery: list[tuple[float, float]] = []
    genset: list[tuple[float, float]] = []
    for topic, time_ns, msg in reader.messages([TOPIC_ODOM, *optional]):
        t = time_ns / NS
        try:
            if topic == TOPIC_ODOM:
                o = convert.odom_from_msg(msg)
                q = msg.pose.pose.orientation
                pitch = convert.grade_from_quaternion(float(q.x), float(q.y), float(q.z), float(q.w))
                odom.append((t, o.x_m, o.y_m, o.v_mps, o.yaw_rate_radps, pitch))
            elif topic == TOPIC_PATH:
                p = convert.path_from_msg(msg)
                paths.append((t, p.x_m, p.y_m, _path_grade(p.x_m, p.y_m, convert.path_heights_m(msg)), None))
                stamps.append(p.t_s)
                _attach(paths, stamps, attributes)
            elif topic == TOPIC_SPEED_LIMITS:
                attributes[convert.stamp_to_s(msg.header.stamp)] = convert.path_attributes_from_msg(msg)
                _attach(paths, stamps, attributes)
            elif topic == TOPIC_BATTERY:
                b = convert.battery_from_msg(msg)
                if b.p_batt_w is not None:
                    battery.append((t, b.p_batt_w))
            else:
                genset.append((t, convert.genset_state_from_msg(msg).genset_power_w))
        except InputError as exc:
            raise InputError(f"{path}: {topic} at t = {t:.3f} s: {exc}") from None
    if len(odom) < 2:
        raise InputError(f"{path}: {TOPIC_ODOM} has {len(odom)} message(s); a drive needs at least 2")
    samples = np.array(odom)
    t_s, speed, yaw, grade, kappa, info = _binned(samples, paths)

    def where(i: int) -> str:  # sample i of the binned odometry in an error: bag, topic, log time
        return f"{path}: {TOPIC_ODOM} at t = {t_s[min(i, t_s.size - 1)]:.3f} s"

    info.update({"bag": str(path), "odometry_messages": len(odom), "samples": int(t_s.size), "bin_s": BIN_S,
                 "reversing_share": float(np.mean(samples[:, 3] < 0.0)), "paths": len(paths)})
    rolling = _rolling(t_s, speed, grade, yaw, battery, genset, vehicle, info)
    scenario = trace_scenario(name, t_s - t_s[0], speed, grade, str(path), where=where,
                              yaw_rate_radps=yaw, curvature_1pm=kappa, rolling_resistance=rolling,
                              measured=rolling is not None)
    return BagDrive(scenario, info)


def _attach(paths: list[PathPoints],
            stamps: list[float], attributes: dict[float, convert.PathAttributes]) -> None:
    """The latest path takes the grade and curvature of its attributes (same stamp, same size) once both are in."""
    if not paths or not attributes:
        return
    t, x, y, grade, _ = paths[-1]
    match = attributes.get(stamps[-1])
    if match is None or match.size != x.size:
        return
    paths[-1] = (t, x, y, match.grade_rad if match.grade_rad is not None else grade, match.curvature_1pm)


def _path_grade(x_m: FloatArray, y_m: FloatArray, z_m: FloatArray) -> FloatArray | None:
    """Per pose, the slope of z along the path (None when the path is flat: no height in it)."""
    if np.ptp(z_m) == 0.0:
        return None
    ds = np.hypot(np.diff(x_m), np.diff(y_m))
    slope = np.arctan2(np.diff(z_m), np.maximum(ds, 1e-6))
    return np.asarray(np.append(slope, slope[-1]), dtype=np.float64)


def _binned(samples: FloatArray, paths: list[PathPoints],
            ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray | None, dict[str, Any]]:
    """Odometry averaged over bins of ``BIN_S``; grade and curvature from the latest path at each bin."""
    t = samples[:, 0]
    order = np.argsort(t, kind="stable")
    samples, t = samples[order], t[order]
    log_ns = np.round(t * NS).astype(np.int64)  # integer nanoseconds: a 10 Hz sample is one bin each
    bins = (log_ns - log_ns[0]) // round(BIN_S * NS)
    _, start, count = np.unique(bins, return_index=True, return_counts=True)

    def mean(column: FloatArray) -> FloatArray:
        return np.asarray(np.add.reduceat(column, start) / count, dtype=np.float64)

    t_s, x, y = mean(t), mean(samples[:, 1]), mean(samples[:, 2])
    speed, yaw, pitch_grade = np.abs(mean(samples[:, 3])), mean(samples[:, 4]), mean(samples[:, 5])
    path_grade = np.full(t_s.size, np.nan)
    kappa = np.full(t_s.size, np.nan)
    if paths:
        path_t = np.array([p[0] for p in paths])
        latest = np.searchsorted(path_t, t_s, side="right") - 1
        for k in np.flatnonzero(latest >= 0):
            _, px, py, grade, curvature = paths[int(latest[k])]
            if grade is None and curvature is None:
                continue
            i = int(np.argmin((px - x[k]) ** 2 + (py - y[k]) ** 2))
            if grade is not None:
                path_grade[k] = grade[i]
            if curvature is not None:
                kappa[k] = curvature[i]
    info: dict[str, Any] = {}
    if np.isfinite(path_grade).any():
        grade = np.where(np.isfinite(path_grade), path_grade, pitch_grade)
        info["grade_source"] = "local path"
    else:
        grade = pitch_grade
        info["grade_source"] = "odometry pitch" if np.any(pitch_grade != 0.0) else "none (level)"
    has_kappa = np.isfinite(kappa).any()
    info["curvature_source"] = "local path attributes" if has_kappa else "odometry yaw rate / speed"
    curvature = np.where(np.isfinite(kappa), kappa, 0.0) if has_kappa else None
    return t_s, speed, yaw, np.asarray(grade, dtype=np.float64), curvature, info


def _rolling(t_s: FloatArray, speed: FloatArray, grade: FloatArray, yaw: FloatArray, battery: list[tuple[float, float]],
             genset: list[tuple[float, float]], vehicle: VehicleParams, info: dict[str, Any]) -> FloatArray | None:
    """Per sample, the rolling resistance estimated from the measured bus power; None (the vehicle's
    default) when the bag has no battery power or no genset state to sum."""
    info["rolling_resistance_source"] = f"vehicle default {vehicle.rolling_resistance:g}"
    if len(battery) < 2 or len(genset) < 2:
        return None
    b, g = np.array(battery), np.array(genset)
    p_bus = b[:, 1] + np.interp(b[:, 0], g[:, 0], g[:, 1])
    estimate = estimate_rolling_resistance(t_s, speed, grade, yaw, b[:, 0], p_bus, vehicle)
    if estimate is None:
        return None
    info["rolling_resistance_source"] = (f"estimated from bus power ({estimate.steps_used} driving steps, "
                                         f"{int(estimate.observed.sum())}/{estimate.observed.size} windows)")
    info["rolling_resistance_range"] = [float(estimate.rolling_resistance.min()),
                                        float(estimate.rolling_resistance.max())]
    return estimate.at(t_s)
