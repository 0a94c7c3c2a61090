"""The predictor interface: fit on windows, forecast H_p speeds from history (+ plan).

Every predictor validates its input the same way (NaN/Inf/negative speeds raise
``ValueError``; a history shorter than H_h is padded with its earliest sample) and bounds
its output with eq. (18), so a forecast is never negative and never above v_max.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.errors import InputError
from tracked_ems.prediction.params import PredictorParams

if TYPE_CHECKING:
    from tracked_ems.prediction.windows import Windows

FloatArray = NDArray[np.float64]


def bound_speeds_mps(v_mps: FloatArray, v_min_mps: float, v_max_mps: float) -> FloatArray:
    """Eq. (18): clamp predicted speeds to [v_min, v_max]."""
    return np.clip(v_mps, v_min_mps, v_max_mps)


def check_speeds_mps(values: FloatArray, where: str) -> None:
    """Raise ValueError naming the first NaN/Inf or negative speed in ``values``."""
    for bad, reason in ((~np.isfinite(values), "must be finite"), (values < 0.0, "speed must be >= 0")):
        if bad.any():
            index = tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), values.shape))
            label = ", ".join(str(i) for i in index)
            raise InputError(f"{where}[{label}] is {values[index]} ({reason})")


def pad_history_mps(history_mps: ArrayLike, history_steps: int) -> FloatArray:
    """The last ``history_steps`` samples; a shorter history is padded in front with its earliest sample."""
    history = np.asarray(history_mps, dtype=np.float64).reshape(-1)
    if history.size == 0:
        raise InputError("history_mps is empty: need at least the current speed")
    check_speeds_mps(history, "history_mps")
    if history.size >= history_steps:
        return history[-history_steps:]
    return np.concatenate([np.full(history_steps - history.size, history[0]), history])


class Predictor(ABC):
    """Forecast of the actual speed at t+dt ... t+H_p*dt from the speed history and the plan."""

    name: str = ""
    uses_plan: bool = False  # True: the planned speed sequence is a required input

    def __init__(self, params: PredictorParams) -> None:
        self.params = params

    @property
    def history_steps(self) -> int:
        return self.params.history_steps

    @property
    def horizon_steps(self) -> int:
        return self.params.horizon_steps

    def fit(self, windows: Windows, validation: Windows | None = None) -> None:  # noqa: B027
        """Learn from training windows, early-stopping on ``validation`` (no-op if parameter-free)."""

    def predict(self, history_mps: ArrayLike, plan_mps: ArrayLike | None = None) -> FloatArray:
        """Forecast (H_p,) from a history (any length >= 1, oldest first) and the plan (H_p,)."""
        history = pad_history_mps(history_mps, self.history_steps)[None, :]
        plan = None if plan_mps is None else np.asarray(plan_mps, dtype=np.float64).reshape(1, -1)
        return np.asarray(self.predict_batch(history, plan)[0], dtype=np.float64)

    def predict_batch(self, history_mps: ArrayLike, plan_mps: ArrayLike | None = None) -> FloatArray:
        """Forecasts (N, H_p) from histories (N, H_h) and plans (N, H_p)."""
        history = np.asarray(history_mps, dtype=np.float64)
        if history.ndim != 2 or history.shape[1] != self.history_steps:
            raise InputError(f"history_mps: expected shape (N, {self.history_steps}), got {history.shape}")
        check_speeds_mps(history, "history_mps")
        plan: FloatArray | None = None
        if plan_mps is not None:
            plan = np.asarray(plan_mps, dtype=np.float64)
            if plan.ndim != 2 or plan.shape != (history.shape[0], self.horizon_steps):
                raise InputError(
                    f"plan_mps: expected shape ({history.shape[0]}, {self.horizon_steps}), got {plan.shape}"
                )
            check_speeds_mps(plan, "plan_mps")
        elif self.uses_plan:
            raise InputError(f"predictor {self.name} needs the planned speed sequence (plan_mps is None)")
        forecast = self._predict_batch(history, plan)
        return bound_speeds_mps(forecast, self.params.v_min_mps, self.params.v_max_mps)

    @abstractmethod
    def _predict_batch(self, history_mps: FloatArray, plan_mps: FloatArray | None) -> FloatArray:
        """Unbounded forecasts (N, H_p) from validated inputs."""
