"""Derive the shipped component tables from the public ADVISOR data (``../shared/data``).

Run ``tracked-ems derive-maps [--data DIR] [--out DIR]``. Scale factors and
pack counts come from ``config/vehicle.yaml``; the output is what ``maps.load_maps`` reads:

- engine: speed x speed_scale, torque x torque_scale, fuel rate x both (bsfc preserved,
  as ADVISOR's fc_spd_scale / fc_trq_scale); a 0 N m (no-load, idle) column added from a
  Willans line through the low-load columns; speed rows past the first row at or above the
  engine's maximum speed dropped. Points above the max-torque curve stay in the grid (they
  shape the interpolation just below the curve) and are excluded by the torque envelope.
- generator: same scaling of speed and torque, efficiency unchanged; rows cut the same way.
- battery: module Rint tables at the configured temperature, to pack level
  (Voc x n_series, R x n_series / n_parallel).
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.model.params import PowertrainParams
from tracked_ems.tables import Table, read_table

FloatArray = NDArray[np.float64]

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
MAPS_DIR = Path(__file__).resolve().parents[1] / "data" / "maps"

ENGINE_STEM = "engine/adv_fc_ci92_mercedes_om611_2p2l"
GENERATOR_STEM = "generator/adv_gc_pm63_mannesmann_sachs"
BATTERY_STEM = "battery/adv_ess_li7_saft_liion"


def _read(path: Path) -> Table:
    table = read_table(path)
    if table.n_rows == 0:
        raise InputError(f"{path}: no rows")
    return table


def _grid(
    speed: FloatArray, torque: FloatArray, value: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Tidy (speed, torque, value) rows -> axes and a (n_speed, n_torque) table."""
    speeds = np.unique(speed)
    torques = np.unique(torque)
    table = np.full((speeds.size, torques.size), np.nan)
    table[np.searchsorted(speeds, speed), np.searchsorted(torques, torque)] = value
    if np.isnan(table).any():
        raise InputError("source map is not a full rectangular grid")
    return speeds, torques, table


def _rows_up_to(speeds: FloatArray, speed_max_rpm: float) -> int:
    """Number of rows to keep: through the first row at or above ``speed_max_rpm``."""
    above = np.nonzero(speeds >= speed_max_rpm - 1e-9)[0]
    return int(above[0]) + 1 if above.size else int(speeds.size)


WILLANS_FIT_COLUMNS = 8


def willans_zero_torque_fuel_gps(torque_nm: FloatArray, fuel_gps: FloatArray) -> FloatArray:
    """No-load fuel per speed row: intercept of a least-squares line (Willans line) through the
    lowest ``WILLANS_FIT_COLUMNS`` torque columns, floored at zero. The single lowest columns of the
    source map are too erratic to extrapolate from alone."""
    t = torque_nm[:WILLANS_FIT_COLUMNS]
    design = np.column_stack([np.ones_like(t), t])
    coef = np.linalg.lstsq(design, fuel_gps[:, :WILLANS_FIT_COLUMNS].T, rcond=None)[0]
    return np.asarray(np.maximum(coef[0], 0.0), dtype=np.float64)


def derive_engine(data_dir: Path, params: PowertrainParams) -> dict[str, FloatArray]:
    eng = params.engine
    src = _read(data_dir / f"{ENGINE_STEM}_fuel_map.csv")
    speeds, torques, fuel = _grid(src["speed_rpm"], src["torque_Nm"], src["fuel_rate_g_s"])
    max_src = _read(data_dir / f"{ENGINE_STEM}_max_torque.csv")
    speeds = speeds * eng.speed_scale
    torques = torques * eng.torque_scale
    fuel = fuel * eng.speed_scale * eng.torque_scale
    zero_column = willans_zero_torque_fuel_gps(torques, fuel)
    torques = np.concatenate([[0.0], torques])
    fuel = np.column_stack([zero_column, fuel])
    keep = _rows_up_to(speeds, eng.speed_max_rpm)
    max_speed = max_src["speed_rpm"] * eng.speed_scale
    max_keep = _rows_up_to(max_speed, eng.speed_max_rpm)
    return {
        "speed_rpm": speeds[:keep],
        "torque_nm": torques,
        "fuel_rate_gps": fuel[:keep],
        "max_speed_rpm": max_speed[:max_keep],
        "max_torque_nm": max_src["max_torque_Nm"][:max_keep] * eng.torque_scale,
    }


def derive_generator(data_dir: Path, params: PowertrainParams) -> dict[str, FloatArray]:
    gen = params.generator
    src = _read(data_dir / f"{GENERATOR_STEM}_eff_map.csv")
    speeds, torques, eff = _grid(src["speed_rpm"], src["torque_Nm"], src["efficiency"])
    max_src = _read(data_dir / f"{GENERATOR_STEM}_max_torque.csv")
    speeds = speeds * gen.speed_scale
    max_speed = max_src["speed_rpm"] * gen.speed_scale
    keep = _rows_up_to(speeds, params.engine.speed_max_rpm)
    max_keep = _rows_up_to(max_speed, params.engine.speed_max_rpm)
    return {
        "speed_rpm": speeds[:keep],
        "torque_nm": torques * gen.torque_scale,
        "efficiency": eff[:keep],
        "max_speed_rpm": max_speed[:max_keep],
        "max_torque_nm": max_src["max_torque_Nm"][:max_keep] * gen.torque_scale,
    }


def derive_battery(data_dir: Path, params: PowertrainParams) -> dict[str, FloatArray]:
    bat = params.battery
    src = _read(data_dir / f"{BATTERY_STEM}_rint.csv")
    at_temp = np.isclose(src["temp_C"], bat.temperature_c)
    if not at_temp.any():
        raise InputError(f"battery table has no rows at {bat.temperature_c} degC")
    order = np.argsort(src["soc"][at_temp])
    r_scale = bat.n_series / bat.n_parallel
    return {
        "soc": src["soc"][at_temp][order],
        "voc_v": src["voc_module_V"][at_temp][order] * bat.n_series,
        "r_dis_ohm": src["r_dis_module_ohm"][at_temp][order] * r_scale,
        "r_chg_ohm": src["r_chg_module_ohm"][at_temp][order] * r_scale,
    }


def _write(path: Path, header: Sequence[str], rows: Iterable[Sequence[float]], notes: Sequence[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        for note in notes:
            handle.write(f"# {note}\n")
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        for row in rows:
            writer.writerow([f"{v:.10g}" for v in row])


def _tidy(speeds: FloatArray, torques: FloatArray, table: FloatArray) -> list[tuple[float, float, float]]:
    return [
        (float(n), float(t), float(table[i, j])) for i, n in enumerate(speeds) for j, t in enumerate(torques)
    ]


def write_maps(data_dir: Path, out_dir: Path, params: PowertrainParams) -> None:
    """Write the derived tables (CSV with provenance comments) into ``out_dir``."""
    eng = derive_engine(data_dir, params)
    gen = derive_generator(data_dir, params)
    bat = derive_battery(data_dir, params)
    credit = "Data from ADVISOR (R) Software, NREL; derived by tracked_ems.model.derive_maps"
    eng_note = [
        credit,
        params.engine.source,
        f"speed x {params.engine.speed_scale}, torque x {params.engine.torque_scale}, "
        "fuel x both; 0 N m column from a Willans-line fit of the 8 lowest-torque columns",
    ]
    gen_note = [
        credit,
        params.generator.source,
        f"speed x {params.generator.speed_scale}, torque x {params.generator.torque_scale}",
    ]
    bat_note = [
        credit,
        params.battery.source,
        f"pack: {params.battery.n_series} modules in series x {params.battery.n_parallel} strings",
    ]
    _write(
        out_dir / "engine_fuel_map.csv",
        ("speed_rpm", "torque_nm", "fuel_rate_gps"),
        _tidy(eng["speed_rpm"], eng["torque_nm"], eng["fuel_rate_gps"]),
        eng_note,
    )
    _write(
        out_dir / "engine_max_torque.csv",
        ("speed_rpm", "torque_nm"),
        zip(eng["max_speed_rpm"], eng["max_torque_nm"]),
        eng_note,
    )
    _write(
        out_dir / "generator_efficiency_map.csv",
        ("speed_rpm", "torque_nm", "efficiency"),
        _tidy(gen["speed_rpm"], gen["torque_nm"], gen["efficiency"]),
        gen_note,
    )
    _write(
        out_dir / "generator_max_torque.csv",
        ("speed_rpm", "torque_nm"),
        zip(gen["max_speed_rpm"], gen["max_torque_nm"]),
        gen_note,
    )
    _write(
        out_dir / "battery_rint.csv",
        ("soc", "voc_v", "r_dis_ohm", "r_chg_ohm"),
        zip(bat["soc"], bat["voc_v"], bat["r_dis_ohm"], bat["r_chg_ohm"]),
        bat_note,
    )
