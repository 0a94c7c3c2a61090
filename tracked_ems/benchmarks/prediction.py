"""Forecast benchmark: single-sample latency of every predictor (CNN-LSTM first), on one CPU thread.

The inputs are real windows (the shipped validation sample), one at a time through
``predict`` as the predictor node calls it (input checks and eq. 18 bounds included), plus
one batch over all of them as the offline loop calls ``predict_batch``. Training wall time
is the one recorded in the shipped ``training.json``.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np

from tracked_ems.errors import InputError
from tracked_ems.experiments.training import load_sample
from tracked_ems.prediction.base import Predictor
from tracked_ems.prediction.params import PREDICTOR_NAMES, load_predictor_params
from tracked_ems.prediction.registry import load_predictor, shipped_weights_dir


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


def run(quick: bool = False) -> dict[str, Any]:
    """p50/p99 of one CNN-LSTM forecast with torch on one thread, model size, the other predictors' p50."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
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
        started = time.perf_counter()
        cnn.predict_batch(history, plan)
        batch_s = time.perf_counter() - started
        others = {
            name: float(np.median(_latencies_s(m, history, plan, repeats // 3)))
            for name, m in models.items()
            if name != "cnn_lstm"
        }
        meta = json.loads((folder / "cnn_lstm.json").read_text())
        training = json.loads((folder / "training.json").read_text())
        weights_bytes = sum(f.stat().st_size for f in folder.iterdir() if f.is_file())
        return {
            "p50_s": float(np.median(times)),
            "p99_s": float(np.percentile(times, 99)),
            "model": "cnn_lstm",
            "torch_threads": 1,
            "samples": repeats,
            "input": {"history_steps": params.history_steps, "horizon_steps": params.horizon_steps},
            "n_parameters": int(meta["n_parameters"]),
            "weights_bytes": int((folder / "cnn_lstm.pt").stat().st_size),
            "shipped_predictors_bytes": int(weights_bytes),
            "batch_windows": int(history.shape[0]),
            "batch_s": batch_s,
            "other_predictors_p50_s": others,
            "training_wall_s": training["wall_s"],
            "training_windows": training["windows"]["train"],
        }
    finally:
        torch.set_num_threads(threads)
