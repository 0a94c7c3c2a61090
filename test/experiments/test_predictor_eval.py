import numpy as np
import pytest

from tracked_ems.experiments.predictor_eval import evaluate_predictors, goals, improvement_pct, table_lines
from tracked_ems.prediction.exponential import PersistencePredictor
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.prediction.planned import PlannedPredictor
from tracked_ems.prediction.windows import Windows


def test_improvement_pct_by_hand() -> None:
    assert improvement_pct(0.8, 1.0) == pytest.approx(20.0)
    assert improvement_pct(1.2, 1.0) == pytest.approx(-20.0)


def test_goals_need_20_pct_below_mlp_and_below_planned() -> None:
    def results(cnn: float, mlp: float, planned: float) -> dict[str, dict[str, float]]:
        return {"cnn_lstm": {"rmse_mps": cnn}, "mlp": {"rmse_mps": mlp}, "planned": {"rmse_mps": planned}}

    assert goals(results(0.79, 1.0, 0.8))["met"]
    assert not goals(results(0.81, 1.0, 0.9))["met"]  # only 19 % below the NN
    assert not goals(results(0.5, 1.0, 0.5))["met"]  # not below planned


def test_evaluate_scores_per_path() -> None:
    history = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    plan = np.array([[1.0], [3.0], [3.0]])
    target = np.array([[1.0], [2.0], [4.0]])
    windows = Windows(history, plan, target, ("a", "a", "b"))
    params = PredictorParams(history_steps=2, horizon_steps=1)
    results = evaluate_predictors(
        {"planned": PlannedPredictor(params), "persistence": PersistencePredictor(params)}, windows
    )
    assert results["planned"]["rmse_mps"] == pytest.approx(2.0 / 3.0)  # errors 0, 1, 1
    assert results["planned"]["per_path"]["a"]["rmse_mps"] == pytest.approx(0.5)
    assert results["persistence"]["per_path"]["b"]["rmse_kmh"] == pytest.approx(3.6)
    assert any("persistence (extra)" in line for line in table_lines(results))
