import numpy as np
import pytest

from tracked_ems.ems.forecast import RoadEstimate, RoadPreview, demand_forecast_w, estimate_road
from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.model.vehicle import step_demand_w

VP = load_powertrain().params.vehicle


def test_estimate_inverts_eq13_over_a_step():
    grade, rolling, kappa = 0.04, 0.07, 0.05
    p = float(step_demand_w(5.0, 5.2, 1.0, grade, kappa, rolling, VP))
    est = estimate_road(p, 5.0, 5.2, 1.0, 5.1 * kappa, VP, RoadEstimate(0.06))
    assert est.resistance_coefficient == pytest.approx(rolling + np.sin(grade), rel=1e-9)
    assert est.curvature_1pm == pytest.approx(kappa)
    regen = float(step_demand_w(6.0, 4.5, 1.0, -0.05, 0.0, 0.06, VP))
    assert estimate_road(regen, 6.0, 4.5, 1.0, 0.0, VP, RoadEstimate(0.06)).resistance_coefficient == pytest.approx(
        0.06 + np.sin(-0.05), rel=1e-9)


def test_estimate_keeps_the_previous_value_where_unobservable():
    previous = RoadEstimate(0.08, 0.01)
    assert estimate_road(5000.0, 0.1, 0.2, 1.0, 0.0, VP, previous) == previous  # standstill
    assert estimate_road(VP.motor_power_max_w, 5.0, 6.0, 1.0, 0.0, VP, previous) == previous  # motor limit
    assert estimate_road(float("nan"), 5.0, 6.0, 1.0, 0.0, VP, previous) == previous


def test_forecast_is_eq13_over_consecutive_speed_pairs():
    road = RoadEstimate(0.07, 0.02)
    got = demand_forecast_w(3.0, [4.0, 5.0, 5.0], 1.0, road, VP)
    want = step_demand_w(np.array([3.0, 4.0, 5.0]), np.array([4.0, 5.0, 5.0]), 1.0, 0.0, 0.02, 0.07, VP)
    np.testing.assert_allclose(got, want)


def test_preview_uses_the_grade_ahead():
    s = np.array([0.0, 20.0, 21.0, 200.0])
    preview = RoadPreview(s, np.array([0.0, 0.0, 0.1, 0.1]), np.zeros(4))
    road = RoadEstimate(0.06)  # measured on flat ground: f = 0.06
    got = demand_forecast_w(5.0, [5.0] * 6, 1.0, road, VP, preview, s_now_m=0.0)
    flat = step_demand_w(5.0, 5.0, 1.0, 0.0, 0.0, 0.06, VP)
    climb = step_demand_w(5.0, 5.0, 1.0, 0.1, 0.0, 0.06, VP)
    assert got[0] == pytest.approx(flat)  # 0-5 m
    assert got[-1] == pytest.approx(climb)  # 25-30 m: on the climb
    with pytest.raises(ValueError, match="increasing"):
        RoadPreview(np.array([0.0, 0.0]), np.zeros(2), np.zeros(2))


def test_step_distance_is_the_trapezoid_of_the_end_speeds() -> None:
    from tracked_ems.ems.forecast import step_distance_m

    assert step_distance_m(2.0, 4.0, 1.5) == 4.5  # (2 + 4) / 2 * 1.5
