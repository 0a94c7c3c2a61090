"""The numpy CNN-LSTM forward pass: what torch computes, on the shipped weights, without torch."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tracked_ems.experiments.training import load_sample
from tracked_ems.prediction.cnn_lstm_numpy import WEIGHT_NAMES, CnnLstmNumpyPredictor
from tracked_ems.prediction.params import PredictorParams, load_predictor_params
from tracked_ems.prediction.registry import (
    TORCH_WEIGHT_FILE,
    WEIGHT_FILES,
    load_predictor,
    shipped_weights_dir,
)

TOLERANCE_MPS = 1e-6


def torch_and_numpy() -> tuple[object, CnnLstmNumpyPredictor]:
    torch = pytest.importorskip("torch")
    from tracked_ems.prediction.cnn_lstm import CnnLstmPredictor

    torch.set_num_threads(1)
    params = load_predictor_params()
    reference = CnnLstmPredictor.load(shipped_weights_dir() / TORCH_WEIGHT_FILE, params)
    model = load_predictor("cnn_lstm", params)
    assert isinstance(model, CnnLstmNumpyPredictor)
    return reference, model


def test_batched_forecast_equals_torch_on_the_validation_sample() -> None:
    reference, model = torch_and_numpy()
    sample, _ = load_sample(shipped_weights_dir())
    expected = reference.predict_batch(sample.history_mps, sample.plan_mps)  # type: ignore[attr-defined]
    got = model.predict_batch(sample.history_mps, sample.plan_mps)
    assert np.max(np.abs(got - expected)) < TOLERANCE_MPS


def test_single_forecasts_equal_torch_on_the_validation_sample() -> None:
    reference, model = torch_and_numpy()
    sample, _ = load_sample(shipped_weights_dir())
    assert sample.plan_mps is not None
    for history, plan in zip(sample.history_mps, sample.plan_mps, strict=True):
        expected = reference.predict(history, plan)  # type: ignore[attr-defined]
        assert np.max(np.abs(model.predict(history, plan) - expected)) < TOLERANCE_MPS


def test_shipped_npz_is_the_export_of_the_shipped_pt(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    from tracked_ems.prediction.cnn_lstm import export_npz

    pt = tmp_path / TORCH_WEIGHT_FILE
    pt.write_bytes((shipped_weights_dir() / TORCH_WEIGHT_FILE).read_bytes())
    with np.load(export_npz(pt)) as fresh, np.load(shipped_weights_dir() / WEIGHT_FILES["cnn_lstm"]) as shipped:
        assert sorted(fresh.files) == sorted(shipped.files) == sorted(WEIGHT_NAMES)
        for name in WEIGHT_NAMES:
            np.testing.assert_array_equal(fresh[name], shipped[name])


def test_zero_weights_give_the_plan_plus_the_head_bias() -> None:
    # Every layer but the head is zero: the LSTM state stays 0, the correction is the head bias.
    params = PredictorParams()
    with np.load(shipped_weights_dir() / WEIGHT_FILES["cnn_lstm"]) as shipped:
        weights = {name: np.zeros(shipped[name].shape) for name in WEIGHT_NAMES}
    weights["head.bias"] = np.array([0.1, -0.2, 0.3, 0.0, 0.5])
    model = CnnLstmNumpyPredictor(params, weights, delta_scale_mps=2.0)
    out = model.predict([3.0] * 10, [4.0, 4.0, 4.0, 4.0, 7.5])
    np.testing.assert_allclose(out, [4.2, 3.6, 4.6, 4.0, params.v_max_mps])  # the last bounded by eq. (18)


def test_missing_tensor_is_named() -> None:
    with pytest.raises(ValueError, match="head.bias"):
        CnnLstmNumpyPredictor(PredictorParams(), {"head.weight": np.zeros((5, 32))}, 1.0)


def test_registry_loads_and_predicts_without_importing_torch() -> None:
    code = (
        "import sys\n"
        "from tracked_ems.prediction.registry import load_predictor\n"
        "out = load_predictor('cnn_lstm').predict([2.0, 2.5, 3.0], [3.5, 4.0, 4.5, 5.0, 5.5])\n"
        "assert out.shape == (5,), out\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
