"""Component tables as the model uses them: the derived CSVs in ``tracked_ems/data/maps``.

Two-dimensional maps are bilinear (scipy ``RegularGridInterpolator``) with inputs clamped
to the grid; curves are piecewise linear, clamped at their ends. No extrapolation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import RegularGridInterpolator

from tracked_ems.errors import InputError
from tracked_ems.tables import read_table

FloatArray = NDArray[np.float64]


def maps_dir() -> Path:
    return Path(str(resources.files("tracked_ems") / "data" / "maps"))


@dataclass(frozen=True)
class Map2D:
    """A value over (speed_rpm, torque_nm): rows are speeds, bilinear, inputs clamped."""

    speed_rpm: FloatArray
    torque_nm: FloatArray
    values: FloatArray

    def __post_init__(self) -> None:
        interp = RegularGridInterpolator((self.speed_rpm, self.torque_nm), self.values, method="linear")
        object.__setattr__(self, "_interp", interp)

    def __call__(self, speed_rpm: ArrayLike, torque_nm: ArrayLike) -> FloatArray:
        n, t = np.broadcast_arrays(np.asarray(speed_rpm, dtype=float), np.asarray(torque_nm, dtype=float))
        n = np.clip(n, self.speed_rpm[0], self.speed_rpm[-1])
        t = np.clip(t, self.torque_nm[0], self.torque_nm[-1])
        out: FloatArray = self._interp(np.stack([n.ravel(), t.ravel()], axis=-1)).reshape(n.shape)  # type: ignore[attr-defined]
        return out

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
