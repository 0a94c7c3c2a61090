"""The planner with the jerk limit off is time-optimal: within 1 % of TOPP-RA on every shared path."""

from __future__ import annotations

import numpy as np
import pytest
from planning_checks import load_xy, real_paths

from tracked_ems.planning.curvature import path_geometry
from tracked_ems.planning.params import load_planner_params

toppra = pytest.importorskip("toppra")
from tracked_ems.benchmarks.planner import compare_with_toppra, toppra_traversal_time_s  # noqa: E402


def test_toppra_wrapper_on_a_straight_trapezoid() -> None:
    # Rest to rest over 100 m, v <= 8, a = 1, d = 1.6: 8 s + 5 s + 48 m / 8 m/s = 19 s.
    s = np.linspace(0.0, 100.0, 201)
    v_limit = np.full_like(s, 8.0)
    v_limit[-1] = 0.0
    time_s, speed = toppra_traversal_time_s(s, v_limit, 1.0, 1.6)
    assert time_s == pytest.approx(19.0, rel=1e-4)
    assert speed.max() == pytest.approx(8.0, rel=1e-6)


@pytest.mark.parametrize("path", real_paths(), ids=lambda p: p.stem)
def test_planner_matches_toppra_within_one_percent(path: object) -> None:
    params = load_planner_params()
    x, y = load_xy(path)  # type: ignore[arg-type]
    g = path_geometry(x, y, noise_m=params.path_noise_m)
    result = compare_with_toppra(g.s_m, g.curvature_1pm, params)
    assert result["ratio"] == pytest.approx(1.0, abs=0.01)
    assert result["ratio"] >= 1.0 - 1e-6  # nothing beats the time-optimal reference
