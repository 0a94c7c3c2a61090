"""Time resampling of a profile: exact for constant acceleration per segment, held past the end."""

from __future__ import annotations

import numpy as np
import pytest

from tracked_ems.errors import InputError
from tracked_ems.planning.params import PlannerParams
from tracked_ems.planning.resample import (
    distance_at_times,
    mean_speeds_over_steps,
    profile_from_speeds,
    speed_at_times,
    speeds_at_times,
    state_at_time,
)
from tracked_ems.planning.speed_planner import plan_speed


@pytest.fixture
def ramp() -> object:
    # From rest at a = 1 (no jerk limit) on a long straight: v = t, s = t^2 / 2 until 8 m/s.
    s = np.linspace(0.0, 200.0, 401)
    return plan_speed(s, np.zeros_like(s), PlannerParams(jerk_limit=False))


def test_speeds_at_dt_steps(ramp: object) -> None:
    np.testing.assert_allclose(speeds_at_times(ramp, 1.0, 5), [1.0, 2.0, 3.0, 4.0, 5.0], atol=1e-9)
    np.testing.assert_allclose(speeds_at_times(ramp, 0.5, 3, include_start=True), [0.0, 0.5, 1.0, 1.5], atol=1e-9)
    assert speeds_at_times(ramp, 1.0, 30)[-1] == pytest.approx(8.0)  # held at v_max after 8 s


def test_distance_and_mean_speed(ramp: object) -> None:
    np.testing.assert_allclose(distance_at_times(ramp, [0.0, 1.0, 3.0]), [0.0, 0.5, 4.5], atol=1e-9)
    np.testing.assert_allclose(mean_speeds_over_steps(ramp, 1.0, 3), [0.5, 1.5, 2.5], atol=1e-9)
    s, v, a = state_at_time(ramp, 2.0)
    assert (s, v, a) == pytest.approx((2.0, 2.0, 1.0))


def test_past_the_end_of_a_stop_plan_it_stands() -> None:
    s = np.linspace(0.0, 20.0, 41)
    prof = plan_speed(s, np.zeros_like(s), PlannerParams(), stop_at_s_m=20.0)
    late = prof.duration_s + np.array([0.0, 1.0, 10.0])
    np.testing.assert_allclose(speed_at_times(prof, late), 0.0)
    np.testing.assert_allclose(distance_at_times(prof, late), 20.0)
    assert state_at_time(prof, prof.duration_s + 1.0) == (20.0, 0.0, 0.0)


@pytest.mark.parametrize(("dt", "n"), [(0.0, 5), (-1.0, 5), (1.0, 0)])
def test_bad_sampling_raises(ramp: object, dt: float, n: int) -> None:
    with pytest.raises(ValueError):
        speeds_at_times(ramp, dt, n)


def test_negative_time_raises(ramp: object) -> None:
    with pytest.raises(ValueError, match="times"):
        speed_at_times(ramp, [-1.0])


def test_profile_from_speeds_round_trips_through_the_sampled_speeds():
    speeds = np.array([0.0, 1.0, 3.0, 3.0, 2.0])
    profile = profile_from_speeds(speeds, 0.5)
    assert speeds_at_times(profile, 0.5, 4, include_start=True) == pytest.approx(speeds)
    assert profile.s_m[-1] == pytest.approx(0.5 * (0.5 + 2.0 + 3.0 + 2.5))  # trapezoids
    assert distance_at_times(profile, [1.0])[0] == pytest.approx(profile.s_m[2])
    assert not profile.ends_at_stop and profile_from_speeds([1.0, 0.0], 1.0).ends_at_stop


@pytest.mark.parametrize(("speeds", "dt_s"), [([], 1.0), ([1.0, -0.5], 1.0), ([1.0, np.nan], 1.0), ([1.0], 0.0)])
def test_profile_from_speeds_rejects_bad_input(speeds: list[float], dt_s: float) -> None:
    with pytest.raises(InputError):
        profile_from_speeds(speeds, dt_s)
