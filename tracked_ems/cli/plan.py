"""``tracked-ems plan``: the local speed planner (eq. 1-3) over a whole path file, as JSON.

The path is a scenario path CSV (``x_m, y_m``; optional ``v_max_mps`` per point and ``stop_s``:
points with a stop get v = 0). The plan starts at the first point with ``--v0`` (default at rest)
and ends with a stop at the last point of an open path; a closed loop is planned for one lap back
to its first point, ending free unless ``--stop-at-end``. Limits come from
``config/speed_planner.yaml`` (or ``--config``) and can be overridden by the options below.
"""

from __future__ import annotations

import argparse
from typing import Any

from tracked_ems.errors import InputError

_OVERRIDES = (
    ("--v-max", "v_max_mps", "global speed limit, m/s"),
    ("--a-lat-max", "a_lat_max_mps2", "lateral acceleration limit, m/s^2"),
    ("--a-max", "a_max_mps2", "acceleration limit, m/s^2"),
    ("--d-max", "d_max_mps2", "deceleration limit (positive), m/s^2"),
    ("--j-max", "j_max_mps3", "jerk limit, m/s^3"),
    ("--v-min-curve", "v_min_curve_mps", "curve speed floor, m/s"),
    ("--path-noise", "path_noise_m", "path point noise (std) for the curvature smoothing, m"),
)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("plan", help="plan speeds over a path (eq. 1-3), write JSON")
    parser.add_argument("--path", required=True, help="path CSV with x_m,y_m (optional v_max_mps, stop_s)")
    parser.add_argument("--json", required=True, help="output JSON")
    parser.add_argument("--config", default=None, help="planner parameter file (default config/speed_planner.yaml)")
    for flag, field, text in _OVERRIDES:
        parser.add_argument(flag, dest=field, type=float, default=None, help=f"{text} (overrides the config)")
    jerk = parser.add_mutually_exclusive_group()
    jerk.add_argument("--no-jerk-limit", dest="jerk_limit", action="store_false", default=None,
                      help="eq. 1-2 only: the time-optimal forward-backward profile")
    jerk.add_argument("--jerk-limit", dest="jerk_limit", action="store_true", help="apply eq. 3 (default)")
    parser.add_argument("--v0", type=float, default=0.0, help="speed at the first point, m/s (default 0)")
    parser.add_argument("--a0", type=float, default=0.0, help="acceleration at the first point, m/s^2 (default 0)")
    parser.add_argument("--stop-at-end", action="store_true", help="closed loop: stop at the end of the lap")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import dataclasses
    import time
    from pathlib import Path

    import numpy as np

    from tracked_ems.cli.common import write_json
    from tracked_ems.planning import load_planner_params, path_geometry
    from tracked_ems.planning.whole_path import plan_whole_path, whole_path
    from tracked_ems.sim.scenario import PathScenario, load_scenario

    params = load_planner_params(Path(args.config) if args.config else None)
    overrides = {field: getattr(args, field) for _flag, field, _text in _OVERRIDES if getattr(args, field) is not None}
    if args.jerk_limit is not None:
        overrides["jerk_limit"] = args.jerk_limit
    for field, value in overrides.items():
        if isinstance(value, float) and not np.isfinite(value):
            raise InputError(f"--{field}: must be finite, got {value}")
    params = dataclasses.replace(params, **overrides)  # __post_init__ checks the values

    scenario = load_scenario(args.path)
    if not isinstance(scenario, PathScenario):
        raise InputError(f"{args.path}: a speed trace, not a path (needs x_m,y_m columns)")
    started = time.perf_counter()
    geometry = path_geometry(scenario.x_m, scenario.y_m, noise_m=params.path_noise_m,
                             min_segment_m=params.min_segment_m)
    path = whole_path(geometry, params.v_max_mps, scenario.v_max_mps, scenario.stop_s)
    profile = plan_whole_path(path, params, v0_mps=args.v0, a0_mps2=args.a0, stop_at_end=args.stop_at_end)
    wall = time.perf_counter() - started
    n = profile.n_points
    write_json(args.json, {
        "path": str(args.path), "closed": geometry.closed, "length_m": float(path.s_m[-1]),
        "s_m": profile.s_m, "v_mps": profile.v_mps, "a_mps2": profile.a_mps2, "t_s": profile.t_s,
        "curvature_1pm": profile.curvature_1pm, "v_limit_mps": profile.v_limit_mps,
        "x_m": path.x_m[:n], "y_m": path.y_m[:n],
        "limits": params.limits, "jerk_limit": params.jerk_limit,
        "converged": profile.converged, "iterations": profile.iterations,
        "initial_speed_feasible": profile.initial_speed_feasible, "message": profile.message,
        "duration_s": profile.duration_s, "points": n, "wall_s": wall,
    })
    print(f"wrote {args.json}: {n} points, {profile.duration_s:.1f} s, {profile.iterations} iterations, "
          f"{'converged' if profile.converged else 'NOT converged'}")
    return 0
