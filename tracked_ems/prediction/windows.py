"""Prediction windows: past H_h actual speeds, the plan for the next H_p steps, the actual next H_p speeds.

A window at step k (time t_k) holds ``history[k] = v(t_{k-H_h+1}) ... v(t_k)`` (the
current speed last; padded with the earliest sample at start-up), ``plan[k]`` = the
planned speeds at t_k+dt ... t_k+H_p*dt known at t_k, and ``target[k]`` = the actual
speeds at those times. History-only windows (from recorded speed traces) have no plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.prediction.base import check_speeds_mps

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Windows:
    """N windows; ``group`` names the drive (path, seed) each window came from."""

    history_mps: FloatArray  # (N, H_h)
    plan_mps: FloatArray | None  # (N, H_p), None for history-only windows
    target_mps: FloatArray  # (N, H_p)
    group: tuple[str, ...]  # (N,)

    def __post_init__(self) -> None:
        n = self.history_mps.shape[0]
        if self.history_mps.ndim != 2 or self.target_mps.ndim != 2 or self.target_mps.shape[0] != n:
            raise InputError(
                f"windows: inconsistent shapes {self.history_mps.shape}, {self.target_mps.shape}"
            )
        if self.plan_mps is not None and self.plan_mps.shape != self.target_mps.shape:
            raise InputError(
                f"windows: plan shape {self.plan_mps.shape} != target shape {self.target_mps.shape}"
            )
        if len(self.group) != n:
            raise InputError(f"windows: {len(self.group)} group labels for {n} windows")

    @property
    def n_windows(self) -> int:
        return int(self.history_mps.shape[0])

    @property
    def history_steps(self) -> int:
        return int(self.history_mps.shape[1])

    @property
    def horizon_steps(self) -> int:
        return int(self.target_mps.shape[1])

    def select(self, mask: NDArray[np.bool_]) -> Windows:
        """The windows where ``mask`` is true."""
        index = np.flatnonzero(mask)
        return Windows(
            self.history_mps[index],
            None if self.plan_mps is None else self.plan_mps[index],
            self.target_mps[index],
            tuple(self.group[i] for i in index),
        )

    def without_plan(self) -> Windows:
        """The same windows, history-only."""
        return Windows(self.history_mps, None, self.target_mps, self.group)


def concat_windows(parts: list[Windows]) -> Windows:
    """All windows of ``parts`` in order; the plan is kept only if every part has one."""
    if not parts:
        raise InputError("concat_windows: no windows")
    has_plan = all(p.plan_mps is not None for p in parts)
    plans = [p.plan_mps for p in parts if p.plan_mps is not None]
    return Windows(
        np.concatenate([p.history_mps for p in parts]),
        np.concatenate(plans) if has_plan else None,
        np.concatenate([p.target_mps for p in parts]),
        tuple(g for p in parts for g in p.group),
    )


def history_matrix_mps(v_mps: FloatArray, history_steps: int, n_windows: int) -> FloatArray:
    """Rows k = 0..n_windows-1: v[k-H_h+1 .. k], indices below 0 padded with v[0]."""
    index = np.arange(n_windows)[:, None] + np.arange(-history_steps + 1, 1)[None, :]
    return np.asarray(v_mps[np.maximum(index, 0)], dtype=np.float64)


def windows_from_speeds(
    v_mps: FloatArray,
    plan_mps: FloatArray | None,
    history_steps: int,
    horizon_steps: int,
    group: str,
    measured_v_mps: FloatArray | None = None,
) -> Windows:
    """Windows at every step k with H_p future samples: k = 0 .. len(v)-1-H_p.

    ``v_mps`` is the actual speed at step boundaries; ``plan_mps[k]`` the plan known at
    step k (rows beyond the last window are ignored); ``measured_v_mps`` (same length as
    ``v_mps``) is what a sensor reports and feeds the history (default: the actual speed).
    """
    v = np.asarray(v_mps, dtype=np.float64)
    check_speeds_mps(v, f"{group}: v_mps")
    n = v.size - horizon_steps
    if n < 1:
        raise InputError(f"{group}: {v.size} speed samples, need more than horizon_steps={horizon_steps}")
    measured = v if measured_v_mps is None else np.asarray(measured_v_mps, dtype=np.float64)
    if measured.shape != v.shape:
        raise InputError(f"{group}: measured_v_mps shape {measured.shape} != v_mps shape {v.shape}")
    check_speeds_mps(measured, f"{group}: measured_v_mps")
    target_index = np.arange(n)[:, None] + np.arange(1, horizon_steps + 1)[None, :]
    plan = None
    if plan_mps is not None:
        if plan_mps.ndim != 2 or plan_mps.shape[0] < n or plan_mps.shape[1] != horizon_steps:
            raise InputError(f"{group}: plan_mps shape {plan_mps.shape}, need ({n}+, {horizon_steps})")
        plan = np.asarray(plan_mps[:n], dtype=np.float64)
        check_speeds_mps(plan, f"{group}: plan_mps")
    return Windows(
        history_matrix_mps(measured, history_steps, n),
        plan,
        v[target_index],
        (group,) * n,
    )


def resample_trace_mps(time_s: FloatArray, speed_mps: FloatArray, dt_s: float) -> FloatArray:
    """A speed trace linearly resampled at ``dt_s`` from its first time stamp."""
    n = int(np.floor((time_s[-1] - time_s[0]) / dt_s + 1e-9)) + 1
    grid = time_s[0] + dt_s * np.arange(n)
    return np.asarray(np.interp(grid, time_s, speed_mps), dtype=np.float64)
