from pathlib import Path

import numpy as np
import pytest

from tracked_ems.prediction.metrics import rmse_mps
from tracked_ems.prediction.mlp import MlpPredictor
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.prediction.windows import Windows, concat_windows, windows_from_speeds

PARAMS = PredictorParams(v_max_mps=15.0)


def sine_windows(phase: float) -> Windows:
    t = np.arange(300.0)
    v = 6.0 + 4.0 * np.sin(2.0 * np.pi * t / 40.0 + phase)
    return windows_from_speeds(v, None, 10, 5, f"sine{phase}")


def test_mlp_learns_a_smooth_signal_better_than_persistence() -> None:
    train = concat_windows([sine_windows(0.0), sine_windows(1.0)])
    test = sine_windows(2.0)
    model = MlpPredictor(PARAMS, max_iterations=200)
    model.fit(train, validation=sine_windows(3.0))
    predicted = model.predict_batch(test.history_mps)
    persistence = np.repeat(test.history_mps[:, -1:], 5, axis=1)
    assert rmse_mps(predicted, test.target_mps) < 0.3 * rmse_mps(persistence, test.target_mps)
    assert model.validation_rmse_mps is not None


def test_mlp_has_ten_hidden_nodes_and_round_trips(tmp_path: Path) -> None:
    model = MlpPredictor(PARAMS, max_iterations=20)
    model.fit(sine_windows(0.0))
    assert model.w1.shape == (10, 10) and model.w2.shape == (10, 5)
    model.save(tmp_path / "mlp.json")
    loaded = MlpPredictor.load(tmp_path / "mlp.json", PARAMS)
    history = sine_windows(1.0).history_mps[:7]
    np.testing.assert_allclose(loaded.predict_batch(history), model.predict_batch(history))


def test_mlp_rejects_weights_for_another_window_shape(tmp_path: Path) -> None:
    model = MlpPredictor(PARAMS, max_iterations=5)
    model.fit(sine_windows(0.0))
    model.save(tmp_path / "mlp.json")
    with pytest.raises(ValueError, match="history_steps"):
        MlpPredictor.load(tmp_path / "mlp.json", PredictorParams(v_max_mps=15.0, history_steps=8))
