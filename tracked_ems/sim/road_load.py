"""The rolling resistance a recorded drive met, from the power it measured (eq. 13 solved for f).

A field bag has the vehicle's speed, yaw rate and grade, but not the ground under it; the
ground is most of the demand off road (f from 0.035 on asphalt to 0.12 in mud). Where the bag
also has the DC-bus power the genset and the battery delivered (``p_gen + p_batt = p_req +
p_brake``), eq. 13 is linear in f while the motors drive and do not brake or saturate:

    f = (p_bus eta_m eta_t - P_wheel(f = 0)) / (m g v)

One such step is noisy (the reported power and the speed's step are not sampled at the same
instant), so f is fitted over windows of ``WINDOW_S``: the ratio of the sums, which keeps the
window's rolling-resistance energy (a median of the steps' f ran 3 % low on a recorded drive); a
window with too few driving steps takes its nearest neighbour's value. No library fits this: it is
eq. 13 of this vehicle model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tracked_ems.model.params import VehicleParams
from tracked_ems.model.vehicle import wheel_power_w
from tracked_ems.sim.scenario import ROLLING_RESISTANCE_RANGE

FloatArray = NDArray[np.float64]

WINDOW_S = 30.0  # one rolling-resistance value per window
MIN_SPEED_MPS = 1.0  # below this f is poorly observed (the power is small against its noise)
MIN_POWER_W = 2_000.0  # a driving step: at least this much measured
MOTOR_LIMIT_MARGIN = 0.98  # a step at the motors' limit says only that f is at least something
MIN_STEPS = 5  # driving steps a window needs for its own value
F_BOUNDS = (0.005, 0.5)  # an estimate outside this is clamped (ground no tracked vehicle drives on)


@dataclass(frozen=True)
class RoadLoadEstimate:
    t_s: FloatArray  # window centres
    rolling_resistance: FloatArray  # per window
    observed: NDArray[np.bool_]  # the window had enough driving steps (else its neighbour's value)
    steps_used: int

    def at(self, t_s: FloatArray) -> FloatArray:
        """Piecewise constant per window, at the times ``t_s``."""
        edges = 0.5 * (self.t_s[1:] + self.t_s[:-1])
        return np.asarray(self.rolling_resistance[np.searchsorted(edges, t_s)], dtype=np.float64)


def estimate_rolling_resistance(t_s: FloatArray, v_mps: FloatArray, grade_rad: FloatArray, yaw_rate_radps: FloatArray,
                                power_t_s: FloatArray, p_bus_w: FloatArray, vehicle: VehicleParams,
                                dt_s: float = 1.0, window_s: float = WINDOW_S) -> RoadLoadEstimate | None:
    """f over the drive sampled at ``t_s`` (speed, grade, yaw rate) with the bus power ``p_bus_w``
    measured at ``power_t_s``; None when no window has enough driving steps."""
    if t_s.size < 2 or power_t_s.size < 2:
        return None
    grid = np.arange(float(t_s[0]), float(t_s[-1]), dt_s)
    if grid.size < 2:
        return None
    v = np.abs(np.interp(grid, t_s, v_mps))
    v_mean = 0.5 * (v[1:] + v[:-1])
    a = np.diff(v) / dt_s
    middle = grid[:-1] + 0.5 * dt_s
    grade = np.interp(middle, t_s, grade_rad)
    yaw = np.interp(middle, t_s, yaw_rate_radps)
    p_meas = np.interp(middle, power_t_s, p_bus_w)
    eta = vehicle.eta_motor * vehicle.eta_transmission
    free = wheel_power_w(v_mean, a, grade, yaw, 0.0, vehicle)
    rolling = vehicle.mass_kg * vehicle.g_mps2 * np.maximum(v_mean, 1e-9)
    excess = p_meas * eta - free
    f_step = excess / rolling
    driving = ((v_mean >= MIN_SPEED_MPS) & (p_meas >= MIN_POWER_W)
               & (p_meas <= MOTOR_LIMIT_MARGIN * vehicle.motor_power_max_w) & (f_step > 0.0))
    n_windows = max(int(np.ceil((grid[-1] - grid[0]) / window_s)), 1)
    which = np.minimum(((middle - grid[0]) / window_s).astype(int), n_windows - 1)
    values = np.full(n_windows, np.nan)
    for w in range(n_windows):
        chosen = driving & (which == w)
        if chosen.sum() >= MIN_STEPS:
            values[w] = float(excess[chosen].sum() / rolling[chosen].sum())
    observed = np.isfinite(values)
    if not observed.any():
        return None
    index = np.arange(n_windows)
    known = index[observed]
    nearest = known[np.abs(index[:, None] - known[None, :]).argmin(axis=1)]
    lo, hi = max(F_BOUNDS[0], ROLLING_RESISTANCE_RANGE[0]), min(F_BOUNDS[1], ROLLING_RESISTANCE_RANGE[1])
    centres = grid[0] + window_s * (index + 0.5)
    return RoadLoadEstimate(centres, np.clip(values[nearest], lo, hi), observed, int(driving.sum()))
