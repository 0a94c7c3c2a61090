"""The shipped tables are the ADVISOR data after the documented scaling, and stay in sync."""

import csv
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import RegularGridInterpolator

from tracked_ems.errors import InputError
from tracked_ems.model.derive_maps import SHARED_DATA, write_maps
from tracked_ems.model.maps import Map2D, load_maps, maps_dir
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


def scipy_ref(m: Map2D, speed, torque):
    """The interpolation Map2D replaced: scipy's RegularGridInterpolator on the clamped inputs."""
    n, t = np.broadcast_arrays(np.asarray(speed, dtype=float), np.asarray(torque, dtype=float))
    n = np.clip(n, m.speed_rpm[0], m.speed_rpm[-1])
    t = np.clip(t, m.torque_nm[0], m.torque_nm[-1])
    interp = RegularGridInterpolator((m.speed_rpm, m.torque_nm), m.values, method="linear")
    return interp(np.stack([n.ravel(), t.ravel()], axis=-1)).reshape(n.shape)


def _bits(x):
    return np.asarray(x, dtype=np.float64).view(np.int64)


def _points(m: Map2D, data, size):
    """Queries around a map: uniform over 1.2x its range (clamping), grid nodes and edges exactly."""
    def axis(grid):
        lo, hi = float(grid[0]), float(grid[-1])
        span = hi - lo
        uniform = st.floats(lo - 0.1 * span, hi + 0.1 * span, allow_nan=False)
        return st.one_of(uniform, uniform, st.sampled_from([float(g) for g in grid]))
    n = data.draw(st.lists(axis(m.speed_rpm), min_size=size, max_size=size))
    t = data.draw(st.lists(axis(m.torque_nm), min_size=size, max_size=size))
    return np.array(n), np.array(t)


SHIPPED = [load_maps().engine_fuel_gps, load_maps().generator_efficiency]


@settings(max_examples=200, deadline=None)
@given(which=st.sampled_from([0, 1]), size=st.integers(1, 60), data=st.data())
def test_map_equals_scipy_on_shipped_maps_to_the_bit(which, size, data):
    m = SHIPPED[which]
    n, t = _points(m, data, size)
    expected = scipy_ref(m, n, t)
    assert np.array_equal(_bits(m(n, t)), _bits(expected))
    scalar = [m(float(a), float(b)) for a, b in zip(n, t)]
    assert np.array_equal(_bits(scalar), _bits(expected))


@st.composite
def random_maps(draw):
    def axis():
        steps = draw(st.lists(st.floats(1e-3, 1e3), min_size=1, max_size=9))
        start = draw(st.floats(-1e3, 1e3))
        grid = start + np.cumsum([0.0, *steps])
        return grid if np.all(np.diff(grid) > 0) else np.arange(grid.size, dtype=float)
    speed, torque = axis(), axis()
    values = draw(st.lists(st.floats(-1e6, 1e6), min_size=speed.size * torque.size,
                           max_size=speed.size * torque.size))
    return Map2D(speed, torque, np.array(values).reshape(speed.size, torque.size))


@settings(max_examples=300, deadline=None)
@given(m=random_maps(), size=st.integers(1, 20), data=st.data())
def test_map_equals_scipy_on_random_grids_to_the_bit(m, size, data):
    n, t = _points(m, data, size)
    expected = scipy_ref(m, n, t)
    assert np.array_equal(_bits(m(n, t)), _bits(expected))
    assert np.array_equal(_bits([m(float(a), float(b)) for a, b in zip(n, t)]), _bits(expected))


def test_map_broadcasts_speeds_against_torques_as_before():
    m = load_maps().generator_efficiency
    speeds = np.linspace(800.0, 4000.0, 7)[:, None]
    torques = np.linspace(-10.0, 400.0, 301)[None, :] * np.linspace(0.5, 1.0, 7)[:, None]
    out = m(speeds, torques)
    assert out.shape == (7, 301)
    assert np.array_equal(_bits(out), _bits(scipy_ref(m, speeds, torques)))
    assert m(np.float64(1500.0), 100.0).shape == () and m(np.array(1500.0), np.array(100.0)).shape == ()


def test_map_sum_starts_at_plus_zero_as_scipy():
    m = Map2D(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.full((2, 2), -0.0))
    assert np.signbit(scipy_ref(m, 0.5, 0.5)) == np.signbit(m(0.5, 0.5)) == np.signbit(m(np.array([0.5]), 0.5))[0]


def test_map_refuses_nan_as_scipy_did():
    m = load_maps().engine_fuel_gps
    for n, t in ((float("nan"), 10.0), (np.array([1500.0, np.nan]), 10.0), (1500.0, np.array([np.nan]))):
        with pytest.raises(ValueError):
            scipy_ref(m, n, t)
        with pytest.raises(ValueError, match="NaN"):
            m(n, t)


@pytest.mark.parametrize("speed, torque, values", [
    ([0.0], [0.0, 1.0], [[1.0, 2.0]]),
    ([1.0, 0.0], [0.0, 1.0], [[1.0, 2.0], [3.0, 4.0]]),
    ([0.0, 1.0], [0.0, 1.0], [[1.0, 2.0, 3.0], [3.0, 4.0, 5.0]]),
])
def test_map_refuses_a_grid_it_cannot_interpolate(speed, torque, values):
    with pytest.raises(InputError):
        Map2D(np.array(speed), np.array(torque), np.array(values))
