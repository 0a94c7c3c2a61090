import pytest

from tracked_ems.model.powertrain import load_powertrain
from tracked_ems.model.vehicle import (
    bus_power_from_wheel_w,
    demand_power_w,
    max_acceleration_mps2,
    step_demand_w,
    wheel_power_w,
)

VP = load_powertrain().params.vehicle


def test_eq13_by_hand():
    # m=9359, g=9.81, f=0.06, rho C A = 1.2258*4, mu=0.5, L=3.2; v=5 m/s, a=0.5, theta=0.05 rad, omega=0.2 rad/s
    # F = f m g + 0.5 rho C A v^2 + m a + m g sin(theta); P = F v + 0.25 mu m g omega L
    assert wheel_power_w(5.0, 0.5, 0.05, 0.2, 0.06, VP) == pytest.approx(81535.81516726987, rel=1e-12)
    assert demand_power_w(5.0, 0.5, 0.05, 0.2, 0.06, VP) == pytest.approx(93290.40636987399, rel=1e-12)


def test_eq13_drag_matches_the_papers_kmh_form():
    # paper: C A v^2 / 21.15 with v in km/h; 18 km/h = 5 m/s
    drag_paper_n = 4.0 * 18.0**2 / 21.15
    drag_si_w = wheel_power_w(5.0, 0.0, 0.0, 0.0, 0.0, VP)
    assert drag_si_w / 5.0 == pytest.approx(drag_paper_n, rel=1e-3)


def test_regeneration_multiplies_efficiency():
    assert bus_power_from_wheel_w(-20000.0, VP) == pytest.approx(-17480.0)


def test_step_demand_uses_mean_speed_and_motor_limits():
    p = step_demand_w(4.0, 5.0, 1.0, 0.0, 0.1, 0.06, VP)
    assert p == pytest.approx(demand_power_w(4.5, 1.0, 0.0, 0.45, 0.06, VP))
    assert step_demand_w(0.0, 8.0, 1.0, 0.0, 0.0, 0.06, VP) == VP.motor_power_max_w


def test_max_acceleration_respects_power_limit():
    a = max_acceleration_mps2(6.0, 1.0, 0.0, 0.0, 0.06, 50000.0, VP)
    p = step_demand_w(6.0, 6.0 + a, 1.0, 0.0, 0.0, 0.06, VP)
    assert p == pytest.approx(50000.0, rel=0.01)


def test_sustainable_speed_holds_the_motor_power_on_a_climb() -> None:
    import numpy as np

    from tracked_ems.model.vehicle import resistance_force_n, sustainable_speed_mps

    params = VP
    grade = np.array([0.0, 0.08, 0.11, 0.75])
    v = sustainable_speed_mps(grade, 0.06, 0.0, 8.0, params)
    assert v[0] == 8.0  # the flat: the speed limit
    assert 0.0 < v[2] < v[1] < 8.0  # steeper is slower
    p_wheel = params.motor_power_max_w * params.eta_motor * params.eta_transmission
    power = resistance_force_n(v[1:3], grade[1:3], 0.06, params) * v[1:3]
    np.testing.assert_allclose(power, p_wheel, rtol=1e-6)  # at the power limit exactly
    assert v[3] == 0.0  # beyond the motors' force: no steady speed
