"""Local replanning: plan the window ahead of the vehicle from its current state, every cycle.

Each plan starts exactly at the vehicle's arc-length position with its speed and acceleration and
covers ``params.window_m`` ahead (wrapping around a closed loop; up to the end of an open path,
where the vehicle stops). A stop ahead within the window ends the plan there with v = 0. Since each
plan starts from the state the previous plan led to, successive plans join smoothly.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.errors import InputError
from tracked_ems.planning.curvature import PathGeometry
from tracked_ems.planning.params import PlannerParams
from tracked_ems.planning.resample import profile_from_speeds, speed_at_times
from tracked_ems.planning.speed_planner import SpeedProfile, plan_speed, speed_limit_mps

FloatArray = NDArray[np.float64]


def stops_from_dwell(geometry: PathGeometry, stop_dwell_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Stop positions (arc length of the kept points) and dwell times from a per-input-point dwell array.

    A scenario's ``stop_s`` column is a dwell time per input point, 0 where there is no stop.
    """
    dwell = np.asarray(stop_dwell_s, dtype=np.float64)
    if dwell.shape != (geometry.n_input_points,):
        raise InputError(f"stop dwell: expected {geometry.n_input_points} values, got shape {dwell.shape}")
    if not np.all(np.isfinite(dwell)) or np.any(dwell < 0.0):
        raise InputError("stop dwell: times must be finite and >= 0")
    per_point = np.maximum.reduceat(dwell, geometry.input_index)
    where = per_point > 0.0
    return geometry.s_m[where].copy(), per_point[where]


class LocalPlanner:
    """Plans the window ahead of the vehicle on one path; construction precomputes the path arrays."""

    def __init__(self, geometry: PathGeometry, params: PlannerParams, v_max_mps: ArrayLike | None = None,
                 stops_s_m: Sequence[float] | ArrayLike = ()) -> None:
        self.geometry = geometry
        self.params = params
        n = geometry.n_points
        if v_max_mps is None:
            self._v_max: FloatArray | None = None
        else:
            v_max = np.asarray(v_max_mps, dtype=np.float64)
            if v_max.shape != (n,):
                raise InputError(f"LocalPlanner: v_max_mps needs one value per geometry point ({n}), got {v_max.shape}")
            if not np.all(np.isfinite(v_max)) or np.any(v_max < 0.0):
                raise InputError("LocalPlanner: v_max_mps must be finite and >= 0")
            self._v_max = v_max
        stops = np.sort(np.asarray(stops_s_m, dtype=np.float64).ravel())
        if stops.size and (not np.all(np.isfinite(stops)) or stops[0] < 0.0 or stops[-1] > geometry.length_m):
            raise InputError(f"LocalPlanner: stops must lie on the path [0, {geometry.length_m:.3f}] m, got {stops}")
        self.stops_s_m = stops
        # A fixed grid no coarser than grid_spacing_m (curvature and caps interpolated): the jerk
        # of eq. (3) is resolved finely enough near stops, and successive plans share their points.
        s, kappa, v_cap = _refined(geometry, params.grid_spacing_m, self._v_max)
        if geometry.closed:
            laps = int(np.ceil(params.window_m / geometry.length_m)) + 2
            offsets = geometry.length_m * np.arange(laps)
            self._s = (s[None, :] + offsets[:, None]).ravel()
            self._kappa = np.tile(kappa, laps)
            self._vmax_ext = None if v_cap is None else np.tile(v_cap, laps)
            self._stops_ext = (stops[None, :] + offsets[:, None]).ravel() if stops.size else stops
        else:
            self._s, self._kappa, self._vmax_ext, self._stops_ext = s, kappa, v_cap, stops
        self._end_m = float(self._s[-1]) if not geometry.closed else np.inf
        # Eq. (1) limit per point (curvature, global and per-point caps), for the window's caps.
        self._v_limit_ext = speed_limit_mps(self._kappa, params, self._vmax_ext)
        self._u_limit_ext = self._v_limit_ext**2
        self._last: tuple[bytes, SpeedProfile] | None = None  # the last plan and its state, bit for bit

    def _position(self, s_now_m: float) -> float:
        if not np.isfinite(s_now_m):
            raise InputError(f"LocalPlanner: position s_now_m must be finite, got {s_now_m!r}")
        if self.geometry.closed:
            return float(s_now_m % self.geometry.length_m)
        if s_now_m < 0.0 or s_now_m > self._end_m + self.params.min_segment_m:
            raise InputError(f"LocalPlanner: position {s_now_m:.3f} m is off the path [0, {self._end_m:.3f}] m")
        return float(min(s_now_m, self._end_m))

    def plan_from(self, s_now_m: float, v_now_mps: float, a_now_mps2: float = 0.0,
                  stop_clearance_m: float | None = None) -> SpeedProfile:
        """Plan from the vehicle's position, speed and acceleration over the window ahead.

        ``s_m`` of the result starts at ``s_now_m`` (reduced modulo the loop length on a closed
        path, so it may exceed ``length_m`` further on). Stops closer ahead than
        ``stop_clearance_m`` (default ``params.min_segment_m``) count as served: a driver that
        has dwelt at a stop passes its stop tolerance here to move on. The same state as the last
        call's (a vehicle standing, as at a stop's dwell) gives the last plan, not planned again.
        """
        p = self.params
        clearance = p.min_segment_m if stop_clearance_m is None else float(stop_clearance_m)
        s0 = self._position(float(s_now_m))
        state = struct.pack("<4d", s0, float(v_now_mps), float(a_now_mps2), clearance)
        if self._last is not None and self._last[0] == state:
            return self._last[1]
        profile = self._plan(s0, float(v_now_mps), float(a_now_mps2), clearance)
        self._last = (state, profile)
        return profile

    def _plan(self, s0: float, v_now_mps: float, a_now_mps2: float, clearance: float) -> SpeedProfile:
        p = self.params
        s_ext = self._s
        horizon = s0 + p.window_m
        stop_at: float | None = None
        ahead = self._stops_ext[(self._stops_ext > s0 + clearance) & (self._stops_ext <= horizon)]
        if ahead.size:
            stop_at = float(ahead[0])
        elif horizon >= self._end_m:
            stop_at = self._end_m  # an open path ends with a stop
        if stop_at is not None and stop_at - s0 < p.min_segment_m:
            return _standing_profile(s0, float(v_now_mps), float(np.interp(s0, s_ext, self._kappa)))
        end = stop_at if stop_at is not None else horizon
        first = int(np.searchsorted(s_ext, s0 + p.min_segment_m, side="left"))
        last = int(np.searchsorted(s_ext, end - p.min_segment_m, side="right"))
        s_win = np.concatenate(([s0], s_ext[first:last], [end]))
        kappa_win = np.interp(s_win, s_ext, self._kappa)
        kappa_win[1:-1] = self._kappa[first:last]
        # Between path points the plan's v^2 is linear in s, so the limit where the vehicle is now
        # is the linear interpolation of the points' eq. (1) limits in v^2 (a curvature interpolated
        # instead would make a vehicle that tracks the last plan look too fast).
        u_limit_now = float(np.interp(s0, s_ext, self._u_limit_ext))
        v_win = np.interp(s_win, s_ext, self._v_limit_ext)
        v_win[0] = np.sqrt(u_limit_now)
        v_win[1:-1] = self._v_limit_ext[first:last]
        kappa_lat_now = p.a_lat_max_mps2 / max(u_limit_now, 1e-300)
        kappa_win[0] = np.copysign(min(abs(kappa_win[0]), kappa_lat_now), kappa_win[0])
        # Time already spent on the path segment the vehicle is in (at its current acceleration).
        behind = int(np.searchsorted(s_ext, s0, side="left")) - 1
        driven = s0 - s_ext[behind] if behind >= 0 else 0.0
        return plan_speed(s_win, kappa_win, p, v0_mps=v_now_mps, a0_mps2=a_now_mps2, v_max_mps=v_win,
                          stop_at_s_m=stop_at, tau_before_s=_time_behind_s(driven, v_now_mps, a_now_mps2))


def _refined(geometry: PathGeometry, spacing_m: float,
             v_max: FloatArray | None) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Path points with each segment split into equal parts no longer than ``spacing_m``."""
    s = geometry.s_m
    s_closed = np.append(s, geometry.length_m) if geometry.closed else s
    parts = np.maximum(np.ceil(np.diff(s_closed) / spacing_m).astype(np.intp), 1)
    start = np.repeat(s_closed[:-1], parts)
    step = np.repeat(np.diff(s_closed) / parts, parts)
    offset = np.arange(parts.sum()) - np.repeat(np.cumsum(parts) - parts, parts)
    fine = start + step * offset
    if not geometry.closed:
        fine = np.append(fine, s[-1])
    period = geometry.length_m if geometry.closed else None
    kappa = np.interp(fine, s, geometry.curvature_1pm, period=period)
    cap = None if v_max is None else np.interp(fine, s, v_max, period=period)
    if np.median(np.diff(fine)) < _GRID_MIN_FRACTION * spacing_m:
        return _thinned(fine, kappa, cap, _GRID_MIN_FRACTION * spacing_m)
    return fine, kappa, cap


# A path sampled much finer than the grid (median step below this share of grid_spacing_m) is
# thinned to about that step: eq. (3)'s jerk ramps are built point by point, so a plan's cost grows
# with the square of the points per metre (a 0.1 m path: ~50 ms a plan). Courses and track centre
# lines (median ~1 m; a few points closer in pivot turns) are planned on their own points.
_GRID_MIN_FRACTION = 0.25


def _thinned(s_m: FloatArray, kappa: FloatArray, cap: FloatArray | None,
             min_step_m: float) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """One point per ``min_step_m`` of arc length (and the last), carrying the tightest limit of the
    points it stands for: the largest |curvature| and the lowest cap (eq. 1 only gets stricter)."""
    bucket = np.floor((s_m - s_m[0]) / min_step_m)
    keep = np.flatnonzero(np.concatenate(([True], np.diff(bucket) > 0.0)))
    if keep[-1] != s_m.size - 1:
        keep = np.append(keep, s_m.size - 1)
    k_hi, k_lo = np.maximum.reduceat(kappa, keep), np.minimum.reduceat(kappa, keep)
    kappa_kept = np.where(k_hi >= -k_lo, k_hi, k_lo)
    cap_kept = None if cap is None else np.minimum.reduceat(cap, keep)
    return s_m[keep], np.asarray(kappa_kept, dtype=np.float64), cap_kept


def _time_behind_s(distance_m: float, v_now_mps: float, a_now_mps2: float) -> float:
    """Time to have driven ``distance_m`` at constant acceleration, ending at the current speed."""
    if distance_m <= 0.0:
        return 0.0
    v_back_sq = v_now_mps**2 - 2.0 * a_now_mps2 * distance_m
    v_back = float(np.sqrt(max(v_back_sq, 0.0)))
    v_sum = v_back + v_now_mps
    return 2.0 * distance_m / v_sum if v_sum > 0.0 else 0.0


def _standing_profile(s_m: float, v_mps: float, curvature_1pm: float) -> SpeedProfile:
    """At a stop (or the end of an open path): a one-point plan holding the current speed."""
    one = np.array([s_m])
    return SpeedProfile(s_m=one, v_mps=np.array([v_mps]), a_mps2=np.zeros(1), t_s=np.zeros(1),
                        curvature_1pm=np.array([curvature_1pm]), v_limit_mps=np.array([v_mps]), iterations=0,
                        converged=True, initial_speed_feasible=v_mps == 0.0, ends_at_stop=True,
                        message="" if v_mps == 0.0 else "at a stop while still moving")


def delayed(profile: SpeedProfile, wait_s: float) -> SpeedProfile:
    """The same profile starting ``wait_s`` later: the vehicle stands at its first point until then."""
    def first_then(first: float, values: np.ndarray) -> np.ndarray:
        return np.concatenate(([first], values))

    return replace(profile, s_m=first_then(profile.s_m[0], profile.s_m), v_mps=first_then(0.0, profile.v_mps),
                   a_mps2=first_then(0.0, profile.a_mps2), t_s=first_then(0.0, profile.t_s + wait_s),
                   curvature_1pm=first_then(profile.curvature_1pm[0], profile.curvature_1pm),
                   v_limit_mps=first_then(profile.v_limit_mps[0], profile.v_limit_mps))


def braking_speeds_mps(v_now_mps: float, d_max_mps2: float, dt_s: float) -> np.ndarray:
    """Speeds every dt from now down to standstill at the planner's deceleration limit."""
    n = int(np.ceil(v_now_mps / (d_max_mps2 * dt_s))) + 1
    return np.asarray(np.maximum(v_now_mps - d_max_mps2 * dt_s * np.arange(n + 1), 0.0), dtype=np.float64)


def stitched_acceleration_mps2(previous: SpeedProfile, elapsed_s: float, dt_s: float) -> float:
    """The acceleration the previous plan meant for now: central difference of its speeds over +-dt
    (sim.drivers' convention: at elapsed = dt, (v(2 dt) - v(0)) / (2 dt))."""
    t_lo, t_hi = max(elapsed_s - dt_s, 0.0), elapsed_s + dt_s
    v_lo, v_hi = speed_at_times(previous, [t_lo, t_hi])
    return float((v_hi - v_lo) / (t_hi - t_lo))


def past_path_end(geometry: PathGeometry, s_now_m: float, min_segment_m: float) -> bool:
    """The vehicle has overshot the stop at the end of the path (by more than a segment's tolerance):
    normal at arrival, and no plan ahead exists (``LocalPlanner.plan_from`` refuses the position)."""
    return bool(s_now_m > geometry.s_m[-1] + min_segment_m)


def braking_profile(v_now_mps: float, d_max_mps2: float, dt_s: float) -> SpeedProfile:
    """Past the path's end: brake to standstill at the deceleration limit, as a time-uniform profile
    (sim.drivers brakes the same way)."""
    return profile_from_speeds(braking_speeds_mps(v_now_mps, d_max_mps2, dt_s), dt_s)


def grade_at_rad(geometry: PathGeometry, grade_per_input_rad: ArrayLike, s_m: ArrayLike) -> FloatArray:
    """Map grade at arc lengths ``s_m`` on the path, linear between the kept points; ``grade_per_input_rad``
    has one value per input path point (a merged point keeps its first input's grade)."""
    grade = np.asarray(grade_per_input_rad, dtype=np.float64)
    if grade.shape != (geometry.n_input_points,):
        raise InputError(f"grade: expected one value per input path point ({geometry.n_input_points}), "
                         f"got shape {grade.shape}")
    return np.asarray(np.interp(np.asarray(s_m, dtype=np.float64), geometry.s_m, grade[geometry.input_index]),
                      dtype=np.float64)
