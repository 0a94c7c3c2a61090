"""Driving a scenario: the plan the autonomy stack makes and the speed the vehicle actually has.

``PathDriver`` replans with the local speed planner every step from the vehicle's state
(towards the next stop) and moves the vehicle with the motion controller of
``sim.motion``; ``TraceDriver`` takes a recorded speed trace as the intention. Both are
step-able, so the offline loop and the plant-sim node run the same code:

    state = driver.initial_state()
    while not state.done:
        plan = driver.plan_speeds_mps(state)   # or the plan received on the topic
        state = driver.step(state, plan)

``drive_scenario`` runs that loop and returns a ``Drive``: everything the plant, the
predictors and the EMS need, per step, with the plan known at each step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.ems.forecast import RoadPreview
from tracked_ems.errors import InputError
from tracked_ems.model.params import VehicleParams, load_powertrain_params
from tracked_ems.planning.curvature import path_geometry
from tracked_ems.planning.local_planner import LocalPlanner, stops_from_dwell
from tracked_ems.planning.params import PlannerParams, load_planner_params
from tracked_ems.planning.resample import speed_at_times
from tracked_ems.planning.route import STANDSTILL_CREEP_M, Route
from tracked_ems.planning.speed_planner import SpeedProfile
from tracked_ems.sim.motion import (
    TERRAIN_SPACING_M,
    DriverParams,
    DriveState,
    Terrain,
    build_terrain,
    load_driver_params,
    track_speed,
    traction_limit_mps2,
)
from tracked_ems.sim.scenario import (
    MAX_CURVATURE_1PM,
    MAX_PATH_LENGTH_M,
    PathScenario,
    Scenario,
    TraceScenario,
)

FloatArray = NDArray[np.float64]

TRACE_STANDSTILL_CREEP_M = STANDSTILL_CREEP_M  # arc length a trace route adds per standing step
TRACE_MIN_TURN_SPEED_MPS = 0.2  # below this mean speed a trace's yaw rate gives no curvature (a pivot turn)


@dataclass(frozen=True)
class Drive:
    """A driven scenario, N steps of dt: speeds at step boundaries, road and plan per step."""

    name: str
    source: str
    dt_s: float
    t_s: FloatArray  # (N+1,)
    v_mps: FloatArray  # (N+1,) actual speed at the step boundaries
    s_m: FloatArray  # (N+1,) distance travelled
    grade_rad: FloatArray  # (N,) means over each step
    rolling_resistance: FloatArray  # (N,)
    yaw_rate_radps: FloatArray  # (N,) v * kappa, mean over the step
    curvature_1pm: FloatArray  # (N,)
    plan_mps: FloatArray  # (N, H_p): planned speeds at t_k + dt ... t_k + H_p dt, known at step k
    preview: RoadPreview | None = None  # nominal grade and curvature along the route (paths only)
    route: Route | None = None  # the mission route as the autonomy stack holds it (assumed dwell, no terrain)

    @property
    def n_steps(self) -> int:
        return int(self.grade_rad.size)

    @property
    def horizon_steps(self) -> int:
        return int(self.plan_mps.shape[1])

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def distance_m(self) -> float:
        return float(self.s_m[-1] - self.s_m[0])

    @property
    def a_mps2(self) -> FloatArray:
        """(N,) mean acceleration over each step."""
        return np.asarray(np.diff(self.v_mps) / self.dt_s, dtype=np.float64)


def _check_plan(plan_speeds_mps: ArrayLike, horizon_steps: int) -> FloatArray:
    plan = np.asarray(plan_speeds_mps, dtype=np.float64).reshape(-1)
    if plan.size < 1:
        raise InputError("plan_speeds_mps is empty: need at least the speed at t + dt")
    if not np.all(np.isfinite(plan)) or np.any(plan < 0.0):
        raise InputError(f"plan_speeds_mps must be finite and >= 0, got {plan}")
    return plan[:horizon_steps]


@dataclass(frozen=True)
class LocalPath:
    """The local path an autonomy stack hands the speed planner: the route's points around the vehicle.

    When ``ends_at_stop`` its last point is where the vehicle must stop (the next stop, or the
    vehicle itself at the end of the route); otherwise the path just ends ``ahead_m`` ahead of the
    vehicle. While the vehicle dwells at a stop the path already leads to the next one and
    ``wait_s`` says how long it still stands. Per point: the position on the driver's smoothed
    path, its route distance and curvature (what the driver's own planner uses), the scenario's
    speed limits (None: none) and the map grade.
    """

    x_m: FloatArray
    y_m: FloatArray
    s_m: FloatArray  # route distance (laps unwrapped)
    curvature_1pm: FloatArray
    v_max_mps: FloatArray | None
    grade_rad: FloatArray
    ends_at_stop: bool
    wait_s: float = 0.0

    @property
    def s_start_m(self) -> float:
        return float(self.s_m[0])

    @property
    def s_end_m(self) -> float:
        return float(self.s_m[-1])


class PathDriver:
    """Drives a path scenario: local replanning towards the next stop, lagging tracking, dwell at stops."""

    def __init__(
        self,
        scenario: PathScenario,
        planner_params: PlannerParams | None = None,
        driver_params: DriverParams | None = None,
        seed: int = 0,
        laps: int = 1,
        dt_s: float = 1.0,
        horizon_steps: int = 5,
        vehicle: VehicleParams | None = None,
    ) -> None:
        if laps < 1:
            raise InputError(f"laps must be >= 1, got {laps}")
        if not dt_s > 0.0 or horizon_steps < 1:
            raise InputError(f"need dt_s > 0 and horizon_steps >= 1, got {dt_s}, {horizon_steps}")
        self.scenario = scenario
        self.planner_params = planner_params if planner_params is not None else load_planner_params()
        self.params = driver_params if driver_params is not None else load_driver_params()
        self.vehicle = vehicle if vehicle is not None else load_powertrain_params().vehicle
        self.dt_s, self.horizon_steps = dt_s, horizon_steps
        pp = self.planner_params
        geometry = path_geometry(
            scenario.x_m, scenario.y_m, noise_m=pp.path_noise_m, min_segment_m=pp.min_segment_m
        )
        if laps > 1 and not geometry.closed:
            raise InputError(f"{scenario.name}: laps={laps} needs a closed path (this one is open)")
        if laps * geometry.length_m > MAX_PATH_LENGTH_M:
            raise InputError(f"{scenario.name}: {laps} laps of {geometry.length_m / 1e3:.1f} km is more than "
                             f"{MAX_PATH_LENGTH_M / 1e3:g} km")
        self.geometry = geometry
        self.laps = laps
        v_max = None if scenario.v_max_mps is None else geometry.per_point(scenario.v_max_mps, "v_max_mps")
        stops_local, dwell_local = stops_from_dwell(geometry, scenario.stop_s)
        self.planner = LocalPlanner(geometry, pp, v_max_mps=v_max, stops_s_m=stops_local)
        # The last lap ends with a stop at the start line (a closed loop has no end of its own).
        self.final_planner = (
            LocalPlanner(geometry, pp, v_max_mps=v_max, stops_s_m=np.append(stops_local, geometry.length_m))
            if geometry.closed
            else self.planner
        )
        length = geometry.length_m
        self.route_length_m = length * laps
        offsets = length * np.arange(laps)
        stops = (stops_local[None, :] + offsets[:, None]).ravel()
        dwell = np.tile(dwell_local, laps)
        keep = stops >= self.params.stop_tolerance_m  # the vehicle starts at rest on a stop at the start
        self.stops_m = np.append(stops[keep], self.route_length_m)
        self.dwell_s = np.append(dwell[keep], 0.0)
        self.terrain = self._terrain(scenario, seed)

    def _terrain(self, scenario: PathScenario, seed: int) -> Terrain:
        g = self.geometry
        rolling = (
            np.full(g.n_points, self.vehicle.rolling_resistance)
            if scenario.rolling_resistance is None
            else scenario.rolling_resistance[g.input_index]
        )
        grade = scenario.grade_rad[g.input_index]
        s, kappa = g.s_m, g.curvature_1pm
        if g.closed:  # close the loop: the value at the end of the lap is point 0's
            s, kappa = np.append(s, g.length_m), np.append(kappa, kappa[0])
            rolling, grade = np.append(rolling, rolling[0]), np.append(grade, grade[0])
        offsets = g.length_m * np.arange(self.laps)
        s_route = (s[None, :] + offsets[:, None]).ravel()
        keep = np.concatenate(([True], np.diff(s_route) > 0.0))
        grade, rolling, kappa = (np.tile(values, self.laps)[keep] for values in (grade, rolling, kappa))
        return build_terrain(s_route[keep], grade, rolling, kappa, self.params, np.random.default_rng(seed))

    def initial_state(self) -> DriveState:
        return self._with_road(DriveState(), 0.0, 0.0, 0.0)

    def _with_road(self, state: DriveState, s0_m: float, s1_m: float, v_mean_mps: float) -> DriveState:
        c = self.terrain
        kappa = c.mean_over(c.curvature_1pm, s0_m, s1_m)
        return replace(
            state,
            grade_rad=c.mean_over(c.grade_rad, s0_m, s1_m),
            rolling_resistance=c.mean_over(c.rolling_resistance, s0_m, s1_m),
            curvature_1pm=kappa,
            yaw_rate_radps=v_mean_mps * kappa,
        )

    def plan(self, state: DriveState) -> SpeedProfile:
        """The local planner's profile from the state, towards the next stop (from rest during a dwell)."""
        length = self.geometry.length_m
        last_lap = state.s_m >= length * (self.laps - 1) - 1e-9
        planner = self.final_planner if last_lap else self.planner
        s_local = state.s_m - length * min(int(state.s_m // length), self.laps - 1)
        if not self.geometry.closed:
            # arriving at a stop on the last point may stop a little past the end of the path
            s_local = min(s_local, length)
        clearance = None
        if state.stop_index > 0 and self.stops_m[state.stop_index - 1] > state.s_m:
            # stopped a little short of a stop already served: let the planner move on
            clearance = self.stops_m[state.stop_index - 1] - state.s_m + self.planner_params.min_segment_m
        if state.dwell_left_s > 0.0:
            return planner.plan_from(s_local, 0.0, 0.0, stop_clearance_m=self.params.stop_tolerance_m)
        # Replanning starts from the measured position and speed but the planned acceleration: the
        # jerk limit then joins the new plan to the old one, instead of to the tracking error.
        return planner.plan_from(s_local, state.v_mps, state.plan_a_mps2, stop_clearance_m=clearance)

    def plan_speeds_mps(self, state: DriveState) -> FloatArray:
        """The plan as a speed sequence at t + dt ... t + H_p dt (zeros for the rest of a dwell)."""
        times = self.dt_s * np.arange(1, self.horizon_steps + 1)
        if state.done:
            return np.zeros(self.horizon_steps)
        stop = float(self.stops_m[state.stop_index])
        if state.dwell_left_s <= 0.0 and state.s_m > stop:
            # overshot a stop it has not served yet: brake to it as the planner's deceleration allows
            return np.asarray(
                np.maximum(state.v_mps - self.planner_params.d_max_mps2 * times, 0.0), dtype=np.float64
            )
        profile = self.plan(state)
        since_start = np.maximum(times - state.dwell_left_s, 0.0)
        speeds = speed_at_times(profile, since_start)
        if profile.ends_at_stop:  # a plan that could not brake in time still ends standing
            speeds[since_start >= profile.t_s[-1]] = 0.0
        return speeds

    def step(self, state: DriveState, plan_speeds_mps: ArrayLike) -> DriveState:
        """Advance one step, tracking the plan's first speed; dwell and stop logic included."""
        plan = _check_plan(plan_speeds_mps, self.horizon_steps)
        dt, p = self.dt_s, self.params
        if state.done:
            return replace(self._with_road(state, state.s_m, state.s_m, 0.0), t_s=state.t_s + dt, a_mps2=0.0)
        if state.dwell_left_s > 0.0:
            left = state.dwell_left_s - dt
            served = left <= 1e-9
            held = replace(
                state,
                t_s=state.t_s + dt,
                v_mps=0.0,
                a_mps2=0.0,
                integral_mps2=0.0,
                dwell_left_s=max(left, 0.0),
                stop_index=state.stop_index + 1 if served else state.stop_index,
            )
            return self._with_road(held, state.s_m, state.s_m, 0.0)
        a_limit = traction_limit_mps2(state.v_mps, dt, self.terrain, state.s_m, self.vehicle)
        result = track_speed(
            state.v_mps,
            state.s_m,
            state.integral_mps2,
            float(plan[0]),
            dt,
            a_limit,
            self.terrain,
            p,
            self.vehicle.g_mps2,
        )
        v_end, s_end = result.v_end_mps, result.s_end_m
        stop = float(self.stops_m[state.stop_index])
        index, dwell, done = state.stop_index, 0.0, False
        arrived = s_end >= stop - p.stop_tolerance_m and v_end <= p.stop_speed_mps
        if arrived:
            v_end = 0.0  # arrived: brakes on
            s_end = state.s_m + 0.5 * state.v_mps * dt
            dwell = math.ceil(float(self.dwell_s[index]) / dt - 1e-9) * dt  # whole steps
            done = index == self.stops_m.size - 1
            if dwell <= 0.0 and not done:
                index += 1
        # the plan's acceleration at t + dt: central difference of its speeds at t and t + 2 dt
        plan_a = (
            (float(plan[1]) - state.v_mps) / (2.0 * dt) if plan.size >= 2 else (float(plan[0]) - v_end) / dt
        )
        moved = DriveState(
            t_s=state.t_s + dt,
            s_m=s_end,
            v_mps=v_end,
            a_mps2=(v_end - state.v_mps) / dt,
            plan_a_mps2=0.0 if v_end == 0.0 else plan_a,
            integral_mps2=0.0 if arrived else result.integral_mps2,  # kept from rest: a hill start needs it
            dwell_left_s=dwell,
            stop_index=index,
            done=done,
        )
        return self._with_road(moved, state.s_m, s_end, 0.5 * (state.v_mps + v_end))

    def max_steps(self) -> int:
        """Generous bound on the steps a drive may take (a stuck vehicle raises instead of looping)."""
        slow = 0.25 * min(self.planner_params.v_max_mps, self.params.obstacle_speed_min_mps or 1.0)
        return (
            int(math.ceil((self.route_length_m / max(slow, 0.1) + float(self.dwell_s.sum())) / self.dt_s))
            + 100
        )

    def route(self) -> Route:
        """The mission route: the smoothed path's points over all laps, with their positions as the
        scenario gives them (what an autonomy stack holds; smoothing them again gives this curvature),
        the map grade, the scenario's speed limits and its stops with their dwell as written (the
        assumed dwell)."""
        g = self.geometry
        s, kappa = g.s_m, g.curvature_1pm
        x, y = self.scenario.x_m[g.input_index], self.scenario.y_m[g.input_index]
        grade = self.scenario.grade_rad[g.input_index]
        v_max = None if self.scenario.v_max_mps is None else g.per_point(self.scenario.v_max_mps, "v_max_mps")
        if g.closed:  # the closing segment back to point 0
            s, kappa, grade = np.append(s, g.length_m), np.append(kappa, kappa[0]), np.append(grade, grade[0])
            x, y = np.append(x, x[0]), np.append(y, y[0])
            v_max = None if v_max is None else np.append(v_max, v_max[0])
        offsets = g.length_m * np.arange(self.laps)
        s_route = (s[None, :] + offsets[:, None]).ravel()
        keep = np.concatenate(([True], np.diff(s_route) > 0.0))
        kappa, grade = np.tile(kappa, self.laps)[keep], np.tile(grade, self.laps)[keep]
        x, y = np.tile(x, self.laps)[keep], np.tile(y, self.laps)[keep]
        v_cap = None if v_max is None else np.tile(v_max, self.laps)[keep]
        return Route(self.scenario.name, s_route[keep], kappa, grade, v_cap, self.stops_m[:-1].copy(),
                     self.dwell_s[:-1].copy(), x_m=x, y_m=y)

    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        """Position (x, y) and heading on the smoothed path at route distance ``s_m`` (laps unwrapped)."""
        g = self.geometry
        s = min(max(float(s_m), 0.0), self.route_length_m)
        s_lap = s - g.length_m * min(int(s // g.length_m), self.laps - 1) if g.closed else s
        s_pts, x, y, heading = g.s_m, g.x_m, g.y_m, np.unwrap(g.heading_rad)
        if g.closed:  # the closing segment back to point 0
            s_pts = np.append(s_pts, g.length_m)
            x, y = np.append(x, x[0]), np.append(y, y[0])
            turns = round((heading[-1] - heading[0]) / (2.0 * np.pi))
            heading = np.append(heading, heading[0] + 2.0 * np.pi * turns)
        return (
            float(np.interp(s_lap, s_pts, x)),
            float(np.interp(s_lap, s_pts, y)),
            float(np.interp(s_lap, s_pts, heading)),
        )

    def local_path(self, state: DriveState, ahead_m: float, behind_m: float = 0.0) -> LocalPath:
        """The scenario's points from ``behind_m`` behind the vehicle to the next stop or ``ahead_m`` ahead.

        While the vehicle dwells the path leads to the stop after the current one and ``wait_s`` is
        the dwell left (the offline plan of a dwell is the same departure, delayed by it); at the
        end of the route the path ends at the vehicle.
        """
        if not ahead_m > 0.0 or behind_m < 0.0:
            raise InputError(f"local_path: need ahead_m > 0 and behind_m >= 0, got {ahead_m}, {behind_m}")
        g = self.geometry
        n = g.n_points
        offsets = g.length_m * np.arange(self.laps)
        s_route = (g.s_m[None, :] + offsets[:, None]).ravel()
        point = np.tile(np.arange(n), self.laps)
        if g.closed:  # the route ends back at point 0
            s_route, point = np.append(s_route, self.route_length_m), np.append(point, 0)
        wait = 0.0
        if state.done:
            end, at_stop = state.s_m, True
        else:
            index = state.stop_index + (1 if state.dwell_left_s > 0.0 else 0)
            stop = float(self.stops_m[min(index, self.stops_m.size - 1)])
            end, at_stop = min(stop, state.s_m + ahead_m), stop <= state.s_m + ahead_m
            wait = state.dwell_left_s
        end = min(max(end, 0.0), self.route_length_m)
        start = max(min(state.s_m - behind_m, end), 0.0)
        tol = self.planner_params.min_segment_m
        hi = max(int(np.searchsorted(s_route, end + tol, side="right")), 1)  # points up to the end
        lo = min(int(np.searchsorted(s_route, start - tol, side="left")), hi - 1)
        if hi - lo < 2 and end - float(s_route[hi - 1]) <= tol:
            lo = max(hi - 2, 0)  # two distinct points at least
        chosen = np.arange(lo, hi)
        kept = point[chosen]
        x, y, s_pts, kappa = g.x_m[kept], g.y_m[kept], s_route[chosen], g.curvature_1pm[kept]
        v_max = None
        if self.scenario.v_max_mps is not None:
            v_max = g.per_point(self.scenario.v_max_mps, "v_max_mps")[kept]
        grade = self.scenario.grade_rad[g.input_index[kept]]
        if end - float(s_pts[-1]) > tol or chosen.size < 2:  # the end lies between points: add it
            x_end, y_end, _ = self.pose_at(end)
            x, y, s_pts = np.append(x, x_end), np.append(y, y_end), np.append(s_pts, end)
            kappa = np.append(kappa, np.interp(end, s_route, g.curvature_1pm[point]))
            if v_max is not None:
                v_max = np.append(v_max, v_max[-1])
            grade = np.append(grade, grade[-1])
        return LocalPath(
            np.asarray(x, dtype=np.float64),
            np.asarray(y, dtype=np.float64),
            np.asarray(s_pts, dtype=np.float64),
            np.asarray(kappa, dtype=np.float64),
            v_max,
            np.asarray(grade, dtype=np.float64),
            at_stop,
            wait,
        )


class TraceDriver:
    """Drives a speed trace: the intention is the trace's upcoming speeds (capped at v_max), tracked with lag."""

    def __init__(
        self,
        scenario: TraceScenario,
        planner_params: PlannerParams | None = None,
        driver_params: DriverParams | None = None,
        seed: int = 0,
        dt_s: float = 1.0,
        horizon_steps: int = 5,
        vehicle: VehicleParams | None = None,
    ) -> None:
        if not dt_s > 0.0 or horizon_steps < 1:
            raise InputError(f"need dt_s > 0 and horizon_steps >= 1, got {dt_s}, {horizon_steps}")
        self.scenario = scenario
        self.planner_params = planner_params if planner_params is not None else load_planner_params()
        # a recorded trace already holds the driver's reactions: no extra obstacles; a measured one
        # (a bag's, with the rolling resistance the vehicle met) holds the terrain too
        params = driver_params if driver_params is not None else load_driver_params()
        self.params = replace(params, obstacle_rate_per_km=0.0)
        if scenario.measured:
            self.params = replace(self.params, terrain_resistance_variation=0.0, accel_noise_mps2=0.0)
        self.vehicle = vehicle if vehicle is not None else load_powertrain_params().vehicle
        self.dt_s, self.horizon_steps = dt_s, horizon_steps
        t0 = float(scenario.time_s[0])
        self.n_steps = int(math.floor(scenario.duration_s / dt_s + 1e-9))
        grid = t0 + dt_s * np.arange(self.n_steps + horizon_steps + 1)
        intention = np.interp(grid, scenario.time_s, scenario.speed_mps)
        self.intention_mps = np.minimum(intention, self.planner_params.v_max_mps)
        self.intention_mps[self.n_steps :] = self.intention_mps[self.n_steps]
        middle = grid[:-1] + 0.5 * dt_s
        self.grade_at_step_rad = np.interp(middle, scenario.time_s, scenario.grade_rad)
        self.yaw_at_step_radps = (np.zeros(middle.size) if scenario.yaw_rate_radps is None
                                  else np.interp(middle, scenario.time_s, scenario.yaw_rate_radps))
        self.curvature_at_step_1pm = (None if scenario.curvature_1pm is None
                                      else np.interp(middle, scenario.time_s, scenario.curvature_1pm))
        # the terrain along the intention's distance; a measured trace's rolling resistance at its samples
        s_grid = np.concatenate([[0.0], np.cumsum(self.intention_mps[:-1] * dt_s)])
        length = float(s_grid[-1]) * 1.2 + 100.0
        if scenario.rolling_resistance is None:
            s_points, rolling = np.array([0.0, length]), np.full(2, self.vehicle.rolling_resistance)
        else:
            s_points = np.append(s_grid + TRACE_STANDSTILL_CREEP_M * np.arange(s_grid.size), length)
            rolling = np.interp(grid, scenario.time_s, scenario.rolling_resistance)
            rolling = np.append(rolling, rolling[-1])
        zeros = np.zeros(s_points.size)
        self.terrain = build_terrain(
            s_points, zeros, rolling, zeros, self.params, np.random.default_rng(seed)
        )

    def initial_state(self) -> DriveState:
        v0 = float(self.intention_mps[0])
        return DriveState(
            v_mps=v0, rolling_resistance=float(self.terrain.rolling_resistance[0]), done=self.n_steps == 0
        )

    def plan_speeds_mps(self, state: DriveState) -> FloatArray:
        """The trace's speeds at t + dt ... t + H_p dt (held at the last sample past the end)."""
        k = self._step_index(state)
        return np.asarray(self.intention_mps[k + 1 : k + 1 + self.horizon_steps], dtype=np.float64)

    def _step_index(self, state: DriveState) -> int:
        return min(int(round(state.t_s / self.dt_s)), self.n_steps)  # drive time: 0 at the first sample

    def step(self, state: DriveState, plan_speeds_mps: ArrayLike) -> DriveState:
        plan = _check_plan(plan_speeds_mps, self.horizon_steps)
        dt = self.dt_s
        k = self._step_index(state)
        grade = float(self.grade_at_step_rad[k])
        terrain = self.terrain
        a_limit = traction_limit_mps2(state.v_mps, dt, terrain, state.s_m, self.vehicle, grade_rad=grade)
        result = track_speed(
            state.v_mps,
            state.s_m,
            state.integral_mps2,
            float(plan[0]),
            dt,
            a_limit,
            terrain,
            self.params,
            self.vehicle.g_mps2,
            grade_rad=grade,
        )
        v_end = result.v_end_mps
        s0, s1 = state.s_m, result.s_end_m
        kappa = self._curvature_1pm(k, 0.5 * (state.v_mps + v_end))
        return DriveState(
            t_s=state.t_s + dt,
            s_m=s1,
            v_mps=v_end,
            a_mps2=(v_end - state.v_mps) / dt,
            integral_mps2=result.integral_mps2,
            done=k + 1 >= self.n_steps,
            grade_rad=grade,
            rolling_resistance=terrain.mean_over(terrain.rolling_resistance, s0, s1),
            curvature_1pm=kappa,
            yaw_rate_radps=kappa * 0.5 * (state.v_mps + v_end),
        )

    def _curvature_1pm(self, k: int, v_mean_mps: float) -> float:
        """Curvature over step ``k``: the trace's, else its yaw rate over the mean speed (0 standing: the
        plant's steering power is the mean speed times the curvature)."""
        if self.curvature_at_step_1pm is not None:
            return float(self.curvature_at_step_1pm[k])
        if v_mean_mps < TRACE_MIN_TURN_SPEED_MPS:
            return 0.0
        return float(np.clip(self.yaw_at_step_radps[k] / v_mean_mps, -MAX_CURVATURE_1PM, MAX_CURVATURE_1PM))

    def max_steps(self) -> int:
        return self.n_steps + 1

    def route(self) -> Route:
        """The scheduled trace as a route: the intention's distance over time, the trace's grade, the
        points along x (where the vehicle reports its position on a trace). Where
        the trace stands still the arc length creeps by ``TRACE_STANDSTILL_CREEP_M`` per step (a route's
        arc length rises strictly; its times keep the dwell)."""
        v = self.intention_mps[:self.n_steps + 1]
        t = self.dt_s * np.arange(v.size, dtype=np.float64)
        ds = 0.5 * (v[1:] + v[:-1]) * self.dt_s
        s = np.concatenate([[0.0], np.cumsum(np.maximum(ds, TRACE_STANDSTILL_CREEP_M))])
        grade = np.append(self.grade_at_step_rad[:self.n_steps], self.grade_at_step_rad[max(self.n_steps - 1, 0)])
        v_mean = np.append(0.5 * (v[1:] + v[:-1]), v[-1])
        kappa = np.array([self._curvature_1pm(k, float(v_mean[k])) for k in range(min(self.n_steps, s.size))])
        kappa = np.append(kappa, kappa[-1] if kappa.size else 0.0)[:s.size]
        return Route(self.scenario.name, s, kappa, grade[:s.size], None, schedule_t_s=t,
                     x_m=s.copy(), y_m=np.zeros(s.size))  # along x, as the vehicle reports a trace


def driver_for(scenario: Scenario, dt_s: float, horizon_steps: int, seed: int, laps: int,
               planner_params: PlannerParams | None = None, driver_params: DriverParams | None = None,
               vehicle: VehicleParams | None = None) -> PathDriver | TraceDriver:
    """The driver of ``scenario`` (``drive_scenario``'s arguments): a path is replanned locally, a
    speed trace followed (``laps`` is a path's)."""
    if isinstance(scenario, PathScenario):
        return PathDriver(scenario, planner_params, driver_params, seed, laps, dt_s, horizon_steps, vehicle)
    return TraceDriver(scenario, planner_params, driver_params, seed, dt_s, horizon_steps, vehicle)


def drive_scenario(
    scenario: Scenario,
    dt_s: float = 1.0,
    horizon_steps: int = 5,
    seed: int = 0,
    laps: int = 1,
    planner_params: PlannerParams | None = None,
    driver_params: DriverParams | None = None,
    vehicle: VehicleParams | None = None,
) -> Drive:
    """Drive ``scenario`` to its end (``laps`` laps of a closed path, the end of an open path or trace)."""
    driver = driver_for(scenario, dt_s, horizon_steps, seed, laps, planner_params, driver_params, vehicle)
    state = driver.initial_state()
    t0 = state.t_s
    states: list[DriveState] = [state]
    plans: list[FloatArray] = []
    limit = driver.max_steps()
    while not state.done:
        if len(plans) >= limit:
            raise InputError(f"{scenario.name}: the vehicle did not reach the end within {limit} steps")
        plan = driver.plan_speeds_mps(state)
        plans.append(plan)
        state = driver.step(state, plan)
        states.append(state)
    after = states[1:]
    return Drive(
        name=scenario.name,
        source=scenario.source,
        dt_s=dt_s,
        t_s=t0 + dt_s * np.arange(len(states), dtype=np.float64),
        v_mps=np.array([s.v_mps for s in states]),
        s_m=np.array([s.s_m for s in states]),
        grade_rad=np.array([s.grade_rad for s in after]),
        rolling_resistance=np.array([s.rolling_resistance for s in after]),
        yaw_rate_radps=np.array([s.yaw_rate_radps for s in after]),
        curvature_1pm=np.array([s.curvature_1pm for s in after]),
        plan_mps=np.array(plans).reshape(len(plans), horizon_steps),
        preview=route_preview(driver.terrain) if isinstance(driver, PathDriver) else None,
        route=driver.route(),
    )


def route_preview(terrain: Terrain) -> RoadPreview:
    """What the EMS may know of the route ahead: the map's grade and the path's curvature."""
    s = TERRAIN_SPACING_M * np.arange(terrain.grade_rad.size, dtype=np.float64)
    return RoadPreview(s, terrain.grade_rad, terrain.curvature_1pm)
