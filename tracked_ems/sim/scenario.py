"""Scenarios: a path to drive (``x_m,y_m`` CSV) or a speed trace (``time_s,speed_m_s`` CSV).

Path CSV columns: ``x_m, y_m`` and optionally ``grade_rad``, ``rolling_resistance``,
``v_max_mps`` (per point) and ``stop_s`` (dwell time of a stop at that point, seconds;
our extension for stop-and-go courses). Other columns (e.g. track widths) are ignored.
Trace CSV columns: ``time_s, speed_m_s`` and optionally ``grade`` (rise over run).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError

FloatArray = NDArray[np.float64]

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


@dataclass(frozen=True)
class TraceScenario:
    """A recorded speed trace: the driving intention over time."""

    name: str
    time_s: FloatArray
    speed_mps: FloatArray
    grade_rad: FloatArray
    source: str

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])


Scenario = PathScenario | TraceScenario


def bundled_scenario_path(name: str) -> Path:
    """Path of a scenario shipped in ``tracked_ems/data/scenarios``."""
    resource = resources.files("tracked_ems") / "data" / "scenarios" / f"{name}.csv"
    return Path(str(resource))


def _read_columns(path: Path) -> dict[str, list[str]]:
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:  # -sig: a spreadsheet's byte-order mark
            rows = [row for row in csv.reader(handle) if row and not row[0].lstrip().startswith("#")]
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: not a readable CSV ({exc})") from None
    if not rows:
        raise InputError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    columns: dict[str, list[str]] = {h: [] for h in header}
    for line_no, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{path}: line {line_no} has {len(row)} fields, header has {len(header)}")
        for h, value in zip(header, row):
            columns[h].append(value)
    return columns


def _column(path: Path, columns: dict[str, list[str]], name: str) -> FloatArray:
    try:
        values = np.array([float(v) for v in columns[name]], dtype=np.float64)
    except ValueError as exc:
        raise InputError(f"{path}: column {name} is not numeric ({exc})") from None
    bad = ~np.isfinite(values)
    if bad.any():
        raise InputError(f"{path}: column {name} has NaN/Inf at data row {int(np.argmax(bad)) + 1}")
    return values


def load_scenario(spec: str | Path) -> Scenario:
    """Load a scenario: ``default``, a bundled name, or a CSV path (path or trace by its columns)."""
    text = str(spec)
    if text == DEFAULT_SCENARIO:
        text = BUNDLED_SCENARIOS[0]
    path = bundled_scenario_path(text) if text in BUNDLED_SCENARIOS else Path(text)
    columns = _read_columns(path)
    if {"x_m", "y_m"} <= columns.keys():
        return _path_scenario(path, columns)
    if "time_s" in columns and ("speed_m_s" in columns or "speed_mps" in columns):
        return _trace_scenario(path, columns)
    raise InputError(
        f"{path}: expected columns x_m,y_m (path) or time_s,speed_m_s (speed trace), got {','.join(columns)}"
    )


def _path_scenario(path: Path, columns: dict[str, list[str]]) -> PathScenario:
    x = _column(path, columns, "x_m")
    y = _column(path, columns, "y_m")
    if x.size < 2:
        raise InputError(f"{path}: a path needs at least 2 points, got {x.size}")
    if np.all(np.hypot(np.diff(x), np.diff(y)) == 0.0):
        raise InputError(f"{path}: all path points are the same")
    zeros = np.zeros_like(x)
    grade = _column(path, columns, "grade_rad") if "grade_rad" in columns else zeros
    if np.any(np.abs(grade) >= math.pi / 4):
        raise InputError(f"{path}: grade_rad must be within +-pi/4 (is it in degrees?)")
    rolling = _column(path, columns, "rolling_resistance") if "rolling_resistance" in columns else None
    if rolling is not None and np.any((rolling < 0) | (rolling > 1)):
        raise InputError(f"{path}: rolling_resistance must be in [0, 1]")
    v_max = _column(path, columns, "v_max_mps") if "v_max_mps" in columns else None
    if v_max is not None and np.any(v_max < 0):
        raise InputError(f"{path}: v_max_mps must be >= 0")
    stop = _column(path, columns, "stop_s") if "stop_s" in columns else zeros
    if np.any(stop < 0):
        raise InputError(f"{path}: stop_s must be >= 0")
    return PathScenario(path.stem, x, y, grade, rolling, v_max, stop, str(path))


def _trace_scenario(path: Path, columns: dict[str, list[str]]) -> TraceScenario:
    time_s = _column(path, columns, "time_s")
    speed = _column(path, columns, "speed_m_s" if "speed_m_s" in columns else "speed_mps")
    if time_s.size < 2:
        raise InputError(f"{path}: a speed trace needs at least 2 samples, got {time_s.size}")
    steps = np.diff(time_s)
    if np.any(steps <= 0):
        raise InputError(f"{path}: time_s must increase strictly (row {int(np.argmax(steps <= 0)) + 2})")
    if np.any(speed < 0):
        raise InputError(f"{path}: speed_m_s must be >= 0")
    grade = np.arctan(_column(path, columns, "grade")) if "grade" in columns else np.zeros_like(time_s)
    return TraceScenario(path.stem, time_s, speed, grade, str(path))
