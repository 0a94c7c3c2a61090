"""The CNN-LSTM predictor at run time: the trained network's forward pass in plain numpy.

Hand-written because no library runs a torch LSTM in plain numpy at this size without
pulling a runtime (torch itself, onnxruntime, tflite): the onboard process stays small
and starts fast (no torch import). The network is tiny (7.6 k parameters, a 15-step
sequence), so the forward pass is a few matrix products and one loop over the time steps,
vectorised over the batch. In float64: within 1e-6 m/s of torch's float32 forecast (torch's
own rounding); one forecast is faster than torch's, a batch a few times slower (float64
exp/tanh on AVX2 against torch's float32 kernels; float32 here would halve it but leave
less than 1e-6 of margin).

This module is also the one home of what the torch trainer (``cnn_lstm.py``) shares with
it: the architecture settings, the input sequence and the metadata file's checks. The
weights are the torch ``state_dict`` tensors saved by name in ``cnn_lstm.npz``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tracked_ems.errors import InputError
from tracked_ems.prediction.base import FloatArray, Predictor
from tracked_ems.prediction.params import PredictorParams

N_CHANNELS = 4
# Rows per block of a batch: each product stays below OpenBLAS's threading threshold (a (B, 32) x
# (32, 128) product threads from B = 64), which at 4000 windows on 2 busy cores was 2-3x slower
# than one thread; in blocks of 32 it is as fast as OPENBLAS_NUM_THREADS=1 however BLAS is set.
ROWS_PER_BLOCK = 32
# state_dict names of CnnLstmNet (cnn_lstm.py): conv.0 and conv.2 are the two Conv1d layers.
WEIGHT_NAMES = (
    "conv.0.weight", "conv.0.bias", "conv.2.weight", "conv.2.bias",
    "lstm.weight_ih_l0", "lstm.weight_hh_l0", "lstm.bias_ih_l0", "lstm.bias_hh_l0",
    "head.weight", "head.bias",
)  # fmt: skip


@dataclass(frozen=True)
class CnnLstmConfig:
    """Architecture and training settings (saved beside the weights)."""

    conv_channels: int = 16
    kernel_size: int = 3
    lstm_hidden: int = 32
    learning_rate: float = 3e-3
    weight_decay: float = 1e-5
    batch_size: int = 256
    max_epochs: int = 80
    patience_epochs: int = 10
    seed: int = 0


def cnn_lstm_inputs(
    history_mps: FloatArray, plan_mps: FloatArray, delta_scale_mps: float, v_max_mps: float
) -> FloatArray:
    """The (N, 4, H_h + H_p) input sequence: history and plan relative to the current speed
    (each held at it where it has no samples) and scaled, a future-step flag, the speed level."""
    n, h, p = history_mps.shape[0], history_mps.shape[1], plan_mps.shape[1]
    v_now = history_mps[:, -1:]
    x = np.zeros((n, N_CHANNELS, h + p))
    x[:, 0, :h] = history_mps - v_now
    x[:, 1, h:] = plan_mps - v_now
    x[:, :2] /= delta_scale_mps
    x[:, 2, h:] = 1.0
    x[:, 3, :] = v_now / v_max_mps
    return x


def read_cnn_lstm_meta(path: Path, params: PredictorParams) -> dict[str, Any]:
    """The .json beside ``path``; raises if its window shape does not match ``params``."""
    meta_path = path.with_suffix(".json")
    try:
        meta: dict[str, Any] = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise InputError(f"{meta_path}: cnn_lstm metadata not found") from None
    for key in ("history_steps", "horizon_steps", "dt_s", "v_max_mps"):
        if meta[key] != getattr(params, key):
            raise InputError(f"{path}: trained with {key}={meta[key]}, params have {getattr(params, key)}")
    return meta


class CnnLstmForward:
    """Conv1d -> ReLU -> Conv1d -> ReLU -> LSTM (last hidden state) -> Linear, as torch computes it.

    The tensors are rearranged once here so the forward pass is matrix products on a
    (batch, time, features) layout: a convolution is one product per kernel tap added at
    its shift (np.pad alone costs more than a whole conv at batch 1), the LSTM input
    projection is one product over all time steps.
    """

    def __init__(self, weights: dict[str, FloatArray]) -> None:
        missing = [name for name in WEIGHT_NAMES if name not in weights]
        if missing:
            raise InputError(f"cnn_lstm weights: missing {', '.join(missing)}")
        w = {name: np.asarray(weights[name], dtype=np.float64) for name in WEIGHT_NAMES}
        # Conv1d weight (out, in, K) -> K taps of (in, out).
        self.conv = [
            (np.ascontiguousarray(w[f"conv.{i}.weight"].transpose(2, 1, 0)), w[f"conv.{i}.bias"])
            for i in (0, 2)
        ]
        hidden = w["lstm.weight_hh_l0"].shape[1]
        # Gates in torch order i, f, g, o. With the i, f, o rows negated and the g rows times -2,
        # 1 / (1 + exp(.)) is sigmoid for i, f, o and (1 + tanh) / 2 for g: one exp per step for
        # all four gates (numpy's float64 exp is vectorised, its tanh is not: 2x at batch 400).
        gate_scale = np.full(4 * hidden, -1.0)
        gate_scale[2 * hidden : 3 * hidden] = -2.0
        self.hidden = hidden
        self.w_ih = (w["lstm.weight_ih_l0"] * gate_scale[:, None]).T.copy()
        self.w_hh = (w["lstm.weight_hh_l0"] * gate_scale[:, None]).T.copy()
        self.b_gates = (w["lstm.bias_ih_l0"] + w["lstm.bias_hh_l0"]) * gate_scale
        self.w_head = w["head.weight"].T.copy()
        self.b_head = w["head.bias"]
        self.n_parameters = int(sum(a.size for a in w.values()))

    @staticmethod
    def _conv_relu(x: FloatArray, taps: FloatArray, bias: FloatArray) -> FloatArray:
        """(B, L, C) -> (B, L, out): a zero-padded ('same') Conv1d then ReLU."""
        length, pad = x.shape[1], taps.shape[0] // 2
        out: FloatArray = x @ taps[pad] + bias
        for k in range(taps.shape[0]):
            shift = k - pad  # output t reads input t + shift
            if shift < 0:
                out[:, -shift:] += x[:, : length + shift] @ taps[k]
            elif shift > 0:
                out[:, : length - shift] += x[:, shift:] @ taps[k]
        np.maximum(out, 0.0, out=out)
        return out

    def forward(self, x: FloatArray) -> FloatArray:
        """(B, channels, length) -> (B, H_p) scaled corrections to the plan, in blocks of rows."""
        if x.shape[0] <= ROWS_PER_BLOCK:
            return self._forward_block(x)
        return np.concatenate(
            [self._forward_block(x[i : i + ROWS_PER_BLOCK]) for i in range(0, x.shape[0], ROWS_PER_BLOCK)]
        )

    def _forward_block(self, x: FloatArray) -> FloatArray:
        features = x.transpose(0, 2, 1)
        for taps, bias in self.conv:
            features = self._conv_relu(features, taps, bias)
        gates_in = features @ self.w_ih + self.b_gates  # (B, L, 4H)
        n, hid = x.shape[0], self.hidden
        h = np.zeros((n, hid))
        c = np.zeros((n, hid))
        with np.errstate(over="ignore"):  # exp overflows to inf for a saturated gate: 1 / inf = 0 is right
            for t in range(gates_in.shape[1]):
                gate = np.exp(gates_in[:, t] + h @ self.w_hh)
                gate += 1.0
                np.reciprocal(gate, out=gate)
                c = gate[:, hid : 2 * hid] * c + gate[:, :hid] * (2.0 * gate[:, 2 * hid : 3 * hid] - 1.0)
                h = gate[:, 3 * hid :] * np.tanh(c)
        return np.asarray(h @ self.w_head + self.b_head, dtype=np.float64)


class CnnLstmNumpyPredictor(Predictor):
    """The paper's CNN-LSTM on planned + historical speed, from weights trained with torch."""

    name = "cnn_lstm"
    uses_plan = True

    def __init__(
        self,
        params: PredictorParams,
        weights: dict[str, FloatArray],
        delta_scale_mps: float,
        config: CnnLstmConfig | None = None,
    ) -> None:
        super().__init__(params)
        self.config = config or CnnLstmConfig()
        self.net = CnnLstmForward(weights)
        if self.net.b_head.shape != (params.horizon_steps,):
            raise InputError(
                f"cnn_lstm weights: {self.net.b_head.shape[0]} outputs, horizon_steps={params.horizon_steps}"
            )
        self.delta_scale_mps = delta_scale_mps
        self.validation_rmse_mps: float | None = None
        self.training_wall_s: float | None = None

    def _predict_batch(self, history_mps: FloatArray, plan_mps: FloatArray | None) -> FloatArray:
        if plan_mps is None:
            raise InputError("cnn_lstm: plan_mps is None")
        x = cnn_lstm_inputs(history_mps, plan_mps, self.delta_scale_mps, self.params.v_max_mps)
        return plan_mps + self.delta_scale_mps * self.net.forward(x)

    def n_parameters(self) -> int:
        return self.net.n_parameters

    @classmethod
    def load(cls, path: Path, params: PredictorParams) -> CnnLstmNumpyPredictor:
        """A predictor from ``path`` (.npz, the state_dict by name) and the .json beside it."""
        meta = read_cnn_lstm_meta(path, params)
        try:
            with np.load(path) as data:
                weights = {name: np.asarray(data[name], dtype=np.float64) for name in data.files}
        except FileNotFoundError:
            raise InputError(
                f"{path}: cnn_lstm weights not found (a folder trained before they were written: "
                "tracked_ems.prediction.cnn_lstm.export_npz makes them from the .pt)"
            ) from None
        model = cls(params, weights, float(meta["delta_scale_mps"]), CnnLstmConfig(**meta["config"]))
        model.validation_rmse_mps = meta["validation_rmse_mps"]
        model.training_wall_s = meta["training_wall_s"]
        return model
