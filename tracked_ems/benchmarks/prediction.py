"""Forecast benchmark: single-sample latency of every predictor (CNN-LSTM first) as loaded onboard.

The inputs are real windows (the shipped validation sample), one at a time through
``predict`` as the predictor node calls it (input checks and eq. 18 bounds included), plus
one batch over all of them as the offline loop calls ``predict_batch`` (median of 5). The
CNN-LSTM is the numpy forward pass ``load_predictor`` returns; the torch one (training's)
is timed beside it on one thread when torch is installed. Training wall time is the one
recorded in the shipped ``training.json``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from tracked_ems.errors import InputError
from tracked_ems.experiments.training import load_sample
from tracked_ems.prediction.base import Predictor
from tracked_ems.prediction.params import PREDICTOR_NAMES, PredictorParams, load_predictor_params
from tracked_ems.prediction.registry import (
    TORCH_WEIGHT_FILE,
    WEIGHT_FILES,
    load_predictor,
    shipped_weights_dir,
)


def _latencies_s(model: Predictor, history: np.ndarray, plan: np.ndarray, repeats: int) -> list[float]:
    n = history.shape[0]
    for i in range(min(20, n)):  # warm-up
        model.predict(history[i], plan[i])
    times = []
    for r in range(repeats):
        i = r % n
        started = time.perf_counter()
        model.predict(history[i], plan[i])
        times.append(time.perf_counter() - started)
    return times


def _batch_s(model: Predictor, history: np.ndarray, plan: np.ndarray, repeats: int) -> float:
    model.predict_batch(history, plan)  # warm-up
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        model.predict_batch(history, plan)
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def _torch_figures(
    folder: Path, params: PredictorParams, history: np.ndarray, plan: np.ndarray, repeats: int
) -> dict[str, Any]:
    """The torch forward pass on the same weights and inputs, on one thread (training's
    predictor; not what runs onboard): to show what the numpy one costs beside it."""
    try:
        import torch
    except ModuleNotFoundError:
        return {}
    from tracked_ems.prediction.cnn_lstm import CnnLstmPredictor

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = CnnLstmPredictor.load(folder / TORCH_WEIGHT_FILE, params)
        return {
            "p50_s": float(np.median(_latencies_s(model, history, plan, repeats))),
            "batch_s": _batch_s(model, history, plan, 5),
        }
    finally:
        torch.set_num_threads(threads)


def run(quick: bool = False) -> dict[str, Any]:
    """p50/p99 of one CNN-LSTM forecast as it runs onboard (numpy), model size, the other
    predictors' p50, and the torch forward pass's p50 beside it."""
    params = load_predictor_params()
    folder = shipped_weights_dir()
    sample, _ = load_sample(folder)
    if sample.plan_mps is None:
        raise InputError(f"{folder}: the validation sample has no plan")
    history, plan = sample.history_mps, sample.plan_mps
    repeats = 300 if quick else 3000
    models = {name: load_predictor(name, params) for name in PREDICTOR_NAMES}
    cnn = models["cnn_lstm"]
    times = _latencies_s(cnn, history, plan, repeats)
    batch_s = _batch_s(cnn, history, plan, 5)
    others = {
        name: float(np.median(_latencies_s(m, history, plan, repeats // 3)))
        for name, m in models.items()
        if name != "cnn_lstm"
    }
    torch_figures = _torch_figures(folder, params, history, plan, repeats)
    meta = json.loads((folder / "cnn_lstm.json").read_text())
    training = json.loads((folder / "training.json").read_text())
    weights_bytes = sum(f.stat().st_size for f in folder.iterdir() if f.is_file())
    p50_s = float(np.median(times))
    out: dict[str, Any] = {
        "p50_s": p50_s,
        "p99_s": float(np.percentile(times, 99)),
        "model": "cnn_lstm",
        "runtime": "numpy",
        "torch_threads": 1,
        "samples": repeats,
        "input": {"history_steps": params.history_steps, "horizon_steps": params.horizon_steps},
        "n_parameters": int(meta["n_parameters"]),
        "weights_bytes": int((folder / WEIGHT_FILES["cnn_lstm"]).stat().st_size),
        "shipped_predictors_bytes": int(weights_bytes),
        "batch_windows": int(history.shape[0]),
        "batch_s": batch_s,
        "other_predictors_p50_s": others,
        "training_wall_s": training["wall_s"],
        "training_windows": training["windows"]["train"],
    }
    if torch_figures:
        out["torch_p50_s"] = torch_figures["p50_s"]
        out["ratio_numpy_to_torch"] = p50_s / torch_figures["p50_s"]
        out["torch_batch_s"] = torch_figures["batch_s"]
        out["batch_ratio_numpy_to_torch"] = batch_s / torch_figures["batch_s"]
    return out
