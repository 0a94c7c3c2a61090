import numpy as np
import pytest

from tracked_ems.prediction.base import bound_speeds_mps, check_speeds_mps, pad_history_mps
from tracked_ems.prediction.exponential import PersistencePredictor
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.prediction.planned import PlannedPredictor


def test_eq18_bounds_clamp_both_sides() -> None:
    out = bound_speeds_mps(np.array([-1.0, 3.0, 20.0]), 0.0, 15.0)
    np.testing.assert_array_equal(out, [0.0, 3.0, 15.0])


def test_short_history_is_padded_with_earliest_sample() -> None:
    np.testing.assert_array_equal(pad_history_mps([2.0, 3.0], 5), [2.0, 2.0, 2.0, 2.0, 3.0])


def test_long_history_keeps_the_last_samples() -> None:
    np.testing.assert_array_equal(pad_history_mps(np.arange(12.0), 3), [9.0, 10.0, 11.0])


def test_empty_history_is_rejected() -> None:
    with pytest.raises(ValueError, match="empty"):
        pad_history_mps([], 10)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -0.5])
def test_nan_inf_negative_speeds_raise(bad: float) -> None:
    with pytest.raises(ValueError, match=r"history_mps\[1\]"):
        check_speeds_mps(np.array([1.0, bad]), "history_mps")


def test_predict_rejects_nan_in_plan() -> None:
    model = PlannedPredictor(PredictorParams())
    with pytest.raises(ValueError, match="plan_mps"):
        model.predict([1.0, 2.0], [1.0, np.nan, 1.0, 1.0, 1.0])


def test_predict_rejects_negative_history() -> None:
    model = PersistencePredictor(PredictorParams())
    with pytest.raises(ValueError, match="history_mps"):
        model.predict([1.0, -2.0, 3.0])


def test_plan_of_wrong_length_is_rejected() -> None:
    with pytest.raises(ValueError, match="plan_mps: expected shape"):
        PlannedPredictor(PredictorParams()).predict([1.0], [1.0, 2.0])


def test_planned_predictor_needs_a_plan() -> None:
    with pytest.raises(ValueError, match="needs the planned speed"):
        PlannedPredictor(PredictorParams()).predict([1.0])


def test_single_sample_history_at_start_up() -> None:
    forecast = PersistencePredictor(PredictorParams()).predict([4.0])
    np.testing.assert_array_equal(forecast, np.full(5, 4.0))


def test_params_reject_unknown_predictor() -> None:
    with pytest.raises(ValueError, match="unknown name"):
        PredictorParams(predictor="oracle")
