from dataclasses import replace

import numpy as np
import pytest

from tracked_ems.planning.params import load_planner_params
from tracked_ems.sim.drivers import PathDriver, TraceDriver, drive_scenario
from tracked_ems.sim.motion import load_driver_params
from tracked_ems.sim.scenario import PathScenario, TraceScenario

CALM = replace(
    load_driver_params(), obstacle_rate_per_km=0.0, accel_noise_mps2=0.0, terrain_resistance_variation=0.0
)
V_MAX = load_planner_params().v_max_mps


def straight(length_m: float = 600.0, stops: dict[int, float] | None = None) -> PathScenario:
    x = np.arange(0.0, length_m + 1e-9, 5.0)
    stop_s = np.zeros_like(x)
    for index, dwell in (stops or {}).items():
        stop_s[index] = dwell
    return PathScenario("straight", x, np.zeros_like(x), np.zeros_like(x), None, None, stop_s, "test")


def circle(radius_m: float = 60.0, n: int = 80) -> PathScenario:
    phi = 2.0 * np.pi * np.arange(n) / n
    zeros = np.zeros(n)
    return PathScenario(
        "circle", radius_m * np.cos(phi), radius_m * np.sin(phi), zeros, None, None, zeros, "test"
    )


def test_open_path_drive_ends_at_rest_at_the_end() -> None:
    drive = drive_scenario(straight(), seed=0, driver_params=CALM)
    n = drive.n_steps
    assert drive.t_s.shape == drive.v_mps.shape == drive.s_m.shape == (n + 1,)
    assert drive.grade_rad.shape == drive.rolling_resistance.shape == drive.yaw_rate_radps.shape == (n,)
    assert drive.plan_mps.shape == (n, 5)
    np.testing.assert_allclose(np.diff(drive.t_s), 1.0)
    assert drive.v_mps[0] == 0.0 and drive.v_mps[-1] == 0.0
    assert drive.s_m[-1] == pytest.approx(600.0, abs=CALM.stop_tolerance_m + 1.0)
    assert np.all(drive.v_mps >= 0.0) and drive.v_mps.max() <= V_MAX + 0.3
    assert np.all(drive.plan_mps >= 0.0) and drive.plan_mps.max() <= V_MAX + 1e-9
    # distance is the trapezoid of the boundary speeds (what the plant integrates)
    np.testing.assert_allclose(np.diff(drive.s_m), 0.5 * (drive.v_mps[1:] + drive.v_mps[:-1]) * drive.dt_s)


def test_actual_speed_lags_the_plan() -> None:
    drive = drive_scenario(straight(), seed=0, driver_params=CALM)
    accelerating = np.flatnonzero(drive.plan_mps[:, 0] > drive.v_mps[:-1] + 0.3)
    assert accelerating.size > 3
    assert np.all(drive.v_mps[accelerating + 1] < drive.plan_mps[accelerating, 0])


def test_default_rolling_resistance_comes_from_vehicle_config() -> None:
    params = replace(CALM, terrain_resistance_variation=0.0)
    drive = drive_scenario(straight(200.0), seed=0, driver_params=params)
    np.testing.assert_allclose(drive.rolling_resistance, 0.06)


def test_scenario_rolling_resistance_and_grade_are_used() -> None:
    base = straight(200.0)
    scenario = replace(
        base, rolling_resistance=np.full(base.n_points, 0.1), grade_rad=np.full(base.n_points, 0.02)
    )
    drive = drive_scenario(scenario, seed=0, driver_params=replace(CALM, terrain_resistance_variation=0.0))
    np.testing.assert_allclose(drive.rolling_resistance, 0.1)
    np.testing.assert_allclose(drive.grade_rad, 0.02)


def test_same_seed_same_drive_other_seed_other_drive() -> None:
    a = drive_scenario(straight(), seed=3)
    b = drive_scenario(straight(), seed=3)
    c = drive_scenario(straight(), seed=4)
    np.testing.assert_array_equal(a.v_mps, b.v_mps)
    np.testing.assert_array_equal(a.plan_mps, b.plan_mps)
    assert a.v_mps.size != c.v_mps.size or not np.array_equal(a.v_mps, c.v_mps)


def test_dwell_at_a_stop() -> None:
    drive = drive_scenario(straight(600.0, stops={60: 7.0}), seed=0, driver_params=CALM)
    standing = np.flatnonzero(drive.v_mps == 0.0)
    middle = standing[(standing > 0) & (standing < drive.n_steps)]
    assert middle.size == 8  # arrival sample + 7 s of dwell
    assert drive.s_m[middle[0]] == pytest.approx(300.0, abs=CALM.stop_tolerance_m + 1.0)
    # during the dwell the plan is zero until the dwell ends, then starts moving
    k = middle[0]
    assert np.all(drive.plan_mps[k, :5] == 0.0)
    assert drive.plan_mps[middle[-1] - 1, -1] > 0.0


def test_closed_loop_laps_and_yaw_rate() -> None:
    one = drive_scenario(circle(), seed=1, driver_params=CALM)
    two = drive_scenario(circle(), seed=1, driver_params=CALM, laps=2)
    length = 2.0 * np.pi * 60.0
    assert one.distance_m == pytest.approx(length, rel=0.01)
    assert two.distance_m == pytest.approx(2.0 * length, rel=0.01)
    np.testing.assert_allclose(np.abs(one.curvature_1pm), 1.0 / 60.0, rtol=0.02)
    v_mean = 0.5 * (one.v_mps[1:] + one.v_mps[:-1])
    np.testing.assert_allclose(one.yaw_rate_radps, v_mean * one.curvature_1pm)


def test_laps_on_an_open_path_rejected() -> None:
    with pytest.raises(ValueError, match="closed"):
        drive_scenario(straight(), laps=2)


def test_step_is_a_pure_function_of_state_and_plan() -> None:
    driver = PathDriver(straight(), seed=2)
    state = driver.initial_state()
    for _ in range(10):
        state = driver.step(state, driver.plan_speeds_mps(state))
    plan = driver.plan_speeds_mps(state)
    assert driver.step(state, plan) == driver.step(state, list(plan))


@pytest.mark.parametrize("bad", [[np.nan, 1.0], [-1.0], []])
def test_bad_plan_rejected(bad: list[float]) -> None:
    driver = PathDriver(straight(), seed=0)
    with pytest.raises(ValueError, match="plan_speeds_mps"):
        driver.step(driver.initial_state(), bad)


def trace(speed_mps: float, duration_s: float = 60.0) -> TraceScenario:
    t = np.arange(0.0, duration_s + 1.0)
    v = np.full_like(t, speed_mps)
    v[:5] = np.linspace(0.0, speed_mps, 5)
    return TraceScenario("trace", t, v, np.zeros_like(t), "test")


def test_trace_drive_tracks_the_trace_with_lag() -> None:
    drive = drive_scenario(trace(5.0), seed=0, driver_params=CALM)
    assert drive.n_steps == 60
    np.testing.assert_allclose(drive.plan_mps[10], 5.0)
    assert drive.v_mps[3] < 5.0 * 3 / 4  # lags the ramp
    assert drive.v_mps[-1] == pytest.approx(5.0, abs=0.1)
    np.testing.assert_array_equal(drive.yaw_rate_radps, 0.0)


def test_a_trace_that_starts_late_drives_the_same() -> None:
    """A logger's time column rarely starts at 0: the drive is the same, on drive time from 0."""
    base = trace(5.0)
    late = TraceScenario("late", base.time_s + 1.7e9, base.speed_mps, base.grade_rad, "test")
    a, b = (drive_scenario(s, seed=0, driver_params=CALM) for s in (base, late))
    assert b.n_steps == a.n_steps == 60
    np.testing.assert_array_equal(b.v_mps, a.v_mps)
    np.testing.assert_array_equal(b.plan_mps, a.plan_mps)


def test_trace_speed_capped_at_v_max() -> None:
    driver = TraceDriver(trace(30.0), seed=0)
    assert driver.plan_speeds_mps(driver.initial_state()).max() == V_MAX


def test_terrain_varies_rolling_resistance_along_the_path() -> None:
    drive = drive_scenario(straight(), seed=0)
    assert np.std(drive.rolling_resistance) > 0.003
    assert abs(np.mean(drive.rolling_resistance) - 0.06) < 0.02


def test_hill_start_on_a_steep_climb_reaches_the_end() -> None:
    base = straight(300.0, stops={30: 5.0})
    climb = replace(base, grade_rad=np.full(base.n_points, 0.15))  # 15 %: more than accel_max of extra force
    drive = drive_scenario(climb, seed=0, driver_params=CALM)
    assert drive.s_m[-1] == pytest.approx(300.0, abs=CALM.stop_tolerance_m + 1.0)
    assert drive.v_mps[-1] == 0.0
