"""A speed profile over path points as time series: the form the predictor and the EMS consume.

Within a segment the acceleration is constant, so speed is linear and distance quadratic in time;
these functions are exact for the planner's profiles. Past the end of a profile the last speed is
held (0 when the plan ends at a stop): a plan shorter than the horizon keeps its final state.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.errors import InputError
from tracked_ems.planning.speed_planner import SpeedProfile

FloatArray = NDArray[np.float64]


def _sample_times(dt_s: float, n_steps: int, include_start: bool) -> FloatArray:
    if not (np.isfinite(dt_s) and dt_s > 0.0):
        raise InputError(f"dt_s must be > 0, got {dt_s!r}")
    if n_steps < 1:
        raise InputError(f"n_steps must be >= 1, got {n_steps!r}")
    first = 0 if include_start else 1
    return dt_s * np.arange(first, n_steps + 1, dtype=np.float64)


def speed_at_times(profile: SpeedProfile, t_s: ArrayLike) -> FloatArray:
    """Planned speed at times ``t_s`` after the plan's start (t >= 0)."""
    t = np.asarray(t_s, dtype=np.float64)
    if np.any(t < 0.0) or not np.all(np.isfinite(t)):
        raise InputError("speed_at_times: times must be finite and >= 0")
    return np.asarray(np.interp(t, profile.t_s, profile.v_mps), dtype=np.float64)


def speeds_at_times(profile: SpeedProfile, dt_s: float, n_steps: int, include_start: bool = False) -> FloatArray:
    """Planned speed sequence at t = dt, 2 dt, ..., n dt (n values), or from t = 0 with ``include_start``.

    The default is the predictor's target form (the speeds the next n samples will have); with
    ``include_start`` the first value is the current speed and there are n + 1 values.
    """
    return speed_at_times(profile, _sample_times(dt_s, n_steps, include_start))


def planned_speeds_mps(profile: SpeedProfile, elapsed_s: float, dt_s: float, n_steps: int) -> FloatArray:
    """A plan made ``elapsed_s`` ago: its speeds at now + dt ... now + n dt (times before its start
    count as its start)."""
    times = elapsed_s + dt_s * np.arange(1, n_steps + 1, dtype=np.float64)
    return speed_at_times(profile, np.maximum(times, 0.0))


def distance_at_times(profile: SpeedProfile, t_s: ArrayLike) -> FloatArray:
    """Arc length s(t) along the plan (constant acceleration within each segment)."""
    t = np.asarray(t_s, dtype=np.float64)
    if np.any(t < 0.0) or not np.all(np.isfinite(t)):
        raise InputError("distance_at_times: times must be finite and >= 0")
    s, v, a, tp = profile.s_m, profile.v_mps, profile.a_mps2, profile.t_s
    i = np.clip(np.searchsorted(tp, t, side="right") - 1, 0, tp.size - 1)
    dt = t - tp[i]
    inside = i < tp.size - 1
    acc = np.where(inside, a[i], 0.0)
    speed = np.where(inside, v[i], v[-1])
    return np.asarray(s[i] + speed * dt + 0.5 * acc * dt**2, dtype=np.float64)


def mean_speeds_over_steps(profile: SpeedProfile, dt_s: float, n_steps: int) -> FloatArray:
    """Mean planned speed over each step [k dt, (k+1) dt), k = 0..n-1: distance driven / dt."""
    s = distance_at_times(profile, _sample_times(dt_s, n_steps, include_start=True))
    return np.asarray(np.diff(s) / dt_s, dtype=np.float64)


def state_at_time(profile: SpeedProfile, t_s: float) -> tuple[float, float, float]:
    """(s, v, a) of the plan at time ``t_s``: where a vehicle tracking it perfectly would be."""
    s = float(distance_at_times(profile, [t_s])[0])
    v = float(speed_at_times(profile, [t_s])[0])
    i = int(np.clip(np.searchsorted(profile.t_s, t_s, side="right") - 1, 0, profile.t_s.size - 1))
    a = float(profile.a_mps2[i]) if i < profile.t_s.size - 1 else 0.0
    return s, v, a


def profile_from_speeds(v_mps: ArrayLike, dt_s: float) -> SpeedProfile:
    """A speed sequence v(0), v(dt), v(2 dt), ... as a profile: the inverse of ``speeds_at_times``.

    Acceleration constant per step (the forward difference, 0 after the last), distance by the
    trapezoid rule (exact for constant acceleration); no curvature; ends at a stop when the last
    speed is 0. Speed-trace scenarios and braking past a path's end send their plans this way."""
    v = np.asarray(v_mps, dtype=np.float64).reshape(-1)
    if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v < 0.0):
        raise InputError("profile_from_speeds: speeds must be a non-empty sequence of finite values >= 0")
    if not (np.isfinite(dt_s) and dt_s > 0.0):
        raise InputError(f"profile_from_speeds: dt_s must be > 0, got {dt_s!r}")
    t = dt_s * np.arange(v.size, dtype=np.float64)
    a = np.append(np.diff(v) / dt_s, 0.0)
    s = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt_s)))
    return SpeedProfile(s, v, a, t, np.zeros(v.size), v.copy(), 0, True, True, bool(v[-1] == 0.0), "")
