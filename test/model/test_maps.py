"""The shipped tables are the ADVISOR data after the documented scaling, and stay in sync."""

import csv
from pathlib import Path

import numpy as np
import pytest

from tracked_ems.model.derive_maps import SHARED_DATA, write_maps
from tracked_ems.model.maps import load_maps, maps_dir
from tracked_ems.model.params import load_powertrain_params

PARAMS = load_powertrain_params()
needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="../shared/data not present")


def _rows(path: Path) -> list[dict[str, float]]:
    with path.open() as handle:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(handle)]


@needs_data
def test_engine_map_reproduces_source_at_grid_points():
    fuel = load_maps().engine_fuel_gps
    eng = PARAMS.engine
    source = _rows(SHARED_DATA / "engine/adv_fc_ci92_mercedes_om611_2p2l_fuel_map.csv")
    checked = 0
    for row in source:
        n = row["speed_rpm"] * eng.speed_scale
        if n > fuel.speed_rpm[-1]:
            continue
        expected = row["fuel_rate_g_s"] * eng.speed_scale * eng.torque_scale
        assert fuel(n, row["torque_Nm"] * eng.torque_scale) == pytest.approx(expected, rel=1e-9)
        checked += 1
    assert checked == 7 * 30


@needs_data
def test_generator_map_reproduces_source_at_grid_points():
    eff = load_maps().generator_efficiency
    gen = PARAMS.generator
    for row in _rows(SHARED_DATA / "generator/adv_gc_pm63_mannesmann_sachs_eff_map.csv"):
        if row["speed_rpm"] <= eff.speed_rpm[-1]:
            assert eff(row["speed_rpm"] * gen.speed_scale, row["torque_Nm"] * gen.torque_scale) == pytest.approx(
                row["efficiency"])


def test_scaled_engine_meets_table_one():
    maps = load_maps()
    curve = maps.engine_max_torque_nm
    n = np.linspace(curve.x[0], PARAMS.engine.speed_max_rpm, 2000)
    power_kw = curve(n) * n * np.pi / 30 / 1000
    assert curve.y.max() == pytest.approx(310.0, abs=0.5)
    assert power_kw.max() == pytest.approx(96.0, rel=0.01)
    assert maps.generator_max_torque_nm(2000.0) == pytest.approx(290.0, rel=1e-3)


def test_idle_column_is_positive():
    fuel = load_maps().engine_fuel_gps
    assert fuel.torque_nm[0] == 0.0
    assert np.all(fuel.values[:, 0] > 0.0)


@needs_data
def test_shipped_tables_are_what_the_script_derives(tmp_path):
    write_maps(SHARED_DATA, tmp_path, PARAMS)
    for name in sorted(p.name for p in maps_dir().glob("*.csv")):
        assert (tmp_path / name).read_text() == (maps_dir() / name).read_text(), name
