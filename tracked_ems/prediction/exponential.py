"""History-only baselines: the exponential ("index") model and constant speed (persistence)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tracked_ems.prediction.base import Predictor

FloatArray = NDArray[np.float64]


def exponential_forecast_mps(
    v_now_mps: FloatArray, a_now_mps2: FloatArray, theta: float, dt_s: float, horizon_steps: int
) -> FloatArray:
    """Index model (Table II, theta = 0.05): a(k+i) = a(k)(1-theta)^i, v(k+i) = v(k+i-1) + a(k+i) dt."""
    decay = (1.0 - theta) ** np.arange(1, horizon_steps + 1)
    return v_now_mps[:, None] + dt_s * a_now_mps2[:, None] * np.cumsum(decay)[None, :]


class ExponentialPredictor(Predictor):
    """The last measured acceleration, decaying geometrically by (1 - theta) per step."""

    name = "exponential"

    def _predict_batch(self, history_mps: FloatArray, plan_mps: FloatArray | None) -> FloatArray:
        dt = self.params.dt_s
        if history_mps.shape[1] >= 2:
            a_now = (history_mps[:, -1] - history_mps[:, -2]) / dt
        else:
            a_now = np.zeros(history_mps.shape[0])
        return exponential_forecast_mps(
            history_mps[:, -1], a_now, self.params.exponential_theta, dt, self.horizon_steps
        )


class PersistencePredictor(Predictor):
    """Constant speed: every future speed equals the current one (the theta = 1 limit of the index model)."""

    name = "persistence"

    def _predict_batch(self, history_mps: FloatArray, plan_mps: FloatArray | None) -> FloatArray:
        return np.repeat(history_mps[:, -1:], self.horizon_steps, axis=1)
