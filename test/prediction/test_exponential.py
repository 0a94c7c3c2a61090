import numpy as np

from tracked_ems.prediction.exponential import ExponentialPredictor, PersistencePredictor
from tracked_ems.prediction.params import PredictorParams


def test_exponential_by_hand() -> None:
    # a(k) = 5 - 4 = 1 m/s^2, theta = 0.05: v1 = 5 + 0.95, v2 = v1 + 0.9025, v3 = v2 + 0.857375
    params = PredictorParams(exponential_theta=0.05, horizon_steps=3)
    forecast = ExponentialPredictor(params).predict([3.0, 4.0, 5.0])
    np.testing.assert_allclose(forecast, [5.95, 6.8525, 7.709875])


def test_exponential_deceleration_never_goes_negative() -> None:
    forecast = ExponentialPredictor(PredictorParams()).predict([6.0, 4.0, 2.0])
    assert forecast.min() == 0.0
    assert forecast[0] == 2.0 - 2.0 * 0.95


def test_exponential_capped_at_v_max() -> None:
    params = PredictorParams(v_max_mps=10.0)
    assert ExponentialPredictor(params).predict([8.0, 9.0, 10.0]).max() == 10.0


def test_persistence_repeats_current_speed() -> None:
    history = np.array([[1.0] * 9 + [2.5], [0.0] * 10])
    out = PersistencePredictor(PredictorParams()).predict_batch(history)
    np.testing.assert_array_equal(out, [[2.5] * 5, [0.0] * 5])
