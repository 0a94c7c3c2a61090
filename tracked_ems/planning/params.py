"""Parameters of the local speed planner (``config/speed_planner.yaml``, node ``speed_planner``)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

from tracked_ems.config import load_params
from tracked_ems.model.params import V_MAX_MPS
from tracked_ems.params import check_ranges, param


@dataclass(frozen=True)
class PlannerParams:
    """Limits and settings of the speed planner; the speed_planner node's ROS parameters, 1:1."""

    v_max_mps: float = param(V_MAX_MPS, unit="m/s", lo=0.0, lo_open=True, hi=50.0,
                             description="global speed limit, the vehicle's top speed (eq. 1)")
    a_lat_max_mps2: float = param(2.0, unit="m/s^2", lo=0.0, lo_open=True, hi=20.0,
                                  description="lateral acceleration limit (eq. 1)")
    a_max_mps2: float = param(1.0, unit="m/s^2", lo=0.0, lo_open=True, hi=20.0,
                              description="longitudinal acceleration limit (eq. 2)")
    d_max_mps2: float = param(1.5, unit="m/s^2", lo=0.0, lo_open=True, hi=20.0,
                              description="longitudinal deceleration limit, a positive magnitude (eq. 2)")
    j_max_mps3: float = param(1.0, unit="m/s^3", lo=0.0, lo_open=True, hi=100.0, description="jerk limit (eq. 3)")
    jerk_limit: bool = param(True, unit="",
                             description="apply eq. 3 (false: the time-optimal forward-backward profile of eq. 1-2)")
    v_min_curve_mps: float = param(0.5, unit="m/s", lo=0.0, hi=50.0,
                                   description="curve speed floor: eq. 1 never asks for less (v_max still caps it)")
    window_m: float = param(200.0, unit="m", lo=1.0, hi=1e5, description="local planning window ahead of the vehicle")
    grid_spacing_m: float = param(1.0, unit="m", lo=1e-3, hi=1e3,
                                  description="local planning: path segments longer than this are subdivided")
    dt_s: float = param(1.0, unit="s", lo=1e-3, hi=60.0, description="sample time of the planned speed sequence")
    horizon_steps: int = param(5, unit="steps", lo=1, hi=1000,
                               description="length of the planned speed sequence (predictor / MPC horizon)")
    tolerance_mps: float = param(1e-6, unit="m/s", lo=1e-15, hi=1.0,
                                 description="fixpoint: stop when no speed changes more than this in an iteration")
    max_iterations: int = param(500, unit="", lo=1, hi=1_000_000, description="cap on the eq. 1-3 iterations")
    rate_hz: float = param(10.0, unit="Hz", lo=1e-3, hi=1000.0,
                           description="replanning rate: at most one plan per 1/rate_hz of odometry time")
    path_noise_m: float = param(0.05, unit="m", lo=0.0, hi=10.0,
                                description="expected path point noise (std), sets the curvature smoothing")
    min_segment_m: float = param(0.01, unit="m", lo=1e-6, hi=10.0,
                                 description="path points closer than this are merged")

    def __post_init__(self) -> None:
        check_ranges(self, "speed_planner")

    @property
    def limits(self) -> dict[str, float]:
        """The kinematic limits, for reports."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)
                if f.name in ("v_max_mps", "a_lat_max_mps2", "a_max_mps2", "d_max_mps2", "j_max_mps3")}


def load_planner_params(path: Path | None = None) -> PlannerParams:
    """Planner parameters from ``config/speed_planner.yaml`` (or ``path``)."""
    return load_params(PlannerParams, "speed_planner", path=path)
