from pathlib import Path

import numpy as np
import pytest

from tracked_ems.prediction.markov import MarkovPredictor
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.prediction.windows import windows_from_speeds

PARAMS = PredictorParams(v_max_mps=15.0)


def ramp_windows() -> object:
    # Constant 0.5 m/s^2 up to 12 m/s: every (speed, accel) state is followed by +0.5 m/s.
    v = np.arange(0.0, 12.0, 0.5)
    return windows_from_speeds(v, None, 10, 5, "ramp")


def test_markov_learns_constant_acceleration() -> None:
    model = MarkovPredictor(PARAMS)
    model.fit(ramp_windows())  # type: ignore[arg-type]
    forecast = model.predict([3.0, 3.5, 4.0])
    np.testing.assert_allclose(forecast, 4.0 + 0.5 * np.arange(1, 6), atol=0.1)


def test_markov_probabilities_are_distributions() -> None:
    model = MarkovPredictor(PARAMS)
    model.fit(ramp_windows())  # type: ignore[arg-type]
    prob = model.transition_probabilities()
    np.testing.assert_allclose(prob.sum(axis=2), 1.0)
    # a state never seen in training gets the pooled distribution of its accel bin (here: all +0.5)
    assert prob[14, 8 + 2, 8 + 2] == pytest.approx(1.0)


def test_markov_unseen_state_falls_back_to_pooled_accel() -> None:
    model = MarkovPredictor(PARAMS)
    model.fit(ramp_windows())  # type: ignore[arg-type]
    forecast = model.predict([14.0, 14.5])  # speed bin never seen: pooled +0.5 behaviour, capped at v_max
    assert forecast[0] == pytest.approx(15.0, abs=0.1)


def test_markov_save_load_round_trip(tmp_path: Path) -> None:
    model = MarkovPredictor(PARAMS)
    model.fit(ramp_windows())  # type: ignore[arg-type]
    model.save(tmp_path / "m.npz")
    loaded = MarkovPredictor.load(tmp_path / "m.npz", PARAMS)
    history = np.array([[2.0] * 8 + [2.5, 3.0], [0.0] * 10])
    np.testing.assert_allclose(loaded.predict_batch(history), model.predict_batch(history))
