"""path_geometry: arc length and curvature of circles and lines, noise, loops, duplicates, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from planning_checks import load_xy, real_paths

from tracked_ems.planning.curvature import arc_length_on_path_m, local_path_geometry, path_geometry


def circle(radius: float, spacing: float, noise: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    n = int(round(2 * np.pi * radius / spacing))
    theta = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    rng = np.random.default_rng(seed)
    return (radius * np.cos(theta) + noise * rng.standard_normal(n),
            radius * np.sin(theta) + noise * rng.standard_normal(n))


@pytest.mark.parametrize(("radius", "spacing"), [(1.0, 0.05), (10.0, 0.5), (50.0, 5.0)])
def test_circle_curvature_and_length(radius: float, spacing: float) -> None:
    g = path_geometry(*circle(radius, spacing), noise_m=0.0)
    assert g.closed
    assert g.length_m == pytest.approx(2 * np.pi * radius, rel=1e-3)
    np.testing.assert_allclose(g.curvature_1pm, 1.0 / radius, rtol=0.01)  # counter-clockwise: positive


def test_tight_turn_of_one_per_metre_survives_smoothing() -> None:
    g = path_geometry(*circle(1.0, 0.05), noise_m=0.002)
    np.testing.assert_allclose(g.curvature_1pm, 1.0, rtol=0.05)


def test_noisy_points_do_not_dominate_the_curvature() -> None:
    radius, noise = 50.0, 0.3
    x, y = circle(radius, 5.0, noise=noise, seed=3)
    raw = _three_point_curvature(x, y)
    g = path_geometry(x, y, noise_m=noise)
    smooth_err = np.sqrt(np.mean((g.curvature_1pm * radius - 1.0) ** 2))
    raw_err = np.sqrt(np.mean((raw * radius - 1.0) ** 2))
    assert smooth_err < 0.1 and smooth_err < raw_err / 3


def _three_point_curvature(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    p0 = np.stack([np.roll(x, 1), np.roll(y, 1)])
    p1 = np.stack([x, y])
    p2 = np.stack([np.roll(x, -1), np.roll(y, -1)])
    a, b, c = (np.linalg.norm(p1 - p0, axis=0), np.linalg.norm(p2 - p1, axis=0), np.linalg.norm(p2 - p0, axis=0))
    cross = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0])
    return 2 * cross / (a * b * c)


def test_straight_line_has_zero_curvature_and_exact_length() -> None:
    x = np.array([0.0, 3.0, 7.0, 10.0])
    g = path_geometry(x, 2.0 * x)
    assert not g.closed
    np.testing.assert_allclose(g.s_m, np.sqrt(5.0) * x, atol=1e-9)
    np.testing.assert_allclose(g.curvature_1pm, 0.0, atol=1e-9)
    np.testing.assert_allclose(g.heading_rad, np.arctan2(2.0, 1.0), atol=1e-9)


def test_duplicates_and_short_segments_are_merged() -> None:
    x = np.array([0.0, 1.0, 1.0, 1.001, 2.0, 3.0])
    g = path_geometry(x, np.zeros_like(x), min_segment_m=0.01)
    np.testing.assert_array_equal(g.input_index, [0, 1, 4, 5])
    np.testing.assert_allclose(g.s_m, [0.0, 1.0, 2.0, 3.0], atol=1e-9)
    # Per-input-point values map onto kept points (merged: the smallest).
    np.testing.assert_allclose(g.per_point([9.0, 5.0, 3.0, 4.0, 2.0, 1.0]), [9.0, 3.0, 2.0, 1.0])
    with pytest.raises(ValueError, match="one value per input"):
        g.per_point([1.0, 2.0])


def test_closed_loop_repeating_its_first_point_drops_it() -> None:
    x, y = circle(10.0, 1.0)
    g = path_geometry(np.append(x, x[0]), np.append(y, y[0]), noise_m=0.0)
    assert g.closed and g.n_points == x.size
    assert g.length_m == pytest.approx(2 * np.pi * 10.0, rel=1e-3)


def test_closed_can_be_forced_off() -> None:
    x, y = circle(10.0, 1.0)
    g = path_geometry(x, y, closed=False)
    assert not g.closed and g.length_m == pytest.approx(g.s_m[-1])


@pytest.mark.parametrize(
    ("x", "y", "match"),
    [
        ([0.0], [0.0], "at least 2"),
        ([1.0, 1.0, 1.0], [2.0, 2.0, 2.0], "distinct"),
        ([0.0, np.nan, 2.0], [0.0, 0.0, 0.0], "NaN"),
        ([0.0, 1.0], [0.0, np.inf], "NaN"),
        ([0.0, 1.0, 2.0], [0.0, 1.0], "equal length"),
    ],
)
def test_bad_paths_raise(x: list[float], y: list[float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        path_geometry(x, y)


@pytest.mark.parametrize("path", real_paths(), ids=lambda p: p.stem)
def test_real_tracks_are_closed_loops_with_plausible_curvature(path: object) -> None:
    x, y = load_xy(path)  # type: ignore[arg-type]
    g = path_geometry(x, y, noise_m=0.05)
    assert g.closed
    polyline = np.sum(np.hypot(np.diff(np.append(x, x[0])), np.diff(np.append(y, y[0]))))
    assert g.length_m == pytest.approx(polyline, rel=0.005)
    # Race tracks: tightest corners ~10 m radius; point noise would show as |kappa| >> 0.2.
    assert 0.02 < np.abs(g.curvature_1pm).max() < 0.2
    # The heading turns once around (Suzuka, a figure of eight, not at all): kappa integrates to that.
    closed_s = np.append(g.s_m, g.length_m)
    total = np.trapezoid(np.append(g.curvature_1pm, g.curvature_1pm[0]), closed_s)
    turns = 0 if "suzuka" in str(path) else 1
    assert abs(total) == pytest.approx(2 * np.pi * turns, abs=0.1)


def test_geometry_from_attributes_is_taken_as_sent():
    x, y = np.array([0.0, 1.0, 2.0]), np.zeros(3)
    g = local_path_geometry(x, y, 0.05, 0.01, s_m=[100.0, 101.0, 102.5], curvature_1pm=[0.0, 0.1, 0.2])
    assert g.s_m.tolist() == [100.0, 101.0, 102.5] and g.curvature_1pm.tolist() == [0.0, 0.1, 0.2]
    assert g.length_m == 2.5 and not g.closed
    smoothed = local_path_geometry(x, y, 0.0, 0.01)
    assert smoothed.s_m == pytest.approx([0.0, 1.0, 2.0]) and smoothed.curvature_1pm == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="3 points but 2 arc lengths"):
        local_path_geometry(x, y, 0.05, 0.01, s_m=[0.0, 1.0], curvature_1pm=[0.0, 0.0])


def test_arc_length_on_path_by_hand():
    px, py, ps = np.array([0.0, 10.0, 10.0]), np.array([0.0, 0.0, 10.0]), np.array([0.0, 10.0, 20.0])
    assert arc_length_on_path_m(4.0, 0.3, px, py, ps) == pytest.approx(4.0)
    assert arc_length_on_path_m(10.2, 6.0, px, py, ps) == pytest.approx(16.0)
    assert arc_length_on_path_m(10.0, 13.0, px, py, ps) == pytest.approx(23.0)  # past the end: extended
    assert arc_length_on_path_m(-3.0, 0.0, px, py, ps) == pytest.approx(0.0)  # before the start: clamped


def test_arc_length_search_near_the_last_position_on_a_path_that_comes_back():
    # out along y = 0 and back along y = 0.5: the nearest point overall would be on the way back
    px, py = np.array([0.0, 100.0, 100.0, 0.0]), np.array([0.0, 0.0, 0.5, 0.5])
    ps = np.array([0.0, 100.0, 100.5, 200.5])
    assert arc_length_on_path_m(30.0, 0.4, px, py, ps) == pytest.approx(170.5)
    assert arc_length_on_path_m(30.0, 0.4, px, py, ps, near_s_m=28.0) == pytest.approx(30.0)
