"""Scenarios: a path to drive (``x_m,y_m`` CSV) or a speed trace (``time_s,speed_m_s`` CSV).

Path CSV columns: ``x_m, y_m`` and optionally ``grade_rad``, ``rolling_resistance``,
``v_max_mps`` (per point) and ``stop_s`` (dwell time of a stop at that point, seconds;
our extension for stop-and-go courses). Other columns (e.g. track widths) are ignored.
Trace CSV columns: ``time_s, speed_m_s`` and optionally ``grade`` (rise over run).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.planning.curvature import MAX_PATH_POINTS
from tracked_ems.tables import Table, read_table

FloatArray = NDArray[np.float64]

# Bounds on what a scenario may ask for: everything downstream (the path smoothing, the plan, the
# closed loop's steps, global DP's stages) is sized by these, so they are checked on loading.
MAX_POINTS = MAX_PATH_POINTS  # path points or trace samples
MAX_COORDINATE_M = 1e7  # |x|, |y| of a path point (a local frame; Earth's radius is 6.4e6 m)
MAX_PATH_LENGTH_M = 100_000.0  # polyline length of a path, and of a route over laps
MAX_DURATION_S = 86_400.0  # a speed trace's span; also the sum of a path's dwell times
MAX_TIME_S = 1e10  # |time_s| of a trace sample (POSIX time is ~1.8e9 s)
MAX_STOP_S = 3_600.0  # one dwell
MAX_SPEED_MPS = 100.0  # a trace speed or a per-point speed limit
MAX_GRADE_RAD = math.pi / 4  # |grade| (exclusive), path grade_rad and trace grade alike

DEFAULT_SCENARIO = "default"
BUNDLED_SCENARIOS = ("proving_ground", "stop_and_go")


@dataclass(frozen=True)
class PathScenario:
    """A path the vehicle drives with the local speed planner; arrays are per path point."""

    name: str
    x_m: FloatArray
    y_m: FloatArray
    grade_rad: FloatArray
    rolling_resistance: FloatArray | None  # None: the vehicle's default coefficient
    v_max_mps: FloatArray | None  # None: the planner's global limit
    stop_s: FloatArray  # dwell time of a stop at each point, 0 where there is none
    source: str

    @property
    def n_points(self) -> int:
        return int(self.x_m.size)


MAX_YAW_RATE_RADPS = 10.0  # |yaw rate| of a trace sample (a pivot turn is about 1 rad/s)
MAX_CURVATURE_1PM = 10.0  # |curvature| of a trace sample (a 0.1 m radius)
ROLLING_RESISTANCE_RANGE = (0.0, 1.0)  # of a path point or a trace sample


@dataclass(frozen=True)
class TraceScenario:
    """A recorded speed trace: the driving intention over time.

    A drive recorded in a bag (:mod:`tracked_ems.replay.scenario`) carries more, per sample, each
    None when not known: the yaw rate, the curvature of the path where the vehicle was, and the
    rolling resistance it met (estimated from the measured power). ``measured``: the samples hold
    the terrain already, so the driver adds none of its own."""

    name: str
    time_s: FloatArray
    speed_mps: FloatArray
    grade_rad: FloatArray
    source: str
    yaw_rate_radps: FloatArray | None = None
    curvature_1pm: FloatArray | None = None
    rolling_resistance: FloatArray | None = None
    measured: bool = False

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])


Scenario = PathScenario | TraceScenario


def bundled_scenario_path(name: str) -> Path:
    """Path of a scenario shipped in ``tracked_ems/data/scenarios``."""
    resource = resources.files("tracked_ems") / "data" / "scenarios" / f"{name}.csv"
    return Path(str(resource))


def load_scenario(spec: str | Path) -> Scenario:
    """Load a scenario: ``default``, a bundled name, or a CSV path (path or trace by its columns)."""
    text = str(spec)
    if text == DEFAULT_SCENARIO:
        text = BUNDLED_SCENARIOS[0]
    path = bundled_scenario_path(text) if text in BUNDLED_SCENARIOS else Path(text)
    table = read_table(path, max_rows=MAX_POINTS)
    if "x_m" in table and "y_m" in table:
        return _path_scenario(path, table)
    if "time_s" in table and ("speed_m_s" in table or "speed_mps" in table):
        return _trace_scenario(path, table)
    raise InputError(
        f"{path}: expected columns x_m,y_m (path) or time_s,speed_m_s (speed trace), got {','.join(table.header)}"
    )


def _path_scenario(path: Path, table: Table) -> PathScenario:
    x = table.column("x_m")
    y = table.column("y_m")
    if x.size < 2:
        raise InputError(f"{path}: a path needs at least 2 points, got {x.size}")
    far = np.maximum(np.abs(x), np.abs(y)) > MAX_COORDINATE_M
    if far.any():
        raise InputError(f"{path}, line {table.lines[int(np.argmax(far))]}: |x_m|, |y_m| must be <= "
                         f"{MAX_COORDINATE_M:g} m")
    segments = np.hypot(np.diff(x), np.diff(y))
    if np.all(segments == 0.0):
        raise InputError(f"{path}: all path points are the same")
    length = float(np.sum(segments))
    if length > MAX_PATH_LENGTH_M:
        raise InputError(f"{path}: path is {length / 1e3:.1f} km long, more than {MAX_PATH_LENGTH_M / 1e3:g} km")
    zeros = np.zeros_like(x)
    grade = table.column("grade_rad") if "grade_rad" in table else zeros
    if np.any(np.abs(grade) >= MAX_GRADE_RAD):
        raise InputError(f"{path}: grade_rad must be within +-pi/4 (is it in degrees?)")
    rolling = table.column("rolling_resistance") if "rolling_resistance" in table else None
    if rolling is not None and np.any((rolling < 0) | (rolling > 1)):
        raise InputError(f"{path}: rolling_resistance must be in [0, 1]")
    v_max = table.column("v_max_mps") if "v_max_mps" in table else None
    if v_max is not None and np.any((v_max < 0) | (v_max > MAX_SPEED_MPS)):
        raise InputError(f"{path}: v_max_mps must be >= 0 and <= {MAX_SPEED_MPS:g} m/s")
    stop = table.column("stop_s") if "stop_s" in table else zeros
    if np.any((stop < 0) | (stop > MAX_STOP_S)):
        raise InputError(f"{path}: stop_s must be >= 0 and <= {MAX_STOP_S:g} s")
    if float(np.sum(stop)) > MAX_DURATION_S:
        raise InputError(f"{path}: the dwell times add up to {float(np.sum(stop)):.0f} s, more than "
                         f"{MAX_DURATION_S:g} s")
    return PathScenario(path.stem, x, y, grade, rolling, v_max, stop, str(path))


def _trace_scenario(path: Path, table: Table) -> TraceScenario:
    speed = table.column("speed_m_s" if "speed_m_s" in table else "speed_mps")
    grade = table.column("grade") if "grade" in table else np.zeros(table.column("time_s").size)
    if np.any(np.abs(grade) >= 1.0):
        raise InputError(f"{path}: grade (rise over run) must be within +-1, i.e. +-45 deg (is it in percent?)")
    return trace_scenario(path.stem, table.column("time_s"), speed, np.arctan(grade), str(path),
                          where=lambda i: f"{path}, line {table.lines[i]}", speed_name="speed_m_s")


def trace_scenario(name: str, time_s: FloatArray, speed_mps: FloatArray, grade_rad: FloatArray, source: str, *,
                   where: Callable[[int], str], speed_name: str = "speed", yaw_rate_radps: FloatArray | None = None,
                   curvature_1pm: FloatArray | None = None, rolling_resistance: FloatArray | None = None,
                   measured: bool = False) -> TraceScenario:
    """A checked speed trace, from a CSV or a bag alike; ``where(i)`` names sample ``i`` in an error."""
    if time_s.size < 2:
        raise InputError(f"{source}: a speed trace needs at least 2 samples, got {time_s.size}")
    if time_s.size > MAX_POINTS:
        raise InputError(f"{source}: {time_s.size} samples, more than {MAX_POINTS}")
    columns = {"time_s": time_s, speed_name: speed_mps, "grade": grade_rad, "yaw rate": yaw_rate_radps,
               "curvature": curvature_1pm, "rolling resistance": rolling_resistance}
    for label, column in columns.items():
        if column is None:
            continue
        if column.shape != time_s.shape:
            raise InputError(f"{source}: {label} has {column.size} samples, time_s {time_s.size}")
        bad = ~np.isfinite(column)
        if bad.any():
            raise InputError(f"{where(int(np.argmax(bad)))}: {label} is {column[int(np.argmax(bad))]}")
    late = np.abs(time_s) > MAX_TIME_S
    if late.any():
        raise InputError(f"{where(int(np.argmax(late)))}: |time_s| must be <= {MAX_TIME_S:g} s")
    steps = np.diff(time_s)
    if np.any(steps <= 0):
        raise InputError(f"{where(int(np.argmax(steps <= 0)) + 1)}: time_s must increase strictly")
    duration = float(time_s[-1] - time_s[0])
    if duration > MAX_DURATION_S:
        raise InputError(f"{source}: the trace spans {duration:.0f} s, more than {MAX_DURATION_S:g} s")
    _within(speed_mps, 0.0, MAX_SPEED_MPS, f"{speed_name} must be >= 0 and <= {MAX_SPEED_MPS:g} m/s", where)
    _within(np.abs(grade_rad), 0.0, MAX_GRADE_RAD, "grade must be within +-45 deg", where, open_hi=True)
    if yaw_rate_radps is not None:
        _within(np.abs(yaw_rate_radps), 0.0, MAX_YAW_RATE_RADPS,
                f"|yaw rate| must be <= {MAX_YAW_RATE_RADPS:g} rad/s", where)
    if curvature_1pm is not None:
        _within(np.abs(curvature_1pm), 0.0, MAX_CURVATURE_1PM, f"|curvature| must be <= {MAX_CURVATURE_1PM:g} 1/m",
                where)
    if rolling_resistance is not None:
        _within(rolling_resistance, *ROLLING_RESISTANCE_RANGE, "rolling resistance must be in [0, 1]", where)
    return TraceScenario(name, time_s, speed_mps, grade_rad, source, yaw_rate_radps, curvature_1pm,
                         rolling_resistance, measured)


def _within(values: FloatArray, lo: float, hi: float, message: str, where: Callable[[int], str],
            open_hi: bool = False) -> None:
    bad = (values < lo) | ((values >= hi) if open_hi else (values > hi))
    if bad.any():
        raise InputError(f"{where(int(np.argmax(bad)))}: {message}, got {values[int(np.argmax(bad))]:g}")
