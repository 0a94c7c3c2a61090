"""The training pipeline's outputs: the shipped weights reproduce what training recorded."""

import json
from pathlib import Path

import numpy as np
import pytest

from tracked_ems.experiments.dataset import DatasetParams, cached_drive_windows, path_file
from tracked_ems.experiments.training import evaluate, load_sample
from tracked_ems.prediction.params import PREDICTOR_NAMES, load_predictor_params
from tracked_ems.prediction.registry import load_predictor, shipped_weights_dir


@pytest.mark.parametrize("name", PREDICTOR_NAMES)
def test_shipped_weights_reproduce_the_recorded_validation_rmse(name: str) -> None:
    sample, recorded = load_sample(shipped_weights_dir())
    model = load_predictor(name)
    predicted = model.predict_batch(sample.history_mps, sample.plan_mps)
    rmse = float(np.mean(np.sqrt(np.mean((predicted - sample.target_mps) ** 2, axis=1))))
    assert rmse == pytest.approx(recorded[name], rel=1e-5)


SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/data not present")
def test_shipped_cnn_lstm_still_fits_freshly_driven_validation_paths(tmp_path: Path) -> None:
    """Drift guard: if the planner or driver changed how vehicles move, retrain (tracked-ems train)."""
    params, dataset = load_predictor_params(), DatasetParams()
    files = [path_file(name) for name in dataset.validation_paths]
    windows = cached_drive_windows(
        files, dataset.eval_variants, dataset, params, tmp_path, label="validation"
    )
    recorded = json.loads((shipped_weights_dir() / "training.json").read_text())["validation_rmse_mps"]
    for name in ("planned", "cnn_lstm"):
        assert evaluate(load_predictor(name, params), windows) == pytest.approx(recorded[name], rel=0.1), name
