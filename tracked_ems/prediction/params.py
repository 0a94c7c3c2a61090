"""Parameters of the velocity predictors, loaded from ``config/velocity_predictor.yaml``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tracked_ems.config import load_params
from tracked_ems.errors import InputError
from tracked_ems.model.params import V_MAX_MPS
from tracked_ems.params import check_ranges, param

PREDICTOR_NAMES = ("exponential", "markov", "mlp", "planned", "cnn_lstm", "persistence")


@dataclass(frozen=True)
class PredictorParams:
    """Window shape, eq. (18) bounds and per-model settings shared by every predictor."""

    predictor: str = param("cnn_lstm", unit="", choices=PREDICTOR_NAMES,
                           description="the model the velocity_predictor node runs")
    history_steps: int = param(10, unit="steps", lo=1, hi=10_000,
                               description="H_h: past samples of actual speed, the current one included")
    horizon_steps: int = param(5, unit="steps", lo=1, hi=1000,
                               description="H_p: predicted samples at t+dt ... t+H_p*dt (paper: 5 s; = speed_planner "
                                           "horizon_steps)")
    dt_s: float = param(1.0, unit="s", lo=1e-3, hi=60.0,
                        description="sample time of history and forecast (= speed_planner dt_s)")
    v_min_mps: float = param(0.0, unit="m/s", lo=0.0, hi=50.0, description="eq. (18) lower bound")
    v_max_mps: float = param(V_MAX_MPS, unit="m/s", lo=0.0, lo_open=True, hi=50.0,
                             description="eq. (18) upper bound: the vehicle's top speed (= speed_planner v_max_mps)")
    exponential_theta: float = param(0.05, unit="", lo=0.0, hi=1.0,
                                     description="decay per step of the exponential (index) model (paper Table II)")
    weights_dir: str = param("", unit="",
                             description="folder with trained markov/mlp/cnn_lstm files; empty = the shipped ones")

    def __post_init__(self) -> None:
        check_ranges(self, "velocity_predictor")
        if not self.v_min_mps < self.v_max_mps:
            raise InputError(f"velocity_predictor: need v_min_mps < v_max_mps, got {self.v_min_mps}, "
                             f"{self.v_max_mps}")


def load_predictor_params(path: Path | None = None) -> PredictorParams:
    """Predictor parameters from ``config/velocity_predictor.yaml`` (or ``path``)."""
    return load_params(PredictorParams, "velocity_predictor", path=path)
