from pathlib import Path

import numpy as np
import pytest

from tracked_ems.prediction.dataset import (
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


def test_variants_reverse_add_grade_and_stops() -> None:
    scenario, params = loop(), DatasetParams()
    backwards = vary_scenario(scenario, 1, params, 1)  # odd: reversed, hilly
    np.testing.assert_array_equal(backwards.x_m, scenario.x_m[::-1])
    assert np.std(backwards.grade_rad) == pytest.approx(params.grade_std_rad, rel=1e-6)
    flat_with_stops = vary_scenario(scenario, 3, replace_stops(params), 1)  # 3: reversed, flat, stops
    assert np.all(flat_with_stops.grade_rad == 0.0)
    assert np.count_nonzero(flat_with_stops.stop_s) > 0
    assert np.all((flat_with_stops.stop_s == 0) | (flat_with_stops.stop_s >= params.dwell_min_s))


def replace_stops(params: DatasetParams) -> DatasetParams:
    from dataclasses import replace

    return replace(params, stops_per_km=20.0)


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
