"""planning.route.route_arc_length_m: the vehicle's arc length on its mission route from a position:
nearest point, monotone, the lap kept on a route that passes a place twice, clamped to the route."""

from __future__ import annotations

import numpy as np
import pytest

from tracked_ems.errors import InputError
from tracked_ems.planning.route import Route, route_arc_length_m


def square_laps(laps: int, side_m: float = 100.0, step_m: float = 5.0) -> Route:
    """Laps of a square loop, its corner points repeated each lap (as a route over laps holds them)."""
    t = np.arange(0.0, 4.0 * side_m, step_m)
    x = np.interp(t, [0, side_m, 2 * side_m, 3 * side_m, 4 * side_m], [0, side_m, side_m, 0, 0])
    y = np.interp(t, [0, side_m, 2 * side_m, 3 * side_m, 4 * side_m], [0, 0, side_m, side_m, 0])
    x, y = np.append(np.tile(x, laps), 0.0), np.append(np.tile(y, laps), 0.0)
    s = step_m * np.arange(x.size)
    return Route("square", s, np.zeros(s.size), np.zeros(s.size), x_m=x, y_m=y)


def test_nearest_point_of_the_polyline() -> None:
    route = square_laps(1)
    assert route_arc_length_m(route, 42.0, 0.3) == pytest.approx(42.0)
    assert route_arc_length_m(route, 100.4, 30.0) == pytest.approx(130.0)


def test_laps_follow_the_last_position() -> None:
    """The same place is 400 m further on the second lap; searched from there, it stays there."""
    route = square_laps(2)
    assert route_arc_length_m(route, 10.0, 0.0) == pytest.approx(10.0)  # no history: the first pass
    s = 0.0
    for k in range(1, 100):  # drive 1.5 laps, 6 m per step
        d = (6.0 * k) % 400.0
        x, y = np.interp(d, [0, 100, 200, 300, 400], [0, 100, 100, 0, 0]), np.interp(
            d, [0, 100, 200, 300, 400], [0, 0, 100, 100, 0])
        s = route_arc_length_m(route, float(x), float(y), s)
        assert s == pytest.approx(6.0 * k, abs=1e-6)


def test_progress_never_goes_back_and_stays_on_the_route() -> None:
    route = square_laps(1)
    assert route_arc_length_m(route, 40.0, 0.0, near_s_m=50.0) == 50.0  # reversing a little: held
    assert route_arc_length_m(route, -30.0, 0.0) == 0.0
    assert route_arc_length_m(route, 0.0, -0.1, near_s_m=395.0) == pytest.approx(400.0)  # the end, not the start


def test_a_route_without_positions_or_a_nan_position_is_refused() -> None:
    route = Route("r", np.array([0.0, 1.0]), np.zeros(2), np.zeros(2))
    with pytest.raises(InputError, match="no positions"):
        route_arc_length_m(route, 0.0, 0.0)
    with pytest.raises(InputError, match="finite"):
        route_arc_length_m(square_laps(1), float("nan"), 0.0)
    with pytest.raises(InputError, match="x_m and y_m"):
        Route("r", np.array([0.0, 1.0]), np.zeros(2), np.zeros(2), x_m=np.zeros(2))
