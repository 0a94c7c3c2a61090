"""Longitudinal and steering demand of the tracked vehicle (paper eq. 13, in SI units).

The paper writes eq. 13 with v in km/h: C A v^2 / 21.15 [N] and (...) v / 3.6 [W]. In SI,
C A v^2 / 21.15 = 0.5 rho C A v^2 with rho = 1.2258 kg/m^3 and v in m/s, and the factor
1/3.6 disappears. The steering term (1/4) mu m g omega L uses the yaw rate omega = v kappa.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.model.params import VehicleParams

FloatArray = NDArray[np.float64]


def resistance_force_n(
    v_mps: ArrayLike, grade_rad: ArrayLike, rolling_resistance: ArrayLike, params: VehicleParams
) -> FloatArray:
    """Eq. (13), force part without inertia: f m g + 0.5 rho C A v^2 + m g sin(theta)."""
    v = np.asarray(v_mps, dtype=float)
    mg = params.mass_kg * params.g_mps2
    result = (
        np.asarray(rolling_resistance, dtype=float) * mg
        + 0.5 * params.air_density_kgpm3 * params.drag_area_m2 * v**2
        + mg * np.sin(np.asarray(grade_rad, dtype=float))
    )
    return np.asarray(result, dtype=np.float64)


def steering_power_w(yaw_rate_radps: ArrayLike, params: VehicleParams) -> FloatArray:
    """Eq. (13), steering part: (1/4) mu m g |omega| L (turning either way costs power)."""
    omega = np.abs(np.asarray(yaw_rate_radps, dtype=float))
    result = (
        0.25
        * params.steering_resistance
        * params.mass_kg
        * params.g_mps2
        * omega
        * params.track_ground_length_m
    )
    return np.asarray(result, dtype=np.float64)


def wheel_power_w(
    v_mps: ArrayLike,
    a_mps2: ArrayLike,
    grade_rad: ArrayLike,
    yaw_rate_radps: ArrayLike,
    rolling_resistance: ArrayLike,
    params: VehicleParams,
) -> FloatArray:
    """Eq. (13) numerator: (resistances + m a) v + steering power, at the sprockets."""
    force = resistance_force_n(v_mps, grade_rad, rolling_resistance, params) + params.mass_kg * np.asarray(
        a_mps2
    )
    return np.asarray(
        force * np.asarray(v_mps, dtype=float) + steering_power_w(yaw_rate_radps, params), dtype=np.float64
    )


def bus_power_from_wheel_w(p_wheel_w: ArrayLike, params: VehicleParams) -> FloatArray:
    """Eq. (13) denominator eta_m^s eta_t: divide when motoring (s=1), multiply when regenerating (s=-1)."""
    p = np.asarray(p_wheel_w, dtype=float)
    eta = params.eta_motor * params.eta_transmission
    return np.where(p >= 0.0, p / eta, p * eta)


def demand_power_w(
    v_mps: ArrayLike,
    a_mps2: ArrayLike,
    grade_rad: ArrayLike,
    yaw_rate_radps: ArrayLike,
    rolling_resistance: ArrayLike,
    params: VehicleParams,
) -> FloatArray:
    """Eq. (13): DC-bus power the traction motors ask for (negative = regeneration), before limits."""
    return bus_power_from_wheel_w(
        wheel_power_w(v_mps, a_mps2, grade_rad, yaw_rate_radps, rolling_resistance, params), params
    )


def motor_limited_bus_power_w(p_bus_w: ArrayLike, params: VehicleParams) -> FloatArray:
    """Clamp a bus demand to the traction motors' motoring and regenerating power limits."""
    result = np.clip(
        np.asarray(p_bus_w, dtype=float), -params.motor_regen_power_max_w, params.motor_power_max_w
    )
    return np.asarray(result, dtype=np.float64)


def step_demand_w(
    v_start_mps: ArrayLike,
    v_end_mps: ArrayLike,
    dt_s: float,
    grade_rad: ArrayLike,
    curvature_1pm: ArrayLike,
    rolling_resistance: ArrayLike,
    params: VehicleParams,
) -> FloatArray:
    """Bus demand over a step whose speed goes linearly from start to end: eq. (13) at the mean speed,
    yaw rate = mean speed x curvature, clamped to the motor limits. Plant and forecasts share it."""
    v0 = np.asarray(v_start_mps, dtype=float)
    v1 = np.asarray(v_end_mps, dtype=float)
    v_mean = 0.5 * (v0 + v1)
    yaw = v_mean * np.asarray(curvature_1pm, dtype=float)
    return motor_limited_bus_power_w(
        demand_power_w(v_mean, (v1 - v0) / dt_s, grade_rad, yaw, rolling_resistance, params), params
    )


def max_acceleration_mps2(
    v_mps: float,
    dt_s: float,
    grade_rad: float,
    yaw_rate_radps: float,
    rolling_resistance: float,
    p_bus_max_w: float,
    params: VehicleParams,
) -> float:
    """Largest mean acceleration over a step that starts at ``v_mps`` within force and bus-power limits.

    Demand is evaluated at the step's mean speed v + a dt / 2, so the power limit is a
    quadratic in a; the root is found in closed form.
    """
    m = params.mass_kg
    a_force = (
        params.motor_force_max_n - float(resistance_force_n(v_mps, grade_rad, rolling_resistance, params))
    ) / m
    p_wheel_max = p_bus_max_w * params.eta_motor * params.eta_transmission - float(
        steering_power_w(yaw_rate_radps, params)
    )
    # (F_res(v) + m a) (v + a dt/2) = p_wheel_max, with F_res taken at v (drag change is second order).
    f_res = float(resistance_force_n(v_mps, grade_rad, rolling_resistance, params))
    qa, qb, qc = 0.5 * m * dt_s, m * v_mps + 0.5 * f_res * dt_s, f_res * v_mps - p_wheel_max
    a_power = (-qb + np.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
    return float(min(a_force, a_power))


def sustainable_speed_mps(grade_rad: ArrayLike, rolling_resistance: float, curvature_1pm: ArrayLike,
                          v_max_mps: float, params: VehicleParams) -> FloatArray:
    """Highest steady speed (<= ``v_max_mps``) the traction motors can hold: resistance (eq. 13 without
    inertia) plus steering power within the motors' power at the wheel, and the resistance within
    their force limit (0 where even that fails). Bisection on speed, vectorised over the points."""
    grade = np.asarray(grade_rad, dtype=float)
    kappa = np.abs(np.broadcast_to(np.asarray(curvature_1pm, dtype=float), grade.shape))
    p_wheel = params.motor_power_max_w * params.eta_motor * params.eta_transmission

    def fits(v: FloatArray) -> NDArray[np.bool_]:
        force = resistance_force_n(v, grade, rolling_resistance, params)
        power = force * v + steering_power_w(v * kappa, params)
        return np.asarray((power <= p_wheel) & (force <= params.motor_force_max_n))

    lo, hi = np.zeros(grade.shape), np.full(grade.shape, float(v_max_mps))
    top = fits(hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok = fits(mid)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return np.asarray(np.where(top, float(v_max_mps), lo), dtype=np.float64)
