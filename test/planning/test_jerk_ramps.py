"""The eq. (3) ramps of the jerk limiter, walked point by point in scalar floats, are bit for bit
the vectorised walk they replaced (all ramps of a pass stepped together on numpy arrays): the
offline replay compares its setpoints with recorded ones exactly, so a faster planner must not
change one bit of a plan. ``_reference_*`` below is that vectorised walk, kept here as the oracle."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tracked_ems.planning import speed_planner as sp
from tracked_ems.planning.params import PlannerParams

P = PlannerParams()


def _reference_backward(lim: sp._JerkLimiter, v_sq: np.ndarray) -> np.ndarray:
    u = sp.backward_pass_sq(v_sq, lim.s, lim.d_max)
    acc = np.diff(u) / lim.h
    tau = lim._segment_times(u)
    n = lim.n
    acc_after = np.concatenate((acc, [0.0] if lim.stop else [np.inf]))
    tau_after = np.concatenate((tau, [0.0]))
    c = np.arange(1, n)
    allowance = 0.5 * lim.j * (tau[c - 1] + tau_after[c])
    jump = acc_after[c] - acc[c - 1]
    src = c[(acc[c - 1] < 0.0) & np.isfinite(jump) & (jump > allowance + sp._JERK_SLACK)]
    if src.size == 0:
        return u
    ramp, line_key = np.full(n, np.inf), np.full(n, np.inf)
    k, u_next, a_next, tau_next = src - 1, u[src], np.minimum(acc_after[src], 0.0), tau_after[src]
    while k.size:
        v_next, h_k, u_k = np.sqrt(u_next), lim.h[k], u[k]
        extra = (k == 0) * lim.tau_before
        for _ in range(sp._JERK_ROUNDS):
            tau_k = h_k / np.maximum(np.sqrt(u_k) + v_next, sp._V_REST_MPS) + extra
            a_k = np.maximum(-lim.d_max, a_next - 0.5 * lim.j * (tau_k + tau_next))
            u_k = np.maximum(u_next - h_k * a_k, 0.0)
        movable = ~(u_k >= u[k]) & (k > 0)
        np.minimum.at(ramp, k[movable], u_k[movable])
        done = movable & (a_k <= -lim.d_max)
        np.minimum.at(line_key, k[done], u_k[done] + 2.0 * lim.d_max * lim.s[k[done]])
        go = movable & ~done
        k, u_next, a_next, tau_next = k[go] - 1, u_k[go], a_k[go], tau_k[go]
    line = np.minimum.accumulate(line_key[::-1])[::-1] - 2.0 * lim.d_max * lim.s
    return np.asarray(np.minimum(np.minimum(u, ramp), line))


def _reference_forward(lim: sp._JerkLimiter, v_sq: np.ndarray) -> np.ndarray:
    u = sp.forward_pass_sq(v_sq, lim.s, lim.a_max)
    acc = np.diff(u) / lim.h
    tau = lim._segment_times(u)
    n = lim.n
    acc_before = np.concatenate(([lim.a0], acc[:-1]))
    tau_before = np.concatenate(([0.0], tau[:-1]))
    c = np.arange(n - 1)
    src = c[(acc > 0.0) & (acc[c] - acc_before > 0.5 * lim.j * (tau_before + tau) + sp._JERK_SLACK)]
    if src.size == 0:
        return u
    ramp, line_key = np.full(n, np.inf), np.full(n, np.inf)
    k, u_k, a_prev, tau_prev = src, u[src], acc_before[src], tau_before[src]
    while k.size:
        v_k, h_k, u_next = np.sqrt(u_k), lim.h[k], u[k + 1]
        extra = (k == 0) * lim.tau_before
        for _ in range(sp._JERK_ROUNDS):
            tau_k = h_k / np.maximum(v_k + np.sqrt(u_next), sp._V_REST_MPS) + extra
            a_k = np.minimum(lim.a_max, a_prev + 0.5 * lim.j * (tau_prev + tau_k))
            u_next = np.maximum(u_k + h_k * a_k, 0.0)
        movable = ~(u_next >= u[k + 1]) & ~lim.fixed[k + 1]
        np.minimum.at(ramp, k[movable] + 1, u_next[movable])
        done = movable & (a_k >= lim.a_max)
        kl = k[done] + 1
        np.minimum.at(line_key, kl, u_next[done] - 2.0 * lim.a_max * lim.s[kl])
        go = movable & ~done & (k + 2 < n)
        k, u_k, a_prev, tau_prev = k[go] + 1, u_next[go], a_k[go], tau_k[go]
    line = np.minimum.accumulate(line_key) + 2.0 * lim.a_max * lim.s
    return np.asarray(np.minimum(np.minimum(u, ramp), line))


@st.composite
def limiter_cases(draw: st.DrawFn) -> tuple[sp._JerkLimiter, np.ndarray]:
    n = draw(st.integers(3, 60))
    ds = np.array(draw(st.lists(st.floats(0.05, 5.0), min_size=n - 1, max_size=n - 1)))
    s = np.concatenate(([0.0], np.cumsum(ds)))
    # speed limits with steps (curves, caps, standstill) so that ramps start and overlap
    v = np.array(draw(st.lists(st.sampled_from([0.0, 0.3, 1.0, 2.5, 4.0, 6.0, 8.0]) | st.floats(0.0, 9.0),
                               min_size=n, max_size=n)))
    a0 = draw(st.floats(-P.d_max_mps2, P.a_max_mps2))
    stop = draw(st.booleans())
    if stop:
        v[-1] = 0.0
    lim = sp._JerkLimiter(s, P.j_max_mps3, a0, stop, draw(st.sampled_from([0.0, 0.0, 0.4])), P.a_max_mps2,
                          P.d_max_mps2)
    return lim, v**2


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=limiter_cases())
def test_scalar_ramps_equal_the_vectorised_walk_bit_for_bit(case: tuple[sp._JerkLimiter, np.ndarray]) -> None:
    lim, v_sq = case
    for new, reference in ((lim.backward, _reference_backward), (lim.forward, _reference_forward)):
        got, want = new(v_sq), reference(lim, v_sq)
        assert got.tobytes() == want.tobytes(), (new.__name__, got, want)


def test_the_cases_start_ramps() -> None:
    """The property above compares ramps, not just the plain eq. (2) passes: a speed step from rest
    starts a forward ramp, a drop to a stop a backward one (both walk several points)."""
    s = np.arange(12.0)
    lim = sp._JerkLimiter(s, P.j_max_mps3, 0.0, True, 0.0, P.a_max_mps2, P.d_max_mps2)
    v_sq = np.full(12, 36.0)
    v_sq[0] = v_sq[-1] = 0.0
    plain_f = sp.forward_pass_sq(v_sq, s, lim.a_max)
    plain_b = sp.backward_pass_sq(v_sq, s, lim.d_max)
    assert np.count_nonzero(lim.forward(v_sq) < plain_f) >= 2
    assert np.count_nonzero(lim.backward(v_sq) < plain_b) >= 2
