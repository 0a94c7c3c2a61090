"""ems.route_tracker.RouteTracker: the energy planner's view of the vehicle on the route: arc length
from the position, and the ground-resistance mean as the EMS controller keeps it from the same inputs."""

from __future__ import annotations

import numpy as np
import pytest

from tracked_ems.ems.forecast import GroundResistance
from tracked_ems.ems.route_tracker import RouteTracker
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.model.vehicle import step_demand_w
from tracked_ems.planning.route import Route


def straight(route_id: str = "line", grade_rad: float = 0.0) -> Route:
    s = np.linspace(0.0, 1000.0, 201)
    return Route(route_id, s, np.zeros(s.size), np.full(s.size, grade_rad), x_m=s.copy(), y_m=np.zeros(s.size))


def test_ground_resistance_follows_the_bus_power_less_the_grade() -> None:
    """On a 0.03 rad climb with true f = 0.1, the bus power of each step (eq. 13) makes the estimate of
    f + sin(grade) = 0.1 + sin(0.03); the route's grade is taken off, the mean moves towards 0.1 as
    GroundResistance does; the state of an instant carries the mean from before it."""
    vehicle = load_powertrain().params.vehicle
    route = straight(grade_rad=0.03)
    tracker = RouteTracker(vehicle, 1.0)
    reference = GroundResistance(vehicle.rolling_resistance)
    v = 5.0
    for k in range(30):
        p_bus = float(step_demand_w(np.array([v]), np.array([v]), 1.0, np.array([0.03]), np.zeros(1), 0.1, vehicle)[0])
        state = tracker.observe(route, float(k), v * k, 0.0, v, 0.0, 0.7, p_bus if k else None, 0.0)
        assert state.ground_resistance == pytest.approx(reference.value)
        assert state.s_m == pytest.approx(v * k)
        if k:
            reference.update(0.1 + np.sin(0.03), 0.03, 1.0)
    assert tracker.ground.value == pytest.approx(reference.value)
    assert vehicle.rolling_resistance < tracker.ground.value < 0.1


def test_no_estimate_across_a_gap_or_without_bus_power() -> None:
    vehicle = load_powertrain().params.vehicle
    tracker = RouteTracker(vehicle, 1.0)
    route = straight()
    tracker.observe(route, 0.0, 0.0, 0.0, 5.0, 0.0, 0.7, None, 0.0)
    tracker.observe(route, 2.0, 10.0, 0.0, 5.0, 0.0, 0.7, 50_000.0, 0.0)  # 2 s later: not consecutive
    tracker.observe(route, 3.0, 15.0, 0.0, 5.0, 0.0, 0.7, None, 0.0)  # no bus power
    assert tracker.ground.value == vehicle.rolling_resistance


def test_a_new_route_is_searched_from_scratch() -> None:
    tracker = RouteTracker(load_powertrain().params.vehicle, 1.0)
    assert tracker.observe(straight("a"), 0.0, 500.0, 0.0, 5.0, 0.0, 0.7, None, 0.0).s_m == pytest.approx(500.0)
    assert tracker.observe(straight("a"), 1.0, 100.0, 0.0, 5.0, 0.0, 0.7, None, 0.0).s_m == pytest.approx(500.0)
    assert tracker.observe(straight("b"), 2.0, 100.0, 0.0, 5.0, 0.0, 0.7, None, 0.0).s_m == pytest.approx(100.0)
