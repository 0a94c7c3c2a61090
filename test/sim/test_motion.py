import math
from dataclasses import replace

import numpy as np
import pytest

from tracked_ems.model.params import load_powertrain_params
from tracked_ems.sim.motion import (
    DriverParams,
    build_terrain,
    load_driver_params,
    track_speed,
    traction_limit_mps2,
)

QUIET = DriverParams(
    substeps=2,
    feedforward_gain=0.0,
    integral_gain_per_s2=0.0,
    terrain_resistance_variation=0.0,
    accel_noise_mps2=0.0,
    obstacle_rate_per_km=0.0,
)
G = 9.81


def flat_terrain(params: DriverParams, length_m: float = 1000.0, grade_rad: float = 0.0, seed: int = 0):  # type: ignore[no-untyped-def]
    s = np.array([0.0, length_m])
    return build_terrain(
        s, np.full(2, grade_rad), np.full(2, 0.06), np.zeros(2), params, np.random.default_rng(seed)
    )


def test_config_file_loads() -> None:
    params = load_driver_params()
    assert params.substeps >= 1 and params.tracking_time_constant_s > 0


def test_bad_parameter_rejected() -> None:
    with pytest.raises(ValueError, match="tracking_time_constant_s"):
        DriverParams(tracking_time_constant_s=0.0)
    with pytest.raises(ValueError, match="obstacle_speed"):
        DriverParams(obstacle_speed_min_mps=5.0, obstacle_speed_max_mps=1.0)


def test_first_order_lag_by_hand() -> None:
    # Two substeps of h = 0.5 s, tau = 1.2 s, reference ramps 0 -> 1 m/s over the step:
    # v1 = 0 + 0.5 * (0.5 - 0) / 1.2 = 0.208333; v2 = v1 + 0.5 * (1.0 - v1) / 1.2 = 0.538194
    terrain = flat_terrain(QUIET)
    out = track_speed(0.0, 0.0, 0.0, 1.0, 1.0, 10.0, terrain, QUIET, G)
    v1 = 0.5 * 0.5 / 1.2
    v2 = v1 + 0.5 * (1.0 - v1) / 1.2
    assert out.v_end_mps == pytest.approx(v2)
    assert out.s_end_m == pytest.approx(0.5 * v2)  # trapezoid over the step, like the plant


def test_constant_reference_is_held_on_flat_ground() -> None:
    out = track_speed(5.0, 10.0, 0.0, 5.0, 1.0, 10.0, flat_terrain(QUIET), QUIET, G)
    assert out.v_end_mps == pytest.approx(5.0)
    assert out.s_end_m == pytest.approx(15.0)


def test_uphill_slows_the_vehicle_below_the_plan() -> None:
    params = replace(QUIET, integral_gain_per_s2=0.15, disturbance_gain=1.0)
    terrain = flat_terrain(params, grade_rad=0.05)
    v, s, integral = 5.0, 0.0, 0.0
    speeds = []
    for _ in range(60):
        out = track_speed(v, s, integral, 5.0, 1.0, 10.0, terrain, params, G)
        v, s, integral = out.v_end_mps, out.s_end_m, out.integral_mps2
        speeds.append(v)
    assert min(speeds) < 4.7  # the slope pulls the speed down first ...
    assert speeds[-1] > min(speeds)  # ... then the integral action recovers part of it
    assert integral > 0.0


def test_traction_limit_bounds_acceleration() -> None:
    out = track_speed(0.0, 0.0, 0.0, 8.0, 1.0, 0.3, flat_terrain(QUIET), QUIET, G)
    assert out.v_end_mps <= 0.3 + 1e-12


def test_traction_limit_matches_vehicle_model() -> None:
    vehicle = load_powertrain_params().vehicle
    terrain = flat_terrain(QUIET)
    a = traction_limit_mps2(5.0, 1.0, terrain, 0.0, vehicle)
    # at 5 m/s the 150 kW motors allow well under the force limit; resistances take f g = 0.59 m/s^2
    assert 0.0 < a < vehicle.motor_force_max_n / vehicle.mass_kg - 0.06 * vehicle.g_mps2 + 1e-9


def test_standing_vehicle_with_zero_plan_does_not_creep_downhill() -> None:
    terrain = flat_terrain(QUIET, grade_rad=-0.1)
    out = track_speed(0.0, 0.0, 0.0, 0.0, 1.0, 10.0, terrain, QUIET, G)
    assert out.v_end_mps == 0.0 and out.s_end_m == 0.0


def test_terrain_is_reproducible_per_seed() -> None:
    params = load_driver_params()
    a = flat_terrain(params, 5000.0, seed=4)
    b = flat_terrain(params, 5000.0, seed=4)
    c = flat_terrain(params, 5000.0, seed=5)
    np.testing.assert_array_equal(a.rolling_resistance, b.rolling_resistance)
    np.testing.assert_array_equal(a.speed_cap_mps, b.speed_cap_mps)
    assert not np.array_equal(a.rolling_resistance, c.rolling_resistance)


def test_terrain_variation_has_the_configured_spread() -> None:
    params = replace(load_driver_params(), terrain_resistance_variation=0.2, terrain_correlation_m=20.0)
    terrain = flat_terrain(params, 50000.0)
    relative = terrain.rolling_resistance / terrain.rolling_nominal - 1.0
    assert np.std(relative) == pytest.approx(0.2, rel=0.15)
    assert np.all(terrain.rolling_resistance > 0.0)


def test_obstacle_caps_speed_in_its_zone_and_approach() -> None:
    params = replace(QUIET, obstacle_rate_per_km=2.0)
    terrain = flat_terrain(params, 20000.0)
    finite = np.isfinite(terrain.speed_cap_mps)
    assert finite.any()
    assert terrain.speed_cap_mps[finite].min() >= params.obstacle_speed_min_mps - 1e-12
    # approaching a zone the cap falls no faster than the obstacle deceleration allows: d(v^2)/ds <= 2 d
    v_sq = terrain.speed_cap_mps[finite] ** 2
    steps = np.diff(v_sq)[np.diff(np.flatnonzero(finite)) == 1]
    assert np.all(-steps <= 2.0 * params.obstacle_decel_mps2 * 1.0 + 1e-9)


def test_mean_over_is_simpson() -> None:
    terrain = flat_terrain(QUIET, 100.0)
    field = np.arange(terrain.grade_rad.size, dtype=float)  # value = s on the 1 m grid
    assert terrain.mean_over(field, 10.0, 20.0) == pytest.approx(15.0)
    assert math.isfinite(terrain.mean_over(field, 0.0, 1e6))
