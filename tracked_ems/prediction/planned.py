"""The planned-velocity predictor: the forecast is the local speed planner's sequence."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.prediction.base import Predictor

FloatArray = NDArray[np.float64]


class PlannedPredictor(Predictor):
    """Forecast = plan (paper Table II, "predictive model based on planned velocity")."""

    name = "planned"
    uses_plan = True

    def _predict_batch(self, history_mps: FloatArray, plan_mps: FloatArray | None) -> FloatArray:
        if plan_mps is None:
            raise InputError("planned: plan_mps is None")
        return np.array(plan_mps, dtype=np.float64)
