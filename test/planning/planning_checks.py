"""Independent checks for the planner tests: eq. (1)-(3) recomputed from a profile's s and v only."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tracked_ems.planning.params import PlannerParams
from tracked_ems.planning.speed_planner import SpeedProfile
from tracked_ems.tables import read_table

PATHS_DIR = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "paths"
TOL = 1e-6


def real_paths() -> list[Path]:
    return sorted(PATHS_DIR.glob("*.csv"))


def load_xy(path: Path) -> tuple[np.ndarray, np.ndarray]:
    table = read_table(path)
    return table.column("x_m"), table.column("y_m")


def violations(profile: SpeedProfile, params: PlannerParams, a0: float, curvature: np.ndarray,
               v_cap: np.ndarray | None = None, jerk: bool = True, tau_before: float = 0.0) -> dict[str, float]:
    """Largest violation of each constraint, from finite differences of s and v only (<= 0: none)."""
    s, v = profile.s_m, profile.v_mps
    ds = np.diff(s)
    acc = np.diff(v**2) / (2.0 * ds)
    tau = 2.0 * ds / (v[:-1] + v[1:])
    with np.errstate(divide="ignore", over="ignore"):
        v_curve = np.maximum(np.sqrt(params.a_lat_max_mps2 / np.abs(curvature)), params.v_min_curve_mps)
    v_lim = np.minimum(v_curve, params.v_max_mps)
    if v_cap is not None:
        v_lim = np.minimum(v_lim, v_cap)
    out = {
        "eq1": float(np.max(v[1:] - v_lim[1:])) if v.size > 1 else 0.0,
        "a_max": float(np.max(acc - params.a_max_mps2)),
        "d_max": float(np.max(-params.d_max_mps2 - acc)),
        "v_neg": float(np.max(-v)),
        "t": float(np.max(-np.diff(profile.t_s))),
        "t_sum": float(np.max(np.abs(np.diff(profile.t_s) - tau))),
    }
    if jerk:
        tau = tau.copy()
        tau[0] += tau_before
        acc_ext = np.concatenate(([a0], acc, [0.0] if profile.ends_at_stop else []))
        tau_ext = np.concatenate(([0.0], tau, [0.0] if profile.ends_at_stop else []))
        j = np.diff(acc_ext) / (0.5 * (tau_ext[:-1] + tau_ext[1:]))
        out["jerk"] = float(np.max(np.abs(j)) - params.j_max_mps3)
    if profile.ends_at_stop:
        out["stop"] = float(v[-1])
    return out


def assert_within_limits(viol: dict[str, float], skip: tuple[str, ...] = ()) -> None:
    bad = {k: x for k, x in viol.items() if k not in skip and x > TOL}
    assert not bad, f"constraint violations: {bad}"
