"""Forecast accuracy: eq. (19) RMSE, per window, per horizon step and per group."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError

FloatArray = NDArray[np.float64]

MPS_TO_KMH = 3.6


def _check_shapes(predicted_mps: FloatArray, actual_mps: FloatArray) -> None:
    if predicted_mps.shape != actual_mps.shape or predicted_mps.ndim != 2:
        raise InputError(
            f"predicted {predicted_mps.shape} and actual {actual_mps.shape} must be equal (N, H_p)"
        )
    if predicted_mps.shape[0] == 0:
        raise InputError("no windows to score")


def window_rmse_mps(predicted_mps: FloatArray, actual_mps: FloatArray) -> FloatArray:
    """Eq. (19), e(k): RMSE over the p horizon steps of each window (with the square the paper drops)."""
    _check_shapes(predicted_mps, actual_mps)
    return np.asarray(np.sqrt(np.mean((predicted_mps - actual_mps) ** 2, axis=1)), dtype=np.float64)


def rmse_mps(predicted_mps: FloatArray, actual_mps: FloatArray) -> float:
    """Eq. (19), e: the mean over the n windows of the per-window RMSE e(k)."""
    return float(np.mean(window_rmse_mps(predicted_mps, actual_mps)))


def rmse_per_step_mps(predicted_mps: FloatArray, actual_mps: FloatArray) -> FloatArray:
    """RMSE at each horizon step i = 1..H_p over all windows."""
    _check_shapes(predicted_mps, actual_mps)
    return np.asarray(np.sqrt(np.mean((predicted_mps - actual_mps) ** 2, axis=0)), dtype=np.float64)


@dataclass(frozen=True)
class Score:
    """Accuracy of one predictor on a set of windows."""

    rmse_mps: float  # eq. (19): mean of the per-window RMSE
    rmse_per_step_mps: tuple[float, ...]
    n_windows: int
    rmse_all_mps: float  # RMSE over every window and step at once (what least squares minimises)

    @property
    def rmse_kmh(self) -> float:
        return self.rmse_mps * MPS_TO_KMH

    def as_dict(self) -> dict[str, object]:
        return {
            "rmse_mps": self.rmse_mps,
            "rmse_kmh": self.rmse_kmh,
            "rmse_per_step_mps": list(self.rmse_per_step_mps),
            "n_windows": self.n_windows,
            "rmse_all_mps": self.rmse_all_mps,
        }


def score(predicted_mps: FloatArray, actual_mps: FloatArray) -> Score:
    """Eq. (19) RMSE and per-step RMSE of ``predicted_mps`` against ``actual_mps``."""
    per_step = rmse_per_step_mps(predicted_mps, actual_mps)
    return Score(
        rmse_mps(predicted_mps, actual_mps),
        tuple(float(v) for v in per_step),
        int(actual_mps.shape[0]),
        float(np.sqrt(np.mean((predicted_mps - actual_mps) ** 2))),
    )


def score_by_group(
    predicted_mps: FloatArray, actual_mps: FloatArray, group: tuple[str, ...]
) -> dict[str, Score]:
    """One score per group label (e.g. per test path), in first-seen order."""
    labels = np.asarray(group)
    return {
        name: score(predicted_mps[labels == name], actual_mps[labels == name])
        for name in dict.fromkeys(group)
    }
