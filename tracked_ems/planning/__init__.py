"""Local speed planning (paper section II.A): path geometry, eq. (1)-(3) planner, replanning, resampling."""

from tracked_ems.planning.curvature import PathGeometry, path_geometry
from tracked_ems.planning.local_planner import LocalPlanner, stops_from_dwell
from tracked_ems.planning.params import PlannerParams, load_planner_params
from tracked_ems.planning.resample import (
    distance_at_times,
    mean_speeds_over_steps,
    speed_at_times,
    speeds_at_times,
    state_at_time,
)
from tracked_ems.planning.speed_planner import SpeedProfile, plan_speed

__all__ = [
    "LocalPlanner",
    "PathGeometry",
    "PlannerParams",
    "SpeedProfile",
    "distance_at_times",
    "load_planner_params",
    "mean_speeds_over_steps",
    "path_geometry",
    "plan_speed",
    "speed_at_times",
    "speeds_at_times",
    "state_at_time",
    "stops_from_dwell",
]
