"""Train the learned predictors (markov, mlp, cnn_lstm) on the data set and write their files.

The output folder gets ``markov.npz``, ``mlp.json``, ``cnn_lstm.npz`` + ``cnn_lstm.json``
(the files ``load_predictor`` reads), ``cnn_lstm.pt`` (the torch state_dict the .npz is
exported from), ``validation_sample.npz`` (a few hundred validation
windows with the RMSE each model scored on them, so a test can check the files reproduce
it without rebuilding the data) and ``training.json`` (sizes, wall times, validation scores).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tracked_ems.experiments.dataset import Dataset, DatasetParams, load_windows, save_windows
from tracked_ems.prediction.base import Predictor
from tracked_ems.prediction.markov import MarkovPredictor
from tracked_ems.prediction.metrics import score
from tracked_ems.prediction.mlp import MlpPredictor
from tracked_ems.prediction.params import PREDICTOR_NAMES, PredictorParams
from tracked_ems.prediction.registry import TORCH_WEIGHT_FILE, WEIGHT_FILES, load_predictor, new_predictor
from tracked_ems.prediction.windows import Windows, concat_windows

SAMPLE_FILE = "validation_sample.npz"
SAMPLE_WINDOWS = 400


@dataclass(frozen=True)
class TrainParams:
    """What the history-only models learn from, and the threads torch may use."""

    history_models_use_cycles: bool = (
        True  # markov/mlp also learn from the road cycles (better on validation)
    )
    torch_threads: int = 1  # a model this small trains fastest on one thread
    sample_seed: int = 0


def validation_sample(validation: Windows, n: int, seed: int) -> Windows:
    """A fixed random subset of the validation windows (sorted, so the order is stable)."""
    rng = np.random.default_rng(seed)
    index = np.sort(rng.choice(validation.n_windows, size=min(n, validation.n_windows), replace=False))
    mask = np.zeros(validation.n_windows, dtype=bool)
    mask[index] = True
    return validation.select(mask)


def evaluate(model: Predictor, windows: Windows) -> float:
    """Eq. (19) RMSE (m/s) of ``model`` on ``windows``."""
    plan = windows.plan_mps if model.uses_plan or windows.plan_mps is not None else None
    return score(model.predict_batch(windows.history_mps, plan), windows.target_mps).rmse_mps


def train_predictors(
    data: Dataset,
    params: PredictorParams,
    out_dir: Path,
    train_params: TrainParams | None = None,
    dataset_params: DatasetParams | None = None,
    log: Callable[[str], None] | None = None,
    epoch_progress: Callable[[int, float, float], None] | None = None,
) -> dict[str, Any]:
    """Fit markov, mlp and cnn_lstm (fixed seeds, early stopping on validation), save them, report."""
    import torch

    from tracked_ems.prediction.cnn_lstm import CnnLstmPredictor

    tp = train_params or TrainParams()
    say = log or (lambda _msg: None)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(tp.torch_threads)
    history_train = data.train.without_plan()
    if tp.history_models_use_cycles:
        history_train = concat_windows([history_train, data.cycles_train])
    validation = data.validation
    walls: dict[str, float] = {}

    started = time.perf_counter()
    markov = MarkovPredictor(params)
    markov.fit(history_train)
    markov.save(out_dir / WEIGHT_FILES["markov"])
    walls["markov"] = time.perf_counter() - started
    say(f"markov: {walls['markov']:.1f} s")

    started = time.perf_counter()
    mlp = MlpPredictor(params)
    mlp.fit(history_train, validation.without_plan())
    mlp.save(out_dir / WEIGHT_FILES["mlp"])
    walls["mlp"] = time.perf_counter() - started
    say(f"mlp (L-BFGS): {walls['mlp']:.1f} s")

    started = time.perf_counter()
    cnn = CnnLstmPredictor(params)
    cnn.fit(data.train, validation, progress=epoch_progress)
    walls["cnn_lstm"] = time.perf_counter() - started
    cnn.training_wall_s = walls["cnn_lstm"]
    cnn.save(out_dir / TORCH_WEIGHT_FILE)  # and WEIGHT_FILES["cnn_lstm"], its .npz export
    say(f"cnn_lstm: {walls['cnn_lstm']:.1f} s, {cnn.n_parameters()} parameters")

    # scored as it runs onboard: the numpy forward pass on the exported .npz
    runtime_cnn = load_predictor("cnn_lstm", params, out_dir)
    trained: dict[str, Predictor] = {"markov": markov, "mlp": mlp, "cnn_lstm": runtime_cnn}
    models = {name: trained.get(name) or new_predictor(name, params) for name in PREDICTOR_NAMES}
    sample = validation_sample(validation, SAMPLE_WINDOWS, tp.sample_seed)
    save_windows(out_dir / SAMPLE_FILE, sample)
    report: dict[str, Any] = {
        "windows": {
            "train": data.train.n_windows,
            "validation": validation.n_windows,
            "test": data.test.n_windows,
            "history_train": history_train.n_windows,
        },
        "wall_s": walls,
        "validation_rmse_mps": {name: evaluate(m, validation) for name, m in models.items()},
        "sample_rmse_mps": {name: evaluate(m, sample) for name, m in models.items()},
        "cnn_lstm_parameters": cnn.n_parameters(),
        "window": {k: getattr(params, k) for k in ("history_steps", "horizon_steps", "dt_s", "v_max_mps")},
        "train_params": asdict(tp),
        "dataset_params": asdict(dataset_params) if dataset_params is not None else None,
    }
    (out_dir / "training.json").write_text(json.dumps(report, indent=1) + "\n")
    return report


def load_sample(directory: Path) -> tuple[Windows, dict[str, float]]:
    """The shipped validation sample and the RMSE each model scored on it at training time."""
    report = json.loads((directory / "training.json").read_text())
    return load_windows(directory / SAMPLE_FILE), dict(report["sample_rmse_mps"])
