"""Parameters of the local speed planner (``config/speed_planner.yaml``, node ``speed_planner``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

from tracked_ems.config import load_params
from tracked_ems.errors import InputError

_POSITIVE = ("v_max_mps", "a_lat_max_mps2", "a_max_mps2", "d_max_mps2", "j_max_mps3", "window_m", "dt_s",
             "tolerance_mps", "rate_hz", "min_segment_m", "grid_spacing_m")
_NON_NEGATIVE = ("v_min_curve_mps", "path_noise_m")


@dataclass(frozen=True)
class PlannerParams:
    """Limits and settings of the speed planner; the speed_planner node's ROS parameters, 1:1."""

    v_max_mps: float = 8.0  # global speed limit (eq. 1)
    a_lat_max_mps2: float = 2.0  # lateral acceleration limit (eq. 1)
    a_max_mps2: float = 1.0  # longitudinal acceleration limit (eq. 2)
    d_max_mps2: float = 1.5  # longitudinal deceleration limit, a positive magnitude (eq. 2)
    j_max_mps3: float = 1.0  # jerk limit (eq. 3)
    jerk_limit: bool = True  # apply eq. 3 (off: the time-optimal forward-backward profile)
    v_min_curve_mps: float = 0.5  # curve speed floor: eq. 1 never asks for less (v_max still caps it)
    window_m: float = 200.0  # local planning window ahead of the vehicle
    grid_spacing_m: float = 1.0  # local planning: path segments longer than this are subdivided
    dt_s: float = 1.0  # sample time of the planned speed sequence
    horizon_steps: int = 5  # length of the planned speed sequence (predictor / MPC horizon)
    tolerance_mps: float = 1e-6  # fixpoint: stop when no speed changes more than this in an iteration
    max_iterations: int = 500  # cap on the eq. 1-3 iterations
    rate_hz: float = 10.0  # replanning rate of the node
    path_noise_m: float = 0.05  # expected path point noise (std), sets the curvature smoothing
    min_segment_m: float = 0.01  # path points closer than this are merged

    def __post_init__(self) -> None:
        for name in _POSITIVE:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"speed planner parameter {name} must be > 0, got {value!r}")
        for name in _NON_NEGATIVE:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"speed planner parameter {name} must be >= 0, got {value!r}")
        for name in ("horizon_steps", "max_iterations"):
            if getattr(self, name) < 1:
                raise InputError(f"speed planner parameter {name} must be >= 1, got {getattr(self, name)!r}")

    @property
    def limits(self) -> dict[str, float]:
        """The kinematic limits, for reports."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)
                if f.name in ("v_max_mps", "a_lat_max_mps2", "a_max_mps2", "d_max_mps2", "j_max_mps3")}


def load_planner_params(path: Path | None = None) -> PlannerParams:
    """Planner parameters from ``config/speed_planner.yaml`` (or ``path``)."""
    return load_params(PlannerParams, "speed_planner", path=path)
