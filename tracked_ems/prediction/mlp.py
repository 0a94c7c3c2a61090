"""Multi-step neural network (paper §IV.A): 3 layers, 10 hidden nodes, trained with L-BFGS.

Input: the speed history (the current speed and the differences of the past samples
to it), output: the H_p future speed changes relative to the current speed; the
forecast is bounded by eq. (18) like every predictor. Pure numpy + scipy.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from tracked_ems.errors import InputError
from tracked_ems.prediction.base import FloatArray, Predictor
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.prediction.windows import Windows


class MlpPredictor(Predictor):
    """History -> tanh hidden layer (10) -> linear H_p outputs."""

    name = "mlp"

    def __init__(
        self,
        params: PredictorParams,
        hidden_units: int = 10,
        l2: float = 1e-4,
        max_iterations: int = 400,
        seed: int = 0,
    ) -> None:
        super().__init__(params)
        self.hidden_units = hidden_units
        self.l2 = l2
        self.max_iterations = max_iterations
        self.seed = seed
        self.speed_scale_mps = params.v_max_mps
        self.delta_scale_mps = 1.0
        n_in, n_out = params.history_steps, params.horizon_steps
        self.w1 = np.zeros((n_in, hidden_units))
        self.b1 = np.zeros(hidden_units)
        self.w2 = np.zeros((hidden_units, n_out))
        self.b2 = np.zeros(n_out)
        self.validation_rmse_mps: float | None = None

    def _features(self, history_mps: FloatArray) -> FloatArray:
        v_now = history_mps[:, -1:]
        deltas = (history_mps[:, :-1] - v_now) / self.delta_scale_mps
        return np.concatenate([v_now / self.speed_scale_mps, deltas], axis=1)

    def _unpack(self, theta: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        n_in, n_h, n_out = self.w1.shape[0], self.hidden_units, self.w2.shape[1]
        sizes = np.cumsum([n_in * n_h, n_h, n_h * n_out])
        return (
            theta[: sizes[0]].reshape(n_in, n_h),
            theta[sizes[0] : sizes[1]],
            theta[sizes[1] : sizes[2]].reshape(n_h, n_out),
            theta[sizes[2] :],
        )

    def _pack(self) -> FloatArray:
        return np.concatenate([self.w1.ravel(), self.b1, self.w2.ravel(), self.b2])

    def _forward(self, x: FloatArray) -> FloatArray:
        return np.asarray(np.tanh(x @ self.w1 + self.b1) @ self.w2 + self.b2, dtype=np.float64)

    def fit(self, windows: Windows, validation: Windows | None = None) -> None:
        """L-BFGS on the MSE of the scaled speed changes (+ L2); keeps the best validation iterate."""
        self.delta_scale_mps = max(float(np.std(windows.target_mps - windows.history_mps[:, -1:])), 1e-3)
        x = self._features(windows.history_mps)
        y = (windows.target_mps - windows.history_mps[:, -1:]) / self.delta_scale_mps
        rng = np.random.default_rng(self.seed)
        n_in, n_h, n_out = x.shape[1], self.hidden_units, y.shape[1]
        self.w1 = rng.normal(0.0, 1.0 / np.sqrt(n_in), (n_in, n_h))
        self.b1 = np.zeros(n_h)
        self.w2 = np.zeros((n_h, n_out))  # starts as persistence (zero speed change)
        self.b2 = np.zeros(n_out)
        n = x.shape[0]

        def loss_and_grad(theta: FloatArray) -> tuple[float, FloatArray]:
            w1, b1, w2, b2 = self._unpack(theta)
            hidden = np.tanh(x @ w1 + b1)
            err = hidden @ w2 + b2 - y
            loss = 0.5 * float(np.sum(err**2)) / n + 0.5 * self.l2 * float(np.sum(w1**2) + np.sum(w2**2))
            d_out = err / n
            g_w2 = hidden.T @ d_out + self.l2 * w2
            d_hidden = (d_out @ w2.T) * (1.0 - hidden**2)
            g_w1 = x.T @ d_hidden + self.l2 * w1
            grad = np.concatenate([g_w1.ravel(), d_hidden.sum(axis=0), g_w2.ravel(), d_out.sum(axis=0)])
            return loss, grad

        best: list[tuple[float, FloatArray]] = []

        def track_validation(theta: FloatArray) -> None:
            if validation is None:
                return
            self.w1, self.b1, self.w2, self.b2 = self._unpack(np.array(theta))
            rmse = float(
                np.sqrt(
                    np.mean((self._predict_batch(validation.history_mps, None) - validation.target_mps) ** 2)
                )
            )
            if not best or rmse < best[0][0]:
                best[:] = [(rmse, np.array(theta))]

        result = minimize(
            loss_and_grad,
            self._pack(),
            jac=True,
            method="L-BFGS-B",
            callback=track_validation,
            options={"maxiter": self.max_iterations},
        )
        theta = best[0][1] if best else np.asarray(result.x, dtype=np.float64)
        self.validation_rmse_mps = best[0][0] if best else None
        self.w1, self.b1, self.w2, self.b2 = self._unpack(theta)

    def _predict_batch(self, history_mps: FloatArray, plan_mps: FloatArray | None) -> FloatArray:
        return history_mps[:, -1:] + self.delta_scale_mps * self._forward(self._features(history_mps))

    def save(self, path: Path) -> None:
        """Weights, scales and shape as JSON (a few hundred numbers)."""
        payload = {
            "model": self.name,
            "history_steps": self.history_steps,
            "horizon_steps": self.horizon_steps,
            "dt_s": self.params.dt_s,
            "hidden_units": self.hidden_units,
            "speed_scale_mps": self.speed_scale_mps,
            "delta_scale_mps": self.delta_scale_mps,
            "validation_rmse_mps": self.validation_rmse_mps,
            "w1": self.w1.tolist(),
            "b1": self.b1.tolist(),
            "w2": self.w2.tolist(),
            "b2": self.b2.tolist(),
        }
        path.write_text(json.dumps(payload) + "\n")

    @classmethod
    def load(cls, path: Path, params: PredictorParams) -> MlpPredictor:
        """A predictor from a file written by :meth:`save`; the window shape must match ``params``."""
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise InputError(f"{path}: mlp weights not found") from None
        for key in ("history_steps", "horizon_steps", "dt_s"):
            if data[key] != getattr(params, key):
                raise InputError(
                    f"{path}: trained with {key}={data[key]}, params have {getattr(params, key)}"
                )
        model = cls(params, hidden_units=int(data["hidden_units"]))
        model.speed_scale_mps = float(data["speed_scale_mps"])
        model.delta_scale_mps = float(data["delta_scale_mps"])
        model.validation_rmse_mps = data["validation_rmse_mps"]
        model.w1 = np.asarray(data["w1"], dtype=np.float64)
        model.b1 = np.asarray(data["b1"], dtype=np.float64)
        model.w2 = np.asarray(data["w2"], dtype=np.float64)
        model.b2 = np.asarray(data["b2"], dtype=np.float64)
        return model
