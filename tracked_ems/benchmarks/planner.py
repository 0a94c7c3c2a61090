"""Speed planner benchmark and its time-optimal reference (TOPP-RA).

``run`` times ``plan_speed`` to its fixpoint on a 2000-point path with the jerk limit on (median
of repeated runs), and compares the planner's traversal time with the jerk limit off against
TOPP-RA's time-optimal parametrisation under the same limits: the speed limit of eq. (1) per
point, and -d_max <= s'' <= a_max (eq. 2), rest to rest. TOPP-RA runs on the planner's own grid
(collocation), so both solve the same discrete problem and should agree closely; a gap is a bug.

The 2000-point path is the Suzuka centre line resampled to 2000 points (~2.9 m apart) when the
shared data is present, else a deterministic synthetic closed track of the same size.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tracked_ems.experiments.dataset import shared_data_dir
from tracked_ems.planning.curvature import path_geometry
from tracked_ems.planning.params import PlannerParams, load_planner_params
from tracked_ems.planning.speed_planner import plan_speed, segment_times_s, speed_limit_mps
from tracked_ems.tables import read_table

FloatArray = NDArray[np.float64]

BENCH_POINTS = 2000
_BENCH_PATH = "tumftm_suzuka_centerline.csv"


def shared_paths_dir() -> Path | None:
    """``$TRACKED_EMS_SHARED_DATA/paths`` or ``../shared/data/paths`` beside the repository, if present."""
    paths = shared_data_dir() / "paths"
    return paths if paths.is_dir() else None


def read_xy(path: Path) -> tuple[FloatArray, FloatArray]:
    """x_m, y_m columns of a path CSV."""
    table = read_table(path)
    return table.column("x_m"), table.column("y_m")


def synthetic_track(n_points: int = BENCH_POINTS) -> tuple[FloatArray, FloatArray]:
    """A closed track of about 5.8 km with curves from straights to hairpins (fixed, seedless)."""
    theta = np.linspace(0.0, 2.0 * np.pi, n_points, endpoint=False)
    radius = 900.0 + 250.0 * np.cos(3 * theta) + 120.0 * np.sin(7 * theta + 0.4) + 40.0 * np.cos(13 * theta)
    return radius * np.cos(theta), radius * np.sin(theta)


def bench_path(n_points: int = BENCH_POINTS) -> tuple[FloatArray, FloatArray, str]:
    """(s, curvature, name) of the benchmark path with exactly ``n_points`` points."""
    folder = shared_paths_dir()
    if folder is not None and (folder / _BENCH_PATH).is_file():
        x, y = read_xy(folder / _BENCH_PATH)
        name = f"{_BENCH_PATH} resampled"
    else:
        x, y = synthetic_track(n_points)
        name = "synthetic closed track"
    geometry = path_geometry(x, y)
    s = np.linspace(0.0, float(geometry.s_m[-1]), n_points)
    return s, np.interp(s, geometry.s_m, geometry.curvature_1pm), name


def toppra_traversal_time_s(s_m: FloatArray, v_limit_mps: FloatArray, a_max_mps2: float,
                            d_max_mps2: float) -> tuple[float, FloatArray]:
    """TOPP-RA's time-optimal rest-to-rest traversal of the grid ``s_m``: (time, speed per point).

    The path is the arc length itself (one coordinate, q(s) = s), so TOPP-RA's joint velocity and
    acceleration limits are the speed limit per point and [-d_max, a_max].
    """
    import toppra
    import toppra.algorithm
    import toppra.constraint

    path = toppra.SplineInterpolator(s_m, s_m.reshape(-1, 1))
    grid = s_m.copy()
    v_at = dict(zip(grid.tolist(), v_limit_mps.tolist()))

    def v_bounds(s: float) -> FloatArray:
        v = v_at.get(float(s))
        if v is None:
            v = float(np.interp(s, grid, v_limit_mps))
        return np.array([[-v, v]])

    velocity = toppra.constraint.JointVelocityConstraintVarying(v_bounds)
    acceleration = toppra.constraint.JointAccelerationConstraint(
        np.array([[-d_max_mps2, a_max_mps2]]),
        discretization_scheme=toppra.constraint.DiscretizationType.Collocation)
    instance = toppra.algorithm.TOPPRA([velocity, acceleration], path, gridpoints=grid, solver_wrapper="seidel")
    _sdd, sd, _ = instance.compute_parameterization(0.0, 0.0)  # returns (sdd, sd, v)
    if sd is None:
        raise RuntimeError("TOPP-RA found no parametrisation")
    speed = np.asarray(sd, dtype=np.float64)
    return float(np.sum(segment_times_s(s_m, speed))), speed


def compare_with_toppra(s_m: FloatArray, curvature_1pm: FloatArray, params: PlannerParams) -> dict[str, float]:
    """Planner (jerk limit off) vs TOPP-RA, rest to rest, same limits: times, ratio, wall times."""
    no_jerk = replace(params, jerk_limit=False)
    started = time.perf_counter()
    profile = plan_speed(s_m, curvature_1pm, no_jerk, stop_at_s_m=float(s_m[-1]))
    planner_wall = time.perf_counter() - started
    v_limit = speed_limit_mps(profile.curvature_1pm, params)
    v_limit[-1] = 0.0
    started = time.perf_counter()
    toppra_time, _speed = toppra_traversal_time_s(profile.s_m, v_limit, params.a_max_mps2, params.d_max_mps2)
    toppra_wall = time.perf_counter() - started
    return {"time_s": toppra_time, "planner_time_s": profile.duration_s,
            "ratio": profile.duration_s / toppra_time, "toppra_wall_s": toppra_wall, "planner_wall_s": planner_wall,
            "points": int(profile.n_points)}


def _median_plan_s(s: FloatArray, kappa: FloatArray, params: PlannerParams, repeats: int) -> tuple[float, float, int]:
    plan_speed(s, kappa, params)  # warm-up (imports, caches)
    times = []
    profile = None
    for _ in range(repeats):
        started = time.perf_counter()
        profile = plan_speed(s, kappa, params)
        times.append(time.perf_counter() - started)
    assert profile is not None
    return float(np.median(times)), float(np.percentile(times, 99)), profile.iterations


def run(quick: bool = False) -> dict[str, Any]:
    """Planner timing on a 2000-point path (jerk on), and the TOPP-RA comparison on it and each real path."""
    params = load_planner_params()
    s, kappa, name = bench_path()
    repeats = 20 if quick else 200
    p50, p99, iterations = _median_plan_s(s, kappa, replace(params, jerk_limit=True), repeats)
    p50_nojerk, _, _ = _median_plan_s(s, kappa, replace(params, jerk_limit=False), repeats)
    result: dict[str, Any] = {
        "p50_s": p50, "p99_s": p99, "path": name, "path_points": int(s.size),
        "path_length_m": float(s[-1]), "jerk_limit": True, "iterations": iterations, "repeats": repeats,
        "p50_no_jerk_s": p50_nojerk, "limits": params.limits,
    }
    try:
        reference = compare_with_toppra(s, kappa, params)
    except ImportError as exc:
        result["toppra"] = {"skipped": f"toppra not installed ({exc})"}
        return result
    result["toppra"] = {k: reference[k] for k in ("time_s", "planner_time_s", "ratio")}
    result["toppra_wall_s"] = reference["toppra_wall_s"]
    folder = shared_paths_dir()
    if folder is not None and not quick:
        per_path = {}
        for path in sorted(folder.glob("*.csv")):
            x, y = read_xy(path)
            geometry = path_geometry(x, y, noise_m=params.path_noise_m)
            per_path[path.stem] = compare_with_toppra(geometry.s_m, geometry.curvature_1pm, params)
        result["toppra_paths"] = per_path
    return result
