"""Parameters of the velocity predictors, loaded from ``config/velocity_predictor.yaml``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tracked_ems.config import load_params
from tracked_ems.errors import InputError

PREDICTOR_NAMES = ("exponential", "markov", "mlp", "planned", "cnn_lstm", "persistence")


@dataclass(frozen=True)
class PredictorParams:
    """Window shape, eq. (18) bounds and per-model settings shared by every predictor."""

    predictor: str = "cnn_lstm"  # the model the predictor node runs
    history_steps: int = 10  # H_h: past samples of actual speed, the current one included
    horizon_steps: int = 5  # H_p: predicted samples at t+dt ... t+H_p*dt (paper: 5 s)
    dt_s: float = 1.0
    v_min_mps: float = 0.0  # eq. (18) lower bound
    v_max_mps: float = 8.0  # eq. (18) upper bound: the top speed (= speed planner v_max_mps)
    exponential_theta: float = 0.05  # decay per step of the exponential ("index") model
    weights_dir: str = ""  # folder with trained markov/mlp/cnn_lstm files; "" = the shipped ones

    def __post_init__(self) -> None:
        if self.predictor not in PREDICTOR_NAMES:
            raise InputError(
                f"predictor: unknown name {self.predictor!r}, expected one of {', '.join(PREDICTOR_NAMES)}"
            )
        if self.history_steps < 1:
            raise InputError(f"history_steps must be >= 1, got {self.history_steps}")
        if self.horizon_steps < 1:
            raise InputError(f"horizon_steps must be >= 1, got {self.horizon_steps}")
        if not self.dt_s > 0.0:
            raise InputError(f"dt_s must be > 0, got {self.dt_s}")
        if not 0.0 <= self.v_min_mps < self.v_max_mps:
            raise InputError(f"need 0 <= v_min_mps < v_max_mps, got {self.v_min_mps}, {self.v_max_mps}")
        if not 0.0 <= self.exponential_theta <= 1.0:
            raise InputError(f"exponential_theta must be in [0, 1], got {self.exponential_theta}")


def load_predictor_params(path: Path | None = None) -> PredictorParams:
    """Predictor parameters from ``config/velocity_predictor.yaml`` (or ``path``)."""
    return load_params(PredictorParams, "velocity_predictor", path=path)
