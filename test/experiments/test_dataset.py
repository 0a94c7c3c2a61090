from pathlib import Path

import numpy as np
import pytest

from tracked_ems.experiments.dataset import (
    DatasetParams,
    cached_drive_windows,
    cycle_windows,
    path_file,
    variant_seed,
    vary_scenario,
)
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.sim.scenario import PathScenario

PARAMS = PredictorParams()
SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"
needs_data = pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/data not present")


def loop(n: int = 120, radius_m: float = 80.0) -> PathScenario:
    phi = 2.0 * np.pi * np.arange(n) / n
    zeros = np.zeros(n)
    return PathScenario(
        "loop", radius_m * np.cos(phi), radius_m * np.sin(phi), zeros, None, None, zeros, "test"
    )


def test_variant_seed_is_stable() -> None:
    assert variant_seed("a", 1, 0) == variant_seed("a", 1, 0)
    assert variant_seed("a", 1, 0) != variant_seed("a", 2, 0)


def test_variant_zero_is_the_scenario_as_given() -> None:
    scenario = loop()
    assert vary_scenario(scenario, 0, DatasetParams(), 1) is scenario


def test_variants_cover_reversal_grade_stops_and_speed_zones() -> None:
    scenario, params = loop(), DatasetParams()
    variants = [vary_scenario(scenario, v, params, variant_seed("loop", v, 0)) for v in range(1, 13)]
    reversed_ = [v for v in variants if np.array_equal(v.x_m, scenario.x_m[::-1])]
    hilly = [v for v in variants if np.std(v.grade_rad) > 0.0]
    stops = [v for v in variants if np.count_nonzero(v.stop_s) > 0]
    zones = [v for v in variants if v.v_max_mps is not None and v.v_max_mps.min() < 100.0]
    assert reversed_ and hilly and stops and zones
    assert len(reversed_) < len(variants) and len(hilly) < len(variants)
    for v in hilly:
        assert np.std(v.grade_rad) <= params.grade_std_max_rad + 1e-9
    for v in stops:
        assert np.all((v.stop_s == 0) | ((v.stop_s >= params.dwell_min_s) & (v.stop_s <= params.dwell_max_s)))
    for v in zones:
        assert v.v_max_mps is not None
        limited = v.v_max_mps[v.v_max_mps < 100.0]
        assert limited.min() >= params.zone_speed_min_mps and limited.max() <= params.zone_speed_max_mps


def test_variants_are_reproducible() -> None:
    a = vary_scenario(loop(), 5, DatasetParams(), 123)
    b = vary_scenario(loop(), 5, DatasetParams(), 123)
    np.testing.assert_array_equal(a.grade_rad, b.grade_rad)
    np.testing.assert_array_equal(a.stop_s, b.stop_s)


def write_loop(path: Path) -> Path:
    s = loop()
    path.write_text("x_m,y_m\n" + "".join(f"{x:.4f},{y:.4f}\n" for x, y in zip(s.x_m, s.y_m)))
    return path


def test_drive_windows_are_cached_and_rebuilt_on_change(tmp_path: Path) -> None:
    file = write_loop(tmp_path / "loop.csv")
    cache = tmp_path / "cache"
    first = cached_drive_windows([file], 1, DatasetParams(), PARAMS, cache)
    assert first.plan_mps is not None and first.n_windows > 50
    assert set(first.group) == {"loop"}
    assert len(list(cache.glob("*.npz"))) == 1
    again = cached_drive_windows([file], 1, DatasetParams(), PARAMS, cache)
    np.testing.assert_array_equal(again.history_mps, first.history_mps)
    noisier = cached_drive_windows([file], 1, DatasetParams(speed_noise_mps=0.2), PARAMS, cache)
    assert len(list(cache.glob("*.npz"))) == 2
    np.testing.assert_array_equal(noisier.target_mps, first.target_mps)  # same drive, noisier history
    assert not np.array_equal(noisier.history_mps, first.history_mps)


def test_missing_path_file_is_a_value_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not found"):
        cached_drive_windows([tmp_path / "nope.csv"], 1, DatasetParams(), PARAMS, tmp_path)


@needs_data
def test_cycle_windows_scaled_into_the_speed_range() -> None:
    windows = cycle_windows(SHARED / "cycles" / "fs_us06.csv", PARAMS)
    assert windows is not None and windows.plan_mps is None
    assert windows.target_mps.max() == pytest.approx(PARAMS.v_max_mps, abs=0.05)


@needs_data
def test_cmap_log_is_split_at_its_gaps() -> None:
    windows = cycle_windows(SHARED / "cycles" / "fs_cmap_4107032_1_20070521.csv", PARAMS)
    assert windows is not None and windows.n_windows > 1000


@needs_data
def test_default_splits_use_different_tracks() -> None:
    params = DatasetParams()
    splits = [set(params.train_paths), set(params.validation_paths), set(params.test_paths)]
    assert not (splits[0] & splits[1] or splits[0] & splits[2] or splits[1] & splits[2])
    for name in set().union(*splits):
        assert path_file(name).is_file()
