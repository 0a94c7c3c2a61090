"""One speed plan over a whole path (``tracked-ems plan``), not a window ahead of the vehicle.

A closed loop is planned for one lap back to its first point; a stop (``stop_s`` > 0 at a point)
is a speed cap of 0 there, except at the first point, where the plan starts; an open path ends
with a stop at its last point, a lap of a closed loop only when asked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.planning.curvature import PathGeometry
from tracked_ems.planning.params import PlannerParams
from tracked_ems.planning.speed_planner import SpeedProfile, plan_speed

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class WholePath:
    """The points a whole-path plan runs over (a closed loop repeats its first point at the end)."""

    s_m: FloatArray
    curvature_1pm: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    v_cap_mps: FloatArray | None  # per point (stops as 0, the first point free); None: no caps
    closed: bool


def whole_path(geometry: PathGeometry, v_max_limit_mps: float, v_max_mps: ArrayLike | None = None,
               stop_dwell_s: ArrayLike | None = None) -> WholePath:
    """The path's points for one plan: ``v_max_mps`` and ``stop_dwell_s`` are per input point (a
    scenario's columns); stop caps are also capped by the global limit ``v_max_limit_mps``."""
    s, kappa = geometry.s_m, geometry.curvature_1pm
    v_cap = None if v_max_mps is None else geometry.per_point(v_max_mps, "v_max_mps")
    dwell = np.zeros(geometry.n_input_points) if stop_dwell_s is None else np.asarray(stop_dwell_s, dtype=float)
    stop_here = np.maximum.reduceat(dwell, geometry.input_index) > 0.0
    x, y = geometry.x_m, geometry.y_m
    if geometry.closed:  # one lap: back to the first point
        s, kappa = np.append(s, geometry.length_m), np.append(kappa, kappa[0])
        x, y = np.append(x, x[0]), np.append(y, y[0])
        stop_here = np.append(stop_here, stop_here[0])
        if v_cap is not None:
            v_cap = np.append(v_cap, v_cap[0])
    if stop_here[1:].any():
        v_cap = np.where(stop_here, 0.0, np.inf if v_cap is None else v_cap)
        v_cap[0] = np.inf
        v_cap = np.minimum(v_cap, v_max_limit_mps)
    return WholePath(s, kappa, x, y, v_cap, geometry.closed)


def plan_whole_path(path: WholePath, params: PlannerParams, v0_mps: float = 0.0, a0_mps2: float = 0.0,
                    stop_at_end: bool = False) -> SpeedProfile:
    """Eq. (1)-(3) over the whole path from (v0, a0) at its first point."""
    stop_at = float(path.s_m[-1]) if (not path.closed or stop_at_end) else None
    return plan_speed(path.s_m, path.curvature_1pm, params, v0_mps=v0_mps, a0_mps2=a0_mps2,
                      v_max_mps=path.v_cap_mps, stop_at_s_m=stop_at)
