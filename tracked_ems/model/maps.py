"""Component tables as the model uses them: the derived CSVs in ``tracked_ems/data/maps``.

Two-dimensional maps are bilinear with inputs clamped to the grid; curves are piecewise
linear, clamped at their ends. No extrapolation.

``Map2D`` is hand-written rather than scipy's ``RegularGridInterpolator``: that one costs
~70 us per call before it interpolates a point (input checks, stacking, its NaN and bounds
passes), which was a third of an MPC step (two calls per off-grid start speed), and it is
~0.1 us per point above numpy. The formula is scipy's, term by term and in its order, so
the values are the same to the last bit (``test/model/test_maps.py`` checks that against
scipy on the shipped maps and on random grids).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.errors import InputError
from tracked_ems.tables import read_table

FloatArray = NDArray[np.float64]


def maps_dir() -> Path:
    return Path(str(resources.files("tracked_ems") / "data" / "maps"))


@dataclass(frozen=True)
class Map2D:
    """A value over (speed_rpm, torque_nm): rows are speeds, bilinear, inputs clamped.

    Per point, as scipy's ``RegularGridInterpolator(method="linear")`` on the clamped inputs:
    cell i with grid[i] <= x < grid[i + 1] (the last cell at the upper end), y = (x - grid[i]) /
    (grid[i + 1] - grid[i]) on each axis, then 0 + v00 (1-y0)(1-y1) + v01 (1-y0) y1 + v10 y0 (1-y1)
    + v11 y0 y1, summed left to right. A NaN input is a bug upstream: ``ValueError``, as scipy's
    bounds check raised.
    """

    speed_rpm: FloatArray
    torque_nm: FloatArray
    values: FloatArray
    # numpy path: cell lower edges and widths per axis, the four corners flattened per cell
    _s_inner: FloatArray = field(init=False, repr=False, compare=False)
    _s_lo: FloatArray = field(init=False, repr=False, compare=False)
    _s_step: FloatArray = field(init=False, repr=False, compare=False)
    _t_inner: FloatArray = field(init=False, repr=False, compare=False)
    _t_lo: FloatArray = field(init=False, repr=False, compare=False)
    _t_step: FloatArray = field(init=False, repr=False, compare=False)
    _corners: tuple[FloatArray, FloatArray, FloatArray, FloatArray] = field(init=False, repr=False, compare=False)
    # scalar path: the same numbers as Python floats (IEEE doubles: the same arithmetic)
    _s_list: list[float] = field(init=False, repr=False, compare=False)
    _t_list: list[float] = field(init=False, repr=False, compare=False)
    _v_rows: list[list[float]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        speed = np.asarray(self.speed_rpm, dtype=np.float64)
        torque = np.asarray(self.torque_nm, dtype=np.float64)
        values = np.asarray(self.values, dtype=np.float64)
        for name, axis in (("speed_rpm", speed), ("torque_nm", torque)):
            if axis.ndim != 1 or axis.size < 2 or not np.all(np.diff(axis) > 0):
                raise InputError(f"map axis {name} must be >= 2 strictly increasing values, got {axis}")
        if values.shape != (speed.size, torque.size):
            raise InputError(f"map values have shape {values.shape}, the axes {(speed.size, torque.size)}")
        cells = (speed.size - 1) * (torque.size - 1)
        lean = {
            "_s_inner": np.ascontiguousarray(speed[1:-1]), "_s_lo": speed[:-1].copy(), "_s_step": np.diff(speed),
            "_t_inner": np.ascontiguousarray(torque[1:-1]), "_t_lo": torque[:-1].copy(), "_t_step": np.diff(torque),
            "_corners": tuple(np.ascontiguousarray(c).reshape(cells) for c in (
                values[:-1, :-1], values[:-1, 1:], values[1:, :-1], values[1:, 1:])),
            "_s_list": speed.tolist(), "_t_list": torque.tolist(), "_v_rows": values.tolist(),
        }
        for key, value in lean.items():
            object.__setattr__(self, key, value)

    def __call__(self, speed_rpm: ArrayLike, torque_nm: ArrayLike) -> FloatArray:
        if isinstance(speed_rpm, (float, int)) and isinstance(torque_nm, (float, int)):
            return np.asarray(self.at(float(speed_rpm), float(torque_nm)))
        n = np.asarray(speed_rpm, dtype=np.float64)
        t = np.asarray(torque_nm, dtype=np.float64)
        if n.ndim == 0 and t.ndim == 0:
            return np.asarray(self.at(float(n), float(t)))
        # the speed and torque halves broadcast only where they meet (speeds x torques tables stay cheap)
        n = np.minimum(np.maximum(n, self._s_list[0]), self._s_list[-1])  # as np.clip, NaN stays NaN
        t = np.minimum(np.maximum(t, self._t_list[0]), self._t_list[-1])
        i = np.searchsorted(self._s_inner, n, side="right")
        j = np.searchsorted(self._t_inner, t, side="right")
        y0 = (n - self._s_lo.take(i)) / self._s_step.take(i)
        y1 = (t - self._t_lo.take(j)) / self._t_step.take(j)
        a, b = 1.0 - y0, 1.0 - y1
        cell = i * (len(self._t_list) - 1) + j
        v00, v01, v10, v11 = self._corners
        out = v00.take(cell)  # each term in place in ``out`` / ``term``: no temporaries per term
        out *= a
        out *= b
        out += 0.0  # scipy's sum starts at +0.0 (a -0.0 sum comes out +0.0)
        term = v01.take(cell)
        term *= a
        term *= y1
        out += term
        v10.take(cell, out=term)
        term *= y0
        term *= b
        out += term
        v11.take(cell, out=term)
        term *= y0
        term *= y1
        out += term
        if np.isnan(out).any():  # the tables are finite: only a NaN input gives NaN
            raise ValueError(f"map lookup at NaN speed or torque: {speed_rpm!r}, {torque_nm!r}")
        return np.asarray(out, dtype=np.float64)

    def at(self, speed_rpm: float, torque_nm: float) -> float:
        """One point in plain float arithmetic: the same value as the array path, ~50x cheaper."""
        s, t, v = self._s_list, self._t_list, self._v_rows
        if math.isnan(speed_rpm) or math.isnan(torque_nm):
            raise ValueError(f"map lookup at NaN speed or torque: {speed_rpm!r}, {torque_nm!r}")
        n = min(max(speed_rpm, s[0]), s[-1])
        q = min(max(torque_nm, t[0]), t[-1])
        i = bisect_right(s, n, 1, len(s) - 1) - 1
        j = bisect_right(t, q, 1, len(t) - 1) - 1
        y0 = (n - s[i]) / (s[i + 1] - s[i])
        y1 = (q - t[j]) / (t[j + 1] - t[j])
        lo, hi = v[i], v[i + 1]
        return (0.0 + lo[j] * (1 - y0) * (1 - y1) + lo[j + 1] * (1 - y0) * y1 + hi[j] * y0 * (1 - y1)
                + hi[j + 1] * y0 * y1)

    @classmethod
    def from_tidy(cls, data: Mapping[str, FloatArray], value_key: str) -> Map2D:
        speeds = np.unique(data["speed_rpm"])
        torques = np.unique(data["torque_nm"])
        table = np.full((speeds.size, torques.size), np.nan)
        table[np.searchsorted(speeds, data["speed_rpm"]), np.searchsorted(torques, data["torque_nm"])] = data[
            value_key
        ]
        if np.isnan(table).any():
            raise InputError(f"{value_key} map is not a full grid")
        return cls(speeds, torques, table)


def interp_at(x: float, xp: list[float], fp: list[float]) -> float:
    """``np.interp(x, xp, fp)`` for one float in plain float arithmetic, the same value to the bit:
    numpy's cases in its order (ends clamped, a node returns its value, else slope (x - xp[j]) + fp[j],
    retried from the upper node if that is NaN); ~10x cheaper than the numpy call for one point."""
    if math.isnan(x):
        return x
    if x < xp[0]:
        return fp[0]
    if x > xp[-1]:
        return fp[-1]
    j = bisect_right(xp, x) - 1  # xp[j] <= x < xp[j + 1], or the last node
    if j == len(xp) - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y = slope * (x - xp[j]) + fp[j]
    if math.isnan(y):
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(y) and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


@dataclass(frozen=True)
class Curve:
    """A piecewise-linear curve y(x), clamped at its ends."""

    x: FloatArray
    y: FloatArray

    def __call__(self, x: ArrayLike) -> FloatArray:
        return np.asarray(np.interp(np.asarray(x, dtype=float), self.x, self.y), dtype=np.float64)


@dataclass(frozen=True)
class ComponentMaps:
    engine_fuel_gps: Map2D
    engine_max_torque_nm: Curve
    generator_efficiency: Map2D
    generator_max_torque_nm: Curve
    battery_soc: FloatArray
    battery_voc_v: FloatArray
    battery_r_dis_ohm: FloatArray
    battery_r_chg_ohm: FloatArray


@cache
def load_maps(folder: Path | None = None) -> ComponentMaps:
    """Read the derived tables (default: the shipped ones)."""
    root = folder if folder is not None else maps_dir()
    fuel = read_table(root / "engine_fuel_map.csv")
    eng_max = read_table(root / "engine_max_torque.csv")
    eff = read_table(root / "generator_efficiency_map.csv")
    gen_max = read_table(root / "generator_max_torque.csv")
    bat = read_table(root / "battery_rint.csv")
    return ComponentMaps(
        engine_fuel_gps=Map2D.from_tidy(fuel, "fuel_rate_gps"),
        engine_max_torque_nm=Curve(eng_max["speed_rpm"], eng_max["torque_nm"]),
        generator_efficiency=Map2D.from_tidy(eff, "efficiency"),
        generator_max_torque_nm=Curve(gen_max["speed_rpm"], gen_max["torque_nm"]),
        battery_soc=bat["soc"],
        battery_voc_v=bat["voc_v"],
        battery_r_dis_ohm=bat["r_dis_ohm"],
        battery_r_chg_ohm=bat["r_chg_ohm"],
    )
