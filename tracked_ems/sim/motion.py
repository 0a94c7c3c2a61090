"""How the vehicle actually moves: a speed-tracking motion controller on uneven terrain.

The plan says what the autonomy stack wants; the vehicle does something close to it.
The motion controller tracks the planned speed with a first-order lag, feed-forward of
the planned acceleration, integral action and acceleration limits (its own and the
vehicle's traction limit); the terrain adds what the controller does not model: a
rolling resistance that varies along the path, the slope, position-correlated tracking
noise and random obstacles the vehicle slows down for (not known to the planner). All
random parts are drawn once, from one seed, as functions of the distance travelled, so
one step is a pure function of (state, plan) and every run of a seed is identical.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from tracked_ems.config import load_params
from tracked_ems.errors import InputError
from tracked_ems.model.params import VehicleParams
from tracked_ems.model.vehicle import max_acceleration_mps2
from tracked_ems.params import check_ranges, param

FloatArray = NDArray[np.float64]

TERRAIN_SPACING_M = 1.0  # resolution of the precomputed terrain along the route


@dataclass(frozen=True)
class DriverParams:
    """Motion controller and disturbances (``config/driver.yaml``, section ``driver``)."""

    substeps: int = param(5, unit="", lo=1, hi=1000, description="controller integration steps per sample step")
    tracking_time_constant_s: float = param(1.2, unit="s", lo=0.0, lo_open=True, hi=100.0,
                                            description="first-order lag of the speed loop")
    feedforward_gain: float = param(0.6, unit="", lo=0.0, hi=10.0,
                                    description="share of the planned acceleration applied as feed-forward")
    integral_gain_per_s2: float = param(0.15, unit="1/s^2", lo=0.0, hi=100.0,
                                        description="integral action on the speed error (removes steady slope / "
                                                    "terrain error)")
    integral_limit_mps2: float = param(1.0, unit="m/s^2", lo=0.0, hi=100.0,
                                       description="anti-windup bound of the integral term")
    accel_max_mps2: float = param(1.5, unit="m/s^2", lo=0.0, lo_open=True, hi=100.0,
                                  description="motion-controller acceleration limit (the traction limit also applies)")
    decel_max_mps2: float = param(2.5, unit="m/s^2", lo=0.0, lo_open=True, hi=100.0,
                                  description="motion-controller deceleration limit")
    disturbance_gain: float = param(0.4, unit="", lo=0.0, hi=10.0,
                                    description="share of the terrain / slope force not in the feed-forward")
    terrain_resistance_variation: float = param(0.2, unit="", lo=0.0, hi=10.0,
                                                description="relative std of the rolling resistance along the path")
    terrain_correlation_m: float = param(40.0, unit="m", lo=0.0, lo_open=True, hi=1e5,
                                         description="typical length of a terrain patch")
    accel_noise_mps2: float = param(0.08, unit="m/s^2", lo=0.0, hi=100.0,
                                    description="std of the tracking noise (position-correlated)")
    accel_noise_correlation_m: float = param(15.0, unit="m", lo=0.0, lo_open=True, hi=1e5,
                                             description="correlation length of the tracking noise")
    obstacle_rate_per_km: float = param(0.5, unit="1/km", lo=0.0, hi=1000.0,
                                        description="random obstacles the autonomy stack slows down for (not in the "
                                                    "plan)")
    obstacle_speed_min_mps: float = param(1.5, unit="m/s", lo=0.0, hi=50.0,
                                          description="speed cap while passing an obstacle: uniform in [min, max]")
    obstacle_speed_max_mps: float = param(4.5, unit="m/s", lo=0.0, hi=50.0,
                                          description="upper end of the obstacle speed cap")
    obstacle_length_min_m: float = param(5.0, unit="m", lo=0.0, lo_open=True, hi=1e4,
                                         description="length of the slow zone: uniform in [min, max]")
    obstacle_length_max_m: float = param(25.0, unit="m", lo=0.0, lo_open=True, hi=1e4,
                                         description="upper end of the slow zone length")
    obstacle_decel_mps2: float = param(1.2, unit="m/s^2", lo=0.0, lo_open=True, hi=100.0,
                                       description="deceleration towards an obstacle's speed cap")
    stop_tolerance_m: float = param(1.5, unit="m", lo=0.0, lo_open=True, hi=1e3,
                                    description="a stop counts as reached within this distance at stop_speed_mps")
    stop_speed_mps: float = param(0.3, unit="m/s", lo=0.0, lo_open=True, hi=50.0,
                                  description="speed below which a stop counts as reached")

    def __post_init__(self) -> None:
        check_ranges(self, "driver")
        if not self.obstacle_speed_min_mps <= self.obstacle_speed_max_mps:
            raise InputError("driver: need obstacle_speed_min_mps <= obstacle_speed_max_mps")
        if not self.obstacle_length_min_m <= self.obstacle_length_max_m:
            raise InputError("driver: need obstacle_length_min_m <= obstacle_length_max_m")


def load_driver_params(path: Path | None = None) -> DriverParams:
    """Driver parameters from ``config/driver.yaml`` (or ``path``)."""
    return load_params(DriverParams, "driver", section="driver", path=path)


def _smooth_noise(rng: np.random.Generator, n: int, correlation_m: float) -> FloatArray:
    """Unit-variance AR(1) noise on the terrain grid with the given correlation length."""
    phi = math.exp(-TERRAIN_SPACING_M / correlation_m)
    white = rng.standard_normal(n)
    white[1:] *= math.sqrt(1.0 - phi * phi)
    return np.asarray(lfilter([1.0], [1.0, -phi], white), dtype=np.float64)


@dataclass(frozen=True)
class Terrain:
    """The route on a 1 m grid: what the plant sees (grade, rolling, curvature) and the disturbances."""

    length_m: float
    grade_rad: FloatArray
    rolling_resistance: FloatArray  # actual coefficient (terrain variation included)
    rolling_nominal: FloatArray  # what the scenario / vehicle says: the controller's model
    curvature_1pm: FloatArray
    accel_noise_mps2: FloatArray
    speed_cap_mps: FloatArray  # obstacle slow zones and the approach to them; inf elsewhere

    def index(self, s_m: float) -> int:
        return min(max(int(s_m / TERRAIN_SPACING_M + 0.5), 0), self.grade_rad.size - 1)

    def mean_over(self, field: FloatArray, s0_m: float, s1_m: float) -> float:
        """Mean of ``field`` over [s0, s1] (Simpson on the ends and the midpoint)."""
        i0, im, i1 = self.index(s0_m), self.index(0.5 * (s0_m + s1_m)), self.index(s1_m)
        return float((field[i0] + 4.0 * field[im] + field[i1]) / 6.0)


def build_terrain(
    s_points_m: FloatArray,
    grade_points_rad: FloatArray,
    rolling_points: FloatArray,
    curvature_points_1pm: FloatArray,
    params: DriverParams,
    rng: np.random.Generator,
) -> Terrain:
    """Interpolate per-point route data onto the grid and draw the terrain, noise and obstacles."""
    length = float(s_points_m[-1])
    grid = np.arange(0.0, length + TERRAIN_SPACING_M, TERRAIN_SPACING_M)
    n = grid.size
    rolling_nominal = np.interp(grid, s_points_m, rolling_points)
    terrain = 1.0 + params.terrain_resistance_variation * _smooth_noise(rng, n, params.terrain_correlation_m)
    rolling = rolling_nominal * np.clip(terrain, 0.3, 3.0)
    noise = params.accel_noise_mps2 * _smooth_noise(rng, n, params.accel_noise_correlation_m)
    cap = np.full(n, np.inf)
    n_obstacles = int(rng.poisson(params.obstacle_rate_per_km * length / 1000.0))
    for _ in range(n_obstacles):
        start = float(rng.uniform(0.05, 0.95) * length)
        zone = float(rng.uniform(params.obstacle_length_min_m, params.obstacle_length_max_m))
        v_cap = float(rng.uniform(params.obstacle_speed_min_mps, params.obstacle_speed_max_mps))
        approach = np.sqrt(v_cap**2 + 2.0 * params.obstacle_decel_mps2 * np.maximum(start - grid, 0.0))
        this = np.where(grid <= start + zone, approach, np.inf)
        cap = np.minimum(cap, this)
    return Terrain(
        length_m=length,
        grade_rad=np.interp(grid, s_points_m, grade_points_rad),
        rolling_resistance=rolling,
        rolling_nominal=rolling_nominal,
        curvature_1pm=np.interp(grid, s_points_m, curvature_points_1pm),
        accel_noise_mps2=noise,
        speed_cap_mps=cap,
    )


@dataclass(frozen=True)
class DriveState:
    """The vehicle's motion at a step boundary, the controller's memory and the last step's road."""

    t_s: float = 0.0
    s_m: float = 0.0  # distance along the route (laps unwrapped)
    v_mps: float = 0.0
    a_mps2: float = 0.0  # mean acceleration over the last step
    plan_a_mps2: float = (
        0.0  # what the last plan intended the acceleration to be now (replanning starts from it)
    )
    integral_mps2: float = 0.0  # integral term of the speed controller
    dwell_left_s: float = 0.0  # time still to wait at the current stop
    stop_index: int = 0  # the next stop to reach (index into the driver's stop list)
    done: bool = False  # the last stop (end of the route) is reached
    # over the last step [t - dt, t): what the plant sees
    grade_rad: float = 0.0
    rolling_resistance: float = 0.0
    curvature_1pm: float = 0.0
    yaw_rate_radps: float = 0.0


@dataclass(frozen=True)
class TrackResult:
    v_end_mps: float
    s_end_m: float
    integral_mps2: float


def track_speed(
    v0_mps: float,
    s0_m: float,
    integral_mps2: float,
    v_ref_end_mps: float,
    dt_s: float,
    a_traction_max_mps2: float,
    terrain: Terrain,
    params: DriverParams,
    g_mps2: float,
    grade_rad: float | None = None,
) -> TrackResult:
    """One sample step of the motion controller; the reference ramps from v0 to ``v_ref_end_mps``.

    ``grade_rad`` replaces the terrain grade (a speed trace gives its grade by time).
    """
    n = params.substeps
    h = dt_s / n
    a_ref = (v_ref_end_mps - v0_mps) / dt_s
    v, s, integral = v0_mps, s0_m, integral_mps2
    tau, ki, lim = params.tracking_time_constant_s, params.integral_gain_per_s2, params.integral_limit_mps2
    ff, gain = params.feedforward_gain, params.disturbance_gain
    for j in range(1, n + 1):
        i = terrain.index(s)
        ref = min(v0_mps + a_ref * h * j, float(terrain.speed_cap_mps[i]))
        if ref <= params.stop_speed_mps and v <= params.stop_speed_mps and a_ref <= 0.0:
            v, integral = 0.0, 0.0  # holding on the brakes: no creeping, no wind-up
            continue
        err = ref - v
        integral = min(max(integral + ki * err * h, -lim), lim)
        # the accel limits bound the tracking command; the integral (disturbance estimate) adds to it,
        # so a steep climb that needs more than accel_max of extra force can still be driven
        a_cmd = min(max(ff * a_ref + err / tau, -params.decel_max_mps2), params.accel_max_mps2) + integral
        # what the controller's feed-forward does not know: terrain patches and the slope
        extra_rolling = float(terrain.rolling_resistance[i] - terrain.rolling_nominal[i])
        grade = float(terrain.grade_rad[i]) if grade_rad is None else grade_rad
        disturbance = -g_mps2 * gain * (extra_rolling + math.sin(grade))
        # the traction limit is on the net acceleration (it already includes every resistance)
        a = min(a_cmd + disturbance + float(terrain.accel_noise_mps2[i]), a_traction_max_mps2)
        v_new = max(v + a * h, 0.0)
        s += 0.5 * (v + v_new) * h
        v = v_new
    return TrackResult(v, s0_m + 0.5 * (v0_mps + v) * dt_s, integral)


def traction_limit_mps2(
    v_mps: float,
    dt_s: float,
    terrain: Terrain,
    s_m: float,
    vehicle: VehicleParams,
    grade_rad: float | None = None,
) -> float:
    """The vehicle's largest net acceleration over a step at the traction motors' force and power limits."""
    i = terrain.index(s_m)
    kappa = float(terrain.curvature_1pm[i])
    grade = float(terrain.grade_rad[i]) if grade_rad is None else grade_rad
    rolling = float(terrain.rolling_resistance[i])
    return max_acceleration_mps2(
        v_mps, dt_s, grade, kappa * v_mps, rolling, vehicle.motor_power_max_w, vehicle
    )
