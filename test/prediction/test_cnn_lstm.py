from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from tracked_ems.prediction.cnn_lstm import CnnLstmConfig, CnnLstmPredictor  # noqa: E402
from tracked_ems.prediction.cnn_lstm_numpy import CnnLstmNumpyPredictor  # noqa: E402
from tracked_ems.prediction.metrics import rmse_mps  # noqa: E402
from tracked_ems.prediction.params import PredictorParams  # noqa: E402
from tracked_ems.prediction.registry import load_predictor  # noqa: E402
from tracked_ems.prediction.windows import Windows  # noqa: E402

PARAMS = PredictorParams()


@pytest.fixture(autouse=True)
def one_thread():  # type: ignore[no-untyped-def]
    # a tiny model trains fastest on one thread, and the suite shares two cores
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def lagged_plan_windows(n: int, seed: int) -> Windows:
    # Target = the plan delayed by one step (a lagging vehicle): learnable from plan + history.
    rng = np.random.default_rng(seed)
    v_now = rng.uniform(0.0, 7.0, n)
    accel = rng.uniform(-1.0, 1.0, n)
    history = np.clip(v_now[:, None] + accel[:, None] * np.arange(-9, 1)[None, :], 0.0, 8.0)
    plan = np.clip(v_now[:, None] + accel[:, None] * np.arange(1, 6)[None, :], 0.0, 8.0)
    target = np.concatenate([v_now[:, None], plan[:, :-1]], axis=1)
    return Windows(history, plan, target, ("synthetic",) * n)


def test_input_layout() -> None:
    model = CnnLstmPredictor(PARAMS)
    history = np.arange(10.0)[None, :] * 0.5
    plan = np.full((1, 5), 6.0)
    x = model.inputs(history, plan)
    assert x.shape == (1, 4, 15)
    np.testing.assert_allclose(x[0, 0, :10], history[0] - 4.5)  # history relative to the current speed
    np.testing.assert_allclose(x[0, 0, 10:], 0.0)
    np.testing.assert_allclose(x[0, 1, 10:], 1.5)  # plan relative to the current speed
    np.testing.assert_allclose(x[0, 2], [0.0] * 10 + [1.0] * 5)
    np.testing.assert_allclose(x[0, 3], 4.5 / PARAMS.v_max_mps)


def test_untrained_model_is_bounded_and_needs_a_plan() -> None:
    model = CnnLstmPredictor(PARAMS)
    out = model.predict([7.9] * 10, [8.0] * 5)
    assert np.all(out >= 0.0) and np.all(out <= PARAMS.v_max_mps)
    with pytest.raises(ValueError, match="needs the planned speed"):
        model.predict([1.0])


def test_fit_learns_the_lag_and_round_trips(tmp_path: Path) -> None:
    train, validation = lagged_plan_windows(1500, 0), lagged_plan_windows(300, 1)
    model = CnnLstmPredictor(PARAMS, CnnLstmConfig(max_epochs=8, patience_epochs=4))
    model.fit(train, validation)
    plan_rmse = rmse_mps(validation.plan_mps, validation.target_mps)  # type: ignore[arg-type]
    assert model.validation_rmse_mps is not None
    assert model.validation_rmse_mps < 0.5 * plan_rmse
    model.save(tmp_path / "cnn_lstm.pt")
    loaded = CnnLstmPredictor.load(tmp_path / "cnn_lstm.pt", PARAMS)
    expected = model.predict_batch(validation.history_mps, validation.plan_mps)
    np.testing.assert_allclose(loaded.predict_batch(validation.history_mps, validation.plan_mps), expected)
    runtime = load_predictor("cnn_lstm", PARAMS, tmp_path)  # the .npz save wrote, in numpy
    assert isinstance(runtime, CnnLstmNumpyPredictor)
    assert np.max(np.abs(runtime.predict_batch(validation.history_mps, validation.plan_mps) - expected)) < 1e-6


def test_load_rejects_other_window_shape(tmp_path: Path) -> None:
    CnnLstmPredictor(PARAMS).save(tmp_path / "cnn_lstm.pt")
    with pytest.raises(ValueError, match="horizon_steps"):
        CnnLstmPredictor.load(tmp_path / "cnn_lstm.pt", PredictorParams(horizon_steps=3))
