"""A whole-path plan's points: one lap of a closed loop, stops as speed caps of 0."""

from __future__ import annotations

import numpy as np

from tracked_ems.planning import load_planner_params, path_geometry
from tracked_ems.planning.whole_path import plan_whole_path, whole_path


def circle(n: int = 80, radius_m: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    u = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return radius_m * np.cos(u), radius_m * np.sin(u)


def test_a_closed_loop_is_closed_back_to_its_first_point() -> None:
    x, y = circle()
    geometry = path_geometry(x, y)
    assert geometry.closed
    path = whole_path(geometry, 10.0)
    assert path.s_m.size == geometry.n_points + 1 and path.s_m[-1] == geometry.length_m
    assert path.x_m[-1] == path.x_m[0] and path.curvature_1pm[-1] == path.curvature_1pm[0]
    assert path.v_cap_mps is None  # no caps, no stops
    profile = plan_whole_path(path, load_planner_params())
    assert profile.v_mps[-1] > 0.0  # a lap ends free
    assert plan_whole_path(path, load_planner_params(), stop_at_end=True).v_mps[-1] == 0.0


def test_stops_become_zero_caps_except_at_the_start() -> None:
    x, y = circle()
    dwell = np.zeros(x.size)
    dwell[0], dwell[20] = 10.0, 30.0
    cap = np.full(x.size, 25.0)
    geometry = path_geometry(x, y)
    path = whole_path(geometry, 12.0, cap, dwell)
    assert path.v_cap_mps is not None
    assert path.v_cap_mps[0] == 12.0  # the plan starts at the first point: its stop is no cap
    assert path.v_cap_mps[-1] == 0.0  # ... and comes back to it after one lap
    stop_index = int(np.flatnonzero(geometry.input_index == 20)[0])
    assert path.v_cap_mps[stop_index] == 0.0
    others = np.delete(path.v_cap_mps, [0, stop_index, path.v_cap_mps.size - 1])
    assert np.all(others == 12.0)  # per-point caps within the global limit
    profile = plan_whole_path(path, load_planner_params())
    assert profile.v_mps[stop_index] == 0.0


def test_an_open_path_without_stops_keeps_its_caps_and_ends_standing() -> None:
    x = np.linspace(0.0, 500.0, 101)
    y = np.zeros_like(x)
    geometry = path_geometry(x, y)
    path = whole_path(geometry, 12.0, np.full(x.size, 8.0))
    assert path.v_cap_mps is not None and np.all(path.v_cap_mps == 8.0)
    assert path.s_m.size == geometry.n_points
    assert plan_whole_path(path, load_planner_params()).v_mps[-1] == 0.0
