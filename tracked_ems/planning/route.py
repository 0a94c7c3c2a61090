"""The mission route, and the nominal schedule of the rest of it from where the vehicle is.

A route is what a mission plan holds: points by arc length with curvature, map grade and
speed limits, and the stops with their assumed dwell (a path route); or the scheduled speed
over time (a trace route: each point has a scheduled time). It never holds the true terrain
resistance or the true dwell times: the vehicle only estimates or assumes those.

``schedule`` turns the rest of a route into the speed the vehicle is expected to have at each
control step: for a path, the project's own speed planner (eq. 1-3) from the vehicle's state to
the next stop, then the assumed dwell, then from rest to the stop after it, and so on; for a
trace, the scheduled speeds from the vehicle's time on the route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.planning.curvature import arc_length_on_path_m
from tracked_ems.planning.params import PlannerParams
from tracked_ems.planning.speed_planner import plan_speed

FloatArray = NDArray[np.float64]

MAX_GRADE_RAD = math.pi / 4
STOP_CLEARANCE_M = 1.0  # a stop closer behind or ahead than this counts as the one the vehicle stands at
PLAN_SPACING_M = 5.0  # route segments longer than this are subdivided for the speed plan (eq. 2-3 need points)
STANDSTILL_CREEP_M = 1e-6  # arc length a scheduled route adds where it stands (its arc length rises strictly)
# Where the vehicle is searched for on the route, around its last known arc length (behind, ahead): far
# more than a control period's drive, far less than a lap, so a route that laps a loop keeps the lap.
PROJECTION_WINDOW_M = (20.0, 200.0)


@dataclass(frozen=True)
class Route:
    """A mission route by arc length (``s_m`` from 0, strictly increasing).

    ``stops_s_m``/``dwell_s``: where the vehicle must stop and how long it is assumed to stand
    there; a path route always ends with a stop at its last point (added if missing).
    ``schedule_t_s``: a trace route's scheduled time at each point (non-decreasing; equal
    times only where the speed is 0, i.e. a stop); None for a path route, whose speeds the
    planner chooses. ``x_m``/``y_m``: the points' positions in the route's frame, when known (a
    route received from the autonomy stack), to place the vehicle on it (:func:`route_arc_length_m`).
    """

    route_id: str
    s_m: FloatArray
    curvature_1pm: FloatArray
    grade_rad: FloatArray
    v_max_mps: FloatArray | None = None
    stops_s_m: FloatArray = field(default_factory=lambda: np.zeros(0))
    dwell_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    schedule_t_s: FloatArray | None = None
    x_m: FloatArray | None = None
    y_m: FloatArray | None = None

    def __post_init__(self) -> None:
        s = self.s_m
        n = s.size
        if n < 2 or not np.all(np.isfinite(s)) or np.any(np.diff(s) <= 0.0):
            raise InputError(f"route {self.route_id!r}: needs >= 2 points with finite, strictly increasing arc length")
        if (self.x_m is None) != (self.y_m is None):
            raise InputError(f"route {self.route_id!r}: positions need both x_m and y_m")
        for name in ("curvature_1pm", "grade_rad", "v_max_mps", "schedule_t_s", "x_m", "y_m"):
            values = getattr(self, name)
            if values is None:
                continue
            if values.shape != (n,) or not np.all(np.isfinite(values)):
                raise InputError(f"route {self.route_id!r}: {name} needs {n} finite values")
        if np.any(np.abs(self.grade_rad) >= MAX_GRADE_RAD):
            raise InputError(f"route {self.route_id!r}: grade must be within +-pi/4")
        if self.v_max_mps is not None and np.any(self.v_max_mps < 0.0):
            raise InputError(f"route {self.route_id!r}: speed limits must be >= 0")
        if self.schedule_t_s is not None and np.any(np.diff(self.schedule_t_s) < 0.0):
            raise InputError(f"route {self.route_id!r}: scheduled times must not decrease")
        if self.stops_s_m.shape != self.dwell_s.shape or not np.all(np.isfinite(self.stops_s_m)) or \
                not np.all(np.isfinite(self.dwell_s)) or np.any(self.dwell_s < 0.0):
            raise InputError(f"route {self.route_id!r}: stops need one finite dwell >= 0 each")

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1] - self.s_m[0])

    @property
    def scheduled(self) -> bool:
        return self.schedule_t_s is not None


def route_arc_length_m(route: Route, x_m: float, y_m: float, near_s_m: float | None = None) -> float:
    """The arc length on ``route`` of the position (``x_m``, ``y_m``): the nearest point of the route's
    polyline (Frenet s), clamped to the route.

    With ``near_s_m`` (the last known arc length) only ``PROJECTION_WINDOW_M`` around it is searched
    and the result never falls behind it: progress along a mission route is monotone, and where a
    route comes back over itself (laps of a closed loop, an out-and-back) the vehicle stays on the
    pass it is driving. Without it the whole route is searched; of equally near points, the first."""
    if route.x_m is None or route.y_m is None:
        raise InputError(f"route {route.route_id!r}: no positions to place the vehicle on")
    if not (math.isfinite(x_m) and math.isfinite(y_m)):
        raise InputError(f"route {route.route_id!r}: the vehicle's position must be finite, got ({x_m}, {y_m})")
    s = arc_length_on_path_m(x_m, y_m, route.x_m, route.y_m, route.s_m, near_s_m, PROJECTION_WINDOW_M)
    if near_s_m is not None:
        s = max(s, near_s_m)
    return min(max(s, float(route.s_m[0])), float(route.s_m[-1]))


@dataclass(frozen=True)
class Schedule:
    """The nominal rest of the route on the control grid: N steps of ``dt_s`` from the vehicle.

    ``s_m``/``v_mps`` at the step boundaries (route arc length, the vehicle's position first),
    ``grade_rad``/``curvature_1pm`` at each step's mid position.
    """

    dt_s: float
    s_m: FloatArray  # (N+1,)
    v_mps: FloatArray  # (N+1,)
    grade_rad: FloatArray  # (N,)
    curvature_1pm: FloatArray  # (N,)

    @property
    def n_steps(self) -> int:
        return int(self.grade_rad.size)


def schedule(route: Route, s_now_m: float, v_now_mps: float, params: PlannerParams, dt_s: float,
             max_steps: int, t_route_s: float = 0.0) -> Schedule:
    """The rest of ``route`` from the vehicle (position ``s_now_m``, speed ``v_now_mps``; a trace
    route also needs the time on the route ``t_route_s``), at most ``max_steps`` steps of ``dt_s``."""
    if not (math.isfinite(s_now_m) and math.isfinite(v_now_mps) and math.isfinite(t_route_s)):
        raise InputError("route schedule: the vehicle's position, speed and time must be finite")
    if not dt_s > 0.0 or max_steps < 1:
        raise InputError(f"route schedule: need dt_s > 0 and max_steps >= 1, got {dt_s}, {max_steps}")
    s0 = min(max(float(s_now_m), float(route.s_m[0])), float(route.s_m[-1]))
    if route.schedule_t_s is not None:
        t, s = _trace_points(route, s0, t_route_s)
    else:
        t, s = _path_points(route, s0, abs(float(v_now_mps)), params)
    grid = dt_s * np.arange(int(min(max_steps, max(math.ceil(t[-1] / dt_s - 1e-9), 1))) + 1)
    s_grid = np.interp(grid, t, s)
    v_grid = np.gradient(s_grid, dt_s) if s_grid.size > 2 else np.full(s_grid.size, (s_grid[-1] - s_grid[0]) / dt_s)
    v_grid = np.maximum(v_grid, 0.0)
    v_grid[0] = abs(float(v_now_mps))
    mid = 0.5 * (s_grid[:-1] + s_grid[1:])
    return Schedule(dt_s, s_grid, v_grid, np.interp(mid, route.s_m, route.grade_rad),
                    np.interp(mid, route.s_m, route.curvature_1pm))


def _trace_points(route: Route, s0: float, t_route_s: float) -> tuple[FloatArray, FloatArray]:
    """(time from now, arc length) of the scheduled points after ``t_route_s``, shifted to start at ``s0``."""
    assert route.schedule_t_s is not None
    times = route.schedule_t_s - route.schedule_t_s[0]
    start = min(max(t_route_s, 0.0), float(times[-1]))
    s_start = float(np.interp(start, times, route.s_m))
    later = times > start
    t = np.concatenate([[0.0], times[later] - start])
    s = np.concatenate([[s0], route.s_m[later] - s_start + s0])
    if t.size < 2:  # the schedule is over: standing
        t, s = np.array([0.0, 1.0]), np.array([s0, s0])
    return t, s


def _path_points(route: Route, s0: float, v0: float, params: PlannerParams) -> tuple[FloatArray, FloatArray]:
    """(time from now, arc length) of the planned speed profile from stop to stop, dwell included."""
    stops = np.append(route.stops_s_m, route.s_m[-1])
    dwell = np.append(route.dwell_s, 0.0)
    order = np.argsort(stops, kind="stable")
    stops, dwell = stops[order], dwell[order]
    ahead = stops > s0 + STOP_CLEARANCE_M
    times: list[FloatArray] = [np.zeros(1)]
    dists: list[FloatArray] = [np.array([s0])]
    t_end, start, v_start = 0.0, s0, v0
    for stop, wait in zip(stops[ahead], dwell[ahead], strict=True):
        if stop - start < params.min_segment_m:
            continue
        inner = (route.s_m > start + params.min_segment_m) & (route.s_m < stop - params.min_segment_m)
        s_seg = _refined(np.concatenate([[start], route.s_m[inner], [stop]]))
        kappa = np.interp(s_seg, route.s_m, route.curvature_1pm)
        v_cap = None if route.v_max_mps is None else np.interp(s_seg, route.s_m, route.v_max_mps)
        profile = plan_speed(s_seg, kappa, params, v0_mps=min(v_start, params.v_max_mps), v_max_mps=v_cap,
                             stop_at_s_m=float(stop))
        times.append(t_end + profile.t_s[1:])
        dists.append(profile.s_m[1:])
        t_end += float(profile.t_s[-1])
        if wait > 0.0:
            t_end += float(wait)
            times.append(np.array([t_end]))
            dists.append(np.array([float(stop)]))
        start, v_start = float(stop), 0.0
    t, s = np.concatenate(times), np.concatenate(dists)
    if t.size < 2:
        t, s = np.array([0.0, 1.0]), np.array([s0, s0])
    return t, s


def _refined(s_m: FloatArray) -> FloatArray:
    """``s_m`` with points added so that no segment is longer than ``PLAN_SPACING_M``."""
    pieces = np.maximum(np.ceil(np.diff(s_m) / PLAN_SPACING_M), 1.0).astype(np.int64)
    if np.all(pieces == 1):
        return s_m
    parts = [np.linspace(a, b, k, endpoint=False) for a, b, k in zip(s_m[:-1], s_m[1:], pieces, strict=True)]
    return np.concatenate([*parts, s_m[-1:]])
