import numpy as np
import pytest

from tracked_ems.model.genset import engine_torque_nm, generator_power_w
from tracked_ems.model.powertrain import load_powertrain

PT = load_powertrain()
GS = PT.genset


def test_eq15_generator_power_and_torque_balance_by_hand():
    assert generator_power_w(2000.0, 100.0, 0.9) == pytest.approx(18849.55592153876, rel=1e-12)
    assert engine_torque_nm(100.0, 300.0, 0.8) == pytest.approx(125.13274122871834, rel=1e-12)


def test_eq16_fuel_lookup_at_grid_point_and_between():
    fuel = PT.maps.engine_fuel_gps
    i, j = 3, 10
    assert GS.fuel_rate_gps(fuel.speed_rpm[i], fuel.torque_nm[j]) == pytest.approx(fuel.values[i, j])
    mid = GS.fuel_rate_gps(0.5 * (fuel.speed_rpm[i] + fuel.speed_rpm[i + 1]),
                           0.5 * (fuel.torque_nm[j] + fuel.torque_nm[j + 1]))
    assert mid == pytest.approx(fuel.values[i:i + 2, j:j + 2].mean())


def test_lookup_clamps_instead_of_extrapolating():
    fuel = PT.maps.engine_fuel_gps
    assert GS.fuel_rate_gps(10000.0, 1000.0) == pytest.approx(fuel.values[-1, -1])


def test_torque_for_power_inverts_eq15():
    speeds = np.array([1800.0, 2400.0, 3000.0])
    powers = np.array([5e3, 30e3, 55e3])
    torque = GS.generator_torque_for_power_nm(speeds, powers)
    assert np.isinf(torque[0, 2])  # 55 kW is beyond the generator envelope at 1800 rpm
    for i, n in enumerate(speeds):
        ok = np.isfinite(torque[i])
        assert GS.electric_power_w(n, torque[i][ok]) == pytest.approx(powers[ok], rel=2e-3)


def test_operating_line_is_feasible_and_no_worse_than_any_speed():
    line = GS.operating_line
    assert np.all(line.generator_torque_nm <= GS.shaft_torque_max_nm(line.speed_rpm) + 1e-9)
    for p in (10e3, 30e3, 50e3):
        k = int(np.argmin(abs(line.power_w - p)))
        for n in (1900.0, 2500.0, 3100.0):
            t = GS.generator_torque_for_power_nm(n, line.power_w[k])[0, 0]
            if t <= GS.shaft_torque_max_nm(n):
                assert line.fuel_rate_gps[k] <= GS.fuel_rate_gps(n, t) + 1e-9


def test_step_respects_rate_limit_envelopes_and_power_cap():
    lim = PT.params.limits
    step = GS.step(1600.0, 3200.0, 400.0, 1.0)
    assert step.speed_end_rpm == pytest.approx(1600.0 + lim.engine_speed_rate_max_rpm_per_s)
    assert step.limited
    assert step.generator_torque_nm <= GS.shaft_torque_max_nm(step.speed_mean_rpm) + 1e-9
    assert step.engine_torque_nm <= PT.maps.engine_max_torque_nm(step.speed_mean_rpm) + 1e-9
    capped = GS.step(2500.0, 2500.0, 250.0, 1.0, p_gen_max_w=20000.0)
    assert capped.p_gen_w == pytest.approx(20000.0, rel=2e-3)
    assert GS.step(2500.0, 2500.0, 250.0, 1.0).p_gen_w <= GS.power_max_w + 1e-6


def test_slowing_shaft_never_needs_negative_engine_torque():
    step = GS.step(3000.0, 1500.0, 0.0, 1.0)
    assert step.engine_torque_nm == pytest.approx(0.0, abs=1e-9)
    assert step.p_gen_w > 0.0
