"""LocalPlanner: the window ahead, wrap-around on loops, stops, and smooth successive plans."""

from __future__ import annotations

import numpy as np
import pytest
from planning_checks import PATHS_DIR, assert_within_limits, load_xy, violations

from tracked_ems.errors import InputError
from tracked_ems.planning.curvature import PathGeometry, path_geometry
from tracked_ems.planning.local_planner import (
    LocalPlanner,
    braking_profile,
    braking_speeds_mps,
    delayed,
    grade_at_rad,
    past_path_end,
    stitched_acceleration_mps2,
    stops_from_dwell,
)
from tracked_ems.planning.params import PlannerParams
from tracked_ems.planning.resample import state_at_time
from tracked_ems.planning.speed_planner import SpeedProfile

P = PlannerParams()


def loop(radius: float = 100.0, spacing: float = 5.0) -> PathGeometry:
    n = int(round(2 * np.pi * radius / spacing))
    theta = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return path_geometry(radius * np.cos(theta), radius * np.sin(theta), noise_m=0.0)


def straight(length: float = 500.0, spacing: float = 5.0) -> PathGeometry:
    x = np.arange(0.0, length + 1e-9, spacing)
    return path_geometry(x, np.zeros_like(x))


def test_plan_starts_at_the_vehicle_and_covers_the_window() -> None:
    prof = LocalPlanner(straight(), P).plan_from(123.4, 3.0, 0.2)
    assert prof.s_m[0] == 123.4 and prof.v_mps[0] == 3.0 and prof.a0_mps2 == 0.2
    assert prof.s_m[-1] == pytest.approx(123.4 + P.window_m)
    assert np.max(np.diff(prof.s_m)) <= P.grid_spacing_m + 1e-9
    assert not prof.ends_at_stop and prof.converged and prof.initial_speed_feasible


def test_closed_loop_window_wraps_past_the_start_line() -> None:
    g = loop()
    prof = LocalPlanner(g, P).plan_from(g.length_m - 50.0, 4.0)
    assert prof.s_m[-1] == pytest.approx(g.length_m + 150.0)
    # Curvature of the circle everywhere, also past the wrap; v limited to sqrt(2 * 100) = 14.1 > v_max.
    np.testing.assert_allclose(prof.curvature_1pm, 0.01, rtol=1e-3)
    # A position given beyond one lap is the same place.
    again = LocalPlanner(g, P).plan_from(2 * g.length_m - 50.0, 4.0)
    np.testing.assert_allclose(again.v_mps, prof.v_mps)


def test_open_path_ends_with_a_stop_at_its_end() -> None:
    g = straight(300.0)
    prof = LocalPlanner(g, P).plan_from(200.0, 6.0)
    assert prof.ends_at_stop and prof.s_m[-1] == pytest.approx(300.0) and prof.v_mps[-1] == 0.0
    assert_within_limits(violations(prof, P, 0.0, prof.curvature_1pm, tau_before=prof.tau_before_s))


def test_next_stop_ends_the_plan_and_a_served_stop_is_skipped() -> None:
    planner = LocalPlanner(straight(), P, stops_s_m=[150.0, 400.0])
    prof = planner.plan_from(100.0, 5.0)
    assert prof.ends_at_stop and prof.s_m[-1] == pytest.approx(150.0) and prof.v_mps[-1] == 0.0
    standing = planner.plan_from(149.2, 0.0, stop_clearance_m=1.5)  # dwelt just short of the stop
    assert standing.s_m[-1] == pytest.approx(349.2) and not standing.ends_at_stop
    at_stop = planner.plan_from(150.0, 0.0)  # on the stop itself it counts as served
    assert at_stop.s_m[-1] == pytest.approx(350.0) and not at_stop.ends_at_stop
    at_end = planner.plan_from(500.0 - 0.005, 0.0)  # the end of an open path: nothing left to plan
    assert at_end.n_points == 1 and at_end.v_mps[0] == 0.0 and at_end.ends_at_stop


def test_stops_from_dwell_times_per_input_point() -> None:
    g = straight(50.0, 5.0)  # 11 points
    dwell = np.zeros(11)
    dwell[[4, 8]] = [30.0, 5.0]
    s, d = stops_from_dwell(g, dwell)
    np.testing.assert_allclose(s, [20.0, 40.0], atol=1e-9)
    np.testing.assert_allclose(d, [30.0, 5.0])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"stops_s_m": [-1.0]}, "stops"), ({"stops_s_m": [1e6]}, "stops"), ({"v_max_mps": [1.0, 2.0]}, "v_max_mps"),
])
def test_bad_construction_raises(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        LocalPlanner(straight(), P, **kwargs)  # type: ignore[arg-type]


def test_position_off_an_open_path_raises() -> None:
    with pytest.raises(ValueError, match="off the path"):
        LocalPlanner(straight(), P).plan_from(-5.0, 1.0)


@pytest.mark.skipif(not PATHS_DIR.is_dir(), reason="shared data not present")
def test_successive_plans_of_a_vehicle_following_them_agree() -> None:
    x, y = load_xy(PATHS_DIR / "tumftm_norisring_centerline.csv")
    g = path_geometry(x, y, noise_m=P.path_noise_m)
    planner = LocalPlanner(g, P, stops_s_m=[1000.0])
    s, v, a = 900.0, 0.0, 0.0
    previous = None
    worst = 0.0
    for step in range(1200):  # 120 s at 10 Hz: from rest, through the stop at 1000 m, on around the track
        prof = planner.plan_from(s, v, a, stop_clearance_m=1.0 if v == 0.0 and previous is not None else None)
        assert prof.converged
        assert prof.initial_speed_feasible, f"step {step}: {prof.message}"
        if previous is not None and prof.n_points > 1 and previous.n_points > 1 and step > 10:
            ahead = prof.s_m[prof.s_m < min(previous.s_m[-1], prof.s_m[0] + 50.0)]
            worst = max(worst, float(np.max(np.abs(np.interp(ahead, previous.s_m, previous.v_mps)
                                                    - np.interp(ahead, prof.s_m, prof.v_mps)))))
        previous = prof
        s, v, a = state_at_time(prof, 0.1) if prof.n_points > 1 else (s, 0.0, 0.0)
    assert worst < 0.3  # m/s, over the next 50 m, between plans 0.1 s apart
    assert s > 1200.0  # it stopped at 1000 m and drove on


def simple_profile(v: list[float], t: list[float]) -> SpeedProfile:
    n = len(v)
    return SpeedProfile(np.arange(n, dtype=float), np.array(v), np.zeros(n), np.array(t), np.zeros(n), np.array(v), 1,
                        True, True, False, "")


def test_stitched_acceleration_is_the_central_difference_of_the_last_plan():
    p = simple_profile([2.0, 3.0, 5.0], [0.0, 1.0, 2.0])
    assert stitched_acceleration_mps2(p, 1.0, 1.0) == pytest.approx((5.0 - 2.0) / 2.0)
    assert stitched_acceleration_mps2(p, 0.5, 1.0) == pytest.approx((4.0 - 2.0) / 1.5)


def test_delayed_profile_stands_first():
    d = delayed(simple_profile([0.0, 1.0, 2.0], [0.0, 1.0, 2.0]), 3.0)
    assert d.t_s.tolist() == [0.0, 3.0, 4.0, 5.0] and d.v_mps.tolist() == [0.0, 0.0, 1.0, 2.0]
    assert d.s_m.tolist() == [0.0, 0.0, 1.0, 2.0]


def test_braking_speeds_reach_standstill():
    assert braking_speeds_mps(3.0, 1.5, 1.0).tolist() == [3.0, 1.5, 0.0, 0.0]


def test_braking_profile_is_the_braking_speeds_at_uniform_times():
    profile = braking_profile(3.0, 1.5, 1.0)
    assert profile.v_mps.tolist() == [3.0, 1.5, 0.0, 0.0]
    assert profile.t_s.tolist() == [0.0, 1.0, 2.0, 3.0]
    assert profile.a_mps2.tolist() == [-1.5, -1.5, 0.0, 0.0]
    assert profile.s_m.tolist() == [0.0, 2.25, 3.0, 3.0]  # v^2 / (2 d) = 3 m to standstill
    assert profile.ends_at_stop


def test_past_path_end_only_beyond_the_segment_tolerance():
    geometry = straight(100.0)
    assert not past_path_end(geometry, 100.0 + P.min_segment_m, P.min_segment_m)
    assert past_path_end(geometry, 100.0 + P.min_segment_m + 1e-6, P.min_segment_m)
    with pytest.raises(InputError):  # the planner itself refuses such a position
        LocalPlanner(geometry, P).plan_from(100.0 + P.min_segment_m + 1e-6, 1.0)


def test_grade_at_interpolates_between_points_and_keeps_the_first_of_merged_points():
    geometry = path_geometry([0.0, 10.0, 10.0 + 1e-9, 20.0], [0.0, 0.0, 0.0, 0.0])
    assert geometry.n_points == 3 and geometry.n_input_points == 4
    grade = grade_at_rad(geometry, [0.0, 0.1, 0.5, 0.2], [0.0, 5.0, 10.0, 15.0, 25.0])
    assert grade == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2])
    with pytest.raises(InputError, match="one value per input path point"):
        grade_at_rad(geometry, [0.0, 0.1], [0.0])


def test_the_same_state_again_is_not_planned_again(monkeypatch: pytest.MonkeyPatch) -> None:
    """A standing vehicle (a stop's dwell, a parked one) asks for the same plan every cycle: the last
    plan comes back unplanned; any other bit of the state (-0.0 speed included) plans afresh."""
    import tracked_ems.planning.local_planner as local_planner

    calls: list[float] = []
    real = local_planner.plan_speed

    def counting(*args: object, **kwargs: object) -> SpeedProfile:
        calls.append(float(kwargs["v0_mps"]))  # type: ignore[arg-type]
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(local_planner, "plan_speed", counting)
    planner = LocalPlanner(straight(), P)
    first = planner.plan_from(50.0, 0.0, 0.0)
    assert planner.plan_from(50.0, 0.0, 0.0) is first and len(calls) == 1
    for state in ((50.0, -0.0, 0.0), (50.0, 0.0, 0.0), (50.5, 0.0, 0.0), (50.5, 1.0, 0.0), (50.5, 1.0, 0.1)):
        planner.plan_from(*state)
    assert len(calls) == 6
    planner.plan_from(50.5, 1.0, 0.1, stop_clearance_m=3.0)
    assert len(calls) == 7
    fresh = LocalPlanner(straight(), P).plan_from(50.0, 0.0, 0.0)
    assert first.v_mps.tobytes() == fresh.v_mps.tobytes() and first.t_s.tobytes() == fresh.t_s.tobytes()
