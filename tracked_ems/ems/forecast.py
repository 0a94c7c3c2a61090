"""From a velocity forecast to the demand forecast the EMS optimises over (eq. 13 per step).

The EMS does not measure ground resistance. It estimates, from the last step's measured
bus demand, the combined coefficient f + sin(theta) (both multiply m g in eq. 13) and the
curvature (yaw rate / speed). With a preview of the path ahead (grade and curvature along
arc length: the planner's profile carries them) the forecast uses the grade and curvature
at the predicted positions and holds only the ground resistance f; without one it holds
f + sin(theta) and the curvature. The live EMS node and the offline loop use the same functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.errors import InputError
from tracked_ems.model.params import VehicleParams
from tracked_ems.model.vehicle import resistance_force_n, steering_power_w, step_demand_w

FloatArray = NDArray[np.float64]

MIN_SPEED_FOR_ESTIMATE_MPS = 0.5
GROUND_RESISTANCE_TIME_CONSTANT_S = 60.0  # the charge plan's ground resistance: this slow a mean of the estimate
RESISTANCE_RANGE = (-0.3, 0.5)  # plausible f + sin(theta): steep descent .. deep mud on a climb


@dataclass(frozen=True)
class RoadEstimate:
    resistance_coefficient: float  # f + sin(theta)
    curvature_1pm: float = 0.0


def step_distance_m(v_start_mps: float, v_end_mps: float, dt_s: float) -> float:
    """Distance over one step at constant acceleration (trapezoid of the end speeds)."""
    return 0.5 * (v_start_mps + v_end_mps) * dt_s


def estimate_road(p_req_w: float, v_start_mps: float, v_end_mps: float, dt_s: float, yaw_rate_radps: float,
                  params: VehicleParams, previous: RoadEstimate) -> RoadEstimate:
    """Invert eq. (13) over the last step for f + sin(theta); keep ``previous`` where it is not observable
    (near standstill, at a motor limit)."""
    v_mean = 0.5 * (v_start_mps + v_end_mps)
    if not all(np.isfinite([p_req_w, v_start_mps, v_end_mps, yaw_rate_radps])) or v_mean < MIN_SPEED_FOR_ESTIMATE_MPS:
        return previous
    if p_req_w >= params.motor_power_max_w - 1.0 or p_req_w <= -params.motor_regen_power_max_w + 1.0:
        return previous
    eta = params.eta_motor * params.eta_transmission
    p_wheel = p_req_w * eta if p_req_w >= 0 else p_req_w / eta
    force = (p_wheel - float(steering_power_w(yaw_rate_radps, params))) / v_mean
    drag = float(resistance_force_n(v_mean, 0.0, 0.0, params))
    accel = (v_end_mps - v_start_mps) / dt_s
    coefficient = (force - drag - params.mass_kg * accel) / (params.mass_kg * params.g_mps2)
    lo, hi = RESISTANCE_RANGE
    return RoadEstimate(min(max(coefficient, lo), hi), yaw_rate_radps / v_mean)


class GroundResistance:
    """Slow mean of the ground's rolling coefficient f: each observable step's estimate of
    f + sin(grade) (``estimate_road``) minus the map grade just driven, averaged over
    ``GROUND_RESISTANCE_TIME_CONSTANT_S``. What a route charge plan assumes of the terrain ahead;
    the EMS controller and the energy planner node keep one each, from the same inputs."""

    def __init__(self, nominal: float) -> None:
        self.value = float(nominal)

    def update(self, coefficient: float, grade_behind_rad: float | None, dt_s: float) -> float:
        """Fold in one step's f + sin(grade) estimate; without the grade just driven it stays in."""
        f = coefficient - (0.0 if grade_behind_rad is None else float(np.sin(grade_behind_rad)))
        self.value += min(dt_s / GROUND_RESISTANCE_TIME_CONSTANT_S, 1.0) * (f - self.value)
        return self.value


@dataclass(frozen=True)
class RoadPreview:
    """Grade and curvature along the path ahead, by arc length (nominal map values)."""

    s_m: FloatArray
    grade_rad: FloatArray
    curvature_1pm: FloatArray

    def __post_init__(self) -> None:
        if self.s_m.size < 2 or np.any(np.diff(self.s_m) <= 0):
            raise InputError("road preview: s_m needs >= 2 strictly increasing values")
        if not (self.grade_rad.shape == self.curvature_1pm.shape == self.s_m.shape):
            raise InputError("road preview: s_m, grade_rad and curvature_1pm must have the same length")

    def at(self, s_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        s = np.asarray(s_m, dtype=float)
        return np.interp(s, self.s_m, self.grade_rad), np.interp(s, self.s_m, self.curvature_1pm)


RoadPoints = tuple[FloatArray, FloatArray, FloatArray]  # (s_m, grade_rad, curvature_1pm) along a plan


def road_preview(ahead: RoadPoints, behind: RoadPoints | None = None, travelled_m: float = 0.0) -> RoadPreview | None:
    """The road ahead by arc length from the vehicle (s = 0), from the current plan's points;
    ``behind`` (the points of a plan made ``travelled_m`` back) adds the road just behind, where
    the demand forecast looks up the grade of the step just driven. None when the plan stands still."""
    parts = [ahead]
    if behind is not None:
        s_back = behind[0] - travelled_m
        back = s_back < 0.0
        parts.insert(0, (s_back[back], behind[1][back], behind[2][back]))
    s, grade, kappa = (np.concatenate([part[i] for part in parts]) for i in range(3))
    keep = np.concatenate(([True], np.diff(s) > 0.0))
    if int(keep.sum()) < 2 or np.any(np.diff(s) < 0.0):
        return None
    return RoadPreview(s[keep], grade[keep], kappa[keep])


def demand_forecast_w(v_now_mps: float, v_forecast_mps: ArrayLike, dt_s: float, road: RoadEstimate,
                      params: VehicleParams, preview: RoadPreview | None = None, s_now_m: float = 0.0,
                      ) -> FloatArray:
    """Eq. (13) for each forecast step [t_k, t_k+1): speeds v_now, v_1, ..., v_H -> H demands.

    With ``preview``: grade and curvature at each step's mid position (s_now + distance so far);
    the ground resistance is the estimate minus the grade of the step just driven.
    """
    v = np.concatenate([[v_now_mps], np.asarray(v_forecast_mps, dtype=float)])
    if preview is None:
        return step_demand_w(v[:-1], v[1:], dt_s, 0.0, road.curvature_1pm, road.resistance_coefficient, params)
    distance = np.concatenate([[0.0], np.cumsum(0.5 * (v[:-1] + v[1:]) * dt_s)])
    mid = s_now_m + 0.5 * (distance[:-1] + distance[1:])
    grade, curvature = preview.at(mid)
    last_grade, _ = preview.at(s_now_m - 0.5 * v_now_mps * dt_s)
    rolling = road.resistance_coefficient - float(np.sin(last_grade))
    return step_demand_w(v[:-1], v[1:], dt_s, grade, curvature, rolling, params)
