"""Path geometry at a reversal (a zero-width U-turn) and on long dense paths (issue 15, defects 6-7)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import tracked_ems.planning.curvature as curvature
from tracked_ems.planning import load_planner_params, path_geometry
from tracked_ems.planning.whole_path import plan_whole_path, whole_path
from tracked_ems.tables import read_table

# ../shared/data next to the checkout (a worktree sits one level deeper than the main checkout)
PATHS = next(p / "shared" / "data" / "paths" for p in Path(__file__).resolve().parents
             if (p / "shared" / "data" / "paths").is_dir())
PARAMS = load_planner_params()


def track(name: str = "tumftm_suzuka_centerline") -> tuple[np.ndarray, np.ndarray]:
    table = read_table(PATHS / f"{name}.csv")
    return table["x_m"], table["y_m"]


def planned_speed_at(geometry, s_m: float) -> tuple[float, float]:
    profile = plan_whole_path(whole_path(geometry, PARAMS.v_max_mps), PARAMS)
    return float(np.interp(s_m, profile.s_m, profile.v_mps)), float(profile.v_mps.max())


def curve_floor_mps() -> float:
    """The slowest eq. (1) ever asks for a turn: the curve floor, here ~0.56 m/s at a pivot."""
    return float(np.sqrt(PARAMS.a_lat_max_mps2 * curvature._CUSP_TURN_M / np.pi))


@pytest.mark.parametrize("closed", [None, False])
def test_out_and_back_line_slows_at_the_turn(closed: bool | None) -> None:
    x = np.concatenate([np.arange(0.0, 101.0, 2.0), np.arange(98.0, -1.0, -2.0)])
    g = path_geometry(x, np.zeros_like(x), closed=closed, noise_m=0.05)
    assert g.length_m == pytest.approx(200.0, rel=1e-9) and np.all(np.diff(g.s_m) > 0.0)
    at = int(np.flatnonzero(np.isclose(g.s_m, 100.0))[0])
    assert abs(g.curvature_1pm[at]) >= np.pi / 0.5 - 1e-9  # a pivot: 180 deg within 0.5 m
    v_turn, v_top = planned_speed_at(g, 100.0)
    assert v_top == pytest.approx(PARAMS.v_max_mps) and v_turn <= curve_floor_mps() + 1e-6
    if g.closed:  # auto-detected loop: its start is a reversal too
        assert abs(g.curvature_1pm[0]) >= np.pi / 0.5 - 1e-9


def test_real_track_segment_reversed_onto_itself() -> None:
    x, y = track()
    xs, ys = x[:200], y[:200]
    out_back = path_geometry(np.concatenate([xs, xs[-2::-1]]), np.concatenate([ys, ys[-2::-1]]), closed=False,
                             noise_m=PARAMS.path_noise_m)
    one_way = path_geometry(xs, ys, closed=False, noise_m=PARAMS.path_noise_m)
    s_turn = float(out_back.s_m[199])
    assert s_turn == pytest.approx(one_way.length_m, rel=1e-12)
    assert out_back.length_m == pytest.approx(2.0 * one_way.length_m, rel=1e-4)  # back: fitted reversed
    # away from the reversal the stretch is smoothed exactly as on its own
    np.testing.assert_array_equal(out_back.curvature_1pm[:199], one_way.curvature_1pm[:199])
    v_turn, v_top = planned_speed_at(out_back, s_turn)
    assert v_turn <= curve_floor_mps() + 1e-6 and v_top > 5.0 * v_turn


@pytest.mark.parametrize("name", ["tumftm_suzuka_centerline", "tumftm_norisring_centerline",
                                  "tumftm_brandshatch_centerline"])
@pytest.mark.parametrize("noise_m", [0.0, 0.05, 0.5])
def test_real_tracks_have_no_reversal(name: str, noise_m: float) -> None:
    x, y = track(name)
    assert curvature._cusp_indices(x, y, True, noise_m).size == 0
    assert curvature._cusp_indices(x, y, False, noise_m).size == 0


def noisy_resampled(n: int, spacing_m: float = 0.1, noise_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """A real track centre line resampled to ``spacing_m`` (laps unrolled, an open path) plus noise."""
    x, y = track()
    x, y = np.append(x, x[0]), np.append(y, y[0])
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))))
    at = (np.arange(n) * spacing_m) % s[-1]
    rng = np.random.default_rng(0)
    return np.interp(at, s, x) + rng.normal(0.0, noise_m, n), np.interp(at, s, y) + rng.normal(0.0, noise_m, n)


def test_windowed_smoothing_is_as_good_as_one_fit() -> None:
    """Against the track's own (interpolated, noise-free) curvature, the windows do as well as one fit."""
    x, y = noisy_resampled(12_000)
    windowed = path_geometry(x, y, closed=False, noise_m=0.05)
    try:
        curvature._WINDOW_POINTS = 10**9
        whole = path_geometry(x, y, closed=False, noise_m=0.05)
    finally:
        curvature._WINDOW_POINTS = 4000
    truth = path_geometry(*track(), noise_m=0.0)
    assert windowed.n_points == whole.n_points
    assert windowed.length_m == pytest.approx(whole.length_m, rel=1e-3)

    def error(g) -> np.ndarray:
        kappa = np.interp(g.s_m, truth.s_m, truth.curvature_1pm)  # noise adds ~0.1 % to s: fine here
        return np.abs(g.curvature_1pm - kappa)[100:-100]

    err_w, err_1 = error(windowed), error(whole)
    assert np.median(err_w) <= 1.25 * np.median(err_1) + 1e-3
    assert np.percentile(err_w, 99) <= 1.25 * np.percentile(err_1, 99) + 1e-3


def test_ten_km_of_noisy_points_plans_in_seconds() -> None:
    x, y = noisy_resampled(100_000)
    started = time.perf_counter()
    g = path_geometry(x, y, noise_m=PARAMS.path_noise_m, min_segment_m=PARAMS.min_segment_m)
    profile = plan_whole_path(whole_path(g, PARAMS.v_max_mps), PARAMS)
    wall = time.perf_counter() - started
    assert g.length_m > 9_000.0 and profile.converged
    assert wall < 15.0, f"1e5 points took {wall:.1f} s"  # ~3 s here; the single fit grew as n^1.5


def test_geometry_time_grows_linearly() -> None:
    times = []
    for n in (10_000, 40_000):
        x, y = noisy_resampled(n)
        started = time.perf_counter()
        path_geometry(x, y, closed=False, noise_m=0.05)
        times.append(time.perf_counter() - started)
    assert times[1] < 8.0 * times[0] + 0.5  # 4x the points: linear ~4x (the single fit was ~7x)


def test_more_points_than_the_bound_is_one_line() -> None:
    n = curvature.MAX_PATH_POINTS + 1
    x = np.arange(n, dtype=float)
    with pytest.raises(curvature.InputError, match=f"path: {n} points, more than {n - 1}"):
        path_geometry(x, np.zeros(n))
    with pytest.raises(curvature.InputError, match="more than"):
        curvature.local_path_geometry(x, np.zeros(n), 0.05, 0.01, x, np.zeros(n))
