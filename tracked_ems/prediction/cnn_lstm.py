"""CNN-LSTM predictor (paper §II.B, Fig. 3) in torch, for training: planned and historical speed in, H_p speeds out.

The input is one sequence over the past H_h samples and the next H_p steps with four
channels: the history (held at the current speed over the future), the plan (held at
the current speed over the past), a future-step flag, and the current speed level.
Speeds are relative to the current speed and scaled. Two 1-D convolutions extract local
features, an LSTM reads the sequence, a linear layer gives a correction to the plan for
each of the H_p steps; the forecast is plan + correction, bounded by eq. (18).

Only training needs torch: :meth:`CnnLstmPredictor.save` also writes the weights as .npz,
which ``cnn_lstm_numpy`` (what ``load_predictor`` returns) runs without torch.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from torch import nn

from tracked_ems.errors import InputError
from tracked_ems.prediction.base import FloatArray, Predictor
from tracked_ems.prediction.cnn_lstm_numpy import (
    N_CHANNELS,
    CnnLstmConfig,
    cnn_lstm_inputs,
    read_cnn_lstm_meta,
)
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.prediction.windows import Windows


def export_npz(pt_path: Path) -> Path:
    """The state_dict in ``pt_path`` written beside it as .npz (each tensor by its name), for
    the torch-free predictor; returns the .npz path."""
    try:
        state = torch.load(pt_path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise InputError(f"{pt_path}: cnn_lstm weights not found") from None
    npz_path = pt_path.with_suffix(".npz")
    np.savez(npz_path, **{name: tensor.numpy() for name, tensor in state.items()})
    return npz_path


class CnnLstmNet(nn.Module):
    """Conv1d -> ReLU -> Conv1d -> ReLU -> LSTM -> Linear(H_p)."""

    def __init__(self, horizon_steps: int, config: CnnLstmConfig) -> None:
        super().__init__()
        pad = config.kernel_size // 2
        self.conv = nn.Sequential(
            nn.Conv1d(N_CHANNELS, config.conv_channels, config.kernel_size, padding=pad),
            nn.ReLU(),
            nn.Conv1d(config.conv_channels, config.conv_channels, config.kernel_size, padding=pad),
            nn.ReLU(),
        )
        self.lstm = nn.LSTM(config.conv_channels, config.lstm_hidden, batch_first=True)
        self.head = nn.Linear(config.lstm_hidden, horizon_steps)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, channels, length) -> (B, H_p) scaled corrections to the plan."""
        features = self.conv(x).transpose(1, 2)
        _, (hidden, _) = self.lstm(features)
        out: torch.Tensor = self.head(hidden[-1])
        return out


class CnnLstmPredictor(Predictor):
    """The paper's CNN-LSTM on planned + historical speed."""

    name = "cnn_lstm"
    uses_plan = True

    def __init__(self, params: PredictorParams, config: CnnLstmConfig | None = None) -> None:
        super().__init__(params)
        self.config = config or CnnLstmConfig()
        self.delta_scale_mps = 1.0
        self.validation_rmse_mps: float | None = None
        self.training_wall_s: float | None = None
        torch.manual_seed(self.config.seed)
        self.net = CnnLstmNet(params.horizon_steps, self.config)
        self.net.eval()

    def inputs(self, history_mps: FloatArray, plan_mps: FloatArray) -> FloatArray:
        """The (N, 4, H_h + H_p) input sequence (float32-ready) of validated windows."""
        return cnn_lstm_inputs(history_mps, plan_mps, self.delta_scale_mps, self.params.v_max_mps)

    def _predict_batch(self, history_mps: FloatArray, plan_mps: FloatArray | None) -> FloatArray:
        if plan_mps is None:
            raise InputError("cnn_lstm: plan_mps is None")
        x = torch.from_numpy(self.inputs(history_mps, plan_mps).astype(np.float32))
        with torch.inference_mode():
            correction = self.net(x).numpy().astype(np.float64)
        return np.asarray(plan_mps + self.delta_scale_mps * correction, dtype=np.float64)

    def fit(
        self,
        windows: Windows,
        validation: Windows | None = None,
        progress: Callable[[int, float, float], None] | None = None,
    ) -> None:
        """Adam on the MSE of the speed forecast; early stopping on the validation RMSE (best epoch kept)."""
        if windows.plan_mps is None:
            raise InputError("cnn_lstm: training windows need the plan")
        started = time.perf_counter()
        cfg = self.config
        torch.manual_seed(cfg.seed)
        rng = np.random.default_rng(cfg.seed)
        self.net = CnnLstmNet(self.horizon_steps, cfg)
        self.delta_scale_mps = max(float(np.std(windows.target_mps - windows.plan_mps)), 1e-3)
        x_train = torch.from_numpy(self.inputs(windows.history_mps, windows.plan_mps).astype(np.float32))
        y_train = torch.from_numpy(
            ((windows.target_mps - windows.plan_mps) / self.delta_scale_mps).astype(np.float32)
        )
        optimizer = torch.optim.Adam(
            self.net.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay
        )
        scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=cfg.max_epochs)
        best_rmse, best_state, stale = math.inf, None, 0
        n = x_train.shape[0]
        for epoch in range(cfg.max_epochs):
            self.net.train()
            order = torch.from_numpy(rng.permutation(n))
            total = 0.0
            for start in range(0, n, cfg.batch_size):
                batch = order[start : start + cfg.batch_size]
                optimizer.zero_grad()
                loss = torch.mean((self.net(x_train[batch]) - y_train[batch]) ** 2)
                loss.backward()  # type: ignore[no-untyped-call]
                optimizer.step()
                total += loss.item() * batch.numel()
            scheduler.step()
            self.net.eval()
            train_rmse = math.sqrt(total / n) * self.delta_scale_mps
            rmse = self.rmse_on(validation) if validation is not None else train_rmse
            if progress is not None:
                progress(epoch, train_rmse, rmse)
            if rmse < best_rmse - 1e-6:
                best_rmse, stale = rmse, 0
                best_state = {k: v.detach().clone() for k, v in self.net.state_dict().items()}
            else:
                stale += 1
                if stale >= cfg.patience_epochs:
                    break
        if best_state is not None:
            self.net.load_state_dict(best_state)
        self.net.eval()
        self.validation_rmse_mps = best_rmse if validation is not None else None
        self.training_wall_s = time.perf_counter() - started

    def rmse_on(self, windows: Windows) -> float:
        """Eq. (19) RMSE (m/s) on ``windows``."""
        from tracked_ems.prediction.metrics import rmse_mps

        return rmse_mps(self.predict_batch(windows.history_mps, windows.plan_mps), windows.target_mps)

    def n_parameters(self) -> int:
        return int(sum(p.numel() for p in self.net.parameters()))

    def save(self, path: Path) -> None:
        """``path`` (.pt): the state_dict; beside it the same as .npz (what runs without torch)
        and .json: shape, normalisation, hyper-parameters."""
        torch.save(self.net.state_dict(), path)
        export_npz(path)
        meta = {
            "model": self.name,
            "history_steps": self.history_steps,
            "horizon_steps": self.horizon_steps,
            "dt_s": self.params.dt_s,
            "v_max_mps": self.params.v_max_mps,
            "delta_scale_mps": self.delta_scale_mps,
            "validation_rmse_mps": self.validation_rmse_mps,
            "training_wall_s": self.training_wall_s,
            "n_parameters": self.n_parameters(),
            "config": asdict(self.config),
        }
        path.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")

    @classmethod
    def load(cls, path: Path, params: PredictorParams) -> CnnLstmPredictor:
        """A predictor from the files written by :meth:`save`; the window shape must match ``params``."""
        meta = read_cnn_lstm_meta(path, params)
        model = cls(params, CnnLstmConfig(**meta["config"]))
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except FileNotFoundError:
            raise InputError(f"{path}: cnn_lstm weights not found") from None
        model.net.load_state_dict(state)
        model.net.eval()
        model.delta_scale_mps = float(meta["delta_scale_mps"])
        model.validation_rmse_mps = meta["validation_rmse_mps"]
        model.training_wall_s = meta["training_wall_s"]
        return model
