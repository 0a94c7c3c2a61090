"""plan_speed: eq. (1)-(3) by hand, bad input, and hypothesis properties checked independently."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from planning_checks import assert_within_limits, load_xy, real_paths, violations

from tracked_ems.planning.curvature import path_geometry
from tracked_ems.planning.params import PlannerParams
from tracked_ems.planning.speed_planner import (
    backward_pass_sq,
    forward_pass_sq,
    lateral_speed_limit_mps,
    plan_speed,
    point_jerks_mps3,
    speed_limit_mps,
)

P = PlannerParams()
NO_JERK = replace(P, jerk_limit=False)


# ----------------------------------------------------------------- eq. (1) and (2) by hand
def test_eq1_curve_speed_by_hand() -> None:
    # sqrt(2 / 0.5) = 2; straight: unlimited; floor 0.5 applies at kappa = 100 (sqrt(0.02) = 0.14).
    v = lateral_speed_limit_mps([0.5, -0.5, 0.0, 100.0], 2.0, v_min_curve_mps=0.5)
    assert v[0] == pytest.approx(2.0) and v[1] == pytest.approx(2.0)
    assert np.isinf(v[2]) and v[3] == pytest.approx(0.5)


def test_eq1_takes_the_smallest_of_curve_global_and_point_limits() -> None:
    v = speed_limit_mps([0.0, 0.5, 0.0], P, v_max_mps=[10.0, 10.0, 3.0])
    np.testing.assert_allclose(v, [8.0, 2.0, 3.0])


def test_eq2_passes_by_hand() -> None:
    s = np.array([0.0, 1.0, 2.0, 4.0])
    u = np.array([0.0, 100.0, 100.0, 1.0])
    # forward, a = 1: v^2 <= 0 + 2 s -> [0, 2, 4, 8], capped by u.
    np.testing.assert_allclose(forward_pass_sq(u, s, 1.0), [0.0, 2.0, 4.0, 1.0])
    # backward, d = 1.5: v^2 <= 1 + 3 (4 - s) -> [13, 10, 7, 1].
    np.testing.assert_allclose(backward_pass_sq(u, s, 1.5), [0.0, 10.0, 7.0, 1.0])


def test_straight_without_jerk_limit_is_the_trapezoid() -> None:
    s = np.linspace(0.0, 100.0, 201)
    params = replace(NO_JERK, d_max_mps2=1.6)
    prof = plan_speed(s, np.zeros_like(s), params, stop_at_s_m=100.0)
    expected = np.minimum.reduce([np.sqrt(2 * 1.0 * s), np.full_like(s, 8.0), np.sqrt(2 * 1.6 * (100.0 - s))])
    np.testing.assert_allclose(prof.v_mps, expected, atol=1e-9)
    # Trapezoid: 8 s up to 8 m/s (32 m), 5 s down (20 m, from s = 80), 48 m cruise at 8 m/s in 6 s.
    assert prof.duration_s == pytest.approx(19.0, rel=1e-12)
    assert prof.converged and prof.iterations == 1 and prof.ends_at_stop
    assert prof.a_mps2[0] == pytest.approx(1.0) and prof.a_mps2[-1] == 0.0


def test_straight_with_jerk_limit_is_an_s_curve() -> None:
    s = np.linspace(0.0, 200.0, 801)
    prof = plan_speed(s, np.zeros_like(s), P)
    assert_within_limits(violations(prof, P, 0.0, np.zeros_like(s)))
    trapezoid = plan_speed(s, np.zeros_like(s), NO_JERK)
    assert prof.duration_s > trapezoid.duration_s
    # The jerk-limited start takes a_max/j_max = 1 s longer to ramp: about 0.5-1 s lost, not more.
    assert prof.duration_s - trapezoid.duration_s < 1.0
    assert prof.v_mps[-1] == pytest.approx(8.0)
    acc = np.diff(prof.v_mps**2) / (2 * np.diff(s))
    # From rest, eq. (3) at point 0 gives v1^3 = 2 j ds^2 (ds = 0.25 m): A_0 = v1^2 / (2 ds) = 0.5 (the
    # planner solves the segment-time fixed point in a few conservative rounds: slightly below).
    v1 = (2 * 1.0 * 0.25**2) ** (1 / 3)
    assert acc[0] == pytest.approx(v1**2 / 0.5, rel=0.03) and acc[0] <= v1**2 / 0.5 and acc.max() == pytest.approx(1.0)


def test_circle_speed_is_sqrt_alat_r() -> None:
    radius = 12.5  # v = sqrt(2 * 12.5) = 5 m/s
    s = np.linspace(0.0, 300.0, 601)
    for params in (P, NO_JERK):
        prof = plan_speed(s, np.full_like(s, 1.0 / radius), params)
        assert prof.v_mps[-100:] == pytest.approx(5.0, abs=1e-9)
        assert prof.v_mps.max() <= 5.0 + 1e-12


def test_tight_turn_of_one_per_metre_works() -> None:
    s = np.linspace(0.0, 20.0, 201)
    kappa = np.where((s > 5.0) & (s < 15.0), 1.0, 0.0)
    prof = plan_speed(s, kappa, P, stop_at_s_m=20.0)
    assert prof.converged and prof.initial_speed_feasible
    assert prof.v_mps[(s > 5.0) & (s < 15.0)].max() <= np.sqrt(2.0) + 1e-9
    assert_within_limits(violations(prof, P, 0.0, kappa))


def test_stop_in_the_middle_ends_the_plan_there() -> None:
    s = np.linspace(0.0, 100.0, 101)
    prof = plan_speed(s, np.zeros_like(s), P, stop_at_s_m=42.5)
    assert prof.s_m[-1] == 42.5 and prof.v_mps[-1] == 0.0 and prof.ends_at_stop
    assert prof.n_points == 44  # 0..42 and the stop
    assert_within_limits(violations(prof, P, 0.0, np.zeros(prof.n_points)))


def test_starts_from_the_current_speed_and_acceleration() -> None:
    s = np.linspace(0.0, 100.0, 401)
    prof = plan_speed(s, np.zeros_like(s), P, v0_mps=5.0, a0_mps2=0.5)
    assert prof.v_mps[0] == 5.0
    assert_within_limits(violations(prof, P, 0.5, np.zeros_like(s)))
    # Jerk-limited from a0 = 0.5: the first segment's acceleration stays near 0.5.
    assert abs(prof.a_mps2[0] - 0.5) < 0.05


def test_per_point_speed_limit_is_kept() -> None:
    s = np.linspace(0.0, 100.0, 101)
    cap = np.where((s >= 40.0) & (s <= 60.0), 2.0, 10.0)
    prof = plan_speed(s, np.zeros_like(s), P, v_max_mps=cap)
    assert prof.v_mps[40:61].max() <= 2.0 + 1e-9
    assert_within_limits(violations(prof, P, 0.0, np.zeros_like(s), v_cap=cap))


def test_too_fast_for_the_first_segment_brakes_as_hard_as_allowed_and_says_so() -> None:
    s = np.linspace(0.0, 50.0, 51)
    prof = plan_speed(s, np.zeros_like(s), NO_JERK, v0_mps=10.0)
    assert not prof.initial_speed_feasible and "exceeds" in prof.message
    assert prof.v_mps[0] == 10.0
    acc = np.diff(prof.v_mps**2) / (2 * np.diff(s))
    assert acc[0] == pytest.approx(-1.5)  # d_max until below the limit
    assert prof.v_mps[-1] == pytest.approx(8.0)


def test_too_fast_for_a_stop_brakes_as_hard_as_allowed_and_says_so() -> None:
    s = np.linspace(0.0, 10.0, 11)
    prof = plan_speed(s, np.zeros_like(s), P, v0_mps=8.0, stop_at_s_m=10.0)
    assert not prof.initial_speed_feasible and "braking as hard as allowed" in prof.message
    # Eq. (2) and (3) still hold on the way: only the stop (and its standstill condition) is missed.
    viol = violations(replace(prof, ends_at_stop=False), P, 0.0, np.zeros(prof.n_points))
    assert_within_limits(viol, skip=("eq1",))
    assert prof.v_mps[-1] > 0.0


def test_feasible_start_is_not_flagged() -> None:
    s = np.linspace(0.0, 50.0, 51)
    prof = plan_speed(s, np.zeros_like(s), P, v0_mps=3.0)
    assert prof.initial_speed_feasible and prof.message == ""


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("s", "kappa", "match"),
    [
        ([0.0], [0.0], "at least 2"),
        ([0.0, np.nan], [0.0, 0.0], "NaN"),
        ([0.0, 1.0], [0.0, np.inf], "NaN"),
        ([0.0, 1.0, 1.0], [0.0, 0.0, 0.0], "increase"),
        ([0.0, 1.0], [0.0], "equal length"),
    ],
)
def test_bad_path_arrays_raise(s: list[float], kappa: list[float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        plan_speed(s, kappa, P)


def test_stop_beyond_the_path_raises() -> None:
    with pytest.raises(ValueError, match="stop_at_s_m"):
        plan_speed([0.0, 10.0], [0.0, 0.0], P, stop_at_s_m=12.0)


@pytest.mark.parametrize(("v0", "a0"), [(-1.0, 0.0), (np.nan, 0.0), (1.0, np.inf)])
def test_bad_initial_state_raises(v0: float, a0: float) -> None:
    with pytest.raises(ValueError, match="initial"):
        plan_speed([0.0, 10.0], [0.0, 0.0], P, v0_mps=v0, a0_mps2=a0)


def test_negative_per_point_limit_raises() -> None:
    with pytest.raises(ValueError, match="v_max_mps"):
        plan_speed([0.0, 10.0], [0.0, 0.0], P, v_max_mps=[1.0, -1.0])


# ----------------------------------------------------------------- properties
@st.composite
def planning_cases(draw: st.DrawFn) -> dict[str, object]:
    n = draw(st.integers(3, 120))
    spacing = draw(st.floats(0.2, 5.0))
    jitter = draw(st.floats(0.0, 0.9))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    s = np.concatenate(([0.0], np.cumsum(spacing * (1.0 + jitter * (rng.random(n - 1) - 0.5)))))
    # Smooth curvature: a few sinusoids over the path, |kappa| up to 1 1/m.
    k_amp = draw(st.floats(0.0, 1.0))
    phase = rng.uniform(0, 2 * np.pi, 3)
    wave = rng.uniform(0.5, 4.0, 3) * 2 * np.pi / max(s[-1], 1.0)
    kappa = k_amp * np.mean(np.sin(wave[:, None] * s[None, :] + phase[:, None]), axis=0)
    params = PlannerParams(
        v_max_mps=draw(st.floats(1.0, 15.0)),
        a_lat_max_mps2=draw(st.floats(0.5, 4.0)),
        a_max_mps2=draw(st.floats(0.3, 3.0)),
        d_max_mps2=draw(st.floats(0.3, 4.0)),
        j_max_mps3=draw(st.floats(0.3, 5.0)),
        v_min_curve_mps=draw(st.floats(0.0, 1.0)),
    )
    v_lim0 = float(speed_limit_mps(kappa[:1], params)[0])
    v0 = draw(st.floats(0.0, 1.0)) * v_lim0
    a0 = draw(st.floats(-params.d_max_mps2, params.a_max_mps2)) if draw(st.booleans()) else 0.0
    stop = draw(st.sampled_from([None, "end", "middle"]))
    stop_at = None if stop is None else (float(s[-1]) if stop == "end" else float(0.3 * s[0] + 0.7 * s[-1]))
    cap = None
    if draw(st.booleans()):
        cap = np.where(rng.random(n) < 0.2, rng.uniform(0.5, 3.0, n), 20.0)
    return {"s": s, "kappa": kappa, "params": params, "v0": v0, "a0": a0, "stop": stop_at, "cap": cap}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=planning_cases(), jerk=st.booleans())
def test_profile_never_violates_eq_1_to_3(case: dict[str, object], jerk: bool) -> None:
    params = replace(case["params"], jerk_limit=jerk)  # type: ignore[type-var]
    s, kappa, cap = case["s"], case["kappa"], case["cap"]
    prof = plan_speed(s, kappa, params, v0_mps=case["v0"], a0_mps2=case["a0"], v_max_mps=cap,
                      stop_at_s_m=case["stop"])
    assert prof.converged and prof.iterations <= params.max_iterations
    k = np.interp(prof.s_m, s, kappa)  # type: ignore[arg-type]
    c = None if cap is None else np.interp(prof.s_m, s, cap)  # type: ignore[arg-type]
    viol = violations(prof, params, prof.a0_mps2, k, v_cap=c, jerk=jerk)
    if prof.initial_speed_feasible:
        assert_within_limits(viol)
    else:
        # The current state cannot keep the limits: eq. (2) still holds, the plan brakes.
        assert_within_limits(viol, skip=("eq1", "stop", "jerk"))
    if case["v0"] == 0.0 and case["a0"] == 0.0 and cap is None:
        # From rest every limit can be kept. (With isolated one-point caps far below their
        # neighbours, about 1 case in 1500 ends in an unneeded standstill: see the issue notes.)
        assert prof.initial_speed_feasible, "a start from rest is always feasible"


@settings(max_examples=40, deadline=None)
@given(case=planning_cases())
def test_jerk_limit_costs_time_but_never_saves_it(case: dict[str, object]) -> None:
    params = case["params"]
    s, kappa = case["s"], case["kappa"]
    with_jerk = plan_speed(s, kappa, replace(params, jerk_limit=True), stop_at_s_m=case["stop"])  # type: ignore
    without = plan_speed(s, kappa, replace(params, jerk_limit=False), stop_at_s_m=case["stop"])  # type: ignore
    assert with_jerk.duration_s >= without.duration_s * (1.0 - 1e-9)
    assert np.all(with_jerk.v_mps <= without.v_mps + 1e-9)  # the time-optimal profile is the upper envelope


# ----------------------------------------------------------------- real paths
@pytest.mark.parametrize("path", real_paths(), ids=lambda p: p.stem)
def test_every_real_path_plans_without_violation(path: object) -> None:
    x, y = load_xy(path)  # type: ignore[arg-type]
    geometry = path_geometry(x, y, noise_m=P.path_noise_m)
    for params in (P, NO_JERK):
        prof = plan_speed(geometry.s_m, geometry.curvature_1pm, params, stop_at_s_m=float(geometry.s_m[-1]))
        assert prof.converged and prof.initial_speed_feasible
        assert_within_limits(violations(prof, params, 0.0, prof.curvature_1pm, jerk=params.jerk_limit))


def test_point_jerks_match_a_hand_computed_case() -> None:
    # Segments of 2 m: v 0 -> 2 -> 2; A = [1, 0]; tau = [2, 1] s; J0 = (1 - 0) / 1 = 1, J1 = -1 / 1.5.
    j = point_jerks_mps3(np.array([0.0, 2.0, 4.0]), np.array([0.0, 2.0, 2.0]), 0.0, ends_at_stop=False)
    np.testing.assert_allclose(j, [1.0, -1.0 / 1.5])
