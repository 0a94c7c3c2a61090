"""Scenarios: a path to drive (``x_m,y_m`` CSV) or a speed trace (``time_s,speed_m_s`` CSV).

Path CSV columns: ``x_m, y_m`` and optionally ``grade_rad``, ``rolling_resistance``,
``v_max_mps`` (per point) and ``stop_s`` (dwell time of a stop at that point, seconds;
our extension for stop-and-go courses). Other columns (e.g. track widths) are ignored.
Trace CSV columns: ``time_s, speed_m_s`` and optionally ``grade`` (rise over run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.tables import Table, read_table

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


def load_scenario(spec: str | Path) -> Scenario:
    """Load a scenario: ``default``, a bundled name, or a CSV path (path or trace by its columns)."""
    text = str(spec)
    if text == DEFAULT_SCENARIO:
        text = BUNDLED_SCENARIOS[0]
    path = bundled_scenario_path(text) if text in BUNDLED_SCENARIOS else Path(text)
    table = read_table(path)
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
    if np.all(np.hypot(np.diff(x), np.diff(y)) == 0.0):
        raise InputError(f"{path}: all path points are the same")
    zeros = np.zeros_like(x)
    grade = table.column("grade_rad") if "grade_rad" in table else zeros
    if np.any(np.abs(grade) >= math.pi / 4):
        raise InputError(f"{path}: grade_rad must be within +-pi/4 (is it in degrees?)")
    rolling = table.column("rolling_resistance") if "rolling_resistance" in table else None
    if rolling is not None and np.any((rolling < 0) | (rolling > 1)):
        raise InputError(f"{path}: rolling_resistance must be in [0, 1]")
    v_max = table.column("v_max_mps") if "v_max_mps" in table else None
    if v_max is not None and np.any(v_max < 0):
        raise InputError(f"{path}: v_max_mps must be >= 0")
    stop = table.column("stop_s") if "stop_s" in table else zeros
    if np.any(stop < 0):
        raise InputError(f"{path}: stop_s must be >= 0")
    return PathScenario(path.stem, x, y, grade, rolling, v_max, stop, str(path))


def _trace_scenario(path: Path, table: Table) -> TraceScenario:
    time_s = table.column("time_s")
    speed = table.column("speed_m_s" if "speed_m_s" in table else "speed_mps")
    if time_s.size < 2:
        raise InputError(f"{path}: a speed trace needs at least 2 samples, got {time_s.size}")
    steps = np.diff(time_s)
    if np.any(steps <= 0):
        line = table.lines[int(np.argmax(steps <= 0)) + 1]
        raise InputError(f"{path}, line {line}: time_s must increase strictly")
    if np.any(speed < 0):
        raise InputError(f"{path}: speed_m_s must be >= 0")
    grade = np.arctan(table.column("grade")) if "grade" in table else np.zeros_like(time_s)
    return TraceScenario(path.stem, time_s, speed, grade, str(path))
