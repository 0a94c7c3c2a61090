import json
from pathlib import Path

import numpy as np
import pytest

from tracked_ems.prediction.dataset import DatasetParams, cached_drive_windows, path_file
from tracked_ems.prediction.params import PREDICTOR_NAMES, load_predictor_params
from tracked_ems.prediction.registry import load_predictor, shipped_weights_dir
from tracked_ems.prediction.training import evaluate, load_sample

SHIPPED_MAX_BYTES = 1_000_000


@pytest.mark.parametrize("name", PREDICTOR_NAMES)
def test_every_predictor_loads_ready_to_use(name: str) -> None:
    if name == "cnn_lstm":
        pytest.importorskip("torch")
    model = load_predictor(name)
    assert model.name == name
    out = model.predict([2.0, 2.5, 3.0], [3.5, 4.0, 4.5, 5.0, 5.5])
    assert out.shape == (5,)
    assert np.all(out >= 0.0) and np.all(out <= load_predictor_params().v_max_mps)


def test_unknown_predictor() -> None:
    with pytest.raises(ValueError, match="unknown predictor"):
        load_predictor("oracle")


def test_shipped_weights_are_small() -> None:
    total = sum(f.stat().st_size for f in shipped_weights_dir().iterdir())
    assert total < SHIPPED_MAX_BYTES


@pytest.mark.parametrize("name", PREDICTOR_NAMES)
def test_shipped_weights_reproduce_the_recorded_validation_rmse(name: str) -> None:
    if name == "cnn_lstm":
        pytest.importorskip("torch")
    sample, recorded = load_sample(shipped_weights_dir())
    model = load_predictor(name)
    predicted = model.predict_batch(sample.history_mps, sample.plan_mps)
    rmse = float(np.mean(np.sqrt(np.mean((predicted - sample.target_mps) ** 2, axis=1))))
    assert rmse == pytest.approx(recorded[name], rel=1e-5)


SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/data not present")
def test_shipped_cnn_lstm_still_fits_freshly_driven_validation_paths(tmp_path: Path) -> None:
    """Drift guard: if the planner or driver changed how vehicles move, retrain (tracked-ems train)."""
    pytest.importorskip("torch")
    params, dataset = load_predictor_params(), DatasetParams()
    files = [path_file(name) for name in dataset.validation_paths]
    windows = cached_drive_windows(
        files, dataset.eval_variants, dataset, params, tmp_path, label="validation"
    )
    recorded = json.loads((shipped_weights_dir() / "training.json").read_text())["validation_rmse_mps"]
    for name in ("planned", "cnn_lstm"):
        assert evaluate(load_predictor(name, params), windows) == pytest.approx(recorded[name], rel=0.1), name
