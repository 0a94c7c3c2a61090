"""Local speed planning (paper section II.A): eq. (1)-(3) iterated to a fixpoint.

The profile is a speed per path point. Between points the acceleration is constant, so on segment
i (from point i to i+1, length ds_i)::

    A_i   = (v_{i+1}^2 - v_i^2) / (2 ds_i)          eq. (2) bounds it to [-d_max, a_max]
    tau_i = 2 ds_i / (v_i + v_{i+1})                 time to drive the segment
    J_k   = (A_k - A_{k-1}) / ((tau_{k-1} + tau_k)/2)   jerk at point k, eq. (3): |J_k| <= j_max

At point 0 the segment before is the vehicle's current acceleration a0 (with tau = 0), and a plan
that ends at a stop ends with acceleration 0 (the vehicle stands). Every step only lowers speeds
(v_0 stays the current speed), so the iteration is monotone and stops at the first profile that no
step changes: eq. (1) is the start, eq. (2) is two exact passes on v^2 (vectorised as running
minima), eq. (3) lowers the speeds around each point whose jerk is out of bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import isotonic_regression

from tracked_ems.errors import InputError
from tracked_ems.planning.params import PlannerParams

FloatArray = NDArray[np.float64]

# Projection rounds per eq. (3) step: segment times depend on the speeds being changed; an odd
# number of fixed-point rounds ends on the conservative (feasible) side.
_JERK_ROUNDS = 5
# Jerk violations below this (m/s^3) count as none: float noise of the passes on long paths.
_JERK_SLACK = 1e-9
# Relative weight of point 0's jerk condition in the isotonic regression (a hard constraint).
_START_WEIGHT = 1e9
# v^2 excess (relative) that counts as above the envelope when checking that condition.
_V_SQ_SLACK = 1e-7
# A segment with both ends at rest has no finite time; speeds at or below this count as rest.
_V_REST_MPS = 1e-9


@dataclass(frozen=True)
class SpeedProfile:
    """A planned speed profile over path points.

    ``a_mps2[i]`` is the constant acceleration on the segment from point i to i+1 (the last entry
    repeats the last segment's, or is 0 when the plan ends at a stop); ``t_s`` is the time at
    which each point is reached (0 at the first). ``v_limit_mps`` is eq. (1) with the per-point
    limits. ``initial_speed_feasible`` is False when the current state cannot keep the limits
    (too fast for the first segment, a curve or a stop ahead): the plan then brakes as hard as
    eq. (2)-(3) allow, and ``message`` says so. ``a0_mps2`` and ``tau_before_s`` are the initial
    acceleration the plan starts from (0 for a standing vehicle) and the time counted before
    point 0, as eq. (3) at point 0 uses them (see ``point_jerks_mps3``).
    """

    s_m: FloatArray
    v_mps: FloatArray
    a_mps2: FloatArray
    t_s: FloatArray
    curvature_1pm: FloatArray
    v_limit_mps: FloatArray
    iterations: int
    converged: bool
    initial_speed_feasible: bool
    ends_at_stop: bool
    message: str
    a0_mps2: float = 0.0
    tau_before_s: float = 0.0

    @property
    def n_points(self) -> int:
        return int(self.s_m.size)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])


def lateral_speed_limit_mps(curvature_1pm: ArrayLike, a_lat_max_mps2: float,
                            v_min_curve_mps: float = 0.0) -> FloatArray:
    """Eq. (1), curve part: sqrt(a_lat_max / |kappa|), infinite on straights, floored at v_min_curve."""
    kappa = np.abs(np.asarray(curvature_1pm, dtype=np.float64))
    with np.errstate(divide="ignore", over="ignore"):
        v_curve = np.sqrt(a_lat_max_mps2 / kappa)
    return np.maximum(v_curve, v_min_curve_mps)


def speed_limit_mps(curvature_1pm: ArrayLike, params: PlannerParams,
                    v_max_mps: ArrayLike | None = None) -> FloatArray:
    """Eq. (1): v_i <= min(sqrt(a_lat_max / |kappa_i|), v_max_i) with v_max_i = min(global, per point)."""
    v_curve = lateral_speed_limit_mps(curvature_1pm, params.a_lat_max_mps2, params.v_min_curve_mps)
    limit = np.minimum(v_curve, params.v_max_mps)
    if v_max_mps is not None:
        limit = np.minimum(limit, np.asarray(v_max_mps, dtype=np.float64))
    return limit


def forward_pass_sq(v_sq: FloatArray, s_m: FloatArray, a_max_mps2: float) -> FloatArray:
    """Eq. (2), acceleration side: largest v^2 <= v_sq with (v_i^2 - v_{i-1}^2) / (2 ds) <= a_max.

    Closed form of the forward pass: v_i^2 = min over k <= i of v_k^2 + 2 a_max (s_i - s_k).
    """
    ramp = 2.0 * a_max_mps2 * s_m
    return np.asarray(np.minimum.accumulate(v_sq - ramp) + ramp, dtype=np.float64)


def backward_pass_sq(v_sq: FloatArray, s_m: FloatArray, d_max_mps2: float) -> FloatArray:
    """Eq. (2), deceleration side: largest v^2 <= v_sq with (v_i^2 - v_{i-1}^2) / (2 ds) >= -d_max."""
    ramp = 2.0 * d_max_mps2 * s_m
    return np.asarray(np.minimum.accumulate((v_sq + ramp)[::-1])[::-1] - ramp, dtype=np.float64)


def segment_accelerations_mps2(s_m: FloatArray, v_mps: FloatArray) -> FloatArray:
    """Constant acceleration on each segment: (v_{i+1}^2 - v_i^2) / (2 ds_i)."""
    return np.asarray(np.diff(v_mps**2) / (2.0 * np.diff(s_m)), dtype=np.float64)


def segment_times_s(s_m: FloatArray, v_mps: FloatArray) -> FloatArray:
    """Time on each segment at constant acceleration: 2 ds / (v_i + v_{i+1}); inf if both ends rest."""
    v_sum = v_mps[:-1] + v_mps[1:]
    with np.errstate(divide="ignore"):
        return np.asarray(np.where(v_sum > _V_REST_MPS, 2.0 * np.diff(s_m) / v_sum, np.inf), dtype=np.float64)


def point_jerks_mps3(s_m: FloatArray, v_mps: FloatArray, a0_mps2: float, ends_at_stop: bool,
                     tau_before_s: float = 0.0) -> FloatArray:
    """Eq. (3) quantity: jerk at each point between the accelerations of its two segments.

    Point 0 compares segment 0 with the current acceleration ``a0_mps2`` over half a segment time;
    with ``ends_at_stop`` the last point compares the last segment with standing still (a = 0).
    ``tau_before_s`` (time already spent on the path segment the plan starts in) counts as part
    of segment 0, so a plan that starts mid-segment measures jerk like one that started on the grid.
    """
    acc = segment_accelerations_mps2(s_m, v_mps)
    tau = segment_times_s(s_m, v_mps)
    tau[0] += tau_before_s
    acc_ext = np.concatenate(([a0_mps2], acc, [0.0] if ends_at_stop else []))
    tau_ext = np.concatenate(([0.0], tau, [0.0] if ends_at_stop else []))
    return np.asarray(np.diff(acc_ext) / (0.5 * (tau_ext[:-1] + tau_ext[1:])), dtype=np.float64)


class _JerkLimiter:
    """Eq. (3) on v^2 for one grid: jerk-limited passes and the lowering steps between them.

    ``backward``/``forward`` are the eq. (2) passes with the greedy jerk-limited ramp where a
    braking line ends / an acceleration line starts. ``step`` then fixes what the ramps leave:
    where the acceleration drops too fast (J < -j_max) the speeds around the point are rounded off
    from below (exactly, all such points at once: ``_round_concave``); where it rises too fast
    (J > j_max) the next point is lowered when accelerating (a later, gentler start) and the
    previous one when braking (an earlier, gentler approach), split at a turn from braking to
    acceleration. Precomputes what depends only on the grid.
    """

    def __init__(self, s_m: FloatArray, j_max_mps3: float, a0_mps2: float, ends_at_stop: bool,
                 tau_before_s: float, a_max_mps2: float, d_max_mps2: float) -> None:
        n = s_m.size
        self.s = s_m
        self.a_max = a_max_mps2
        self.d_max = d_max_mps2
        self.tau_before = tau_before_s
        self.n = n
        self.j = j_max_mps3
        self.a0 = a0_mps2
        self.stop = ends_at_stop
        self.ds = np.diff(s_m)
        self.w_start = np.concatenate(([_START_WEIGHT * float(self.ds.sum())], self.ds))
        self.h = 2.0 * self.ds
        # Nodes k = 0 .. m-1 sit at points 0 .. m-1; segment "before" node k is k-1 (a0 for k = 0),
        # "after" is k (the standing vehicle for the stop node).
        self.m = n if ends_at_stop else n - 1
        self.h_ext = np.concatenate(([np.inf], self.h, [np.inf] if ends_at_stop else []))
        self.inv_h_ext = 1.0 / self.h_ext
        # Points the limiter may not change: 0 (current speed) and a final stop.
        self.fixed = np.zeros(n, dtype=bool)
        self.fixed[0] = True
        if ends_at_stop:
            self.fixed[-1] = True

    def violations(self, v_sq: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Per node: acceleration before, after, jerk allowance j*tau_mean, and the excess |J| - j."""
        v = np.sqrt(v_sq)
        acc = np.diff(v_sq) / self.h
        v_sum = v[:-1] + v[1:]
        with np.errstate(divide="ignore"):
            tau = np.where(v_sum > _V_REST_MPS, self.h / v_sum, np.inf)
        tau[0] += self.tau_before
        acc_ext = np.concatenate(([self.a0], acc, [0.0] if self.stop else []))
        tau_ext = np.concatenate(([0.0], tau, [0.0] if self.stop else []))
        allowance = 0.5 * self.j * (tau_ext[:-1] + tau_ext[1:])
        jump = acc_ext[1:] - acc_ext[:-1]
        return acc_ext[:-1], acc_ext[1:], allowance, np.abs(jump) - allowance

    def _segment_times(self, v_sq: FloatArray) -> FloatArray:
        v = np.sqrt(v_sq)
        v_sum = v[:-1] + v[1:]
        with np.errstate(divide="ignore"):
            tau = np.where(v_sum > _V_REST_MPS, self.h / v_sum, np.inf)
        tau[0] += self.tau_before
        return np.asarray(tau, dtype=np.float64)

    def backward(self, v_sq: FloatArray) -> FloatArray:
        """Eq. (2) backward pass with eq. (3) at the end of each braking line.

        Where a braking line (at -d_max) meets a point it must arrive at with a higher acceleration,
        the greedy jerk-limited approach is built backwards from that point until the acceleration
        reaches -d_max; the rest of the line is shifted to continue from there (braking earlier).
        """
        u = backward_pass_sq(v_sq, self.s, self.d_max)
        acc = np.diff(u) / self.h
        tau = self._segment_times(u)
        n = self.n
        acc_after = np.concatenate((acc, [0.0] if self.stop else [np.inf]))  # after point c
        tau_after = np.concatenate((tau, [0.0]))
        c = np.arange(1, n)
        allowance = 0.5 * self.j * (tau[c - 1] + tau_after[c])
        jump = acc_after[c] - acc[c - 1]
        src = c[(acc[c - 1] < 0.0) & np.isfinite(jump) & (jump > allowance + _JERK_SLACK)]
        if src.size == 0:
            return u
        ramp = np.full(n, np.inf)
        line_key = np.full(n, np.inf)
        h, u_at, s_at = self.h.tolist(), u.tolist(), self.s.tolist()
        half_j, d_max, tau_first = 0.5 * self.j, self.d_max, self.tau_before
        for c0 in src.tolist():  # each ramp walks back on its own (scalar: a few points, ~1 us a step)
            k, u_next, a_next, tau_next = c0 - 1, u_at[c0], min(float(acc_after[c0]), 0.0), float(tau_after[c0])
            while k >= 0:
                v_next, h_k, u_k = math.sqrt(u_next), h[k], u_at[k]
                extra = tau_first if k == 0 else 0.0
                tau_k = a_k = 0.0
                for _ in range(_JERK_ROUNDS):
                    tau_k = h_k / max(math.sqrt(u_k) + v_next, _V_REST_MPS) + extra
                    a_k = max(-d_max, a_next - half_j * (tau_k + tau_next))
                    u_prev, u_k = u_k, max(u_next - h_k * a_k, 0.0)
                    if u_k == u_prev:  # a fixed point: the remaining rounds repeat it
                        break
                if u_k >= u_at[k] or k == 0:  # merged into the profile, or at the current speed
                    break
                ramp[k] = min(ramp[k], u_k)
                if a_k <= -d_max:
                    line_key[k] = min(line_key[k], u_k + 2.0 * d_max * s_at[k])
                    break
                k, u_next, a_next, tau_next = k - 1, u_k, a_k, tau_k
        line = np.minimum.accumulate(line_key[::-1])[::-1] - 2.0 * self.d_max * self.s
        return np.asarray(np.minimum(np.minimum(u, ramp), line), dtype=np.float64)

    def forward(self, v_sq: FloatArray) -> FloatArray:
        """Eq. (2) forward pass with eq. (3) at the start of each acceleration line.

        From a point where the profile starts to accelerate, the greedy jerk-limited ramp (from the
        acceleration before it, a0 at the start) is built until the acceleration reaches a_max; the
        rest of the line is shifted to continue from there. Point 0 keeps the current speed.
        """
        u = forward_pass_sq(v_sq, self.s, self.a_max)
        acc = np.diff(u) / self.h
        tau = self._segment_times(u)
        n = self.n
        acc_before = np.concatenate(([self.a0], acc[:-1]))  # before point c = 0 .. n-2
        tau_before = np.concatenate(([0.0], tau[:-1]))
        c = np.arange(n - 1)
        jump = acc[c] - acc_before
        allowance = 0.5 * self.j * (tau_before + tau)
        src = c[(acc > 0.0) & (jump > allowance + _JERK_SLACK)]
        if src.size == 0:
            return u
        ramp = np.full(n, np.inf)
        line_key = np.full(n, np.inf)
        h, u_at, s_at, fixed = self.h.tolist(), u.tolist(), self.s.tolist(), self.fixed.tolist()
        half_j, a_max, tau_first = 0.5 * self.j, self.a_max, self.tau_before
        for c0 in src.tolist():  # each ramp walks on its own (scalar: a few points, ~1 us a step)
            k, u_k, a_prev, tau_prev = c0, u_at[c0], float(acc_before[c0]), float(tau_before[c0])
            while True:
                v_k, h_k, u_next = math.sqrt(u_k), h[k], u_at[k + 1]
                extra = tau_first if k == 0 else 0.0
                tau_k = a_k = 0.0
                for _ in range(_JERK_ROUNDS):
                    tau_k = h_k / max(v_k + math.sqrt(u_next), _V_REST_MPS) + extra
                    a_k = min(a_max, a_prev + half_j * (tau_prev + tau_k))
                    u_prev, u_next = u_next, max(u_k + h_k * a_k, 0.0)
                    if u_next == u_prev:  # a fixed point: the remaining rounds repeat it
                        break
                if u_next >= u_at[k + 1] or fixed[k + 1]:  # merged into the profile, or a held point
                    break
                ramp[k + 1] = min(ramp[k + 1], u_next)
                if a_k >= a_max:
                    line_key[k + 1] = min(line_key[k + 1], u_next - 2.0 * a_max * s_at[k + 1])
                    break
                if k + 2 >= n:
                    break
                k, u_k, a_prev, tau_prev = k + 1, u_next, a_k, tau_k
        line = np.minimum.accumulate(line_key) + 2.0 * self.a_max * self.s
        return np.asarray(np.minimum(np.minimum(u, ramp), line), dtype=np.float64)

    def step(self, v_sq: FloatArray, v_sq_floor: FloatArray) -> FloatArray:
        """One eq. (3) step: the same array when no speed can be lowered to fix a violation."""
        acc_before, acc_after, allowance, excess = self.violations(v_sq)
        bad = np.flatnonzero(excess > _JERK_SLACK * np.maximum(allowance, 1.0))
        jump = acc_after[bad] - acc_before[bad]
        drop = jump < 0.0
        # A drop at point 0 needs a higher speed at point 1: not fixable by lowering.
        keep = ~(drop & (bad == 0))
        bad, drop = bad[keep], drop[keep]
        if bad.size == 0:
            return v_sq
        concave = bad[drop & ~self.fixed[bad]]
        out = self._round_concave(v_sq) if concave.size else v_sq.copy()
        convex = bad[~drop]
        if convex.size:
            self._lower_neighbours(v_sq, convex, acc_before[convex], acc_after[convex], v_sq_floor, out)
        np.maximum(out, v_sq_floor, out=out)
        return out

    def _round_concave(self, v_sq: FloatArray) -> FloatArray:
        """Greatest v^2 <= v_sq with J >= -j_max at every interior point, segment times frozen.

        With tau frozen the condition is linear: the slopes 2 A_k plus the running sum of the
        allowances 2 j tau_mean must not decrease, i.e. v^2 + q is convex for a fixed q. The greatest
        convex minorant comes from a weighted isotonic regression of its slopes (pool adjacent
        violators). The times are taken from the speeds of the previous round (the first from the
        given, higher speeds, which is conservative); an odd number of rounds ends conservative.
        """
        lowered = v_sq
        rise = np.diff(v_sq) / self.ds
        for _ in range(_JERK_ROUNDS):
            v = np.sqrt(lowered)
            v_sum = v[:-1] + v[1:]
            with np.errstate(divide="ignore"):
                tau = np.where(v_sum > _V_REST_MPS, self.h / v_sum, np.inf)
            tau[0] += self.tau_before
            allowance = np.concatenate(([0.0], np.cumsum(self.j * (tau[:-1] + tau[1:]))))
            slope = rise + allowance
            if not np.all(np.isfinite(slope)):
                return v_sq.copy()
            # Point 0's own condition bounds the first slope from below; it enters as a leading
            # element of overwhelming weight. If that pushes the profile above v_sq, no profile from
            # the current state keeps it: fall back to rounding the interior points only.
            first_min = 2.0 * (self.a0 - 0.5 * self.j * tau[0])
            pooled = isotonic_regression(np.concatenate(([first_min], slope)), weights=self.w_start).x[1:]
            candidate = v_sq + np.concatenate(([0.0], np.cumsum(self.ds * (pooled - slope))))
            if np.any(candidate > v_sq + _V_SQ_SLACK * (1.0 + v_sq)):
                pooled = isotonic_regression(slope, weights=self.ds).x
                candidate = v_sq + np.concatenate(([0.0], np.cumsum(self.ds * (pooled - slope))))
            lowered = np.clip(candidate, 0.0, v_sq)
        return np.asarray(lowered, dtype=np.float64)

    def _lower_neighbours(self, v_sq: FloatArray, k: NDArray[np.intp], acc_a: FloatArray, acc_b: FloatArray,
                          v_sq_floor: FloatArray, out: FloatArray) -> None:
        n = self.n
        ip, iq = np.maximum(k - 1, 0), np.minimum(k + 1, n - 1)
        prev_fixed = (k == 0) | self.fixed[ip]
        next_fixed = (k + 1 >= n) | self.fixed[iq]
        # Share of the excess taken by lowering the next point: all when accelerating, none when
        # braking, split in proportion at a turn from braking to accelerating.
        span = acc_b - acc_a
        share = np.where(acc_a >= 0.0, 1.0, np.where(acc_b <= 0.0, 0.0, acc_b / np.where(span > 0, span, 1.0)))
        h_a = np.where(prev_fixed, 0.0, self.h_ext[k])
        h_b = np.where(next_fixed, 0.0, self.h_ext[k + 1])
        u_prev, u_next, v_mid = v_sq[ip], v_sq[iq], np.sqrt(v_sq[k])
        # How far each neighbour may go down (in acceleration units) before the hardest braking.
        with np.errstate(divide="ignore", invalid="ignore"):
            room_prev = np.where(prev_fixed, 0.0, (u_prev - v_sq_floor[ip]) / h_a)
            room_next = np.where(next_fixed, 0.0, (u_next - v_sq_floor[iq]) / h_b)
        room_prev, room_next = np.maximum(room_prev, 0.0), np.maximum(room_next, 0.0)
        after_first = (k == 1) * self.tau_before
        at_first = (k == 0) * self.tau_before
        new_prev, new_next = u_prev, u_next
        for _ in range(_JERK_ROUNDS):
            tau_a = np.where(k == 0, 0.0, self.h_ext[k] / np.maximum(np.sqrt(new_prev) + v_mid, _V_REST_MPS))
            tau_b = np.where(k + 1 >= n, 0.0, self.h_ext[np.minimum(k + 1, n - 1)]
                             / np.maximum(v_mid + np.sqrt(new_next), _V_REST_MPS))
            excess = np.maximum(acc_b - acc_a - 0.5 * self.j * (tau_a + after_first + tau_b + at_first), 0.0)
            d_prev = np.minimum((1.0 - share) * excess, room_prev)
            d_next = np.minimum(excess - d_prev, room_next)
            d_prev = np.minimum(excess - d_next, room_prev)
            new_prev = np.maximum(u_prev - h_a * d_prev, 0.0)
            new_next = np.maximum(u_next - h_b * d_next, 0.0)
        np.minimum.at(out, iq[~next_fixed], new_next[~next_fixed])
        np.minimum.at(out, ip[~prev_fixed], new_prev[~prev_fixed])


def hardest_braking_sq(s_m: FloatArray, v0_mps: float, a0_mps2: float, d_max_mps2: float,
                       j_max_mps3: float | None = None, tau_before_s: float = 0.0) -> FloatArray:
    """v^2 when braking as hard as eq. (2) (and eq. (3) with ``j_max_mps3``) allow from (v0, a0).

    No plan from this state can be slower anywhere, so the iteration never lowers speeds below it;
    it is 0 from where the vehicle could stand still. Sequential, but only up to that point.
    """
    n = s_m.size
    out = np.zeros(n)
    out[0] = v0_mps**2
    if v0_mps <= 0.0:
        return out
    h = 2.0 * np.diff(s_m)
    acc_prev, tau_prev = float(a0_mps2), 0.0
    for i in range(n - 1):
        u_i = float(out[i])
        v_i = u_i**0.5
        h_i = float(h[i])
        extra = tau_before_s if i == 0 else 0.0
        w, w_sq, acc, tau_i = v_i, u_i, -d_max_mps2, 0.0
        for _ in range(8 if j_max_mps3 is not None else 1):
            tau_i = h_i / max(v_i + w, _V_REST_MPS) + extra
            acc = -d_max_mps2 if j_max_mps3 is None else max(-d_max_mps2,
                                                             acc_prev - 0.5 * j_max_mps3 * (tau_prev + tau_i))
            w_sq = u_i + h_i * acc
            if w_sq <= 0.0:
                break
            w, w_before = w_sq**0.5, w
            if w == w_before:  # a fixed point: the remaining rounds repeat it
                break
        if w_sq <= 0.0:
            break
        out[i + 1] = w_sq
        acc_prev, tau_prev = acc, tau_i
    return out


def _validate_inputs(s: FloatArray, kappa: FloatArray, v0_mps: float, a0_mps2: float) -> None:
    if s.ndim != 1 or kappa.shape != s.shape:
        raise InputError(f"plan_speed: s_m and curvature_1pm must be 1-D of equal length, got {s.shape}, {kappa.shape}")
    if s.size < 2:
        raise InputError(f"plan_speed: needs at least 2 path points, got {s.size}")
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(kappa))):
        raise InputError("plan_speed: s_m / curvature_1pm contain NaN/Inf")
    if np.any(np.diff(s) <= 0.0):
        raise InputError(f"plan_speed: s_m must increase strictly (at index {int(np.argmax(np.diff(s) <= 0)) + 1})")
    if not (np.isfinite(v0_mps) and v0_mps >= 0.0):
        raise InputError(f"plan_speed: initial speed v0_mps must be finite and >= 0, got {v0_mps!r}")
    if not np.isfinite(a0_mps2):
        raise InputError(f"plan_speed: initial acceleration a0_mps2 must be finite, got {a0_mps2!r}")


def _truncate_at_stop(s: FloatArray, kappa: FloatArray, v_max: FloatArray | None, stop_at_s_m: float,
                      min_segment_m: float) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Cut the path at the stop, adding a point there (or snapping to a point closer than min_segment)."""
    if not np.isfinite(stop_at_s_m) or stop_at_s_m <= s[0] or stop_at_s_m > s[-1] + min_segment_m:
        raise InputError(f"plan_speed: stop_at_s_m={stop_at_s_m!r} is not on the path ({s[0]:.3f} .. {s[-1]:.3f} m]")
    last = int(np.searchsorted(s, stop_at_s_m, side="right"))  # points s < or == stop kept
    keep = s[:last]
    if keep.size and stop_at_s_m - keep[-1] < min_segment_m and keep.size >= 2:
        cut = last
        s_out = s[:cut].copy()
        s_out[-1] = stop_at_s_m
        return s_out, kappa[:cut], None if v_max is None else v_max[:cut]
    k_stop = float(np.interp(stop_at_s_m, s, kappa))
    s_out = np.append(keep, stop_at_s_m)
    kappa_out = np.append(kappa[:last], k_stop)
    v_out = None if v_max is None else np.append(v_max[:last], np.interp(stop_at_s_m, s, v_max))
    return s_out, kappa_out, v_out


def plan_speed(s_m: ArrayLike, curvature_1pm: ArrayLike, params: PlannerParams, v0_mps: float = 0.0,
               a0_mps2: float = 0.0, v_max_mps: ArrayLike | None = None, stop_at_s_m: float | None = None,
               jerk_limit: bool | None = None, tau_before_s: float = 0.0) -> SpeedProfile:
    """Plan speeds over path points from the current state: eq. (1)-(3) iterated to a fixpoint.

    ``v_max_mps``: per-point speed limits (combined with ``params.v_max_mps``). ``stop_at_s_m``:
    the plan stops (v = 0, a = 0) there and ends there. ``jerk_limit`` overrides ``params.jerk_limit``.
    ``tau_before_s``: time already spent at ``a0_mps2`` on the path segment the plan starts in (see
    ``point_jerks_mps3``); the local planner sets it when replanning between path points.
    The current speed is kept as the first point's speed even when it breaks eq. (1): the plan then
    brakes as hard as allowed and reports ``initial_speed_feasible=False``.
    """
    s = np.asarray(s_m, dtype=np.float64)
    kappa = np.asarray(curvature_1pm, dtype=np.float64)
    v0, a0 = float(v0_mps), float(a0_mps2)
    _validate_inputs(s, kappa, v0, a0)
    v_cap: FloatArray | None = None
    if v_max_mps is not None:
        v_cap = np.asarray(v_max_mps, dtype=np.float64)
        if v_cap.shape != s.shape:
            raise InputError(f"plan_speed: v_max_mps must have one value per point ({s.size}), got {v_cap.shape}")
        if not np.all(np.isfinite(v_cap)) or np.any(v_cap < 0.0):
            raise InputError("plan_speed: v_max_mps must be finite and >= 0")
    ends_at_stop = stop_at_s_m is not None
    if stop_at_s_m is not None:
        s, kappa, v_cap = _truncate_at_stop(s, kappa, v_cap, float(stop_at_s_m), params.min_segment_m)
    if v0 <= _V_REST_MPS:
        # Standing: a measured negative acceleration cannot continue (tracks do not reverse here).
        a0 = max(a0, 0.0)
    use_jerk = params.jerk_limit if jerk_limit is None else jerk_limit
    tau_before = float(tau_before_s)
    if not (np.isfinite(tau_before) and tau_before >= 0.0):
        raise InputError(f"plan_speed: tau_before_s must be finite and >= 0, got {tau_before_s!r}")

    v_limit = speed_limit_mps(kappa, params, v_cap)
    u_limit = v_limit**2
    if ends_at_stop:
        u_limit[-1] = 0.0
    if np.any((u_limit[1:-1] <= 0.0) & ((u_limit[:-2] <= 0.0) | (u_limit[2:] <= 0.0))):
        raise InputError("plan_speed: v_max_mps is 0 at two neighbouring points inside the path (a plan cannot "
                         "pass there); end the plan at a stop instead")
    notes: list[str] = []
    j_max = params.j_max_mps3 if use_jerk else None
    u, iterations, converged = _iterate(s, u_limit, params, v0, a0, j_max, ends_at_stop, tau_before)
    rest = np.flatnonzero((u[1:-1] <= 0.0) & (u[2:] <= 0.0)) + 1
    if rest.size:
        # The current braking cannot be eased off (eq. 3) before the vehicle stands still: the
        # plan stops there and starts again from rest.
        k = int(rest[0])
        notes.append(f"the current deceleration cannot be eased off before standing still: stops at "
                     f"s = {s[k]:.3f} m and starts again")
        again = plan_speed(s[k:], kappa[k:], params, v0_mps=0.0, a0_mps2=0.0,
                           v_max_mps=None if v_cap is None else v_cap[k:],
                           stop_at_s_m=float(s[-1]) if ends_at_stop else None, jerk_limit=use_jerk)
        v = np.concatenate((np.sqrt(np.maximum(u[:k + 1], 0.0)), again.v_mps[1:]))
        v[0] = v0
        if again.n_points == 1:  # too close to the stop to start again: the plan ends standing here
            s, kappa, v_limit = s[:k + 1], kappa[:k + 1], v_limit[:k + 1]
        return _profile(s, v, kappa, v_limit, iterations + again.iterations, converged and again.converged,
                        False, ends_at_stop, v0, [*notes, *again.message.split("; ")] if again.message else notes,
                        a0, tau_before)
    # The plan keeps eq. (1) and the stop unless the current state made that impossible.
    feasible = bool(np.all(u[1:] <= u_limit[1:] * (1.0 + _V_SQ_SLACK) + _V_SQ_SLACK)
                    and v0 <= v_limit[0] * (1.0 + _V_SQ_SLACK))
    unplanned_rest = np.flatnonzero((u[1:] <= 0.0) & (u_limit[1:] > 0.0)) + 1
    if unplanned_rest.size:
        feasible = False
        notes.append(f"the current deceleration cannot be eased off before standing still (at s = "
                     f"{s[unplanned_rest[0]]:.3f} m)")
    if j_max is not None and feasible:
        # Eq. (3) everywhere: what the lowering steps could not fix comes from the current state.
        limiter = _JerkLimiter(s, j_max, a0, ends_at_stop, tau_before, params.a_max_mps2, params.d_max_mps2)
        _, _, allowance, excess = limiter.violations(u)
        feasible = not bool(np.any(excess > _JERK_SLACK * np.maximum(allowance, 1.0) + 1e-9))
    v = np.sqrt(np.maximum(u, 0.0))
    v[0] = v0
    return _profile(s, v, kappa, v_limit, iterations, converged, feasible, ends_at_stop, v0, notes, a0, tau_before)


def _iterate(s: FloatArray, u_limit: FloatArray, params: PlannerParams, v0: float, a0: float,
             j_max: float | None, ends_at_stop: bool, tau_before: float) -> tuple[FloatArray, int, bool]:
    """Eq. (1)-(3) to a fixpoint on v^2 from the eq. (1) limits; returns (v^2, iterations, converged)."""
    floor = hardest_braking_sq(s, v0, a0, params.d_max_mps2, j_max, tau_before)
    u = u_limit.copy()
    u[0] = v0**2
    if j_max is None:
        return _accel_limited_sq(u, s, params, floor, v0), 1, True
    limiter = _JerkLimiter(s, j_max, a0, ends_at_stop, tau_before, params.a_max_mps2, params.d_max_mps2)
    iterations = 0
    while iterations < params.max_iterations:
        iterations += 1
        previous = u
        u = np.maximum(limiter.backward(u), floor)
        u[0] = v0**2
        u = limiter.forward(u)
        lowered = limiter.step(u, floor)
        if lowered is u:
            return u, iterations, True
        change = float(np.max(np.abs(np.sqrt(lowered) - np.sqrt(previous))))
        u = lowered
        if change <= params.tolerance_mps:
            # Changes below the tolerance: finish with the exact eq. (2) passes (their changes are as small).
            return _accel_limited_sq(u, s, params, floor, v0), iterations, True
    return u, iterations, False


def _accel_limited_sq(v_sq: FloatArray, s: FloatArray, params: PlannerParams, floor: FloatArray,
                      v0: float) -> FloatArray:
    """Eq. (2) both ways with the first point held at the current speed and no braking beyond the hardest."""
    u = np.maximum(backward_pass_sq(v_sq, s, params.d_max_mps2), floor)
    u[0] = v0**2
    return forward_pass_sq(u, s, params.a_max_mps2)


def _profile(s: FloatArray, v: FloatArray, kappa: FloatArray, v_limit: FloatArray, iterations: int,
             converged: bool, feasible: bool, ends_at_stop: bool, v0: float, notes: list[str], a0: float,
             tau_before: float) -> SpeedProfile:
    tau = segment_times_s(s, v)
    if v0 == 0.0 and ends_at_stop and not np.any(v > 0.0):
        # Standing just before the stop, too close to start (jerk-limited) and stop again: stay.
        s, v, kappa, v_limit, tau = s[:1], v[:1], kappa[:1], v_limit[:1], tau[:0]
        notes = [*notes, "standing: the stop ahead is too close to move to"]
    if not np.all(np.isfinite(tau)):
        raise InputError("plan_speed: the plan stands still before its end (a segment with zero speed at both "
                         "ends)")
    t = np.concatenate(([0.0], np.cumsum(tau)))
    acc = segment_accelerations_mps2(s, v)
    a = np.append(acc, 0.0 if ends_at_stop or acc.size == 0 else acc[-1])
    messages = list(notes)
    if not feasible:
        messages.append(f"initial speed {v0:.3f} m/s exceeds what the path ahead allows; braking as hard as allowed")
    if not converged:
        messages.append(f"no fixpoint within {iterations} iterations")
    return SpeedProfile(s_m=s, v_mps=v, a_mps2=a, t_s=t, curvature_1pm=kappa, v_limit_mps=v_limit,
                        iterations=iterations, converged=converged, initial_speed_feasible=feasible,
                        ends_at_stop=ends_at_stop, message="; ".join(messages), a0_mps2=a0, tau_before_s=tau_before)
